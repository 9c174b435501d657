"""The planner node's contract over real DDS: plan_move, planner/plans, bad requests, concurrency.

The node runs in-process with the configured parameters; the probe is the client. The plan the
service returns must be the plan the core computes for the same request and seed (the node
only wraps it), and a long DE run must not keep the node from answering anything else.
"""

import math
import time

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]

WAIT_S = 20.0
# case 1's stage-1 end state (approximately) and target
SWITCH = [-0.3, 0.11, 0.0, 0.017]
TARGET = (-0.3, 0.3)


def config_overrides(node_name):
    """Return the node's config section as parameter overrides (as --params-file gives)."""
    from pr_robot_model.params import load_section
    from rclpy.parameter import Parameter
    return [Parameter(k, value=v) for k, v in load_section(node_name).items()]


@pytest.fixture
def planner(ros_context):
    from pr_robot_msgs.msg import Plan
    from pr_robot_planner.planner_node import PlannerNode
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    node = PlannerNode(context=ros_context, parameter_overrides=config_overrides('pr_planner'))
    probe = rclpy.create_node('planner_probe', context=ros_context)
    plans = []
    probe.create_subscription(Plan, 'planner/plans', plans.append, 10)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    executor.add_node(probe)
    try:
        yield node, probe, executor, plans
    finally:
        executor.shutdown()
        probe.destroy_node()
        node.destroy_node()


def _request(state, target, seed=-1, budget=0.0, objective=0):
    from pr_robot_msgs.srv import PlanMove

    req = PlanMove.Request()
    req.stamp.sec, req.stamp.nanosec = 9, 500_000_000
    req.state = [float(v) for v in state]
    req.q1_target, req.q2_target = target
    req.options.seed = seed
    req.options.time_budget_s = budget
    req.options.objective = objective
    return req


def test_plan_move_returns_the_core_plan_and_publishes_it(planner, spin_until):
    from pr_robot_model.params import load_robot
    from pr_robot_msgs.srv import PlanMove
    from pr_robot_planner.de_planner import load_planner_params, plan_move

    node, probe, executor, plans = planner
    client = probe.create_client(PlanMove, 'plan_move')
    assert client.wait_for_service(timeout_sec=WAIT_S)
    future = client.call_async(_request(SWITCH, TARGET, seed=7))
    assert spin_until(executor, future.done, WAIT_S)
    resp = future.result()
    core = plan_move(SWITCH, *TARGET, load_robot(), load_planner_params(), seed=7)
    assert resp.success and core.success, resp.reason
    for name in ('b1', 'b2', 'tm', 'tf', 'cost', 'q2_goal'):
        assert getattr(resp, name) == getattr(core, name), name
    assert resp.seed == 7 and resp.generations == core.generations
    assert resp.evaluations == core.evaluations and resp.reason == ''
    assert resp.cost <= 4e-4 and 0.0 < resp.tm < resp.tf
    assert spin_until(executor, lambda: plans, WAIT_S), 'no plan on planner/plans'
    msg = plans[-1]
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (9, 500_000_000)
    assert list(msg.start_state) == SWITCH and (msg.q1_target, msg.q2_target) == TARGET
    assert (msg.success, msg.b1, msg.tf, msg.seed) == (True, resp.b1, resp.tf, 7)


def test_bad_requests_get_a_failure_with_a_reason(planner, spin_until):
    from pr_robot_msgs.msg import PlanOptions
    from pr_robot_msgs.srv import PlanMove

    node, probe, executor, plans = planner
    client = probe.create_client(PlanMove, 'plan_move')
    assert client.wait_for_service(timeout_sec=WAIT_S)
    cases = {
        'nan state': (_request([math.nan, 0.0, 0.0, 0.0], TARGET), 'finite'),
        'inf target': (_request(SWITCH, (math.inf, 0.3)), 'finite'),
        'objective': (_request(SWITCH, TARGET, objective=PlanOptions.OBJECTIVE_MIN_EFFORT + 7),
                      'objective'),
        'budget': (_request(SWITCH, TARGET, budget=-1.0), 'time_budget_s'),
    }
    futures = {name: client.call_async(req) for name, (req, _) in cases.items()}
    assert spin_until(executor, lambda: all(f.done() for f in futures.values()), WAIT_S)
    for name, (_, word) in cases.items():
        resp = futures[name].result()
        assert not resp.success and word in resp.reason, (name, resp.reason)
    # the node is still serving
    ok = client.call_async(_request(SWITCH, TARGET, seed=1))
    assert spin_until(executor, ok.done, WAIT_S) and ok.result().success
    assert spin_until(executor, lambda: len(plans) == len(cases) + 1, WAIT_S)


def test_a_long_plan_does_not_block_other_requests_or_parameters(planner, spin_until):
    from pr_robot_msgs.srv import PlanMove
    from rcl_interfaces.srv import GetParameters

    node, probe, executor, plans = planner
    client = probe.create_client(PlanMove, 'plan_move')
    params = probe.create_client(GetParameters, '/pr_planner/get_parameters')
    assert client.wait_for_service(timeout_sec=WAIT_S)
    assert params.wait_for_service(timeout_sec=WAIT_S)
    # q2 = 1 mrad at rest barely moves (the coupling is sin q2): DE runs until it gives up
    # (q2 = 0 exactly is refused at once as unreachable, tests/ros/test_reliability_planner.py)
    t0 = time.monotonic()
    slow = client.call_async(_request([0.0, 1e-3, 0.0, 0.0], (0.0, 1.0), budget=3.0))
    assert spin_until(executor, lambda: node.running == 1, WAIT_S)
    quick = client.call_async(_request(SWITCH, TARGET, seed=2))
    query = params.call_async(GetParameters.Request(names=['node.workers']))
    assert spin_until(executor, lambda: quick.done() and query.done(), WAIT_S)
    assert not slow.done(), 'the long plan finished first: the test proves nothing'
    assert quick.result().success and query.result().values[0].integer_value == 2
    assert spin_until(executor, slow.done, WAIT_S)
    assert not slow.result().success and 'not reachable' in slow.result().reason
    assert time.monotonic() - t0 < WAIT_S


def test_a_re_sent_request_is_answered_from_the_same_run_and_published_once(
        planner, spin_until):
    from pr_robot_msgs.srv import PlanMove

    node, probe, executor, plans = planner
    client = probe.create_client(PlanMove, 'plan_move')
    assert client.wait_for_service(timeout_sec=WAIT_S)
    first = _request(SWITCH, TARGET, seed=5, budget=5.0)
    again = _request(SWITCH, TARGET, seed=5, budget=5.0)
    again.attempt = 1
    futures = [client.call_async(first), client.call_async(again)]
    assert spin_until(executor, lambda: all(f.done() for f in futures), WAIT_S)
    a, b = (f.result() for f in futures)
    assert a.success and a == b, (a.reason, b.reason)   # one run, the same answer (wall_s too)
    late = client.call_async(again)                      # after the run: from the answers kept
    assert spin_until(executor, late.done, WAIT_S) and late.result() == a
    spin_until(executor, lambda: len(plans) > 1, 1.0)
    assert len(plans) == 1 and plans[0].b1 == a.b1


def test_a_plan_made_for_non_default_gains_lands_as_well_as_one_for_the_defaults(
        ros_context, spin_until):
    """
    Issue 12: the stage-2 gains that execute a plan must be the ones it was made for.

    Here the gains come from the planner's own file: the shared ``controller.p2`` /
    ``controller.d2`` (``/**``, which the controller runs too). From a start the request
    limits allow (q1 3 cm off its target, still moving at 4 cm/s) the switch transient
    e = q1 - Tr obeys e'' + D2 e' + P2 e = 0, so the plan depends on the gains: made for the
    defaults and executed with P2 = 0.25, D2 = 0.9 it misses by ~0.1 rad (measured).
    """
    from pr_robot_msgs.srv import PlanMove
    from pr_robot_planner.planner_node import PlannerNode
    from pr_robot_planner.replan import closed_loop_end_states
    from pr_robot_model.params import load_robot
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    start, target = [0.13, 0.6, 0.04, 0.0], (0.1, 1.0)
    robot = load_robot()
    misses = {}
    for p2, d2 in ((1.0, 1.8), (0.25, 0.9)):
        overrides = config_overrides('pr_planner') + [
            Parameter('controller.p2', value=p2), Parameter('controller.d2', value=d2)]
        node = PlannerNode(context=ros_context, parameter_overrides=overrides)
        probe = rclpy.create_node('gains_probe', context=ros_context)
        executor = SingleThreadedExecutor(context=ros_context)
        executor.add_node(node)
        executor.add_node(probe)
        try:
            client = probe.create_client(PlanMove, 'plan_move')
            assert client.wait_for_service(timeout_sec=WAIT_S)
            future = client.call_async(_request(start, target, seed=0, budget=10.0))
            assert spin_until(executor, future.done, WAIT_S)
        finally:
            executor.shutdown()
            probe.destroy_node()
            node.destroy_node()
        resp = future.result()
        assert resp.success, resp.reason
        # the plan executed by the loop that runs it: eq. (21) with these gains, continuous
        end = closed_loop_end_states(start, 0.0, [[target[0], resp.b1, resp.b2, resp.tm,
                                                   resp.tf]], robot, p2, d2, period=0.0)[0]
        misses[p2, d2] = abs(end[1] - resp.q2_goal) + abs(end[3])
    assert max(misses.values()) <= 4e-4, misses   # planner.epsilon: both land


def test_the_gains_sent_with_a_request_are_the_ones_planned_for(ros_context, spin_until):
    """
    Issue 12: P2/D2 travel with every plan request (PlanOptions.p2/d2, filled by the
    controller's plan_request_msg) and the planner plans for them, whatever its own file says.
    One planner with the configured gains (1.0, 1.8) answers two requests from the start of the
    test above, one per pair of gains: each plan lands when executed with the gains it was
    requested for; the plan for the defaults, executed with (0.25, 0.9), does not.
    """
    from pr_robot_control.ros_io import plan_request_msg
    from pr_robot_control.stages import PlanRequest
    from pr_robot_msgs.srv import PlanMove
    from pr_robot_planner.planner_node import PlannerNode
    from pr_robot_planner.replan import closed_loop_end_states
    from pr_robot_model.params import load_robot
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    start, target = [0.13, 0.6, 0.04, 0.0], (0.1, 1.0)
    robot = load_robot()
    node = PlannerNode(context=ros_context, parameter_overrides=config_overrides('pr_planner'))
    probe = rclpy.create_node('gains_request_probe', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    executor.add_node(probe)
    plans = {}
    try:
        client = probe.create_client(PlanMove, 'plan_move')
        assert client.wait_for_service(timeout_sec=WAIT_S)
        for p2, d2 in ((1.0, 1.8), (0.25, 0.9)):
            req = plan_request_msg(PlanRequest(x_start=start, t_s=9.5, q1d=target[0],
                                               q2d=target[1], p2=p2, d2=d2))
            assert (req.options.p2, req.options.d2) == (p2, d2)
            req.options.seed, req.options.time_budget_s = 0, 10.0
            future = client.call_async(req)
            assert spin_until(executor, future.done, WAIT_S)
            resp = future.result()
            assert resp.success, resp.reason
            plans[p2, d2] = resp
    finally:
        executor.shutdown()
        probe.destroy_node()
        node.destroy_node()

    def miss(resp, p2, d2) -> float:
        end = closed_loop_end_states(start, 0.0, [[target[0], resp.b1, resp.b2, resp.tm,
                                                   resp.tf]], robot, p2, d2, period=0.0)[0]
        return abs(end[1] - resp.q2_goal) + abs(end[3])

    assert miss(plans[1.0, 1.8], 1.0, 1.8) <= 4e-4
    assert miss(plans[0.25, 0.9], 0.25, 0.9) <= 4e-4     # planned for the requested gains
    assert miss(plans[1.0, 1.8], 0.25, 0.9) > 1e-2       # the gains matter for this start
