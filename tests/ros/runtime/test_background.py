"""Background work in the loop's slack: a Job steps only while the next deadline is far enough
away, and once it has waited too long, one step a batch whatever the slack (no DDS)."""

from __future__ import annotations

from typing import Any

from muscle_ros.ros.runtime.background import SLACK_NEED_NS, Job, Steps, drain


def counted(n: int, log: list[int]) -> Steps[str]:
    for k in range(n):
        log.append(k)
        yield
    return f"{n} steps"


class Clock:
    """now() advances by ``cost`` ns per call: each step costs time."""

    def __init__(self, t: int, cost: int) -> None:
        self.t, self.cost = t, cost

    def __call__(self) -> int:
        self.t += self.cost
        return self.t


def test_steps_run_only_while_the_next_deadline_leaves_the_slack_needed():
    log: list[int] = []
    results: list[Any] = []
    job = Job(counted(10, log), results.append, since_ns=0)
    clock = Clock(0, 100_000)                                 # 0.1 ms per look at the clock
    deadline = 1_000_000
    assert not job.run(clock, deadline)
    # the first look (0.1 ms) is the patience check; then a step at each look from 0.2 ms while
    # >= 0.25 ms is left before the deadline: 0.2 .. 0.7 ms, six steps
    assert log == list(range(6)) and not results
    assert not job.run(Clock(deadline - SLACK_NEED_NS + 1, 0), deadline)   # too close: nothing
    assert len(log) == 6
    assert job.run(Clock(0, 0), deadline)                     # plenty of slack: to the end
    assert log == list(range(10)) and results == ["10 steps"]


def test_a_job_that_waited_its_patience_gets_one_step_per_batch_without_slack():
    log: list[int] = []
    results: list[Any] = []
    job = Job(counted(3, log), results.append, since_ns=0)
    late = Clock(10**9, 0)                                    # 1 s after submission, deadline passed
    for expected in (1, 2, 3):
        assert not job.run(late, deadline_ns=0, patience_ns=5 * 10**8)
        assert len(log) == expected                           # one step per call, not more
    assert job.run(late, deadline_ns=0, patience_ns=5 * 10**8) and results == ["3 steps"]


def test_drain_runs_every_step_and_returns_the_result():
    log: list[int] = []
    assert drain(counted(4, log)) == "4 steps" and log == [0, 1, 2, 3]
