"""``pr-robot move`` against the console-script nodes: one MoveTo goal from the command line.

``pr_planner``, ``pr_sim`` and ``pr_controller`` run as processes on this run's isolated domain
(lockstep, dt = 10 ms, a short hold, the paper's stage 2, coarse tolerances as in
tests/e2e/test_faults.py); ``pr-robot move`` is run as a process against them. Checked: the
JSON result and exit 0 of a move that arrives, exit 1 with GOAL_TOLERANCE_VIOLATED for a goal
tolerance it cannot meet, SIGINT cancels the goal (CANCELED, exit 130), exit 2 and one line
when no controller answers or the name is bad.
"""

from __future__ import annotations

import json
from pathlib import Path
import signal
import subprocess
import sys

import pytest

pytestmark = [pytest.mark.e2e, pytest.mark.ros, pytest.mark.timeout(240)]

WAIT_S = 60.0
X0 = [0.1, 0.6, 0.0, 0.0]   # q1 at its target: stage 1 ends at once
READY = {'pr_planner': 'plan_move ready', 'pr_controller': 'controller ready',
         'pr_sim': 'from x0'}


def _exe(name):
    return str(Path(sys.executable).parent / name)


@pytest.fixture
def graph(processes, tmp_path):
    from pr_robot_bringup.graph import write_params

    path = tmp_path / 'params.yaml'
    ctl = {'controller.hold_s': 0.5, 'node.plan_seed': 3, 'correction.mode': 'paper',
           'tolerance.q1_m': 0.05, 'tolerance.q2_rad': 0.05, 'tolerance.dq1_mps': 0.05,
           'tolerance.dq2_radps': 0.05}
    write_params(path, None, {'pr_sim': {'sim.dt_s': 0.01, 'sim.x0': X0},
                              'pr_controller': ctl, 'pr_planner': {}})
    args = ['--ros-args', '--params-file', str(path), '-p', 'use_sim_time:=true']
    procs = [processes.start([_exe(n), *args], name=n) for n in READY]
    for name, proc in zip(READY, procs):
        assert proc.wait_for_output(READY[name], WAIT_S), processes.describe()
    return processes


def _move(ros_env, *argv, timeout_s=WAIT_S * 2):
    return subprocess.run([_exe('pr-robot'), 'move', *argv], env=ros_env, capture_output=True,
                          text=True, timeout=timeout_s, stdin=subprocess.DEVNULL)


def test_a_move_from_the_command_line_arrives_and_one_that_cannot_meet_its_tolerance_fails(
        graph, ros_env):
    run = _move(ros_env, '--target', '0.1', '1.0', '--json')
    assert run.returncode == 0, (run.stderr, graph.describe())
    out = json.loads(run.stdout)
    assert out['status'] == 'SUCCEEDED' and out['success'] and out['error_name'] == 'SUCCESSFUL'
    assert all(abs(e) <= t for e, t in zip(out['final_error'], out['goal_tolerance']))
    assert out['plan'] is not None and out['plan']['success']
    assert 'STAGE_2' in run.stderr and 'STAGE_DONE' in run.stderr   # the feedback, as it came

    run = _move(ros_env, '--target', '0.1', '1.0', '--tolerance', '1e-12', '1e-12', '1e-12',
                '1e-12')
    assert run.returncode == 1, (run.stdout, run.stderr)
    line = run.stdout.strip()
    assert line.startswith('result GOAL_TOLERANCE_VIOLATED (-5): errors q1 '), line
    assert '(tol 1e-12)' in line


def test_ctrl_c_cancels_the_goal(graph, ros_env):
    import time

    proc = subprocess.Popen([_exe('pr-robot'), 'move', '--target', '0.1', '1.0', '--json'],
                            env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True, stdin=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + WAIT_S
        err = ''
        # the goal is running once its first stage is reported (stderr is line-flushed)
        while 'STAGE_' not in err and time.monotonic() < deadline:
            err += proc.stderr.readline()
        assert 'STAGE_' in err, err
        proc.send_signal(signal.SIGINT)
        out, rest = proc.communicate(timeout=WAIT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, (out, err + rest)
    result = json.loads(out)
    assert result['status'] == 'CANCELED' and result['error_name'] == 'CANCELED'
    assert 'cancelling the goal' in rest


def test_no_controller_and_a_bad_name_exit_2_in_one_line(ros_env):
    run = _move(ros_env, '--target', '0.1', '1.0', '--namespace', '/nobody', '--wait', '1')
    assert run.returncode == 2 and run.stdout == ''
    assert run.stderr.strip() == 'pr-robot move: no controller answers on /nobody/move_to ' \
                                 'within 1 s', run.stderr
    run = _move(ros_env, '--target', '0.1', '1.0', '--namespace', 'bad name')
    assert run.returncode == 2 and len(run.stderr.strip().splitlines()) == 1, run.stderr
    assert 'Traceback' not in run.stderr
    run = _move(ros_env, '--target', 'nan', '1.0')
    assert run.returncode == 2 and 'not a finite number' in run.stderr, run.stderr
