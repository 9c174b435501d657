"""
Direct-collocation optimum (CasADi + IPOPT) against the direct planner (issue 7), not a test.

For the paper's cases 1-3 (``config/cases.yaml``, rest to rest) two optimal control problems on
the full model of eq. (1) (states [q1, q2, q̇1, q̇2], input τ1):

* min_time:   minimise T  s.t. |τ1| ≤ 2 N;
* min_effort: minimise ∫τ1² dt at T = the paper's total maneuver time of the case
  (``paper.final_s``: 23.0, 24.5, 22.89 s), same bound,

with x(0) = x0, x(T) = [q1d, q2d + 2πn, 0, 0]. Transcription: multiple shooting with one RK4
step per interval on ``--intervals`` (default 150) intervals, τ1 piecewise constant
(the same zero-order hold a 1 kHz controller applies, on a coarser grid), solved by IPOPT
(CasADi 3.7.2, ``bench/requirements.txt``, ``make bench-setup``). Each goal n of the planner's
three (nearest to the start ± 1 turn) is solved from two initial guesses, the straight line and
the direct planner's own motion, and the best converged optimum is reported (IPOPT is local).

Compared with :func:`pr_robot_planner.direct_planner.plan_direct` on the same problem (maneuver
time, ∫τ1², planning wall time, success, and the final error of the executed closed loop:
offline, stage-2 law of eq. 21, force held 1 ms), and with the paper's two-stage motion
(``objective='paper_k'``, same sampling) for ∫τ1² over its whole maneuver.

Run: ``nice -n 19 python bench/collocation_bench.py [--intervals 150] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import casadi as ca
import numpy as np

from pr_robot_control.laws import load_gains, stage2_force
from pr_robot_control.offline import simulate
from pr_robot_planner import direct_planner
from pr_robot_planner.de_planner import load_planner_params
from pr_robot_planner.direct_planner import load_direct_params, plan_direct
from pr_robot_model.dynamics import rk4_step
from pr_robot_model.params import load_cases, load_robot

BOUND_N = 2.0


def model(robot):
    """Return the CasADi function ẋ = f(x) + g(x) τ1 of eq. (9)-(10)."""
    x = ca.SX.sym('x', 4)
    u = ca.SX.sym('u')
    s, c = ca.sin(x[1]), ca.cos(x[1])
    inertia = robot.m2 * robot.l2 ** 2 + robot.J2
    ml = robot.m2 * robot.l2
    det = (robot.m1 + robot.m2) * inertia - (ml * s) ** 2
    cen = ml * c * x[3] ** 2
    rhs = ca.vertcat(x[2], x[3], (inertia * cen + inertia * u) / det,
                     (ml * s * cen + ml * s * u) / det)
    return ca.Function('f', [x, u], [rhs])


def solve_ocp(f, x0, xf, intervals, objective, duration=None, guess=None):
    """
    Solve one OCP by multiple shooting (RK4 per interval); return a dict or None on failure.

    ``guess``: (T, X (4, N+1), U (N,)) initial guess; default the straight line, T = 10 s.
    """
    opti = ca.Opti()
    xs = opti.variable(4, intervals + 1)
    us = opti.variable(1, intervals)
    if objective == 'min_time':
        tf = opti.variable()
        opti.subject_to(opti.bounded(0.2, tf, 100.0))
    else:
        tf = duration
    h = tf / intervals
    for k in range(intervals):
        xk, uk = xs[:, k], us[k]
        k1 = f(xk, uk)
        k2 = f(xk + h / 2 * k1, uk)
        k3 = f(xk + h / 2 * k2, uk)
        k4 = f(xk + h * k3, uk)
        opti.subject_to(xs[:, k + 1] == xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4))
    opti.subject_to(xs[:, 0] == ca.DM(x0))
    opti.subject_to(xs[:, intervals] == ca.DM(xf))
    opti.subject_to(opti.bounded(-BOUND_N, us, BOUND_N))
    effort = h * ca.sumsqr(us)
    opti.minimize(tf if objective == 'min_time' else effort)
    if guess is None:
        for i in range(4):
            opti.set_initial(xs[i, :], np.linspace(x0[i], xf[i], intervals + 1))
        if objective == 'min_time':
            opti.set_initial(tf, 10.0)
    else:
        t_guess, x_guess, u_guess = guess
        opti.set_initial(xs, x_guess)
        opti.set_initial(us, np.clip(u_guess, -BOUND_N, BOUND_N).reshape(1, -1))
        if objective == 'min_time':
            opti.set_initial(tf, t_guess)
    opti.solver('ipopt', {'print_time': 0, 'ipopt.print_level': 0, 'ipopt.sb': 'yes',
                          'ipopt.max_iter': 3000, 'ipopt.tol': 1e-10})
    t0 = time.perf_counter()
    try:
        sol = opti.solve()
    except RuntimeError:
        return None
    wall = time.perf_counter() - t0
    return {'T': float(sol.value(tf)) if objective == 'min_time' else float(duration),
            'effort': float(sol.value(effort)), 'wall_s': wall,
            'peak': float(np.max(np.abs(sol.value(us))))}


def guess_from_plan(plan, x0, robot, gains, intervals):
    """Return (T, X, U) sampled from the planned closed loop on the OCP grid."""
    ref = plan.reference
    n = intervals
    forces = np.zeros(n + 1)
    states = np.zeros((4, n + 1))
    x = np.asarray(x0, dtype=float)
    states[:, 0] = x
    h = ref.tf / n
    for k in range(n):
        forces[k] = stage2_force(x, ref.sample(k * h), gains, robot)
        x = rk4_step(x, k * h, h, lambda t, s: stage2_force(s, ref.sample(t), gains, robot),
                     robot)
        states[:, k + 1] = x
    return ref.tf, states, forces[:n]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--intervals', type=int, default=150)
    parser.add_argument('--cases', nargs='*', default=['case1', 'case2', 'case3'])
    parser.add_argument('--json', metavar='FILE')
    args = parser.parse_args(argv)
    robot, gains = load_robot(), load_gains()
    planner_params, direct_params = load_planner_params(), load_direct_params()
    direct_planner.warm_up()
    f = model(robot)
    cases = load_cases()
    rows = []
    for name in args.cases:
        case = cases[name]
        x0, (q1d, q2d) = case['x0'], case['target']
        paper_T = case['paper']['final_s']
        goals = direct_planner._goals(x0[1], q2d, direct_params.goal_turns)
        for objective in ('min_time', 'min_effort'):
            duration = None if objective == 'min_time' else paper_T
            plan = plan_direct(x0, q1d, q2d, objective=objective, robot=robot,
                               params=direct_params, max_effort_n=BOUND_N,
                               duration_s=duration, control_period_s=1e-3)
            sim = simulate(x0, [q1d, q2d], robot, gains, planner_params, 0,
                           control_period=1e-3, hold_s=1.0, objective=objective,
                           direct_params=direct_params, max_effort_n=BOUND_N,
                           duration_s=duration, case=name, mode='paper')
            summ = sim.summary()
            best, walls = None, 0.0
            for goal in goals:
                xf = [q1d, goal, 0.0, 0.0]
                guesses = [None]
                if plan.success and abs(plan.q2_goal - goal) < 1e-9:
                    guesses.append(guess_from_plan(plan, x0, robot, gains, args.intervals))
                for guess in guesses:
                    res = solve_ocp(f, x0, xf, args.intervals, objective, duration, guess)
                    if res is None:
                        continue
                    walls += res['wall_s']
                    key = res['T'] if objective == 'min_time' else res['effort']
                    if best is None or key < best['key']:
                        best = dict(res, key=key, goal=goal,
                                    init='line' if guess is None else 'planner')
            row = {
                'case': name, 'objective': objective,
                'ocp': best, 'ocp_wall_s': walls,
                'plan': {'success': plan.success, 'reason': plan.reason,
                         'T': plan.duration_s, 'effort': plan.effort_n2s,
                         'peak': plan.peak_force_n, 'wall_s': plan.wall_s,
                         'q2_goal': plan.q2_goal},
                'executed': {'success': summ['success'], 'error': summ['final']['error'],
                             'T': summ['duration_s'], 'effort': summ['effort_n2s'],
                             'peak': summ['peak_force_n']},
            }
            if best is not None and plan.success:
                row['ratio'] = (plan.duration_s / best['T'] if objective == 'min_time'
                                else plan.effort_n2s / best['effort'])
            rows.append(row)
            print(json.dumps(row), file=sys.stderr, flush=True)
        paper = simulate(x0, [q1d, q2d], robot, gains, planner_params, 0, control_period=1e-3,
                         hold_s=1.0, objective='paper_k', case=name, mode='paper').summary()
        rows.append({'case': name, 'objective': 'paper_k',
                     'executed': {'success': paper['success'], 'error': paper['final']['error'],
                                  'T': paper['duration_s'], 'effort': paper['effort_n2s'],
                                  'peak': paper['peak_force_n']}})
        print(json.dumps(rows[-1]), file=sys.stderr, flush=True)

    print('| case | objective | collocation T s | ∫τ1² N²s | IPOPT s (all starts) | planner T s |'
          ' ∫τ1² N²s | peak N | plan s | ratio | executed err q1 / q2 / dq2 |')
    print('|---|---|---|---|---|---|---|---|---|---|---|')
    for row in rows:
        ex = row['executed']
        err = ex['error']
        errs = ('-' if err['q1'] is None else
                f"{err['q1']:.1e} / {err['q2']:.1e} / {err['dq2']:.1e}")
        if row['objective'] == 'paper_k':
            print(f"| {row['case']} | paper_k (executed) | - | - | - | {ex['T']:.2f} | "
                  f"{ex['effort']:.4g} | {ex['peak']:.3f} | - | - | {errs} |")
            continue
        ocp, plan = row['ocp'], row['plan']
        ocp_txt = ('failed | - | -' if ocp is None else
                   f"{ocp['T']:.3f} | {ocp['effort']:.4g} | {row['ocp_wall_s']:.1f}")
        plan_txt = ('failed: ' + plan['reason'] + ' | - | - | -' if not plan['success'] else
                    f"{plan['T']:.3f} | {plan['effort']:.4g} | {plan['peak']:.3f} | "
                    f"{plan['wall_s']:.2f}")
        ratio = f"{row['ratio']:.3f}" if 'ratio' in row else '-'
        print(f"| {row['case']} | {row['objective']} | {ocp_txt} | {plan_txt} | {ratio} | "
              f'{errs} |')
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as stream:
            json.dump(rows, stream, indent=1)
    return 0


if __name__ == '__main__':
    sys.exit(main())
