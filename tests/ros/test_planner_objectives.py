"""The planner node's direct objectives (issue 7) over real DDS: min_time / min_effort.

The node runs in-process with the configured parameters (``direct.*`` in the pr_planner
section); the probe is the client. Checked: a min_time PlanMove from rest succeeds, its plan
honours the force bound (the bound of the request and the peak of the planned loop), the
response is the core's ``plan_direct`` answer for the same request and seed, the reference it
names rebuilds from (family, parameters), it is published on ``planner/plans``; bad and
impossible requests for both new objectives get failure responses with specific reasons; the
paper's plans carry the new fields too (family 'sech2', [q1d, B1, B2, tm, tf], effort, peak).
"""

import math

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.timeout(240)]

WAIT_S = 60.0
START = [0.2, -0.1, 0.0, 0.0]     # case 1, at rest
TARGET = (-0.3, 0.3)
BOUND_N = 2.0
# generous: the direct planner stops taking new starts when its wall budget is spent, so a
# loaded machine could otherwise give the node and the in-test core call different plans
BUDGET_S = 60.0


def _overrides():
    from pr_robot_model.params import load_section
    from rclpy.parameter import Parameter
    return [Parameter(k, value=v) for k, v in load_section('pr_planner').items()]


@pytest.fixture
def planner(ros_context):
    from pr_robot_msgs.msg import Plan
    from pr_robot_msgs.srv import PlanMove
    from pr_robot_planner.planner_node import PlannerNode
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    node = PlannerNode(context=ros_context, parameter_overrides=_overrides())
    probe = rclpy.create_node('objective_probe', context=ros_context)
    plans = []
    probe.create_subscription(Plan, 'planner/plans', plans.append, 10)
    client = probe.create_client(PlanMove, 'plan_move')
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    executor.add_node(probe)
    try:
        assert client.wait_for_service(timeout_sec=WAIT_S)
        yield node, client, executor, plans
    finally:
        executor.shutdown()
        probe.destroy_node()
        node.destroy_node()


def _request(state, target, objective, **options):
    from pr_robot_msgs.srv import PlanMove

    req = PlanMove.Request()
    req.stamp.sec, req.stamp.nanosec = 3, 250_000_000
    req.state = [float(v) for v in state]
    req.q1_target, req.q2_target = target
    req.options.objective = objective
    for name, value in options.items():
        setattr(req.options, name, value)
    return req


def _call(client, executor, spin_until, requests):
    futures = [client.call_async(r) for r in requests]
    assert spin_until(executor, lambda: all(f.done() for f in futures), WAIT_S * len(futures))
    return [f.result() for f in futures]


def test_min_time_plan_honours_the_force_bound_and_is_the_core_plan(planner, spin_until):
    from pr_robot_model.params import load_robot
    from pr_robot_msgs.msg import PlanOptions as O
    from pr_robot_planner.direct_planner import (
        load_direct_params,
        plan_direct,
        reference_from_parameters,
    )

    node, client, executor, plans = planner
    [resp] = _call(client, executor, spin_until, [
        _request(START, TARGET, O.OBJECTIVE_MIN_TIME, seed=0, max_effort_n=BOUND_N,
                 time_budget_s=BUDGET_S)])
    assert resp.success, resp.reason
    assert resp.objective == O.OBJECTIVE_MIN_TIME and resp.reason == ''
    assert 0.0 < resp.peak_force_n <= BOUND_N + 1e-9, resp.peak_force_n
    assert resp.effort_n2s > 0.0 and resp.duration_s == resp.tf > 0.0
    assert math.isnan(resp.b1) and math.isnan(resp.tm) and resp.cost <= 1e-3
    core = plan_direct(START, *TARGET, objective='min_time', robot=load_robot(),
                       params=load_direct_params(), max_effort_n=BOUND_N, seed=0,
                       time_budget_s=BUDGET_S)
    assert core.success
    assert list(resp.parameters) == list(core.parameters) and resp.family == core.family
    for name in ('duration_s', 'effort_n2s', 'peak_force_n', 'q2_goal', 'cost'):
        assert getattr(resp, name) == getattr(core, name), name
    ref = reference_from_parameters(resp.family, list(resp.parameters))
    assert ref.tf == pytest.approx(resp.duration_s, abs=1e-12)
    assert ref.sample(0.0)[0] == pytest.approx(START[0], abs=1e-12)
    assert ref.sample(resp.duration_s + 1.0) == (TARGET[0], 0.0, 0.0)
    assert spin_until(executor, lambda: plans, WAIT_S)
    assert plans[-1].family == resp.family and list(plans[-1].parameters) == list(
        resp.parameters) and plans[-1].peak_force_n == resp.peak_force_n


def test_bad_and_impossible_direct_requests_fail_with_reasons(planner, spin_until):
    from pr_robot_msgs.msg import PlanOptions as O

    node, client, executor, plans = planner
    cases = []
    for objective in (O.OBJECTIVE_MIN_TIME, O.OBJECTIVE_MIN_EFFORT):
        cases += [
            (_request(START, (math.nan, 1.0), objective), 'q1_target = nan is not finite'),
            (_request([0.0, math.nan, 0.0, 0.0], TARGET, objective), 'state.q2 = nan'),
            (_request(START, TARGET, objective, duration_s=math.inf), 'options.duration_s'),
            (_request(START, TARGET, objective, max_effort_n=1e9), 'options.max_effort_n'),
            (_request(START, TARGET, objective, b_max_m=1.0), 'not used by the'),
            # the link at rest on sin q2 = 0 cannot be moved by the slider (eq. 3)
            (_request([0.0, 0.0, 0.0, 0.0], TARGET, objective), 'not reachable'),
            (_request([0.0, 0.5, 0.3, 0.0], TARGET, objective), 'not at rest'),
        ]
    # within the limits but not reachable: min_time within 0.2 s at most 0.5 N
    cases.append((_request(START, TARGET, O.OBJECTIVE_MIN_TIME, max_effort_n=0.5,
                           duration_s=0.2), 'not reachable'))
    answers = _call(client, executor, spin_until, [r for r, _ in cases])
    for (req, word), resp in zip(cases, answers):
        assert not resp.success and word in resp.reason, (req.options.objective, word,
                                                            resp.reason)
        assert resp.objective == req.options.objective and list(resp.parameters) == []
    # still serving, and the paper's plan carries the new fields
    [ok] = _call(client, executor, spin_until, [
        _request([-0.3, 0.11, 0.0, 0.017], (-0.3, 0.3), O.OBJECTIVE_PAPER_K, seed=1)])
    assert ok.success and ok.family == 'sech2' and ok.objective == O.OBJECTIVE_PAPER_K
    assert list(ok.parameters) == [-0.3, ok.b1, ok.b2, ok.tm, ok.tf]
    assert ok.duration_s == ok.tf and ok.effort_n2s > 0.0 and ok.peak_force_n > 0.0
