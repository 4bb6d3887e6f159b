"""The node's fixed-rate loops.  Each calls ``tick(stamp_ns)`` once per grid tick.

THREAD (default): a dedicated thread sleeps to absolute deadlines of the
monotonic clock (timer slack set to 1 ns; optional SCHED_FIFO), the executor
thread only handles inputs, services and diagnostics.  Stamps are the ROS
(system) time of each deadline.

TIMER / EVENTS: an rclpy timer on the node's ROS clock under a
SingleThreadedExecutor / the EventsExecutor; the tick runs in the executor.
With ``use_sim_time`` the node always uses an rclpy timer (ticks follow
/clock) — a wall-clock thread cannot follow simulated time.

Sim time: the grid is on sim time, one tick per period of sim time however fast
or slow /clock runs: a /clock step of several periods runs all its ticks back
to back (up to ``clocks.SIM_CATCH_UP_S`` of sim time, beyond that the oldest are
skipped and counted, as a late wake-up on wall time).  No /clock yet: no tick
(the clock reads 0).  A /clock that jumps back re-anchors the grid at the new
time (``clock_rebases``; the node logs it and records it) and the model state
carries on.  Each tick is recorded in ``TickStats`` at its sim deadline (on sim
time a tick is exactly on time by construction) with its wall-clock work.

In every loop the shared ``Scheduler`` decides how many ticks are due, so a
late wake-up is caught up tick by tick (up to ``max_catch_up``) or counted as
skipped ticks; ``TickStats`` records lateness, period and work of every tick.
"""

from __future__ import annotations

import ctypes
import os
import sys
import threading
import time
from enum import IntEnum
from typing import Any, Callable

from rclpy.executors import Executor, SingleThreadedExecutor

from ..engine.clocks import SIM_CATCH_UP_S, ClockJump, ClockWatch
from ..engine.params import LoopKind, NodeParams, RtAuto
from .background import Job, Steps, drain
from .realtime import (CpuLatencyRequest, IdleMeter, dropped_priority, lift_executor_and_dds, requested_priority,
                       set_fifo)
from .timing import Scheduler, TickStats

__all__ = ["TickLoop", "ThreadLoop", "TimerLoop", "executor_for", "make_loop", "runs_in_thread"]

Tick = Callable[[int], None]
_PR_SET_TIMERSLACK = 29
# A loop thread that is behind never sleeps, and at SCHED_FIFO nothing of lower priority
# runs beside it: not its own executor (which handles SIGINT/SIGTERM and diagnostics), not
# the launcher or a shell on a machine with fewer cores than saturated nodes.  So a wake-up
# that finds the next deadline already past still sleeps before ticking: BEHIND_PAUSE_S, or
# BEHIND_SHARE of the previous batch's work if longer (so lower priorities keep ~10 % of a
# core however long the ticks take under load).
BEHIND_PAUSE_S = 50e-6
BEHIND_SHARE = 0.1
# With more saturated real-time loops than cores those pauses rarely line up, so a loop
# thread that has been behind for SATURATED_S gives up its priority until it has kept up again
# for RECOVERED_S: a rate this machine cannot hold gains nothing from it, and SIGINT/SIGTERM
# must still reach the executor.  It drops to ``realtime.dropped_priority``: two below its own,
# under its executor and DDS threads, while the machine has idle CPU; normal scheduling only
# when the machine had none over the stretch (then normal threads may be starving).
# Dropped, the loop is below other real-time threads, which can keep it behind for good after an
# overload that has passed (seen with `bench-node --group 700 --all-inputs` when the drop went to
# normal scheduling: no run that dropped kept up for RECOVERED_S again, 540-900 Hz to the end).
# So a dropped loop also retakes SCHED_FIFO after RETRY_S whatever it does, to see: if it is behind again for
# SATURATED_S it drops again and waits twice as long before the next try (at most RETRY_MAX_S),
# so a rate that cannot be held keeps real-time priority for ~SATURATED_S in RETRY_MAX_S.
SATURATED_S = 0.5
RECOVERED_S = 2.0
RETRY_S = 2.0
RETRY_MAX_S = 60.0


class PriorityChange(IntEnum):
    """What ``SaturationGuard.update`` asks of the loop thread (KEEP is false)."""

    KEEP = 0
    DROP = -1            # behind for SATURATED_S: normal scheduling
    RETAKE = 1           # dropped and kept up for RECOVERED_S: SCHED_FIFO again
    RETRY = 2            # dropped for the retry time: SCHED_FIFO again, to see whether it keeps up


class SaturationGuard:
    """Pure: when a real-time loop thread should drop or retake its priority (``PriorityChange``)."""

    def __init__(self, saturated_s: float = SATURATED_S, recovered_s: float = RECOVERED_S,
                 retry_s: float = RETRY_S, retry_max_s: float = RETRY_MAX_S) -> None:
        self.saturated_ns = int(saturated_s * 1e9)
        self.recovered_ns = int(recovered_s * 1e9)
        self.first_retry_ns = int(retry_s * 1e9)
        self.retry_max_ns = int(retry_max_s * 1e9)
        self.retry_ns = self.first_retry_ns   # the wait of the next try, once dropped
        self.demoted = False
        self._since = 0                  # start of the current behind (or, demoted, keeping-up) stretch
        self._dropped_at = 0
        self._tried_at = 0               # when a try retook the priority (0: not on a try)

    def update(self, now_ns: int, behind: bool) -> PriorityChange:
        if self.demoted and now_ns - self._dropped_at >= self.retry_ns:
            self.demoted, self._since, self._tried_at = False, 0, now_ns
            return PriorityChange.RETRY
        if self.demoted == behind:       # demoted and still behind, or real-time and keeping up
            self._since = 0
            if self._tried_at and now_ns - self._tried_at >= self.saturated_ns + self.recovered_ns:
                self._tried_at, self.retry_ns = 0, self.first_retry_ns     # the try held: start afresh
            return PriorityChange.KEEP
        if not self._since:
            self._since = now_ns
            return PriorityChange.KEEP
        if now_ns - self._since < (self.recovered_ns if self.demoted else self.saturated_ns):
            return PriorityChange.KEEP
        self._since = 0
        self.demoted = not self.demoted
        if not self.demoted:             # kept up while dropped
            self._tried_at, self.retry_ns = 0, self.first_retry_ns
            return PriorityChange.RETAKE
        if self._tried_at:               # a try that fell behind again: wait longer next time
            self.retry_ns = min(2 * self.retry_ns, self.retry_max_ns)
        self._dropped_at, self._tried_at = now_ns, 0
        return PriorityChange.DROP


def _set_timer_slack_ns(ns: int) -> bool:
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return int(libc.prctl(_PR_SET_TIMERSLACK, ctypes.c_ulong(ns), 0, 0, 0)) == 0
    except (OSError, AttributeError):
        return False


class TickLoop:
    kind: LoopKind

    def __init__(self, node: Any, params: NodeParams, tick: Tick, sim_time: bool = False) -> None:
        self.node = node
        self.params = params
        self.tick = tick
        self.scheduler = Scheduler(params.rate_hz, 0, params.max_catch_up)
        self.stats = TickStats(self.scheduler.period_ns, capacity=max(4096, int(4 * params.rate_hz)))
        self.error: BaseException | None = None
        self.realtime_priority = 0
        self.demoted_count = 0            # times the saturated loop gave up SCHED_FIFO (ThreadLoop)
        self.cpu_latency_us = -1          # the CPU latency request held (-1 = none)
        self.on_fail: Callable[[], None] | None = None   # how a failed tick stops the process
        self.sim_time = sim_time
        self.clock = ClockWatch(sim_time)
        self.on_clock_jump: Callable[[ClockJump], None] | None = None   # /clock went back (after the re-anchor)

    def make_executor(self) -> Executor:
        return executor_for(self.kind)

    def submit(self, steps: Steps[Any], done: Callable[[Any], None]) -> bool:
        """Background work (``background``): here, where ticks run in the executor, all at once
        now; False if it was not taken (work still pending)."""
        done(drain(steps))
        return True

    def start(self) -> None:
        """Start ticking; after ``stop()`` this resumes on the same grid and state."""
        raise NotImplementedError

    def stop(self) -> None:
        raise NotImplementedError

    def _fail(self, exc: BaseException) -> None:
        if not self.node.context.ok():      # shutting down (SIGINT/SIGTERM): publishing stops, not an error
            return
        self.error = exc
        self.node.get_logger().fatal(f"tick failed: {exc!r}; shutting down")
        if self.on_fail is not None:     # node.main: an ordered stop from the main thread
            self.on_fail()
        else:                            # embedded in someone else's spin
            self.node.context.try_shutdown()


class ThreadLoop(TickLoop):
    kind = LoopKind.THREAD

    def __init__(self, node: Any, params: NodeParams, tick: Tick) -> None:
        super().__init__(node, params, tick)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="muscle-loop", daemon=True)
        self._offset_ns = 0
        self._want_priority = -1          # not decided yet (the first start decides)
        self._latency: CpuLatencyRequest | None = None
        self._job: Job | None = None      # background work, stepped in the slack after ticks

    def start(self) -> None:
        if self._thread.is_alive():
            return
        if self._want_priority < 0:
            self._decide_priority()
        self._request_latency()
        mono = time.monotonic_ns()
        ros = self.node.get_clock().now().nanoseconds
        self._offset_ns = ros - mono                      # ROS (system) time = monotonic + offset
        self.scheduler.resume_at(mono + self.scheduler.period_ns)   # next tick one period from now
        if self._thread.ident is not None:                # a resume: a fresh thread
            self._thread = threading.Thread(target=self._run, name="muscle-loop", daemon=True)
        self._stop.clear()
        self._thread.start()

    def _decide_priority(self) -> None:
        # The executor thread runs Python between waits; a waiting loop thread gets the GIL
        # only after the switch interval (default 5 ms).  Keep it well below one period.
        sys.setswitchinterval(min(sys.getswitchinterval(), float(os.environ.get("MUSCLE_ROS_SWITCH_S", "0.00005"))))
        log = self.node.get_logger()
        want = requested_priority(self.params)
        if want > 0:
            # The executor thread (this one) takes the GIL for each input callback and the DDS
            # threads deliver inputs and acknowledgements; at normal priority either can be
            # preempted while holding the GIL or a writer's lock and stall the real-time loop
            # thread (priority inversion).  Run them just below the loop thread.
            setup = lift_executor_and_dds(want)
            if setup.refused:
                auto = isinstance(self.params.realtime_priority, RtAuto)
                msg = (f"realtime_priority {'auto' if auto else want}: SCHED_FIFO not permitted "
                       f"({setup.refused}); running with normal scheduling")
                (log.info if auto else log.warning)(msg)
                want = 0
        self._want_priority = want

    def _request_latency(self) -> None:
        log = self.node.get_logger()
        latency = self.params.cpu_dma_latency_us
        auto_latency = isinstance(latency, RtAuto)
        us = (0 if self._want_priority > 0 else -1) if isinstance(latency, RtAuto) else latency
        if us >= 0:
            self._latency = CpuLatencyRequest(us)
            if self._latency.error:
                (log.info if auto_latency else log.warning)(
                    f"cpu_dma_latency_us {'auto' if auto_latency else us}: {self._latency.error}; "
                    "CPU idle states unchanged")
            self.cpu_latency_us = us if self._latency.active else -1

    def submit(self, steps: Steps[Any], done: Callable[[Any], None]) -> bool:
        """Background work, run by the loop thread in steps after its ticks while the next deadline
        is far enough away (``background.Job.run``); with no loop thread running, all at once now.
        False (not taken) while earlier work is still pending."""
        if not self._thread.is_alive():
            return super().submit(steps, done)
        if self._job is not None:
            return False
        self._job = Job(steps, done, time.monotonic_ns())
        return True

    def _background(self, job: Job) -> None:
        try:
            ended = job.run(time.monotonic_ns, self.scheduler.next_deadline())
        except Exception as exc:  # noqa: BLE001 - background work must not stop the ticks
            ended = True
            self.node.get_logger().error(f"background work failed: {exc!r}; dropped", throttle_duration_sec=1.0)
        if ended:
            self._job = None

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        self._job = None                  # pending background work is dropped with the loop
        self.stats.pause()
        if self._latency is not None:
            self._latency.close()
            self._latency = None
            self.cpu_latency_us = -1

    def _change_priority(self, change: PriorityChange, prio: int, guard: SaturationGuard,
                         idle: float | None) -> None:
        """Loop thread: drop the priority while saturated (``idle``: the machine's idle CPU share
        over the stretch), take it back once keeping up or to try again."""
        log = self.node.get_logger()
        try:
            if change is PriorityChange.DROP:
                target = dropped_priority(prio, idle)
                idle_text = "unknown" if idle is None else f"{100 * idle:.0f} %"
                if target:
                    set_fifo(0, target)
                    what = (f"to SCHED_FIFO {target}, below this node's executor and DDS threads and above "
                            f"lower real-time priorities such as a controller's (machine CPU idle {idle_text})")
                else:
                    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
                    what = (f"to normal scheduling: the machine had no idle CPU ({idle_text}), and real-time "
                            "priority would starve every other thread")
                self.demoted_count += 1
                log.warning(f"loop behind for {SATURATED_S:g} s: SCHED_FIFO {prio} dropped {what}; "
                            f"tried again in {guard.retry_ns / 1e9:g} s")
            else:
                set_fifo(0, prio)
                if change is PriorityChange.RETAKE:
                    log.info(f"loop kept up for {RECOVERED_S:g} s: SCHED_FIFO {prio} again")
                else:
                    log.info(f"loop: SCHED_FIFO {prio} again after {guard.retry_ns / 1e9:g} s without it, "
                             "to see whether the overload has passed")
        except OSError as exc:
            log.error(f"loop priority change refused: {exc}")

    def _run(self) -> None:
        _set_timer_slack_ns(1)
        prio = self._want_priority
        if prio > 0:
            try:
                set_fifo(0, prio)
                self.realtime_priority = prio
            except (OSError, AttributeError) as exc:
                self.node.get_logger().warning(f"realtime_priority {prio}: SCHED_FIFO refused ({exc}); "
                                               "running with normal scheduling")
        sched, stats, tick, offset = self.scheduler, self.stats, self.tick, self._offset_ns
        mono = time.monotonic_ns
        sleep = time.sleep
        stop = self._stop
        batch_ns = 0
        guard = SaturationGuard()
        meter = IdleMeter() if prio > 0 else None
        try:
            while not stop.is_set():
                now = mono()
                wait = sched.next_deadline() - now
                if meter is not None and self.realtime_priority:
                    meter.poll(now)
                    if change := guard.update(now, wait <= 0):
                        idle = meter.fraction(now) if change is PriorityChange.DROP else None
                        self._change_priority(change, prio, guard, idle)
                sleep(wait * 1e-9 if wait > 0 else max(BEHIND_PAUSE_S, BEHIND_SHARE * 1e-9 * batch_ns))
                batch_start = mono()
                due = sched.due(batch_start)
                for k in range(due.first_index, due.first_index + due.run):
                    deadline = sched.deadline(k)
                    start = mono()
                    tick(deadline + offset)
                    stats.record(deadline, start, mono())
                batch_ns = mono() - batch_start
                job = self._job
                if job is not None:
                    self._background(job)
        except BaseException as exc:  # noqa: BLE001 - report and stop the node
            self._fail(exc)
        finally:
            if meter is not None:
                meter.close()


class TimerLoop(TickLoop):
    """An rclpy timer on the node's clock (ROS time, or /clock with use_sim_time)."""

    def __init__(self, node: Any, params: NodeParams, tick: Tick, kind: LoopKind, sim_time: bool = False) -> None:
        super().__init__(node, params, tick, sim_time)
        self.kind = kind
        self._timer: Any = None
        self._started = False
        self._jump_handle: Any = None
        if sim_time:
            sched = self.scheduler
            sched.max_catch_up = max(params.max_catch_up, int(SIM_CATCH_UP_S * params.rate_hz))
            self._jump_handle = self._watch_clock()

    def _watch_clock(self) -> Any:
        """Every /clock change (rclpy's TimeSource sets the clock in the executor, which also runs
        the timer): the watch's step size; a backward jump re-anchors the grid at the next call."""
        from rclpy.clock import JumpThreshold
        from rclpy.duration import Duration

        clock = self.node.get_clock()
        threshold = JumpThreshold(min_forward=Duration(nanoseconds=1), min_backward=Duration(nanoseconds=-1),
                                  on_clock_change=False)

        def after(jump: Any) -> None:
            now = clock.now().nanoseconds
            back = self.clock.changed(now - jump.delta.nanoseconds, now)
            if back is None:
                return
            self.scheduler.rebases += 1
            self._started = False              # the next timer call anchors the grid at the new time
            if self.on_clock_jump is not None:
                self.on_clock_jump(back)

        return clock.create_jump_callback(threshold, post_callback=after)

    def start(self) -> None:
        self._started = False                 # (re-)anchor the grid at the first timer call
        if self._timer is None:
            self._timer = self.node.create_timer(1.0 / self.params.rate_hz, self._on_timer)
        else:
            self._timer.reset()

    def stop(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
        self.stats.pause()

    def _on_timer(self) -> None:
        clock = self.node.get_clock()
        now = clock.now().nanoseconds
        sched = self.scheduler
        if not self._started:
            self._started = True
            # half a period of phase margin: a timer firing a little early or late still
            # finds exactly one tick due (no flapping between 0 and 2)
            sched.resume_at(now - sched.period_ns // 2)
        try:
            due = sched.due(now)
            if self.sim_time:            # on sim time: each tick at its deadline, its work on the steady clock
                mono = time.monotonic_ns
                for k in range(due.first_index, due.first_index + due.run):
                    deadline = sched.deadline(k)
                    start = mono()
                    self.tick(deadline)
                    self.stats.record(deadline, deadline, deadline + mono() - start)
                return
            for k in range(due.first_index, due.first_index + due.run):
                deadline = sched.deadline(k)
                start = clock.now().nanoseconds
                self.tick(deadline)
                self.stats.record(deadline, start, clock.now().nanoseconds)
        except Exception as exc:  # noqa: BLE001 - report and stop the node
            self._fail(exc)


def executor_for(kind: LoopKind) -> Executor:
    """The executor a node with loop ``kind`` spins in (the EventsExecutor for EVENTS)."""
    if kind is LoopKind.EVENTS:
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    return SingleThreadedExecutor()


def runs_in_thread(params: NodeParams, sim_time: bool) -> bool:
    """Whether ticks run on the dedicated loop thread (else in the executor, on an rclpy timer)."""
    return params.loop is LoopKind.THREAD and not sim_time


def make_loop(node: Any, params: NodeParams, sim_time: bool, tick: Tick) -> TickLoop:
    if runs_in_thread(params, sim_time):
        return ThreadLoop(node, params, tick)
    if params.loop is LoopKind.THREAD:
        return TimerLoop(node, params, tick, LoopKind.TIMER, sim_time)
    return TimerLoop(node, params, tick, params.loop, sim_time)
