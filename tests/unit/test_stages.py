"""The stage machine of the two-stage controller (pure, no ROS): transitions, forces, outputs."""

from dataclasses import dataclass
import math

import numpy as np
from pr_robot_control.laws import ControlGains
from pr_robot_control.stages import Stage, TwoStageController, predict_held_state
from pr_robot_model.dynamics import rk4_step
from pr_robot_model.params import RobotParams
from pr_robot_planner.sech_trajectory import SechTrajectory
import pytest

from pr_robot_control import laws

ROBOT = RobotParams()
GAINS = ControlGains()
Q1D, Q2D = 0.1, 7 * math.pi / 6
SETTLED = np.array([Q1D + 1e-5, 3.39, -2e-5, 0.39])
MOVING = np.array([0.6, 1.0, -0.3, 0.2])


@dataclass
class StubPlan:
    """The part of the planner's result the controller uses."""

    success: bool = True
    reason: str = ''
    b1: float = 0.4
    b2: float = -0.35
    tm: float = 5.0
    tf: float = 11.0
    q2_goal: float = Q2D + 2 * math.pi

    def trajectory(self, q1d):
        return SechTrajectory(q1d, self.b1, self.b2, self.tm, self.tf)


def _to_stage2(t_switch=11.7, hold_s=2.0):
    ctl = TwoStageController(ROBOT, GAINS, hold_s=hold_s)
    ctl.start(Q1D, Q2D, 0.0)
    ctl.update(t_switch, SETTLED)
    assert ctl.accept_plan(StubPlan(), t_switch)
    return ctl


def test_stage_values_match_controller_status_constants():
    assert [(s.name, int(s)) for s in Stage] == [
        ('IDLE', 0), ('STAGE1', 1), ('AWAIT_PLAN', 2), ('STAGE2', 3), ('HOLD', 4), ('DONE', 5),
        ('FAILED', 6), ('SAFE', 7)]


def test_idle_gives_zero_force():
    ctl = TwoStageController(ROBOT, GAINS)
    assert ctl.stage is Stage.IDLE
    assert ctl.force(0.0, MOVING) == 0.0
    assert not ctl.wants_plan()
    with pytest.raises(RuntimeError):
        ctl.plan_request()


def test_full_sequence_of_transitions_and_forces():
    ctl = TwoStageController(ROBOT, GAINS, hold_s=2.0)
    ctl.start(Q1D, Q2D, 1.0)
    assert ctl.stage is Stage.STAGE1
    assert ctl.force(1.0, MOVING) == laws.stage1_force(MOVING, Q1D, GAINS, ROBOT)
    assert ctl.update(5.0, MOVING) is Stage.STAGE1 and not ctl.wants_plan()

    assert ctl.update(12.7, SETTLED) is Stage.AWAIT_PLAN
    assert ctl.wants_plan()
    req = ctl.plan_request()
    assert req.x_start == tuple(SETTLED) and req.t_s == 12.7
    assert (req.q1d, req.q2d, req.p2, req.d2) == (Q1D, Q2D, GAINS.p2, GAINS.d2)
    # While the plan is computed the stage-1 law keeps holding q1 at q1d.
    assert ctl.force(13.0, MOVING) == laws.stage1_force(MOVING, Q1D, GAINS, ROBOT)

    plan = StubPlan()
    assert ctl.accept_plan(plan, 13.0)   # t0 after the last update: pending until then
    assert ctl.stage is Stage.AWAIT_PLAN and ctl.plan_pending and not ctl.wants_plan()
    assert ctl.update(13.0, SETTLED) is Stage.STAGE2 and not ctl.plan_pending
    assert ctl.q2_goal == plan.q2_goal and ctl.stage2_end == pytest.approx(13.0 + plan.tf)
    traj = plan.trajectory(Q1D)
    for t in (13.0, 15.5, 20.0, 24.0):
        assert ctl.force(t, MOVING) == laws.stage2_force(MOVING, traj.sample(t - 13.0), GAINS,
                                                         ROBOT)
    assert ctl.update(23.99, MOVING) is Stage.STAGE2
    assert ctl.update(24.0, SETTLED) is Stage.HOLD
    assert ctl.force(24.5, MOVING) == laws.stage1_force(MOVING, Q1D, GAINS, ROBOT)
    assert ctl.update(25.9, SETTLED) is Stage.HOLD
    assert ctl.update(26.0, SETTLED) is Stage.DONE
    assert ctl.force(27.0, MOVING) == laws.stage1_force(MOVING, Q1D, GAINS, ROBOT)
    assert ctl.stage_times == {Stage.STAGE1: 1.0, Stage.AWAIT_PLAN: 12.7, Stage.STAGE2: 13.0,
                               Stage.HOLD: 24.0, Stage.DONE: 26.0}
    assert ctl.reason == ''


def test_force_never_changes_the_stage():
    ctl = _to_stage2()
    before = (ctl.stage, ctl.stage_times)
    for t in np.linspace(0.0, 100.0, 50):
        ctl.force(float(t), SETTLED)
    assert (ctl.stage, ctl.stage_times) == before


def test_zero_hold_goes_straight_to_done():
    ctl = _to_stage2(hold_s=0.0)
    assert ctl.update(ctl.stage2_end, SETTLED) is Stage.DONE
    assert Stage.HOLD in ctl.stage_times


def test_rejected_and_unsuccessful_plans_fail_and_hold():
    ctl = TwoStageController(ROBOT, GAINS)
    ctl.start(Q1D, Q2D, 0.0)
    ctl.update(11.0, SETTLED)
    assert not ctl.accept_plan(StubPlan(success=False, reason='not reachable within the '
                                        "planner's bounds"), 11.0)
    assert ctl.stage is Stage.FAILED and 'not reachable' in ctl.reason
    assert ctl.force(12.0, MOVING) == laws.stage1_force(MOVING, Q1D, GAINS, ROBOT)
    # A late plan after the failure is ignored.
    assert not ctl.accept_plan(StubPlan(), 12.0) and ctl.stage is Stage.FAILED

    ctl.start(Q1D, Q2D, 20.0)
    ctl.update(31.0, SETTLED)
    ctl.reject_plan('planner timed out')
    assert ctl.stage is Stage.FAILED and ctl.reason == 'planner timed out'


def test_plan_not_wanted_is_ignored():
    ctl = TwoStageController(ROBOT, GAINS)
    ctl.start(Q1D, Q2D, 0.0)
    assert not ctl.accept_plan(StubPlan(), 1.0)
    assert ctl.stage is Stage.STAGE1


def test_go_safe_zero_force_and_nonfinite_state():
    ctl = _to_stage2()
    ctl.go_safe('joint_states timed out')
    assert ctl.stage is Stage.SAFE and ctl.reason == 'joint_states timed out'
    assert ctl.force(15.0, MOVING) == 0.0
    ctl2 = TwoStageController(ROBOT, GAINS)
    ctl2.start(Q1D, Q2D, 0.0)
    assert ctl2.update(0.1, np.array([0.0, math.nan, 0.0, 0.0])) is Stage.SAFE
    assert 'non-finite' in ctl2.reason


def test_cancel_holds_the_last_measured_slider_position():
    ctl = _to_stage2()
    ctl.update(14.0, MOVING)
    ctl.cancel()
    assert ctl.stage is Stage.FAILED and ctl.reason == 'cancelled'
    assert ctl.hold_target == MOVING[0]
    assert ctl.force(14.1, MOVING) == laws.stage1_force(MOVING, MOVING[0], GAINS, ROBOT)
    assert ctl.stage_times[Stage.FAILED] == 14.0
    ctl.cancel()                        # cancelling a finished move changes nothing
    assert ctl.stage_times[Stage.FAILED] == 14.0


def test_start_preempts_and_validates():
    ctl = _to_stage2()
    ctl.start(-0.3, 0.3, 50.0)
    assert ctl.stage is Stage.STAGE1 and ctl.trajectory is None
    assert ctl.stage_times == {Stage.STAGE1: 50.0} and ctl.q1d == -0.3
    with pytest.raises(ValueError):
        ctl.start(math.nan, 0.3, 0.0)
    with pytest.raises(ValueError):
        TwoStageController(ROBOT, GAINS, hold_s=-1.0)


def test_accept_trajectory_must_end_at_q1d():
    ctl = TwoStageController(ROBOT, GAINS)
    ctl.start(Q1D, Q2D, 0.0)
    ctl.update(11.0, SETTLED)
    with pytest.raises(ValueError):
        ctl.accept_trajectory(SechTrajectory(0.5, 0.1, -0.1, 2.0, 4.0), Q2D, 11.0)
    assert ctl.accept_trajectory(SechTrajectory(Q1D, 0.1, -0.1, 2.0, 4.0), Q2D, 11.0)


def test_errors_against_the_current_reference():
    ctl = TwoStageController(ROBOT, GAINS)
    ctl.start(Q1D, Q2D, 0.0)
    ctl.update(3.0, MOVING)
    assert ctl.errors(MOVING) == pytest.approx(
        (MOVING[0] - Q1D, MOVING[1] - Q2D, MOVING[2], MOVING[3]))
    ctl = _to_stage2(t_switch=10.0)
    pos, vel, _ = StubPlan().trajectory(Q1D).sample(4.0)
    assert ctl.errors(MOVING, 14.0) == pytest.approx(
        (MOVING[0] - pos, MOVING[1] - StubPlan().q2_goal, MOVING[2] - vel, MOVING[3]))


def test_progress():
    ctl = TwoStageController(ROBOT, GAINS, hold_s=4.0)
    ctl.start(Q1D, Q2D, 2.0)
    p = ctl.progress(5.0)
    assert (p.stage, p.elapsed_s, p.fraction) == (Stage.STAGE1, 3.0, 0.0)
    assert math.isnan(p.remaining_s)
    ctl.update(12.0, SETTLED)
    ctl.accept_plan(StubPlan(tf=11.0), 12.0)        # DONE due at 12 + 11 + 4 = 27
    p = ctl.progress(19.5)
    assert p.fraction == pytest.approx(0.5) and p.remaining_s == pytest.approx(7.5)
    assert p.stage_elapsed_s == pytest.approx(7.5)
    ctl.update(23.0, SETTLED)
    ctl.update(27.0, SETTLED)
    p = ctl.progress(27.0)
    assert (p.stage, p.fraction, p.remaining_s) == (Stage.DONE, 1.0, 0.0)


def test_predicted_state_matches_holding_simulation():
    """predict_held_state = the stage-1 hold integrated step by step (the link coasts)."""
    x = np.array([Q1D + 4e-5, 3.39, -3e-5, 0.39])
    pred = predict_held_state(x, Q1D, 0.37, GAINS, ROBOT)
    xs = x.copy()
    for k in range(370):
        xs = rk4_step(xs, k * 1e-3, 1e-3, lambda t, y: laws.stage1_force(y, Q1D, GAINS, ROBOT),
                      ROBOT)
    assert pred == pytest.approx(xs, abs=1e-12)
    assert pred[1] == pytest.approx(3.39 + 0.39 * 0.37, abs=1e-4)   # the link coasts


def test_plan_request_with_lead_and_pending_plan():
    ctl = TwoStageController(ROBOT, GAINS, hold_s=1.0)
    ctl.start(Q1D, Q2D, 0.0)
    ctl.update(11.7, SETTLED)
    now = ctl.plan_request()
    ahead = ctl.plan_request(lead_s=0.25)
    assert now.x_start == tuple(SETTLED) and now.t_s == 11.7
    assert ahead.t_s == pytest.approx(11.95)
    assert ahead.x_start == pytest.approx(tuple(predict_held_state(SETTLED, Q1D, 0.25, GAINS,
                                                                   ROBOT)))
    with pytest.raises(ValueError):
        ctl.plan_request(lead_s=-1.0)
    # The plan arrives at 11.8 for a start at 11.95: pending, q1 still held at q1d.
    ctl.update(11.8, SETTLED)
    assert ctl.accept_plan(StubPlan(), ahead.t_s)
    assert ctl.stage is Stage.AWAIT_PLAN and ctl.plan_pending and not ctl.wants_plan()
    assert not ctl.accept_plan(StubPlan(b1=0.1), ahead.t_s)        # only one plan
    assert ctl.force(11.9, MOVING) == laws.stage1_force(MOVING, Q1D, GAINS, ROBOT)
    assert ctl.update(11.9, SETTLED) is Stage.AWAIT_PLAN
    assert ctl.update(11.95, SETTLED) is Stage.STAGE2
    assert ctl.stage_times[Stage.STAGE2] == pytest.approx(11.95)
    assert ctl.stage2_end == pytest.approx(11.95 + StubPlan().tf)
    traj = StubPlan().trajectory(Q1D)
    assert ctl.force(13.0, MOVING) == laws.stage2_force(MOVING, traj.sample(13.0 - 11.95),
                                                        GAINS, ROBOT)


def test_late_plan_starts_with_the_clock_running():
    ctl = TwoStageController(ROBOT, GAINS)
    ctl.start(Q1D, Q2D, 0.0)
    ctl.update(11.7, SETTLED)
    ctl.update(12.0, SETTLED)
    assert ctl.accept_plan(StubPlan(), 11.9)
    assert ctl.stage is Stage.STAGE2 and ctl.plan_t0 == 11.9
