"""The real-time loop helpers of pr_robot_runtime.ros_io: absolute deadlines, skips, settings.

A stand-in executor (``spin_once`` sleeps for the timeout it is given) and context (``ok()``
until enough ticks ran; the loop asks it every ~50 ms) drive :func:`spin_periodic`; no DDS.
The assertions are on the deadline grid (exact integers), so a loaded machine that wakes the loop late makes ticks
late or skipped, never a failure.
"""

import time

import numpy as np
from rosutil import process_state, wait_until

from pr_robot_runtime import ros_io

PERIOD_S = 0.002
PERIOD_NS = round(PERIOD_S * 1e9)


class _Executor:
    def __init__(self):
        self.calls = 0

    def spin_once(self, timeout_sec):
        self.calls += 1
        time.sleep(timeout_sec)


class _Context:
    def __init__(self, ticks, n):
        self.ticks, self.n = ticks, n

    def ok(self):
        return len(self.ticks) < self.n


def _grid(stats):
    """Deadline index of every tick: (deadline - first deadline) / period, as integers."""
    deadlines = np.array(stats.starts) - np.array(stats.late)
    offsets = deadlines - deadlines[0]
    assert np.all(offsets % PERIOD_NS == 0), 'deadlines off the t0 + k T grid (drift)'
    return offsets // PERIOD_NS


def test_ticks_land_on_absolute_deadlines_without_drift():
    ticks = []
    stats = ros_io.LoopStats()
    ex = _Executor()
    ros_io.spin_periodic(ex, PERIOD_S, lambda: ticks.append(time.monotonic_ns()),
                         _Context(ticks, 200), busy_wait_s=2e-4, stats=stats)
    k = _grid(stats)
    assert np.all(np.array(stats.late) >= 0), 'a tick ran before its deadline'
    assert np.all(np.diff(k) >= 1)
    # every deadline either got its tick or was counted as skipped (the count may also hold
    # deadlines skipped after the last tick)
    assert np.sum(np.diff(k) - 1) <= stats.skipped
    assert ex.calls >= len(ticks) // 2  # events were handled between the ticks
    s = stats.summary()
    assert s['n'] == len(ticks) >= 200 and s['period_ms']['p50'] >= PERIOD_S * 1e3 * 0.9


def test_a_late_tick_skips_the_missed_deadlines_instead_of_a_burst():
    ticks, ends = [], []
    stats = ros_io.LoopStats()

    def tick():
        ticks.append(time.monotonic_ns())
        if len(ticks) == 5:
            time.sleep(3.5 * PERIOD_S)  # overrun: deadlines 6, 7 and 8 pass meanwhile
        ends.append(time.monotonic_ns())

    ros_io.spin_periodic(_Executor(), PERIOD_S, tick, _Context(ticks, 10), busy_wait_s=2e-4,
                         stats=stats)
    k = _grid(stats)
    assert stats.skipped >= 2 and k[5] - k[4] >= 3
    assert np.sum(np.diff(k) - 1) <= stats.skipped
    # no burst: one late tick, for the latest deadline that passed during the overrun
    deadline_after = stats.starts[5] - stats.late[5]
    assert ends[4] - PERIOD_NS < deadline_after <= ends[4] + PERIOD_NS // 20


def test_refused_realtime_settings_are_reported_not_raised():
    applied, failed = ros_io.apply_realtime(priority=0, cpu=10 ** 6, lock_memory=False)
    assert applied == [] and len(failed) == 1 and 'CPU' in failed[0]


def test_idle_poll_spins_at_sched_idle_on_its_cpu_and_is_ended():
    import os

    cpu = min(os.sched_getaffinity(0))
    proc = ros_io.start_idle_poll(cpu)
    try:
        # the poller drops to SCHED_IDLE and pins itself once it runs
        assert wait_until(lambda: os.sched_getscheduler(proc.pid) == os.SCHED_IDLE, 10.0), \
            f'policy {os.sched_getscheduler(proc.pid)}'
        assert os.sched_getaffinity(proc.pid) == {cpu}
        assert proc.poll() is None, 'the poller must keep spinning'
    finally:
        ros_io._stop_process(proc)
    assert process_state(proc.pid) is None, 'the poller must be gone (and reaped) after the stop'


def test_idle_poll_dies_with_the_process_that_started_it():
    import os
    import signal
    import subprocess
    import sys

    cpu = min(os.sched_getaffinity(0))
    parent = subprocess.Popen(
        [sys.executable, '-c', 'import sys, time\n'
         'from pr_robot_runtime import ros_io\n'
         f'p = ros_io.start_idle_poll({cpu})\n'
         'print(p.pid, flush=True)\n'
         'time.sleep(60)\n'], stdout=subprocess.PIPE, text=True)
    try:
        poller = int(parent.stdout.readline())
        assert wait_until(lambda: os.sched_getscheduler(poller) == os.SCHED_IDLE, 10.0)
        os.kill(parent.pid, signal.SIGKILL)   # no clean-up code of the parent runs
        parent.wait(timeout=10)
        assert wait_until(lambda: process_state(poller) in (None, 'Z'), 10.0), \
            f'poller {poller} outlived its parent: state {process_state(poller)}'
    finally:
        if parent.poll() is None:
            parent.kill()


def test_idle_poll_needs_a_cpu_it_may_run_on():
    import os

    import pytest

    with pytest.raises(ValueError, match='cpu >= 0'):
        ros_io.start_idle_poll(-1)
    with pytest.raises(ValueError, match='not available'):
        ros_io.start_idle_poll(max(os.sched_getaffinity(0)) + 1)
