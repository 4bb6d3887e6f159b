"""The ``muscle_ros`` metadata record of a bag, for the node's own recording and for ``muscle-ros record``.

``node_record`` / ``group_record`` build the record a muscle node or group writes into its
bag (recording.node_record).  ``ParameterFetch`` gives ``muscle-ros record`` the same record
for a recording of a live node's topics: for every node publishing a recorded topic it asks
the node's parameter service (``<node>/get_parameters``, rcl_interfaces/srv/GetParameters)
for the muscle parameters; the first node that has them (a muscle node: ``form``, ``solver``,
``rate_hz``; a group: also ``muscles`` and ``<muscle>.<key>``) is validated with the nodes'
own parsers, its chain built, and the record written, so ``muscle-ros compare`` can
re-simulate the bag.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from ...model import Chain, make_stepper
from ...recording import BagWriter
from ...recording.node_record import METADATA_NAME, GroupRecord, MetaKey, NodeRecord
from ...recording.needs import needed_topics
from ..contract import APPLIED_NAMES, load_contract, load_group_contract
from ..errors import ParameterError
from ..engine.group_params import GroupParams, build_chains, parse_group
from ..engine.param_hints import is_ros_standard
from ..engine.params import NodeParams, build_chain, parse_params

__all__ = ["FETCHED_BY", "ParameterFetch", "group_record", "node_record"]

FETCHED_BY = "muscle-ros record (parameters fetched from the node's parameter service at record start)"
_REQUIRED = ("form", "solver", "rate_hz")                 # what makes a node a muscle node
_UNKNOWN = "_NODE_NAME_UNKNOWN_"                         # rmw's name for a node not yet discovered


def node_record(fqn: str, params: NodeParams, chain: Chain, model: dict[str, Any], contract_version: int) -> NodeRecord:
    """The record of a single muscle node ``fqn``."""
    return NodeRecord(node=fqn, parameters=params.as_ros(), chain=chain.to_dict(), model=model,
                      contract_version=contract_version)


def group_record(fqn: str, g: GroupParams, chains: Sequence[Chain], contract_version: int) -> GroupRecord:
    """The record of a group node ``fqn``: every muscle's chain, solver, drive, parameters."""
    muscles = [{"name": s.name, "chain": c.to_dict(), "solver": s.params.solver.value,
                "drive": s.params.drive.value, "parameters": s.params.as_ros()}
               for s, c in zip(g.muscles, chains, strict=True)]
    return GroupRecord(node=fqn, parameters=g.as_ros(), muscles=muscles, applied_columns=APPLIED_NAMES,
                       rate_hz=g.node.rate_hz, contract_version=contract_version)


def record_from_values(fqn: str, values: dict[str, Any]) -> NodeRecord | GroupRecord:
    """The record of node ``fqn`` from its parameter values (ParameterError if they do not parse)."""
    if "muscles" in values:
        g = parse_group(values)
        return group_record(fqn, g, build_chains(g), load_group_contract().version)
    p = parse_params(values)
    chain = build_chain(p)
    model = dict(make_stepper(chain, p.solver, p.rate_hz).description)
    return node_record(fqn, p, chain, model, load_contract().version)


@dataclass
class _Ask:
    fqn: str
    lister: Any                    # <node>/list_parameters client
    getter: Any                    # <node>/get_parameters client
    future: Any = None
    names: list[str] = field(default_factory=list)       # the node's parameters (ours) once listed
    stage: int = 0                 # 0: list its parameters; 1: get them; -1: done


class ParameterFetch:
    """Fetches the parameters of the muscle node behind the recorded topics; writes its record."""

    def __init__(self, node: Any, writer: BagWriter, log: Callable[[str], None], period_s: float = 0.1,
                 wanted: Sequence[str] = ()) -> None:
        """``wanted``: the topics being recorded (resolved), to say at once when compare's applied_input is not."""
        self.node = node
        self.wanted = tuple(wanted)
        self.writer = writer
        self._log = log
        self._asks: dict[str, _Ask] = {}
        self.record: NodeRecord | GroupRecord | None = None
        self.others: list[str] = []        # further muscle nodes behind the recorded topics
        self.problems: list[str] = []
        self._timer = node.create_timer(period_s, self.poll)

    def offer(self, topic: str) -> None:
        """A recorded topic: ask each node publishing it for its parameters (once per node)."""
        from rcl_interfaces.srv import GetParameters, ListParameters

        for info in self.node.get_publishers_info_by_topic(topic):
            if info.node_name == _UNKNOWN:       # its participant is not fully discovered yet
                continue
            fqn = f"{info.node_namespace.rstrip('/')}/{info.node_name}"
            if fqn in self._asks or fqn == self.node.get_fully_qualified_name():
                continue
            self._asks[fqn] = _Ask(fqn, self.node.create_client(ListParameters, f"{fqn}/list_parameters"),
                                   self.node.create_client(GetParameters, f"{fqn}/get_parameters"))

    def poll(self) -> None:
        """Progress the parameter requests (called by its timer).  rclpy's get_parameters service
        answers nothing at all when one name is not declared, so the names are listed first."""
        from rcl_interfaces.srv import GetParameters, ListParameters

        for ask in list(self._asks.values()):
            if ask.stage < 0:
                continue
            client = ask.lister if ask.stage == 0 else ask.getter
            if ask.future is None:
                if client.service_is_ready():
                    ask.future = client.call_async(ListParameters.Request() if ask.stage == 0
                                                   else GetParameters.Request(names=ask.names))
                continue
            if not ask.future.done():
                continue
            result = ask.future.result()
            ask.future = None
            if result is None:
                ask.stage = -1
            elif ask.stage == 0:
                ask.names = [n for n in result.result.names if not is_ros_standard(n)]
                ask.stage = 1 if all(k in ask.names for k in _REQUIRED) else -1   # else: not a muscle node
            else:
                ask.stage = -1
                self._take(ask, list(result.values))

    def _take(self, ask: _Ask, values: Sequence[Any]) -> None:
        from rcl_interfaces.msg import ParameterType
        from rclpy.parameter import parameter_value_to_python

        got = {name: parameter_value_to_python(v) for name, v in zip(ask.names, values, strict=False)
               if v.type != ParameterType.PARAMETER_NOT_SET}
        if self.record is not None:
            self.others.append(ask.fqn)
            self._log(f"the recorded topics also come from the muscle node {ask.fqn}; the bag's "
                      f"muscle_ros metadata describes {self.record.node} only")
            return
        try:
            record = record_from_values(ask.fqn, got)
        except ParameterError as exc:
            self.problems.append(f"{ask.fqn}: {exc}")
            self._log(f"cannot describe the muscle node {ask.fqn} in the bag: {exc}")
            return
        self.writer.add_metadata(METADATA_NAME, {**record.to_record(), MetaKey.SOURCE.value: FETCHED_BY})
        self.record = record
        kind = "muscle group" if isinstance(record, GroupRecord) else "muscle node"
        self._log(f"{kind} {ask.fqn}: its parameters are in the bag's muscle_ros metadata")
        applied = needed_topics(record.node, record.parameters, isinstance(record, GroupRecord))[0]
        if self.wanted and applied not in self.wanted:
            self._log(f"note: `muscle-ros compare` also needs {applied} (the inputs every tick used), which is not "
                      "among the recorded topics; add it to re-simulate this bag")

    def close(self) -> None:
        self._timer.cancel()
        for ask in self._asks.values():
            self.node.destroy_client(ask.lister)
            self.node.destroy_client(ask.getter)
