"""Managed (lifecycle) variants of the muscle nodes: ``rclpy.lifecycle`` state machine and services.

The plain nodes configure themselves in ``__init__``; a managed node declares its
parameters only and builds the rest on the standard transitions (lifecycle_msgs
``<node>/change_state``, ``<node>/get_state``):

* configure  -> ``configure()``: parse the parameters, build the model, create the
  topics, reset service and timers, open the bag.  A bad parameter logs
  ``configure failed: parameter '…': …`` and returns FAILURE (back to unconfigured;
  fix the parameter with ``ros2 param set`` and configure again).
* activate   -> ``start()``: the tick loop and diagnostics run.
* deactivate -> ``pause()``: ticking stops; model state and held inputs are kept, so a
  later activate continues from there (not from rest).
* cleanup    -> ``stop()`` (close the bag), then every publisher, subscription, service,
  timer and attribute that configure created is dropped: unconfigured, configurable again.
* shutdown   -> the same as cleanup, from any primary state; the node stays in
  ``finalized`` (answering get_state) until the process is stopped (SIGINT/SIGTERM, exit 0).

rclpy turns an exception in a transition callback into ERROR silently; here every
callback logs what failed.  ``on_error`` releases what was built and returns SUCCESS
(the node goes to unconfigured).

The host class (MuscleNode, MuscleGroupNode) provides ``configure()``, a ``configured``
flag and its ``_on_set_parameters`` callback, and ``start()``, ``pause()``, ``stop()``
(``ticking.TickingNode``); its ``configure_at_init`` is switched off here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, ClassVar, TypeVar, cast

from rclpy.lifecycle import LifecycleNodeMixin, LifecycleState, TransitionCallbackReturn
from rclpy.lifecycle.managed_entity import ManagedEntity

from ..errors import ContractError, ParameterError, RecordingUnavailable

if TYPE_CHECKING:                      # for the checker a managed node is a Node
    from rclpy.node import Node as _NodeBase
else:
    _NodeBase = object

__all__ = ["ManagedMixin", "managed"]


@dataclass(frozen=True)
class _Built:
    """What one configure added to the node (removed again by cleanup / shutdown)."""

    publishers: tuple[Any, ...]
    subscriptions: tuple[Any, ...]
    services: tuple[Any, ...]
    timers: tuple[Any, ...]
    attributes: tuple[str, ...]


def _entities(node: Any) -> tuple[tuple[Any, ...], ...]:
    return (tuple(node.publishers), tuple(node.subscriptions), tuple(node.services), tuple(node.timers))


class ManagedMixin(LifecycleNodeMixin, _NodeBase):
    """First base of a managed node class: ``class ManagedX(ManagedMixin, X)`` for a plain node X
    (as rclpy's ``LifecycleNode(LifecycleNodeMixin, Node)``)."""

    configure_at_init: ClassVar[bool] = False

    if TYPE_CHECKING:                                 # provided by the host node
        configured: bool

        def configure(self) -> None: ...
        def start(self) -> None: ...
        def pause(self) -> None: ...
        def stop(self) -> None: ...
        def _on_set_parameters(self, params: Any) -> Any: ...

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super(ManagedEntity, self).__init__(*args, **kwargs)   # the host node: its parameters only
        LifecycleNodeMixin.__init__(self)                     # state machine + the lifecycle services
        self._built: _Built | None = None

    def destroy_node(self) -> None:
        """The node, then rclpy's lifecycle state machine (its C++ object holds the node's
        handle; rclpy's LifecycleNode leaves it to the garbage collector)."""
        super().destroy_node()
        self._state_machine.destroy_when_not_in_use()

    # -- transitions ----------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        before = _entities(self)
        attrs = set(vars(self))
        code = self._transition("configure", self.configure)
        after = _entities(self)
        pubs, subs, srvs, timers = (tuple(e for e in a if e not in b) for a, b in zip(after, before, strict=False))
        self._built = _Built(pubs, subs, srvs, timers, tuple(k for k in vars(self) if k not in attrs))
        if code is not TransitionCallbackReturn.SUCCESS:
            self._release()                             # whatever a failed configure left behind
            return code
        self.pause()                                    # inactive: built, not ticking, no diagnostics
        return super().on_configure(state)

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._transition("activate", self.start, super().on_activate, state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._transition("deactivate", self.pause, super().on_deactivate, state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._transition("cleanup", self._release, super().on_cleanup, state)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._transition("shutdown", self._release, super().on_shutdown, state)

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.get_logger().error(f"error while leaving state '{state.label}': releasing the muscle")
        return self._transition("error processing", self._release, super().on_error, state)

    def _transition(self, name: str, action: Callable[[], None],
                    then: Callable[[LifecycleState], TransitionCallbackReturn] | None = None,
                    state: LifecycleState | None = None) -> TransitionCallbackReturn:
        """Run ``action``; on success rclpy's own callback ``then`` (the managed entities)."""
        try:
            action()
        except (ParameterError, ContractError, RecordingUnavailable) as exc:
            self.get_logger().error(f"{name} failed: {exc}")
            return TransitionCallbackReturn.FAILURE
        except Exception as exc:  # noqa: BLE001 - rclpy would turn it into ERROR without a word
            self.get_logger().error(f"{name} failed: {exc!r}")
            return TransitionCallbackReturn.ERROR
        self.get_logger().info(f"lifecycle: {name} done")
        if then is not None and state is not None:
            return then(state)
        return TransitionCallbackReturn.SUCCESS

    def _release(self) -> None:
        """Stop ticking, close the bag, drop every entity and attribute configure built."""
        self.stop()
        built, self._built = self._built, None
        self.configured = False
        if built is None:
            return
        if self._on_set_parameters in self._on_set_parameters_callbacks:
            self.remove_on_set_parameters_callback(self._on_set_parameters)
        for pub in built.publishers:
            self.destroy_publisher(pub)
        for sub in built.subscriptions:
            self.destroy_subscription(sub)
        for srv in built.services:
            self.destroy_service(srv)
        for timer in built.timers:
            self.destroy_timer(timer)
        for name in built.attributes:
            delattr(self, name)


N = TypeVar("N")


def managed(node_class: type[N]) -> type[N]:
    """``node_class`` (MuscleNode, MuscleGroupNode) as an rclpy lifecycle (managed) node, the
    way rclpy's LifecycleNode is ``LifecycleNodeMixin`` + ``Node``: the node modules call this
    only when ``--managed`` is asked for, so a plain node never imports rclpy.lifecycle and this
    module imports no node."""
    doc = f"The {node_class.__name__} as an rclpy lifecycle (managed) node."
    return cast("type[N]", type(f"Managed{node_class.__name__}", (ManagedMixin, node_class),
                                {"__doc__": doc, "__module__": node_class.__module__}))
