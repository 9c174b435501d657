"""Closed-loop direct moves and the stage-2 fallback through the ROS graph (issue 13).

With a 2 N force bound (``limits.max_effort_n``) and ``--correction corrected``:

* a ``min_time`` move is re-planned by the controller node exactly as ``pr-robot simulate
  --mode corrected --control-period 0.001`` re-plans it offline (same final state), lands
  within 1e-3 and keeps the force within the bound;
* the paper's method on case 2 finds no sech plan within 2 N, and stage 2 falls back to a
  direct plan from the switch state: the result's ``plan.family`` (summary ``family``) is
  ``bspline5`` and the move arrives.
"""

import json
from pathlib import Path

import pytest
from rosutil import run_pr_robot

pytestmark = [pytest.mark.e2e, pytest.mark.ros, pytest.mark.timeout(500)]

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'pr_robot.yaml'


def _bounded_params(tmp_path: Path) -> Path:
    # the shipped force bound is 2 N (issue 13): checked, not rewritten
    text = CONFIG.read_text(encoding='utf-8')
    assert text.count('      max_effort_n: 2.0 ') == 1, 'config/pr_robot.yaml: not 2 N'
    return CONFIG


def _arrived(summary):
    return all(abs(v) <= 1e-3 for v in summary['arrival']['error'].values())


def test_min_time_is_replanned_on_the_graph_as_offline(ros_env, tmp_path):
    move = ['--case', 'case2', '--objective', 'min_time', '--max-effort', '2', '--hold', '1.0',
            '--params', str(_bounded_params(tmp_path))]
    launch = run_pr_robot(['launch', *move, '--json', '--no-record', '--correction',
                           'corrected', '--log-dir', str(tmp_path / 'logs')], ros_env, 300)
    assert launch.returncode == 0, launch.stderr[-3000:]
    graph = json.loads(launch.stdout)
    offline = run_pr_robot(['simulate', *move, '--json', '--control-period', '0.001',
                            '--mode', 'corrected'], ros_env, 200)
    assert offline.returncode == 0, offline.stderr[-3000:]
    offline = json.loads(offline.stdout)
    assert offline['correction']['replans'] > 0
    assert graph['success'] and _arrived(graph) and graph['family'] == 'bspline5'
    assert graph['peak_force_n'] <= 2.0 and graph['duration_s'] == offline['duration_s']
    for a, b in zip(graph['arrival']['state'], offline['arrival']['state']):
        assert a == pytest.approx(b, rel=0.0, abs=1e-6)


def test_sech_plan_out_of_the_bound_falls_back_to_a_direct_stage2(ros_env, tmp_path):
    # case 2 with the paper's pulse widths (planner.w_max_bounded 8 s instead of the shipped
    # 20 s): the gentlest sech plan needs ~4 N, so under 2 N the sech planner fails
    text = _bounded_params(tmp_path).read_text(encoding='utf-8')
    old = '      w_max_bounded: 20.0'
    assert text.count(old) == 1, 'config/pr_robot.yaml: planner.w_max_bounded line not found'
    params = tmp_path / 'paper_pulses.yaml'
    params.write_text(text.replace(old, '      w_max_bounded: 8.0'), encoding='utf-8')
    launch = run_pr_robot(['launch', '--case', 'case2', '--seed', '0', '--hold', '1.0',
                           '--params', str(params), '--json',
                           '--no-record', '--correction', 'corrected',
                           '--log-dir', str(tmp_path / 'logs')], ros_env, 300)
    assert launch.returncode == 0, launch.stderr[-3000:]
    graph = json.loads(launch.stdout)
    assert graph['family'] == 'bspline5' and graph['plan']['family'] == 'bspline5'
    assert graph['success'] and _arrived(graph), graph['arrival']
    assert graph['stage2']['max_abs_force'] <= 2.0
