"""The real-time set-up of ``pr-robot launch --mode realtime``: SCHED_FIFO, one CPU per node,
locked memory and idle polling (``--rt-priority 80 --cpu S C --lock-memory --idle-poll``, the
configuration of bench/README.md's jitter figures) must run a whole move to DONE, each node must
say what it applied, and the idle pollers must be gone when the launch returns. Needs what the
project's machines have (root: SCHED_FIFO and mlockall allowed); elsewhere the nodes only warn
and the checks of what they applied fail.
"""

import json
import os
from pathlib import Path
import re
import subprocess
import sys

import pytest
from rosutil import process_state, wait_until

pytestmark = [pytest.mark.e2e, pytest.mark.ros, pytest.mark.timeout(300)]

BIN = Path(sys.executable).parent
# q1 at its target: stage 1 ends at once, then stage 2 and a 1 s hold (as tests/e2e/test_launch)
MOVE = ['--x0', '0.1', '0.6', '0.0', '0.0', '--target', '0.1', '1.0', '--seed', '4',
        '--hold', '1.0']


def _launch(args, env, timeout_s=240):
    return subprocess.run([str(BIN / 'pr-robot'), 'launch', *args], env=env,
                          capture_output=True, text=True, timeout=timeout_s,
                          stdin=subprocess.DEVNULL)


@pytest.mark.parametrize('args, message', [
    (['--idle-poll', '--cpu', '0'], '--idle-poll needs --mode realtime'),
    (['--mode', 'realtime', '--idle-poll'], '--idle-poll needs --mode realtime and --cpu'),
    (['--cpu', '0', '0', '0'], '--cpu takes one or two CPUs'),
])
def test_realtime_setup_flags_are_checked_before_anything_starts(ros_env, args, message):
    run = _launch(['--case', 'case1', '--no-record', *args], ros_env, 60)
    assert run.returncode == 2 and message in run.stderr, run.stderr[-2000:]


@pytest.mark.serial   # SCHED_FIFO 80 pinned to a CPU: nothing else may run beside it
def test_realtime_move_with_fifo_pinning_locked_memory_and_idle_poll(ros_env, tmp_path):
    cpus = sorted(os.sched_getaffinity(0))
    sim_cpu, ctl_cpu = cpus[-1], cpus[0]
    logs = tmp_path / 'logs'
    run = _launch([*MOVE, '--mode', 'realtime', '--rt-priority', '80', '--cpu', str(sim_cpu),
                   str(ctl_cpu), '--lock-memory', '--idle-poll', '--json', '--no-record',
                   '--timeout', '200', '--log-dir', str(logs)], ros_env)
    # this test is about the real-time set-up, not the accuracy of a realtime paper-mode move:
    # the move must run to its end (arrived, or missed the 1e-3 tolerance: exit 1 says which),
    # never fault
    out = json.loads(run.stdout)
    assert out['mode'] == 'realtime', out
    assert out['error_name'] in ('SUCCESSFUL', 'GOAL_TOLERANCE_VIOLATED'), out
    assert run.returncode == (0 if out['error_name'] == 'SUCCESSFUL' else 1), run.stderr[-3000:]
    assert abs(out['final']['error']['q1']) <= 1e-3, out['final']
    pollers = []
    for name, cpu in (('sim', sim_cpu), ('controller', ctl_cpu)):
        text = (logs / f'{name}.log').read_text(errors='replace')
        assert re.search(rf'real-time settings: CPU {cpu}, mlockall, SCHED_FIFO 80', text), text
        found = re.search(rf'idle_poll: CPU {cpu} polls instead of halting \(SCHED_IDLE '
                          r'process (\d+)\)', text)
        assert found, text
        pollers.append(int(found[1]))
    # each node ends its poller, and the kernel does when a node is killed (PR_SET_PDEATHSIG;
    # then asynchronously: wait for it)
    assert wait_until(lambda: all(process_state(pid) in (None, 'Z') for pid in pollers), 10.0), \
        [(pid, process_state(pid)) for pid in pollers]
