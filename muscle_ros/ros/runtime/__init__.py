"""The runtime: the fixed-rate tick loop, its timing statistics, real-time scheduling, overload
handling and ``run_node`` (init, spin, shutdown).

Import the modules themselves (``from muscle_ros.ros.runtime import ...``); nothing is re-exported
here, so importing one module does not import the room.
"""

__all__: list[str] = []
