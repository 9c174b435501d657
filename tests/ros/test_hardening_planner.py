"""``pr_planner`` stays responsive under hostile requests (issue 16).

One planner process for the module (the console script, this run's isolated domain) with a
small default budget (planner.time_budget_s 0.2 s), a short queue (node.max_queue 3) and a
slider range that ends 1 cm above the test target (limits.q1_max), so that:

* the denial-of-service options of the issue (control_period_s 1e-6, max_effort_n 1e-5, a
  600 s plan at 1e-4 s) are refused at once with the option's limit (on main: 77 s and
  3.75 GB, 141 s);
* long requests beyond the queue get an immediate "planner busy" answer with the reason, and a
  default-budget request is answered while the long lane is full;
* a burst of 1,500 requests is answered in full (on main a burst above ~1,000 lost the rest);
* a plan whose slider reference leaves limits.q1_min/q1_max is a failure, not a success;
* hypothesis-generated direct-objective requests (fixed seed) are each answered, none hangs.
"""

from __future__ import annotations

import math
from pathlib import Path
import sys
import time

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.timeout(180)]

WAIT_S = 30.0
BUDGET_S = 0.2
MAX_QUEUE = 3
SWITCH = [-0.3, 0.11, 0.0, 0.017]
TARGET = (-0.3, 0.3)
Q1_MAX = 0.5       # limits.q1_max of this planner
LONG_S = 5.0       # budget of the long requests


@pytest.fixture(scope='module')
def planner(ros_env, tmp_path_factory):
    import rosutil

    group = rosutil.ProcessGroup(ros_env, tmp_path_factory.mktemp('planner-hardening'))
    proc = group.start([str(Path(sys.executable).parent / 'pr_planner'), '--ros-args',
                        '-p', f'planner.time_budget_s:={BUDGET_S}',
                        '-p', 'direct.time_budget_s:=1.0', '-p', 'node.progress_every:=0',
                        '-p', f'node.max_queue:={MAX_QUEUE}',
                        '-p', f'limits.q1_max:={Q1_MAX}'], name='pr_planner')
    try:
        assert proc.wait_for_output('plan_move ready', 90.0), proc.output()
        yield proc
    finally:
        group.stop_all()


@pytest.fixture(scope='module')
def client(ros_domain_id):
    from pr_robot_msgs.srv import PlanMove
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile

    context = Context()
    rclpy.init(args=[], context=context, domain_id=ros_domain_id)
    node = rclpy.create_node('planner_hardening_client', context=context)
    cli = node.create_client(PlanMove, 'plan_move', qos_profile=QoSProfile(depth=5000))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        assert cli.wait_for_service(timeout_sec=WAIT_S)
        yield executor, cli
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        context.destroy()


def _request(state=SWITCH, target=TARGET, **options):
    from pr_robot_msgs.srv import PlanMove

    req = PlanMove.Request()
    req.stamp.sec = 1
    req.state = [float(v) for v in state]
    req.q1_target, req.q2_target = (float(v) for v in target)
    req.options.seed = 1
    for name, value in options.items():
        setattr(req.options, name, value)
    return req


def _call(client, requests, timeout_s=WAIT_S):
    from rosutil import spin_until

    executor, cli = client
    futures = [cli.call_async(r) for r in requests]
    assert spin_until(executor, lambda: all(f.done() for f in futures), timeout_s), \
        f'{sum(not f.done() for f in futures)} of {len(futures)} unanswered'
    return [f.result() for f in futures]


def test_denial_of_service_options_are_refused_at_once(planner, client):
    from pr_robot_msgs.msg import PlanOptions as O

    start = [0.0, 0.5, 0.0, 0.0]
    cases = {
        'period 1e-6': (_request(start, (0.4, 2.0), objective=O.OBJECTIVE_MIN_TIME,
                                 max_effort_n=2.0, control_period_s=1e-6, time_budget_s=2.0),
                        'control_period_s'),
        'force 1e-5': (_request(start, (0.4, 2.0), objective=O.OBJECTIVE_MIN_TIME,
                                max_effort_n=1e-5), 'min_effort_n'),
        '6e6 ticks': (_request(start, (0.4, 2.0), objective=O.OBJECTIVE_MIN_EFFORT,
                               duration_s=600.0, control_period_s=1e-4), 'max_control_ticks'),
        'paper gains 1e-300': (_request(p2=1e-300), 'p2'),
    }
    t0 = time.monotonic()
    responses = _call(client, [req for req, _ in cases.values()])
    elapsed = time.monotonic() - t0
    for (name, (_, word)), resp in zip(cases.items(), responses):
        assert not resp.success and word in resp.reason, (name, resp.reason)
        assert resp.evaluations == 0, name            # refused before any planning
    assert elapsed < 10.0, elapsed                     # not 77 s / 141 s


def test_beyond_the_queue_busy_at_once_and_a_default_request_still_served(planner, client):
    from rosutil import spin_until

    executor, cli = client
    # long-budget requests the planner cannot meet (pulses far too short): each runs its budget
    long = [_request(time_budget_s=LONG_S, pulse_min_s=0.1, pulse_max_s=0.11, seed=k)
            for k in range(MAX_QUEUE + 5)]
    futures = [cli.call_async(r) for r in long]
    assert spin_until(executor, lambda: sum(f.done() for f in futures) >= 5, WAIT_S)
    busy = [f.result() for f in futures if f.done()]
    assert len(busy) >= 5 and all('planner busy' in r.reason and 'node.max_queue' in r.reason
                                  for r in busy), [r.reason for r in busy]
    t0 = time.monotonic()
    ok, = _call(client, [_request(seed=2)])      # the default lane is free
    waited = time.monotonic() - t0
    assert ok.success, ok.reason
    assert waited < LONG_S - 1.0, waited         # not behind the runs of the long lane
    assert spin_until(executor, lambda: all(f.done() for f in futures),
                      MAX_QUEUE * LONG_S * 2 + WAIT_S)
    assert planner.poll() is None


def test_a_burst_of_1500_requests_is_answered_in_full(planner, client):
    burst = [_request(state=[math.nan, 0.0, 0.0, 0.0], seed=k) for k in range(1500)]
    responses = _call(client, burst, timeout_s=90.0)
    assert len(responses) == 1500 and not any(r.success for r in responses)
    assert all(r.reason for r in responses)


def test_a_plan_leaving_the_slider_range_is_a_failure(planner, client, ros_env, tmp_path):
    # a 5 cm slider: start and target inside it, but any plan that turns the link 0.19 rad
    # swings the slider further (a bounded plan may swing either way: so both ends are near)
    import rosutil

    group = rosutil.ProcessGroup(ros_env, tmp_path)
    proc = group.start([str(Path(sys.executable).parent / 'pr_planner'), '--ros-args',
                        '-r', 'plan_move:=narrow/plan_move', '-r', '__node:=narrow_planner',
                        '-p', 'node.progress_every:=0', '-p', 'limits.q1_min:=0.45',
                        '-p', 'limits.q1_max:=0.5'], name='narrow_planner')
    try:
        assert proc.wait_for_output('plan_move ready', 90.0), proc.output()
        from pr_robot_msgs.srv import PlanMove
        from rclpy.qos import QoSProfile

        executor, _ = client
        node = executor.get_nodes()[0]
        narrow = node.create_client(PlanMove, 'narrow/plan_move', qos_profile=QoSProfile(depth=5))
        try:
            assert narrow.wait_for_service(timeout_sec=WAIT_S)
            resp, = _call((executor, narrow), [_request([0.475, 0.11, 0.0, 0.017],
                                                        (0.475, 0.3), time_budget_s=2.0)])
            assert not resp.success and 'leaves the slider range' in resp.reason, resp.reason
        finally:
            node.destroy_client(narrow)
    finally:
        group.stop_all()


def test_generated_direct_requests_are_each_answered(planner, client):
    from hypothesis import HealthCheck, Phase, given, settings
    from hypothesis import strategies as st

    wild = st.one_of(st.floats(), st.sampled_from([0.0, 1e-300, 5e-324, 1e-6, 1e-5, 1e308]))
    counts = {'success': 0, 'failure': 0}

    @settings(max_examples=25, deadline=None, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck), phases=(Phase.explicit, Phase.generate))
    @given(objective=st.sampled_from([2, 3]), period=st.one_of(st.just(0.0), wild),
           duration=st.one_of(st.just(0.0), wild, st.floats(0.1, 700.0)),
           effort=st.one_of(st.just(2.0), wild),
           budget=st.one_of(st.just(0.0), st.floats(0.01, 0.5), st.sampled_from(
               [math.nan, math.inf, -1.0, 1e308, 5e-324, 61.0])))
    def fuzz(objective, period, duration, effort, budget):
        req = _request([0.0, 0.5, 0.0, 0.0], (0.4, 2.0), objective=objective,
                       control_period_s=period, duration_s=duration, max_effort_n=effort,
                       time_budget_s=budget)
        t0 = time.monotonic()
        resp, = _call(client, [req], timeout_s=WAIT_S)
        assert resp.success or resp.reason
        counts['success' if resp.success else 'failure'] += 1
        # a request is answered within its (bounded) budget and a margin
        allowed = (budget if 0.0 < budget <= 60.0 else 1.0) * 4.0 + 10.0
        assert time.monotonic() - t0 < allowed, (req.options, time.monotonic() - t0)

    fuzz()
    assert counts['failure'] >= 10, counts
    assert planner.poll() is None and 'Traceback' not in planner.output()
