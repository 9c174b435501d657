"""
``pr-robot launch`` however it ends: Ctrl-C (SIGINT) stops the nodes in order, finishes the bag and
exits 130 with one line; a launcher killed outright (SIGKILL) still takes its nodes with it (they
run in their own sessions, with a parent-death signal).
"""

import os
from pathlib import Path
import signal

import pytest
from rosutil import PR_ROBOT, wait_until

pytestmark = [pytest.mark.e2e, pytest.mark.timeout(300)]

NODE_SCRIPTS = ('pr_sim', 'pr_planner', 'pr_controller', 'pr_record', 'pr_container')
#: What a lockstep launch starts: the planner, the composed sim + controller (issue 15) and,
#: when recording, the recorder.
LAUNCHED = ('pr_planner', 'pr_container', 'pr_record')
#: pr_container started as ``python -m pr_robot_bringup.container`` (a venv set up before it had
#: its console script)
MODULES = {'pr_robot_bringup.container': 'pr_container'}


def children(pid: int) -> dict[int, str]:
    """PID -> console script name of the suite's nodes whose parent is ``pid``."""
    out = {}
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f'/proc/{entry}/stat').read_text()
            argv = Path(f'/proc/{entry}/cmdline').read_bytes().split(b'\0')
        except OSError:
            continue
        ppid = int(stat.rsplit(')', 1)[1].split()[1])
        names = [Path(a.decode(errors='replace')).name for a in argv[:3]]
        names = [MODULES.get(n, n) for n in names]
        hit = next((n for n in names if n in NODE_SCRIPTS), None)
        if ppid == pid and hit:
            out[int(entry)] = hit
    return out


def alive(pids) -> list[int]:
    return [p for p in pids if Path(f'/proc/{p}').exists()
            and (Path(f'/proc/{p}/stat').read_text().rsplit(')', 1)[1].split()[0] != 'Z')]


def _start(processes, tmp_path, record: bool):
    argv = [PR_ROBOT, 'launch', '--case', 'case1']
    argv += ['--record', str(tmp_path / 'run.mcap')] if record else ['--no-record']
    launcher = processes.start(argv, name='launch')
    want = len(LAUNCHED) if record else len(LAUNCHED) - 1
    assert wait_until(lambda: len(children(launcher.pid)) >= want, 60), (
        children(launcher.pid), processes.describe())
    nodes = children(launcher.pid)
    # the move is under way once the controller has started stage 1 (its log says so is not
    # visible here): give the graph a few seconds to come up and start
    wait_until(lambda: False, 4.0)
    return launcher, nodes


def test_ctrl_c_stops_the_nodes_finishes_the_bag_and_exits_130(processes, tmp_path):
    launcher, nodes = _start(processes, tmp_path, record=True)
    os.kill(launcher.pid, signal.SIGINT)
    assert wait_until(lambda: launcher.poll() is not None, 60), processes.describe()
    out = launcher.output()
    assert launcher.poll() == 130, out
    assert 'Traceback' not in out, out
    assert 'pr-robot launch: interrupted' in out, out
    assert wait_until(lambda: not alive(nodes), 15), (alive(nodes), nodes)
    info = processes.start([PR_ROBOT, 'bag', 'info', str(tmp_path / 'run.mcap'), '--json'],
                           name='info')
    assert wait_until(lambda: info.poll() is not None, 60)
    assert info.poll() == 0, info.output()
    assert '"indexed": true' in info.output(), info.output()[:2000]


def test_a_killed_launcher_takes_its_nodes_with_it(processes, tmp_path):
    launcher, nodes = _start(processes, tmp_path, record=False)
    os.kill(launcher.pid, signal.SIGKILL)
    assert wait_until(lambda: launcher.poll() is not None, 10)
    assert wait_until(lambda: not alive(nodes), 20), (alive(nodes), nodes)
