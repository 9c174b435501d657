"""
Closed-loop direct moves and the stage-2 fallback (issue 13), through the offline run.

* :func:`pr_robot_planner.spline_replan.refine_spline` changes only the control points that act
  after the swap (the reference before it is the same to the last bit) and lands the
  predicted end-of-hold state;
* case 2 ``min_time`` with a 5 % heavier link (the issue's example, open loop 0.33 rad off at
  the end of the hold) arrives within 1e-3 on all four errors in the corrected mode, with the
  force within the 2 N bound; the paper mode (open loop) still misses;
* where the sech planner finds nothing within 2 N (case 2), the corrected mode's stage 2 runs
  a direct plan from the switch state and says so (``family`` 'bspline5').
"""

from dataclasses import replace
import numpy as np
from pr_robot_control.correction import CorrectionParams
from pr_robot_control.laws import ControlGains
from pr_robot_control.offline import simulate
from pr_robot_control.stages import Stage
from pr_robot_model.params import load_cases, RobotParams
from pr_robot_planner.de_planner import load_planner_params
from pr_robot_planner.direct_planner import load_direct_params, plan_direct
from pr_robot_planner.spline_replan import free_points, refine_spline, shoot_spline
import pytest

ROBOT = RobotParams()
BOUND = 2.0
GAINS = ControlGains(max_effort=BOUND)
CASE2 = load_cases()['case2']
CORRECTED = CorrectionParams(mode='corrected')


def _arrived(summary):
    return all(abs(v) <= 1e-3 for v in summary['arrival']['error'].values())


def test_refine_spline_keeps_the_past_and_lands():
    plan = plan_direct(CASE2['x0'], *CASE2['target'], objective='min_time', robot=ROBOT,
                       params=load_direct_params(), max_effort_n=1.9, control_period_s=1e-3)
    assert plan.success, plan.reason
    ref = plan.reference
    # the measured state 1 s in, 2 mrad and 5 mrad/s off the nominal prediction
    t = 1.0
    idx = free_points(ref, t)
    assert 2 <= idx.size < len(ref.free)
    # the kernel's prediction from the start agrees with the plan (nominal: it lands)
    ends = shoot_spline(ref, CASE2['x0'], 0.0, [np.array(ref.free)[idx]], idx, ROBOT,
                        1.0, 1.8, 1.0, 1.8, BOUND, 1e-3)
    assert abs(ends[0, 1] - plan.q2_goal) < 1e-5 and ends[0, 8] <= 1.9 * 1.001
    x = _state_at(ref, t) + np.array([0.0, 2e-3, 0.0, 5e-3])
    res = refine_spline(ref, x, t, plan.q2_goal, ROBOT, 1.0, 1.8, 1.0, 1.8, hold_s=10.0,
                        max_effort=BOUND, period=1e-3, max_iter=8)
    assert res.k_before > 1e-3             # off by more than the tolerance before
    assert res.improved and res.k < 1e-5   # predicted end-of-hold miss after
    assert res.peak <= BOUND * 1.02
    new = res.trajectory
    before = np.linspace(0.0, t, 201)
    after = np.linspace(t + 0.2, ref.tf, 50)
    for a, b in zip(ref.sample_array(before), new.sample_array(before)):
        assert np.array_equal(a, b) or np.max(np.abs(a - b)) < 1e-12
    assert np.max(np.abs(ref.sample_array(after)[0] - new.sample_array(after)[0])) > 1e-5
    keep = np.setdiff1d(np.arange(len(ref.free)), idx)
    assert np.array_equal(np.array(ref.free)[keep], np.array(new.free)[keep])


def _state_at(ref, t):
    """Nominal state of the sampled loop at time t along ``ref`` (offline run, 1 ms)."""
    from pr_robot_model.dynamics import rk4_step
    from pr_robot_control.laws import stage2_force
    x = np.array(CASE2['x0'], dtype=float)
    for k in range(int(round(t / 1e-3))):
        tau = stage2_force(x, ref.sample(k * 1e-3), GAINS, ROBOT)
        x = rk4_step(x, k * 1e-3, 1e-3, lambda _t, _x, tau=tau: tau, ROBOT)
    return x


@pytest.mark.parametrize('mode', ['corrected', 'paper'])
def test_case2_min_time_with_a_heavier_link(mode):
    res = simulate(CASE2['x0'], CASE2['target'], ROBOT, GAINS, None, 0, control_period=1e-3,
                   mode=mode, correction=CORRECTED, plant=ROBOT.scaled(m2=1.05),
                   objective='min_time', direct_params=load_direct_params(),
                   max_effort_n=BOUND)
    s = res.summary()
    assert s['family'] == 'bspline5' and s['plan']['family'] == 'bspline5'
    assert s['peak_force_n'] <= BOUND + 1e-12
    if mode == 'corrected':
        assert _arrived(s) and s['success'] and s['error_name'] == 'SUCCESSFUL', s['arrival']
        assert s['correction']['replans'] >= 5
        # the plan kept force for the re-plans: 0.96 x the bound
        assert res.plan.peak_force_n <= CORRECTED.direct_headroom * BOUND + 1e-9
    else:   # the open loop of before: the link ends far off (0.33 rad measured)
        assert abs(s['arrival']['error']['q2']) > 1e-2
        assert not s['success'] and s['error_name'] == 'GOAL_TOLERANCE_VIOLATED'


@pytest.mark.parametrize('fallback', [True, False])
def test_stage2_falls_back_to_the_direct_planner(fallback):
    # case 2 with the paper's pulse widths (<= 8 s; the shipped bounded plans may use 20 s):
    # the gentlest sech plan needs ~4 N, so under 2 N the DE planner finds none
    planner = replace(load_planner_params(), max_effort=BOUND, time_budget_s=0.3,
                      w_max_bounded=8.0)
    res = simulate(CASE2['x0'], CASE2['target'], ROBOT, GAINS, planner, 0,
                   control_period=1e-3, mode='corrected',
                   correction=replace(CORRECTED, fallback=fallback))
    s = res.summary()
    if fallback:
        assert s['family'] == 'bspline5' and s['plan']['family'] == 'bspline5'
        assert s['success'] and _arrived(s), s['arrival']
        assert s['stage2']['max_abs_force'] <= CORRECTED.direct_headroom * BOUND
        # stage 2 began at the switch, from the state the sech plan was asked for
        assert res.stage_times[Stage.STAGE2] == pytest.approx(s['stage1']['end_s'])
    else:
        assert s['family'] is None and s['error_name'] == 'PLAN_FAILED'
        assert 'max_effort' in s['error_string']
