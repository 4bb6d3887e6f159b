"""Shared test set-up: a private IDE coefficient cache per test session, distinct DDS domain
ids, and the node-process + probe harness of the ROS tests."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import pytest

from domain_support import DomainAllocator

# Derive IDE coefficients afresh (into a throw-away cache) rather than trusting
# whatever a developer's ~/.cache holds.  Set before muscle_ros is imported.
os.environ.setdefault("MUSCLE_ROS_CACHE", tempfile.mkdtemp(prefix="muscle_ros_cache_"))

@pytest.fixture(autouse=True)
def _scheduling_restored() -> Iterator[None]:
    """A test that leaves the test process's main thread at SCHED_FIFO (a client run in-process
    without restoring) makes every later test's threads inherit it, and their busy waits starve
    the nodes under test: the test that did it fails here, the policy is put back."""
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    yield
    if os.sched_getscheduler(0) != policy:
        leaked = os.sched_getscheduler(0)
        os.sched_setscheduler(0, policy, param)
        pytest.fail(f"the test left the test process at scheduling policy {leaked} (was {policy})")


@pytest.fixture(scope="session")
def ide_cache_all_forms() -> None:
    """The IDE coefficients of every form in this session's cache, derived on every core at once
    (processes, before the tests that need them all; each form is otherwise derived once, serially,
    by whichever test asks first)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from model_support import derive_into_cache
    from muscle_ros.model import form, form_names

    names = sorted(form_names(), key=lambda n: -form(n).n)          # the longest first
    with ProcessPoolExecutor(max_workers=os.cpu_count() or 1, mp_context=multiprocessing.get_context("spawn")) as pool:
        assert sorted(pool.map(derive_into_cache, names)) == sorted(names)


@pytest.fixture(scope="session")
def domain_allocator() -> Iterator[DomainAllocator]:
    alloc = DomainAllocator()
    yield alloc
    alloc.release_all()


@pytest.fixture
def new_domain(domain_allocator: DomainAllocator) -> Iterator[Any]:
    """A factory: each call returns a fresh ROS_DOMAIN_ID, held until the test ends."""
    taken: list[int] = []

    def make() -> int:
        taken.append(domain_allocator.acquire())
        return taken[-1]

    yield make
    for d in taken:
        domain_allocator.release(d)


@pytest.fixture
def domain_id(new_domain: Any) -> int:
    """A ROS_DOMAIN_ID of this test alone."""
    return int(new_domain())


@pytest.fixture(scope="module")
def module_domain_id(domain_allocator: DomainAllocator) -> Iterator[int]:
    """A ROS_DOMAIN_ID for a module-scoped fixture (one node shared by the module's tests)."""
    d = domain_allocator.acquire()
    yield d
    domain_allocator.release(d)


class RosHarness:
    """Starts muscle node processes and probes for one test (or one module) and always ends
    them: probes closed first, then nodes stopped.  Each node's terminal output goes to a log
    file of its own, attached to the report of a failing test."""

    def __init__(self, log_dir: Path, new_domain: Any) -> None:
        self.log_dir = log_dir
        self._new_domain = new_domain
        self.nodes: list[Any] = []
        self.logs: list[Path] = []
        self._closers: list[Any] = []

    def domain(self) -> int:
        """A fresh domain id (held as long as this harness)."""
        return int(self._new_domain())

    def node(self, domain_id: int, ros_args: Iterable[str] = (), **kwargs: Any) -> Any:
        """A ``NodeProcess`` (same arguments); its output is logged to a file of this harness."""
        from muscle_ros.clients.probe import NodeProcess

        log = Path(kwargs.pop("log_path", None) or self.log_dir / f"node_{len(self.nodes)}.log")
        node = NodeProcess(domain_id, ros_args, log_path=str(log), **kwargs)
        self.nodes.append(node)
        self.logs.append(log)
        return node

    def probe(self, domain_id: int, **kwargs: Any) -> Any:
        """A ``Probe`` (same arguments), closed at the end."""
        from muscle_ros.clients.probe import Probe

        return self.closing(Probe(domain_id, **kwargs))

    def group_probe(self, domain_id: int, base: str, **kwargs: Any) -> Any:
        """A ``GroupProbe`` (same arguments), closed at the end."""
        from muscle_ros.clients.group_probe import GroupProbe

        return self.closing(GroupProbe(domain_id, base, **kwargs))

    def closing(self, obj: Any) -> Any:
        """Have ``obj.close()`` called at the end (before the nodes stop)."""
        self._closers.append(obj)
        return obj

    def output(self) -> str:
        """Every node's output so far (stopped or not)."""
        parts = []
        for node, log in zip(self.nodes, self.logs, strict=True):
            text = log.read_text(errors="replace") if log.exists() else node.output
            parts.append(f"--- {' '.join(node.argv[2:])}\n{text}")
        return "\n".join(parts)

    def close(self, timeout: float = 10.0, sig: int | None = None) -> list[int]:
        """Close the probes, stop the nodes (``sig``, default SIGINT; killed after ``timeout`` s):
        their exit codes."""
        errors: list[BaseException] = []
        for obj in reversed(self._closers):
            try:
                obj.close()
            except Exception as e:      # a failed close must not leave a node running
                errors.append(e)
        self._closers.clear()
        codes = [node.stop(sig, timeout=timeout) for node in self.nodes]
        if errors:
            raise errors[0]
        return codes


def _harness(request: pytest.FixtureRequest, log_dir: Path, new_domain: Any) -> Iterator[RosHarness]:
    h = RosHarness(log_dir, new_domain)
    request.node.stash[_HARNESS] = h
    try:
        yield h
    finally:
        h.close()


_HARNESS = pytest.StashKey[RosHarness]()


@pytest.fixture
def ros(request: pytest.FixtureRequest, tmp_path: Path, new_domain: Any) -> Iterator[RosHarness]:
    """A ``RosHarness`` for this test: ``ros.node(...)``, ``ros.probe(...)``, ``ros.group_probe(...)``."""
    yield from _harness(request, tmp_path, new_domain)


@pytest.fixture(scope="module")
def module_ros(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory,
               domain_allocator: DomainAllocator) -> Iterator[RosHarness]:
    """A ``RosHarness`` shared by a module's tests (for a module-scoped node)."""
    taken: list[int] = []

    def new_domain() -> int:
        taken.append(domain_allocator.acquire())
        return taken[-1]

    try:
        yield from _harness(request, tmp_path_factory.mktemp("ros"), new_domain)
    finally:
        for d in taken:
            domain_allocator.release(d)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]) -> Any:
    """A failing test that used a ``ros``/``module_ros`` harness shows the nodes' output."""
    report = yield
    if report.failed:
        seen = set()
        for node in item.listchain():
            h = node.stash.get(_HARNESS, None)
            if h is not None and id(h) not in seen and h.nodes:
                seen.add(id(h))
                report.sections.append((f"node output ({call.when})", h.output()))
    return report
