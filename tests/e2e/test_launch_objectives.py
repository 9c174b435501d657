"""``pr-robot launch --objective min_time`` through the ROS graph equals ``pr-robot simulate``.

The direct move of issue 7 (no stage 1: one plan from x0 straight to the target at rest,
tracked by the stage-2 law) as console-script processes over real DDS, lockstep at 1 kHz: the
JSON summary must be the offline one of ``pr-robot simulate --objective min_time
--control-period 0.001`` within 1e-6 (same core, same arithmetic, only carried over DDS),
including the new ``objective``, ``duration_s``, ``effort_n2s``, ``peak_force_n`` keys.
Both commands get the same parameters file with a generous ``direct.time_budget_s``: the
direct planner stops taking new starts when its wall budget is spent, so on a loaded machine
a tight budget could give the two processes different plans.
"""

import json
from pathlib import Path
import sys

import pytest
from rosutil import json_numbers, run_pr_robot

pytestmark = [pytest.mark.e2e, pytest.mark.ros, pytest.mark.timeout(400)]

MOVE = ['--case', 'case1', '--objective', 'min_time', '--hold', '1.0']


def _params(tmp_path):
    from pr_robot_model.params import config_dir
    import yaml

    doc = yaml.safe_load((Path(config_dir()) / 'pr_robot.yaml').read_text(encoding='utf-8'))
    doc['pr_planner']['ros__parameters']['direct']['time_budget_s'] = 60.0
    # a 2 N actuator: the one force bound, read by the controller (saturation, its requests),
    # the planner and the offline run alike (issue 12; the config's 0 = none)
    doc['/**']['ros__parameters']['limits']['max_effort_n'] = 2.0
    path = tmp_path / 'params.yaml'
    path.write_text(yaml.safe_dump(doc), encoding='utf-8')
    return ['--params', str(path)]


def test_launched_min_time_move_equals_the_offline_simulation(ros_env, tmp_path):
    params = _params(tmp_path)
    # open loop in q2 (--correction paper), so the summary's plan is the planner's and every
    # number compares with the offline run; the corrected direct move through the graph:
    # tests/e2e/test_launch_direct_corrected.py
    launch = run_pr_robot(['launch', *MOVE, *params, '--correction', 'paper', '--json',
                           '--no-record', '--log-dir', str(tmp_path / 'logs')], ros_env, 300)
    assert launch.returncode == 0, launch.stderr[-3000:]
    graph = json.loads(launch.stdout)
    sim = run_pr_robot(['simulate', *MOVE, *params, '--json', '--control-period', '0.001',
                        '--mode', 'paper'], ros_env, 200)
    assert sim.returncode == 0, sim.stderr[-3000:]
    offline = json.loads(sim.stdout)
    assert graph['success'] and offline['success'], (graph.get('reason'), offline)
    assert graph['objective'] == offline['objective'] == 'min_time'
    assert graph['trace']['complete'] and graph['trace']['dt_s'] == pytest.approx(1e-3)
    for key in ('duration_s', 'effort_n2s', 'peak_force_n'):
        assert graph[key] is not None and graph[key] > 0.0, key
    assert graph['peak_force_n'] <= 2.0 + 1e-9   # limits.max_effort_n
    compared = set()
    for path, a, b in json_numbers(graph, offline):
        if path in ('.plan.wall_s', '.wall_s') or path.startswith('.hold.'):
            continue  # wall clock; the hold starts at the first 1 ms sample after tf
        assert a == pytest.approx(b, rel=0.0, abs=1e-6), path
        compared.add(path)
    assert {'.duration_s', '.effort_n2s', '.peak_force_n', '.final.error.q2'} <= compared
    assert len(compared) >= 25, sorted(compared)
    err = graph['final']['error']
    assert abs(err['q1']) <= 1e-3 and abs(err['q2']) <= 1e-3 and abs(err['dq2']) <= 1e-3


def test_plan_cli_with_an_objective(ros_env, processes, tmp_path):
    planner = processes.start([str(Path(sys.executable).parent / 'pr_planner'), '--ros-args',
                               '--params-file', _params(tmp_path)[1]])
    assert planner.wait_for_output('plan_move ready', 120.0), planner.output()
    ok = run_pr_robot(['plan', '--state', '0.2', '-0.1', '0', '0', '--target', '-0.3', '0.3',
               '--objective', 'min_time', '--max-effort', '1.5', '--json', '--wait', '90'],
              ros_env, 120)
    assert ok.returncode == 0, ok.stderr
    resp = json.loads(ok.stdout)
    assert resp['success'] and resp['objective'] == 2 and resp['family'] != 'sech2'
    assert 0.0 < resp['peak_force_n'] <= 1.5 + 1e-9 and resp['duration_s'] == resp['tf']
    assert resp['b1'] is None and len(resp['parameters']) > 5
    bad = run_pr_robot(['plan', '--state', '0.2', '-0.1', '0', '0', '--target', '-0.3', '0.3',
                '--objective', 'min_effort', '--duration', '0.05', '--json', '--wait', '90'],
               ros_env, 120)
    assert bad.returncode == 1, bad.stderr
    out = json.loads(bad.stdout)
    assert not out['success'] and 'duration_s' in out['reason'], out['reason']
