"""Crashed and restarted peers: the console-script nodes as processes, one killed with SIGKILL.

Each test starts ``pr_planner``, ``pr_sim`` and ``pr_controller`` (lockstep, dt = 10 ms, a short
hold, so a whole move takes seconds) on this run's isolated domain; the test process is the
``move_to`` action client. Checked:

* the planner killed -9 in the middle of a plan: the goal fails with the reason within the
  controller's ``node.plan_timeout_s``, q1 is held; a restarted planner serves the first goal
  sent after it (a request lost to the restart is re-sent), which succeeds;
* the simulator killed -9 during stage 2: the controller goes SAFE (zero force, reason on
  status and in the goal's result) within ``node.lockstep_timeout_s`` plus its watchdog
  period; a restarted simulator and a new goal give a successful move.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
import re
import signal
import sys
import time

import pytest

# serial: processes killed and restarted under wall-clock bounds; beside another xdist worker the
# restart test's second goal once got no result in 60 s (fresh-clone CI, session 6; alone: 12-17 s)
pytestmark = [pytest.mark.e2e, pytest.mark.ros, pytest.mark.serial, pytest.mark.timeout(180)]

WAIT_S = 60.0
DT = 0.01
PLAN_TIMEOUT_S = 4.0
JS_TIMEOUT_S = 0.5
WATCHDOG_S = min(0.1, JS_TIMEOUT_S / 4.0)   # controller_node: the watchdog timer's period
MOVE_X0 = [0.1, 0.6, 0.0, 0.0]   # q1 at its target: stage 1 ends at once
TARGET = (0.1, 1.0)
# q2 = 1 mrad at rest: the coupling (sin q2) is too weak, DE searches until its budget ends
SLOW_X0 = [0.1, 1e-3, 0.0, 0.0]


def _exe(name):
    return str(Path(sys.executable).parent / name)


def _params(tmp_path, x0, sim=None, controller=None):
    from pr_robot_bringup.graph import write_params

    path = tmp_path / 'params.yaml'
    ctl = {'controller.hold_s': 0.5, 'node.plan_seed': 3, 'node.plan_timeout_s': PLAN_TIMEOUT_S,
           'node.joint_state_timeout_s': JS_TIMEOUT_S, 'node.lockstep_timeout_s': JS_TIMEOUT_S,
           # issue 13: these coarse 10 ms graphs end ~1e-2 rad off q2 after the short hold;
           # the tests are about faults, so their moves are judged with this tolerance
           'tolerance.q1_m': 0.05, 'tolerance.q2_rad': 0.05, 'tolerance.dq1_mps': 0.05,
           'tolerance.dq2_radps': 0.05,
           # the open-loop stage 2: the lockstep corrected mode's synchronous re-plans (every
           # 0.25 s of a 35 s bounded stage 2) would make these fault tests' moves minutes long
           'correction.mode': 'paper'}
    ctl.update(controller or {})
    sim_values = {'sim.dt_s': DT, 'sim.x0': list(x0), 'sim.resend_period_s': 0.05}
    sim_values.update(sim or {})
    write_params(path, None, {'pr_sim': sim_values, 'pr_controller': ctl,
                              'pr_planner': {'node.progress_every': 1}})
    return ['--ros-args', '--params-file', str(path), '-p', 'use_sim_time:=true']


class Client:
    """The test's node: move_to client, sim reset client, command and status recorder."""

    def __init__(self, context):
        from pr_robot_msgs.action import MoveTo
        from pr_robot_msgs.msg import ControllerStatus
        from pr_robot_msgs.srv import ResetState
        import rclpy
        from rclpy.action import ActionClient
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import Float64MultiArray
        from std_srvs.srv import SetBool

        self.node = rclpy.create_node('fault_probe', context=context)
        self.commands, self.status = [], []
        self.node.create_subscription(Float64MultiArray, 'effort_controller/commands',
                                      self.commands.append, 1000)
        self.node.create_subscription(ControllerStatus, 'controller/status',
                                      self.status.append, 1000)
        self.action = ActionClient(self.node, MoveTo, 'move_to')
        self.reset = self.node.create_client(ResetState, '/pr_sim/reset')
        # one pause client for the whole test, made before the simulator runs: the simulator's
        # first reply to a new participant can block its loop for 333 ms (Fast DDS's
        # shared-memory port check, docs/nodes.md "First contact"), which after a resume would
        # read as lost joint_states; here that first contact happens while it is paused
        self.pause = self.node.create_client(SetBool, '/pr_sim/pause')
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)

    def close(self):
        self.executor.shutdown()
        self.action.destroy()   # rclpy's destroy_node leaves an action client's endpoints
        self.node.destroy_node()

    def spin_until(self, predicate, timeout_s):
        from rosutil import spin_until
        return spin_until(self.executor, predicate, timeout_s)

    def send_goal(self, target=TARGET, budget_s=0.0, feedback=None):
        from pr_robot_msgs.action import MoveTo

        assert self.action.wait_for_server(timeout_sec=WAIT_S)
        goal = MoveTo.Goal(q1_target=target[0], q2_target=target[1])
        goal.options.time_budget_s = budget_s
        future = self.action.send_goal_async(
            goal, feedback_callback=(feedback.append if feedback is not None else None))
        assert self.spin_until(future.done, WAIT_S)
        handle = future.result()
        assert handle.accepted
        return handle.get_result_async()

    def pause_sim(self, paused):
        from std_srvs.srv import SetBool

        assert self.pause.wait_for_service(timeout_sec=WAIT_S)
        future = self.pause.call_async(SetBool.Request(data=paused))
        assert self.spin_until(future.done, WAIT_S) and future.result().success

    def reset_sim(self, x):
        from pr_robot_msgs.srv import ResetState

        assert self.reset.wait_for_service(timeout_sec=WAIT_S)
        future = self.reset.call_async(ResetState.Request(state=list(x)))
        assert self.spin_until(future.done, WAIT_S) and future.result().success


@pytest.fixture
def client(ros_context):
    c = Client(ros_context)
    try:
        yield c
    finally:
        c.close()


READY = {'pr_planner': 'plan_move ready', 'pr_controller': 'controller ready',
         'pr_sim': 'from x0'}


def _start(processes, args, *names):
    """Start the named nodes at once, then wait until each says it is ready."""
    procs = [processes.start([_exe(name), *args], name=name) for name in names]
    for name, proc in zip(names, procs):
        assert proc.wait_for_output(READY[name], WAIT_S), processes.describe()
    return procs


def _kill9(proc):
    os.kill(proc.pid, signal.SIGKILL)
    proc.popen.wait(timeout=10.0)
    return time.monotonic()


def test_planner_killed_during_a_plan_fails_the_goal_then_a_restart_serves(
        processes, client, tmp_path):
    from pr_robot_msgs.msg import ControllerStatus as S

    args = _params(tmp_path, SLOW_X0)
    planner, _, _ = _start(processes, args, 'pr_planner', 'pr_sim', 'pr_controller')
    result = client.send_goal(budget_s=30.0)
    # the plan is running (DE logs its generations): kill the planner in the middle of it
    assert planner.wait_for_output('plan 1: generation 3', WAIT_S), planner.output()
    t_kill = _kill9(planner)
    assert client.spin_until(result.done, PLAN_TIMEOUT_S + 10.0), 'goal never ended'
    waited = time.monotonic() - t_kill
    res = result.result().result
    assert not res.success and f'no plan within {PLAN_TIMEOUT_S} s' in res.reason, res.reason
    assert waited <= PLAN_TIMEOUT_S + 2.0, waited
    assert client.spin_until(lambda: any(m.stage == S.STAGE_FAILED and 'no plan' in m.reason
                                         for m in client.status), WAIT_S), \
        ('FAILED not reported', [(m.stage, m.reason) for m in client.status[-3:]])
    assert abs(res.final_state[0] - SLOW_X0[0]) < 1e-3   # q1 held where stage 1 left it
    # a restarted planner serves the very next goal: a request lost while the controller's
    # client still matched the dead server (or not yet the new one) is sent again
    # (node.plan_retry_s, or when plan_move re-appears), well inside plan_timeout_s
    _start(processes, args, 'pr_planner')
    client.reset_sim(MOVE_X0)
    result = client.send_goal()
    assert client.spin_until(result.done, WAIT_S), 'first goal after the restart never ended'
    res = result.result().result
    assert res.success, res.reason
    assert abs(res.final_error[0]) <= 1e-3 and res.plan.success


def test_simulator_killed_goes_safe_then_a_restart_and_new_goal_succeed(
        processes, client, tmp_path):
    from pr_robot_msgs.msg import ControllerStatus as S

    args = _params(tmp_path, MOVE_X0)
    _, sim, _ = _start(processes, args, 'pr_planner', 'pr_sim', 'pr_controller')
    feedback = []
    result = client.send_goal(feedback=feedback)
    assert client.spin_until(lambda: any(f.feedback.stage == S.STAGE_2 for f in feedback),
                             WAIT_S), 'stage 2 never began'
    t_kill = _kill9(sim)
    assert client.spin_until(result.done, WAIT_S), 'goal never ended'
    waited = time.monotonic() - t_kill
    res = result.result().result
    assert not res.success and 'joint_states lost' in res.reason, res.reason
    # detection, as the controller measured it when it went SAFE (the silence since its last
    # sample, i.e. since the kill): the timeout, one watchdog period and slack for a late tick
    silent = float(re.search(r'lost for ([0-9.]+) s', res.reason).group(1))
    assert JS_TIMEOUT_S <= silent <= JS_TIMEOUT_S + WATCHDOG_S + 0.5, res.reason
    # and the result reached this client: kill to result 0.49-0.60 s in 37 of 38 timed runs
    # (2026-12-24), 3.48 s in the other (beside another job; its controller went SAFE after
    # 0.511 s of silence, the result's delivery took the rest) and 1.58 s once before (reason
    # not kept), so this bound is loose
    if waited > JS_TIMEOUT_S + 5.0:
        print(processes.describe())
        pytest.fail(f'the result came {waited:.3f} s after the kill: {res.reason}')
    assert client.spin_until(lambda: client.status and client.status[-1].stage == S.STAGE_SAFE
                             and client.commands and client.commands[-1].data[0] == 0.0, 5.0)
    assert all(math.isfinite(v) for v in res.final_state)
    # the simulator comes back: a new goal works
    # (it begins again at t = 0, which may be the stamp the controller answered last: the
    # goal must start on it; it once waited 60 s, taking it for a re-send)
    _start(processes, args, 'pr_sim')
    result = client.send_goal()
    if not client.spin_until(result.done, WAIT_S):
        print(processes.describe())
        pytest.fail('goal after the restart never ended')
    res = result.result().result
    assert res.success, res.reason
    assert abs(res.final_error[0]) <= 1e-3


#: Worst lateness of one wall-timer tick allowed for (s).
TIMER_LATENESS_S = 0.02


# (serial, as the whole module) a wall-timer bound of 20 ms
def test_realtime_lost_joint_states_safe_within_two_periods_then_a_new_goal_works(
        processes, client, tmp_path):
    import re

    from pr_robot_msgs.msg import ControllerStatus as S

    rate_hz, rtf = 400.0, 4.0   # one control tick per 10 ms sim step at 4x real time
    args = _params(tmp_path, MOVE_X0, sim={'sim.mode': 'realtime', 'sim.real_time_factor': rtf},
                   controller={'node.mode': 'realtime', 'node.rate_hz': rate_hz})
    _start(processes, args, 'pr_planner', 'pr_sim', 'pr_controller')
    feedback = []
    result = client.send_goal(feedback=feedback)
    assert client.spin_until(lambda: any(f.feedback.stage == S.STAGE_2 for f in feedback),
                             WAIT_S), 'stage 2 never began'
    client.pause_sim(True)   # joint_states stop
    assert client.spin_until(result.done, WAIT_S), 'goal never ended'
    res = result.result().result
    assert not res.success and 'joint_states lost' in res.reason, res.reason
    # the controller measured the silence when it went SAFE: timeout + at most 2 periods, plus
    # the lateness of the wall timer's tick itself (max 4-14 ms measured on 2 idle cores,
    # ros_toolchain.md section 3; this test failed once by a few ms on a loaded machine)
    silent = float(re.search(r'lost for ([0-9.]+) s', res.reason).group(1))
    assert JS_TIMEOUT_S <= silent <= JS_TIMEOUT_S + 2.0 / rate_hz + TIMER_LATENESS_S, res.reason
    assert client.spin_until(lambda: client.status and client.status[-1].stage == S.STAGE_SAFE
                             and client.commands and client.commands[-1].data[0] == 0.0, 5.0)
    # a new goal sent while the simulator is still paused begins on the first fresh sample, not
    # on the one from before the pause (that one is older than the timeout: it went SAFE at once)
    result = client.send_goal()
    time.sleep(0.2)   # the goal is accepted and waits; nothing to poll for while paused
    client.pause_sim(False)
    assert client.spin_until(result.done, WAIT_S), 'goal after the return never ended'
    res = result.result().result
    # the new goal works: it runs to its end and says truthfully whether it arrived (this 400 Hz
    # realtime paper-mode move at 4x real time may miss the tolerance; that is not a fault)
    from pr_robot_msgs.action import MoveTo
    assert res.error_code in (MoveTo.Result.SUCCESSFUL,
                              MoveTo.Result.GOAL_TOLERANCE_VIOLATED), res.reason
    assert res.success == (res.error_code == MoveTo.Result.SUCCESSFUL), res.reason


def test_planner_refusal_and_stage1_timeout_fail_the_goal_with_the_reason(
        processes, client, tmp_path):
    from pr_robot_msgs.action import MoveTo
    from pr_robot_msgs.msg import ControllerStatus as S
    from pr_robot_msgs.msg import PlanOptions

    args = _params(tmp_path, MOVE_X0, controller={'node.stage1_timeout_s': 2.0})
    _start(processes, args, 'pr_planner', 'pr_sim', 'pr_controller')
    # options outside the shared limits (limits.max_b_m): rejected when the goal arrives,
    # before anything moves (issue 16; it used to fail only after stage 1)
    assert client.action.wait_for_server(timeout_sec=WAIT_S)
    sent = client.action.send_goal_async(MoveTo.Goal(
        q1_target=TARGET[0], q2_target=TARGET[1], options=PlanOptions(b_max_m=1e6)))
    assert client.spin_until(sent.done, WAIT_S) and not sent.result().accepted
    # a plan the planner refuses (pulse_min_s above its configured planner.w_max): the goal
    # fails with the planner's reason, q1 held at q1d
    sent = client.action.send_goal_async(MoveTo.Goal(
        q1_target=TARGET[0], q2_target=TARGET[1], options=PlanOptions(pulse_min_s=9.0)))
    assert client.spin_until(sent.done, WAIT_S) and sent.result().accepted
    result = sent.result().get_result_async()
    assert client.spin_until(result.done, WAIT_S)
    res = result.result().result
    assert not res.success and 'pulse bounds empty' in res.reason, res.reason
    assert not res.plan.success and 'pulse bounds empty' in res.plan.reason
    assert client.spin_until(lambda: any(m.stage == S.STAGE_FAILED
                                         and 'pulse bounds empty' in m.reason
                                         for m in client.status), WAIT_S), \
        ('FAILED not reported', [(m.stage, m.reason) for m in client.status[-3:]])
    assert abs(res.final_state[0] - TARGET[0]) < 1e-3 and abs(res.final_state[2]) < 1e-3
    # a valid goal after it succeeds
    result = client.send_goal()
    assert client.spin_until(result.done, WAIT_S)
    assert result.result().result.success, result.result().result.reason
    # a stage 1 that cannot end in time (1 m to go, ~10 s of sim time; timeout 2 s)
    result = client.send_goal(target=(TARGET[0] - 1.0, TARGET[1]))
    assert client.spin_until(result.done, WAIT_S), 'stage-1 timeout never ended the goal'
    res = result.result().result
    assert not res.success and 'stage 1 did not end within 2 s' in res.reason, res.reason
    assert not res.plan.success and res.stage1_end_s == 0.0
