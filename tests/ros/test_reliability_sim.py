"""Bad effort commands against a live ``pr_sim`` process: rejected, counted, logged throttled.

The simulator (console script, lockstep, real DDS) gets 100 malformed commands (NaN, +-inf,
empty, two or many values, huge-but-finite is *valid* and not among them) interleaved with 20
good ones. Each bad one must be counted on ``sim/status`` with its reason and must not step the
model; each good one steps it once; every published state stays finite; the warning is
throttled (at most about one line per second of the run), and the process is still alive.
"""

import math
from pathlib import Path
import sys
import time

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]

WAIT_S = 20.0
BAD = [[math.nan], [math.inf], [-math.inf], [], [0.0, 0.0], [1.0] * 50, [math.nan, 1.0]]


def test_bad_commands_rejected_counted_throttled_and_state_stays_finite(
        processes, ros_context, spin_until):
    from pr_robot_model.params import config_dir
    from pr_robot_msgs.msg import SimStatus
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    sim = processes.start([str(Path(sys.executable).parent / 'pr_sim'), '--ros-args',
                           '--params-file', str(Path(config_dir()) / 'pr_robot.yaml'),
                           '-p', 'sim.x0:=[0.1, 0.6, 0.0, 0.0]'], name='pr_sim')
    assert sim.wait_for_output('from x0', 60.0), sim.output()
    node = rclpy.create_node('sim_fuzzer', context=ros_context)
    states, status = [], []
    node.create_subscription(JointState, 'joint_states', states.append, 1000)
    node.create_subscription(SimStatus, 'sim/status', status.append, 1000)
    pub = node.create_publisher(Float64MultiArray, 'effort_controller/commands', 10)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    try:
        assert spin_until(executor, lambda: states and status and pub.get_subscription_count(),
                          WAIT_S)
        t0 = time.monotonic()
        n_bad = n_good = 0

        def rejected():
            return status[-1].rejected_commands if status else 0

        for k in range(120):
            if k % 6 == 5:   # a good command: one step
                n_states = len(states)
                pub.publish(Float64MultiArray(data=[0.5]))
                n_good += 1
                assert spin_until(executor, lambda: len(states) > n_states, WAIT_S)
            else:
                before = rejected()
                pub.publish(Float64MultiArray(data=BAD[k % len(BAD)]))
                n_bad += 1
                assert spin_until(executor, lambda: rejected() > before, WAIT_S), k
        elapsed = time.monotonic() - t0
        assert spin_until(executor, lambda: status[-1].steps == n_good, WAIT_S), \
            (status[-1].steps, n_good)
        last = status[-1]
        assert last.rejected_commands == n_bad == 100
        assert last.last_reject_reason
        for msg in states:
            assert all(math.isfinite(v) for v in list(msg.position) + list(msg.velocity))
        warnings = sim.output().count('rejected effort command')
        print(f'{n_bad} bad commands in {elapsed:.2f} s: {warnings} warning lines')
        assert 1 <= warnings <= elapsed + 2, (warnings, elapsed)
        assert sim.poll() is None
    finally:
        executor.shutdown()
        node.destroy_node()
