"""Tests of the stage-2 correction (issue 7): sampled-loop shooting, re-planning, modes."""

from dataclasses import replace
import math

import numpy as np
from pr_robot_bringup.verb.simulate import parse_factors
from pr_robot_control.correction import CorrectionParams, Corrector, load_correction
from pr_robot_control.laws import load_gains
from pr_robot_control.offline import simulate
from pr_robot_control.outcome import ErrorCode
from pr_robot_model.params import GoalTolerance
from pr_robot_control.stages import Stage, TwoStageController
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


def _run(case, mode, **kw):
    c = CASES[case]
    return simulate(c['x0'], c['target'], ROBOT, GAINS, PLANNER, 0, control_period=1e-3,
                    hold_s=0.0, mode=mode, case=case, **kw)


@pytest.fixture(scope='module')
def case2_runs():
    return _run('case2', 'paper'), _run('case2', 'corrected')


def test_shooting_reproduces_the_sampled_offline_loop(case2_runs):
    paper, _ = case2_runs
    t0 = paper.stage_times[Stage.STAGE2]
    x_start = paper.x[np.argmin(np.abs(paper.t - t0))]
    pl = paper.plan
    row = [paper.target[0], pl.b1, pl.b2, pl.tm, pl.tf]
    end = closed_loop_end_states(x_start, 0.0, [row], ROBOT, GAINS.p2, GAINS.d2, period=1e-3)
    final = paper.x[np.argmin(np.abs(paper.t - paper.tf_s))]
    np.testing.assert_allclose(end[0], final, atol=1e-8)
    # the continuous law is a different loop: its end differs by the hold error
    cont = closed_loop_end_states(x_start, 0.0, [row], ROBOT, GAINS.p2, GAINS.d2, period=0.0)
    assert abs(cont[0, 1] - end[0, 1]) > 1e-4


def test_corrected_mode_removes_the_hold_error(case2_runs):
    paper, corrected = case2_runs
    e_p = paper.summary()['final']['error']
    e_c = corrected.summary()['final']['error']
    # the plain method under a 1 ms hold misses (issue 13: its result says so), the
    # corrected one arrives
    assert paper.outcome.code is ErrorCode.GOAL_TOLERANCE_VIOLATED and not paper.success
    assert corrected.success, corrected.outcome
    assert abs(e_p['q2']) > 1e-3
    assert abs(e_c['q2']) <= 1e-3 and abs(e_c['dq2']) <= 1e-3
    assert corrected.replans and corrected.replans[0][1].k < 1e-5
    assert corrected.summary()['correction']['mode'] == 'corrected'
    assert 'correction' not in paper.summary()


@pytest.mark.parametrize('case, factors, noise', [('case2', {'m2': 1.1}, 0.0),
                                                  ('case3', {}, 1e-3)])
def test_corrected_mode_with_model_error_or_noise(case, factors, noise):
    # the bound this test is about, 5e-3, is the goal tolerance of the run (issue 13)
    run = _run(case, 'corrected', plant=ROBOT.scaled(**factors), noise_std=noise, noise_seed=1,
               tolerance=GoalTolerance(5e-3, 5e-3, 5e-3, 5e-3))
    err = run.summary()['final']['error']
    assert run.success, run.outcome
    assert abs(err['q2']) <= 5e-3 and abs(err['dq2']) <= 5e-3


def test_refine_recovers_a_perturbed_trajectory():
    x = np.array([0.0, 0.6, 0.0, 0.05])
    base = SechTrajectory(q1d=0.0, b1=0.3, b2=-0.4, tm=5.0, tf=11.0)
    end = closed_loop_end_states(x, 0.0, [[0.0, 0.3, -0.4, 5.0, 11.0]], ROBOT, GAINS.p2,
                                 GAINS.d2)[0]
    goal, x2 = end[1], x.copy()
    x2[1] += 0.01  # the link measured off its predicted path: re-plan (B2, tf) from there
    # the residual at tf, eq. (8), which this test checks against the shooting
    res = refine_trajectory(base, x2, 0.0, goal, ROBOT, GAINS.p2, GAINS.d2, at_rest=False)
    assert res.k_before > 1e-3
    assert res.improved and res.k < 1e-5
    assert res.trajectory.b1 == base.b1 and res.trajectory.tm == base.tm
    again = closed_loop_end_states(x2, 0.0, [[0.0, res.trajectory.b1, res.trajectory.b2,
                                              res.trajectory.tm, res.trajectory.tf]],
                                   ROBOT, GAINS.p2, GAINS.d2)[0]
    assert abs(again[1] - goal) + abs(again[3]) == pytest.approx(res.k, abs=1e-12)


def test_corrector_and_stage_machine_contract():
    ctl = TwoStageController(ROBOT, GAINS)
    traj = SechTrajectory(q1d=0.0, b1=0.3, b2=-0.4, tm=5.0, tf=11.0)
    assert not ctl.replace_trajectory(traj)          # idle: nothing to replace
    paper = Corrector(ROBOT, GAINS, CorrectionParams(mode='paper'))
    assert not paper.enabled and paper.step(ctl, 0.0, np.zeros(4)) is None
    with pytest.raises(ValueError):
        CorrectionParams(mode='bogus')
    assert load_correction().mode in ('paper', 'corrected')
    assert parse_factors(['m2=1.1', 'l2=0.95']) == {'m2': 1.1, 'l2': 0.95}
    for bad in (['m9=1.1'], ['m2'], ['m2=-1'], ['m2=x']):
        with pytest.raises(ValueError):
            parse_factors(bad)
    with pytest.raises(ValueError):
        simulate([0, 0.5, 0, 0], [0, 1], ROBOT, GAINS, PLANNER, 0, noise_std=1e-3)
    assert math.isfinite(GAINS.p2)


def test_parameters_applied_later_track_the_old_reference_until_then():
    x = np.array([0.0, 0.6, 0.0, 0.05])
    old = [0.0, 0.3, -0.4, 5.0, 11.0]
    new = [0.0, 0.35, -0.35, 5.0, 11.5]
    plain_old = closed_loop_end_states(x, 0.0, [old], ROBOT, GAINS.p2, GAINS.d2)[0]
    same = closed_loop_end_states(x, 0.0, [old], ROBOT, GAINS.p2, GAINS.d2, t_apply=3.0,
                                  current=old)[0]
    np.testing.assert_allclose(same, plain_old, atol=1e-12)
    at_once = closed_loop_end_states(x, 0.0, [new], ROBOT, GAINS.p2, GAINS.d2)[0]
    later = closed_loop_end_states(x, 0.0, [new], ROBOT, GAINS.p2, GAINS.d2, t_apply=3.0,
                                   current=old)[0]
    assert abs(later[1] - at_once[1]) > 1e-6       # the first 3 s followed the old one
    # refine with a later t_apply predicts the state meanwhile and still solves r = 0
    base = SechTrajectory(*old)
    res = refine_trajectory(base, x + np.array([0, 0.01, 0, 0]), 0.0, plain_old[1], ROBOT,
                            GAINS.p2, GAINS.d2, t_apply=2.0)
    assert res.improved and res.k < 1e-5
