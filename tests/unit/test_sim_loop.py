"""The real-time loop helpers of pr_robot_sim.ros_io: absolute deadlines, skips, settings.

A stand-in executor (``spin_once`` sleeps for the timeout it is given) and context (``ok()``
until enough ticks ran; the loop asks it every ~50 ms) drive :func:`spin_periodic`; no DDS. The assertions are on
the deadline grid (exact integers), so a loaded machine that wakes the loop late makes ticks
late or skipped, never a failure.
"""

import time

import numpy as np

from pr_robot_sim import ros_io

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
