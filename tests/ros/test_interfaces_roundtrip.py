"""PlanMove and MoveTo across two processes through the generated pr_robot_msgs types.

The server (tests/fixtures/interfaces_server.py) runs as a child process in this run's isolated
domain; this test is the client. Each response field is a known function of the request, so a
field lost or mangled in either direction fails the test.
"""

import math
from pathlib import Path

import pytest

SERVER = Path(__file__).resolve().parents[1] / 'fixtures' / 'interfaces_server.py'
NAMESPACE = '/roundtrip'
DISCOVERY_S = 20.0
CALL_S = 10.0

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]


@pytest.fixture
def server(processes):
    proc = processes.start_python(SERVER, NAMESPACE)
    assert proc.wait_for_output('ready', 30.0), processes.describe()
    return proc


@pytest.fixture
def client_node(ros_context):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    node = rclpy.create_node('roundtrip_client', namespace=NAMESPACE, context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    try:
        yield node, executor
    finally:
        executor.shutdown()
        node.destroy_node()


def test_plan_move_round_trip(server, client_node, spin_until, processes):
    from pr_robot_msgs.msg import PlanOptions
    from pr_robot_msgs.srv import PlanMove

    node, executor = client_node
    client = node.create_client(PlanMove, 'plan_move')
    assert client.wait_for_service(timeout_sec=DISCOVERY_S), processes.describe()

    request = PlanMove.Request()
    request.stamp.sec = 12
    request.stamp.nanosec = 345
    request.state = [0.25, -1.5, 0.125, 2.0]
    request.q1_target = 0.4
    request.q2_target = -3.0
    request.options.seed = 42
    request.options.time_budget_s = 0.75
    request.options.objective = PlanOptions.OBJECTIVE_MIN_EFFORT
    request.options.b_max_m = 0.5
    request.options.pulse_min_s = 0.2
    request.options.pulse_max_s = 3.0
    request.options.max_effort_n = 40.0
    request.options.control_period_s = 0.002
    future = client.call_async(request)
    assert spin_until(executor, future.done, CALL_S), processes.describe()
    response = future.result()

    assert response.success is True
    assert response.reason == f'objective={PlanOptions.OBJECTIVE_MIN_EFFORT}'
    assert response.b1 == pytest.approx(0.25 + 0.5)
    assert response.b2 == pytest.approx(-1.5 - 0.5)
    assert response.tm == pytest.approx(0.2 + 0.125)
    assert response.tf == pytest.approx(3.0 + 2.0)
    assert response.cost == pytest.approx(1.5)
    assert (response.evaluations, response.generations) == (12, 345)
    assert response.wall_s == pytest.approx(40.002)
    assert response.q2_goal == pytest.approx(-3.0 + 2.0 * math.pi)
    assert response.seed == 420
    # Defaults documented in PlanOptions.msg: negative seed and zeros mean "configured".
    defaults = PlanOptions()
    assert defaults.seed == -1 and defaults.objective == PlanOptions.OBJECTIVE_DEFAULT
    assert defaults.time_budget_s == 0.0 and defaults.control_period_s == 0.0


def test_move_to_goal_feedback_and_result(server, client_node, spin_until, processes):
    from action_msgs.msg import GoalStatus
    from pr_robot_msgs.action import MoveTo
    from pr_robot_msgs.msg import ControllerStatus
    from rclpy.action import ActionClient

    node, executor = client_node
    client = ActionClient(node, MoveTo, 'move_to')
    # rclpy's ActionClient drops feedback that it takes after the goal's result (one feedback
    # message per executor pass, and the feedback callback is removed with the result), so a
    # loaded machine can lose feedback between the two. Read the feedback topic directly too:
    # the same generated type, with its own reliable reader.
    feedback = []
    node.create_subscription(MoveTo.Impl.FeedbackMessage, 'move_to/_action/feedback',
                             lambda message: feedback.append(message.feedback), 10)
    try:
        assert client.wait_for_server(timeout_sec=DISCOVERY_S), processes.describe()
        goal = MoveTo.Goal()
        goal.q1_target = 0.3
        goal.q2_target = 1.0
        goal.options.seed = 7
        send = client.send_goal_async(goal)
        assert spin_until(executor, send.done, CALL_S), processes.describe()
        goal_handle = send.result()
        assert goal_handle.accepted
        result_future = goal_handle.get_result_async()
        assert spin_until(executor, result_future.done, CALL_S), processes.describe()
        # Feedback published before the result may still be in flight: wait for all five.
        assert spin_until(executor, lambda: len(feedback) >= 5, CALL_S), feedback
        wrapped = result_future.result()
    finally:
        client.destroy()

    assert wrapped.status == GoalStatus.STATUS_SUCCEEDED
    result = wrapped.result
    assert result.success is True and result.reason == 'seed=7'
    assert list(result.final_state) == pytest.approx([0.3, 1.0, 0.0, 0.0])
    assert list(result.final_error) == pytest.approx([1e-4, -1e-4, 0.0, 0.0])
    assert result.q2_goal == pytest.approx(1.0 + 2.0 * math.pi)
    assert (result.stage1_end_s, result.stage2_end_s) == (1.25, 3.5)
    plan = result.plan
    assert plan.header.stamp.sec == 7 and plan.seed == 7 and plan.success is True
    assert list(plan.start_state) == pytest.approx([0.1, 0.2, 0.3, 0.4])
    assert (plan.q1_target, plan.q2_target, plan.cost, plan.evaluations) == (0.3, 1.0, 0.125, 4000)

    assert len(feedback) == 5
    assert [f.progress for f in feedback] == pytest.approx([0.2, 0.4, 0.6, 0.8, 1.0])
    assert [f.stage for f in feedback] == [ControllerStatus.STAGE_1 + i % 3 for i in range(5)]
    assert [f.stage_name for f in feedback] == [f'stage-{i}' for i in range(5)]
    assert list(feedback[3].error) == pytest.approx([0.9, 3.0, 3.0, -3.0])
    assert feedback[4].time_in_stage_s == pytest.approx(2.0)


def test_server_exits_cleanly_on_sigint(server, processes):
    assert server.poll() is None, processes.describe()
    assert processes.stop(server) == 0, processes.describe()
