"""
Closed-loop direct moves and the stage-2 fallback (issue 13), through the offline run.

* :func:`pr_robot_planner.spline_replan.refine_spline` changes only the control points that act
  after the swap (the reference before it is the same to the last bit) and lands the
  predicted end-of-hold state;
* case 2 ``min_time`` with a 5 % heavier link (the issue's example, open loop 0.33 rad off at
  the end of the hold) arrives within 1e-3 on all four errors in the corrected mode, with the
  force within the 2 N bound; the paper mode (open loop) still misses;
* where the sech planner finds nothing within 2 N (case 2), the corrected mode's stage 2 runs
  a direct plan from the switch state and says so (``family`` 'bspline5');
* a re-plan tail (:class:`pr_robot_planner.spline_tail.TailSpline`) continues its head with
  the same position, velocity and acceleration, ends at rest, and its pieces are the reference;
* case 1 ``min_time`` with a 10 % heavier link (the plan saturates; 3.2e-3 rad off with the
  control-point re-plans alone) lands within 1e-3 under 2 N by lengthening the move.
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
from pr_robot_planner.spline_replan import (
    free_points, refine_spline, refine_tail, shoot_pieces, shoot_spline)
from pr_robot_planner.spline_tail import pieces, TailSpline
from pr_robot_planner.spline_trajectory import horner_sample
import pytest

ROBOT = RobotParams()
BOUND = 2.0
GAINS = ControlGains(max_effort=BOUND)
CASE1 = load_cases()['case1']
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


def _case2_plan(bound=1.9):
    plan = plan_direct(CASE2['x0'], *CASE2['target'], objective='min_time', robot=ROBOT,
                       params=load_direct_params(), max_effort_n=bound, control_period_s=1e-3)
    assert plan.success, plan.reason
    return plan


def test_a_tail_continues_its_head_and_its_pieces_are_the_reference():
    ref = _case2_plan().reference
    t_join = 0.37 * ref.tf
    tail = TailSpline(ref, t_join, 1.3 * (ref.tf - t_join), (0.1, -0.2, 0.05, 0.3))
    assert tail.tf == pytest.approx(t_join + 1.3 * (ref.tf - t_join)) and tail.q1d == ref.q1d
    # continuous position, velocity, acceleration at the join (the force of eq. 21 too)
    assert np.allclose(tail.sample(t_join), ref.sample(t_join), rtol=0.0, atol=1e-9)
    eps = 1e-7
    assert np.allclose(tail.sample(t_join + eps), ref.sample(t_join - eps), atol=1e-5)
    assert tail.sample(t_join - 0.1) == ref.sample(t_join - 0.1)
    # rest at q1d at the end and after
    assert np.allclose(tail.sample(tail.tf), (ref.q1d, 0.0, 0.0), atol=1e-9)
    assert tail.sample(tail.tf + 1.0) == (ref.q1d, 0.0, 0.0)
    # a tail of a tail; the piecewise form the shooting kernel reads equals sample()
    tail2 = TailSpline(tail, t_join + 0.5, 2.0, (0.2,) * 7)
    for reference in (ref, tail, tail2):
        starts, widths, coefs = pieces(reference)
        tt = np.linspace(0.0, reference.tf, 777)
        arr = reference.sample_array(tt)
        for i, t in enumerate(tt):
            j = max(int(np.searchsorted(starts, t, side='right')) - 1, 0)
            got = horner_sample(coefs[j], (t - starts[j]) / widths[j], 1.0 / widths[j])
            want = reference.sample(t)
            assert np.allclose(got, want, rtol=1e-9, atol=1e-9), (t, got, want)
            assert np.allclose([a[i] for a in arr], want, rtol=1e-12, atol=1e-12)


def test_refine_tail_lands_a_saturating_move_and_keeps_the_past():
    plan = _case2_plan(BOUND)   # the whole bound: no force left for the heavier link
    ref = plan.reference
    plant = ROBOT.scaled(m2=1.1)
    t = 1.0
    x = _state_at(ref, t)
    kw = dict(max_effort=BOUND, period=1e-3, plant=plant, effort_limit=BOUND)
    res = refine_tail(ref, x, t, plan.q2_goal, ROBOT, 1.0, 1.8, 1.0, 1.8, hold_s=10.0, **kw)
    assert res.k_before > 1e-1                       # the plan misses this plant (0.29)
    # predicted miss 4.8e-4 measured: the next re-plans of a move finish the landing
    assert res.improved and res.k < 1e-3, (res.k_before, res.k)
    new = res.trajectory
    assert isinstance(new, TailSpline) and new.t_join == t
    before = np.linspace(0.0, t, 101)
    for a, b in zip(ref.sample_array(before), new.sample_array(before)):
        assert np.max(np.abs(a - b)) < 1e-12
    # the kernel's prediction of the new reference is the result's
    starts, widths, coefs = pieces(new)
    out = shoot_pieces(starts[None], widths[None], coefs[None], new.tf, new.q1d, x, t, ROBOT,
                       1.0, 1.8, 1.0, 1.8, BOUND, 1e-3, 10.0, plant=plant)
    assert abs(out[0, 5] - plan.q2_goal) + abs(out[0, 7]) == pytest.approx(res.k, abs=1e-12)


def test_case1_min_time_with_a_10_percent_heavier_link_lands():
    res = simulate(CASE1['x0'], CASE1['target'], ROBOT, GAINS, None, 0, control_period=1e-3,
                   mode='corrected', correction=CORRECTED, plant=ROBOT.scaled(m2=1.1),
                   objective='min_time', direct_params=load_direct_params(),
                   max_effort_n=BOUND)
    s = res.summary()
    assert _arrived(s) and s['success'] and s['error_name'] == 'SUCCESSFUL', s['arrival']
    assert s['peak_force_n'] <= BOUND + 1e-12
    # the move was lengthened by a re-plan tail (the plan alone needs more than 2 N here)
    assert isinstance(res.trajectory, TailSpline)
    assert s['correction']['trajectory']['family'] == 'bspline5_tail'
    assert res.trajectory.tf > res.plan.reference.tf + 0.05
