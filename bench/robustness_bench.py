"""
Robustness benchmark (issue 7): paper vs corrected mode under plant error and noise.

Runs ``pr-robot sweep`` (:func:`pr_robot_control.sweep_cmd.sweep`) or reads its ``--jsonl``
output, then writes the table (markdown, stdout) and a plot of the final |q2 − q2_goal| per
case and condition, both modes side by side (log scale).

    python bench/robustness_bench.py --workers 2 --plot docs/img/robustness.png
    python bench/robustness_bench.py --from sweep.jsonl --plot docs/img/robustness.png
"""

import argparse
import json
import math

import numpy as np
from pr_robot_control.sweep_cmd import format_table, sweep, table


def plot(rows, path):
    """Bar plot of the median |q2 error| (worst as a tick) per case × condition, per mode."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    keys = sorted({(r['case'], r['condition']) for r in rows})
    modes = sorted({r['mode'] for r in rows})
    fig, ax = plt.subplots(figsize=(max(8, 0.6 * len(keys)), 4.5))
    width = 0.8 / len(modes)
    for j, mode in enumerate(modes):
        med, worst = [], []
        for key in keys:
            row = [r for r in rows if (r['case'], r['condition']) == key and r['mode'] == mode]
            med.append(row[0]['q2_median'] if row else math.nan)
            worst.append(row[0]['q2_worst'] if row else math.nan)
        x = np.arange(len(keys)) + j * width
        med = np.clip(np.nan_to_num(np.array(med), nan=np.nan, posinf=10.0), 1e-10, 10.0)
        ax.bar(x, med, width, label=f'{mode} (median)')
        ax.plot(x, np.clip(np.nan_to_num(np.array(worst), posinf=10.0), 1e-10, 10.0), 'k_',
                markersize=8)
    ax.axhline(5e-3, color='r', ls='--', lw=1, label='5e-3 rad target')
    ax.axhline(1e-3, color='g', ls=':', lw=1, label='1e-3 rad target (nominal)')
    ax.set_yscale('log')
    ax.set_xticks(np.arange(len(keys)) + 0.4 - width / 2)
    ax.set_xticklabels([f'{c}\n{lab}' for c, lab in keys], rotation=60, fontsize=7)
    ax.set_ylabel('|q2(tf) − q2_goal| (rad); ticks: worst; failures at 10')
    ax.set_title('Final link-angle error, 1 ms held force: paper vs corrected mode')
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--from', dest='source', metavar='FILE.jsonl')
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--seeds', type=int, default=10)
    parser.add_argument('--plot', metavar='FILE.png')
    args = parser.parse_args()
    if args.source:
        with open(args.source, encoding='utf-8') as stream:
            records = [json.loads(line) for line in stream if line.strip()]
    else:
        records = sweep(['case1', 'case2', 'case3'], ['m2', 'l2', 'J2'], [0.05, 0.1], 1e-3,
                        args.seeds, ['paper', 'corrected'], 1e-3, 0.0, args.workers)
    rows = table(records)
    rows.sort(key=lambda r: (r['case'], r['condition'], r['mode']))
    print(format_table(rows))
    if args.plot:
        plot(rows, args.plot)


if __name__ == '__main__':
    main()
