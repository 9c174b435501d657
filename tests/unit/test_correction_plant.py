"""Tests of the corrected mode's plant identification, force bound and run-ahead (issue 7)."""

from concurrent.futures import Executor, Future, ThreadPoolExecutor, wait
from dataclasses import replace

import numpy as np
from pr_robot_control.correction import CorrectionParams, Corrector
from pr_robot_control.laws import load_gains
from pr_robot_control.offline import simulate
from pr_robot_control.stages import Stage, TwoStageController
from pr_robot_model.dynamics import rk4_step
from pr_robot_model.params import load_cases, load_robot
from pr_robot_planner.de_planner import load_planner_params
from pr_robot_planner.replan import closed_loop_end_states, refine_trajectory
from pr_robot_planner.sech_trajectory import SechTrajectory
import pytest

ROBOT = load_robot()
# issue 7's conditions: no force bound unless a test sets one (the shipped 2 N is issue 13's,
# tests/unit/test_defaults_land.py)
GAINS = replace(load_gains(), max_effort=0.0)
PLANNER = replace(load_planner_params(None), max_effort=0.0)
CASES = load_cases()
CORRECTED = CorrectionParams(mode='corrected')


def _run(case, **kw):
    c = CASES[case]
    return simulate(c['x0'], c['target'], ROBOT, GAINS, PLANNER, 0, control_period=1e-3,
                    hold_s=0.0, mode='corrected', case=case, **kw)


@pytest.mark.parametrize('factors', [{'m2': 1.1}, {'l2': 1.1}, {'J2': 0.9}])
def test_the_corrector_identifies_the_plant_from_stage1_motion(factors):
    plant = ROBOT.scaled(**factors)
    ctl = TwoStageController(ROBOT, GAINS)           # the law keeps the nominal model
    corr = Corrector(ROBOT, GAINS, CORRECTED, period=1e-3)
    x, t = np.array([0.5, 0.8, 0.0, 0.3]), 0.0
    ctl.start(0.0, 1.0, 0.0)
    for _ in range(4000):                             # 4 s of stage 1, 1 ms held force
        ctl.update(t, x)
        corr.step(ctl, t, x)
        tau = ctl.force(t, x)
        x = rk4_step(x, t, 1e-3, tau, plant)
        t += 1e-3
    assert ctl.stage is Stage.STAGE1
    a, b = corr.inertia_estimate()
    assert a == pytest.approx(plant.m1 + plant.m2, rel=1e-6)
    assert b == pytest.approx(plant.m2 * plant.l2, rel=1e-6)
    assert corr.coupling_estimate() == pytest.approx(plant.coupling_gain, rel=1e-3)
    model = corr.plant_model()
    assert model.passive_inertia == pytest.approx(plant.passive_inertia, rel=1e-3)
    # without the inertia fit only c is matched: the slider row stays nominal
    only_c = Corrector(ROBOT, GAINS, replace(CORRECTED, identify_inertia=False))
    assert only_c.inertia_estimate() == (ROBOT.m1 + ROBOT.m2, ROBOT.m2 * ROBOT.l2)


def test_too_little_motion_keeps_the_nominal_model():
    ctl = TwoStageController(ROBOT, GAINS)
    corr = Corrector(ROBOT, GAINS, CORRECTED)
    ctl.start(0.0, 1.0, 0.0)
    x = np.array([0.0, 0.5, 0.0, 0.0])                # at rest: nothing to fit
    for k in range(50):
        ctl.update(k * 1e-3, x)
        corr.step(ctl, k * 1e-3, x)
    assert corr.plant_model() == ROBOT


@pytest.mark.parametrize('case, factors', [('case3', {'m2': 1.1}), ('case2', {'l2': 1.1})])
def test_model_error_cases_that_missed_with_the_coupling_fit_alone(case, factors):
    # measured before the inertia fit: 1.0e-2 rad (case 3, m2) and 6.0e-3 rad (case 2, l2);
    # the sech re-plans alone (the tails after the horizon, sech_tail, land the coupling-only
    # run of case 2 too: 7.1e-4 rad)
    plant = ROBOT.scaled(**factors)
    sech_only = replace(CORRECTED, sech_tail=False)
    err = _run(case, plant=plant, correction=sech_only).summary()['final']['error']
    assert abs(err['q2']) <= 1e-4 and abs(err['dq2']) <= 1e-4
    only_c = _run(case, plant=plant, correction=replace(sech_only, identify_inertia=False))
    assert abs(only_c.summary()['final']['error']['q2']) > 1e-3


def test_refine_keeps_the_predicted_peak_force_within_the_bound():
    x = np.array([0.0, 0.6, 0.0, 0.05])
    row = [0.0, 0.3, -0.4, 5.0, 11.0]
    base = SechTrajectory(*row)
    end = closed_loop_end_states(x, 0.0, [row], ROBOT, GAINS.p2, GAINS.d2)
    x2 = x + np.array([0.0, -0.01, 0.0, 0.0])          # measured off the planned path
    _, peak = closed_loop_end_states(x2, 0.0, [row], ROBOT, GAINS.p2, GAINS.d2,
                                     with_peak=True)
    free = refine_trajectory(base, x2, 0.0, end[0, 1], ROBOT, GAINS.p2, GAINS.d2)
    limit = 6.0
    assert free.improved and free.k < 1e-6 and free.peak > limit   # unbounded: > 6 N
    res = refine_trajectory(base, x2, 0.0, end[0, 1], ROBOT, GAINS.p2, GAINS.d2,
                            effort_limit=limit)
    assert res.improved and res.peak <= limit and res.k < 0.5 * res.k_before
    new = res.trajectory
    _, peak_new = closed_loop_end_states(x2, 0.0, [[0.0, new.b1, new.b2, new.tm, new.tf]],
                                         ROBOT, GAINS.p2, GAINS.d2, with_peak=True)
    assert peak_new[0] == pytest.approx(res.peak, abs=1e-9)
    # a bound the first pulse alone exceeds: the re-plan lowers the peak as far as it can
    tight = refine_trajectory(base, x2, 0.0, end[0, 1], ROBOT, GAINS.p2, GAINS.d2,
                              effort_limit=3.0)
    assert tight.improved and tight.peak < peak[0] - 0.5


def test_corrected_mode_with_a_force_bound():
    pp = replace(PLANNER, max_effort=10.0, time_budget_s=60.0)   # not cut short by load
    c = CASES['case2']
    run = simulate(c['x0'], c['target'], ROBOT, GAINS, pp, 0, control_period=1e-3, hold_s=0.0,
                   mode='corrected', correction=replace(CORRECTED, max_effort=10.0))
    s = run.summary()
    assert run.success and s['stage2']['max_abs_force'] <= 10.0
    assert abs(s['final']['error']['q2']) <= 1e-3 and abs(s['final']['error']['dq2']) <= 1e-3
    assert all(r.peak <= 10.0 for _, r in run.replans if r.improved)


def test_run_ahead_applies_a_replan_only_latency_later():
    params = replace(CORRECTED, latency_s=0.2495)     # rounded up to 0.25 s (whole ticks)
    corr = Corrector(ROBOT, GAINS, params, period=1e-3)
    assert corr.latency == pytest.approx(0.25)
    ctl = TwoStageController(ROBOT, GAINS)
    x = np.array([0.0, 0.6, 0.0, 0.05])
    old = SechTrajectory(q1d=0.0, b1=0.3, b2=-0.4, tm=5.0, tf=11.0)
    end = closed_loop_end_states(x, 0.0, [[0.0, 0.3, -0.4, 5.0, 11.0]], ROBOT, GAINS.p2,
                                 GAINS.d2)
    ctl.start(0.0, float(end[0, 1]) + 0.02, 0.0)      # a goal the old reference misses
    ctl.update(0.0, x)
    assert ctl.accept_trajectory(old, ctl.q2d, 0.0) and ctl.stage is Stage.STAGE2
    res = corr.step(ctl, 0.0, x)
    assert res is not None and res.improved and ctl.trajectory == old
    for k in range(1, 250):                           # ticks before t + L: old reference
        assert corr.step(ctl, k * 1e-3, x) is None
        assert ctl.trajectory == old
    corr.step(ctl, 0.25, x)
    assert ctl.trajectory == res.trajectory


def test_run_ahead_in_the_closed_loop_keeps_the_nominal_accuracy():
    run = _run('case3', correction=replace(CORRECTED, latency_s=0.5))
    err = run.summary()['final']['error']
    assert run.success and abs(err['q2']) <= 1e-3 and abs(err['dq2']) <= 1e-3
    times = [tt for tt, _ in run.replans]
    assert len(times) > 3 and min(np.diff(times)) >= 0.5 - 1e-9


def _stage2_controller():
    ctl = TwoStageController(ROBOT, GAINS)
    x = np.array([0.0, 0.6, 0.0, 0.05])
    old = SechTrajectory(q1d=0.0, b1=0.3, b2=-0.4, tm=5.0, tf=11.0)
    end = closed_loop_end_states(x, 0.0, [[0.0, 0.3, -0.4, 5.0, 11.0]], ROBOT, GAINS.p2,
                                 GAINS.d2)
    ctl.start(0.0, float(end[0, 1]) + 0.02, 0.0)
    ctl.update(0.0, x)
    assert ctl.accept_trajectory(old, ctl.q2d, 0.0)
    return ctl, x, old


def test_run_ahead_in_a_worker_thread_applies_the_same_replan_at_t_apply():
    params = replace(CORRECTED, latency_s=0.25)
    ctl_sync, x, old = _stage2_controller()
    sync = Corrector(ROBOT, GAINS, params, period=1e-3).step(ctl_sync, 0.0, x)
    ctl, _, _ = _stage2_controller()
    with ThreadPoolExecutor(max_workers=1) as pool:
        corr = Corrector(ROBOT, GAINS, params, period=1e-3, executor=pool)
        assert corr.step(ctl, 0.0, x) is None          # submitted, not computed here
        future = corr._pending[1]
        done, _ = wait([future], timeout=120.0)
        assert future in done
        for k in range(1, 250):
            corr.step(ctl, k * 1e-3, x)
            assert ctl.trajectory == old
        corr.step(ctl, 0.25, x)
    assert ctl.trajectory == sync.trajectory != old
    assert corr.late == 0 and len(corr.history) == 1


class _NeverDone(Executor):
    def submit(self, fn, *args, **kwargs):
        return Future()


def test_a_replan_not_done_by_t_apply_is_dropped():
    ctl, x, old = _stage2_controller()
    corr = Corrector(ROBOT, GAINS, replace(CORRECTED, latency_s=0.25), period=1e-3,
                     executor=_NeverDone())
    corr.step(ctl, 0.0, x)
    corr.step(ctl, 0.25, x)
    assert corr.late == 1 and ctl.trajectory == old and corr.history == []
