"""Where a loop that falls behind drops to (``dropped_priority``) and the machine's idle share
it decides by (``IdleMeter``, on a /proc/stat of our own).  The module's other tests (the
requested priority, SCHED_FIFO for the process's threads, the CPU latency request) are in
tests/ros/engine/test_params.py, beside the parameters they read."""

from __future__ import annotations

import os

import pytest

from muscle_ros.ros.runtime.realtime import SATURATED_IDLE, IdleMeter, dropped_priority

_TICK_NS = 1e9 / os.sysconf("SC_CLK_TCK")


def _stat(idle_ticks: int, iowait_ticks: int, ncpu: int = 2) -> str:
    lines = [f"cpu  100 0 50 {idle_ticks} {iowait_ticks} 0 3 0 0 0"]
    lines += [f"cpu{i} 50 0 25 {idle_ticks // ncpu} {iowait_ticks // ncpu} 0 1 0 0 0" for i in range(ncpu)]
    return "\n".join(lines + ["intr 12345", "ctxt 999", "btime 1700000000"]) + "\n"


def test_a_loop_behind_on_a_machine_with_idle_cpu_stays_real_time_below_its_own_threads():
    # the executor and DDS threads run one below the loop (lift_executor_and_dds): two below is under them
    assert dropped_priority(20, 0.40) == 18
    assert dropped_priority(20, SATURATED_IDLE) == 18
    assert dropped_priority(3, 0.5) == 1
    # a saturated machine (no idle CPU), or one we cannot read: normal scheduling, as before
    assert dropped_priority(20, SATURATED_IDLE / 2) == 0
    assert dropped_priority(20, 0.0) == 0
    assert dropped_priority(20, None) == 0
    # no real-time priority left below the executor's
    assert dropped_priority(2, 0.5) == 0
    assert dropped_priority(1, 0.5) == 0


def test_idle_meter_reads_the_idle_share_of_all_cpus_since_its_oldest_sample(tmp_path):
    stat = tmp_path / "stat"
    stat.write_text(_stat(1000, 10))
    meter = IdleMeter(str(stat), every_s=0.25, keep=3)
    try:
        assert meter.ncpu == 2
        ms = 1_000_000
        assert meter.fraction(0) is None                      # no sample yet
        meter.poll(0)
        meter.poll(100 * ms)                                  # within every_s: not sampled
        assert meter.fraction(100 * ms) is None               # the oldest sample is too recent
        # 0.5 s later: 2 CPUs x 0.5 s = 1 s of CPU, of which idle + iowait grew by 0.3 s
        grown = round(0.3e9 / _TICK_NS)
        stat.write_text(_stat(1000 + grown - 5, 10 + 5))
        assert meter.fraction(500 * ms) == pytest.approx(grown * _TICK_NS / 1e9, rel=1e-9)
        # samples every 0.25 s, three kept: the window slides
        meter.poll(250 * ms)
        meter.poll(500 * ms)
        meter.poll(750 * ms)                                  # drops the sample of t = 0
        assert meter.fraction(1000 * ms) == pytest.approx(0.0)   # nothing grew since t = 250 ms
    finally:
        meter.close()


def test_idle_meter_without_proc_stat_knows_nothing(tmp_path):
    meter = IdleMeter(str(tmp_path / "missing"))
    meter.poll(0)
    assert meter.fraction(10**9) is None and meter.ncpu == 0
    assert dropped_priority(20, meter.fraction(10**9)) == 0
    meter.close()
