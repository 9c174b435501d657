"""
The runs behind the README's "What it does, measured" tables (not a test): every
``pr-robot simulate`` run of the shipped-defaults table (cases 1-3 x seeds 0-19), of the paper's
method (``--mode paper --max-effort 0``, same seeds) and the six direct moves
(``--objective min_time|min_effort``), two at a time; all JSON summaries written to FILE.

Run: ``.venv/bin/python bench/readme_tables.py FILE.json`` (~2.5 min on 2 quiet cores).
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
import json
from pathlib import Path
import subprocess
import sys

PR_ROBOT = Path(sys.executable).with_name('pr-robot')


def run(args: list[str]) -> tuple[list[str], dict]:
    out = subprocess.run([str(PR_ROBOT), 'simulate', *args, '--json'], capture_output=True,
                         text=True, check=False)
    return args, json.loads(out.stdout)


def jobs() -> list[list[str]]:
    out = []
    for case in ('case1', 'case2', 'case3'):
        for seed in range(20):
            out.append(['--case', case, '--seed', str(seed)])
            out.append(['--case', case, '--seed', str(seed), '--mode', 'paper',
                        '--max-effort', '0'])
        for objective in ('min_time', 'min_effort'):
            out.append(['--case', case, '--objective', objective])
    return out


def main() -> None:
    if len(sys.argv) != 2:
        sys.exit('usage: readme_tables.py FILE.json')
    with ThreadPoolExecutor(2) as pool:
        results = list(pool.map(run, jobs()))
    Path(sys.argv[1]).write_text(json.dumps(
        {'runs': [{'args': a, 'result': d} for a, d in results]}))


if __name__ == '__main__':
    main()
