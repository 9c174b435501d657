"""
Direct plans within their time budget (issue 16 item 3, issue 15 item 4), not a test.

Part 1, a fresh process per row (nothing loaded, nothing built): the first ``plan_direct`` of
the process with ``--budget`` and then the same request with a 60 s budget, each row's
``DirectPlan.wall_s`` (the planner's own figure) and its outcome. Part 2, in this process
after the planner node's warm-up (kernels loaded, NLPs built): hostile requests (0.01 N
min_time, 1e-4 s control period) and a valid one, each with ``--budget``.

Run: ``nice -n 10 python bench/direct_budget_bench.py [--budget 2] [--fresh 3]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

FRESH = r"""
import json, os, time
t0 = time.perf_counter()
from pr_robot_model.params import load_robot
from pr_robot_planner import direct_planner as dp
imported = time.perf_counter() - t0
robot, params = load_robot(), dp.load_direct_params()
out = {'import_s': imported, 'plans': []}
for budget in (float(os.environ['BENCH_BUDGET_S']), 60.0):
    plan = dp.plan_direct([0.0, 0.5, 0.0, 0.0], 0.4, 2.0, objective='min_time', robot=robot,
                          params=params, max_effort_n=2.0, time_budget_s=budget)
    out['plans'].append({'budget_s': budget, 'wall_s': plan.wall_s, 'success': plan.success,
                         'reason': plan.reason, 'duration_s': plan.duration_s})
print(json.dumps(out))
"""

HOSTILE = [
    ('min_time, 0.01 N', {'objective': 'min_time', 'max_effort_n': 0.01}),
    ('min_time, period 1e-4 s', {'objective': 'min_time', 'max_effort_n': 2.0,
                                 'control_period_s': 1e-4}),
    ('min_effort, period 1e-4 s', {'objective': 'min_effort', 'max_effort_n': 2.0,
                                   'control_period_s': 1e-4}),
    ('min_time, valid (1 ms)', {'objective': 'min_time', 'max_effort_n': 2.0}),
    ('min_effort, valid (1 ms)', {'objective': 'min_effort', 'max_effort_n': 2.0}),
]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--budget', type=float, default=2.0, help='s, time_budget_s')
    parser.add_argument('--fresh', type=int, default=3, help='fresh processes (part 1)')
    args = parser.parse_args(argv)
    env = {**os.environ, 'BENCH_BUDGET_S': str(args.budget)}
    print(f'part 1: first plan of a fresh process, budget {args.budget:g} s, then 60 s')
    for k in range(args.fresh):
        proc = subprocess.run([sys.executable, '-c', FRESH], capture_output=True, text=True,
                              env=env, cwd='/', timeout=600)
        if proc.returncode != 0:
            print(f'  process {k}: exit {proc.returncode}: {proc.stderr.strip()[-300:]}')
            continue
        out = json.loads(proc.stdout.strip().splitlines()[-1])
        for row in out['plans']:
            print(f"  process {k}: budget {row['budget_s']:5.1f} s -> wall_s {row['wall_s']:.2f}"
                  f" success={row['success']} {row['reason'][:90]}")
    from pr_robot_model.params import load_robot

    from pr_robot_planner import direct_planner as dp
    robot, params = load_robot(), dp.load_direct_params()
    dp.kernels_ready()
    dp.warm_up_collocation(params)
    print(f'part 2: after the warm-up, budget {args.budget:g} s')
    for name, kw in HOSTILE:
        plan = dp.plan_direct([0.0, 0.5, 0.0, 0.0], 0.4, 2.0, robot=robot, params=params,
                              time_budget_s=args.budget, **kw)
        print(f'  {name:26s} wall_s {plan.wall_s:.2f} success={plan.success} '
              f'{plan.reason[:90]}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
