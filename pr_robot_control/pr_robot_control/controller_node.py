"""
The controller node ``pr_controller``: the two-stage method of the paper on a ROS graph.

It wraps :class:`pr_robot_control.stages.TwoStageController` (eq. 13, 19, 21 and the stage
machine) and does only I/O: states in, forces out, the planner asked, the action served.

Interfaces (relative names, so ``-r __ns:=/r1`` namespaces a robot)

* subscribes ``joint_states`` (sensor_msgs/JointState from ``pr_sim``);
* publishes ``effort_controller/commands`` (std_msgs/Float64MultiArray ``data=[tau1]``, N) once
  per control step and ``controller/status`` (pr_robot_msgs/ControllerStatus) on every stage
  change and every ``node.status_period_s`` of sim time;
* calls ``plan_move`` (pr_robot_msgs/PlanMove) with ``call_async`` from the measured state at
  the end of stage 1 (eq. 19); the plan's clock starts at that sample's stamp;
* serves the action ``move_to`` (pr_robot_msgs/MoveTo): feedback at every stage change and every
  ``node.feedback_period_s`` of sim time; cancel → the stage-1 law holds q1 where it is, the
  goal ends cancelled with the final state; a new goal pre-empts the running one;
* with ``node.start_on_launch`` it starts a move to (``node.q1_target``, ``node.q2_target``) at
  its first state sample (scripted runs, no action client needed).

Timing (``node.mode``)

* ``lockstep`` — each new joint_states sample is one control step: the force is computed and
  published at once (the sim waits for it). At the end of stage 1 the answer is withheld until
  the plan arrives, so planning takes zero simulated time, exactly as the offline simulator
  (:mod:`pr_robot_control.offline`) models it. A sample whose stamp was already answered (the
  sim re-sends unanswered states) is ignored. Here the sample's arrival is the tick: the house
  rule "callbacks store, a timer computes" would add a timer period of latency per step.
  An idle graph idles (issue 15, ``node.idle_hold``): with no move under way and nothing left
  to hold (IDLE, SAFE; after DONE or a cancel once the slider has settled) a sample is left
  unanswered, so sim time holds; a goal's acceptance answers it and the move starts there.
* ``realtime`` — callbacks store the latest sample; a tick at ``node.rate_hz`` computes the
  force from it (the time passed to the core is the sample's stamp). The console script
  ticks on absolute deadlines (``spin.loop: deadline``, :func:`spin`; optional SCHED_FIFO,
  CPU pinning, locked memory: ``spin.rt_priority``, ``spin.cpu``, ``spin.lock_memory``); a
  node spun by someone else (tests) uses a steady-clock executor timer. The corrected mode
  (``correction.mode: corrected``) runs its re-plans ahead here: computed in a one-thread
  executor (normal scheduling) from the state at t, applied at the first tick at or after
  t + ``correction.latency_s`` (must be > 0), dropped if not done by then; the counts are
  logged at the end of the move and appended to the result's reason.

Hostile input (issue 16): a goal outside the shared limits (``limits.*``: slider range, option
ranges; the planner's own rules, ``pr_robot_planner.ros_io.check_options``) is rejected when it
arrives, before anything moves; a malformed joint_states payload is counted and dropped; during
a move an implausible measurement (``node.max_*``), a clock jump (``node.max_stamp_step_s``), a
non-finite force (never published) or a lockstep simulator that only re-sends an answered
state (``node.stall_timeout_s``) is a fault: SAFE, zero force, the goal aborted with FAULT; a
plan whose slider reference leaves the range is refused (PLAN_FAILED).

Safety: during a move, no joint_states for ``node.joint_state_timeout_s`` (wall; lockstep:
``node.lockstep_timeout_s``) → SAFE stage, zero force published, reported on status and as the
goal's result (realtime: detected at the next control tick; lockstep: by the watchdog, every
min(0.1, timeout/4) s, counted from the later of the last sample and the controller's last
answer, since a lockstep simulator steps only on an answer and a re-plan inside the control
callback is no silence; nothing moves while it waits, so its limit is longer than the realtime
one, which a loaded machine exceeded); no plan within
``node.plan_timeout_s`` (wall) → FAILED (q1 held); a stage 1
that never meets eq. (19) within ``controller.stage1_timeout_s`` → FAILED with the measured
miss (docs/reliability.md). The force bound ``limits.max_effort_n`` (shared ``/**`` section)
saturates the law and goes into every plan request (``options.max_effort_n``, unless the goal
gives a lower one; a goal asking for more is rejected). The stage-2 gains ``controller.p2`` /
``controller.d2`` are in ``/**`` too, and this node sends the ones it runs with every plan
request (``PlanOptions.p2`` / ``d2``), so its plans are made for them.

Executor: the EventsExecutor (1-argument callbacks only), which also runs the action server.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
import copy
from dataclasses import asdict, dataclass, field, replace
import math
import os
import time
from typing import Optional

import numpy as np
from pr_robot_model.params import (
    FORCE_KEY,
    LOOP_MODES,
    TOLERANCE_PREFIX,
    ForceLimit,
    GoalLimits,
    GoalTolerance,
    RobotParams,
    declare_aliases,
    flat,
    from_section,
)
from pr_robot_msgs.action import MoveTo
from pr_robot_msgs.msg import ControllerStatus, PlanOptions
from pr_robot_msgs.srv import PlanMove
from pr_robot_planner.ros_io import (
    DIRECT_OBJECTIVES,
    OBJECTIVE_CODES,
    OBJECTIVE_NAMES,
    check_options,
    check_target,
)
from pr_robot_planner.sech_trajectory import SechTrajectory
from pr_robot_planner.spline_trajectory import SplineTrajectory
from pr_robot_runtime.ros_io import (
    TRACED_TOPIC_DEPTH,
    SpinSettings,
    announce_subscribers,
    declare_schema,
    deserialize_or_none,
    effort_command_cdr,
    effort_command_msg,
    joint_state_from_cdr,
    run_node,
    spin_node,
    stamp_ns,
    state_from_joint_state,
)
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.clock import Clock, ClockType

# GoalEvent for the one private call in _on_accepted (rclpy 7.1.6 exports it nowhere else)
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from pr_robot_control import ros_io
from pr_robot_control.correction import CorrectionParams, Corrector, corrected_gains
from pr_robot_control.fallback import FALLBACK_OBJECTIVES, wants_fallback
from pr_robot_control.laws import ControlGains, is_finite_state
from pr_robot_control.outcome import ErrorCode, Outcome, preempted
from pr_robot_control.stages import ACTIVE_STAGES, Stage, TwoStageController, plan_refused

MODES = LOOP_MODES   # ('lockstep', 'realtime'), defined once in pr_robot_model.params
#: Stages after which a goal is finished.
TERMINAL_STAGES = frozenset({Stage.DONE, Stage.FAILED, Stage.SAFE})
#: The verdict of a goal that ended by a cancel or a pre-emption, whatever the core's stage
#: (a goal cancelled before its first sample finds the previous move's DONE there).
_OUTCOMES = {'cancelled': Outcome(ErrorCode.CANCELED, 'cancelled'), 'preempted': preempted()}


@dataclass(frozen=True)
class ControllerNodeParams:
    """Node-only settings of ``pr_controller``; YAML keys ``node.<field>`` (the executor and
    real-time ones are the shared ``spin.*`` of :class:`pr_robot_runtime.ros_io.SpinSettings`,
    the stage-1 timeout is ``controller.stage1_timeout_s``; their old ``node.*`` keys still
    read)."""

    mode: str = field(default='lockstep', metadata={
        'doc': "'lockstep': one step per joint_states sample; 'realtime': a timer at rate_hz",
        'choices': MODES})
    rate_hz: float = field(default=1000.0, metadata={
        'doc': 'Hz, realtime mode: control rate (steady-clock timer)', 'range': (1.0, 1e5)})
    realtime_trigger: str = field(default='timer', metadata={
        'doc': "realtime mode: 'timer' = a control step at each rate_hz tick from the latest "
               "sample (as published); 'sample' = a control step as each new sample arrives "
               '(the force then reaches a simulator stepping at the same rate before its next '
               'step, as in lockstep; the timer only watches for lost samples)',
        'choices': ('timer', 'sample')})
    joint_state_timeout_s: float = field(default=1.0, metadata={
        'doc': 's (wall), realtime, during a move: no joint_states this long -> SAFE, zero '
               'force', 'range': (1e-3, 3600.0)})
    lockstep_timeout_s: float = field(default=5.0, metadata={
        'doc': 's (wall), lockstep, during a move: no joint_states this long after the last '
               'answer -> SAFE, zero force (the simulator steps only on an answer, so nothing '
               'moves meanwhile; on a loaded machine a lockstep graph went over 1 s)',
        'range': (1e-3, 3600.0)})
    first_sample_timeout_s: float = field(default=10.0, metadata={
        'doc': 's (wall), an accepted goal with no joint_states sample this long after its '
               'acceptance (simulator not running, paused, or its samples not reaching this '
               'node) ends FAULT, nothing moved; 0 = wait for ever',
        'range': (0.0, 3600.0)})
    plan_timeout_s: float = field(default=30.0, metadata={
        'doc': 's (wall), no plan this long after stage 1 -> FAILED', 'range': (1e-3, 3600.0)})
    plan_retry_s: float = field(default=1.0, metadata={
        'doc': 's (wall), no answer this long -> the same request is sent again (attempt + 1; '
               'the planner answers a re-send from the same run); also re-sent at once when '
               'plan_move re-appears; 0 = never re-send', 'range': (0.0, 3600.0)})
    status_period_s: float = field(default=0.05, metadata={
        'doc': 's (sim time), controller/status period (also sent on every stage change)',
        'range': (1e-4, 3600.0)})
    feedback_period_s: float = field(default=0.1, metadata={
        'doc': 's (sim time), move_to feedback period (also sent on every stage change)',
        'range': (1e-4, 3600.0)})
    start_on_launch: bool = field(default=False, metadata={
        'doc': 'start a move to (q1_target, q2_target) at the first state sample'})
    q1_target: float = field(default=0.0, metadata={
        'doc': 'm, start_on_launch: slider target', 'range': (-1e3, 1e3)})
    q2_target: float = field(default=0.0, metadata={
        'doc': 'rad, start_on_launch: link target (any 2 pi equivalent)', 'range': (-1e3, 1e3)})
    plan_seed: int = field(default=-1, metadata={
        'doc': "DE seed sent with each plan request; -1 = the planner's configured seed",
        'range': (-1, 2 ** 62)})
    plan_time_budget_s: float = field(default=0.0, metadata={
        'doc': "s, planner wall budget sent with each request; 0 = the planner's",
        'range': (0.0, 3600.0)})
    max_q1_excursion_m: float = field(default=1.0, metadata={
        'doc': 'm, during a move a measured q1 more than this outside the slider range '
               '(limits.q1_min/q1_max) is a fault: SAFE, zero force (issue 16)',
        'range': (0.0, 1e6)})
    max_speed_mps: float = field(default=100.0, metadata={
        'doc': 'm/s, during a move a measured |q1_dot| above this is a fault (SAFE)',
        'range': (1e-3, 1e9)})
    max_rate_radps: float = field(default=1000.0, metadata={
        'doc': 'rad/s, during a move a measured |q2_dot| above this is a fault (SAFE)',
        'range': (1e-3, 1e9)})
    max_abs_q2_rad: float = field(default=1e4, metadata={
        'doc': 'rad, during a move a measured |q2| above this is a fault (SAFE)',
        'range': (1.0, 1e12)})
    stall_timeout_s: float = field(default=10.0, metadata={
        'doc': 's (wall), lockstep, during a move: the simulator only re-sends the state '
               'already answered (no new sample) this long -> SAFE, zero force (the answer '
               'was refused or lost; issue 16: this hung the graph)', 'range': (1e-3, 3600.0)})
    max_stamp_step_s: float = field(default=5.0, metadata={
        'doc': 's (sim), during a move a joint_states stamp more than this after the previous '
               'one, or before it, is a fault (SAFE): the clock jumped', 'range': (1e-6, 1e6)})
    idle_hold: bool = field(default=True, metadata={
        'doc': 'lockstep: with no move under way and nothing left to do (IDLE or SAFE: zero '
               'force; DONE or FAILED: the slider settled, see idle_velocity_mps and '
               'idle_effort_n) the samples are not answered, so the simulator holds time '
               'until a goal arrives (an idle graph idles); false: every sample is answered'})
    idle_velocity_mps: float = field(default=1e-6, metadata={
        'doc': 'm/s, idle_hold: the slider counts as settled at |q1_dot| <= this ...',
        'range': (0.0, 1.0)})
    idle_effort_n: float = field(default=1e-6, metadata={
        'doc': 'N, ... and |tau1| <= this (the hold law has nothing left to correct)',
        'range': (0.0, 1e3)})


@dataclass(frozen=True)
class ControllerRunParams(ControllerNodeParams, SpinSettings):
    """What ``pr_controller`` runs with: its ``node.*`` keys and the shared ``spin.*`` ones
    (``node.params``; :func:`pr_robot_runtime.ros_io.run_node` and ``spin_node`` read it)."""


#: Keys given per run (command line or launcher), deliberately not in config/pr_robot.yaml:
#: a node section of a params file beats a plain ``-p`` (docs/nodes.md).
PER_RUN_KEYS = ('start_on_launch', 'q1_target', 'q2_target', 'plan_seed', 'plan_time_budget_s')


#: The parameter schemas pr_controller declares, (prefix, dataclass) in order: what the node
#: reads and what ``pr-robot launch`` checks a parameters file against before it starts.
PARAMETER_SCHEMAS = (('robot', RobotParams), ('controller', ControlGains),
                     ('node', ControllerNodeParams), ('spin', SpinSettings),
                     ('limits', GoalLimits), (TOLERANCE_PREFIX, GoalTolerance),
                     ('correction', CorrectionParams))


class ControllerNode(Node):
    """The controller node ``pr_controller`` (see the module docstring)."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__('pr_controller', **node_kwargs)
        decl = {prefix: declare_schema(self, cls, prefix) for prefix, cls in PARAMETER_SCHEMAS}
        self.robot, gains, own, spin = (decl[k] for k in ('robot', 'controller', 'node', 'spin'))
        # the force bound and what a goal may ask (slider range, option ranges; issue 16)
        limit = self.limits = decl['limits']
        # what counts as arrival (issue 13): a goal's goal_tolerance entries > 0 override it
        self.tolerance = decl[TOLERANCE_PREFIX]
        # Stage-2 correction (issue 7): the same Corrector as `pr-robot simulate --mode corrected`.
        correction = decl['correction']
        # one definition per value (issue 12): the force bound limits.max_effort_n saturates the
        # law and bounds the re-plans and the plans; old keys (controller.max_effort,
        # correction.max_effort, node.stage1_timeout_s, node.<spin setting>) still read
        one = declare_aliases(self, {
            **flat(spin, 'spin'), FORCE_KEY: limit.max_effort_n,
            'controller.max_effort': gains.max_effort,
            'correction.max_effort': correction.max_effort,
            'controller.stage1_timeout_s': gains.stage1_timeout_s})
        bound = from_section(ForceLimit, one, 'limits').max_effort_n
        self.gains = from_section(ControlGains, {
            **flat(gains, 'controller'), 'controller.max_effort': bound,
            'controller.stage1_timeout_s': one['controller.stage1_timeout_s']}, 'controller')
        self.objective = self.gains.objective
        self.correction = replace(correction, max_effort=bound)
        spin = from_section(SpinSettings, one, 'spin')
        self.params = p = ControllerRunParams(**asdict(own), **asdict(spin))
        self.limits = replace(self.limits, max_effort_n=bound)
        if not self.limits.q1_min < self.limits.q1_max:
            raise ValueError(f'limits.q1_min = {self.limits.q1_min} must be below limits.q1_max'
                             f' = {self.limits.q1_max}')
        self._replan_pool: Optional[ThreadPoolExecutor] = None
        if self.correction.mode == 'corrected' and p.mode != 'lockstep':
            # a re-plan takes 25-200 ms of CPU (bench/replan_bench.py), not a 1 ms tick: it runs
            # ahead (correction.latency_s) in a worker thread and is applied at t + latency_s
            if self.correction.latency_s <= 0.0:
                self.correction = replace(self.correction,
                                          latency_s=self.correction.realtime_latency_s)
                self.get_logger().info(
                    'corrected mode in realtime: re-plans run ahead by '
                    f'correction.realtime_latency_s = {self.correction.latency_s:g} s '
                    '(correction.latency_s is 0)')
            self._replan_pool = ThreadPoolExecutor(1, thread_name_prefix='pr_replan',
                                                   initializer=_normal_scheduling)
        self.gains = corrected_gains(self.gains, self.correction)
        # lockstep: no executor, the synchronous path (the sim waits for each re-plan)
        self._corrector = Corrector(self.robot, self.gains, self.correction,
                                    executor=self._replan_pool)
        self._corrector_t = -math.inf   # realtime: time of the last sample given to it
        self._late0 = 0                 # Corrector.late at the start of the move
        self.core = TwoStageController(self.robot, self.gains)   # controller.stage1_timeout_s
        self.lockstep = p.mode == 'lockstep'
        if not self.lockstep:
            _warm_up_direct_reference()
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)

        self._x: Optional[np.ndarray] = None   # latest sample and its time (s, its stamp)
        self._t = math.nan
        self._last_ns: Optional[int] = None    # stamp of the last sample answered
        self._last_rx = time.monotonic()       # wall time of the last sample received
        self._last_watchdog = self._last_rx     # wall time of the last watchdog tick
        self._last_new_rx = self._last_rx      # ... of the last sample with a new stamp
        #: wall time of the last answer published: in lockstep the simulator sends its next
        #: sample only after it, so silence and stalls count from it (a re-plan computed
        #: inside the control callback is no silence of the simulator)
        self._answered_at = self._last_rx
        self._prev_ns: Optional[int] = None    # stamp of the previous new sample
        self.malformed = 0                     # joint_states payloads dropped (not CDR)
        self.rejected_goals = 0                # move_to goals refused at arrival
        self.last_goal_rejection = ''          # why the last one was
        self._tau = 0.0
        self._held: Optional[tuple[float, np.ndarray]] = None  # lockstep: answer withheld
        self._idle: Optional[tuple[int, np.ndarray]] = None    # lockstep: idle, not answered
        self._start: Optional[tuple[float, float, PlanOptions, GoalTolerance]] = None
        self._tol = self.tolerance              # the tolerance of the move under way
        self._start_wall = -math.inf  # realtime: a move begins on a sample received after this
        self._awaiting_since = -math.inf  # wall time an accepted goal began to wait for a sample
        self._options = PlanOptions()
        self._direct = False                    # the move under way is a direct one
        self._fallback = False                  # the request out is the sech fallback's
        self._t_start = math.nan
        self._plan_future = None                # the latest send of the current request
        self._plan_futures: list = []           # every send of it: the first answer counts
        self._plan_request: Optional[PlanMove.Request] = None
        self._plan_sent = math.nan              # wall time the request went out (first send)
        self._plan_last_send = math.nan         # wall time of its latest (re-)send
        self._planner_ready = False             # plan_move seen at the latest check
        self._plan_msg = ros_io.plan_msg_from(PlanMove.Request(), None)
        self._next_status = -math.inf
        self._next_feedback = -math.inf
        self._goal = None                       # the running goal's handle
        self._cancelling = False

        qos = QoSProfile(depth=10)
        traced = QoSProfile(depth=TRACED_TOPIC_DEPTH)   # recorded topics: a lagging reader
        self._cmd_pub = self.create_publisher(Float64MultiArray, 'effort_controller/commands',
                                              traced)
        self._status_pub = self.create_publisher(ControllerStatus, 'controller/status', traced)
        announce_subscribers(self, (self._cmd_pub, self._status_pub))
        self._planner = self.create_client(PlanMove, 'plan_move')
        self.create_subscription(JointState, 'joint_states', self._on_joint_state, qos,
                                 raw=True)
        self._results: dict[int, tuple[str, MoveTo.Result]] = {}
        self._action = ActionServer(
            self, MoveTo, 'move_to', execute_callback=self._result_of,
            goal_callback=self._on_goal, handle_accepted_callback=self._on_accepted,
            cancel_callback=self._on_cancel)
        if not self.lockstep:
            # replaced by the deadline loop when the console script spins (spin below)
            self._tick_timer = self.create_timer(1.0 / p.rate_hz, self._on_tick,
                                                 clock=self._wall)
        self.create_timer(min(0.1, self.silence_limit_s / 4.0), self._on_watchdog,
                          clock=self._wall)
        if p.start_on_launch:
            why = check_target(p.q1_target, p.q2_target, self.limits)
            if why:
                raise ValueError(f'start_on_launch: node.{why}')
            self._start = (p.q1_target, p.q2_target, self._goal_options(MoveTo.Goal()),
                           self.tolerance)
        self.get_logger().info(f'{p.mode} controller ready ({self.objective})'
                               + (f' (move to {p.q1_target}, {p.q2_target} on the first '
                                  'sample)' if p.start_on_launch else ''))

    # ----------------------------------------------------------------------------- inputs
    def _on_joint_state(self, raw: bytes) -> None:
        # raw subscription: the numbers are read straight from the CDR bytes (the lockstep
        # hot path); anything unusual goes through rclpy's deserializer
        fast = joint_state_from_cdr(raw)
        if fast is None:
            msg = deserialize_or_none(raw, JointState)
            if msg is None:   # not a JointState: counted and dropped (issue 16)
                self.malformed += 1
                self.get_logger().warning(f'malformed joint_states payload ({len(raw)} bytes) '
                                          f'dropped ({self.malformed} so far)',
                                          throttle_duration_sec=1.0)
                return
            x = state_from_joint_state(msg)
            if x is None:
                self.get_logger().warning('joint_states without prismatic_joint/revolute_joint '
                                          'position and velocity: dropped',
                                          throttle_duration_sec=1.0)
                return
            ns = stamp_ns(msg.header.stamp)
        else:
            ns, x, _ = fast
        self._last_rx = time.monotonic()  # a re-sent sample still proves the sim is alive
        if ns == self._last_ns:
            return  # a re-sent sample we already answered (lockstep)
        if ns != self._prev_ns:
            self._last_new_rx = self._last_rx
        # a non-finite state is the core's fault ('non-finite state measured'), not a jump
        why = self._clock_jump(ns) if is_finite_state(x) else ''
        self._prev_ns = ns
        if why:
            self._x, self._t = x, ns * 1e-9
            self._last_ns = ns
            self._fault(why)
            return
        self._x, self._t = x, ns * 1e-9
        if self.lockstep:
            if self._held is not None:
                return  # waiting for the plan; this is a newer sample than the one withheld
            if self._nothing_to_do(x):
                if self._idle is None or self._idle[0] != ns:
                    # once per held sample: controller/status shows the idle stage (IDLE,
                    # DONE, FAILED, SAFE) while sim time holds
                    self._status_pub.publish(ros_io.status_msg(self.core, self._t, x,
                                                               self._tau))
                self._idle = (ns, x)   # not answered: sim time holds until a goal (_wake)
                return
            self._idle = None
            self._last_ns = ns
            self._control(self._t, x)
        elif self.params.realtime_trigger == 'sample':
            self._last_ns = ns   # a fresh sample (re-sends were dropped above)
            self._control(self._t, x)

    def _nothing_to_do(self, x: np.ndarray) -> bool:
        """
        Lockstep, ``node.idle_hold``: no move under way or about to start, and nothing to hold.

        IDLE and SAFE apply zero force; after DONE or FAILED (a cancel) the stage-1 law holds
        q1, so time runs on until the slider has settled (|q̇1| and the force within
        ``node.idle_velocity_mps`` / ``idle_effort_n``; a passive link still turning keeps the
        law busy). Then the sample is left unanswered and the simulator, which steps only on
        an answer, holds time (it re-sends the sample every ``sim.resend_period_s``).
        """
        p = self.params
        core = self.core
        if not p.idle_hold or self._start is not None or core.stage in ACTIVE_STAGES:
            return False
        if core.stage in (Stage.IDLE, Stage.SAFE):
            return True
        return abs(float(x[2])) <= p.idle_velocity_mps and abs(self._tau) <= p.idle_effort_n

    def _wake(self) -> None:
        """Lockstep: a goal arrived while idle; its move starts at the sample left unanswered."""
        if self._idle is not None:
            ns, x = self._idle
            self._idle = None
            self._last_ns = ns
            self._control(ns * 1e-9, x)

    def _on_tick(self) -> None:
        """Realtime mode: one control step from the latest stored sample."""
        if (self.core.stage in ACTIVE_STAGES
                and time.monotonic() - self._last_rx > self.params.joint_state_timeout_s):
            self._on_watchdog()  # stale input: SAFE at this tick, not at the next watchdog
            return
        if self._start is not None and self._last_rx < self._start_wall:
            return  # a new goal begins on a fresh sample, not on one from before it (e.g. paused)
        if self._x is not None and self.params.realtime_trigger == 'timer':
            self._control(self._t, self._x)

    # ----------------------------------------------------------------------------- control
    def _control(self, t: float, x: np.ndarray) -> None:
        """One control step at sample (t s, x): stage machine, planner I/O, force out."""
        core = self.core
        if self._start is not None:
            q1d, q2d, self._options, self._tol = self._start
            self._start = None
            self._direct = self._options.objective in DIRECT_OBJECTIVES
            if self._direct:
                # no stage 1: planned from this very sample, straight to the target at rest
                core.start_direct(q1d, q2d, t)
            else:
                core.start(q1d, q2d, t)
            self._t_start = t
            self._late0 = self._corrector.late
            self._forget_plan()
            self._plan_msg = ros_io.plan_msg_from(PlanMove.Request(), None)
            self._next_status = self._next_feedback = -math.inf
            # STAGE_1 is reported even when eq. (19) already holds at this very sample
            self._report(t, x, Stage.IDLE)
        if core.stage in ACTIVE_STAGES:
            why = self._implausible(x)
            if why:
                self._fault(why)
                return
        before = core.stage
        core.update(t, x)
        if core.wants_plan():
            if self._plan_future is None:
                self._request_plan()
            if self.lockstep:
                self._held = (t, x)
                self._report(t, x, before)
                return
        if t > self._corrector_t:
            # no-op in the paper mode (direct moves too: their spline is re-planned);
            # realtime: once per new sample (a tick that finds the same sample again would
            # feed the filter and the identification a repeat)
            if not self.lockstep:
                self._corrector_t = t
            self._corrector.step(core, t, x)
        self._answer(t, x, before)

    def _clock_jump(self, ns: int) -> str:
        """
        During a move: why a sample stamped ``ns`` cannot follow the previous one, or ''.
        A jump of more than node.max_stamp_step_s, or backwards, is a fault (issue 16: a +1e6 s
        jump in stage 2 ended DONE 0.3 rad off).
        """
        if self.core.stage not in ACTIVE_STAGES or self._start is not None \
                or self._prev_ns is None:
            return ''
        step = (ns - self._prev_ns) * 1e-9
        limit = self.params.max_stamp_step_s
        if step < 0.0 or step > limit:
            return (f'joint_states clock jumped by {step:+.6g} s (allowed 0 to '
                    f'node.max_stamp_step_s = {limit:g} s)')
        return ''

    def _implausible(self, x: np.ndarray) -> str:
        """
        Why the state ``x`` cannot be a measurement of this robot, or '': finite but absurd
        values (far off the slider range, speeds beyond node.max_*) are faults as a non-finite
        state is (the core's check; issue 16: q1 = 1e300 gave a -1.8e300 N command).
        """
        p, lim = self.params, self.limits
        if not is_finite_state(x):
            return ''
        q1, q2, dq1, dq2 = (float(v) for v in x)
        margin = p.max_q1_excursion_m
        for ok, what in ((lim.q1_min - margin <= q1 <= lim.q1_max + margin,
                          f'q1 = {q1:.6g} m is more than node.max_q1_excursion_m = {margin:g} m '
                          f'outside the slider range [{lim.q1_min}, {lim.q1_max}] m'),
                         (abs(dq1) <= p.max_speed_mps,
                          f'|q1_dot| = {abs(dq1):.6g} m/s > node.max_speed_mps = '
                          f'{p.max_speed_mps:g}'),
                         (abs(dq2) <= p.max_rate_radps,
                          f'|q2_dot| = {abs(dq2):.6g} rad/s > node.max_rate_radps = '
                          f'{p.max_rate_radps:g}'),
                         (abs(q2) <= p.max_abs_q2_rad,
                          f'|q2| = {abs(q2):.6g} rad > node.max_abs_q2_rad = '
                          f'{p.max_abs_q2_rad:g}')):
            if not ok:
                return f'implausible measurement: {what}'
        return ''

    def _fault(self, reason: str, t: Optional[float] = None) -> None:
        """SAFE with ``reason``: zero force published at once, reported (status, result) at
        sample time ``t`` (s; default: the last sample's)."""
        core = self.core
        before = core.stage
        if before not in ACTIVE_STAGES:
            return
        core.go_safe(reason)
        self.get_logger().error(f'fault: {reason}')
        self._held = None
        self._forget_plan()
        self._tau = 0.0
        self._cmd_pub.publish(effort_command_cdr(0.0))
        self._report(self._t if t is None else t, self._last_state(), before)

    def _answer(self, t: float, x: np.ndarray, before: Stage) -> None:
        tau = self.core.force(t, x)
        if not math.isfinite(tau):
            # never sent: a non-finite command left a lockstep simulator waiting (issue 16)
            self._fault(f'non-finite force {tau!r} N computed at t={t:.6g} s')
            return
        self._tau = tau
        # serialized directly (~1 us; building and serializing the message costs ~30 us)
        self._cmd_pub.publish(effort_command_cdr(self._tau))
        self._answered_at = time.monotonic()
        self._report(t, x, before)

    def _report(self, t: float, x: np.ndarray, before: Stage) -> None:
        core = self.core
        changed = core.stage is not before
        if changed or t >= self._next_status:
            self._status_pub.publish(ros_io.status_msg(core, t, x, self._tau))
            self._next_status = t + self.params.status_period_s
        if self._goal is not None and (changed or t >= self._next_feedback):
            self._goal.publish_feedback(ros_io.feedback_msg(core, t, x))
            self._next_feedback = t + self.params.feedback_period_s
        if changed:
            self.get_logger().info(f'{ros_io.STAGE_NAMES[core.stage]} at t={t:.3f} s'
                                   + (f': {core.reason}' if core.reason else ''))
            if core.stage in TERMINAL_STAGES and self._replan_pool is not None:
                self.get_logger().info(f'move ended: {self._runahead_summary()}')
        if core.stage in TERMINAL_STAGES and self._goal is not None:
            self._finish_goal(x)

    def _runahead_summary(self) -> str:
        """Realtime corrected mode: run-ahead re-plans of this move done in time / dropped."""
        late = self._corrector.late - self._late0
        return (f'run-ahead re-plans: {len(self._corrector.history)} in time, {late} late '
                f'(latency {self._corrector.latency:.3f} s)')

    def destroy_node(self) -> None:
        """Stop the re-plan worker (a re-plan in flight is abandoned), destroy the move_to
        server, then the node. rclpy 7.1.6's Node.destroy_node destroys publishers,
        subscriptions, services, timers, not waitables: an ActionServer left alive keeps the
        node's DDS participant and its five request readers on the graph, a dead move_to
        server other nodes of the process still match (measured: two in a test process)."""
        if self._replan_pool is not None:
            self._replan_pool.shutdown(wait=False, cancel_futures=True)
            self._replan_pool = None
        if self._action is not None:
            self._action.destroy()
            self._action = None
        super().destroy_node()

    # ----------------------------------------------------------------------------- planner
    def _forget_plan(self) -> None:
        """Drop the current request: later answers to any of its sends are ignored."""
        self._plan_future, self._plan_request = None, None
        self._plan_futures = []
        self._plan_sent = self._plan_last_send = math.nan

    def _request_plan(self) -> None:
        self._planner_ready = ready = self._planner.service_is_ready()
        if math.isnan(self._plan_sent):
            self._plan_sent = time.monotonic()   # plan_timeout_s counts from here
        if not ready:
            self.get_logger().warning('plan_move not available yet; retrying',
                                      throttle_duration_sec=1.0)
            return
        options = self._options
        if self._direct and self._corrector.enabled:
            # force left for the re-plans: the plan keeps correction.direct_headroom x the bound
            options = copy.copy(options)
            bound = options.max_effort_n if options.max_effort_n > 0.0 else self.gains.max_effort
            options.max_effort_n = float(bound * self.correction.direct_headroom)
        self._plan_request = ros_io.plan_request_msg(self.core.plan_request(), options)
        self._fallback = False
        self._send_plan_request()

    def _request_fallback(self, resp) -> bool:
        """
        Corrected mode: the sech plan at the switch failed: ask for a direct stage 2 from the
        same state instead (pr_robot_control.fallback; min_effort at
        correction.fallback_duration_s under direct_headroom x the bound). True when sent.
        """
        bound = self._options.max_effort_n or self.gains.max_effort
        if self._direct or self._fallback or not wants_fallback(
                resp, bound, self._corrector.enabled and self.correction.fallback):
            return False
        self.get_logger().warning(f'sech plan failed ({resp.reason}); stage 2 falls back to '
                                  'a direct plan from the switch state')
        request = copy.deepcopy(self._plan_request)
        request.options.objective = OBJECTIVE_CODES[FALLBACK_OBJECTIVES[0]]
        request.options.duration_s = float(self.correction.fallback_duration_s)
        request.options.max_effort_n = float(bound * self.correction.direct_headroom)
        self._forget_plan()
        self._plan_request, self._fallback = request, True
        self._plan_sent = time.monotonic()
        self._send_plan_request()
        return True

    def _send_plan_request(self) -> None:
        self._plan_last_send = time.monotonic()
        future = self._planner.call_async(self._plan_request)
        self._plan_future = future
        self._plan_futures.append(future)
        future.add_done_callback(self._on_plan)

    def _maybe_resend(self) -> None:
        """
        Re-send the outstanding request if it may have been lost (watchdog, wall clock).

        Services are volatile: a request sent while the client still matched a planner that
        died, or before it matched the request reader of a restarted one, is lost without an
        error, and rclpy's client cannot tell (``service_is_ready()`` is true as soon as any
        server matches). So the same request (same stamp and fields, ``attempt`` + 1) goes
        out again when ``plan_move`` re-appears after being gone and after
        ``node.plan_retry_s`` without an answer. The planner answers every copy from one run
        (``planner_node``), and whichever answer comes first is used.
        """
        if self._plan_request is None:
            return
        ready = self._planner.service_is_ready()
        back = ready and not self._planner_ready
        self._planner_ready = ready
        retry = self.params.plan_retry_s
        late = retry > 0.0 and time.monotonic() - self._plan_last_send > retry
        if ready and (back or late):
            self._plan_request.attempt += 1
            self.get_logger().warning(
                f'no plan yet: request sent again (attempt {self._plan_request.attempt}, '
                + ('plan_move re-appeared' if back else f'{retry} s without an answer') + ')',
                throttle_duration_sec=5.0)   # a long (direct) plan is re-asked every retry_s
            self._send_plan_request()

    def _on_plan(self, future) -> None:
        if future not in self._plan_futures or not self.core.wants_plan():
            return  # a stale answer (the move was cancelled or replaced meanwhile)
        if future.result() is None:
            return
        resp = future.result()
        if self._request_fallback(resp):
            return
        self._plan_futures = []
        self._plan_sent = math.nan
        self._plan_msg = ros_io.plan_msg_from(self._plan_request, resp)
        traj, q2_goal, why = ros_io.trajectory_from_response(
            resp, self.core.q1d, (self.limits.q1_min, self.limits.q1_max))
        t0 = self.core.plan_request().t_s   # the plan's clock starts at the switch sample
        if self._direct and not self.lockstep and math.isfinite(self._t):
            # realtime: time ran on while the direct planner worked (seconds, not the paper's
            # ~20 ms); the slider was held at the start and a link at rest stays at rest, so
            # the plan starts now instead of replaying its past: at the latest sample plus
            # the wall time since it arrived (this callback may run late: the sim went on)
            t0 = max(t0, self._t + max(0.0, time.monotonic() - self._last_rx))
        if traj is None:
            self.get_logger().error(f'plan rejected: {why}')
            self.core.reject_plan(why, refused=plan_refused(resp))
        else:
            self.core.accept_trajectory(traj, q2_goal, t0)
        if self._held is not None:
            self._release_held()
        elif self._x is not None:   # realtime: report the change now, not at the next tick
            self._report(self._t, self._x, Stage.AWAIT_PLAN)

    def _release_held(self) -> None:
        """Lockstep: answer the sample withheld while the planner ran."""
        if self._held is not None:
            t, x = self._held
            self._held = None
            self._corrector.step(self.core, t, x)   # the first re-plan: at the switch sample
            self._answer(t, x, Stage.AWAIT_PLAN)

    # ----------------------------------------------------------------------------- watchdog
    @property
    def silence_limit_s(self) -> float:
        """s (wall), the joint_states silence that is a loss during a move: node.
        lockstep_timeout_s in lockstep (counted from the last answer), else node.
        joint_state_timeout_s."""
        return getattr(self.params, self._silence_key)

    @property
    def _silence_key(self) -> str:
        """The parameter (in node.) that :attr:`silence_limit_s` reads."""
        return 'lockstep_timeout_s' if self.lockstep else 'joint_state_timeout_s'

    def _on_watchdog(self) -> None:
        core = self.core
        now = time.monotonic()
        last_tick, self._last_watchdog = self._last_watchdog, now
        if self._start is not None and self._goal is not None \
                and core.stage not in ACTIVE_STAGES:
            self._await_first_sample(now, now - last_tick)
            return
        if core.stage not in ACTIVE_STAGES:
            return
        limit = self.silence_limit_s
        if now - last_tick > limit:
            # this node's own executor was blocked (e.g. a kernel compiled on first use), not
            # the simulator silent: samples may be queued unread; measure silence afresh
            self._last_rx = now
            self.get_logger().warning(
                f'watchdog tick {now - last_tick:.3f} s after the previous one (this node was '
                f'blocked longer than node.{self._silence_key} = {limit:g} s): joint_states '
                'silence measured afresh', throttle_duration_sec=1.0)
            return
        before = core.stage
        since = self._answered_at if self.lockstep else -math.inf
        silent = now - max(self._last_rx, since)
        stalled = now - max(self._last_new_rx, since)
        if (self.lockstep and self._held is None and self._start is None
                and stalled > self.params.stall_timeout_s
                and silent <= limit):
            # the simulator only re-sends a state we answered: our answer was refused or lost,
            # and no new sample will come (issue 16: a +inf command hung the graph this way)
            self._fault(f'joint_states stalled: no new sample for {stalled:.3f} s, only '
                        f're-sends (node.stall_timeout_s = {self.params.stall_timeout_s} s)')
            return
        if silent > limit:
            core.go_safe(f'joint_states lost for {silent:.3f} s '
                         f'(node.{self._silence_key} = {limit:g} s)')
            self._held = None
            self._tau = 0.0
            self._cmd_pub.publish(effort_command_msg(0.0))
            self._report(self._t, self._last_state(), before)
            return
        if core.wants_plan():
            if self._plan_future is None:
                self._request_plan()
            else:
                self._maybe_resend()
            waited = time.monotonic() - self._plan_sent
            if math.isfinite(waited) and waited > self.params.plan_timeout_s:
                core.reject_plan(f'no plan within {self.params.plan_timeout_s} s')
                self._forget_plan()
                if self._held is not None:
                    self._release_held()
                else:
                    self._report(self._t, self._last_state(), before)

    def _await_first_sample(self, now: float, tick_gap_s: float) -> None:
        """
        An accepted goal waits for its first sample (wall ``now``, ``tick_gap_s`` since the
        previous watchdog tick): none within node.first_sample_timeout_s → the move starts and
        goes SAFE at once (FAULT, zero force, reported), instead of waiting for ever.
        """
        limit = self.params.first_sample_timeout_s
        if tick_gap_s > self.silence_limit_s:
            # this node's executor was blocked: samples may be queued unread; wait afresh
            self._awaiting_since = now
            return
        waited = now - self._awaiting_since
        if limit <= 0.0 or waited <= limit:
            return
        q1d, q2d, self._options, self._tol = self._start
        self._start = None
        t = self._t if math.isfinite(self._t) else 0.0
        self.core.start(q1d, q2d, t)
        self._t_start = t
        self._forget_plan()
        self._plan_msg = ros_io.plan_msg_from(PlanMove.Request(), None)
        self._fault(f'no joint_states for {waited:.3f} s since the goal was accepted '
                    f'(node.first_sample_timeout_s = {limit:g} s): nothing moved', t)

    def _last_state(self) -> np.ndarray:
        return self._x if self._x is not None else np.full(4, math.nan)

    # ----------------------------------------------------------------------------- action
    def _goal_problem(self, goal: MoveTo.Goal) -> tuple[str, Optional[GoalTolerance]]:
        """('', tolerance) for a goal this controller can run, else (the reason, None)."""
        q1d, q2d = float(goal.q1_target), float(goal.q2_target)
        why = check_target(q1d, q2d, self.limits)
        if why:
            return why, None
        if goal.options.objective not in (0, *OBJECTIVE_NAMES):
            return f'unknown options.objective {goal.options.objective}', None
        bound = self.gains.max_effort
        if bound > 0.0 and not goal.options.max_effort_n <= bound:
            # a plan stronger than the saturation would not be executed as planned
            return (f'options.max_effort_n = {goal.options.max_effort_n} N exceeds the force '
                    f'bound limits.max_effort_n = {bound} N'), None
        try:
            tolerance = self.tolerance.overridden(goal.goal_tolerance)
        except ValueError as exc:
            return str(exc), None
        # the options as they will be sent (the node's defaults filled in), by the planner's
        # own rules (pr_robot_planner.ros_io.check_options): refused here, before stage 1
        opts = self._goal_options(copy.deepcopy(goal))
        objective = int(opts.objective) or PlanOptions.OBJECTIVE_PAPER_K
        why = check_options(opts, self.limits, objective)
        return why, (tolerance if not why else None)

    def _on_goal(self, goal: MoveTo.Goal) -> GoalResponse:
        """
        Accept a goal inside the limits (target in the slider range, options in their ranges,
        tolerances); the move starts at the next sample after this answer. Anything else is
        rejected before anything moves, the reason logged (issue 16).
        """
        why, tolerance = self._goal_problem(goal)
        if why:
            self.rejected_goals += 1
            self.last_goal_rejection = why
            self.get_logger().warning(f'move_to goal rejected: {why}',
                                      throttle_duration_sec=1.0)
            return GoalResponse.REJECT
        # set here, before the acceptance is sent (execute runs later): a client that resumes
        # a paused simulator on acceptance must see the move begin at the very next sample
        self._start = (float(goal.q1_target), float(goal.q2_target),
                       self._goal_options(goal), tolerance)
        self._start_wall = self._awaiting_since = time.monotonic()
        self._held = None
        if self.core.stage not in ACTIVE_STAGES:
            # no move under way: the next sample starts the move whatever its stamp. A
            # simulator restarted after a kill begins again at t = 0, which may be the stamp
            # answered last (a move killed at t = 0): taken for a re-send, its samples were
            # dropped and the goal waited until the simulator's answer timeout (60 s)
            self._last_ns = None
        return GoalResponse.ACCEPT

    def _goal_options(self, goal: MoveTo.Goal) -> PlanOptions:
        """The goal's PlanOptions with the node's seed, budget, objective and force bound
        where it has none."""
        return ros_io.options_from_goal(goal, self.params.plan_seed,
                                        self.params.plan_time_budget_s,
                                        OBJECTIVE_CODES[self.objective], self.gains.max_effort)

    def _on_cancel(self, goal_handle) -> CancelResponse:
        """Cancel → the core's cancel (the stage-1 law holds q1 where it is), then report."""
        if self._goal is None or self._goal is not goal_handle:
            return CancelResponse.REJECT
        core = self.core
        before = core.stage
        self._cancelling = True
        if self._start is not None:  # cancelled before its first sample: nothing moved yet
            self._start = None
        if core.stage in ACTIVE_STAGES:
            core.cancel()
            self._forget_plan()
        if self._held is not None:
            self._release_held()
        else:
            self._report(self._t, self._last_state(), before)
        if self._goal is not None:  # not finished by the report (e.g. cancelled while IDLE)
            self._finish_goal(self._last_state())
        return CancelResponse.ACCEPT

    def _on_accepted(self, goal_handle) -> None:
        """
        Take the goal as the running one (EXECUTING) without running a coroutine for it.

        The usual rclpy pattern, an ``async`` execute callback awaiting the end of the move,
        keeps a pending task that the EventsExecutor re-polls on every event (measured: 20 %
        of a core while idle, and a lockstep move several times slower). Instead the goal is
        marked EXECUTING here and its execute callback (:meth:`_result_of`, a plain function)
        is scheduled only when the move has ended, to hand over the result at once.
        """
        if self._goal is not None:
            self._end_goal('preempted')
        # Private call, on purpose: rclpy 7.1.6 has no public way to enter EXECUTING without
        # scheduling the execute callback (ServerGoalHandle.execute() always calls
        # ActionServer.notify_execute); the public async-callback pattern costs what the
        # docstring says. execute() itself does exactly this _update_state call.
        goal_handle._update_state(_rclpy.GoalEvent.EXECUTE)
        self._goal = goal_handle
        self.get_logger().info(f'move_to ({goal_handle.request.q1_target}, '
                               f'{goal_handle.request.q2_target}) accepted')
        if self.lockstep:
            self._wake()   # an idle graph: the move starts at once, at the held sample

    def _finish_goal(self, x: np.ndarray) -> None:
        self._end_goal('cancelled' if self._cancelling else 'ended')

    def _end_goal(self, outcome: str) -> None:
        """Freeze the running goal's result and schedule its hand-over (:meth:`_result_of`)."""
        handle = self._goal
        self._goal = None
        self._cancelling = False
        plan_msg = self._plan_msg
        traj = self.core.trajectory
        if self._corrector.history and isinstance(traj, SechTrajectory):
            # corrected mode: the result carries the trajectory tracked at the end (re-planned)
            plan_msg = copy.copy(plan_msg)
            plan_msg.b1, plan_msg.b2, plan_msg.tm, plan_msg.tf = (
                traj.b1, traj.b2, traj.tm, traj.tf)
        elif self._corrector.history and isinstance(traj, SplineTrajectory):
            plan_msg = copy.copy(plan_msg)   # a direct plan's spline, re-planned
            plan_msg.parameters = [float(v) for v in traj.parameters()]
        result = ros_io.result_msg(self.core, self._last_state(), plan_msg, self._t_start,
                                   self._tol,
                                   outcome=_OUTCOMES.get(outcome))
        if self._replan_pool is not None:
            result.reason = '; '.join(filter(None, (result.reason, self._runahead_summary())))
        if not result.success:
            self.get_logger().warning(f'move_to result {result.error_code}: '
                                      f'{result.error_string}')
        self._results[id(handle)] = (outcome, result)
        if self._action is not None:   # None once destroyed (shutdown)
            self._action.notify_execute(handle, self._result_of)

    def _result_of(self, goal_handle) -> MoveTo.Result:
        """Execute callback, run once a move has ended: set the goal's state, return result."""
        outcome, result = self._results.pop(id(goal_handle), ('ended', None))
        if result is None:  # not ours (cannot happen: every goal goes through _on_accepted)
            goal_handle.abort()
            return MoveTo.Result(reason='no result')
        if outcome == 'cancelled':
            goal_handle.canceled()
        elif outcome == 'preempted':
            # a pre-empted goal ends CANCELED, as ros2_control's joint_trajectory_controller
            # ends one: EXECUTING -> CANCELING -> CANCELED (the action server's own cancel
            # path makes the same private call; rclpy has no public one for a server-side
            # cancel)
            goal_handle._update_state(_rclpy.GoalEvent.CANCEL_GOAL)
            goal_handle.canceled()
        elif outcome == 'ended' and result.success:
            goal_handle.succeed()
        else:
            goal_handle.abort()
        return result


def _warm_up_direct_reference() -> None:
    """
    Import and run the direct planner's reference once at start-up (realtime mode).

    Done lazily at the first direct plan, the import (~0.4 s) and first build stalled the
    1 kHz loop inside the plan callback while the sim went on with zero force: the move then
    started ~0.7 s behind its reference (case 1 min_time ended 0.15 m off q1d).
    """
    from pr_robot_planner.direct_planner import FAMILY, reference_from_parameters
    ref = reference_from_parameters(FAMILY, [0.0, 0.1, 1.0, 0.05])
    ref.sample(0.5)


def _normal_scheduling() -> None:
    """
    Re-plan worker start-up: normal scheduling for this thread.

    The worker is created by the first submit, from the control thread, and would inherit its
    SCHED_FIFO (``spin.rt_priority``): a 25-200 ms re-plan at that priority on the loop's CPU
    would stall the 1 kHz ticks. On Linux the calls with pid 0 apply to the calling thread.
    """
    try:
        if os.sched_getscheduler(0) != os.SCHED_OTHER:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (AttributeError, OSError):
        pass


def spin(node: ControllerNode, executor) -> None:
    """
    Spin the controller with its real-time settings (``spin.rt_priority``, ``spin.cpu``,
    ``spin.lock_memory``); in realtime mode with ``spin.loop: deadline`` the control ticks run
    on absolute deadlines (:func:`pr_robot_runtime.ros_io.spin_node`) instead of the wall timer.
    """
    if node.lockstep or node.params.loop == 'timer':
        spin_node(node, executor, node.params)
        return
    node.destroy_timer(node._tick_timer)
    spin_node(node, executor, node.params, 1.0 / node.params.rate_hz, node._on_tick)


def main(args=None) -> None:
    """Console script ``pr_controller``: ``pr_controller --ros-args --params-file ...``."""
    run_node('pr_controller', ControllerNode, spin=spin, args=args)


if __name__ == '__main__':
    main()
