"""
``pr-robot simulate --objective`` as a process (issue 7): the direct path's JSON summary.

The move is executed offline with the force held 1 ms (as the nodes do); the summary keeps
the existing keys and adds objective, duration_s, effort_n2s and peak_force_n.
"""

import json
import os
from pathlib import Path
import subprocess
import sys

import pytest

pytestmark = pytest.mark.e2e

TIMEOUT_S = 180.0


def pr_robot(*args):
    script = Path(sys.executable).with_name('pr-robot')
    cmd = [str(script)] if script.is_file() else [sys.executable, '-m', 'pr_robot_bringup.cli']
    return subprocess.run(cmd + list(args), capture_output=True, text=True, timeout=TIMEOUT_S,
                          env=dict(os.environ), check=False)


def test_min_time_case1_lands_within_the_bound():
    out = pr_robot('simulate', '--case', 'case1', '--objective', 'min_time', '--max-effort', '2',
                   '--control-period', '0.001', '--hold', '0.5', '--json')
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    for key in ('case', 'x0', 'target', 'success', 'stage1', 'plan', 'stage2', 'final', 'hold'):
        assert key in summary
    assert summary['objective'] == 'min_time' and summary['success']
    assert summary['plan']['family'] == 'bspline5'
    assert summary['duration_s'] < 10.0 and summary['peak_force_n'] <= 2.0
    assert summary['effort_n2s'] > 0.0
    assert all(abs(v) <= 1e-3 for v in summary['final']['error'].values())


def test_min_effort_takes_the_case_duration_and_bad_usage_exits_2():
    out = pr_robot('simulate', '--case', 'case1', '--objective', 'min_effort',
                   '--control-period', '0.001', '--hold', '0.5', '--json')
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary['duration_s'] == pytest.approx(23.0)      # paper.final_s of case 1
    assert all(abs(v) <= 1e-3 for v in summary['final']['error'].values())
    # (issue 13: --mode corrected now re-plans direct moves too; a bad bound is bad usage)
    bad = pr_robot('simulate', '--case', 'case1', '--objective', 'min_time', '--max-effort',
                   '-1')
    assert bad.returncode == 2
    unreachable = pr_robot('simulate', '--x0', '0', '0', '0', '0', '--target', '0.5', '1',
                           '--objective', 'min_time', '--max-effort', '2', '--json')
    assert unreachable.returncode == 1
    assert 'sin q2 = 0' in unreachable.stderr
    # --max-effort 0 = no bound: a minimum-time move needs one (the shipped bound is 2 N)
    unbounded = pr_robot('simulate', '--case', 'case1', '--objective', 'min_time',
                         '--max-effort', '0', '--json')
    assert unbounded.returncode == 2
    assert 'min_time needs --max-effort > 0' in unbounded.stderr
