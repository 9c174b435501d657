"""
Closed-loop direct moves under model error and noise (issue 13), a benchmark, not a test.

Every move is run offline as ``pr-robot simulate ... --control-period 0.001 --max-effort 2
--mode corrected`` does (:func:`pr_robot_control.offline.simulate`: force held 1 ms, the
controller saturating at 2 N, the direct plan and its re-plans bounded by it, the corrected
mode's :class:`~pr_robot_control.correction.Corrector` re-planning the spline from the
measured state with the identified plant, the default 10 s hold) and judged at the end of the
hold on all four errors (tolerance 1e-3 each, ``success``).

Moves: the paper's cases 1-3 (config/cases.yaml; min_effort at the case's paper.final_s) and
the seeded random pairs of ``bench/reach_bench.py`` (min_effort at direct.duration_s);
variants: nominal, m2 / l2 / J2 × 0.9 and 1.1 (the simulated plant; the controller and planner
keep the nominal model), and σ = 1e-3 m, rad noise on the measured positions (nominal plant).
``--pair-variants`` chooses the variants of the random pairs (default nominal and noise).
The direct planner gets a 60 s wall-time budget (``BUDGET_S``; 10 s configured) so that a
loaded machine does not fail plans: planning speed is measured elsewhere (docs/direct.md).

``--grid`` runs every move over the issue's grid instead: {nominal, m2 / l2 / J2 × 0.9, 1.1}
× {no noise, noise} (variants such as ``m2=1.1+noise``).

Run: ``nice -n 19 python bench/direct_robustness_bench.py [--workers 2] [--pairs 20]
[--objectives min_time min_effort] [--grid] [--json F]``.
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
import json
import statistics
import sys
import time

BOUND_N = 2.0
#: s, the direct planner's wall-time budget here (10 s configured): on a loaded machine a
#: plan can run out of it and fail, and planning speed is not what this benchmark measures
BUDGET_S = 60.0
TOL = 1e-3
VARIANTS = ('nominal', 'm2=0.9', 'm2=1.1', 'l2=0.9', 'l2=1.1', 'J2=0.9', 'J2=1.1', 'noise')
#: the issue's grid: {nominal, ±10 % on m2, l2, J2} × {no noise, σ = 1e-3} (``--grid``)
GRID = tuple(v for plant in VARIANTS[:-1]
             for v in (plant, 'noise' if plant == 'nominal' else plant + '+noise'))


def run_one(job):
    """Run one move (a dict: label, x0, target, objective, variant, duration); return a row."""
    from pr_robot_control.correction import load_correction
    from pr_robot_control.laws import load_gains
    from pr_robot_control.offline import simulate
    from pr_robot_model.params import load_robot
    from pr_robot_planner.direct_planner import load_direct_params
    robot = load_robot()
    gains = replace(load_gains(), max_effort=BOUND_N)
    plant, noise = robot, 0.0
    for part in job['variant'].split('+'):   # e.g. 'm2=1.1+noise': error and noise together
        if part == 'noise':
            noise = 1e-3
        elif part != 'nominal':
            name, factor = part.split('=')
            plant = plant.scaled(**{name: float(factor)})
    t0 = time.perf_counter()
    res = simulate(job['x0'], job['target'], robot, gains, None, 0, control_period=1e-3,
                   mode='corrected', correction=load_correction(), plant=plant,
                   noise_std=noise, objective=job['objective'],
                   direct_params=replace(load_direct_params(), time_budget_s=BUDGET_S),
                   max_effort_n=BOUND_N,
                   duration_s=job['duration'])
    s = res.summary()
    err = s['arrival']['error']
    within = all(v is not None and abs(v) <= TOL for v in err.values())
    return dict(job, success=s['success'], within=within, error=err,
                code=s['error_name'], duration_s=s['duration_s'],
                peak_force_n=s['peak_force_n'], replans=s['correction']['replans'],
                max_replan_s=s['correction']['max_wall_s'],
                plan_wall_s=s['plan']['wall_s'], run_wall_s=time.perf_counter() - t0)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--pairs', type=int, default=20)
    parser.add_argument('--objectives', nargs='*', default=['min_time', 'min_effort'])
    parser.add_argument('--cases', nargs='*', default=['case1', 'case2', 'case3'])
    parser.add_argument('--case-variants', nargs='*', default=list(VARIANTS))
    parser.add_argument('--pair-variants', nargs='*', default=['nominal', 'noise'])
    parser.add_argument('--grid', action='store_true',
                        help="cases and pairs over the issue's grid (model error x noise)")
    parser.add_argument('--json', metavar='FILE')
    args = parser.parse_args(argv)
    if args.grid:
        args.case_variants = args.pair_variants = list(GRID)
    sys.path.insert(0, __file__.rsplit('/', 1)[0])
    from reach_bench import draw_pairs, SEED
    from pr_robot_model.params import load_cases
    jobs = []
    cases = load_cases()
    for name in args.cases:
        case = cases[name]
        for objective in args.objectives:
            duration = case['paper']['final_s'] if objective == 'min_effort' else None
            for variant in args.case_variants:
                jobs.append(dict(label=name, x0=case['x0'], target=case['target'],
                                 objective=objective, variant=variant, duration=duration))
    pairs, _ = draw_pairs(SEED, args.pairs)
    for i, (x0, target) in enumerate(pairs):
        for objective in args.objectives:
            for variant in args.pair_variants:
                jobs.append(dict(label=f'pair{i}', x0=x0, target=target,
                                 objective=objective, variant=variant, duration=None))
    rows = []
    with ProcessPoolExecutor(args.workers) as pool:
        for row in pool.map(run_one, jobs):
            rows.append(row)
            e = row['error']
            print(f"{row['label']:7s} {row['objective']:10s} {row['variant']:8s} "
                  f"{row['code']:24s} T={row['duration_s'] or float('nan'):.3f} s "
                  f"peak={row['peak_force_n'] or float('nan'):.3f} N err "
                  + ' '.join(f"{k}={v if v is None else format(v, '.1e')}"
                             for k, v in e.items()), file=sys.stderr, flush=True)
    print('| objective | moves | variant | within 1e-3 (all four, end of hold) | success = within '
          '| max peak N | median T s | median / max re-plan s |')
    print('|---|---|---|---|---|---|---|---|')
    for objective in args.objectives:
        for group in ('case', 'pair'):
            for variant in dict.fromkeys(r['variant'] for r in rows):
                sel = [r for r in rows if r['objective'] == objective
                       and r['label'].startswith(group) and r['variant'] == variant]
                if not sel:
                    continue
                peaks = [r['peak_force_n'] for r in sel if r['peak_force_n'] is not None]
                times = [r['duration_s'] for r in sel if r['duration_s'] is not None]
                walls = [r['max_replan_s'] for r in sel if r['max_replan_s'] is not None]
                print(f"| {objective} | {'cases 1-3' if group == 'case' else 'random pairs'} | "
                      f"{variant} | {sum(r['within'] for r in sel)}/{len(sel)} | "
                      f"{sum(r['within'] == r['success'] for r in sel)}/{len(sel)} | "
                      f"{max(peaks, default=float('nan')):.3f} | "
                      f"{statistics.median(times) if times else float('nan'):.2f} | "
                      f"{statistics.median(walls) if walls else float('nan'):.3f} / "
                      f"{max(walls, default=float('nan')):.3f} |")
    for objective in args.objectives:
        sel = [r for r in rows if r['objective'] == objective]
        if sel:
            print(f"\n{objective}: {sum(r['within'] for r in sel)}/{len(sel)} within 1e-3, "
                  f"{sum(r['within'] == r['success'] for r in sel)}/{len(sel)} success = "
                  'within')
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as stream:
            json.dump(rows, stream, indent=1)
    return 0


if __name__ == '__main__':
    sys.exit(main())
