"""
``pr-robot sweep``: robustness of the two modes against plant-model error and noise (issue 7).

Runs the offline move (:func:`pr_robot_control.offline.simulate`, force held every
``--control-period``) for every case × condition × mode, where the conditions are: the nominal
plant; each single parameter of ``--params`` scaled by 1 + each of ``--errors`` (the
controller and the planner keep the nominal model); σ = ``--noise`` on the measured q1, q2
for ``--seeds`` noise seeds; and (unless ``--no-combined``) each parameter error together
with that noise, for the same seeds. Prints one JSON object per run (``--jsonl``) or a table
of the final errors |q2 − q2_goal| (rad) and |q̇2| (rad/s) at tf, median and worst over the
seeds.

``--max-effort N`` bounds the stage-2 force the plans may ask for: the DE planner's
``max_effort`` and the re-plan bound (``correction.max_effort``), in the corrected mode only
(the paper mode stays as published, unbounded); the law itself is not saturated.
``--latency S``: the corrected mode's run-ahead (``correction.latency_s``: a re-plan from the
state at t takes effect at t + S).

Example::

    pr-robot sweep --cases case1 case2 --errors 0.05 0.1 --seeds 10 --workers 2 --out sweep.json

Exit 0 when every run reached DONE, 1 otherwise, 2 on bad usage.
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
import json
import math
import sys
from typing import Any, Optional

import numpy as np


def register(subparsers: Any) -> None:
    """Add the ``sweep`` subcommand to the ``pr-robot`` parser."""
    parser = subparsers.add_parser(
        'sweep', help='robustness sweep: cases x model error x noise, paper vs corrected mode',
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--cases', nargs='+', default=['case1', 'case2', 'case3'])
    parser.add_argument('--params', nargs='*', default=['m2', 'l2', 'J2'],
                        help='plant parameters to perturb one at a time')
    parser.add_argument('--errors', nargs='*', type=float, default=[0.05, 0.10],
                        help='relative errors (0.1 = +10 %%)')
    parser.add_argument('--noise', type=float, default=1e-3,
                        help='sigma (m, rad) of the position noise condition (0: none)')
    parser.add_argument('--seeds', type=int, default=10, help='noise seeds (default 10)')
    parser.add_argument('--modes', nargs='+', choices=('paper', 'corrected'),
                        default=['paper', 'corrected'])
    parser.add_argument('--control-period', type=float, default=1e-3, metavar='S')
    parser.add_argument('--hold', type=float, default=0.0, metavar='S',
                        help='hold after tf (default 0: the errors are taken at tf)')
    parser.add_argument('--workers', type=int, default=1, help='processes (default 1)')
    parser.add_argument('--out', metavar='FILE.json', help='write all runs as a JSON list')
    parser.add_argument('--jsonl', action='store_true', help='print one JSON line per run')
    parser.add_argument('--params-file', metavar='FILE', default=None,
                        help='parameters file (default: config/pr_robot.yaml)')
    parser.add_argument('--no-combined', dest='combined', action='store_false',
                        help='no parameter-error x noise conditions')
    parser.add_argument('--max-effort', type=float, default=None, metavar='N',
                        help='force bound of the plans and re-plans (default: the config)')
    parser.add_argument('--latency', type=float, default=None, metavar='S',
                        help='corrected mode: re-plans take effect S s after their state '
                             '(default: correction.latency_s of the config)')
    parser.set_defaults(func=run, parser=parser)


def conditions(params, errors, noise: float, seeds: int,
               combined: bool = False) -> list[dict[str, Any]]:
    """
    Return the list of conditions {'label', 'factors', 'noise', 'noise_seed'}.

    Nominal; each single error (no noise); the noise alone for each seed; with ``combined``
    each single error with the noise for each seed (label '<error> + noise <σ>').
    """
    out = [{'label': 'nominal', 'factors': {}, 'noise': 0.0, 'noise_seed': 0}]
    singles = [(f'{name} {err * 100:+g} %', {name: 1.0 + err})
               for name in params for err in errors]
    for label, factors in singles:
        out.append({'label': label, 'factors': factors, 'noise': 0.0, 'noise_seed': 0})
    if noise > 0.0:
        for seed in range(seeds):
            out.append({'label': f'noise {noise:g}', 'factors': {}, 'noise': noise,
                        'noise_seed': seed})
        if combined:
            for label, factors in singles:
                for seed in range(seeds):
                    out.append({'label': f'{label} + noise {noise:g}', 'factors': factors,
                                'noise': noise, 'noise_seed': seed})
    return out


def run_one(job: dict[str, Any]) -> dict[str, Any]:
    """Run one move of the sweep and return its record (plain JSON types)."""
    from dataclasses import replace

    from pr_robot_control.correction import load_correction
    from pr_robot_control.laws import load_gains
    from pr_robot_control.offline import simulate
    from pr_robot_model.params import load_cases, load_robot
    from pr_robot_planner.de_planner import load_planner_params
    path = job.get('params_file')
    robot = load_robot(path)
    case = load_cases()[job['case']]
    planner, correction = load_planner_params(path), load_correction(path)
    # a plan that does not depend on the machine's speed: DE ends by its own rules, not by
    # the wall-time budget (the suite's plans take well under 2 s unloaded)
    planner = replace(planner, time_budget_s=max(planner.time_budget_s, 60.0))
    if job.get('max_effort') is not None and job['mode'] == 'corrected':
        planner = replace(planner, max_effort=job['max_effort'])
        correction = replace(correction, max_effort=job['max_effort'])
    if job.get('latency') is not None:
        correction = replace(correction, latency_s=job['latency'])
    res = simulate(case['x0'], case['target'], robot, load_gains(path), planner, 0,
                   control_period=job['control_period'], hold_s=job['hold'], case=job['case'],
                   mode=job['mode'], correction=correction,
                   plant=robot.scaled(**job['factors']), noise_std=job['noise'],
                   noise_seed=job['noise_seed'])
    summary = res.summary()
    err = summary['final']['error']
    return {**{k: job[k] for k in ('case', 'mode', 'label', 'factors', 'noise', 'noise_seed')},
            'success': bool(res.success), 'reason': res.reason,
            'q2_error': None if err['q2'] is None else abs(err['q2']),
            'dq2': None if err['dq2'] is None else abs(err['dq2']),
            'q1_error': None if err['q1'] is None else abs(err['q1']),
            'stage2_max_force': summary['stage2']['max_abs_force'],
            'stage1_s': summary['stage1']['end_s'],
            'tf_s': summary['stage2']['end_s'],
            'replans': summary.get('correction', {}).get('replans', 0),
            'replan_max_wall_s': summary.get('correction', {}).get('max_wall_s'),
            'replan_max_cpu_s': max((r.cpu_s for _, r in res.replans), default=None),
            'replan_max_sims': max((r.simulations for _, r in res.replans), default=None),
            'replan_first_sims': res.replans[0][1].simulations if res.replans else None,
            'latency_s': job.get('latency')}


def table(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Group records by (case, label, mode): median and worst |q2 error|, |q̇2|, successes."""
    groups: dict[tuple, list] = {}
    for rec in records:
        groups.setdefault((rec['case'], rec['label'], rec['mode']), []).append(rec)
    rows = []
    for (case, label, mode), recs in groups.items():
        q2 = [r['q2_error'] if r['q2_error'] is not None else math.inf for r in recs]
        dq2 = [r['dq2'] if r['dq2'] is not None else math.inf for r in recs]
        rows.append({'case': case, 'condition': label, 'mode': mode, 'runs': len(recs),
                     'done': sum(r['success'] for r in recs),
                     'q2_median': float(np.median(q2)), 'q2_worst': float(np.max(q2)),
                     'dq2_median': float(np.median(dq2)), 'dq2_worst': float(np.max(dq2))})
    return rows


def format_table(rows: list[dict[str, Any]]) -> str:
    """Return the rows as a markdown table."""
    lines = ['| case | condition | mode | done | median abs q2 err (rad) | worst | '
             'median abs dq2 (rad/s) | worst |', '|---|---|---|---|---|---|---|---|']
    for r in rows:
        lines.append(f"| {r['case']} | {r['condition']} | {r['mode']} | {r['done']}/{r['runs']}"
                     f" | {r['q2_median']:.1e} | {r['q2_worst']:.1e} | {r['dq2_median']:.1e} | "
                     f"{r['dq2_worst']:.1e} |")
    return '\n'.join(lines)


def sweep(cases, params, errors, noise, seeds, modes, control_period, hold, workers,
          params_file: Optional[str] = None, on_record=None, combined: bool = False,
          max_effort: Optional[float] = None,
          latency: Optional[float] = None) -> list[dict[str, Any]]:
    """Run the whole sweep; return the records (in job order)."""
    jobs = [{'case': case, 'mode': mode, 'control_period': control_period, 'hold': hold,
             'params_file': params_file, 'max_effort': max_effort, 'latency': latency, **cond}
            for case in cases for cond in conditions(params, errors, noise, seeds, combined)
            for mode in modes]
    records = []
    if workers <= 1:
        for job in jobs:
            records.append(run_one(job))
            if on_record:
                on_record(records[-1])
        return records
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for rec in pool.map(run_one, jobs):
            records.append(rec)
            if on_record:
                on_record(rec)
    return records


def run(args: argparse.Namespace) -> int:
    """Run the ``sweep`` subcommand; return the exit code."""
    parser = args.parser
    if args.seeds < 1 or args.workers < 1:
        parser.error('--seeds and --workers must be >= 1')
    if not (args.control_period > 0.0 and math.isfinite(args.control_period)):
        parser.error('--control-period must be > 0')
    if args.noise < 0.0 or any(not math.isfinite(e) or e <= -1.0 for e in args.errors):
        parser.error('--noise must be >= 0 and every --errors value > -1')
    for name in ('max_effort', 'latency'):
        value = getattr(args, name)
        if value is not None and not (math.isfinite(value) and value >= 0.0):
            parser.error(f'--{name.replace("_", "-")} must be >= 0')
    from pr_robot_model.params import load_cases
    known = load_cases()
    for case in args.cases:
        if case not in known:
            parser.error(f'unknown case {case!r} (known: {", ".join(sorted(known))})')

    def emit(rec):
        if args.jsonl:
            sys.stdout.write(json.dumps(rec) + '\n')
            sys.stdout.flush()
    records = sweep(args.cases, args.params, args.errors, args.noise, args.seeds, args.modes,
                    args.control_period, args.hold, args.workers, args.params_file, emit,
                    combined=args.combined, max_effort=args.max_effort, latency=args.latency)
    if args.out:
        with open(args.out, 'w', encoding='utf-8') as stream:
            json.dump(records, stream, indent=1)
    if not args.jsonl:
        print(format_table(table(records)))
    return 0 if all(r['success'] for r in records) else 1
