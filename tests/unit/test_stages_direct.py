"""
The direct path of the stage machine (issue 7): start_direct → AWAIT_PLAN → STAGE2 → HOLD → DONE.

A hand-made B-spline reference stands in for a plan (the planner is tested in
test_direct_planner.py); the forces are compared with the laws of eq. (13) and (21).
"""

from dataclasses import dataclass
import math

import numpy as np
from pr_robot_control.laws import ControlGains, stage1_force, stage2_force
from pr_robot_control.stages import Stage, TwoStageController, predict_held_state
from pr_robot_model.params import RobotParams
from pr_robot_planner.spline_trajectory import SplineTrajectory
import pytest

ROBOT = RobotParams()
GAINS = ControlGains(hold_s=2.0)
X0 = np.array([0.4, 0.9, 0.0, 0.0])
REF = SplineTrajectory(0.4, -0.2, 3.0, (0.5, 0.1, -0.6, -0.3))


@dataclass(frozen=True)
class FakePlan:
    success: bool
    reason: str
    reference: object
    q2_goal: float


def test_direct_move_goes_through_every_stage():
    ctl = TwoStageController(ROBOT, GAINS)
    ctl.start_direct(-0.2, 1.3, 5.0)
    assert ctl.stage is Stage.AWAIT_PLAN and ctl.direct
    assert not ctl.wants_plan()                 # no state measured yet
    with pytest.raises(RuntimeError):
        ctl.plan_request()
    assert ctl.force(5.0, X0) == 0.0            # nothing to hold before the first sample
    ctl.update(5.0, X0)
    assert ctl.wants_plan()
    req = ctl.plan_request()
    assert req.x_start == tuple(X0) and req.t_s == 5.0 and (req.q1d, req.q2d) == (-0.2, 1.3)
    assert (req.p2, req.d2) == (GAINS.p2, GAINS.d2)
    x = np.array([0.41, 0.9, 0.01, 0.0])
    # while waiting, q1 is held at the start position (not at the target)
    assert ctl.force(5.0, x) == pytest.approx(stage1_force(x, 0.4, GAINS, ROBOT), abs=0.0)
    assert Stage.STAGE1 not in ctl.stage_times
    assert ctl.accept_plan(FakePlan(True, '', REF, 1.3 + 2 * math.pi), 5.0)
    assert ctl.stage is Stage.STAGE2 and ctl.trajectory is REF
    assert ctl.q2_goal == pytest.approx(1.3 + 2 * math.pi)
    t = 6.25
    ctl.update(t, x)
    assert ctl.force(t, x) == pytest.approx(stage2_force(x, REF.sample(1.25), GAINS, ROBOT))
    assert ctl.stage2_end == pytest.approx(8.0)
    ctl.update(8.0, x)
    assert ctl.stage is Stage.HOLD
    assert ctl.force(8.0, x) == pytest.approx(stage1_force(x, -0.2, GAINS, ROBOT))
    progress = ctl.progress(8.0)
    assert progress.elapsed_s == pytest.approx(3.0) and 0.0 < progress.fraction < 1.0
    ctl.update(10.0, x)
    assert ctl.stage is Stage.DONE


def test_failed_direct_plan_holds_the_start_and_gives_the_reason():
    ctl = TwoStageController(ROBOT, GAINS)
    ctl.start_direct(-0.2, 1.3, 0.0, x=X0)
    assert ctl.wants_plan()
    assert not ctl.accept_plan(FakePlan(False, 'not reachable within max_effort_n=2 N', None,
                                        math.nan), 0.0)
    assert ctl.stage is Stage.FAILED and 'not reachable' in ctl.reason
    assert ctl.force(0.1, X0) == pytest.approx(stage1_force(X0, 0.4, GAINS, ROBOT))


def test_pending_direct_plan_and_lead_prediction_hold_the_start():
    ctl = TwoStageController(ROBOT, GAINS)
    x = np.array([0.4, 0.9, 0.0, 0.3])          # the link still turning
    ctl.start_direct(-0.2, 1.3, 0.0, x=x)
    req = ctl.plan_request(lead_s=0.5)
    expect = predict_held_state(x, 0.4, 0.5, GAINS, ROBOT)
    assert np.allclose(req.x_start, expect, atol=1e-15) and req.t_s == 0.5
    assert ctl.accept_trajectory(REF, 1.3, 0.5)
    assert ctl.plan_pending and ctl.stage is Stage.AWAIT_PLAN
    assert ctl.force(0.2, x) == pytest.approx(stage1_force(x, 0.4, GAINS, ROBOT))
    ctl.update(0.5, x)
    assert ctl.stage is Stage.STAGE2


def test_reference_ending_elsewhere_is_refused():
    ctl = TwoStageController(ROBOT, GAINS)
    ctl.start_direct(0.3, 1.3, 0.0, x=X0)
    with pytest.raises(ValueError):
        ctl.accept_trajectory(REF, 1.3, 0.0)    # REF ends at -0.2, the move is to 0.3


def test_paper_start_is_not_direct():
    ctl = TwoStageController(ROBOT, GAINS)
    ctl.start(0.4, 1.3, 0.0)
    ctl.update(0.0, X0)                          # at q1d and at rest: eq. (19) holds at once
    assert not ctl.direct and ctl.stage is Stage.AWAIT_PLAN
    assert ctl.plan_request().x_start == tuple(X0)
    assert ctl.force(0.0, X0) == pytest.approx(stage1_force(X0, 0.4, GAINS, ROBOT))
