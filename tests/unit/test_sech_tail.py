"""
Re-plan tails after a sech move's receding horizon (issue 13, ``correction.sech_tail``).

* a :class:`~pr_robot_planner.sech_trajectory.SechTrajectory` samples arrays as it samples
  numbers, and its quintic Hermite pieces (what the shooting kernel reads) are the reference;
* :func:`~pr_robot_planner.spline_replan.refine_tail` continues a sech reference that misses
  (a 10 % heavier link, past the horizon of ``stop_fraction``) with a tail that predicts a
  smaller miss, keeps the past, and is what the kernel predicts; ``latest_end`` caps its
  length; with ``skip_below`` it leaves a reference that already lands untouched, unsolved;
* the :class:`~pr_robot_control.correction.Corrector` re-plans a sech move after the horizon
  only with ``sech_tail`` (the default), and the tail's record names its sech head.
"""

from dataclasses import replace

import numpy as np
from pr_robot_control.correction import CorrectionParams, Corrector
from pr_robot_control.laws import ControlGains, stage2_force
from pr_robot_control.stages import Stage, TwoStageController
from pr_robot_model.dynamics import rk4_step
from pr_robot_model.params import RobotParams
from pr_robot_planner.de_planner import load_planner_params, plan_move
from pr_robot_planner.sech_trajectory import SechTrajectory
from pr_robot_planner.spline_replan import refine_tail, shoot_pieces
from pr_robot_planner.spline_tail import pieces, root, TailSpline
from pr_robot_planner.spline_trajectory import horner_sample
import pytest

ROBOT = RobotParams()
BOUND = 2.0
GAINS = ControlGains(max_effort=BOUND)
HOLD_S = 10.0
SWITCH = np.array([-0.3, 0.1, 0.0, 0.0])   # case 1's stage-1 end (paper: q2 ≈ 0.1 rad)
Q2D = 0.3


@pytest.fixture(scope='module')
def plan():
    res = plan_move(SWITCH, SWITCH[0], Q2D, ROBOT, load_planner_params(), seed=0)
    assert res.success, res.reason
    return res


def _state_at(ref, t, plant):
    """State of the sampled stage-2 loop (1 ms, held, saturated) at ``t`` on ``plant``."""
    x = SWITCH.copy()
    for k in range(int(round(t / 1e-3))):
        tau = float(np.clip(stage2_force(x, ref.sample(k * 1e-3), GAINS, ROBOT), -BOUND, BOUND))
        x = rk4_step(x, k * 1e-3, 1e-3, lambda _t, _x, tau=tau: tau, plant)
    return x


def test_sech_arrays_and_hermite_pieces_are_the_reference():
    ref = SechTrajectory(q1d=0.4, b1=-0.6, b2=0.35, tm=4.0, tf=11.0)
    tt = np.concatenate([[-1.0, 0.0], np.linspace(0.0, ref.tf, 1501), [ref.tf, 12.0]])
    arr = ref.sample_array(tt)
    starts, widths, coefs = pieces(ref)
    assert starts[0] == 0.0 and starts[-1] + widths[-1] == pytest.approx(ref.tf)
    worst = np.zeros(3)
    for i, t in enumerate(tt):
        want = ref.sample(t)
        assert np.allclose([a[i] for a in arr], want, rtol=1e-12, atol=1e-12), t
        if 0.0 <= t <= ref.tf:
            j = max(int(np.searchsorted(starts, t, side='right')) - 1, 0)
            got = horner_sample(coefs[j], (t - starts[j]) / widths[j], 1.0 / widths[j])
            worst = np.maximum(worst, np.abs(np.subtract(got, want)))
    assert np.all(worst < [1e-10, 1e-8, 1e-5]), worst   # m, m/s, m/s²
    tail = TailSpline(ref, 9.0, 3.0, (0.1, 0.2, 0.3))
    assert root(tail) is ref and root(TailSpline(tail, 10.0, 1.0, (0.3,))) is ref
    assert tail.parameters()[:4] == (ref.b1, ref.b2, ref.tm, ref.tf)


def test_refine_tail_lands_a_missing_sech_move_and_keeps_the_past(plan):
    ref = plan.trajectory(SWITCH[0])
    plant = ROBOT.scaled(m2=1.1)
    t = round(ref.tm + 0.8 * (ref.tf - ref.tm), 3)   # past the sech horizon (0.7)
    x = _state_at(ref, t, plant)
    kw = dict(max_effort=BOUND, period=1e-3, plant=plant, effort_limit=BOUND,
              hold_s=HOLD_S, skip_below=1e-4)
    res = refine_tail(ref, x, t, plan.q2_goal, ROBOT, GAINS.p2, GAINS.d2, GAINS.p1, GAINS.d1,
                      **kw)
    assert res.k_before > 1e-2                   # the sech reference misses this plant
    assert res.improved and res.k < 0.6 * res.k_before, (res.k_before, res.k)
    new = res.trajectory
    assert isinstance(new, TailSpline) and new.head is ref and new.t_join == t
    before = np.linspace(0.0, t, 301)
    for a, b in zip(ref.sample_array(before), new.sample_array(before)):
        assert np.max(np.abs(a - b)) < 1e-12
    starts, widths, coefs = pieces(new)
    out = shoot_pieces(starts[None], widths[None], coefs[None], new.tf, new.q1d, x, t, ROBOT,
                       GAINS.p2, GAINS.d2, GAINS.p1, GAINS.d1, BOUND, 1e-3, HOLD_S,
                       plant=plant)
    assert abs(out[0, 5] - plan.q2_goal) + abs(out[0, 7]) == pytest.approx(res.k, abs=1e-12)
    # the cap: with latest_end at the planned end no tail lengthens the move
    capped = refine_tail(ref, x, t, plan.q2_goal, ROBOT, GAINS.p2, GAINS.d2, GAINS.p1,
                         GAINS.d1, **dict(kw, latest_end=ref.tf))
    assert capped.trajectory.tf <= ref.tf + 1e-9 and capped.k <= capped.k_before
    # the nominal plant on the nominal path: the DE plan (made for the continuous loop)
    # predicts a miss below 1e-3 here; at skip_below = 1e-3 nothing is solved
    x_nom = _state_at(ref, t, ROBOT)
    same = refine_tail(ref, x_nom, t, plan.q2_goal, ROBOT, GAINS.p2, GAINS.d2, GAINS.p1,
                       GAINS.d1, **dict(kw, plant=ROBOT, skip_below=1e-3))
    assert same.k_before <= 1e-3 and not same.improved
    assert same.trajectory is ref and same.iterations == 0 and same.simulations == 1


@pytest.mark.parametrize('sech_tail, latency', [(True, 0.0), (False, 0.0), (True, 0.05)])
def test_corrector_tails_a_sech_move_after_its_horizon(plan, sech_tail, latency):
    ref = plan.trajectory(SWITCH[0])
    params = replace(CorrectionParams(mode='corrected', identify_coupling=False),
                     sech_tail=sech_tail, latency_s=latency)
    ctl = TwoStageController(ROBOT, GAINS, hold_s=HOLD_S)
    corr = Corrector(ROBOT, GAINS, params)
    ctl.start(SWITCH[0], Q2D, 0.0)
    ctl.update(0.0, SWITCH)
    assert ctl.accept_trajectory(ref, plan.q2_goal, 0.0) and ctl.stage is Stage.STAGE2
    t = round(ref.tm + 0.8 * (ref.tf - ref.tm), 3)
    x = _state_at(ref, t, ROBOT) + np.array([0.0, 0.02, 0.0, 0.0])   # the link 20 mrad off
    ctl.update(t, x)
    res = corr.step(ctl, t, x)
    if not sech_tail:
        assert res is None and ctl.trajectory is ref   # open loop after the horizon
        return
    assert res is not None and res.k_before > 1e-2 and res.improved
    if latency:   # run ahead: the tail is swapped in at t + latency, and re-planned on
        assert ctl.trajectory is ref
        for k in range(1, 3 + int(round(params.replan_period_s / 1e-3))):
            tk = t + k * 1e-3
            ctl.update(tk, x)
            corr.step(ctl, tk, x)   # a tail applied here once raised AttributeError (tm)
    assert isinstance(ctl.trajectory, TailSpline) and root(ctl.trajectory) is ref


def test_a_sech_move_the_pulses_cannot_land_gets_a_tail_of_the_whole_rest():
    # pair 14 of bench/reach_bench.py under +10 % m2 (robustness bench, defaults): the state
    # measured at the switch (the link turning at 0.5 rad/s) and the DE plan made from it;
    # that plan misses this plant by 6.5 rad + rad/s
    from pr_robot_planner.spline_replan import replan_sech
    x = np.array([-0.9915839250031971, 1.4480324096351176, -0.009993367408586983,
                  0.49576586866014305])
    ref = SechTrajectory(q1d=-0.996395292786362, b1=-0.6898008747015814,
                         b2=-1.1804903546769396, tm=11.923978646024395, tf=30.77761751867887)
    q2_goal = 8.130636948098662
    plant = ROBOT.scaled(m2=1.1)
    kw = dict(max_effort=BOUND, period=1e-3, plant=plant, effort_limit=BOUND,
              sech=dict(free=('b1', 'b2', 'tm', 'tf'), at_rest=True))
    args = (ref, x, 0.0, q2_goal, ROBOT, GAINS.p2, GAINS.d2, GAINS.p1, GAINS.d1, HOLD_S)
    sech_only = replan_sech(*args, **kw)              # tail_if_above = inf: no tail
    assert isinstance(sech_only.trajectory, SechTrajectory) and sech_only.k > 1.0
    res = replan_sech(*args, tail_if_above=1e-2, tail_lands=1e-4, **kw)
    assert res.improved and res.k <= 1e-4, res.k       # the tail predicts a landing
    assert isinstance(res.trajectory, TailSpline) and root(res.trajectory).tf == pytest.approx(
        sech_only.trajectory.tf)                        # its head: the re-planned pulses
    assert res.peak <= BOUND * 1.001 and res.simulations > sech_only.simulations


@pytest.mark.parametrize('free_tries, refused_at', [
    (0, [0.0, 0.5, 1.5]), (4, [0.0, 0.25, 0.5, 0.75, 1.0, 1.5])])
def test_a_refused_whole_rest_tail_backs_off_doubling(plan, free_tries, refused_at):
    """After ``sech_tail_free_tries`` refused whole-rest tails (each predicted no landing)
    none is tried for ``sech_tail_retry_s``, then twice that, ...: with every sech re-plan
    above ``sech_tail_above`` = 0 and a landing no tail can predict (``tail_above`` = 1e-12),
    the refused tails of 2 s of re-plans (every 0.25 s) come at 0, 0.5 and 1.5 s without free
    tries; with 4, at the next re-plan after each of the first four refusals."""
    ref = plan.trajectory(SWITCH[0])
    params = replace(CorrectionParams(mode='corrected', identify_coupling=False),
                     sech_tail_above=0.0, tail_above=1e-12, sech_tail_retry_s=0.5,
                     sech_tail_free_tries=free_tries)
    ctl = TwoStageController(ROBOT, GAINS, hold_s=HOLD_S)
    corr = Corrector(ROBOT, GAINS, params)
    ctl.start(SWITCH[0], Q2D, 0.0)
    ctl.update(0.0, SWITCH)
    assert ctl.accept_trajectory(ref, plan.q2_goal, 0.0)
    x = SWITCH.copy()
    for k in range(2001):
        t = k * 1e-3
        ctl.update(t, x)
        corr.step(ctl, t, x)
        tau = float(np.clip(ctl.force(t, x), -BOUND, BOUND))
        x = rk4_step(x, t, 1e-3, lambda _t, _x, tau=tau: tau, ROBOT)
    times = [round(t, 3) for t, _ in corr.history]
    refused = [round(t, 3) for t, r in corr.history if r.tail_refused]
    assert times == [0.25 * i for i in range(9)], times
    assert refused == refused_at, refused
    assert isinstance(ctl.trajectory, SechTrajectory)   # no tail was taken


def test_the_sech_re_plans_obey_the_moves_cap(plan):
    """replan_sech's ``latest_end`` bounds the re-planned tf too (the move's cap, correction.
    tail_max_factor): from a link 50 mrad behind, 1 s after tm, the (B2, tf) re-plan wants a
    later tf; capped at the reference's tf it keeps tf ≤ the cap (noisy re-plans of a pair had
    lengthened tf 18 → 231 s)."""
    from pr_robot_planner.spline_replan import replan_sech
    ref = plan.trajectory(SWITCH[0])
    t = round(ref.tm + 1.0, 3)
    x = _state_at(ref, t, ROBOT) + np.array([0.0, -0.05, 0.0, 0.0])
    kw = dict(max_effort=BOUND, period=1e-3, effort_limit=BOUND,
              sech=dict(free=('b2', 'tf'), at_rest=True))
    args = (ref, x, t, plan.q2_goal, ROBOT, GAINS.p2, GAINS.d2, GAINS.p1, GAINS.d1, HOLD_S)
    free = replan_sech(*args, **kw)
    capped = replan_sech(*args, latest_end=ref.tf, **kw)
    assert free.improved and free.trajectory.tf > ref.tf + 0.5, free.trajectory.tf
    assert capped.trajectory.tf <= ref.tf + 1e-12, capped.trajectory.tf
