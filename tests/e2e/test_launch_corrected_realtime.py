"""The corrected mode (issue 7) on the realtime graph: ``pr-robot launch --mode realtime
--correction corrected`` runs the re-plans ahead (``correction.latency_s``, 0.5 s by the
launcher) in the controller's worker thread, applies each at t + 0.5 s, and must still land
within 1e-3 rad of the q2 goal. The result's reason says how many re-plans were in time.
"""

import json
from pathlib import Path
import re
import subprocess
import sys

import pytest

pytestmark = [pytest.mark.e2e, pytest.mark.ros, pytest.mark.serial, pytest.mark.timeout(300)]

BIN = Path(sys.executable).parent


def test_realtime_launched_corrected_move_reaches_the_goal(ros_env, tmp_path):
    # the realtime move itself takes ~30 s wall (plus start-up); --timeout bounds the graph
    argv = [str(BIN / 'pr-robot'), 'launch', '--case', 'case1', '--seed', '0', '--mode',
            'realtime', '--correction', 'corrected', '--json', '--no-record', '--timeout',
            '200', '--log-dir', str(tmp_path / 'logs'),
            # arrival is judged at the end of the move: with no hold that is tf, the end of the
            # corrected stage 2 this test is about (during a hold the passive link coasts on its
            # small q2_dot at tf: 4.9e-3 rad after the default hold, measured)
            '--hold', '0']
    proc = subprocess.run(argv, env=ros_env, capture_output=True, text=True, timeout=240,
                          stdin=subprocess.DEVNULL)
    out = json.loads(proc.stdout)
    assert out['mode'] == 'realtime', out
    # the verdict is the truth: at tf (no hold) the realtime slider may still be 1e-3 m off
    # while q2 has landed (measured: q1 -1.1e-3 m, q2 9e-6 rad); the exit code says which
    assert out['error_name'] in ('SUCCESSFUL', 'GOAL_TOLERANCE_VIOLATED'), out
    assert out['success'] == (out['error_name'] == 'SUCCESSFUL'), out
    assert proc.returncode == (0 if out['success'] else 1), proc.stderr[-3000:]
    match = re.search(r'run-ahead re-plans: (\d+) in time, (\d+) late \(latency 0\.500 s\)',
                      out['reason'])
    assert match, out['reason']
    # case 1: one re-plan every 0.5 s until tm + 0.7 (tf - tm), ~9.4 s into stage 2 (~19;
    # a late one is dropped, the old reference kept)
    assert int(match[1]) >= 10, out['reason']
    err = out['final']['error']
    assert abs(err['q2']) <= 1e-3, err
