"""The launch's progress lines (issue 14.5, ``pr_robot_bringup.progress``), from messages."""

import io
from types import SimpleNamespace as NS

from pr_robot_bringup.progress import LaunchProgress


def status(stage, name, t, reason=''):
    return NS(stage=stage, stage_name=name, reason=reason,
              header=NS(stamp=NS(sec=int(t), nanosec=int(round((t % 1) * 1e9)))))


def feed(progress):
    for msg in [status(1, 'STAGE_1', 0.0), status(1, 'STAGE_1', 0.5),
                status(2, 'STAGE_AWAIT_PLAN', 11.145), status(3, 'STAGE_2', 11.145),
                status(6, 'STAGE_FAILED', 20.0, 'joint_states lost')]:
        progress.status('/r2', msg)
    progress.result('/r2', NS(error_code=-12, error_string='fault: joint_states lost',
                              final_error=[1e-3, -2e-3, 0.0, 0.0], plan=None))


def test_one_line_per_stage_change_then_the_result():
    out = io.StringIO()
    feed(LaunchProgress(stream=out))
    lines = out.getvalue().splitlines()
    assert [line.split()[5].rstrip(':') for line in lines[:-1]] == [
        'STAGE_1', 'STAGE_AWAIT_PLAN', 'STAGE_2', 'STAGE_FAILED']
    assert all(line.startswith('pr-robot launch: /r2 ') for line in lines)
    assert 't=11.145 s STAGE_2 (planned in ' in lines[2]
    assert lines[3].endswith('STAGE_FAILED: joint_states lost')
    assert lines[4] == ('pr-robot launch: /r2 result FAULT: final error q1 +1.00e-03 m, '
                        'q2 -2.00e-03 rad, dq1 +0.00e+00 m/s, dq2 +0.00e+00 rad/s '
                        '(fault: joint_states lost)')


def test_quiet_prints_nothing():
    out = io.StringIO()
    feed(LaunchProgress(enabled=False, stream=out))
    assert out.getvalue() == ''
