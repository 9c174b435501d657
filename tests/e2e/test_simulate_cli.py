"""
``pr-robot simulate`` as a process: the JSON contract on stdout and the exit codes 0 / 1 / 2.

Runs the installed console script when it sits next to the interpreter (the project venv),
otherwise ``python -m pr_robot_bringup.cli`` (a source checkout on PYTHONPATH).
"""

import json
import os
from pathlib import Path
import subprocess
import sys

import pytest

pytestmark = pytest.mark.e2e

TIMEOUT_S = 120.0


def pr_robot_command():
    script = Path(sys.executable).with_name('pr-robot')
    if script.is_file():
        return [str(script)]
    return [sys.executable, '-m', 'pr_robot_bringup.cli']


def run(*args):
    """Run ``pr-robot args...`` to completion; subprocess.run kills it if it overruns."""
    return subprocess.run(pr_robot_command() + list(args), capture_output=True, text=True,
                          timeout=TIMEOUT_S, env=dict(os.environ), check=False)


def one_json_object(stdout):
    lines = [line for line in stdout.splitlines() if line.strip()]
    assert len(lines) == 1, stdout
    return json.loads(lines[0])


def test_case1_json_contract():
    # the JSON contract of the paper's method (explicit since issue 13's closed-loop, 2 N
    # defaults, which tests/unit/test_defaults_land.py runs without a wall-time budget)
    proc = run('simulate', '--case', 'case1', '--json', '--seed', '3', '--mode', 'paper',
               '--max-effort', '0')
    assert proc.returncode == 0, proc.stderr
    summary = one_json_object(proc.stdout)
    assert summary['case'] == 'case1' and summary['success'] is True
    assert summary['x0'] == [0.2, -0.1, 0.0, 0.0] and summary['target'] == [-0.3, 0.3]
    err = summary['final']['error']
    assert all(abs(err[k]) <= 1e-3 for k in ('q1', 'q2', 'dq2'))
    assert summary['final']['t_s'] == pytest.approx(summary['stage2']['end_s'])
    assert summary['stage2']['end_s'] == pytest.approx(summary['stage1']['end_s']
                                                       + summary['plan']['tf'])
    assert 'done' in proc.stderr          # logs go to stderr, never into the JSON stream


def test_held_force_with_plot(tmp_path):
    png = tmp_path / 'case2.png'
    proc = run('simulate', '--case', 'case2', '--control-period', '0.001', '--hold', '1',
               '--mode', 'paper', '--max-effort', '0', '--plot', str(png), '--json')
    # issue 13: the paper's open loop (explicit since the defaults are closed loop, 2 N):
    # case 2 under a 1 ms force hold misses q2 (~2e-2 rad): exit 1, and says so
    assert proc.returncode == 1, proc.stderr
    summary = one_json_object(proc.stdout)
    assert summary['error_name'] == 'GOAL_TOLERANCE_VIOLATED' and not summary['success']
    assert 'GOAL_TOLERANCE_VIOLATED' in proc.stderr
    assert summary['hold']['duration_s'] == pytest.approx(1.0)
    assert all(isinstance(v, float) for v in summary['final']['error'].values())
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and png.stat().st_size > 20000
    print('control period 1 ms, case2 final errors:', summary['final']['error'])


def test_unreachable_move_exits_1_with_reason():
    # q2 = 0 and q2_dot = 0 stay so for any slider motion (sin q2 = 0): the link cannot move.
    proc = run('simulate', '--x0', '0', '0', '0', '0', '--target', '0.5', '1.0', '--json',
               '--hold', '0')
    assert proc.returncode == 1, proc.stderr
    summary = one_json_object(proc.stdout)
    assert summary['success'] is False and summary['final']['state'] is None
    assert "not reachable within the planner's bounds" in proc.stderr


@pytest.mark.parametrize('args', [
    ['simulate', '--x0', '0', '0', '0', '0'],                      # no target
    ['simulate', '--case', 'case9'],                               # unknown case
    ['simulate', '--case', 'case1', '--x0', '0', '0', '0', '0'],   # both
    ['simulate', '--x0', '0', 'nan', '0', '0', '--target', '0', '1'],
    ['simulate', '--case', 'case1', '--control-period', '-1'],
    ['no-such-command'],
    [],
])
def test_bad_usage_exits_2(args):
    proc = run(*args)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert proc.stdout == ''
    # one line: what is wrong, and where the usage is (no traceback, no usage dump)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and ': error: ' in lines[0] and '--help' in lines[0], proc.stderr
