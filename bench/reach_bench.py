"""
Reach benchmark of the direct planner (issue 7), not a test: seeded random (x0, target) pairs.

Pairs: ``numpy.random.default_rng(SEED)`` draws, for each pair, x0 = [q1, q2, 0, 0] with
q1 ~ U[−1, 1] m, q2 ~ U[−π, π] rad (at rest) and a target (q1d, q2d) likewise. A pair is
excluded (and redrawn) only when it is provably unreachable: the start at rest with
|sin q2| < 1e-6 (eq. 2: q̈2 = c sin(q2) q̈1 keeps q2 there whatever the slider does; a
uniform draw hits it with probability 0, so none were excluded with the default seed).

Each pair is solved by :func:`plan_direct` (``--objective``, default min_time under
|τ1| ≤ 2 N) and executed offline in closed loop with the force held for 1 ms
(:func:`pr_robot_control.offline.simulate`, the same stage machine as the nodes); a pair
counts as solved when the move reaches DONE with |q2(tf) − q2_goal| ≤ 1e-3 rad,
|q̇2(tf)| ≤ 1e-3 rad/s and |q1(tf) − q1d| ≤ 1e-3 m. With ``--paper`` the paper's two-stage
method (stage-1 PD, DE over two sech pulses, default planner settings) runs on the same pairs
at the same sampling, for comparison.

With ``--methods shooting collocation`` both local solves of the direct planner
(``DirectParams.method``: issue 7's Gauss-Newton SQP + SLSQP, issue 15's CasADi/IPOPT
collocation) run on the same pairs in one run (plan wall median / max, reached count);
``--cases`` adds the paper's cases 1-3 (min_effort at their ``paper.final_s``); ``--optimum``
also solves the free-force optimal control problem of ``bench/collocation_bench.py`` (CasADi,
150 intervals, all goals from the straight line and from the plan) for every row and reports
the ratio plan / optimum (duration for min_time, ∫τ1² for min_effort); ``--objective both``
runs min_time and min_effort.

Run: ``nice -n 19 python bench/reach_bench.py [--seed 2026] [--pairs 20] [--paper] [--json F] [--plan-only]
[--methods shooting collocation] [--cases] [--optimum] [--objective both]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import statistics
import sys
import time

import numpy as np

from pr_robot_control.laws import load_gains
from pr_robot_control.offline import simulate
from pr_robot_planner import direct_planner
from pr_robot_planner.de_planner import load_planner_params
from pr_robot_planner.direct_planner import load_direct_params
from pr_robot_model.params import load_cases, load_robot

SEED = 2026
TOL = 1e-3
#: N, the direct moves' force bound (the README's figures; the config's force bound
#: limits.max_effort_n is 0 = none, under which min_time is refused)
BOUND_N = 2.0


def draw_pairs(seed: int, count: int) -> tuple[list[tuple[list[float], list[float]]], int]:
    """Return ``count`` (x0, target) pairs and how many draws were excluded as unreachable."""
    rng = np.random.default_rng(seed)
    pairs, excluded = [], 0
    while len(pairs) < count:
        q1, q2, q1d, q2d = rng.uniform([-1.0, -math.pi, -1.0, -math.pi],
                                       [1.0, math.pi, 1.0, math.pi])
        if abs(math.sin(q2)) < 1e-6:
            excluded += 1
            continue
        pairs.append(([float(q1), float(q2), 0.0, 0.0], [float(q1d), float(q2d)]))
    return pairs, excluded


def run_pair(x0, target, objective, robot, gains, planner_params, direct_params, seed,
             duration_s=None):
    """Run one move offline at 1 ms held force; return a row of figures."""
    cpu = {}
    plan_fn = None
    if objective != 'paper_k':
        def plan_fn(*a, **kw):
            c0 = time.process_time()
            plan = direct_planner.plan_direct(*a, **kw)
            cpu['s'] = time.process_time() - c0
            return plan
    result = simulate(x0, target, robot, gains, planner_params, seed, dt=1e-3,
                      control_period=1e-3, hold_s=1.0, objective=objective,
                      direct_params=direct_params, duration_s=duration_s, plan_fn=plan_fn,
                      max_effort_n=None if objective == 'paper_k' else BOUND_N, mode='paper')
    summary = result.summary()
    err = summary['final']['error']
    plan = result.plan
    solved = bool(summary['success'] and err['q2'] is not None
                  and abs(err['q2']) <= TOL and abs(err['dq2']) <= TOL
                  and abs(err['q1']) <= TOL)
    return {
        'x0': x0, 'target': target, 'objective': objective, 'solved': solved,
        'done': bool(summary['success']),
        'reason': result.reason or (getattr(plan, 'reason', '') if plan is not None else ''),
        'plan_wall_s': None if plan is None else float(plan.wall_s),
        'plan_cpu_s': cpu.get('s'),   # process CPU time of plan_direct (the load's share out)
        'duration_s': summary['duration_s'], 'effort_n2s': summary['effort_n2s'],
        'peak_force_n': summary['peak_force_n'], 'error': err,
        'q2_goal': summary['plan']['q2_goal'],
        'plan_duration_s': None if plan is None else float(plan.duration_s),
        'plan_effort_n2s': None if plan is None else float(plan.effort_n2s),
        'method': getattr(plan, 'method', ''), 'plan': plan,
    }


def plan_pair(x0, target, objective, robot, gains, direct_params, duration_s=None):
    """
    Plan one move (``plan_direct``) and run its executed loop (the numba kernel of the stage-2
    law with the force held 1 ms, :func:`direct_planner.run_loop`, equal to the suite's
    integrator and law to 1e-10: tests/unit/test_direct_planner.py); return a row of figures.
    """
    c0 = time.process_time()
    plan = direct_planner.plan_direct(x0, target[0], target[1], objective=objective,
                                      robot=robot, params=direct_params, max_effort_n=BOUND_N,
                                      duration_s=duration_s, control_period_s=1e-3)
    cpu = time.process_time() - c0
    err = {'q1': None, 'q2': None, 'dq2': None}
    duration = effort = peak = None
    if plan.success:
        ticks = round(plan.duration_s / 1e-3)
        run = direct_planner.run_loop(plan.reference, x0, robot, gains.p2, gains.d2, ticks,
                                      held=True)
        err = {'q1': float(run.end[0] - target[0]), 'q2': float(run.end[1] - plan.q2_goal),
               'dq2': float(run.end[3])}
        duration, effort = plan.duration_s, float(np.sum(run.forces[:ticks] ** 2) * 1e-3)
        peak = float(np.max(np.abs(run.forces[:ticks])))
    solved = bool(plan.success and abs(err['q2']) <= TOL and abs(err['dq2']) <= TOL
                  and abs(err['q1']) <= TOL and peak <= BOUND_N)
    return {
        'x0': x0, 'target': target, 'objective': objective, 'solved': solved,
        'done': bool(plan.success), 'reason': plan.reason, 'plan_wall_s': float(plan.wall_s),
        'plan_cpu_s': cpu, 'duration_s': duration, 'effort_n2s': effort,
        'peak_force_n': peak, 'error': err, 'q2_goal': plan.q2_goal,
        'plan_duration_s': float(plan.duration_s), 'plan_effort_n2s': float(plan.effort_n2s),
        'method': plan.method, 'plan': plan,
    }


def optimum(x0, target, objective, duration_s, plans, robot, gains, direct_params,
            line=False):
    """
    The free-force OCP optimum (``bench/collocation_bench.py``, 150 intervals) on the goals of
    ``plans``, from each plan's motion (from the straight line too with ``line``; slow: up to
    3000 IPOPT iterations); None if every solve failed.
    """
    import collocation_bench as cb
    f = cb.model(robot)
    tf = None if objective == 'min_time' else duration_s or direct_params.duration_s
    best = None
    ok = [p for p in plans if p is not None and p.success]
    for goal in sorted({p.q2_goal for p in ok}):
        guesses = ([None] if line else []) + [
            cb.guess_from_plan(p, x0, robot, gains, 150) for p in ok if p.q2_goal == goal]
        for guess in guesses:
            res = cb.solve_ocp(f, x0, [target[0], goal, 0.0, 0.0], 150, objective, tf, guess)
            if res is None:
                continue
            key = res['T'] if objective == 'min_time' else res['effort']
            best = key if best is None else min(best, key)
    return best


def _method_params(direct_params, method: str):
    """``collocation:R[:S:W]``: refine_spans R, ipopt_starts S, de_swings W (else config's)."""
    parts = method.split(':')
    params = dataclasses.replace(direct_params, method=parts[0], refine_spans=int(parts[1]))
    if len(parts) == 4:
        params = dataclasses.replace(params, ipopt_starts=int(parts[2]), de_swings=int(parts[3]))
    return params


def _fmt(v, spec='.2e'):
    return '-' if v is None else format(v, spec)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--seed', type=int, default=SEED, help='pair RNG seed')
    parser.add_argument('--pairs', type=int, default=20)
    parser.add_argument('--objective', choices=direct_planner.OBJECTIVES + ('both',),
                        default='min_time')
    parser.add_argument('--methods', nargs='+', default=None,
                        help="direct planner local solves: shooting, collocation, or "
                             "collocation:R (refine_spans R; collocation:0 = no refinement), "
                             "collocation:R:S:W (also ipopt_starts S, de_swings W); "
                             "default: the config's direct.method")
    parser.add_argument('--cases', action='store_true', help="also the paper's cases 1-3")
    parser.add_argument('--optimum', action='store_true',
                        help='also the free-force OCP optimum (CasADi) and the ratio')
    parser.add_argument('--optimum-line', action='store_true',
                        help='--optimum also from the straight line (slow)')
    parser.add_argument('--plan-only', action='store_true',
                        help='direct methods: plan and run the executed 1 ms loop of the plan '
                             '(run_loop) instead of the offline stage machine (faster)')
    parser.add_argument('--paper', action='store_true', help="also run the paper's method")
    parser.add_argument('--json', metavar='FILE', help='write all rows as JSON')
    parser.add_argument('--budget', type=float, default=None, metavar='S',
                        help="direct plans' time_budget_s (default: the config's; a loaded "
                             'machine needs more to compare CPU times)')
    args = parser.parse_args(argv)
    robot, gains = load_robot(), load_gains()
    planner_params, direct_params = load_planner_params(), load_direct_params()
    if args.budget is not None:
        direct_params = dataclasses.replace(direct_params, time_budget_s=args.budget)
    direct_planner.warm_up()
    for method in args.methods or [direct_params.method]:
        if method.startswith('collocation'):
            # the NLPs are built once per process (the planner node does it before serving)
            fine = int(method.split(':')[1]) if ':' in method else direct_params.refine_spans
            direct_planner.warm_up_collocation(
                dataclasses.replace(direct_params, refine_spans=fine), robot, gains.p2,
                gains.d2)
    pairs, excluded = draw_pairs(args.seed, args.pairs)
    jobs = [(f'pair {i:2d}', x0, target, None) for i, (x0, target) in enumerate(pairs)]
    if args.cases:
        for name, case in load_cases().items():
            jobs.append((name, list(case['x0']), list(case['target']),
                         case['paper']['final_s']))
    objectives = (list(direct_planner.OBJECTIVES) if args.objective == 'both'
                  else [args.objective])
    methods = args.methods or [direct_params.method]
    variants = [(o, m) for o in objectives for m in methods]
    if args.paper:
        variants.append(('paper_k', 'paper'))
    rows = []
    for label, x0, target, case_t in jobs:
        plans: dict[str, list] = {}
        for objective, method in variants:
            if method == 'paper':
                params = direct_params
            elif ':' in method:
                params = _method_params(direct_params, method)
            else:
                params = dataclasses.replace(direct_params, method=method)
            duration = case_t if objective == 'min_effort' else None
            t0 = time.perf_counter()
            if args.plan_only and objective != 'paper_k':
                row = plan_pair(x0, target, objective, robot, gains, params, duration)
            else:
                row = run_pair(x0, target, objective, robot, gains, planner_params, params, 0,
                               duration_s=duration)
            row['pair'], row['variant'] = label, f'{objective}/{method}'
            row['run_wall_s'] = time.perf_counter() - t0
            plans.setdefault(objective, []).append(row.pop('plan'))
            rows.append(row)
            err = row['error']
            print(f"{label:7s} {row['variant']:22s} x0=({x0[0]:+.3f}, {x0[1]:+.3f}) "
                  f"target=({target[0]:+.3f}, {target[1]:+.3f}) solved={row['solved']} "
                  f"T={_fmt(row['duration_s'], '.3f')} s E={_fmt(row['effort_n2s'], '.4g')} "
                  f"peak={_fmt(row['peak_force_n'], '.3f')} N "
                  f"plan={_fmt(row['plan_wall_s'], '.2f')} s "
                  f"cpu={_fmt(row['plan_cpu_s'], '.2f')} s "
                  f"err q1={_fmt(err['q1'])} q2={_fmt(err['q2'])} dq2={_fmt(err['dq2'])} "
                  f"{row['method']}"
                  + (f" reason={row['reason']!r}" if not row['done'] else ''),
                  file=sys.stderr, flush=True)
        for objective in (objectives if args.optimum else []):
            best = optimum(x0, target, objective,
                           case_t if objective == 'min_effort' else None, plans[objective],
                           robot, gains, direct_params, line=args.optimum_line)
            for row in rows:
                if row['pair'] == label and row['objective'] == objective:
                    value = (row['plan_duration_s'] if objective == 'min_time'
                             else row['plan_effort_n2s'])
                    row['optimum'] = best
                    row['ratio'] = (value / best if best and value is not None
                                    and math.isfinite(value) else None)
                    print(f"{label:7s} {row['variant']:22s} optimum={_fmt(best, '.5g')} "
                          f"ratio={_fmt(row['ratio'], '.4f')}", file=sys.stderr, flush=True)
    print(f'seed {args.seed}: {len(pairs)} pairs, {excluded} excluded as unreachable '
          '(|sin q2| < 1e-6 at rest)' + (' + cases 1-3' if args.cases else ''))
    print('| objective / method | solved | done | median / max plan wall s | median / max plan '
          'CPU s | median T s | median |q2 err| | ratio to optimum median / max | fallbacks |')
    print('|---|---|---|---|---|---|---|---|---|')
    for objective, method in variants:
        sel = [r for r in rows if r['variant'] == f'{objective}/{method}']
        walls = [r['plan_wall_s'] for r in sel if r['plan_wall_s'] is not None]
        cpus = [r['plan_cpu_s'] for r in sel if r.get('plan_cpu_s') is not None]
        durations = [r['duration_s'] for r in sel if r['duration_s'] is not None]
        q2e = [abs(r['error']['q2']) for r in sel if r['error']['q2'] is not None]
        ratios = [r['ratio'] for r in sel if r.get('ratio') is not None]
        fallbacks = sum('fallback' in (r['method'] or '') for r in sel)
        print(f"| {objective} / {method} | {sum(r['solved'] for r in sel)}/{len(sel)} | "
              f"{sum(r['done'] for r in sel)}/{len(sel)} | "
              f"{_fmt(statistics.median(walls) if walls else None, '.2f')} / "
              f"{_fmt(max(walls) if walls else None, '.2f')} | "
              f"{_fmt(statistics.median(cpus) if cpus else None, '.2f')} / "
              f"{_fmt(max(cpus) if cpus else None, '.2f')} | "
              f"{_fmt(statistics.median(durations) if durations else None, '.2f')} | "
              f"{_fmt(statistics.median(q2e) if q2e else None)} | "
              + (f'{statistics.median(ratios):.4f} / {max(ratios):.4f}' if ratios else '-')
              + f' | {fallbacks} |')
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as stream:
            json.dump({'seed': args.seed, 'excluded': excluded, 'rows': rows}, stream, indent=1)
    return 0


if __name__ == '__main__':
    sys.exit(main())
