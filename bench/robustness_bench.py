"""
Robustness benchmark (issue 7): paper vs corrected mode under plant error and noise.

Runs ``pr-robot sweep`` (:func:`pr_robot_bringup.verb.sweep.sweep`: cases 1-3 × {nominal,
+5 %, +10 % on m2, l2, J2} × {no noise, σ = 1e-3 for ``--seeds`` seeds}, both modes) or reads
the ``--jsonl`` output of one or more sweeps, then writes the table (markdown, stdout) and a
plot of the final |q2 − q2_goal| per case and condition, the modes side by side (log scale).
Records of a corrected run with a run-ahead latency L > 0 form their own mode
'corrected L=…s', so an instantaneous and a run-ahead sweep can be compared in one table.

    nice -n 19 python bench/robustness_bench.py --workers 2 --max-effort 20 \\
        --plot docs/img/robustness.png
    python bench/robustness_bench.py --from a.jsonl b.jsonl --plot docs/img/robustness.png
"""

import argparse
import json
import math

import numpy as np
from pr_robot_bringup.verb.sweep import format_table, sweep, table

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


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--from', dest='sources', nargs='+', metavar='FILE.jsonl')
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--seeds', type=int, default=10)
    parser.add_argument('--max-effort', type=float, default=None, metavar='N')
    parser.add_argument('--latency', type=float, default=None, metavar='S')
    parser.add_argument('--plot', metavar='FILE.png')
    args = parser.parse_args()
    if args.sources:
        records = []
        for src in args.sources:
            with open(src, encoding='utf-8') as stream:
                records += [json.loads(line) for line in stream if line.strip()]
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


if __name__ == '__main__':
    main()
