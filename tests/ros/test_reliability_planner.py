"""Reliability of ``pr_planner`` against bad requests: specific refusals and a fuzz of >= 1,000.

The planner runs as its own process (the console script, real DDS, this run's isolated domain)
with a small DE budget (``planner.time_budget_s`` 0.05 s), so a fuzz request the node accepts
costs at most that. The fuzz is property-based (hypothesis, derandomized so CI runs the same
requests every time): batches of 10 requests, mostly wild (NaN, inf, huge, negative, every
option field) and some near a valid stage-1 end state, all sent at once. Every request must be
answered within the deadline with a consistent response (a success has finite parameters with
0 < tm < tf and k <= epsilon; a failure has a reason; a request that breaks a rule is refused),
every answer must appear on ``planner/plans``, and afterwards the same process must still
serve a valid request with no traceback in its output.
"""

from __future__ import annotations

import math
from pathlib import Path
import sys

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.timeout(240)]

WAIT_S = 30.0
BATCH = 10
N_REQUESTS = 1000
SMALL_BUDGET_S = 0.05
EPSILON = 4e-4
SWITCH = [-0.3, 0.11, 0.0, 0.017]   # case 1's stage-1 end state (approximately)
TARGET = (-0.3, 0.3)


@pytest.fixture(scope='module')
def planner_process(ros_env, tmp_path_factory):
    import rosutil

    group = rosutil.ProcessGroup(ros_env, tmp_path_factory.mktemp('planner-fuzz'))
    exe = str(Path(sys.executable).parent / 'pr_planner')
    proc = group.start([exe, '--ros-args', '-p', f'planner.time_budget_s:={SMALL_BUDGET_S}',
                        '-p', 'node.progress_every:=0'], name='pr_planner')
    try:
        assert proc.wait_for_output('plan_move ready', 60.0), proc.output()
        yield proc
    finally:
        group.stop_all()


@pytest.fixture(scope='module')
def client_node(ros_domain_id):
    from pr_robot_msgs.msg import Plan
    from pr_robot_msgs.srv import PlanMove
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile

    context = Context()
    rclpy.init(args=[], context=context, domain_id=ros_domain_id)
    node = rclpy.create_node('planner_fuzzer', context=context)
    plans = []
    node.create_subscription(Plan, 'planner/plans', plans.append, 100)
    # the default depth (10) would drop responses to a burst of more than 10 requests
    client = node.create_client(PlanMove, 'plan_move', qos_profile=QoSProfile(depth=1000))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        yield executor, client, plans
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        context.destroy()


def _request(state, target, budget=0.0, seed=-1, stamp=(1, 0), **options):
    from pr_robot_msgs.srv import PlanMove

    req = PlanMove.Request()
    req.stamp.sec, req.stamp.nanosec = stamp
    req.state = [float(v) for v in state]
    req.q1_target, req.q2_target = (float(v) for v in target)
    req.options.seed = seed
    req.options.time_budget_s = float(budget)
    for name, value in options.items():
        setattr(req.options, name, value)
    return req


def _call_all(executor, client, requests, timeout_s=WAIT_S):
    from rosutil import spin_until

    futures = [client.call_async(r) for r in requests]
    assert spin_until(executor, lambda: all(f.done() for f in futures), timeout_s), \
        f'{sum(not f.done() for f in futures)} of {len(futures)} requests unanswered'
    return [f.result() for f in futures]


def _must_refuse(req) -> str:
    """An independent statement of the rules (docs/reliability.md): why ``req`` must fail."""
    state = list(req.state)
    targets = [req.q1_target, req.q2_target]
    opts = req.options
    option_values = [opts.time_budget_s, opts.b_max_m, opts.pulse_min_s, opts.pulse_max_s,
                     opts.max_effort_n, opts.control_period_s]
    if not all(math.isfinite(v) for v in state + targets + option_values):
        return 'non-finite'
    if any(v < 0.0 for v in option_values):
        return 'negative option'
    if opts.time_budget_s > 60.0 or opts.b_max_m > 10.0:
        return 'absurd option'
    if opts.objective > 3:   # no such PlanOptions constant (0-3 may be implemented later)
        return 'undefined objective'
    if not (-2.0 <= state[0] <= 2.0 and -2.0 <= req.q1_target <= 2.0):
        return 'slider range'
    if abs(state[0] - req.q1_target) > 0.05 or abs(state[2]) > 0.05:
        return 'not at the end of stage 1'
    if math.sin(state[1]) == 0.0 and state[3] == 0.0 and \
            abs(math.remainder(req.q2_target - state[1], 2 * math.pi)) > EPSILON:
        return 'unreachable'
    return ''


def _check(req, resp) -> None:
    why = _must_refuse(req)
    if resp.success:
        assert not why, f'accepted a request that must be refused ({why}): {req}'
        assert resp.reason == ''
        values = [resp.b1, resp.b2, resp.tm, resp.tf, resp.cost, resp.q2_goal]
        assert all(math.isfinite(v) for v in values), resp
        assert 0.0 < resp.tm < resp.tf and resp.cost <= EPSILON, resp
    else:
        assert resp.reason.strip(), f'failure without a reason for {req}'


def test_specific_reasons_for_bad_requests(planner_process, client_node):
    executor, client, _ = client_node
    assert client.wait_for_service(timeout_sec=WAIT_S)
    cases = {
        'nan q2_dot': (_request([-0.3, 0.1, 0.0, math.nan], TARGET), 'state.q2_dot'),
        'inf q2 target': (_request(SWITCH, (-0.3, -math.inf)), 'q2_target'),
        'nan budget': (_request(SWITCH, TARGET, budget=math.nan), 'time_budget_s'),
        'negative budget': (_request(SWITCH, TARGET, budget=-0.5), 'time_budget_s'),
        'absurd budget': (_request(SWITCH, TARGET, budget=1e9), 'time_budget_s'),
        'absurd bound': (_request(SWITCH, TARGET, b_max_m=1e6), 'b_max_m'),
        'inf bound': (_request(SWITCH, TARGET, b_max_m=math.inf), 'b_max_m'),
        'tiny pulse': (_request(SWITCH, TARGET, pulse_min_s=1e-9), 'pulse_min_s'),
        'empty pulse range': (_request(SWITCH, TARGET, pulse_min_s=6.0, pulse_max_s=4.0),
                              'pulse bounds empty'),
        'target off the slider': (_request([1.99, 0.1, 0.0, 0.0], (2.5, 0.3)), 'slider range'),
        'start off the slider': (_request([-3.0, 0.1, 0.0, 0.0], (-0.3, 0.3)), 'slider range'),
        'not at rest': (_request([-0.3, 0.1, 0.3, 0.0], TARGET), 'not at rest'),
        'not where stage 1 ends': (_request([0.5, 0.1, 0.0, 0.0], TARGET), 'stage 1'),
        'huge angle': (_request([-0.3, 1e12, 0.0, 0.0], TARGET), 'max_abs_q2'),
        'unreachable q2': (_request([-0.3, 0.0, 0.0, 0.0], (-0.3, 1.0)), 'not reachable'),
        'unreachable at pi': (_request([-0.3, math.pi, 0.0, 0.0], (-0.3, 0.5)),
                              'not reachable'),
        'undefined objective': (_request(SWITCH, TARGET, objective=200), 'objective 200'),
    }
    responses = _call_all(executor, client, [req for req, _ in cases.values()])
    for (name, (_, word)), resp in zip(cases.items(), responses):
        assert not resp.success and word in resp.reason, (name, resp.reason)
    # at rest on sin q2 = 0 with the goal already there is fine (q2 simply stays)
    stay, ok = _call_all(executor, client, [
        _request([-0.3, 0.0, 0.0, 0.0], (-0.3, 2 * math.pi), budget=10.0),
        _request(SWITCH, TARGET, budget=10.0, seed=3)])
    assert 'not reachable' not in stay.reason, stay.reason
    assert ok.success, ok.reason
    assert planner_process.poll() is None


def test_fuzzed_requests_all_answered_and_node_still_serves(planner_process, client_node):
    from hypothesis import HealthCheck, Phase, given, settings
    from hypothesis import strategies as st

    executor, client, plans = client_node
    assert client.wait_for_service(timeout_sec=WAIT_S)
    plans_before = len(plans)

    wild = st.one_of(
        st.floats(allow_nan=True, allow_infinity=True),
        st.sampled_from([0.0, -0.0, math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324,
                         -1.0, 2.0, 1e6]))
    near = st.floats(min_value=-0.02, max_value=0.02)
    angle = st.one_of(st.floats(min_value=-7.0, max_value=7.0),
                      st.sampled_from([0.0, math.pi, -math.pi]), wild)

    @st.composite
    def requests(draw):
        q1d = draw(st.one_of(st.floats(min_value=-2.5, max_value=2.5), wild))
        valid_start = draw(st.booleans())
        if valid_start and math.isfinite(q1d):
            q1 = q1d + draw(near)
            dq1 = draw(near)
        else:
            q1, dq1 = draw(wild), draw(wild)
        q2 = draw(angle)
        dq2 = draw(st.one_of(st.floats(min_value=-1.0, max_value=1.0), st.just(0.0), wild))
        q2d = draw(angle)
        # a budget the node accepts is small (<= 0.1 s), so accepted requests stay cheap
        budget = draw(st.one_of(st.just(0.0), st.floats(min_value=0.005, max_value=0.1),
                                st.sampled_from([-1.0, math.nan, math.inf, 61.0, 1e300])))
        option = st.one_of(st.just(0.0), wild, st.floats(min_value=0.05, max_value=12.0))
        seed = draw(st.one_of(st.just(-1), st.integers(-2 ** 63, 2 ** 63 - 1)))
        stamp = (draw(st.integers(-2 ** 31, 2 ** 31 - 1)), draw(st.integers(0, 2 ** 32 - 1)))
        return _request([q1, q2, dq1, dq2], (q1d, q2d), budget=budget, seed=seed, stamp=stamp,
                        objective=draw(st.one_of(st.integers(0, 1), st.integers(0, 255))),
                        b_max_m=draw(option), pulse_min_s=draw(option),
                        pulse_max_s=draw(option),
                        max_effort_n=draw(st.one_of(st.just(0.0), st.just(0.0), wild)),
                        control_period_s=draw(st.one_of(st.just(0.0), st.just(0.0), wild)))

    sent = []
    outcome = {'success': 0, 'failure': 0}

    @settings(max_examples=N_REQUESTS // BATCH + 5, deadline=None, derandomize=True,
              database=None, suppress_health_check=list(HealthCheck),
              phases=(Phase.explicit, Phase.generate))  # no shrinking: bounded time
    @given(st.lists(requests(), min_size=BATCH, max_size=BATCH))
    def fuzz(batch):
        for req, resp in zip(batch, _call_all(executor, client, batch)):
            _check(req, resp)
            outcome['success' if resp.success else 'failure'] += 1
        sent.extend(batch)

    fuzz()
    assert len(sent) >= N_REQUESTS
    # at least some fuzzed requests were plannable, and most were refused
    assert outcome['success'] >= 10 and outcome['failure'] >= N_REQUESTS // 2, outcome
    # every answer was also published on planner/plans (none lost)
    from rosutil import spin_until
    assert spin_until(executor, lambda: len(plans) - plans_before >= len(sent), WAIT_S), \
        (len(plans) - plans_before, len(sent))
    # the node is alive, serves a valid request, and no exception escaped it
    ok, = _call_all(executor, client, [_request(SWITCH, TARGET, budget=10.0, seed=1)])
    assert ok.success, ok.reason
    assert planner_process.poll() is None
    assert 'Traceback' not in planner_process.output()
    print(f'fuzzed {len(sent)} requests: {outcome}')
