"""
A node given a parameter of the wrong type, out of its range, or a params file rcl cannot parse
stops at start with one line ``<node>: <message>`` and exit 2, no traceback (issue 16.5).
"""

from pathlib import Path
import subprocess
import sys

import pytest

pytestmark = [pytest.mark.e2e, pytest.mark.ros, pytest.mark.timeout(300)]

BIN = Path(sys.executable).parent


@pytest.mark.parametrize('node, args, words', [
    ('pr_sim', ['-p', 'sim.dt_s:=abc'], ["'sim.dt_s' to 'abc'", "expecting type 'DOUBLE'"]),
    ('pr_sim', ['-p', 'sim.dt_s:=1e9'], ['sim.dt_s out of range']),
    ('pr_controller', ['--params-file', '{heavy}'], ["'robot.m1' to 'heavy'"]),
    ('pr_planner', ['--params-file', '{notyaml}'], ['parameters file', 'not valid YAML']),
    ('pr_sim', ['--params-file', '{tmp}/missing.yaml'], ['No such file']),
    # issue 16: each element of sim.x0 has its range (on main 1e300 reached the plant)
    ('pr_sim', ['-p', 'sim.x0:=[0.0, 0.0, 1e300, 0.0]'],
     ['sim.x0[2] (q1_dot) = 1e+300 m/s is outside the allowed -1000..1000 m/s']),
])
def test_bad_parameters_stop_the_node_with_one_line(ros_env, tmp_path, node, args, words):
    heavy = tmp_path / 'heavy.yaml'
    heavy.write_text('/**:\n  ros__parameters:\n    robot:\n      m1: heavy\n')
    notyaml = tmp_path / 'notyaml.yaml'
    notyaml.write_text('{{{: ][')
    argv = [a.format(heavy=heavy, notyaml=notyaml, tmp=tmp_path) for a in args]
    proc = subprocess.run([str(BIN / node), '--ros-args', *argv], env=ros_env,
                          capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'{node}: '), proc.stderr[-2000:]
    assert 'Traceback' not in proc.stderr and ', at /' not in lines[0]
    for word in words:
        assert word in lines[0], lines[0]
