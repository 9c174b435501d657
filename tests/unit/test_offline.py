"""
The offline simulator: the whole move, its summary contract, and the paper's three cases.

The case runs use the real planner (``pr_robot_planner.de_planner.plan_move``) in-process:
3 cases × 20 seeds are planned (milliseconds each, from the stage-1 end state), and the closed
loop is run for the seeds whose plans are the extremes of each case (a 1 ms move costs ~1.3 s
of Python; the 20 plans of a case differ only in B1, B2, tm, tf).
"""

from dataclasses import dataclass, replace
import json
import math

import numpy as np
from pr_robot_control.laws import ControlGains, load_gains
from pr_robot_control.outcome import ErrorCode
from pr_robot_control.stages import Stage
from pr_robot_model.params import GoalTolerance, RobotParams, load_cases, load_robot
from pr_robot_planner.de_planner import load_planner_params
from pr_robot_planner.sech_trajectory import SechTrajectory
import pytest

from pr_robot_control import offline

ROBOT = RobotParams()
CASES = load_cases()
SEEDS = range(20)
TOL = 1e-3
#: The wall-time budget of one plan is raised in tests so that a busy CI machine cannot turn
#: a slow plan into an 'out of time' failure: the cases must succeed on their merits.
BUDGET_S = 60.0

SUMMARY_KEYS = {
    'case': None, 'x0': None, 'target': None, 'success': None,
    'stage1': {'end_s', 'state', 'max_abs_force'},
    'plan': {'b1', 'b2', 'tm', 'tf', 'cost', 'evaluations', 'wall_s', 'q2_goal'},
    'stage2': {'end_s', 'max_abs_force'},
    'final': {'t_s', 'state', 'error'},
    'hold': {'duration_s', 'state'},
    # issue 7: the executed move's objective and figures (start to tf), for both methods
    'objective': None, 'duration_s': None, 'effort_n2s': None, 'peak_force_n': None,
    # issue 13: the family stage 2 tracked ('sech2', 'bspline5'; None without a plan)
    'family': None,
    # issue 13: the verdict (the MoveTo result's) and the state it judged, at the end
    'error_code': None, 'error_name': None, 'error_string': None,
    'arrival': {'t_s', 'state', 'error', 'tolerance'},
}


@dataclass(frozen=True)
class HandPlan:
    """A fixed plan shaped like the planner's result, for tests that need no optimiser."""

    b1: float = 0.3
    b2: float = -0.25
    tm: float = 5.0
    tf: float = 11.0
    q2_goal: float = 0.3
    success: bool = True
    reason: str = 'ok'
    cost: float = 0.0
    evaluations: int = 0
    wall_s: float = 0.0

    def trajectory(self, q1d):
        return SechTrajectory(q1d, self.b1, self.b2, self.tm, self.tf)


def hand_planner(calls):
    def plan(x_start, q1d, q2d, robot, params, p2, d2, seed):
        calls.append((np.array(x_start), q1d, q2d, p2, d2, seed))
        return HandPlan(q2_goal=q2d)
    return plan


def check_summary_shape(summary):
    assert set(summary) == set(SUMMARY_KEYS)
    for key, sub in SUMMARY_KEYS.items():
        if sub is not None:
            assert set(summary[key]) == sub, key
    assert set(summary['final']['error']) == {'q1', 'q2', 'dq1', 'dq2'}
    json.loads(json.dumps(summary, allow_nan=False))


def test_the_library_mode_default_is_the_schema_default():
    from pr_robot_control.correction import CorrectionParams
    x0, target = [0.2, -0.1, 0.0, 0.0], [-0.3, 0.3]
    kwargs = dict(seed=0, hold_s=0.2, plan_fn=hand_planner([]), control_period=1e-3)
    res = offline.simulate(x0, target, ROBOT, ControlGains(), None, **kwargs)
    assert CorrectionParams().mode == 'corrected' and res.mode == 'corrected'
    assert res.summary()['correction']['replans'] >= 1   # the Corrector ran
    # a CorrectionParams passed without a mode gives its own mode
    res = offline.simulate(x0, target, ROBOT, ControlGains(), None,
                           correction=CorrectionParams(mode='paper'), **kwargs)
    assert res.mode == 'paper' and 'correction' not in res.summary()


def test_run_with_a_hand_made_plan():
    calls = []
    x0, target = [0.2, -0.1, 0.0, 0.0], [-0.3, 0.3]
    res = offline.simulate(x0, target, ROBOT, ControlGains(), None, seed=5, hold_s=3.0,
                           case='hand', plan_fn=hand_planner(calls), mode='paper')
    # a fixed plan does not aim at q2d: DONE, but a miss, and the run says so (issue 13)
    assert res.final_stage is Stage.DONE and not res.success
    assert res.outcome.code is ErrorCode.GOAL_TOLERANCE_VIOLATED
    assert res.summary()['error_code'] == -5 and 'q2 |' in res.summary()['error_string']
    # The planner was asked once, with the state measured at the switch.
    assert len(calls) == 1
    x_start, q1d, q2d, p2, d2, seed = calls[0]
    switch = res.switch_s
    k = int(np.argmin(np.abs(res.t - switch)))
    assert np.array_equal(x_start, res.x[k]) and (q1d, q2d, p2, d2, seed) == (-0.3, 0.3, 1.0,
                                                                           1.8, 5)
    assert abs(x_start[0] + 0.3) <= 5e-5 and abs(x_start[2]) <= 5e-5
    # Eq. (19) held at the switch sample and at no sample before it.
    before = res.t < switch
    assert np.all((np.abs(res.x[before, 0] + 0.3) > 5e-5) | (np.abs(res.x[before, 2]) > 5e-5))
    # A sample falls exactly on tf and on the end of the hold.
    assert res.tf_s == pytest.approx(switch + 11.0, abs=1e-12)
    assert np.min(np.abs(res.t - res.tf_s)) < 1e-12
    assert res.t[-1] == pytest.approx(res.tf_s + 3.0, abs=1e-9)
    # The time grid does not drift: full steps of 1 ms before the switch.
    assert np.allclose(np.diff(res.t[res.t <= switch]), 1e-3, atol=1e-12)
    # Stage per sample: 1 before the switch, 3 inside stage 2, 4 in the hold, 5 at the end.
    stages = res.stage
    assert set(stages[before]) == {int(Stage.STAGE1)}
    assert set(stages[(res.t >= switch) & (res.t < res.tf_s - 1e-9)]) == {int(Stage.STAGE2)}
    assert stages[-1] == int(Stage.DONE)
    s = res.summary()
    check_summary_shape(s)
    assert s['final']['t_s'] == res.tf_s and s['hold']['duration_s'] == pytest.approx(3.0)
    assert s['stage1']['max_abs_force'] == pytest.approx(
        np.max(np.abs(res.tau1[stages == int(Stage.STAGE1)])))
    # The slider tracks Tr in stage 2 (the reference handed to the plot is the one tracked).
    ref_t, ref_q1 = res.reference()
    assert np.max(np.abs(np.interp(ref_t, res.t, res.x[:, 0]) - ref_q1)) < 2e-3
    assert s['final']['error']['q1'] == pytest.approx(res.x[np.argmin(np.abs(res.t - res.tf_s)),
                                                            0] + 0.3)


def test_held_force_mode_is_a_zero_order_hold():
    calls = []
    x0, target = [0.2, -0.1, 0.0, 0.0], [-0.3, 0.3]
    cont = offline.simulate(x0, target, ROBOT, ControlGains(), None, seed=0, hold_s=1.0,
                            plan_fn=hand_planner(calls), mode='paper')
    held = offline.simulate(x0, target, ROBOT, ControlGains(), None, seed=0, hold_s=1.0,
                            control_period=0.004, plan_fn=hand_planner(calls), mode='paper')
    assert held.final_stage is Stage.DONE   # (a hand plan: not at q2d, issue 13's miss)
    # Within a control period the recorded force is constant.
    stage1 = held.t < held.switch_s
    taus = held.tau1[stage1]
    assert np.all(taus[1:4] == taus[0]) and taus[4] != taus[0]
    assert np.allclose(np.diff(held.t[stage1]), 1e-3, atol=1e-12)
    assert held.switch_s == pytest.approx(round(held.switch_s / 1e-3) * 1e-3, abs=1e-12)
    # The sampled controller is close to, but not the same as, the continuous one.
    n = min(len(cont.t), len(held.t)) // 2
    diff = np.max(np.abs(cont.x[:n] - held.x[:n]))
    assert 1e-6 < diff < 1e-2


def test_failed_plan_is_reported_not_raised():
    def refuse(*args, **kwargs):
        return HandPlan(success=False, reason="not reachable within the planner's bounds",
                        b1=math.nan, cost=0.7)
    res = offline.simulate([0.0, 0.0, 0.0, 0.0], [0.0, math.pi], ROBOT, ControlGains(), None,
                           seed=0, plan_fn=refuse, mode='paper')
    assert not res.success and res.final_stage is Stage.FAILED
    assert 'not reachable' in res.reason
    s = res.summary()
    check_summary_shape(s)
    assert s['success'] is False and s['plan']['b1'] is None and s['plan']['cost'] == 0.7
    assert s['final']['t_s'] is None and s['stage1']['end_s'] == 0.0


@pytest.mark.parametrize('bad', [dict(dt=0.0), dict(control_period=-1.0),
                                 dict(x0=[0.0, math.nan, 0.0, 0.0])])
def test_bad_arguments_raise(bad):
    kwargs = dict(x0=[0.0, 0.0, 0.0, 0.0], target=[0.1, 0.2], robot=ROBOT,
                  gains=ControlGains(), planner_params=None, seed=0,
                  plan_fn=hand_planner([]))
    kwargs.update(bad)
    with pytest.raises(ValueError):
        offline.simulate(**kwargs)


# ------------------------------------------------------------------ with the real planner
def _paper_gains():
    """The loaded gains without the shipped 2 N bound: the paper's method, unbounded."""
    return replace(load_gains(), max_effort=0.0)


def _paper_planner():
    """The loaded planner settings without the force bound (pulses 3-8 s, as published)."""
    return replace(load_planner_params(None), time_budget_s=BUDGET_S, max_effort=0.0)


def _run_case(name, seed, plan_fn=None):
    res = offline.simulate(CASES[name]['x0'], CASES[name]['target'], load_robot(),
                           _paper_gains(), _paper_planner(), seed, case=name, hold_s=1.0,
                           mode='paper', plan_fn=plan_fn)
    return name, seed, res.reason, res.summary()


def _extreme_seeds(plans):
    """Seed 0 and the seeds of the extreme plans: shortest and longest tf, largest |B1| and
    |B2|, most evaluations (at most 6 seeds; these plans bound the family's shapes)."""
    keys = (lambda p: p.tf, lambda p: -p.tf, lambda p: -abs(p.b1), lambda p: -abs(p.b2),
            lambda p: -p.evaluations)
    return sorted({0} | {min(plans, key=lambda s: (key(plans[s]), s)) for key in keys})


@pytest.fixture(scope='module')
def case_study():
    """({case: {seed: PlanResult}}, runs): each case's 20 plans from its stage-1 end state,
    made with the arguments offline.simulate passes (recorded in the case's seed-0 run), and
    the closed-loop runs (real planner inside) of seed 0 and the case's extreme seeds."""
    from pr_robot_planner.de_planner import plan_move
    plans, runs = {}, []
    for name in ('case1', 'case2', 'case3'):
        calls = []

        def recording(x_start, q1d, q2d, robot, params, p2, d2, seed):
            calls.append((np.array(x_start), q1d, q2d, robot, params, p2, d2))
            return plan_move(x_start, q1d, q2d, robot, params, p2=p2, d2=d2, seed=seed)
        runs.append(_run_case(name, 0, recording))
        assert len(calls) == 1, name
        x_start, q1d, q2d, robot, params, p2, d2 = calls[0]
        plans[name] = {seed: plan_move(x_start, q1d, q2d, robot, params, p2=p2, d2=d2,
                                       seed=seed) for seed in SEEDS}
        runs += [_run_case(name, seed) for seed in _extreme_seeds(plans[name]) if seed != 0]
    return plans, runs


@pytest.fixture(scope='module')
def case_plans(case_study):
    return case_study[0]


@pytest.fixture(scope='module')
def case_runs(case_study):
    return case_study[1]


@pytest.mark.slow
def test_every_seed_plans_and_the_extreme_plans_are_the_runs(case_plans, case_runs):
    eps = _paper_planner().epsilon   # k <= eps1 of the paper
    bad = [(name, seed, p.reason, p.cost) for name, by_seed in case_plans.items()
           for seed, p in by_seed.items() if not (p.success and p.cost <= eps)]
    assert not bad, bad
    assert len({(p.b1, p.b2, p.tm, p.tf) for by_seed in case_plans.values()
                for p in by_seed.values()}) > 3, 'the seeds should give different plans'
    assert 3 * 2 <= len(case_runs) <= 3 * 6
    for name, seed, _, s in case_runs:   # the run tracked the plan selected for it
        plan = case_plans[name][seed]
        assert [s['plan'][k] for k in ('b1', 'b2', 'tm', 'tf')] == [plan.b1, plan.b2, plan.tm,
                                                                   plan.tf], (name, seed)


def test_cases_reach_the_target_for_the_extreme_seeds(case_runs):
    bad = []
    for name, seed, reason, s in case_runs:
        check_summary_shape(s)
        err = s['final']['error']
        ok = s['success'] and all(abs(err[k]) <= TOL for k in ('q1', 'q2', 'dq1', 'dq2'))
        # q̇1(tf) is the plan's own end velocity Ṫr(tf) = −18 B2 sech 9 tanh 9 / (tf − tm) plus
        # a decayed tracking error: the controller must deliver exactly that.
        plan = s['plan']
        if ok:
            ref = SechTrajectory(s['target'][0], plan['b1'], plan['b2'], plan['tm'],
                                 plan['tf'])
            ref_pos, ref_vel, _ = ref.sample(plan['tf'])
            ok = (abs(err['dq1'] - ref_vel) <= 1e-4
                  and abs(err['q1'] - (ref_pos - s['target'][0])) <= 1e-4)
        if not ok:
            bad.append((name, seed, reason, err))
    assert not bad, f'{len(bad)} of {len(case_runs)} runs missed the target: {bad}'


def test_case_switch_matches_the_model(case_runs):
    """The stage-1 end does not depend on the seed; case 3's link is at 3.39 rad there."""
    by_case = {}
    for name, _, _, s in case_runs:
        by_case.setdefault(name, set()).add(round(s['stage1']['end_s'], 9))
    assert all(len(v) == 1 for v in by_case.values())
    switch = {name: s['stage1'] for name, seed, _, s in case_runs if seed == 0}
    assert switch['case3']['state'][1] == pytest.approx(3.39, abs=0.01)
    assert switch['case1']['state'][1] == pytest.approx(0.11, abs=0.005)
    assert switch['case1']['state'][3] == pytest.approx(0.017, abs=0.002)


def test_case_goal_is_equivalent_to_the_target(case_plans):
    for name, by_seed in case_plans.items():
        for plan in by_seed.values():
            turns = (plan.q2_goal - CASES[name]['target'][1]) / (2 * math.pi)
            assert turns == pytest.approx(round(turns), abs=1e-9)


def test_arbitrary_moves_succeed_or_fail_clearly():
    """Random (x0, target) with q1 in [−1, 1], q2 in [−π, π]: DONE, or a clear failure."""
    rng = np.random.default_rng(20261214)
    lo = np.array([-1.0, -math.pi, 0.0, 0.0])
    hi = np.array([1.0, math.pi, 0.0, 0.0])
    moves = [(rng.uniform(lo, hi), rng.uniform([-1.0, -math.pi], [1.0, math.pi]))
             for _ in range(4)]
    # sin q2 = 0 all along: the link cannot be moved at all (a documented limit).
    moves.append((np.array([0.0, 0.0, 0.0, 0.0]), np.array([0.5, 1.0])))
    params = _paper_planner()
    outcomes = []
    for x0, target in moves:
        res = offline.simulate(x0, target, ROBOT, _paper_gains(), params, seed=1, hold_s=0.5,
                               mode='paper')
        s = res.summary()
        check_summary_shape(s)
        if res.success:
            err = s['final']['error']
            assert abs(err['q1']) <= TOL and abs(err['q2']) <= TOL
            assert all(abs(v) <= TOL for v in s['arrival']['error'].values())
        elif res.outcome.code is ErrorCode.GOAL_TOLERANCE_VIOLATED:   # issue 13: a miss
            assert any(abs(v) > TOL for v in s['arrival']['error'].values())
        else:
            assert "not reachable within the planner's bounds" in res.reason, res.reason
        outcomes.append(res.success)
    assert outcomes[-1] is False


def test_plot_run_takes_plain_arrays(tmp_path):
    res = offline.simulate([0.2, -0.1, 0.0, 0.0], [-0.3, 0.3], ROBOT, ControlGains(), None,
                           seed=0, hold_s=0.5, plan_fn=hand_planner([]), mode='paper')
    from pr_robot_bringup.plotting import plot_run
    path = tmp_path / 'run.png'
    out = plot_run(res.t.tolist(), res.x.tolist(), res.tau1.tolist(), res.events(),
                   reference=res.reference(), path=path, title='hand plan', q1d=-0.3,
                   q2d=0.3, q2_goal=0.3 + 2 * math.pi)
    assert out == str(path) and path.read_bytes()[:4] == b'\x89PNG'
    assert [label for _, label in res.events()] == ['stage 1', 'stage 2', 'hold', 'done']


def test_core_modules_import_neither_rclpy_nor_matplotlib():
    import subprocess
    import sys
    code = ('import sys; sys.modules["rclpy"] = None\n'
            'import pr_robot_control.laws, pr_robot_control.stages\n'
            'import pr_robot_control.offline, pr_robot_bringup.plotting\n'
            'import pr_robot_bringup.cli, pr_robot_bringup.verb.simulate\n'
            'assert "matplotlib" not in sys.modules, "matplotlib imported at module level"\n')
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=60, check=False)
    assert proc.returncode == 0, proc.stderr


@pytest.mark.parametrize('predict', [True, False])
def test_planning_latency_holds_then_starts_from_the_predicted_state(predict):
    calls = []
    res = offline.simulate([1.0, -math.pi / 4, 0.0, 0.0], [0.1, 7 * math.pi / 6], ROBOT,
                           ControlGains(), None, seed=0, hold_s=0.5, plan_latency_s=0.3,
                           predict=predict, plan_fn=hand_planner(calls), mode='paper')
    assert res.final_stage is Stage.DONE   # (a hand plan: not at q2d, issue 13's miss)
    t0 = res.stage_times[Stage.STAGE2]
    assert t0 == pytest.approx(res.switch_s + 0.3, abs=1e-12)
    k0 = int(np.argmin(np.abs(res.t - t0)))
    assert res.t[k0] == pytest.approx(t0, abs=1e-12)
    # Between the switch and t0 the slider is held (stage 2 has not started).
    held = (res.t >= res.switch_s) & (res.t < t0 - 1e-9)
    assert set(res.stage[held]) == {int(Stage.AWAIT_PLAN)}
    assert np.max(np.abs(res.x[held, 0] - 0.1)) < 5e-5
    x_start = calls[0][0]
    if predict:   # the planner was given the state the robot really had when stage 2 began
        assert x_start == pytest.approx(res.x[k0], abs=1e-9)
    else:         # ... or the switch state, which the coasting link has left behind
        assert abs(res.x[k0, 1] - x_start[1]) > 0.1
    assert [label for _, label in res.events()][:3] == ['stage 1', 'plan', 'stage 2']


# ------------------------------------------------------------ issue 13: results that mean arrival
def test_success_is_judged_at_the_end_of_the_move_with_the_tolerance():
    x0, target = [0.2, -0.1, 0.0, 0.0], [-0.3, 0.3]
    loose = offline.simulate(x0, target, ROBOT, ControlGains(), None, seed=0, hold_s=0.5,
                             plan_fn=hand_planner([]), tolerance=GoalTolerance(*[10.0] * 4),
                             mode='paper')
    s = loose.summary()
    assert loose.success and s['success'] and s['error_code'] == 0 and s['error_string'] == ''
    assert s['error_name'] == 'SUCCESSFUL'
    # judged on the state at the end of the move (the DONE sample, the end of the hold)
    assert s['arrival']['t_s'] == pytest.approx(loose.t[-1]) and s['arrival']['state'] == \
        s['hold']['state']
    assert s['arrival']['error']['q2'] == pytest.approx(loose.x[-1, 1] - loose.q2_goal)
    assert s['arrival']['tolerance'] == {'q1': 10.0, 'q2': 10.0, 'dq1': 10.0, 'dq2': 10.0}
    tight = offline.simulate(x0, target, ROBOT, ControlGains(), None, seed=0, hold_s=0.5,
                             plan_fn=hand_planner([]), mode='paper')   # the schema's 1e-3 defaults
    s = tight.summary()
    assert not tight.success and s['success'] is False and s['error_code'] == -5
    assert s['error_name'] == 'GOAL_TOLERANCE_VIOLATED' and 'q2 |' in s['error_string']
    assert s['arrival']['tolerance']['q2'] == 1e-3


def test_the_schema_defaults_are_the_files_tolerance():
    from pr_robot_model.params import load_tolerance
    assert load_tolerance() == GoalTolerance() == GoalTolerance(1e-3, 1e-3, 1e-3, 1e-3)
    assert GoalTolerance().overridden([0.0, -1.0, 0.5, 0.0]).as_list() == [1e-3, 1e-3, 0.5,
                                                                            1e-3]
    with pytest.raises(ValueError):
        GoalTolerance().overridden([math.nan, 0.0, 0.0, 0.0])


def test_a_failed_plan_run_has_the_plan_code():
    def refuse(*args, **kwargs):
        return HandPlan(success=False, reason='no plan', evaluations=12)

    def refuse_at_once(*args, **kwargs):
        return HandPlan(success=False, reason='outside the limits', evaluations=0)
    for fn, code in ((refuse, ErrorCode.PLAN_FAILED), (refuse_at_once, ErrorCode.INVALID_GOAL)):
        res = offline.simulate([0.0, 0.5, 0.0, 0.0], [0.0, 1.0], ROBOT, ControlGains(), None,
                               seed=0, plan_fn=fn, tolerance=GoalTolerance(*[10.0] * 4),
                               mode='paper')
        assert res.outcome.code is code and not res.success
        assert res.summary()['error_code'] == int(code)


@pytest.mark.parametrize('control_period', [None, 0.004])
def test_the_offline_plant_saturates_at_the_actuator_limit_like_pr_sim(control_period):
    """Issue 16: the plant applies at most robot.max_force_n (pr_sim's actuator_force), with
    the law inside the step or held; the controller's own bound (0 = none) is not it."""
    from pr_robot_model.dynamics import actuator_force, rk4_step
    limit = 0.25   # these gains ask up to 1 N
    plant = replace(ROBOT, max_force_n=limit)
    x0, target = [0.2, -0.1, 0.0, 0.0], [-0.3, 0.3]
    gains = replace(ControlGains(), max_effort=0.0, stage1_timeout_s=3.0)
    run = offline.simulate(x0, target, ROBOT, gains, None, seed=0, hold_s=0.5, dt=1e-3,
                           control_period=control_period, plant=plant,
                           plan_fn=hand_planner([]))
    free = offline.simulate(x0, target, ROBOT, gains, None, seed=0, hold_s=0.5, dt=1e-3,
                            control_period=control_period, plan_fn=hand_planner([]))
    assert np.max(np.abs(free.tau1)) > 3 * limit       # the law asks more than the limit
    assert np.max(np.abs(run.tau1)) == pytest.approx(limit)
    assert np.all(np.abs(run.tau1) <= limit)
    if control_period is not None:   # a held force: each step is pr_sim's step (to rounding)
        for k in range(50):
            step = rk4_step(run.x[k], run.t[k], run.t[k + 1] - run.t[k],
                            actuator_force(run.tau1[k], plant), plant)
            assert np.allclose(step, run.x[k + 1], rtol=1e-12, atol=1e-15), k
    assert actuator_force(1e300, plant) == limit and actuator_force(-5.0, plant) == -limit
    assert actuator_force(0.1, plant) == 0.1


def test_close_stage_labels_are_stacked_not_drawn_over_each_other():
    # the demo's plot: 'hold 41.60 s' and the right-aligned 'done 51.60 s' overlapped (a
    # fresh-clone trial, session 10); far apart labels stay on the first level
    from pr_robot_bringup.plotting import label_levels
    # (a label is ~0.104 of the axes' width: measured with matplotlib at the plot's size)
    assert label_levels([0.0, 5.0, 41.6, 51.6], 0.0, 51.6) == [
        (0, False), (1, False), (0, False), (1, True)]
    assert label_levels([0.0, 10.0, 41.6], 0.0, 51.6) == [(0, False), (0, False), (0, False)]
    assert label_levels([0.0, 0.5, 1.0, 30.0], 0.0, 51.6) == [
        (0, False), (1, False), (2, False), (0, False)]
    assert label_levels([], 0.0, 1.0) == []
