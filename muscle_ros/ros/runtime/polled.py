"""A callback group for subscriptions that a thread of ours takes from, not the executor."""

from __future__ import annotations

from typing import Any

from rclpy.callback_groups import CallbackGroup

__all__ = ["PolledGroup"]


class PolledGroup(CallbackGroup):
    """Entities the executor never waits on or runs: the owner calls ``take_message`` itself
    (the node's loop thread at each tick; the probe's receive thread)."""

    def can_execute(self, entity: Any) -> bool:
        return False

    def beginning_execution(self, entity: Any) -> bool:
        return False

    def ending_execution(self, entity: Any) -> None:
        pass
