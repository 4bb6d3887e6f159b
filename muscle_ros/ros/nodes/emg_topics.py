"""The ``emg`` / ``muscles/emg`` subscriptions: raw EMG blocks through ``emg_input.EmgInput`` into the
excitation channel of the node's core (see emg_input for the layout, the timing and the rules)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from std_msgs.msg import Float64MultiArray

from ..engine.channels import Channel
from .emg_input import EmgInput, EmgVerdict
from ..engine.timed import Dejitter

__all__ = ["emg_callback", "emg_values", "group_emg", "single_emg"]


def single_emg(node: Any) -> EmgInput:
    p = node.params
    return EmgInput(p.emg_filter(), [p.emg_max], [p.takes_emg], p.emg_delay_s)


def group_emg(node: Any) -> EmgInput:
    g = node.gparams
    mp = [s.params for s in g.muscles]
    return EmgInput(g.node.emg_filter(), [p.emg_max for p in mp], [p.takes_emg for p in mp], g.node.emg_delay_s)


def emg_callback(node: Any, topic: str, emg: EmgInput, group: bool) -> Any:
    """The callback ``cb(data, receive ns, publication sequence number)`` of the EMG topic."""
    core = node.core
    log = node.get_logger()
    dejitter = Dejitter() if node.params.dejitter else None
    said: list[bool] = []

    def malformed() -> None:
        emg.rejected_blocks += 1

    def callback(data: bytes, recv_ns: int, seq: int | None) -> None:
        now = time.monotonic_ns()
        msg = node._receive(topic, data, Float64MultiArray, malformed)
        if msg is None:
            return
        t_ns = dejitter.place(recv_ns, seq) if dejitter is not None else recv_ns
        block = emg.offer(np.frombuffer(msg.data, dtype=np.float64), t_ns, seq)
        v = block.verdict
        if v is EmgVerdict.REFUSED:
            if not said:
                said.append(True)
                log.warning(f"{topic}: refused: no muscle here takes EMG (activation_dynamics first_order with "
                            "excitation_source emg); every block is counted (emg.refused_blocks), said once")
            return
        if v is not EmgVerdict.ACCEPTED:
            log.warning(f"{topic}: {v.value} (lost blocks {emg.lost_blocks}, bad samples {emg.bad_samples}, "
                        f"wrong length {emg.wrong_length}); the filters restart from rest, nothing is bridged",
                        throttle_duration_sec=1.0)
        if not block.accepted.any():
            return
        if group:
            core.offer_series(Channel.EXCITATION, block.times_ns, block.excitation, block.accepted, now)
        else:
            core.offer_series(Channel.EXCITATION, block.times_ns, block.excitation[0], now)

    return callback


def emg_values(emg: EmgInput) -> dict[str, object]:
    """Diagnostics keys of the EMG input."""
    c = emg.counters()
    return {"emg.blocks": c.blocks, "emg.samples": c.samples, "emg.lost_blocks": c.lost_blocks,
            "emg.bad_samples": c.bad_samples, "emg.rejected_blocks": c.rejected_blocks,
            "emg.refused_blocks": c.refused_blocks, "emg.wrong_length": c.wrong_length}
