"""
Benchmark of the stage-2 planner (not a test): one plan per case per seed, plus a naive baseline.

For each of the paper's three cases the stage-1 end state is measured first (RK4, 1 ms, the
stage-1 law of eq. 13 at every RK stage, exit rule of eq. 19), then :func:`plan_move` is timed
for ``--seeds`` seeds: median and worst wall time, success rate, evaluations per second. In
the same run the *naive baseline* is the very same planner (same DE, restarts and polish)
whose cost integrates each candidate with scipy's ``solve_ivp`` (RK45, rtol 1e-8) instead of
the vectorised kernel; it is timed on ``--baseline-seeds`` seeds per case and the ratio of the
evaluation rates and of the median plan times is printed. The numba JIT cost is reported
separately: a fresh process with an empty cache (compile) and one with the on-disk cache.

Run: ``python bench/plan_bench.py [--seeds 20] [--baseline-seeds 2] [--json]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
from scipy.integrate import solve_ivp

from pr_robot_control.laws import load_gains, stage1_done, stage1_force
from pr_robot_planner import cost, de_planner
from pr_robot_planner.de_planner import load_planner_params, plan_move
from pr_robot_model.dynamics import rk4_step
from pr_robot_model.params import load_cases, load_robot


def stage1_end(x0, q1d, robot, gains, dt=1e-3):
    """Return (t, x) at the stage-1 exit (eq. 19) from x0 under the law of eq. (13)."""
    x, t = np.asarray(x0, dtype=float), 0.0
    law = lambda _t, xx: stage1_force(xx, q1d, gains, robot)  # noqa: E731
    while not stage1_done(x, q1d, gains.e1, gains.e2):
        x = rk4_step(x, t, dt, law, robot)
        t += dt
    return t, x


class NaiveEndStates:
    """The baseline cost: one scipy solve_ivp per candidate (same model, same transient)."""

    def __init__(self, x_start, q1d, coupling, p2=1.0, d2=1.8, grid_beta=0.0):
        self.x_start, self.q1d, self.coupling = np.asarray(x_start, float), q1d, coupling
        self.p2, self.d2 = p2, d2

    def __call__(self, b1, b2, tm, tf, n_steps):
        q_out, v_out = np.empty(len(b1)), np.empty(len(b1))
        for i in range(len(b1)):
            def rhs(t, y, i=i):
                acc = cost.slider_acceleration(t, self.x_start, self.q1d, b1[i], b2[i], tm[i],
                                               tf[i], self.p2, self.d2)
                return [y[1], self.coupling * math.sin(y[0]) * float(acc)]
            sol = solve_ivp(rhs, (0.0, tf[i]), [self.x_start[1], self.x_start[3]], rtol=1e-8,
                            atol=1e-10)
            q_out[i], v_out[i] = sol.y[0, -1], sol.y[1, -1]
        return q_out, v_out


def jit_times() -> dict:
    """Time the first plan (after the imports) in fresh processes: empty cache, then cached."""
    code = ('import time; '
            'from pr_robot_planner.de_planner import plan_move, PlannerParams; '
            'from pr_robot_model.params import RobotParams; '
            't=time.perf_counter(); '
            'plan_move([0.1, 3.39, 5e-5, 0.39], 0.1, 3.665, RobotParams(), PlannerParams()); '
            't1=time.perf_counter(); '
            'plan_move([0.1, 3.39, 5e-5, 0.39], 0.1, 3.665, RobotParams(), PlannerParams()); '
            'print(t1-t, time.perf_counter()-t1)')
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        for label, env in (('cold_compile', {'NUMBA_CACHE_DIR': cache}),
                           ('cached', {'NUMBA_CACHE_DIR': cache})):
            res = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                                 env={**os.environ, **env}, check=True)
            first, second = (float(v) for v in res.stdout.split())
            out[label] = {'first_plan_s': first, 'second_plan_s': second}
    return out


def run_plans(states, pp, robot, seeds):
    rows = {}
    for name, (x_start, q1d, q2d) in states.items():
        plans = [plan_move(x_start, q1d, q2d, robot, pp, seed=s) for s in seeds]
        walls = [p.wall_s for p in plans]
        evals = sum(p.evaluations for p in plans)
        rows[name] = {
            'seeds': len(plans),
            'success': sum(p.success for p in plans) / len(plans),
            'median_s': statistics.median(walls),
            'worst_s': max(walls),
            'evals_per_s': evals / sum(walls),
            'median_evals': statistics.median(p.evaluations for p in plans),
            'median_tf_s': statistics.median(p.tf for p in plans if p.success),
            'max_cost': max(p.cost for p in plans),
            'walls_s': walls,
        }
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seeds', type=int, default=20)
    ap.add_argument('--baseline-seeds', type=int, default=2)
    ap.add_argument('--no-jit', action='store_true', help='skip the fresh-process JIT timing')
    ap.add_argument('--json', action='store_true')
    args = ap.parse_args(argv)

    robot, gains, pp = load_robot(), load_gains(), load_planner_params()
    states = {}
    for name, case in load_cases().items():
        q1d, q2d = case['target']
        _, x = stage1_end(case['x0'], q1d, robot, gains)
        states[name] = (x, q1d, q2d)
    plan_move(*states['case1'], robot, pp)                 # warm-up (JIT load)
    fast = run_plans(states, pp, robot, range(args.seeds))

    original = de_planner.PassiveEndStates
    de_planner.PassiveEndStates = NaiveEndStates
    try:
        # same search, but a budget that lets the slow cost finish
        naive = run_plans(states, dataclasses.replace(pp, time_budget_s=600.0), robot,
                          range(args.baseline_seeds))
    finally:
        de_planner.PassiveEndStates = original

    report = {'fast': fast, 'naive': naive,
              'ratio_evals_per_s': {n: fast[n]['evals_per_s'] / naive[n]['evals_per_s']
                                    for n in fast},
              # plan time on the same seeds (the baseline's)
              'ratio_median_s': {n: naive[n]['median_s'] / statistics.median(
                  fast[n]['walls_s'][:args.baseline_seeds]) for n in fast},
              'cpu_count': os.cpu_count()}
    if not args.no_jit:
        report['jit'] = jit_times()
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print(f'plan_move, seeds 0-{args.seeds - 1}, {os.cpu_count()} CPUs')
    print(f'{"case":6} {"success":>8} {"median ms":>10} {"worst ms":>9} {"evals/s":>9} '
          f'{"med evals":>9} {"med tf s":>8} {"max k":>9}')
    for name, r in fast.items():
        print(f'{name:6} {100 * r["success"]:7.0f}% {1e3 * r["median_s"]:10.1f} '
              f'{1e3 * r["worst_s"]:9.1f} {r["evals_per_s"]:9.0f} {r["median_evals"]:9.0f} '
              f'{r["median_tf_s"]:8.2f} {r["max_cost"]:9.2e}')
    print(f'naive baseline (solve_ivp per candidate), seeds 0-{args.baseline_seeds - 1}')
    for name, r in naive.items():
        print(f'{name:6} {100 * r["success"]:7.0f}% {1e3 * r["median_s"]:10.1f} '
              f'{1e3 * r["worst_s"]:9.1f} {r["evals_per_s"]:9.0f}   '
              f'ratio evals/s {report["ratio_evals_per_s"][name]:.0f}x, '
              f'median plan time on the same seeds {report["ratio_median_s"][name]:.0f}x')
    if 'jit' in report:
        j = report['jit']
        print(f'numba JIT: first plan in a fresh process {j["cold_compile"]["first_plan_s"]:.2f}'
              f' s with an empty cache (compile), {j["cached"]["first_plan_s"]:.2f} s with the'
              f' on-disk cache; the next plan {1e3 * j["cached"]["second_plan_s"]:.1f} ms')
    return 0


if __name__ == '__main__':
    sys.exit(main())
