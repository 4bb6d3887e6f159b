"""The ``lengths`` outputs (msgs_spec ``when: geometry``): the parts' lengths of model.lengths as a
``sensor_msgs/JointState`` (single node: ``musculotendon, belly, tendon``; group: the preserialized
``muscles/lengths`` with ``<muscle>/<part>``, its numbers patched per tick as the group's other outputs).

A chain without geometry metadata has no lengths: the single node has no ``lengths`` topic, a group
lists only its muscles with geometry (none: no topic).  Geometry on a chain of fewer than 3 points
stops start-up (exit 2)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sensor_msgs.msg import JointState

from ...model import Chain, ConfigError
from ...model.lengths import PartLengths, has_lengths
from ..engine.buffers import float_view
from ..errors import ParameterError
from .preserialized import PreSerialized

__all__ = ["any_lengths", "group_lengths", "lengths_copies", "lengths_message", "single_lengths"]

_FIELDS = ("position", "velocity", "effort")


def _checked(chain: Chain, key: str) -> bool:
    try:
        return has_lengths(chain)
    except ConfigError as exc:
        raise ParameterError(key, chain.name, exc.allowed or str(exc)) from None


def single_lengths(chain: Chain, batch: Any) -> PartLengths | None:
    """The lengths of a single node's muscle, bound to its one-muscle batch's outputs (None: no geometry)."""
    if not _checked(chain, "form"):
        return None
    return PartLengths([chain], [0, chain.n], batch.surface_x, batch.surface_v, batch.surface_f, batch.p_kurcz)


def lengths_message(pl: PartLengths, muscle_names: Sequence[str] | None = None) -> JointState:
    msg = JointState()
    msg.name = pl.names(muscle_names)
    k = 3 * pl.count
    msg.position, msg.velocity, msg.effort = [0.0] * k, [0.0] * k, [0.0] * k
    return msg


def lengths_copies(msg: JointState, pl: PartLengths) -> tuple[tuple[Any, Any], ...]:
    """(destination, source) memoryview pairs filling ``msg`` (its own float arrays) from ``pl``."""
    return tuple((memoryview(getattr(msg, f)), float_view(getattr(pl, f))) for f in _FIELDS)


def any_lengths(chains: Sequence[Chain], names: Sequence[str]) -> bool:
    """Whether a group has a muscle with lengths (ParameterError for geometry it cannot split)."""
    return any([_checked(c, f"{nm}.form") for c, nm in zip(chains, names, strict=True)])


def group_lengths(chains: Sequence[Chain], batch: Any, names: Sequence[str],
                  frame_id: str) -> tuple[PartLengths, PreSerialized, tuple[tuple[Any, Any], ...]] | None:
    """A group's lengths (bound to the batch's outputs), its preserialized message and copies;
    None when no muscle has geometry."""
    keep = [i for i, c in enumerate(chains) if _checked(c, f"{names[i]}.form")]
    if not keep:
        return None
    pl = PartLengths(chains, batch.offsets, batch.surface_x, batch.surface_v, batch.surface_f, batch.p_kurcz, keep)
    msg = lengths_message(pl, names)
    msg.header.frame_id = frame_id
    ps = PreSerialized(msg, _FIELDS)
    return pl, ps, tuple((ps.views[f], float_view(getattr(pl, f))) for f in _FIELDS)
