"""
The simulator node ``pr_sim``: the PR robot's model integrated step by step on a ROS graph.

State x = [q1, q2, q1_dot, q2_dot] (m, rad, m/s, rad/s), input tau1 (N) on the slider. Each
step is :func:`pr_robot_model.dynamics.rk4_step` with the commanded force held over the step
(zero-order hold, the way a sampled controller drives a plant), so the node computes exactly
what ``pr-robot simulate --control-period <dt>`` computes offline.

Interfaces (relative names, so ``-r __ns:=/r1`` namespaces a robot; only ``/clock`` is global)

* publishes ``joint_states`` (sensor_msgs/JointState: ``prismatic_joint``, ``revolute_joint``;
  position, velocity, effort = the force applied over the step that led to the sample; stamped
  in simulated time) and, with ``sim.publish_clock``, ``/clock`` (before each state);
* subscribes ``effort_controller/commands`` (std_msgs/Float64MultiArray, ``data=[tau1]``); a
  wrong length, a non-finite value or a payload that is not a Float64MultiArray at all
  (malformed CDR) is rejected with a throttled warning and counted on ``sim/status``
  (pr_robot_msgs/SimStatus); a force beyond the actuator limit ``robot.max_force_n`` is
  applied saturated and counted there too. A step that would make the state non-finite or
  larger than ``sim.state_bound`` is refused: the robot is stopped (zero velocities, zero
  force until ``~/reset``) and the fault reported (issue 16);
* services ``~/reset`` (pr_robot_msgs/ResetState: set the state) and ``~/pause``
  (std_srvs/SetBool: ``data=true`` pauses, ``false`` resumes).

Modes (``sim.mode``)

* ``realtime`` — a step every ``dt_s / real_time_factor`` wall seconds with the last good
  command; a command older than ``command_timeout_s`` (sim time) is replaced by zero. The
  console script steps on absolute deadlines (``spin.loop: deadline``, :func:`spin`), optionally
  with SCHED_FIFO, a pinned CPU and locked memory; a node spun by someone else (tests) uses a
  steady-clock executor timer.
* ``lockstep`` — the state of step k is published and time stands still until the controller's
  answer (the next command) arrives; then the step is integrated with it and step k+1 is
  published. A run is deterministic and as fast as the two processes can exchange messages.
  An unanswered state is re-sent every ``resend_period_s`` (wall) so a controller that starts
  later still picks it up (the controller answers each stamp once). A state left without a
  valid answer for ``answer_timeout_s`` (wall) while a controller is matched is stepped with
  zero force and reported, so the wait is bounded.

Executor: the EventsExecutor (rclpy.experimental), measured 1.3-4x faster round trips than the
SingleThreadedExecutor here (``bench/graph_bench.py``, ``docs/nodes.md``); all callbacks take
one argument, as it requires.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
import time

import numpy as np
from pr_robot_model.dynamics import actuator_force, rk4_step
from pr_robot_model.params import LOOP_MODES, RobotParams, declare_aliases, flat, from_section
from pr_robot_msgs.msg import SimStatus
from pr_robot_msgs.srv import ResetState
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.time import Time
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

from pr_robot_runtime import ros_io

MODES = LOOP_MODES   # ('lockstep', 'realtime'), defined once in pr_robot_model.params
#: Keys given per run, deliberately not in config/pr_robot.yaml (a node section of a params
#: file beats a plain ``-p``; docs/nodes.md).
PER_RUN_KEYS = ('x0', 'start_paused')


#: Per-element range of ``sim.x0`` (issue 16): (name, unit, lo, hi). q1 within the widest
#: slider range (the range of limits.q1_min/q1_max), the rest as finite as that.
X0_RANGES = (('q1', 'm', -1e3, 1e3), ('q2', 'rad', -1e3, 1e3), ('q1_dot', 'm/s', -1e3, 1e3),
             ('q2_dot', 'rad/s', -1e3, 1e3))

#: History depth of the joint_states writer (samples kept for reliable re-sends).
JOINT_STATES_DEPTH = ros_io.TRACED_TOPIC_DEPTH


@dataclass(frozen=True)
class SimNodeParams:
    """Settings of the simulator node; YAML keys ``sim.<field>`` in the ``pr_sim`` section
    (the executor and real-time ones are the shared ``spin.*`` of
    :class:`pr_robot_runtime.ros_io.SpinSettings`; their old ``sim.*`` keys still read)."""

    mode: str = field(default='lockstep', metadata={
        'doc': "'lockstep': a step per controller answer; 'realtime': a wall timer steps",
        'choices': MODES})
    dt_s: float = field(default=0.001, metadata={
        'doc': 's, integration step (RK4, force held over the step)', 'range': (1e-6, 1.0)})
    real_time_factor: float = field(default=1.0, metadata={
        'doc': 'realtime mode: simulated seconds per wall second', 'range': (1e-3, 1e3)})
    publish_clock: bool = field(default=True, metadata={
        'doc': 'publish /clock (the nodes run with use_sim_time on it)'})
    clock_period_s: float = field(default=0.01, metadata={
        'doc': 's (sim), publish /clock every this long (rounded to whole steps; the '
               'state stamps carry the exact time). Each /clock wakes every use_sim_time '
               'node: every 10 steps made lockstep ~30 % faster than every step (measured)',
        'range': (1e-6, 10.0)})
    command_timeout_s: float = field(default=0.1, metadata={
        'doc': 's (sim time), realtime mode: the last good command is applied this long, '
               'then zero', 'range': (0.0, 1e6)})
    x0: tuple = field(default=(0.0, 0.0, 0.0, 0.0), metadata={
        'doc': 'initial state [q1, q2, q1_dot, q2_dot] in m, rad, m/s, rad/s; each element '
               'within +-1e3 (q1: the widest slider range limits.q1_min/q1_max may give)',
        'element_ranges': X0_RANGES})
    frame_id: str = field(default='base_link', metadata={'doc': 'header.frame_id of joint_states'})
    start_paused: bool = field(default=False, metadata={'doc': 'start paused (~/pause to run)'})
    resend_period_s: float = field(default=0.2, metadata={
        'doc': 's (wall), lockstep: re-send an unanswered state this often',
        'range': (1e-3, 60.0)})
    status_period_s: float = field(default=0.5, metadata={
        'doc': 's (wall), period of sim/status (also sent on every change)',
        'range': (1e-3, 60.0)})
    answer_timeout_s: float = field(default=60.0, metadata={
        'doc': 's (wall), lockstep: a state left without a valid answer this long while a '
               'command publisher is matched is stepped with zero force (reported); longer '
               "than the controller's longest withheld answer (node.plan_timeout_s); "
               '0 = wait for ever', 'range': (0.0, 3600.0)})
    state_bound: float = field(default=1e6, metadata={
        'doc': 'm, rad, m/s, rad/s: a step whose result is non-finite or has a component '
               'beyond this is refused: the sim stops the robot (velocities zero, zero force) '
               'and reports the fault until ~/reset; x0 and resets must be within it',
        'range': (1.0, 1e12)})


#: The parameter schemas pr_sim declares, (prefix, dataclass) in order: what the node reads and
#: what ``pr-robot launch`` checks a parameters file against before it starts anything.
PARAMETER_SCHEMAS = (('robot', RobotParams), ('sim', SimNodeParams), ('spin', ros_io.SpinSettings))


@dataclass(frozen=True)
class SimRunParams(SimNodeParams, ros_io.SpinSettings):
    """What ``pr_sim`` runs with: its ``sim.*`` keys and the shared ``spin.*`` ones
    (``node.params``; :func:`pr_robot_runtime.ros_io.run_node` and ``spin_node`` read it)."""


class SimNode(Node):
    """The simulator node ``pr_sim`` (see the module docstring for its interfaces and modes)."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__('pr_sim', **node_kwargs)
        self.robot, own, spin = (ros_io.declare_schema(self, cls, prefix)
                                 for prefix, cls in PARAMETER_SCHEMAS)
        spin = from_section(ros_io.SpinSettings, declare_aliases(self, flat(spin, 'spin')),
                            'spin')   # old keys sim.executor, sim.rt_priority, ... still read
        self.params = p = SimRunParams(**asdict(own), **asdict(spin))
        x0 = np.asarray(p.x0, dtype=float)
        why = self._bad_state(x0)
        if why:
            raise ValueError(f'sim.x0 {why}')
        self.lockstep = p.mode == 'lockstep'
        self._x = x0
        self._k = 0                 # step index: simulated time t = k dt
        self._steps = 0             # steps since start or the last reset (SimStatus.steps)
        self._tau_applied = 0.0     # N, force over the step that led to the current state
        self._answer = None         # lockstep: the command answering the current state
        self._last_cmd = None       # realtime: last good command (N) and its step index
        self._last_cmd_k = 0
        self._rejected = 0
        self._reject_reason = ''
        self.malformed = 0          # payloads that are not a Float64MultiArray (dropped)
        self.saturated = 0          # commands beyond robot.max_force_n (applied saturated)
        self._fault = ''            # why the plant was stopped ('' = none; ~/reset clears)
        self._wait_since = time.monotonic()   # lockstep: wall time the current state went out
        self._cmd_sub = None
        self._paused = p.start_paused
        self._resent_k = 0
        self._clock_every = max(1, round(p.clock_period_s / p.dt_s))
        self._js_cdr = ros_io.JointStateCdr(p.frame_id)

        qos = QoSProfile(depth=10)
        # joint_states keeps 10 s of 1 kHz samples for reliable re-sends: a reader that falls
        # behind (the launcher's trace, the recorder on a loaded 2-core machine; with 1000 the
        # launcher's trace lost samples once in CI) still gets every sample
        self._clock_pub = (self.create_publisher(ClockMsg, '/clock', qos)
                           if p.publish_clock else None)
        self._js_pub = self.create_publisher(JointState, 'joint_states',
                                              QoSProfile(depth=JOINT_STATES_DEPTH))
        self._status_pub = self.create_publisher(
            SimStatus, 'sim/status', QoSProfile(depth=ros_io.TRACED_TOPIC_DEPTH))
        ros_io.announce_subscribers(self, (self._js_pub, self._status_pub))
        self._own_clock = None
        if self._clock_pub is not None and self._time_source.ros_time_is_active:
            # use_sim_time and the sim drives the clock: its node clock follows what it
            # publishes directly instead of through a subscription to its own /clock (one DDS
            # reader and one Python callback less per /clock). Node._time_source: rclpy 7.1.6
            # gives no public handle on a node's TimeSource; detach_node() is its public API.
            self._time_source.detach_node()
            self._own_clock = self.get_clock()
        self._cmd_sub = self.create_subscription(
            Float64MultiArray, 'effort_controller/commands', self._on_command, qos, raw=True)
        self.create_service(ResetState, '~/reset', self._on_reset)
        self.create_service(SetBool, '~/pause', self._on_pause)
        wall = Clock(clock_type=ClockType.STEADY_TIME)  # never the sim clock we drive
        self._tick_timer = None
        if self.lockstep:
            self.create_timer(p.resend_period_s, self._on_resend, clock=wall)
        else:
            # replaced by the deadline loop when the console script spins (spin_realtime)
            self._tick_timer = self.create_timer(self.tick_period_s, self._on_tick, clock=wall)
        self.create_timer(p.status_period_s, self._publish_status, clock=wall)
        self.get_logger().info(
            f'{p.mode} at dt={p.dt_s} s from x0={list(map(float, x0))}'
            + (' (paused)' if self._paused else ''))

    # ----------------------------------------------------------------------------- helpers
    @property
    def tick_period_s(self) -> float:
        """Wall seconds between two steps in realtime mode."""
        return self.params.dt_s / self.params.real_time_factor

    @property
    def now_ns(self) -> int:
        """Simulated time of the current state, ns."""
        return round(self._k * self.params.dt_s * 1e9)

    @property
    def state(self) -> np.ndarray:
        """The current state [q1, q2, q1_dot, q2_dot] (a copy)."""
        return self._x.copy()

    def _publish_state(self) -> None:
        now = self.now_ns
        try:
            # serialized directly (ros_io.JointStateCdr: ~5 us instead of ~75 us per sample)
            if self._clock_pub is not None and self._k % self._clock_every == 0:
                self._clock_pub.publish(ros_io.clock_cdr(now))
                if self._own_clock is not None:
                    self._own_clock.set_ros_time_override(Time(nanoseconds=now))
            self._js_pub.publish(self._js_cdr(self._x, self._tau_applied, now))
        except Exception:
            if self.context.ok():
                raise
            # shutting down (SIGINT): a command that arrived meanwhile has nowhere to go

    def _bad_state(self, x: np.ndarray) -> str:
        """'' for a state the model may start from, else why not (shape, finite, bound)."""
        bound = self.params.state_bound
        if x.shape != (4,) or not np.all(np.isfinite(x)):
            return f'must be 4 finite numbers, got {x.tolist()}'
        if np.max(np.abs(x)) > bound:
            return f'has a component beyond sim.state_bound = {bound:g}: {x.tolist()}'
        return ''

    def _reject(self, why: str) -> None:
        self._rejected += 1
        self._reject_reason = why
        self.get_logger().warning(f'rejected effort command: {why}', throttle_duration_sec=1.0)
        self._publish_status()

    def _step(self, tau1: float) -> None:
        """
        One RK4 step with tau1 held, the actuator limit applied (``robot.max_force_n``).

        A step that would leave the model's domain (non-finite, an overflow, a component
        beyond ``sim.state_bound``) is refused: the robot is stopped where it was (velocities
        zero) and driven with zero force until ``~/reset``, the fault reported on sim/status.
        Time advances either way, so a lockstep controller always gets its next sample.
        """
        applied = actuator_force(tau1, self.robot)
        if self._fault:
            tau1 = 0.0
        elif applied != tau1:
            self.saturated += 1
            self._reject(f'effort {tau1:.6g} N beyond the actuator limit robot.max_force_n = '
                         f'{self.robot.max_force_n:g} N: applied as {applied:g} N')
            tau1 = applied
        t = self._k * self.params.dt_s
        try:
            x = rk4_step(self._x, t, self.params.dt_s, tau1, self.robot)
            why = self._bad_state(x)
        except (OverflowError, ValueError, ZeroDivisionError) as exc:
            why = f'{type(exc).__name__}: {exc}'
        if why:
            self._fault = (f'step at t={t:.6g} s refused (state {why}); robot stopped, zero '
                           'force until ~/reset')
            self.get_logger().error(self._fault)
            self._reject_reason = self._fault
            x = np.array([self._x[0], self._x[1], 0.0, 0.0])
            tau1 = 0.0
        self._x = x
        self._k += 1
        self._steps += 1
        self._tau_applied = tau1
        self._wait_since = time.monotonic()
        self._publish_state()
        if why:
            self._publish_status()

    def _publish_status(self) -> None:
        age = 0.0
        if self._last_cmd is not None:
            age = (self._k - self._last_cmd_k) * self.params.dt_s
        msg = SimStatus(steps=self._steps, rejected_commands=self._rejected,
                        last_reject_reason=self._reject_reason, paused=self._paused,
                        lockstep=self.lockstep, command_age_s=age)
        msg.header.stamp = ros_io.time_msg(self.now_ns)
        self._status_pub.publish(msg)

    # ----------------------------------------------------------------------------- callbacks
    def _on_command(self, raw: bytes) -> None:
        # raw subscription: the lockstep hot path reads the one number from the CDR bytes
        parsed = ros_io.effort_from_cdr(raw)
        if parsed is None:
            msg = ros_io.deserialize_or_none(raw, Float64MultiArray)
            if msg is None:   # not a Float64MultiArray: dropped, counted, nothing stepped
                self.malformed += 1
                self._reject(f'malformed CDR payload ({len(raw)} bytes) dropped')
                return
            parsed = ros_io.effort_from_command(msg)
        tau1, why = parsed
        if tau1 is None:
            self._reject(why)
            return
        self._last_cmd, self._last_cmd_k = tau1, self._k
        if self.lockstep:
            self._answer = tau1
            if not self._paused:
                self._answer = None
                self._step(tau1)

    def _on_tick(self) -> None:
        """Realtime mode: one step with the last good command (zero once it is too old)."""
        if self._paused:
            return
        tau1 = 0.0
        if self._last_cmd is not None:
            age = (self._k - self._last_cmd_k) * self.params.dt_s
            if age <= self.params.command_timeout_s + 1e-12:
                tau1 = self._last_cmd
        self._step(tau1)

    def _on_resend(self) -> None:
        """
        Lockstep: re-publish a state nobody has answered since the last check; after
        ``sim.answer_timeout_s`` (wall) without a valid answer while a controller is matched,
        step with zero force (reported), so no wait lasts for ever.
        """
        if self._paused:
            self._wait_since = time.monotonic()
        elif self._k == self._resent_k:
            timeout = self.params.answer_timeout_s
            waited = time.monotonic() - self._wait_since
            if timeout > 0.0 and waited > timeout and self._cmd_sub is not None \
                    and self._cmd_sub.get_publisher_count() > 0:
                self._reject_reason = (f'no valid answer to the state at t='
                                       f'{self.now_ns * 1e-9:.6g}'
                                       f' s within sim.answer_timeout_s = {timeout:g} s (wall): '
                                       'stepped with zero force')
                self.get_logger().warning(self._reject_reason, throttle_duration_sec=1.0)
                self._answer = None
                self._step(0.0)
                self._publish_status()
            else:
                self._publish_state()
        self._resent_k = self._k

    def _on_reset(self, request: ResetState.Request,
                  response: ResetState.Response) -> ResetState.Response:
        x = np.asarray(request.state, dtype=float)
        why = self._bad_state(x)
        if why:
            response.success = False
            response.reason = f'state {why}'
            return response
        self._fault = ''
        self._wait_since = time.monotonic()
        # time never runs backwards (/clock): the new state is the sample one step later
        self._x = x
        self._k += 1
        self._steps = 0
        self._tau_applied = 0.0
        self._answer = None
        self._last_cmd = None
        self.get_logger().info(f'reset to {x.tolist()}')
        self._publish_state()
        self._publish_status()
        response.success = True
        return response

    def _on_pause(self, request: SetBool.Request, response: SetBool.Response):
        self._paused = bool(request.data)
        self._wait_since = time.monotonic()
        if not self._paused and self.lockstep:
            if self._answer is not None:
                tau1, self._answer = self._answer, None
                self._step(tau1)
            else:
                self._publish_state()
        self._publish_status()
        response.success = True
        response.message = 'paused' if self._paused else 'running'
        return response


def spin(node: SimNode, executor) -> None:
    """
    Spin the simulator with its real-time settings (``spin.rt_priority``, ``spin.cpu``,
    ``spin.lock_memory``: :func:`pr_robot_runtime.ros_io.spin_node`). In realtime mode with
    ``spin.loop: deadline`` the wall timer is replaced by a loop on absolute deadlines
    (:func:`pr_robot_runtime.ros_io.spin_periodic`, as ros2_control_node runs its update loop),
    whose period statistics are printed at the end.
    """
    if node.lockstep or node.params.loop == 'timer':
        ros_io.spin_node(node, executor, node.params)
        return
    node.destroy_timer(node._tick_timer)
    ros_io.spin_node(node, executor, node.params, node.tick_period_s, node._on_tick)


def main(args=None) -> None:
    """Console script ``pr_sim``: ``pr_sim --ros-args --params-file config/pr_robot.yaml``."""
    ros_io.run_node('pr_sim', SimNode, spin=spin, args=args)


if __name__ == '__main__':
    main()
