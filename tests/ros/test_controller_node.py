"""The controller node's contract over real DDS, with the real simulator and planner nodes.

All three nodes run in-process on one executor (private context, isolated domain) in lockstep
with a coarse step (dt = 10 ms) and a short hold, so a whole two-stage move takes a few
seconds of wall time. Checked: the move_to action (feedback, stage sequence, result), that the
planner was asked from the measured stage-1 end state, cancel (q1 held where it was), a start
by parameters, and the loss of joint_states (SAFE, zero force, reported).
"""

import math

import numpy as np
from pr_robot_control.stages import Stage
import pytest

# The graphs run in wall time with 60 s waits; those of a test whose verdict hangs on a wall
# window under a second (node.lockstep_timeout_s 0.3 s, node.plan_retry_s 0.5 s) are marked
# serial (alone after the parallel pass), the others run on an xdist worker. (The whole module
# was serial after 60 s waits ran out beside another worker at load 8-12.)
pytestmark = [pytest.mark.ros, pytest.mark.timeout(180)]

WAIT_S = 60.0
DT = 0.01
# q1 starts at its target: stage 1 ends at once and the move is mostly stage 2
X0 = [0.1, 0.6, 0.0, 0.0]
TARGET = (0.1, 1.0)
#: The goal tolerance of these graphs (tolerance.*): the coarse 10 ms step and the short hold
#: do not give the paper's accuracy (q1 ends ~1e-2 m off here), and these tests check the
#: action's mechanics, not the accuracy; the arrival tests give each goal its own tolerance.
COARSE_TOLERANCE = {'tolerance.q1_m': 0.05, 'tolerance.q2_rad': 0.05,
                    'tolerance.dq1_mps': 0.05, 'tolerance.dq2_radps': 0.05}


def _config(node_name, **extra):
    from pr_robot_model.params import load_section
    from rclpy.parameter import Parameter
    values = dict(load_section(node_name))
    values.update(extra)
    return [Parameter(k, value=v) for k, v in values.items()]


class Graph:
    """sim + planner + controller + a probe node on one SingleThreadedExecutor."""

    def __init__(self, context, controller_extra=None, sim_extra=None, planner_cls=None):
        from pr_robot_control.controller_node import ControllerNode
        from pr_robot_msgs.action import MoveTo
        from pr_robot_msgs.msg import ControllerStatus, Plan
        from pr_robot_planner.planner_node import PlannerNode
        from pr_robot_sim.sim_node import SimNode
        import rclpy
        from rclpy.action import ActionClient
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        sim = {'sim.dt_s': DT, 'sim.x0': X0, 'sim.resend_period_s': 0.05}
        sim.update(sim_extra or {})
        # the action's mechanics on the paper's open-loop stage 2, so the result's plan is the
        # planner's (the shipped corrected mode re-plans it: tests/e2e/test_launch_corrected.py)
        ctl = {'controller.hold_s': 0.5, 'node.plan_seed': 3, 'correction.mode': 'paper',
               **COARSE_TOLERANCE}
        ctl.update(controller_extra or {})
        self.sim = SimNode(context=context, parameter_overrides=_config('pr_sim', **sim))
        self.planner = (planner_cls or PlannerNode)(context=context,
                                                    parameter_overrides=_config('pr_planner'))
        self.controller = ControllerNode(context=context,
                                         parameter_overrides=_config('pr_controller', **ctl))
        self.probe = rclpy.create_node('controller_probe', context=context)
        self.states, self.commands, self.status, self.plans = [], [], [], []
        self.probe.create_subscription(JointState, 'joint_states', self.states.append, 1000)
        self.probe.create_subscription(Float64MultiArray, 'effort_controller/commands',
                                       self.commands.append, 1000)
        self.probe.create_subscription(ControllerStatus, 'controller/status',
                                       self.status.append, 1000)
        self.probe.create_subscription(Plan, 'planner/plans', self.plans.append, 10)
        self.action = ActionClient(self.probe, MoveTo, 'move_to')
        self.executor = SingleThreadedExecutor(context=context)
        for node in (self.sim, self.planner, self.controller, self.probe):
            self.executor.add_node(node)

    def close(self):
        self.executor.shutdown()
        self.action.destroy()   # rclpy's destroy_node leaves an action client's endpoints
        for node in (self.probe, self.controller, self.planner, self.sim):
            node.destroy_node()

    def stages(self):
        out = []
        for msg in self.status:
            if not out or out[-1] != msg.stage:
                out.append(msg.stage)
        return out


@pytest.fixture
def graph(ros_context, request):
    g = Graph(ros_context, **getattr(request, 'param', {}))
    try:
        yield g
    finally:
        g.close()


def _send_goal(graph, spin_until, feedback, **fields):
    from pr_robot_msgs.action import MoveTo

    assert graph.action.wait_for_server(timeout_sec=WAIT_S)
    goal = MoveTo.Goal(q1_target=TARGET[0], q2_target=TARGET[1], **fields)
    future = graph.action.send_goal_async(goal, feedback_callback=feedback.append)
    assert spin_until(graph.executor, future.done, WAIT_S)
    handle = future.result()
    assert handle.accepted
    return handle


def test_move_to_runs_both_stages_with_feedback_and_plans_from_the_measured_state(
        graph, spin_until):
    from action_msgs.msg import GoalStatus
    from pr_robot_msgs.msg import ControllerStatus as S
    from pr_robot_runtime.ros_io import stamp_ns, state_from_joint_state

    feedback = []
    handle = _send_goal(graph, spin_until, feedback)
    result_future = handle.get_result_async()
    assert spin_until(graph.executor, result_future.done, WAIT_S)
    wrapped = result_future.result()
    result = wrapped.result
    assert wrapped.status == GoalStatus.STATUS_SUCCEEDED, result.reason
    assert result.success and result.reason == ''
    assert result.error_code == result.SUCCESSFUL and result.error_string == ''
    # a goal without goal_tolerance is judged with the configured tolerance.*
    assert list(result.goal_tolerance) == [0.05] * 4
    assert all(abs(e) <= 0.05 for e in result.final_error)
    assert graph.stages()[-5:] == [S.STAGE_1, S.STAGE_AWAIT_PLAN, S.STAGE_2, S.STAGE_HOLD,
                                   S.STAGE_DONE]
    fb_stages = {fb.feedback.stage for fb in feedback}
    assert {S.STAGE_1, S.STAGE_2, S.STAGE_HOLD} <= fb_stages
    assert len(feedback) >= 10, 'feedback at a steady rate, not only on stage changes'
    progress = [fb.feedback.progress for fb in feedback]
    assert progress == sorted(progress) and progress[-1] > 0.9
    # the plan was asked from the sample at which stage 1 ended (eq. 19)
    plan = result.plan
    assert plan.success and graph.plans and graph.plans[-1].tf == plan.tf
    switch_ns = stamp_ns(plan.header.stamp)
    at_switch = [m for m in graph.states if stamp_ns(m.header.stamp) == switch_ns]
    assert at_switch, 'no joint_states sample at the plan stamp'
    np.testing.assert_array_equal(state_from_joint_state(at_switch[0]), plan.start_state)
    assert result.stage2_end_s == pytest.approx(result.stage1_end_s + plan.tf, abs=1e-9)
    # lockstep: one command per answered sample, so commands ~ distinct stamps
    stamps = {stamp_ns(m.header.stamp) for m in graph.states}
    assert abs(len(graph.commands) - len(stamps)) <= 2
    assert np.allclose(result.final_state, state_from_joint_state(graph.states[-1]), atol=0.05)
    assert abs(result.final_error[0]) < 1e-2


def test_cancel_holds_q1_and_reports(graph, spin_until):
    from action_msgs.msg import GoalStatus
    from pr_robot_msgs.msg import ControllerStatus as S

    feedback = []
    handle = _send_goal(graph, spin_until, feedback)
    assert spin_until(graph.executor, lambda: any(
        f.feedback.stage == S.STAGE_2 and f.feedback.time_in_stage_s > 3.0 for f in feedback),
        WAIT_S)
    cancel = handle.cancel_goal_async()
    result_future = handle.get_result_async()
    assert spin_until(graph.executor, lambda: cancel.done() and result_future.done(), WAIT_S)
    wrapped = result_future.result()
    assert wrapped.status == GoalStatus.STATUS_CANCELED
    assert wrapped.result.reason == 'cancelled' and not wrapped.result.success
    assert wrapped.result.error_code == wrapped.result.CANCELED
    assert wrapped.result.error_string == 'cancelled'
    failed = [m for m in graph.status if m.stage == S.STAGE_FAILED]
    assert failed and failed[0].reason == 'cancelled'
    q1_at_cancel = failed[0].state[0]
    # the stage-1 law now holds q1 where it was: it comes to rest there, not at q1d
    n = len(graph.states)
    assert spin_until(graph.executor, lambda: len(graph.states) > n + int(12.0 / DT), WAIT_S)
    last = graph.states[-1]
    assert abs(last.velocity[0]) < 1e-3
    assert abs(last.position[0] - q1_at_cancel) < 1e-3
    assert abs(q1_at_cancel - TARGET[0]) > 1e-3, 'cancelled too early to tell the targets apart'


@pytest.mark.serial   # a sub-second wall window (see pytestmark)
@pytest.mark.parametrize('graph', [{'controller_extra': {
    'node.start_on_launch': True, 'node.q1_target': TARGET[0], 'node.q2_target': TARGET[1],
    'node.joint_state_timeout_s': 0.3, 'node.lockstep_timeout_s': 0.3}}], indirect=True)
def test_start_by_parameters_and_lost_joint_states_go_safe(graph, spin_until):
    from pr_robot_msgs.msg import ControllerStatus as S
    from std_srvs.srv import SetBool

    assert spin_until(graph.executor, lambda: S.STAGE_2 in graph.stages(), WAIT_S), \
        'start_on_launch did not start a move'
    pause = graph.probe.create_client(SetBool, '/pr_sim/pause')
    assert pause.wait_for_service(timeout_sec=WAIT_S)
    future = pause.call_async(SetBool.Request(data=True))  # the sim goes silent
    assert spin_until(graph.executor, lambda: future.done()
                      and graph.stages()[-1] == S.STAGE_SAFE, WAIT_S)
    safe = [m for m in graph.status if m.stage == S.STAGE_SAFE][0]
    assert 'joint_states lost' in safe.reason and safe.effort == 0.0
    assert graph.commands[-1].data[0] == 0.0


@pytest.mark.parametrize('graph', [{'controller_extra': {'node.joint_state_timeout_s': 60.0,
                                                         'node.lockstep_timeout_s': 60.0}}],
                         indirect=True)
def test_bad_joint_states_are_dropped_and_nan_goes_safe(graph, spin_until):
    from pr_robot_msgs.msg import ControllerStatus as S
    from sensor_msgs.msg import JointState

    feedback = []
    _send_goal(graph, spin_until, feedback)
    assert spin_until(graph.executor, lambda: S.STAGE_2 in graph.stages(), WAIT_S)
    graph.executor.remove_node(graph.sim)  # the probe plays the simulator from here on
    graph.sim.destroy_node()
    pub = graph.probe.create_publisher(JointState, 'joint_states', 10)
    spin_until(graph.executor, lambda: False, 0.5)  # let answers in flight arrive
    n = len(graph.commands)
    wrong = JointState(name=['a', 'b'], position=[0.0, 0.0], velocity=[0.0, 0.0])
    wrong.header.stamp.sec = 1000
    pub.publish(wrong)
    spin_until(graph.executor, lambda: len(graph.commands) > n, 1.0)
    assert len(graph.commands) == n, 'a sample of other joints was answered'
    bad = JointState(name=['prismatic_joint', 'revolute_joint'], position=[math.nan, 0.0],
                     velocity=[0.0, 0.0], effort=[0.0, 0.0])
    bad.header.stamp.sec = 1001
    pub.publish(bad)
    assert spin_until(graph.executor, lambda: graph.stages()[-1] == S.STAGE_SAFE, WAIT_S)
    assert [m for m in graph.status if m.stage == S.STAGE_SAFE][0].reason == \
        'non-finite state measured'
    assert graph.commands[-1].data[0] == 0.0


def test_lockstep_silence_counts_from_the_last_answer(graph, spin_until):
    """In lockstep the simulator steps only on an answer: a re-plan inside the control
    callback (0.25 s here, under a 0.3 s timeout) followed by a slow simulator reply (0.2 s)
    is no loss of joint_states; 0.45 s of silence after the answer is. The watchdog is called
    directly, with the times set, so no wall window decides the verdict."""
    from dataclasses import replace
    import time

    from pr_robot_msgs.msg import ControllerStatus as S

    _send_goal(graph, spin_until, [])
    assert spin_until(graph.executor, lambda: S.STAGE_2 in graph.stages(), WAIT_S)
    node = graph.controller
    assert node.lockstep
    node.params = replace(node.params, lockstep_timeout_s=0.3)
    now = time.monotonic()
    node._last_watchdog = now - 0.05   # the watchdog itself ran: the executor was not blocked
    node._last_rx = now - 0.45         # the sample: 0.25 s of re-plan, then the answer
    node._answered_at = now - 0.2
    node._on_watchdog()
    assert node.core.stage is not Stage.SAFE, node.core.reason
    now = time.monotonic()
    node._last_watchdog = now - 0.05
    node._answered_at = now - 0.45     # answered long ago, nothing since: the sim is gone
    node._last_rx = now - 0.7
    node._on_watchdog()
    assert node.core.stage is Stage.SAFE and 'joint_states lost' in node.core.reason


def test_a_blocked_controller_measures_the_silence_afresh_instead_of_going_safe(graph,
                                                                               spin_until):
    """The watchdog's own tick came later than the silence limit: this node was blocked (not
    the simulator silent; its samples may be queued unread), so no SAFE at that tick, the
    silence counts from then (a warning says so), and it is a loss only after the limit again.
    Watchdog called with set times."""
    import time

    from pr_robot_msgs.msg import ControllerStatus as S

    _send_goal(graph, spin_until, [])
    assert spin_until(graph.executor, lambda: S.STAGE_2 in graph.stages(), WAIT_S)
    node = graph.controller
    limit = node.silence_limit_s
    now = time.monotonic()
    node._last_watchdog = now - 2.0 * limit          # blocked for two limits
    node._last_rx = node._answered_at = now - 2.0 * limit
    node._on_watchdog()
    assert node.core.stage is not Stage.SAFE, node.core.reason
    assert node._last_rx >= now                      # measured afresh from this tick
    node._last_watchdog = time.monotonic() - 0.05
    node._last_rx = node._answered_at = time.monotonic() - 1.5 * limit
    node._on_watchdog()
    assert node.core.stage is Stage.SAFE and 'joint_states lost' in node.core.reason


def test_lockstep_silence_is_judged_by_lockstep_timeout_not_the_realtime_one(graph,
                                                                            spin_until):
    """Lockstep: nothing moves while the simulator waits, so silence after an answer is a
    loss only after node.lockstep_timeout_s (5 s shipped), not the realtime 1 s (a lockstep
    graph on a loaded CI machine went SAFE at 1.1 s). Watchdog called with set times."""
    import time

    from pr_robot_msgs.msg import ControllerStatus as S

    _send_goal(graph, spin_until, [])
    assert spin_until(graph.executor, lambda: S.STAGE_2 in graph.stages(), WAIT_S)
    node = graph.controller
    p = node.params
    assert node.lockstep and p.joint_state_timeout_s == 1.0 and p.lockstep_timeout_s == 5.0
    now = time.monotonic()
    node._last_watchdog = now - 0.05
    node._answered_at = now - 1.5      # over the realtime limit, under the lockstep one
    node._last_rx = node._last_new_rx = now - 1.6
    node._on_watchdog()
    assert node.core.stage is not Stage.SAFE, node.core.reason
    now = time.monotonic()
    node._last_watchdog = now - 0.05
    node._answered_at = now - 5.5
    node._last_rx = node._last_new_rx = now - 5.6
    node._on_watchdog()
    assert node.core.stage is Stage.SAFE
    assert 'joint_states lost' in node.core.reason and 'lockstep_timeout_s' in node.core.reason


def test_a_goal_whose_first_sample_never_comes_ends_fault_not_waiting_for_ever(graph,
                                                                             spin_until):
    """An accepted goal with no joint_states sample at all (the simulator never runs) ends
    FAULT after node.first_sample_timeout_s, zero force, reported; before it waited for ever.
    Watchdog called with set times; the simulator is taken off the executor before any spin,
    so the controller never gets a sample."""
    import time

    from action_msgs.msg import GoalStatus
    from pr_robot_msgs.msg import ControllerStatus as S

    graph.executor.remove_node(graph.sim)
    handle = _send_goal(graph, spin_until, [])
    node = graph.controller
    assert node.params.first_sample_timeout_s == 10.0 and node._x is None   # shipped
    result_future = handle.get_result_async()
    now = time.monotonic()
    node._last_watchdog = now - 0.05
    node._awaiting_since = now - 9.0       # under the limit: still waiting
    node._on_watchdog()
    assert node.core.stage is Stage.IDLE and node._start is not None
    node._last_watchdog = time.monotonic() - 0.05
    node._awaiting_since = now - 10.5
    node._on_watchdog()
    assert node.core.stage is Stage.SAFE and node._start is None
    assert spin_until(graph.executor, result_future.done, WAIT_S)
    wrapped = result_future.result()
    result = wrapped.result
    assert wrapped.status == GoalStatus.STATUS_ABORTED
    assert result.error_code == result.FAULT and not result.success
    assert 'no joint_states' in result.error_string
    assert 'first_sample_timeout_s' in result.error_string
    assert all(math.isnan(v) for v in result.final_state)
    assert spin_until(graph.executor, lambda: S.STAGE_SAFE in graph.stages(), WAIT_S)
    assert spin_until(graph.executor, lambda: graph.commands, WAIT_S)
    assert list(graph.commands[-1].data) == [0.0]


@pytest.mark.parametrize('graph', [{'controller_extra': {'node.first_sample_timeout_s': 0.0}}],
                         indirect=True)
def test_with_no_first_sample_limit_a_goal_waits_for_its_first_sample(graph, spin_until):
    """node.first_sample_timeout_s 0 (shipped until session 11): no FAULT however long the
    wait."""
    import time

    graph.executor.remove_node(graph.sim)
    handle = _send_goal(graph, spin_until, [])
    node = graph.controller
    assert node.params.first_sample_timeout_s == 0.0
    node._last_watchdog = time.monotonic() - 0.05
    node._awaiting_since = time.monotonic() - 1000.0
    node._on_watchdog()
    assert node.core.stage is Stage.IDLE and node._start is not None
    assert node._goal is not None and handle.accepted   # still the running goal


def _joint_state_cdr(stamp_ns, x):
    """A pr_sim-like joint_states sample (CDR bytes) stamped ``stamp_ns`` at state ``x``."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    msg = JointState(name=['prismatic_joint', 'revolute_joint'],
                     position=[float(x[0]), float(x[1])], velocity=[float(x[2]), float(x[3])])
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 10**9)
    return serialize_message(msg)


def test_a_restarted_simulator_starting_at_the_stamp_answered_last_starts_the_next_goal(
        graph, spin_until):
    """A lockstep simulator killed at t = 0 (the controller had answered its t = 0 sample) and
    restarted sends t = 0 again: the next goal must start on it, not drop it as a re-send of
    the sample answered before the kill (it did: the goal waited until the simulator's answer
    timeout, 60 s; 1 in 14 runs of tests/e2e/test_faults.py's restart test). Samples handed
    to the subscription callback, the loss by the watchdog with set times."""
    import time

    from action_msgs.msg import GoalStatus

    graph.executor.remove_node(graph.sim)   # this test is the simulator
    node = graph.controller
    first = _send_goal(graph, spin_until, [])
    node._on_joint_state(_joint_state_cdr(0, X0))
    assert node._start is None and node._last_ns == 0   # the move began at t = 0, answered
    now = time.monotonic()
    node._last_watchdog = now - 0.05
    node._answered_at = node._last_rx = now - 2.0 * node.silence_limit_s   # killed
    node._on_watchdog()
    assert node.core.stage is Stage.SAFE, node.core.stage
    result = first.get_result_async()
    assert spin_until(graph.executor, result.done, WAIT_S)
    assert result.result().status == GoalStatus.STATUS_ABORTED
    _send_goal(graph, spin_until, [])
    assert node._start is not None
    node._on_joint_state(_joint_state_cdr(0, X0))         # the restarted simulator's first
    assert node._start is None, 'the first sample of the restarted simulator was dropped'
    assert node.core.stage is not Stage.SAFE and node._last_ns == 0


@pytest.mark.parametrize('graph', [
    {'controller_extra': {'node.mode': 'realtime', 'node.realtime_trigger': trigger}}
    for trigger in ('timer', 'sample')], indirect=True, ids=['timer', 'sample'])
def test_realtime_trigger_timer_steps_on_ticks_sample_on_each_new_sample(graph, spin_until):
    """node.realtime_trigger: 'timer' (shipped) computes at its rate_hz ticks from the latest
    sample, 'sample' as each new sample arrives. The samples are handed to the subscription
    callback, no spin runs the timer in between."""
    graph.executor.remove_node(graph.sim)   # this test is the simulator
    node = graph.controller
    assert not node.lockstep
    _send_goal(graph, spin_until, [])
    assert node._start is not None
    node._on_joint_state(_joint_state_cdr(0, X0))
    if node.params.realtime_trigger == 'sample':
        assert node._start is None and node.core.stage is not Stage.IDLE   # stepped at once
    else:
        assert node._start is not None                     # waits for the tick
        node._on_tick()
        assert node._start is None and node.core.stage is not Stage.IDLE


def _lossy_planner_cls():
    """A planner that never answers the first send of a request (as if DDS had lost it)."""
    from pr_robot_planner.planner_node import PlannerNode
    from rclpy.task import Future

    class LossyPlanner(PlannerNode):
        attempts: list = []

        async def _on_plan_move(self, request, response):
            self.attempts.append(int(request.attempt))
            if request.attempt == 0:
                await Future(executor=self.executor)   # never done: this copy is "lost"
            return await super()._on_plan_move(request, response)
    return LossyPlanner


@pytest.mark.serial   # a sub-second wall window (see pytestmark)
@pytest.mark.parametrize('graph', [{'planner_cls': _lossy_planner_cls(), 'controller_extra': {
    'node.plan_retry_s': 0.5, 'node.plan_timeout_s': 20.0}}], indirect=True)
def test_a_lost_plan_request_is_sent_again_and_the_move_succeeds(graph, spin_until):
    from action_msgs.msg import GoalStatus

    handle = _send_goal(graph, spin_until, [])
    result_future = handle.get_result_async()
    assert spin_until(graph.executor, result_future.done, WAIT_S)
    wrapped = result_future.result()
    assert wrapped.status == GoalStatus.STATUS_SUCCEEDED, wrapped.result.reason
    assert graph.planner.attempts[:2] == [0, 1], graph.planner.attempts
    # the re-send carried the same question: same stamp and state as the plan tracked
    assert wrapped.result.plan.success and len(graph.plans) == 1


@pytest.mark.timeout(300)
@pytest.mark.parametrize('graph', [{'controller_extra': {'controller.objective': 'min_time'}}],
                         indirect=True)
def test_direct_objective_moves_without_stage_1_and_a_goal_may_choose_the_paper(
        graph, spin_until):
    from action_msgs.msg import GoalStatus
    from pr_robot_msgs.action import MoveTo
    from pr_robot_msgs.msg import ControllerStatus as S
    from pr_robot_msgs.msg import PlanOptions

    assert graph.action.wait_for_server(timeout_sec=WAIT_S)

    def move(options):
        # generous planner budgets: a plan cut short by a loaded machine must not fail this
        options.time_budget_s = 30.0
        goal = MoveTo.Goal(q1_target=TARGET[0], q2_target=TARGET[1], options=options)
        sent = graph.action.send_goal_async(goal)
        assert spin_until(graph.executor, sent.done, WAIT_S) and sent.result().accepted
        result = sent.result().get_result_async()
        assert spin_until(graph.executor, result.done, 3 * WAIT_S)
        return result.result()

    # the node's controller.objective (min_time); the plan polished for this sim's 10 ms tick,
    # under the goal's force bound (the configured one, limits.max_effort_n, is 0 = none)
    n = len(graph.status)
    wrapped = move(PlanOptions(control_period_s=DT, max_effort_n=2.0))
    res = wrapped.result
    assert wrapped.status == GoalStatus.STATUS_SUCCEEDED, res.reason
    stages = [m.stage for m in graph.status[n:]]
    assert S.STAGE_1 not in stages and S.STAGE_AWAIT_PLAN in stages and S.STAGE_2 in stages
    assert res.stage1_end_s == 0.0
    plan = res.plan
    assert plan.objective == PlanOptions.OBJECTIVE_MIN_TIME and plan.family != 'sech2'
    assert list(plan.start_state) == X0 and 0.0 < plan.peak_force_n <= 2.0 + 1e-9
    assert res.stage2_end_s == pytest.approx(plan.duration_s, abs=1e-9)
    assert abs(res.final_error[0]) < 1e-3 and abs(res.final_error[1]) < 1e-3
    # a goal asking for the paper's method gets stage 1 and a sech plan
    graph.status.clear()
    wrapped = move(PlanOptions(objective=PlanOptions.OBJECTIVE_PAPER_K))
    # it reaches DONE; from the min_time move's end state, with this graph's 10 ms tick and
    # 0.5 s hold, it ends ~1 rad off q2 (measured: q2 +1.26 rad, dq2 +0.33 rad/s), which the
    # result must say: GOAL_TOLERANCE_VIOLATED, aborted (issue 13), unless it does arrive
    res = wrapped.result
    assert graph.status[-1].stage == S.STAGE_DONE, res.reason
    within = all(abs(e) <= t for e, t in zip(res.final_error, res.goal_tolerance))
    assert res.success is within and (res.error_code == res.SUCCESSFUL) is within
    assert res.error_code in (res.SUCCESSFUL, res.GOAL_TOLERANCE_VIOLATED), res.error_string
    assert wrapped.status == (GoalStatus.STATUS_SUCCEEDED if within
                              else GoalStatus.STATUS_ABORTED)
    assert S.STAGE_1 in [m.stage for m in graph.status]
    assert wrapped.result.plan.family == 'sech2'


# ------------------------------------------------------------ issue 13: results that mean arrival
def _result(graph, spin_until, handle, wait_s=WAIT_S):
    future = handle.get_result_async()
    assert spin_until(graph.executor, future.done, wait_s)
    return future.result()


def test_a_move_outside_its_goal_tolerance_is_aborted_with_the_miss(graph, spin_until):
    """The same move as the success test, with a goal tolerance it cannot meet."""
    from action_msgs.msg import GoalStatus
    from pr_robot_msgs.action import MoveTo
    from pr_robot_msgs.msg import ControllerStatus as S

    tight = [1e-9, -1.0, 0.0, 1e-9]   # q2: negative, q1_dot: zero = the configured 0.05
    handle = _send_goal(graph, spin_until, [], goal_tolerance=tight)
    wrapped = _result(graph, spin_until, handle)
    res = wrapped.result
    assert graph.stages()[-1] == S.STAGE_DONE   # the stage machine did finish ...
    assert wrapped.status == GoalStatus.STATUS_ABORTED   # ... but the move did not arrive
    assert res.error_code == MoveTo.Result.GOAL_TOLERANCE_VIOLATED and not res.success
    assert list(res.goal_tolerance) == [1e-9, 0.05, 0.05, 1e-9]
    assert 'goal tolerance violated' in res.error_string and 'q1 |' in res.error_string
    assert res.reason == res.error_string
    assert abs(res.final_error[0]) > 1e-9


@pytest.mark.serial   # a sub-second wall window (see pytestmark)
@pytest.mark.parametrize('graph', [{'controller_extra': {'node.lockstep_timeout_s': 0.3}}],
                         indirect=True)
def test_a_fault_ends_the_goal_aborted_with_fault(graph, spin_until):
    from action_msgs.msg import GoalStatus
    from pr_robot_msgs.action import MoveTo
    from pr_robot_msgs.msg import ControllerStatus as S
    from std_srvs.srv import SetBool

    feedback = []
    handle = _send_goal(graph, spin_until, feedback)
    assert spin_until(graph.executor, lambda: S.STAGE_2 in graph.stages(), WAIT_S)
    pause = graph.probe.create_client(SetBool, '/pr_sim/pause')
    assert pause.wait_for_service(timeout_sec=WAIT_S)
    pause.call_async(SetBool.Request(data=True))   # the sim goes silent: SAFE
    wrapped = _result(graph, spin_until, handle)
    assert wrapped.status == GoalStatus.STATUS_ABORTED
    assert wrapped.result.error_code == MoveTo.Result.FAULT and not wrapped.result.success
    assert 'joint_states lost' in wrapped.result.error_string


@pytest.mark.parametrize('graph', [{'controller_extra': {'controller.stage1_timeout_s': 0.5}}],
                         indirect=True)
def test_a_stage_1_that_does_not_end_is_a_stage1_timeout(graph, spin_until):
    from action_msgs.msg import GoalStatus
    from pr_robot_msgs.action import MoveTo

    assert graph.action.wait_for_server(timeout_sec=WAIT_S)
    # 1 m from X0's q1: eq. (19) cannot hold within 0.5 s
    future = graph.action.send_goal_async(MoveTo.Goal(q1_target=1.1, q2_target=TARGET[1]))
    assert spin_until(graph.executor, future.done, WAIT_S) and future.result().accepted
    wrapped = _result(graph, spin_until, future.result())
    assert wrapped.status == GoalStatus.STATUS_ABORTED
    assert wrapped.result.error_code == MoveTo.Result.STAGE1_TIMEOUT
    assert 'stage 1 did not end' in wrapped.result.error_string


def _failing_planner_cls(evaluations):
    """A planner that answers every request with a failure after ``evaluations``."""
    from pr_robot_planner.planner_node import PlannerNode

    class FailingPlanner(PlannerNode):
        async def _on_plan_move(self, request, response):
            response.success = False
            response.reason = f'test planner: no plan ({evaluations} evaluations)'
            response.evaluations = evaluations
            response.q2_goal = math.nan
            return response
    return FailingPlanner


@pytest.mark.parametrize('graph', [{'planner_cls': _failing_planner_cls(17)}], indirect=True)
def test_a_planner_failure_is_plan_failed(graph, spin_until):
    from action_msgs.msg import GoalStatus
    from pr_robot_msgs.action import MoveTo

    wrapped = _result(graph, spin_until, _send_goal(graph, spin_until, []))
    assert wrapped.status == GoalStatus.STATUS_ABORTED
    assert wrapped.result.error_code == MoveTo.Result.PLAN_FAILED
    assert 'test planner: no plan' in wrapped.result.error_string
    assert not wrapped.result.success


def test_a_request_the_planner_refuses_is_an_invalid_goal(graph, spin_until):
    """
    The real planner refuses a pulse range left empty by its configured bound (pulse_min_s 9 s
    above planner.w_max 8 s) before planning. (Options outside the shared limits, e.g. a time
    budget above limits.max_time_budget_s, no longer get this far: the controller rejects
    the goal when it arrives, tests/ros/test_hardening_controller.py.)
    """
    from action_msgs.msg import GoalStatus
    from pr_robot_msgs.action import MoveTo
    from pr_robot_msgs.msg import PlanOptions

    handle = _send_goal(graph, spin_until, [], options=PlanOptions(pulse_min_s=9.0))
    wrapped = _result(graph, spin_until, handle)
    assert wrapped.status == GoalStatus.STATUS_ABORTED
    assert wrapped.result.error_code == MoveTo.Result.INVALID_GOAL, wrapped.result.error_string
    assert 'pulse bounds empty' in wrapped.result.error_string and not wrapped.result.success


def test_a_preempted_goal_ends_canceled(graph, spin_until):
    from action_msgs.msg import GoalStatus
    from pr_robot_msgs.action import MoveTo
    from pr_robot_msgs.msg import ControllerStatus as S

    feedback = []
    first = _send_goal(graph, spin_until, feedback)
    assert spin_until(graph.executor, lambda: any(
        f.feedback.stage == S.STAGE_2 for f in feedback), WAIT_S)
    second = _send_goal(graph, spin_until, [])
    wrapped = _result(graph, spin_until, first)
    assert wrapped.status == GoalStatus.STATUS_CANCELED
    assert wrapped.result.error_code == MoveTo.Result.CANCELED and not wrapped.result.success
    assert wrapped.result.error_string == 'preempted by a new goal'
    # the new goal runs and arrives (the configured coarse tolerance)
    later = _result(graph, spin_until, second)
    assert later.status == GoalStatus.STATUS_SUCCEEDED, later.result.error_string
    assert later.result.error_code == MoveTo.Result.SUCCESSFUL


def test_a_goal_with_a_nan_tolerance_is_rejected(graph, spin_until):
    from pr_robot_msgs.action import MoveTo

    assert graph.action.wait_for_server(timeout_sec=WAIT_S)
    goal = MoveTo.Goal(q1_target=TARGET[0], q2_target=TARGET[1],
                       goal_tolerance=[math.nan, 0.0, 0.0, 0.0])
    future = graph.action.send_goal_async(goal)
    assert spin_until(graph.executor, future.done, WAIT_S)
    assert not future.result().accepted


def test_error_codes_are_the_message_constants():
    from pr_robot_control.outcome import ErrorCode
    from pr_robot_msgs.action import MoveTo

    for code in ErrorCode:
        assert getattr(MoveTo.Result, code.name) == code.value
