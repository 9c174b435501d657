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

Run: ``nice -n 19 python bench/reach_bench.py [--seed 2026] [--pairs 20] [--paper] [--json F]``.
"""

from __future__ import annotations

import argparse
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
from pr_robot_model.params import load_robot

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


def run_pair(x0, target, objective, robot, gains, planner_params, direct_params, seed):
    """Run one move offline at 1 ms held force; return a row of figures."""
    result = simulate(x0, target, robot, gains, planner_params, seed, dt=1e-3,
                      control_period=1e-3, hold_s=1.0, objective=objective,
                      direct_params=direct_params,
                      max_effort_n=None if objective == 'paper_k' else BOUND_N)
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
        'duration_s': summary['duration_s'], 'effort_n2s': summary['effort_n2s'],
        'peak_force_n': summary['peak_force_n'], 'error': err,
        'q2_goal': summary['plan']['q2_goal'],
    }


def _fmt(v, spec='.2e'):
    return '-' if v is None else format(v, spec)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--seed', type=int, default=SEED, help='pair RNG seed')
    parser.add_argument('--pairs', type=int, default=20)
    parser.add_argument('--objective', choices=direct_planner.OBJECTIVES, default='min_time')
    parser.add_argument('--paper', action='store_true', help="also run the paper's method")
    parser.add_argument('--json', metavar='FILE', help='write all rows as JSON')
    args = parser.parse_args(argv)
    robot, gains = load_robot(), load_gains()
    planner_params, direct_params = load_planner_params(), load_direct_params()
    direct_planner.warm_up()
    pairs, excluded = draw_pairs(args.seed, args.pairs)
    rows = []
    methods = [args.objective] + (['paper_k'] if args.paper else [])
    for i, (x0, target) in enumerate(pairs):
        for method in methods:
            t0 = time.perf_counter()
            row = run_pair(x0, target, method, robot, gains, planner_params, direct_params, 0)
            row['pair'] = i
            row['run_wall_s'] = time.perf_counter() - t0
            rows.append(row)
            err = row['error']
            print(f"pair {i:2d} {method:10s} x0=({x0[0]:+.3f}, {x0[1]:+.3f}) "
                  f"target=({target[0]:+.3f}, {target[1]:+.3f}) solved={row['solved']} "
                  f"T={_fmt(row['duration_s'], '.3f')} s E={_fmt(row['effort_n2s'], '.4g')} "
                  f"peak={_fmt(row['peak_force_n'], '.3f')} N "
                  f"plan={_fmt(row['plan_wall_s'], '.2f')} s err q1={_fmt(err['q1'])} q2={_fmt(err['q2'])} dq2={_fmt(err['dq2'])}"
                  + (f" reason={row['reason']!r}" if not row['done'] else ''),
                  file=sys.stderr, flush=True)
    print(f'seed {args.seed}: {len(pairs)} pairs, {excluded} excluded as unreachable '
          '(|sin q2| < 1e-6 at rest)')
    print('| method | solved | done | median plan s | max plan s | median T s | median |q2 err| |')
    print('|---|---|---|---|---|---|---|')
    for method in methods:
        sel = [r for r in rows if r['objective'] == method]
        walls = [r['plan_wall_s'] for r in sel if r['plan_wall_s'] is not None]
        durations = [r['duration_s'] for r in sel if r['duration_s'] is not None]
        q2e = [abs(r['error']['q2']) for r in sel if r['error']['q2'] is not None]
        print(f"| {method} | {sum(r['solved'] for r in sel)}/{len(sel)} | "
              f"{sum(r['done'] for r in sel)}/{len(sel)} | "
              f"{_fmt(statistics.median(walls) if walls else None, '.2f')} | "
              f"{_fmt(max(walls) if walls else None, '.2f')} | "
              f"{_fmt(statistics.median(durations) if durations else None, '.2f')} | "
              f"{_fmt(statistics.median(q2e) if q2e else None)} |")
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as stream:
            json.dump({'seed': args.seed, 'excluded': excluded, 'rows': rows}, stream, indent=1)
    return 0


if __name__ == '__main__':
    sys.exit(main())
