"""
Tests of the stage-2 planner (pr_robot_planner.de_planner.plan_move, §3 of the paper).

Stage-1 end states are measured here with the suite's integrator (RK4, 1 ms, stage-1 law of
eq. 13 evaluated at every RK stage, exit rule of eq. 19), not pasted from a run.
"""

import dataclasses
import math

import numpy as np
from pr_robot_model.dynamics import drift_and_gain, rk4_step, state_derivative
from pr_robot_model.params import RobotParams, load_cases
from pr_robot_planner.de_planner import (
    END_SPEED_PER_B2_OVER_W2,
    PlannerParams,
    PlanResult,
    load_planner_params,
    plan_move,
)
from pr_robot_planner.sech_trajectory import SechTrajectory, sech_reference
import pytest
from scipy.integrate import solve_ivp

from pr_robot_planner import cost

ROBOT = RobotParams()
# the defaults, with a time budget that a loaded CI machine cannot hit (results must not depend
# on the load; the budget itself is tested in test_time_budget_is_kept)
PARAMS = PlannerParams(time_budget_s=60.0)
TWO_PI = 2.0 * math.pi


def stage1_end(x0, q1d, p1=1.0, d1=1.8, e=5e-5, dt=1e-3):
    """Run stage 1 (eq. 13) until |q1 − q1d| ≤ e and |q̇1| ≤ e (eq. 19); return the state."""
    def law(t, x):
        f1, _, g11, _ = drift_and_gain(x, ROBOT)
        return (-p1 * (x[0] - q1d) - d1 * x[2] - f1) / g11

    x, t = np.asarray(x0, float), 0.0
    while not (abs(x[0] - q1d) <= e and abs(x[2]) <= e):
        x = rk4_step(x, t, dt, law, ROBOT)
        t += dt
        assert t < 60.0, 'stage 1 did not settle'
    return x


@pytest.fixture(scope='module')
def switch_states():
    """{case: (x_start, q1d, q2d)} from the cases of config/cases.yaml."""
    out = {}
    for name, case in load_cases().items():
        q1d, q2d = case['target']
        out[name] = (stage1_end(case['x0'], q1d), q1d, q2d)
    return out


def full_model_end_state(x_start, q1d, plan: PlanResult, p2=1.0, d2=1.8):
    """Independent check: the full model (eq. 9) under the stage-2 law (eq. 21) to tf."""
    def rhs(t, x):
        tr, dtr, ddtr = sech_reference(t, q1d, plan.b1, plan.b2, plan.tm, plan.tf)
        f1, _, g11, _ = drift_and_gain(x, ROBOT)
        return state_derivative(x, (ddtr - d2 * (x[2] - dtr) - p2 * (x[0] - tr) - f1) / g11,
                                ROBOT)

    sol = solve_ivp(rhs, (0.0, plan.tf), np.asarray(x_start, float), method='DOP853',
                    rtol=1e-11, atol=1e-11)
    assert sol.success
    return sol.y[:, -1]


@pytest.mark.parametrize('name', ['case1', 'case2', 'case3'])
def test_twenty_of_twenty_seeds(switch_states, name):
    x_start, q1d, q2d = switch_states[name]
    plans = [plan_move(x_start, q1d, q2d, ROBOT, PARAMS, seed=seed) for seed in range(20)]
    for plan in plans:
        assert plan.success, plan.reason
        assert plan.cost <= PARAMS.epsilon
        turns = (plan.q2_goal - q2d) / TWO_PI
        assert abs(turns - round(turns)) < 1e-9
        assert PARAMS.w_min - 1e-12 <= plan.tm <= PARAMS.w_max + 1e-12
        assert PARAMS.w_min - 1e-12 <= plan.tf - plan.tm <= PARAMS.w_max + 1e-12
        assert PARAMS.b_min <= min(plan.b1, plan.b2) <= max(plan.b1, plan.b2) <= PARAMS.b_max
        _, end_speed, _ = sech_reference(plan.tf, q1d, plan.b1, plan.b2, plan.tm, plan.tf)
        assert abs(end_speed) <= PARAMS.max_end_speed * (1 + 1e-9)
    # the reported cost is exact: an independent kernel (uniform grid, numpy) agrees
    q, v = cost.passive_end_states_numpy(
        x_start, q1d, [p.b1 for p in plans], [p.b2 for p in plans], [p.tm for p in plans],
        [p.tf for p in plans], ROBOT.coupling_gain, n_steps=1500)
    k_check = np.abs(q - [p.q2_goal for p in plans]) + np.abs(v)
    np.testing.assert_allclose(k_check, [p.cost for p in plans], atol=2e-6)
    assert np.all(k_check <= PARAMS.epsilon)
    # and the full model under the stage-2 law lands on the goal (seed 0)
    x_end = full_model_end_state(x_start, q1d, plans[0])
    assert abs(x_end[1] - plans[0].q2_goal) < 1e-3 and abs(x_end[3]) < 1e-3
    assert abs(x_end[0] - q1d) < 1e-3 and abs(x_end[2]) < 1e-3


def test_finds_a_known_optimum():
    """Build a start state from which known parameters are an exact solution, plan back."""
    q1d, goal = 0.2, 1.0
    b1, b2, tm, tf = 0.6, -0.5, 5.0, 11.0

    def passive(t, y):                      # the slider exactly on Tr: no switch transient
        _, _, acc = sech_reference(t, q1d, b1, b2, tm, tf)
        return [y[1], ROBOT.coupling_gain * math.sin(y[0]) * acc]

    back = solve_ivp(passive, (tf, 0.0), [goal, 0.0], method='DOP853', rtol=1e-12,
                     atol=1e-12)
    tr0, dtr0, _ = sech_reference(0.0, q1d, b1, b2, tm, tf)
    x_start = [tr0, back.y[0, -1], dtr0, back.y[1, -1]]
    # the planner's cost of the known parameters is (close to) zero
    q, v = cost.passive_end_states(x_start, q1d, b1, b2, tm, tf, ROBOT.coupling_gain,
                                   n_steps=PARAMS.final_steps)
    assert abs(q[0] - goal) + abs(v[0]) < 1e-7
    plan = plan_move(x_start, q1d, goal, ROBOT, PARAMS, seed=4)
    assert plan.success, plan.reason
    assert plan.cost <= PARAMS.epsilon
    assert plan.q2_goal == pytest.approx(goal, abs=1e-12)
    x_end = full_model_end_state(x_start, q1d, plan)
    assert abs(x_end[1] - goal) + abs(x_end[3]) < 1e-3


def test_deterministic_for_a_seed(switch_states):
    x_start, q1d, q2d = switch_states['case3']
    a = plan_move(x_start, q1d, q2d, ROBOT, PARAMS, seed=7)
    b = plan_move(x_start, q1d, q2d, ROBOT, PARAMS, seed=7)
    assert dataclasses.replace(a, wall_s=0.0) == dataclasses.replace(b, wall_s=0.0)
    others = [plan_move(x_start, q1d, q2d, ROBOT, PARAMS, seed=s) for s in (8, 9)]
    assert any(o.b1 != a.b1 for o in others)            # the seed matters
    assert plan_move(x_start, q1d, q2d, ROBOT, dataclasses.replace(PARAMS, seed=7)).b1 == a.b1


def test_goal_counts_modulo_two_pi(switch_states):
    x_start, q1d, q2d = switch_states['case3']
    base = plan_move(x_start, q1d, q2d, ROBOT, PARAMS, seed=1)
    for shift in (TWO_PI, -2 * TWO_PI):
        shifted = plan_move(x_start, q1d, q2d + shift, ROBOT, PARAMS, seed=1)
        assert shifted.success
        assert shifted.q2_goal == pytest.approx(base.q2_goal, abs=1e-9)
    # with goal_turns = 0 only the equivalent goal nearest to the start angle is allowed
    nearest = dataclasses.replace(PARAMS, goal_turns=0)
    for seed in range(3):
        plan = plan_move(x_start, q1d, q2d + 3 * TWO_PI, ROBOT, nearest, seed=seed)
        assert plan.success, plan.reason
        candidates = q2d + TWO_PI * np.arange(-5, 6)
        assert plan.q2_goal == pytest.approx(
            candidates[np.argmin(np.abs(candidates - x_start[1]))], abs=1e-9)


def test_trajectory_helper(switch_states):
    x_start, q1d, q2d = switch_states['case1']
    plan = plan_move(x_start, q1d, q2d, ROBOT, PARAMS, seed=0)
    traj = plan.trajectory(q1d)
    assert isinstance(traj, SechTrajectory)
    assert (traj.b1, traj.b2, traj.tm, traj.tf) == (plan.b1, plan.b2, plan.tm, plan.tf)
    with pytest.raises(ValueError):
        PlanResult(success=False, reason='x').trajectory(q1d)


GOOD = ([0.1, 3.39, 5e-5, 0.39], 0.1, 7 * math.pi / 6)


@pytest.mark.parametrize('kwargs, words', [
    (dict(x_start=[0.1, math.nan, 0.0, 0.0]), 'not finite'),
    (dict(x_start=[0.1, 0.0, math.inf, 0.0]), 'not finite'),
    (dict(x_start=[0.1, 0.0, 0.0]), 'need 4 numbers'),
    (dict(x_start='abc'), 'start state'),
    (dict(q1d=math.nan), 'target not finite'),
    (dict(q2d=math.inf), 'target not finite'),
    (dict(q2d=None), 'must be numbers'),
    (dict(time_budget_s=0.0), 'time budget'),
    (dict(time_budget_s=-1.0), 'time budget'),
    (dict(seed=-3), 'bad seed'),
    (dict(p2=0.0), 'gains'),
    (dict(planner_params=dataclasses.replace(PARAMS, w_min=8.0, w_max=3.0)), 'bad bounds'),
    (dict(planner_params=dataclasses.replace(PARAMS, w_min=0.0)), 'tm < tf'),
    (dict(planner_params=dataclasses.replace(PARAMS, b_min=1.0, b_max=-1.0)), 'bad bounds'),
    (dict(planner_params=dataclasses.replace(PARAMS, b_max=math.nan)), 'bad bounds'),
    (dict(planner_params=dataclasses.replace(PARAMS, mutation=math.nan)), 'mutation'),
])
def test_bad_input_gives_failure_with_reason(kwargs, words):
    args = dict(x_start=GOOD[0], q1d=GOOD[1], q2d=GOOD[2], robot=ROBOT, planner_params=PARAMS)
    args.update(kwargs)
    plan = plan_move(**args)
    assert plan.success is False
    assert words in plan.reason
    assert plan.evaluations == 0


def test_unreachable_within_bounds_is_reported():
    tiny = dataclasses.replace(PARAMS, b_min=-0.02, b_max=0.02, restarts=3)
    plan = plan_move(*GOOD, ROBOT, tiny, seed=0)
    assert plan.success is False
    assert plan.reason.startswith("not reachable within the planner's bounds (best k=")
    assert plan.cost > PARAMS.epsilon and plan.evaluations > 0


def test_time_budget_is_kept():
    tiny = dataclasses.replace(PARAMS, b_min=-0.02, b_max=0.02)   # unreachable: runs to the end
    plan = plan_move(*GOOD, ROBOT, tiny, seed=0, time_budget_s=0.05)
    assert plan.success is False and 'time budget' in plan.reason
    assert plan.wall_s < 0.5


def test_progress_callback(switch_states):
    x_start, q1d, q2d = switch_states['case2']
    seen = []
    plan = plan_move(x_start, q1d, q2d, ROBOT, PARAMS, seed=2,
                     progress=lambda g, k: seen.append((g, k)))
    assert [g for g, _ in seen] == list(range(1, plan.generations + 1))
    assert all(math.isfinite(k) and k >= 0.0 for _, k in seen)


def test_end_speed_constant():
    # 18 sech 9 tanh 9 against eq. (6) evaluated at tf
    _, vel, _ = sech_reference(10.0, 0.0, 0.0, 1.0, 4.0, 10.0)
    assert abs(vel) == pytest.approx(END_SPEED_PER_B2_OVER_W2 / 6.0, rel=1e-12)


def test_yaml_matches_schema():
    # the force bound is the one value limits.max_effort_n (schema ForceLimit), which the
    # field carries when read (issue 13: 2 N; PlannerParams() alone means no bound)
    from pr_robot_model.params import ForceLimit
    assert load_planner_params() == PlannerParams(max_effort=ForceLimit().max_effort_n)


def test_search_biases_shorten_or_soften(switch_states):
    """duration_weight trades effort for a shorter stage 2; accel_weight the other way."""
    from pr_robot_planner.de_planner import peak_reference_acceleration
    x_start, q1d, q2d = switch_states['case1']

    def plans(**kw):
        pp = dataclasses.replace(PARAMS, **kw)
        out = [plan_move(x_start, q1d, q2d, ROBOT, pp, seed=s) for s in range(6)]
        assert all(p.success for p in out)
        return out

    plain, short = plans(), plans(duration_weight=0.05)
    gentle = plans(accel_weight=0.03, duration_weight=0.05)
    assert np.median([p.tf for p in short]) < np.median([p.tf for p in plain]) - 1.0
    peak = [[peak_reference_acceleration(p.b1, p.b2, p.tm, p.tf - p.tm) for p in ps]
            for ps in (short, gentle)]
    assert np.median(peak[1]) < 0.7 * np.median(peak[0])
