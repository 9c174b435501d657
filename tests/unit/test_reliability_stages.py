"""A stage that never ends: stage 1 with a plant that keeps q1 moving by millimetres.

The stage machine (pure core) must not wait forever: with ``stage1_timeout_s`` a stage 1 that
never meets eq. (19) ends FAILED with the measured miss as the reason, and the force is then
the stage-1 law holding q1 at q1d; without the timeout it keeps waiting (the old behaviour).
"""

import math

from pr_robot_control.laws import load_gains, stage1_force
from pr_robot_control.stages import Stage, TwoStageController
from pr_robot_model.params import load_robot
import pytest

Q1D, Q2D = 0.2, 0.5


def _oscillating(t):
    """q1 wobbling 2 mm around q1d (as a spinning link shakes a mismatched slider)."""
    return [Q1D + 2e-3 * math.sin(3.0 * t), 0.4 + 0.1 * t, 6e-3 * math.cos(3.0 * t), 0.1]


def _run(ctl, t_end, dt=0.01):
    t = 0.0
    while t <= t_end and ctl.stage is Stage.STAGE1:
        ctl.update(t, _oscillating(t))
        t += dt
    return t


def test_stage1_timeout_fails_the_goal_with_the_reason_and_holds_q1():
    robot, gains = load_robot(), load_gains()
    ctl = TwoStageController(robot, gains, stage1_timeout_s=5.0)
    ctl.start(Q1D, Q2D, 0.0)
    t = _run(ctl, 20.0)
    assert ctl.stage is Stage.FAILED
    assert 5.0 < t <= 5.0 + 0.03
    assert 'stage 1 did not end within 5 s' in ctl.reason and '|q1 - q1d|' in ctl.reason
    assert not ctl.wants_plan()
    x = _oscillating(t)
    assert ctl.force(t, x) == pytest.approx(stage1_force(x, Q1D, gains, robot))


def test_without_a_timeout_stage1_waits_and_a_bad_timeout_is_refused():
    ctl = TwoStageController(load_robot(), load_gains())
    ctl.start(Q1D, Q2D, 0.0)
    _run(ctl, 30.0)
    assert ctl.stage is Stage.STAGE1
    for bad in (0.0, -1.0, math.nan):
        with pytest.raises(ValueError):
            TwoStageController(load_robot(), load_gains(), stage1_timeout_s=bad)
