"""The inputs' vocabulary shared by the core and the node shells: the model inputs (``Channel``),
what became of a received value (``Verdict``), per-input counters, and the applied_input layout.
Pure (no rclpy)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from ..contract import APPLIED_NAMES, INPUT_TOPICS
from ..errors import ContractError

__all__ = ["APPLIED_EXCITATION", "APPLIED_LAYOUT", "APPLIED_NAMES", "Channel", "InputCounters", "Verdict"]


class Channel(int, Enum):
    """A model input; its topic (and applied_input entry) is the contract's Float64 input of that index."""

    EXTERNAL_FORCE = 0
    ACTIVATION = 1
    INSERTION_DISPLACEMENT = 2
    EXCITATION = 3                       # drives the activation dynamics (activation_dynamics first_order)

    @property
    def topic(self) -> str:
        return INPUT_TOPICS[self.value]

    @classmethod
    def of_topic(cls, name: str) -> "Channel":
        """The channel a Float64 input topic (or group input role) feeds; ContractError if none."""
        if name not in INPUT_TOPICS:
            raise ContractError(f"msgs_spec input {name!r}: no model input of that name "
                                f"(inputs: {', '.join(INPUT_TOPICS)})")
        return cls(INPUT_TOPICS.index(name))


_APPLIED_TAIL = ("drive", "step")      # what a step writes into applied after its first three inputs
# applied_input: the three model inputs, drive code, step index, then the inputs added after them
# (excitation): the first five columns mean the same in every bag, whatever it has after them
APPLIED_LAYOUT = (*INPUT_TOPICS[:3], *_APPLIED_TAIL, *INPUT_TOPICS[3:])
APPLIED_EXCITATION = APPLIED_LAYOUT.index("excitation") if "excitation" in APPLIED_LAYOUT else -1

if len(INPUT_TOPICS) != len(Channel):
    raise ContractError(f"msgs_spec: {len(INPUT_TOPICS)} Float64 inputs {list(INPUT_TOPICS)}; "
                        f"the model has {len(Channel)} ({', '.join(c.name.lower() for c in Channel)})")
if APPLIED_NAMES != APPLIED_LAYOUT or APPLIED_EXCITATION != 5:
    raise ContractError(f"msgs_spec applied_input.joint_names {list(APPLIED_NAMES)}: the step writes "
                        f"{list(APPLIED_LAYOUT)}")


class Verdict(str, Enum):
    ACCEPTED = "accepted"
    CLAMPED = "clamped"                  # activation or excitation outside [0, 1], applied clamped
    REJECTED_NONFINITE = "non_finite"    # NaN or +-Inf, not applied
    REJECTED_RANGE = "out_of_range"      # |value| above the configured limit, not applied
    REJECTED_MALFORMED = "malformed"     # bytes that do not deserialize
    REJECTED_MISSING = "missing_joint"   # a JointState without the muscle's joint
    REJECTED_LENGTH = "wrong_length"     # an array command whose length is not the muscle count
    REJECTED_SKEWED = "skewed"           # a stamp from another clock (ros/engine/clocks.py StampGate)
    REJECTED_MODE = "wrong_dynamics"     # activation with activation_dynamics first_order, excitation with none


@dataclass(frozen=True)
class InputCounters:
    received: int
    rejected_nonfinite: int
    rejected_range: int
    rejected_malformed: int
    clamped: int
    rejected_skewed: int = 0
    rejected_mode: int = 0

    @property
    def rejected(self) -> int:
        return (self.rejected_nonfinite + self.rejected_range + self.rejected_malformed + self.rejected_skewed
                + self.rejected_mode)
