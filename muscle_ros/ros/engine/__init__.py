"""The engine: pure Python on top of the model (no rclpy): parameters, the one core (a batch of
muscles; the single node's is a group of one), timed inputs and the timeline, joint space, clocks.

Import the modules themselves (``from muscle_ros.ros.engine import ...``); nothing is re-exported
here, so importing one module does not import the room.
"""

__all__: list[str] = []
