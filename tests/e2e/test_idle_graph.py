"""An idle lockstep graph idles (issue 15): with no goal, sim time holds and the nodes sleep.

``pr_sim`` and ``pr_controller`` run as console-script processes (and composed in one
``pr_container`` process) in lockstep with the shipped parameters and no goal. The controller
leaves the first sample unanswered (``node.idle_hold``: IDLE, nothing to hold), so the simulator
only re-sends it every ``sim.resend_period_s``: every sample seen over the window carries the
same stamp, and each process uses little CPU *time* (read from /proc, not a wall-clock
measure). With ``node.idle_hold:=false`` the same graph races sim time (the control: the test
can tell the two apart). That a goal then starts the move at the held sample is checked by
tests/ros/test_controller_node.py, whose graphs run unpaused and idle until their goal.
"""

from __future__ import annotations

import os
from pathlib import Path
import sys
import time

import pytest

pytestmark = [pytest.mark.e2e, pytest.mark.ros, pytest.mark.timeout(180)]

WAIT_S = 60.0
WINDOW_S = 3.0
#: CPU seconds a node may use over the window: 10 % of a core (the target is <= 5 %; a racing
#: pair used ~60 % each).
CPU_PER_NODE_S = 0.10 * WINDOW_S


def _cpu_s(pid: int) -> float:
    """utime + stime of process ``pid`` in s (/proc/<pid>/stat)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _start_graph(processes, composed: bool, extra: list[str]):
    from pr_robot_bringup.graph import NODES, node_command
    from pr_robot_model.params import config_dir

    args = ['--ros-args', '--params-file', str(Path(config_dir()) / 'pr_robot.yaml'),
            '-p', 'use_sim_time:=true', *extra]
    ready = {'pr_sim': ' at dt=', 'pr_controller': 'controller ready'}
    if composed:
        procs = [(processes.start([*node_command(*NODES['container']), *ready, *args],
                                  name='pr_container'), tuple(ready))]
    else:
        bin_dir = Path(sys.executable).parent
        procs = [(processes.start([str(bin_dir / name), *args], name=name), (name,))
                 for name in ready]
    for proc, nodes in procs:
        for name in nodes:
            assert proc.wait_for_output(ready[name], WAIT_S), processes.describe()
    return procs


@pytest.mark.parametrize('composed, idle_hold', [(False, True), (True, True), (False, False)],
                         ids=['separate', 'composed', 'separate-no-idle-hold'])
def test_an_idle_lockstep_graph_holds_time_and_uses_little_cpu(
        processes, ros_context, spin_until, composed, idle_hold):
    from pr_robot_runtime.ros_io import joint_state_from_cdr
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import JointState

    extra = [] if idle_hold else ['-p', 'pr_controller:node.idle_hold:=false']
    procs = _start_graph(processes, composed, extra)
    node = rclpy.create_node('idle_probe', context=ros_context)
    stamps: list[int] = []
    node.create_subscription(JointState, 'joint_states',
                             lambda raw: stamps.append(joint_state_from_cdr(raw)[0]),
                             QoSProfile(depth=1000), raw=True)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    try:
        assert spin_until(executor, lambda: len(stamps) >= 2, WAIT_S), processes.describe()
        stamps.clear()
        cpu0 = [_cpu_s(p.pid) for p, _ in procs]
        end = time.monotonic() + WINDOW_S
        spin_until(executor, lambda: time.monotonic() >= end, WINDOW_S + 1.0)
        used = [_cpu_s(p.pid) - c for (p, _), c in zip(procs, cpu0)]
    finally:
        executor.shutdown()
        node.destroy_node()
    assert stamps, 'the simulator went silent'
    if idle_hold:
        # the same sample again and again (re-sent every 0.2 s): sim time holds
        assert len(set(stamps)) == 1 and len(stamps) >= 5, (len(stamps), sorted(set(stamps))[:5])
        for (proc, nodes), cpu in zip(procs, used):
            assert cpu <= len(nodes) * CPU_PER_NODE_S, (proc.name, cpu)
    else:
        # the control: every sample answered, sim time races and so does the CPU
        assert len(set(stamps)) > 100, len(set(stamps))
        assert max(used) > CPU_PER_NODE_S, used
    for proc, _ in procs:
        assert processes.stop(proc) == 0, processes.describe()
