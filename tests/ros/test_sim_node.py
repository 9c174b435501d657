"""The simulator node's contract over real DDS: topics, lockstep stepping, bad commands, services.

The node runs in-process (private context, this run's isolated domain) next to a probe node
that plays the controller. Every expected state is computed with the core's own
``rk4_step`` from the published previous state, so a wrong step, a wrong hold of the force or
a mixed-up field fails the test.
"""

import math

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]

WAIT_S = 15.0
DT = 0.001
X0 = [0.2, -0.1, 0.0, 0.0]


def _overrides(**sim):
    from rclpy.parameter import Parameter
    values = {'sim.x0': X0, 'sim.resend_period_s': 0.05, 'sim.status_period_s': 0.1,
              'sim.clock_period_s': DT}
    values.update({f'sim.{k}': v for k, v in sim.items()})
    return [Parameter(k, value=v) for k, v in values.items()]


class Probe:
    """The controller's side: subscriptions to the sim's outputs, a command publisher."""

    def __init__(self, context, sim, executor):
        from pr_robot_msgs.msg import SimStatus
        import rclpy
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        self.node = rclpy.create_node('sim_probe', context=context)
        self.states, self.clocks, self.status = [], [], []
        self.node.create_subscription(JointState, 'joint_states', self.states.append, 100)
        self.node.create_subscription(Clock, '/clock', self.clocks.append, 100)
        self.node.create_subscription(SimStatus, 'sim/status', self.status.append, 100)
        self.cmd = self.node.create_publisher(Float64MultiArray, 'effort_controller/commands',
                                              10)
        self.sim = sim
        self.executor = executor
        executor.add_node(sim)
        executor.add_node(self.node)

    def send(self, *data):
        from std_msgs.msg import Float64MultiArray
        self.cmd.publish(Float64MultiArray(data=[float(v) for v in data]))

    def call(self, client, request, spin_until):
        assert client.wait_for_service(timeout_sec=WAIT_S)
        future = client.call_async(request)
        assert spin_until(self.executor, future.done, WAIT_S)
        return future.result()


@pytest.fixture
def graph(ros_context, request):
    from pr_robot_sim.sim_node import SimNode
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    params = dict(request.param)
    sim_time = [Parameter('use_sim_time', value=params.pop('use_sim_time'))] \
        if 'use_sim_time' in params else []
    sim = SimNode(context=ros_context, parameter_overrides=_overrides(**params) + sim_time)
    executor = SingleThreadedExecutor(context=ros_context)
    probe = Probe(ros_context, sim, executor)
    try:
        yield probe
    finally:
        executor.shutdown()
        probe.node.destroy_node()
        sim.destroy_node()


def _state(msg):
    from pr_robot_runtime.ros_io import state_from_joint_state
    return state_from_joint_state(msg)


def _ns(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


@pytest.mark.parametrize('graph', [{'mode': 'lockstep'}], indirect=True)
def test_lockstep_steps_once_per_answer_with_the_core_integrator(graph, spin_until):
    from pr_robot_model.dynamics import rk4_step
    from pr_robot_model.params import RobotParams

    probe = graph
    assert spin_until(probe.executor, lambda: probe.states, WAIT_S), 'no joint_states'
    first = probe.states[-1]
    assert list(first.name) == ['prismatic_joint', 'revolute_joint']
    assert len(first.position) == len(first.velocity) == len(first.effort) == 2
    assert _ns(first) == 0 and first.header.frame_id == 'base_link'
    np.testing.assert_array_equal(_state(first), X0)
    # unanswered: the same state is re-sent, time does not move
    n = len(probe.states)
    assert spin_until(probe.executor, lambda: len(probe.states) > n, WAIT_S)
    assert all(_ns(m) == 0 for m in probe.states)

    robot = RobotParams()
    forces = [1.5, -0.25, 0.0, 3.0]
    x = np.array(X0)
    for k, tau in enumerate(forces, start=1):
        probe.send(tau)
        assert spin_until(probe.executor,
                          lambda: _ns(probe.states[-1]) == round(k * DT * 1e9), WAIT_S)
        x = rk4_step(x, (k - 1) * DT, DT, tau, robot)
        msg = probe.states[-1]
        np.testing.assert_array_equal(_state(msg), x)
        assert msg.effort[0] == tau and msg.effort[1] == 0.0
    # /clock is published with each state, before it
    assert spin_until(probe.executor, lambda: probe.clocks
                      and _clock_ns(probe.clocks[-1]) == round(len(forces) * DT * 1e9), WAIT_S)


def _clock_ns(msg):
    return msg.clock.sec * 1_000_000_000 + msg.clock.nanosec


@pytest.mark.parametrize('graph', [{'mode': 'lockstep'}], indirect=True)
def test_bad_commands_are_rejected_counted_and_do_not_step(graph, spin_until):
    probe = graph
    assert spin_until(probe.executor, lambda: probe.states, WAIT_S)
    probe.send(math.nan)
    probe.send(math.inf)
    probe.send(1.0, 2.0)
    probe.send()
    assert spin_until(probe.executor, lambda: probe.status
                      and probe.status[-1].rejected_commands == 4, WAIT_S)
    status = probe.status[-1]
    assert status.lockstep and status.steps == 0 and status.last_reject_reason
    assert all(_ns(m) == 0 for m in probe.states)
    probe.send(0.5)  # a good one still steps
    assert spin_until(probe.executor, lambda: _ns(probe.states[-1]) == round(DT * 1e9), WAIT_S)
    assert probe.states[-1].effort[0] == 0.5


@pytest.mark.parametrize('graph', [{'mode': 'lockstep'}], indirect=True)
def test_reset_and_pause_services(graph, spin_until):
    from pr_robot_msgs.srv import ResetState
    from std_srvs.srv import SetBool

    probe = graph
    reset = probe.node.create_client(ResetState, '/pr_sim/reset')
    pause = probe.node.create_client(SetBool, '/pr_sim/pause')
    bad = probe.call(reset, ResetState.Request(state=[0.0, math.nan, 0.0, 0.0]), spin_until)
    assert not bad.success and 'finite' in bad.reason
    new = [-0.5, 1.0, 0.25, -0.5]
    ok = probe.call(reset, ResetState.Request(state=new), spin_until)
    assert ok.success
    assert spin_until(probe.executor, lambda: probe.states
                      and list(_state(probe.states[-1])) == new, WAIT_S)
    stamp = _ns(probe.states[-1])

    assert probe.call(pause, SetBool.Request(data=True), spin_until).success
    probe.send(1.0)
    assert spin_until(probe.executor, lambda: probe.status and probe.status[-1].paused, WAIT_S)
    n = len(probe.status)
    assert spin_until(probe.executor, lambda: len(probe.status) > n + 2, WAIT_S)
    assert _ns(probe.states[-1]) == stamp, 'time moved while paused'
    assert probe.call(pause, SetBool.Request(data=False), spin_until).success
    # the answer that came in while paused is applied on resume
    assert spin_until(probe.executor,
                      lambda: _ns(probe.states[-1]) == stamp + round(DT * 1e9), WAIT_S)
    assert probe.states[-1].effort[0] == 1.0


@pytest.mark.parametrize('graph', [{'mode': 'realtime', 'command_timeout_s': 0.05}],
                         indirect=True)
def test_realtime_steps_on_its_own_and_drops_a_stale_command(graph, spin_until):
    probe = graph
    assert spin_until(probe.executor, lambda: len(probe.states) >= 50, WAIT_S)
    stamps = [_ns(m) for m in probe.states]
    assert np.all(np.diff(stamps) == round(DT * 1e9)), 'one dt per tick, no gaps or repeats'
    probe.send(2.0)
    assert spin_until(probe.executor, lambda: probe.states[-1].effort[0] == 2.0, WAIT_S)
    start = _ns(probe.states[-1])
    # the command is kept for command_timeout_s (sim time), then the force drops to zero
    assert spin_until(probe.executor, lambda: probe.states[-1].effort[0] == 0.0, WAIT_S)
    held = [m for m in probe.states if m.effort[0] == 2.0]
    span_s = (_ns(held[-1]) - start) * 1e-9
    assert 0.04 <= span_s <= 0.05 + 1e-9, span_s


def test_raw_cdr_readers_agree_with_rclpy():
    """The hot-path CDR readers give what rclpy's deserializer gives, or decline (None)."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    from pr_robot_runtime import ros_io

    checked = 0
    for frame_id in ('', 'a', 'ab', 'abc', 'base_link'):
        for names in (['revolute_joint', 'prismatic_joint', 'extra'],
                      ['prismatic_joint', 'revolute_joint'], ['prismatic_joint']):
            n = len(names)
            for n_effort in (n, 0):
                msg = JointState(name=names, position=[i + 0.5 for i in range(n)],
                                 velocity=[i - 0.25 for i in range(n)],
                                 effort=[3.0 * i for i in range(n_effort)])
                msg.header.frame_id = frame_id
                msg.header.stamp.sec, msg.header.stamp.nanosec = 7, 9
                fast = ros_io.joint_state_from_cdr(serialize_message(msg))
                ref = ros_io.state_from_joint_state(msg)
                if ref is None:
                    assert fast is None
                    continue
                assert fast[0] == 7_000_000_009
                np.testing.assert_array_equal(fast[1], ref)
                i = names.index('prismatic_joint')
                assert math.isnan(fast[2]) if n_effort == 0 else fast[2] == msg.effort[i]
                checked += 1
    assert checked == 20
    for data in ([0.25], [-1e300], [], [1.0, 2.0], [math.inf], [-math.inf]):
        cmd = Float64MultiArray(data=data)
        assert ros_io.effort_from_cdr(serialize_message(cmd)) == \
            ros_io.effort_from_command(cmd), data
    tau, why = ros_io.effort_from_cdr(serialize_message(Float64MultiArray(data=[math.nan])))
    assert tau is None and 'non-finite' in why
    odd = Float64MultiArray(data=[1.0])
    odd.layout.dim = [MultiArrayDimension(label='x', size=1, stride=1)]
    assert ros_io.effort_from_cdr(serialize_message(odd)) is None  # left to rclpy


def test_raw_cdr_writers_equal_the_rclpy_messages():
    """The bytes the sim and the controller publish decode to the messages they stand for."""
    from rclpy.serialization import deserialize_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from pr_robot_runtime import ros_io

    x = np.array([0.1, -0.2, 0.3, math.pi])
    for frame_id in ('', 'a', 'ab', 'abc', 'abcd', 'base_link'):
        raw = ros_io.JointStateCdr(frame_id)(x, -0.75, 12_345_678_901)
        assert deserialize_message(raw, JointState) == \
            ros_io.joint_state_msg(x, -0.75, 12_345_678_901, frame_id)
    for tau in (0.125, -3e5, 0.0):
        assert deserialize_message(ros_io.effort_command_cdr(tau), Float64MultiArray) == \
            ros_io.effort_command_msg(tau)
    assert deserialize_message(ros_io.clock_cdr(3_000_000_001), Clock) == \
        ros_io.clock_msg(3_000_000_001)



@pytest.mark.parametrize('graph', [{'mode': 'lockstep', 'use_sim_time': True}], indirect=True)
def test_on_sim_time_the_sim_clock_follows_its_own_clock_without_subscribing(graph,
                                                                               spin_until):
    """With use_sim_time the sim's node clock reads the /clock it publishes, no self-reader."""
    probe = graph
    assert spin_until(probe.executor, lambda: probe.states and probe.clocks, WAIT_S)
    assert probe.node.count_subscribers('/clock') == 1  # the probe's, not the sim's
    for k in range(1, 4):
        probe.send(0.0)
        assert spin_until(probe.executor, lambda k=k: _ns(probe.states[-1]) == k * 10 ** 6,
                          WAIT_S)
        assert probe.sim.get_clock().now().nanoseconds == k * 10 ** 6
