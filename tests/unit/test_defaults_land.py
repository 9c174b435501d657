"""
The shipped defaults land the two-stage move (issue 13): closed loop (correction.mode
corrected), one force bound of 2 N, judged at the end of the hold.
"""

from dataclasses import replace

import numpy as np
from pr_robot_control.correction import CorrectionParams, load_correction
from pr_robot_control.laws import ControlGains, load_gains, stage1_force
from pr_robot_control.offline import simulate
from pr_robot_control.stages import Stage
from pr_robot_model.dynamics import rk4_step
from pr_robot_model.params import ForceLimit, load_cases, load_robot, load_section
from pr_robot_planner.de_planner import load_planner_params
from pr_robot_planner.replan import rest_residuals
import pytest

ROBOT = load_robot()
CASES = load_cases()


def test_the_shipped_defaults_are_closed_loop_and_bounded():
    assert load_section('/**')['limits.max_effort_n'] == 2.0 == ForceLimit().max_effort_n
    assert load_correction().mode == 'corrected' == CorrectionParams().mode
    assert load_gains().max_effort == 2.0                       # the saturation, stage 1 too
    assert load_planner_params().max_effort == 2.0


def test_rest_residuals_predict_the_link_after_the_hold():
    # a state at tf with the slider still moving (the sech reference's tail) and off q1d
    x = np.array([1.0e-4, 0.8, -4.0e-4, 2.0e-4])
    q1d, goal = 0.0, 0.8
    pred = rest_residuals(x[None, :], q1d, goal, ROBOT.coupling_gain)[0]
    gains = ControlGains()                                      # the hold: eq. (13) at q1d
    hold_s, dt = 10.0, 1e-3
    for k in range(int(hold_s / dt)):
        tau = stage1_force(x, q1d, gains, ROBOT)
        x = rk4_step(x, k * dt, dt, tau, ROBOT)
    assert abs(x[0] - q1d) < 1e-6 and abs(x[2]) < 1e-6          # slider at rest at q1d
    # the link ends where the prediction says: q2_inf + q2_dot_inf * (the hold's time), to
    # the neglected change of sin q2 over the settle (relative 1e-4 here)
    assert x[3] == pytest.approx(pred[1], rel=1e-3)
    assert x[1] - goal == pytest.approx(pred[0] + pred[1] * hold_s, rel=1e-3)
    assert abs(x[3] - 2.0e-4) > 1e-4                            # q2_dot(tf) alone was wrong


def test_case2_with_the_defaults_lands_within_tolerance_and_the_bound():
    # before: the link coasted 4.65e-3 rad in the 10 s hold (q2_dot 4.7e-4 rad/s), unbounded
    c = CASES['case2']
    # the DE ends by its own rules, not by the 2 s wall budget (a loaded machine)
    planner = replace(load_planner_params(), time_budget_s=60.0)
    run = simulate(c['x0'], c['target'], ROBOT, load_gains(), planner, 0,
                   control_period=1e-3, case='case2', mode=load_correction().mode,
                   correction=load_correction())
    s = run.summary()
    assert run.mode == 'corrected' and s['hold']['duration_s'] == pytest.approx(10.0)
    assert run.success and s['error_name'] == 'SUCCESSFUL', s['error_string']
    assert all(abs(v) <= 1e-4 for v in s['arrival']['error'].values()), s['arrival']
    assert s['peak_force_n'] <= 2.0 and s['stage1']['max_abs_force'] <= 2.0
    assert float(np.max(np.abs(run.tau1))) <= 2.0 + 1e-12       # the hold too


def test_a_plan_that_cannot_meet_the_bound_fails_instead_of_running():
    c = CASES['case2']
    bound = 0.3
    gains = replace(load_gains(), max_effort=bound)
    planner = replace(load_planner_params(), max_effort=bound, time_budget_s=1.0)
    run = simulate(c['x0'], c['target'], ROBOT, gains, planner, 0, control_period=1e-3,
                   mode='corrected', correction=replace(load_correction(), max_effort=bound))
    s = run.summary()
    assert not run.success and s['error_name'] == 'PLAN_FAILED'
    assert 'not reachable' in s['error_string']
    assert Stage.STAGE2 not in run.stage_times                  # nothing executed
    assert float(np.max(np.abs(run.tau1))) <= bound + 1e-12     # stage 1 saturated
