"""The corrected mode (issue 7) through the ROS graph: ``pr-robot launch --correction
corrected`` (``correction.mode: corrected``) must land where ``pr-robot simulate --mode corrected
--control-period 0.001`` lands (same Corrector, same arithmetic), and within 1e-3 of the goal,
where the paper mode at 1 ms held force misses case 2 by ~2e-2 rad.
"""

import json
from pathlib import Path
import subprocess
import sys

import pytest
from rosutil import run_pr_robot

pytestmark = [pytest.mark.e2e, pytest.mark.ros, pytest.mark.timeout(400)]

BIN = Path(sys.executable).parent
CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'pr_robot.yaml'
MOVE = ['--case', 'case2', '--seed', '0', '--hold', '1.0']


def _corrected_params(tmp_path: Path) -> Path:
    """The shipped parameters, which are corrected (issue 13): checked, not rewritten."""
    text = CONFIG.read_text(encoding='utf-8')
    assert text.count('      mode: corrected ') == 1, 'config/pr_robot.yaml: not corrected'
    return CONFIG


def test_launched_corrected_move_equals_offline_and_reaches_the_goal(ros_env, tmp_path):
    # --correction writes correction.mode into the run's parameters (no params file needed)
    launch = run_pr_robot(['launch', *MOVE, '--json', '--no-record', '--correction', 'corrected',
                   '--log-dir', str(tmp_path / 'logs')], ros_env, 300)
    assert launch.returncode == 0, launch.stderr[-3000:]
    graph = json.loads(launch.stdout)
    offline = run_pr_robot(['simulate', *MOVE, '--json', '--control-period', '0.001',
                    '--mode', 'corrected'], ros_env, 200)
    assert offline.returncode == 0, offline.stderr[-3000:]
    offline = json.loads(offline.stdout)
    assert graph['success'] and offline['success'] and offline['correction']['replans'] > 0
    # the result carries the trajectory tracked at the end: the offline run's last re-plan
    for key, value in offline['correction']['trajectory'].items():
        assert graph['plan'][key] == pytest.approx(value, rel=0.0, abs=1e-9), key
    for a, b in zip(graph['final']['state'], offline['final']['state']):
        assert a == pytest.approx(b, rel=0.0, abs=1e-6)
    err = graph['final']['error']
    assert abs(err['q2']) <= 1e-3 and abs(err['dq2']) <= 1e-3, err
    assert abs(err['q1']) <= 1e-3 and abs(err['dq1']) <= 1e-3, err


def test_corrected_mode_in_realtime_runs_ahead_with_the_shipped_parameters(ros_env, tmp_path):
    # the shipped correction.latency_s is 0 (re-plans applied at once): a realtime loop cannot
    # wait 25-200 ms for one, so it starts with correction.realtime_latency_s instead of refusing
    from rosutil import ProcessGroup

    params = _corrected_params(tmp_path)
    group = ProcessGroup(ros_env, tmp_path / 'logs')
    try:
        proc = group.start([str(BIN / 'pr_controller'), '--ros-args', '--params-file',
                            str(params), '-p', 'pr_controller:node.mode:=realtime'])
        assert proc.wait_for_output('re-plans run ahead by correction.realtime_latency_s = 0.5 s',
                                    60.0), proc.output()[-2000:]
        assert proc.poll() is None, proc.output()[-2000:]   # running, not refused
    finally:
        group.stop_all()
