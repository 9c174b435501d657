"""
Robustness benchmark of the shipped defaults (issue 13), and the paper-vs-corrected comparison
of issue 7 (``--compare-modes``).

Default: the moves (the paper's cases 1-3 and ``--pairs`` seeded random start-at-rest /
target pairs of bench/reach_bench.py, q1 ∈ [−1, 1] m, q2 ∈ [−π, π]) × the plant conditions
(nominal, ±10 % on m2, l2, J2: the controller and planners keep the nominal model) × the noise
conditions (none, σ = 1e-3 m / rad on the measured q1, q2), all at 1 kHz (force held 1 ms)
with the parameters file's defaults (correction.mode, limits.max_effort_n, tolerance.*, the
10 s hold), run by the sweep machinery (:func:`pr_robot_bringup.verb.sweep.run_jobs`, a
process pool). Per condition the table gives: runs, within tolerance (all four errors at the
end of the move, the MoveTo final_error), success == within, PLAN_FAILED, peak |τ1| max /
median, the largest of the four final errors (each in its unit) max / median, and the stage-2
re-plan wall time median / max against the 1 ms control period (a re-plan longer than the
period cannot run inside one: it "runs ahead", i.e. a real-time shell computes it in a worker
and applies it ``correction.latency_s`` later, ``pr-robot launch --mode realtime``: 0.5 s).

    nice -n 19 python bench/robustness_bench.py --workers 2 --jsonl runs/rb.jsonl
    nice -n 19 python bench/robustness_bench.py --workers 2 --plants nominal --noise none
    python bench/robustness_bench.py --from runs/rb.jsonl
    nice -n 19 python bench/robustness_bench.py --compare-modes --workers 2 --max-effort 20 \\
        --plot docs/img/robustness.png            # issue 7's table (errors at tf, hold 0)

``--compare-modes``: ``pr-robot sweep`` (cases 1-3 × {nominal, +5 %, +10 % on m2, l2, J2} ×
{no noise, σ = 1e-3 for ``--seeds`` seeds}, both modes) or the ``--from`` output of sweeps,
then the table of the final |q2 − q2_goal| at tf and a plot per case and condition (log
scale). Records of a corrected run with a run-ahead latency L > 0 form their own mode
'corrected L=…s'.
"""

import argparse
import json
import math
import os
import statistics
import sys
import time

import numpy as np
from pr_robot_bringup.verb.sweep import format_table, run_jobs, sweep, table

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from reach_bench import draw_pairs, SEED as PAIR_SEED  # noqa: E402, I001  (one pair generator)

#: the plant conditions of issue 13: label -> factors of the simulated robot
PLANTS = {'nominal': {}, **{f'{n} {e:+d} %': {n: 1.0 + e / 100.0}
                            for n in ('m2', 'l2', 'J2') for e in (-10, 10)}}
#: the noise conditions: label -> σ (m, rad)
NOISES = {'none': 0.0, '1e-3': 1e-3}
PERIOD_S = 1e-3

TARGET = 5e-3
NOMINAL_TARGET = 1e-3


def label_modes(records):
    """Give run-ahead corrected records their own mode name (in place); return them."""
    for rec in records:
        lat = rec.get('latency_s')
        if rec['mode'] == 'corrected' and lat:
            rec['mode'] = f'corrected L={lat:g}s'
    return records


def condition_order(label):
    """Sort key: nominal, single errors, noise, errors + noise."""
    return ('noise' in label, '+ noise' in label, label != 'nominal', label)


def plot(rows, path):
    """Median |q2 error| (bars) and worst (ticks) per condition, one panel per case."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    cases = sorted({r['case'] for r in rows})
    conds = sorted({r['condition'] for r in rows}, key=condition_order)
    modes = sorted({r['mode'] for r in rows}, key=lambda m: (m != 'paper', m))
    fig, axes = plt.subplots(len(cases), 1, figsize=(max(9, 0.75 * len(conds)),
                                                      3.2 * len(cases)), sharex=True)
    axes = np.atleast_1d(axes)
    width = 0.8 / len(modes)
    for ax, case in zip(axes, cases):
        for j, mode in enumerate(modes):
            med, worst = [], []
            for cond in conds:
                row = [r for r in rows if (r['case'], r['condition'], r['mode'])
                       == (case, cond, mode)]
                med.append(row[0]['q2_median'] if row else math.nan)
                worst.append(row[0]['q2_worst'] if row else math.nan)
            x = np.arange(len(conds)) + j * width
            ax.bar(x, np.clip(np.array(med), 1e-10, 10.0), width, label=f'{mode} (median)')
            ax.plot(x, np.clip(np.array(worst), 1e-10, 10.0), 'k_', markersize=7)
        ax.axhline(TARGET, color='r', ls='--', lw=1, label='5e-3 rad target')
        ax.axhline(NOMINAL_TARGET, color='g', ls=':', lw=1, label='1e-3 rad (nominal target)')
        ax.set_yscale('log')
        ax.set_ylim(1e-10, 20.0)
        ax.set_ylabel(f'{case}\n|q2(tf) − q2_goal| (rad)', fontsize=8)
    axes[0].set_title('Final link-angle error, 1 ms held force: median (bars), worst (ticks); '
                      'runs that never reached stage 2 drawn at 10', fontsize=9)
    axes[0].legend(fontsize=7, ncol=3, loc='upper left')
    axes[-1].set_xticks(np.arange(len(conds)) + 0.4 - width / 2)
    axes[-1].set_xticklabels(conds, rotation=60, ha='right', fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def misses(rows):
    """Return the corrected-mode rows whose median misses the target (5e-3; nominal 1e-3)."""
    out = []
    for r in rows:
        if r['mode'].startswith('corrected'):
            bound = NOMINAL_TARGET if r['condition'] == 'nominal' else TARGET
            if not (r['q2_median'] <= bound and r['dq2_median'] <= bound):
                out.append(r)
    return out


def read_records(sources):
    """The records of the JSON-lines files ``sources`` (a sweep's --jsonl, this bench's)."""
    records = []
    for src in sources:
        with open(src, encoding='utf-8') as stream:
            records += [json.loads(line) for line in stream if line.strip()]
    return records


def compare_modes(args):
    """Issue 7's paper-vs-corrected table (errors at tf) and plot."""
    if args.sources:
        records = read_records(args.sources)
    else:
        records = sweep(['case1', 'case2', 'case3'], ['m2', 'l2', 'J2'], [0.05, 0.1], 1e-3,
                        args.seeds, ['paper', 'corrected'], 1e-3, 0.0, args.workers,
                        combined=True, max_effort=args.max_effort, latency=args.latency)
    rows = table(label_modes(records))
    rows.sort(key=lambda r: (r['case'], condition_order(r['condition']),
                             r['mode'] != 'paper', r['mode']))
    print(format_table(rows))
    bad = misses(rows)
    print(f'\ncorrected rows missing the target: {len(bad)}'
          + ''.join(f"\n  {r['case']} {r['condition']} {r['mode']}: {r['q2_median']:.1e}"
                    for r in bad))
    for mode in sorted({r['mode'] for r in records}):
        for case in sorted({r['case'] for r in records}):
            forces = [r['stage2_max_force'] for r in records
                      if r['mode'] == mode and r['case'] == case and r['stage2_max_force']]
            if forces:
                print(f'{case} {mode}: stage-2 peak |tau1| median {np.median(forces):.1f} N, '
                      f'max {max(forces):.1f} N over {len(forces)} runs')
    if args.plot:
        plot(rows, args.plot)


def moves(pairs: int, seed: int = PAIR_SEED) -> list[dict]:
    """The moves: cases 1-3, then the seeded pairs (label 'pairNN'), as sweep job fields."""
    from pr_robot_model.params import load_cases
    out = [{'case': name, 'x0': [float(v) for v in c['x0']],
            'target': [float(v) for v in c['target']]}
           for name, c in sorted(load_cases().items())]
    drawn, _ = draw_pairs(seed, pairs)
    out += [{'case': f'pair{i:02d}', 'x0': x0, 'target': target}
            for i, (x0, target) in enumerate(drawn)]
    return out


def defaults_jobs(move_list, plants, noises) -> list[dict]:
    """Sweep jobs of the moves × plant × noise conditions with the config's defaults."""
    from pr_robot_control.correction import load_correction
    mode = load_correction().mode
    return [{**mv, 'mode': mode, 'control_period': PERIOD_S, 'hold': None,
             'params_file': None, 'max_effort': None, 'latency': None,
             'label': f'{plant}, noise {noise}', 'factors': PLANTS[plant],
             'noise': NOISES[noise], 'noise_seed': 0}
            for plant in plants for noise in noises for mv in move_list]


def within(rec) -> bool:
    """All four errors at the end of the move within their tolerances."""
    arr = rec['arrival']
    errs = [arr['error'][k] for k in ('q1', 'q2', 'dq1', 'dq2')]
    return all(e is not None and abs(e) <= arr['tolerance'][k]
               for e, k in zip(errs, ('q1', 'q2', 'dq1', 'dq2')))


def worst_error(rec) -> float:
    """The largest of the four errors at the end of the move (m, rad, m/s, rad/s)."""
    errs = [rec['arrival']['error'][k] for k in ('q1', 'q2', 'dq1', 'dq2')]
    return max(abs(e) if e is not None else math.inf for e in errs)


def _med(values):
    return statistics.median(values) if values else None


def _fmt(v, spec='.2e'):
    return '-' if v is None else format(v, spec)


def defaults_table(records) -> str:
    """The issue-13 table, one row per condition and one for all."""
    conds = []
    for rec in records:
        if rec['label'] not in conds:
            conds.append(rec['label'])
    lines = ['| condition | runs | within 1e-3 | success == within | PLAN_FAILED | '
             'peak abs tau1 max / median (N) | final error max / median (runs that ran) | '
             're-plan wall median / max, CPU max (ms) vs 1 ms |',
             '|---|---|---|---|---|---|---|---|']
    for cond in conds + ['all']:
        sel = [r for r in records if cond in ('all', r['label'])]
        peaks = [r['peak_force_n'] for r in sel if r['peak_force_n'] is not None]
        errs = [worst_error(r) for r in sel if r['error_name'] != 'PLAN_FAILED']
        meds = [r['replan_median_wall_s'] for r in sel if r.get('replan_median_wall_s')]
        maxs = [r['replan_max_wall_s'] for r in sel if r.get('replan_max_wall_s')]
        cpus = [r['replan_max_cpu_s'] for r in sel if r.get('replan_max_cpu_s')]
        med_wall, max_wall = _med(meds), max(maxs, default=None)
        fits = ('-' if med_wall is None else 'fits' if max_wall <= PERIOD_S else
                'runs ahead' if med_wall > PERIOD_S else 'runs ahead (max)')
        lines.append(
            f"| {cond} | {len(sel)} | {sum(within(r) for r in sel)} | "
            f"{sum(within(r) == r['success'] for r in sel)} | "
            f"{sum(r['error_name'] == 'PLAN_FAILED' for r in sel)} | "
            f"{_fmt(max(peaks, default=None), '.2f')} / {_fmt(_med(peaks), '.2f')} | "
            f"{_fmt(max(errs, default=None))} / {_fmt(_med(errs))} | "
            f"{_fmt(None if med_wall is None else 1e3 * med_wall, '.1f')} / "
            f"{_fmt(None if max_wall is None else 1e3 * max_wall, '.0f')}, "
            f"{_fmt(1e3 * max(cpus) if cpus else None, '.0f')} {fits} |")
    return '\n'.join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--from', dest='sources', nargs='+', metavar='FILE.jsonl',
                        help='tabulate the records of earlier runs instead of running')
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--pairs', type=int, default=20, help='random pairs (default 20)')
    parser.add_argument('--moves', nargs='*', default=None, metavar='LABEL',
                        help='only these moves (case1 ... pair19; default all)')
    parser.add_argument('--plants', nargs='+', choices=list(PLANTS), default=list(PLANTS),
                        metavar='COND', help=f'plant conditions (default all: {list(PLANTS)})'.replace('%', '%%'))
    parser.add_argument('--noise', nargs='+', choices=list(NOISES), default=list(NOISES),
                        help='noise conditions (default both)')
    parser.add_argument('--jsonl', metavar='FILE', help='append every record to FILE')
    parser.add_argument('--compare-modes', action='store_true',
                        help="issue 7's paper-vs-corrected sweep table instead")
    parser.add_argument('--seeds', type=int, default=10, help='--compare-modes: noise seeds')
    parser.add_argument('--max-effort', type=float, default=None, metavar='N',
                        help='--compare-modes: force bound')
    parser.add_argument('--latency', type=float, default=None, metavar='S',
                        help='--compare-modes: run-ahead')
    parser.add_argument('--plot', metavar='FILE.png', help='--compare-modes: the plot')
    args = parser.parse_args()
    if args.compare_modes:
        compare_modes(args)
        return 0
    if args.sources:
        records = read_records(args.sources)
    else:
        move_list = moves(args.pairs)
        if args.moves:
            move_list = [m for m in move_list if m['case'] in args.moves]
        jobs = defaults_jobs(move_list, args.plants, args.noise)
        out = open(args.jsonl, 'a', encoding='utf-8') if args.jsonl else None
        t0 = time.perf_counter()

        def on_record(rec):
            if out is not None:
                out.write(json.dumps(rec) + '\n')
                out.flush()
            print(f"{rec['case']:7s} {rec['label']:22s} {rec['error_name']:24s} within="
                  f"{within(rec)} peak={_fmt(rec['peak_force_n'], '.2f')} N "
                  f"err={_fmt(worst_error(rec))} ({time.perf_counter() - t0:.0f} s)",
                  file=sys.stderr, flush=True)
        records = run_jobs(jobs, args.workers, on_record=on_record)
        if out is not None:
            out.close()
    print(defaults_table(records))
    failed = [r for r in records if r['error_name'] == 'PLAN_FAILED']
    for rec in failed:
        print(f"\n{rec['case']} ({rec['label']}): PLAN_FAILED: {rec['error_string']}", end='')
    print()
    return 0


if __name__ == '__main__':
    sys.exit(main())
