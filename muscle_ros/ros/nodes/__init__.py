"""The nodes: the single-muscle and group node shells (declare parameters, topics, timers; call the
engine's step), the shared ticking mix-in, the lifecycle mix-in, diagnostics, the topic helpers,
the output stage serialized once, commands decoded in place, the command guard.

Import the modules themselves (``from muscle_ros.ros.nodes import ...``); nothing is re-exported
here, so importing one module does not import the room.
"""

__all__: list[str] = []
