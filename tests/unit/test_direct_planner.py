"""
Tests of the direct planner (issue 7): pr_robot_planner.direct_planner and spline_trajectory.

The executed loop is simulated here with the suite's own integrator
(pr_robot_model.dynamics.rk4_step) and stage-2 law (pr_robot_control.laws.stage2_force), not
with the planner's numba kernel, so a kernel that drifted from the model would fail them.
"""

import math

import numpy as np
from pr_robot_control.laws import ControlGains, stage2_force
from pr_robot_model.dynamics import rk4_step
from pr_robot_model.params import RobotParams
from pr_robot_planner.direct_planner import (
    OBJECTIVES,
    DirectParams,
    plan_direct,
    reference_from_parameters,
)
from pr_robot_planner.spline_trajectory import SplineTrajectory, full_controls
import pytest
from scipy.interpolate import BSpline

from pr_robot_planner import direct_planner as dp

ROBOT = RobotParams()
GAINS = ControlGains()
PARAMS = DirectParams(time_budget_s=60.0, max_effort_n=2.0)   # a robot with a 2 N actuator


def executed(plan, x0, period=1e-3):
    """Run the stage-2 law (eq. 21), force held per tick, along the plan; return states, forces."""
    ref = plan.reference
    n = round(ref.tf / period)
    assert math.isclose(n * period, ref.tf, abs_tol=1e-9)
    x = np.asarray(x0, dtype=float)
    forces = []
    for k in range(n):
        tau = stage2_force(x, ref.sample(k * period), GAINS, ROBOT)
        forces.append(tau)
        x = rk4_step(x, k * period, period, tau, ROBOT)
    return x, np.array(forces)


def test_spline_matches_scipy_bspline_and_boundary_conditions():
    rng = np.random.default_rng(3)
    free = rng.normal(size=9)
    ref = SplineTrajectory(0.4, -0.7, 6.0, tuple(free))
    knots = np.concatenate([np.zeros(6), np.arange(1, 10) / 10, np.ones(6)])
    spline = BSpline(knots, full_controls(0.4, -0.7, free), 5)
    t = np.linspace(0.0, 6.0, 777)
    pos, vel, acc = ref.sample_array(t)
    assert np.max(np.abs(pos - spline(t / 6.0))) < 1e-12
    assert np.max(np.abs(vel - spline(t / 6.0, 1) / 6.0)) < 1e-12
    assert np.max(np.abs(acc - spline(t / 6.0, 2) / 36.0)) < 1e-12
    start, end = ref.sample(0.0), ref.sample(6.0)
    assert start[0] == pytest.approx(0.4, abs=1e-14) and end[0] == pytest.approx(-0.7, abs=1e-14)
    assert max(abs(v) for v in start[1:] + end[1:]) < 1e-12
    assert ref.sample(-1.0) == (0.4, 0.0, 0.0) and ref.sample(6.5) == (-0.7, 0.0, 0.0)
    with pytest.raises(ValueError):
        ref.sample(math.nan)


def test_reference_from_parameters_round_trip_is_exact():
    ref = SplineTrajectory(0.1, 0.9, 4.25, (0.3, -1.2, 2.0, 0.5))
    back = reference_from_parameters('bspline5', ref.parameters())
    assert back == ref
    for t in np.linspace(-1.0, 5.0, 61):
        assert back.sample(t) == ref.sample(t)
    for family, params in (('sech2', ref.parameters()), ('bspline5', (0.0, 1.0)),
                           ('bspline5', (0.0, 1.0, -2.0)), ('bspline5', (0.0, 1.0, 2.0, 'x')),
                           ('bspline5', (0.0, math.nan, 2.0))):
        with pytest.raises(ValueError):
            reference_from_parameters(family, params)


def test_kernel_matches_the_suite_integrator_and_law():
    ref = SplineTrajectory(0.2, -0.3, 3.0, (0.5, -0.4, 0.9, 0.0, -0.6))
    x0 = np.array([0.2, -0.1, 0.01, 0.05])
    run = dp.run_loop(ref, x0, ROBOT, GAINS.p2, GAINS.d2, 3000, held=True)
    x = x0.copy()
    for k in range(3000):
        tau = stage2_force(x, ref.sample(k * 1e-3), GAINS, ROBOT)
        assert run.forces[k] == pytest.approx(tau, abs=1e-9)
        x = rk4_step(x, k * 1e-3, 1e-3, tau, ROBOT)
    assert np.max(np.abs(run.end - x)) < 1e-10
    cont = dp.run_loop(ref, x0, ROBOT, GAINS.p2, GAINS.d2, 3000, held=False)
    xc = x0.copy()
    for k in range(3000):
        xc = rk4_step(xc, k * 1e-3, 1e-3,
                      lambda t, s: stage2_force(s, ref.sample(t), GAINS, ROBOT), ROBOT)
    assert np.max(np.abs(cont.end - xc)) < 1e-10
    # the pure-Python fallback (no numba) is the same arithmetic
    forces = np.zeros(301)
    out = dp._py_loop(ref.coefficients, ref.tf, ref.q1s, ref.q1d, x0, GAINS.p2, GAINS.d2,
                      ROBOT.m1, ROBOT.m2, ROBOT.l2, ROBOT.J2, 300, 1, forces)
    fast = dp.run_loop(ref, x0, ROBOT, GAINS.p2, GAINS.d2, 300, held=True)
    assert np.max(np.abs(np.array(out[:4]) - fast.end)) < 1e-12
    assert np.max(np.abs(forces - fast.forces)) < 1e-12


@pytest.mark.parametrize('state, target, objective, fragment', [
    ([0.0, math.nan, 0.0, 0.0], (0.0, 1.0), 'min_time', 'non-finite'),
    ([0.0, 0.5, 0.0, 0.0], (math.inf, 1.0), 'min_time', 'non-finite'),
    ([0.0, 0.5, 0.0], (0.0, 1.0), 'min_time', 'state must be 4 numbers'),
    ([0.0, 0.5, 0.0, 0.0], (0.0, 1.0), 'fastest', 'unknown objective'),
    ([0.0, 0.0, 0.0, 0.0], (0.5, 1.0), 'min_time', 'sin q2 = 0'),
    ([0.3, math.pi, 0.0, 0.0], (0.5, -1.0), 'min_effort', 'sin q2 = 0'),
])
def test_bad_input_gives_a_reason(state, target, objective, fragment):
    plan = plan_direct(state, *target, objective=objective, robot=ROBOT, params=PARAMS)
    assert not plan.success
    assert fragment in plan.reason
    assert plan.reference is None


def test_bad_limits_give_reasons():
    x0 = [0.0, 0.5, 0.0, 0.0]
    plan = plan_direct(x0, 0.1, 0.7, robot=ROBOT, params=PARAMS, max_effort_n=-1.0)
    assert not plan.success and 'max_effort_n' in plan.reason
    plan = plan_direct(x0, 0.1, 0.7, objective='min_effort', robot=ROBOT, params=PARAMS,
                       duration_s=1e5)
    assert not plan.success and 'duration_s' in plan.reason
    # 0.05 N cannot move 2 kg by 0.5 m in 1 s: the bound binds at the requested duration
    plan = plan_direct([0.2, -0.1, 0.0, 0.0], -0.3, 0.3, objective='min_effort', robot=ROBOT,
                       params=PARAMS, duration_s=1.0, max_effort_n=0.05)
    assert not plan.success and 'not reachable within max_effort_n=0.05' in plan.reason


def test_objectives_constant():
    assert OBJECTIVES == ('min_time', 'min_effort')


def test_yaml_section_is_the_schema_defaults():
    # the force bound is the one value limits.max_effort_n (schema ForceLimit, issue 13: 2 N)
    from pr_robot_model.params import ForceLimit
    assert dp.load_direct_params() == DirectParams(max_effort_n=ForceLimit().max_effort_n)


def test_min_effort_plan_lands_in_the_executed_loop():
    x0 = [0.2, -0.1, 0.0, 0.0]
    plan = plan_direct(x0, -0.3, 0.3, objective='min_effort', robot=ROBOT, params=PARAMS,
                       duration_s=12.0)
    assert plan.success, plan.reason
    assert plan.duration_s == pytest.approx(12.0, abs=1e-9)
    assert plan.family == 'bspline5'
    assert reference_from_parameters(plan.family, plan.parameters) == plan.reference
    x, forces = executed(plan, x0)
    assert abs(x[0] + 0.3) <= 1e-3 and abs(x[2]) <= 1e-3
    assert abs(x[1] - plan.q2_goal) <= 1e-3 and abs(x[3]) <= 1e-3
    assert math.remainder(plan.q2_goal - 0.3, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    assert np.max(np.abs(forces)) == pytest.approx(plan.peak_force_n, rel=1e-9)
    assert np.sum(forces ** 2) * 1e-3 == pytest.approx(plan.effort_n2s, rel=1e-9)


def test_min_time_respects_the_bound_and_beats_the_effort_duration():
    x0 = [0.2, -0.1, 0.0, 0.0]
    calls = []
    plan = plan_direct(x0, -0.3, 0.3, objective='min_time', robot=ROBOT, params=PARAMS,
                       max_effort_n=2.0, progress=lambda i, best: calls.append((i, best)))
    assert plan.success, plan.reason
    assert calls and all(isinstance(i, int) for i, _ in calls)
    # the paper needs 23 s for this move; the bound 2 N allows far less (collocation: 3.3 s)
    assert plan.duration_s < 0.5 * 23.0
    x, forces = executed(plan, x0)
    assert np.max(np.abs(forces)) <= 2.0
    assert np.max(np.abs(forces)) > 0.9 * 2.0      # a shortest move uses the force it has
    assert abs(x[1] - plan.q2_goal) <= 1e-3 and abs(x[3]) <= 1e-3
    assert abs(x[0] + 0.3) <= 1e-3 and abs(x[2]) <= 1e-3
    # a lower bound makes the shortest move longer (time scaling: about sqrt(2) for half)
    slow = plan_direct(x0, -0.3, 0.3, objective='min_time', robot=ROBOT, params=PARAMS,
                       max_effort_n=1.0)
    assert slow.success, slow.reason
    assert slow.duration_s > 1.2 * plan.duration_s
    assert slow.peak_force_n <= 1.0


def test_min_effort_is_lower_at_longer_durations_and_q2_counts_modulo_two_pi():
    x0 = [1.0, -math.pi / 4, 0.0, 0.0]
    short = plan_direct(x0, 0.0, math.pi / 4, objective='min_effort', robot=ROBOT,
                        params=PARAMS, duration_s=8.0)
    turned = plan_direct(x0, 0.0, math.pi / 4 + 4 * math.pi, objective='min_effort',
                         robot=ROBOT, params=PARAMS, duration_s=16.0)
    assert short.success and turned.success, (short.reason, turned.reason)
    # the same goal modulo 2 pi is aimed at; effort falls about as 1/T^3 (time scaling)
    assert turned.q2_goal == pytest.approx(short.q2_goal, abs=1e-12)
    assert turned.effort_n2s < 0.5 * short.effort_n2s
    x, _ = executed(turned, x0)
    assert abs(x[1] - turned.q2_goal) <= 1e-3 and abs(x[3]) <= 1e-3


def test_continuous_law_plan_when_the_period_is_zero():
    x0 = [0.2, -0.1, 0.0, 0.0]
    plan = plan_direct(x0, -0.3, 0.3, objective='min_effort', robot=ROBOT, params=PARAMS,
                       duration_s=10.0, control_period_s=0.0)
    assert plan.success, plan.reason
    ref = plan.reference
    x = np.asarray(x0, float)
    for k in range(10000):
        x = rk4_step(x, k * 1e-3, 1e-3,
                     lambda t, s: stage2_force(s, ref.sample(t), GAINS, ROBOT), ROBOT)
    assert abs(x[1] - plan.q2_goal) <= 1e-4 and abs(x[3]) <= 1e-4


def test_time_budget_is_kept_roughly():
    plan = plan_direct([1.0, -math.pi / 4, 0.0, 0.0], 0.1, 7 * math.pi / 6, robot=ROBOT,
                       params=PARAMS, time_budget_s=0.05)
    # a tiny budget still finishes the first global search and its local solve
    assert plan.wall_s < 30.0
    assert plan.success or plan.reason


def test_collocation_model_matches_the_kernel():
    # the CasADi closed loop of the collocation (eq. 21 on eq. 1, written in symbols) against
    # the numba kernel, which calls the suite's one definition of the law and the model
    from pr_robot_planner import collocation
    ref = SplineTrajectory(0.2, -0.3, 3.0, (0.5, -0.4, 0.9, 0.0, -0.6))
    x0 = np.array([0.2, -0.1, 0.01, 0.05])
    nlp = collocation.build(spans=6, steps=40, min_time=True, max_iter=10, tol=1e-8)
    par = nlp.parameters(x0, -0.3, 0.0, 0.0, ROBOT, GAINS.p2, GAINS.d2)
    states = np.asarray(nlp.rollout(np.array(ref.free), 3.0, par))
    run = dp.run_loop(ref, x0, ROBOT, GAINS.p2, GAINS.d2, 40, held=False)
    assert np.max(np.abs(states[:, -1] - run.end)) < 1e-12
    w = np.concatenate([[3.0], ref.free, states.T.reshape(-1)])
    forces = np.asarray(nlp.forces_of(w, par)).reshape(-1)
    assert np.max(np.abs(forces - run.forces)) < 1e-12


def test_plan_is_deterministic_and_lands_on_the_sampled_loop_within_the_bound():
    # the same request twice, the second with a freshly built NLP: the same plan to the bit
    # (a fixed amount of work: DE and IPOPT counts, no wall clock inside)
    from pr_robot_planner import collocation
    x0 = [0.5, 2.0, 0.0, 0.0]
    first = plan_direct(x0, -0.4, -1.0, objective='min_time', robot=ROBOT, params=PARAMS,
                        max_effort_n=2.0)
    collocation.forget()
    second = plan_direct(x0, -0.4, -1.0, objective='min_time', robot=ROBOT, params=PARAMS,
                         max_effort_n=2.0)
    assert first.success, first.reason
    assert first.method.startswith('collocation'), first.method
    assert first.parameters == second.parameters
    assert (first.duration_s, first.effort_n2s, first.q2_goal) == (
        second.duration_s, second.effort_n2s, second.q2_goal)
    # the executed 1 ms loop (the suite's integrator and law): within 2 N, on the goal
    x, forces = executed(first, x0)
    assert np.max(np.abs(forces)) <= 2.0
    assert abs(x[1] - first.q2_goal) <= 1e-5 and abs(x[3]) <= 1e-5
    assert abs(x[0] + 0.4) <= 1e-3 and abs(x[2]) <= 1e-3


@pytest.mark.parametrize('method', ['shooting', 'collocation'])
def test_both_local_solves_plan_min_effort(method):
    x0 = [0.2, -0.1, 0.0, 0.0]
    params = dp.DirectParams(time_budget_s=60.0, max_effort_n=2.0, method=method)
    plan = plan_direct(x0, -0.3, 0.3, objective='min_effort', robot=ROBOT, params=params,
                       duration_s=12.0)
    assert plan.success, plan.reason
    assert plan.method.split()[0] == method
    x, forces = executed(plan, x0)
    assert abs(x[1] - plan.q2_goal) <= 1e-5 and abs(x[3]) <= 1e-5
    assert np.sum(forces ** 2) * 1e-3 == pytest.approx(plan.effort_n2s, rel=1e-9)
