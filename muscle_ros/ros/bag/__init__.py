"""The bags: the recording sink a node writes through, its metadata, the standalone recorder, the
events as standard messages, and replay.

Import the modules themselves (``from muscle_ros.ros.bag import ...``); nothing is re-exported
here, so importing one module does not import the room.
"""

__all__: list[str] = []
