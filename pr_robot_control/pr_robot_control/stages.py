"""
The two-stage controller of the paper as a pure state machine (no ROS, no clock, no I/O).

System state / input / parameters
---------------------------------
x = [q1, q2, q1_dot, q2_dot] in m, rad, m/s, rad/s; tau1 in N; time t in float seconds on
whatever clock the caller uses (sim time in the nodes, run time offline). Gains:
:class:`pr_robot_control.laws.ControlGains`; model: :class:`pr_robot_model.params.RobotParams`.

Stages (values are the ``ControllerStatus`` constants)::

    IDLE ──start()──▶ STAGE1 ──eq. 19──▶ AWAIT_PLAN ──accept_plan()──▶ STAGE2 ──t ≥ tf──▶ HOLD
                                             │                                              │
                                             └──reject_plan()──▶ FAILED      hold_s elapsed ▼
                                                                                           DONE
    any active stage ──go_safe()──▶ SAFE (zero force);   ──cancel()──▶ FAILED (hold q1)
    STAGE1 ──no eq. 19 within stage1_timeout_s──▶ FAILED (reason: the measured miss; hold q1d)

    direct path (issue 7):  IDLE ──start_direct()──▶ AWAIT_PLAN ──accept_plan()──▶ STAGE2 …

The direct path has no stage 1: :meth:`TwoStageController.start_direct` enters AWAIT_PLAN at
once, the first :meth:`~TwoStageController.update` records the measured state as the plan
request's start (so :meth:`~TwoStageController.wants_plan` is True from that update on), and
the stage-1 law of eq. (13) holds q1 at that *start* position until the plan is tracked.
The plan (``pr_robot_planner.direct_planner.DirectPlan``, or any reference with
``sample(t)``, ``tf`` and ``q1d``) starts at the measured q1 and ends at q1d at rest; stage 2
tracks it with eq. (21) as in the paper's path, then HOLD (at q1d) and DONE. The paper's path
is unchanged.

The forces per stage:

* STAGE1 — eq. (13), PD on q1 towards q1d with (P1, D1);
* AWAIT_PLAN — the stage-1 law keeps holding q1 at q1d while the planner runs (q2 drifts with
  whatever q̇2 it has: the link is passive). A plan accepted with a start time ``t0`` after the
  last update is *pending* and stage 2 begins at the first update with t ≥ t0. For a planner
  that takes time, ask ``plan_request(lead_s=L)``: it predicts the state at switch + L
  (:func:`predict_held_state`), and accepting with ``t0 = request.t_s`` starts stage 2 exactly
  from the state the plan was made for (in the offline run a 0.2 s latency without this costs
  0.12 rad of q2 in case 3, and wrecks case 2);
* STAGE2 — eq. (21), tracking Tr of eq. (4) with (P2, D2); the trajectory's clock starts at
  the ``t0`` given to :meth:`TwoStageController.accept_plan`;
* HOLD, DONE, FAILED — the stage-1 law holding q1 (at q1d; after :meth:`cancel` at the q1 last
  measured), the link keeping its residual q̇2;
* IDLE, SAFE — zero force.

:meth:`TwoStageController.force` is pure with respect to the stage (it reads, never changes
it), so it can serve as the law ``u(t, x)`` inside one integration step; the stage machine
moves only in :meth:`update` and in the explicit event methods. The shell (the controller node
or :mod:`pr_robot_control.offline`) calls ``update`` once per control tick, asks
:meth:`wants_plan` and does the planner I/O itself.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import enum
import math
from typing import Any, Optional

import numpy as np
import numpy.typing as npt
from pr_robot_model.dynamics import DQ1, DQ2, Q1, Q2, rk4_step
from pr_robot_model.params import RobotParams
from pr_robot_planner.plan_reference import BUSY_REASON
from pr_robot_planner.sech_trajectory import SechTrajectory

from pr_robot_control.laws import (
    ControlGains,
    is_finite_state,
    stage1_done,
    stage1_force,
    stage2_force,
)

FloatArray = npt.NDArray[np.float64]

#: Times within this many seconds of a deadline (tf, end of hold) count as reached, so a
#: caller that lands a step exactly on tf sees the transition at that sample.
TIME_EPS_S = 1e-9


def predict_held_state(x: FloatArray, q1d: float, lead_s: float, gains: ControlGains,
                       robot: RobotParams, dt: float = 1e-3) -> FloatArray:
    """
    Return the state ``lead_s`` seconds after ``x`` while the stage-1 law (eq. 13) holds q1d.

    Integrated with the suite's one integrator (RK4, steps of at most ``dt`` s). At the switch
    q1 is already within e1 of q1d, so the slider barely moves and the link coasts with its
    q̇2: q2 advances by about q̇2·lead_s. This is what the planner must start from when
    stage 2 begins ``lead_s`` after the switch.
    """
    x = np.asarray(x, dtype=float).reshape(4)
    n = max(1, math.ceil(lead_s / dt - 1e-9))
    h = lead_s / n

    def law(t: float, xx: FloatArray) -> float:
        return stage1_force(xx, q1d, gains, robot)

    for k in range(n):
        x = rk4_step(x, k * h, h, law, robot)
    return x


def plan_refused(result: Any) -> bool:
    """
    True for a failed plan (a ``PlanResult``, ``DirectPlan`` or ``PlanMove`` response) that
    the planner refused before any evaluation: ``evaluations == 0`` (outside its request
    limits, an unreachable q2 target), i.e. the goal was invalid rather than the plan failed.
    """
    if getattr(result, 'success', False):
        return False
    if str(getattr(result, 'reason', '')).startswith(BUSY_REASON):
        return False   # a full planner queue says nothing about the goal
    evaluations = getattr(result, 'evaluations', None)
    return evaluations is not None and int(evaluations) == 0


class Stage(enum.IntEnum):
    """The controller's stage; the values are the ``ControllerStatus`` message constants."""

    IDLE = 0
    STAGE1 = 1
    AWAIT_PLAN = 2
    STAGE2 = 3
    HOLD = 4
    DONE = 5
    FAILED = 6
    SAFE = 7


class Failure(str, enum.Enum):
    """Why a move ended in FAILED or SAFE (:attr:`TwoStageController.failure`; issue 13)."""

    NONE = ''
    PLAN = 'plan'                      # reject_plan(): the planner failed or no plan came
    REFUSED = 'refused'                # reject_plan(refused=True): request refused as invalid
    STAGE1_TIMEOUT = 'stage1_timeout'  # eq. (19) not met within stage1_timeout_s
    FAULT = 'fault'                    # go_safe(): lost input, non-finite state
    CANCELLED = 'cancelled'            # cancel()


#: Stages in which a move is under way (start() has been called and nothing ended it).
ACTIVE_STAGES = frozenset({Stage.STAGE1, Stage.AWAIT_PLAN, Stage.STAGE2, Stage.HOLD})
#: Stages in which the force is the stage-1 law holding q1 at :attr:`hold_target`.
HOLDING_STAGES = frozenset({Stage.STAGE1, Stage.AWAIT_PLAN, Stage.HOLD, Stage.DONE,
                            Stage.FAILED})


@dataclass(frozen=True)
class PlanRequest:
    """
    What the planner needs at the switch of eq. (19).

    ``x_start`` is the measured state [q1, q2, q1_dot, q2_dot] when stage 1 ended, ``t_s`` its
    time (s, the caller's clock), ``q1d``/``q2d`` the target (m, rad) and ``p2``/``d2`` the
    stage-2 gains, which the planner needs to integrate the tracking transient.
    """

    x_start: tuple[float, float, float, float]
    t_s: float
    q1d: float
    q2d: float
    p2: float
    d2: float


@dataclass(frozen=True)
class Progress:
    """
    How far the move is, for status and action feedback.

    ``elapsed_s`` since :meth:`TwoStageController.start`, ``stage_elapsed_s`` since the current
    stage began; ``fraction`` in [0, 1] is 0 until a plan exists (stage 1 has no known length),
    then the share of stage 2 plus hold that has passed, 1 at DONE; ``remaining_s`` is the
    time to DONE, NaN while unknown (stage 1, awaiting the plan) or once no longer defined.
    """

    stage: Stage
    elapsed_s: float
    stage_elapsed_s: float
    fraction: float
    remaining_s: float


class TwoStageController:
    """
    The two-stage method (stage 1: eq. 13; switch: eq. 19; stage 2: eq. 21; then hold).

    Parameters
    ----------
    robot : RobotParams
        Model parameters (Table 2), used by both laws to cancel the drift.
    gains : ControlGains
        P1, D1, P2, D2, e1, e2, saturation and the default hold time.
    hold_s : float, optional
        Seconds to hold q1 at q1d after tf before reporting DONE (default ``gains.hold_s``).
    stage1_timeout_s : float, optional
        A stage 1 that has not met eq. (19) after this many seconds fails (default
        ``gains.stage1_timeout_s``, where 0 means never).

    """

    def __init__(self, robot: RobotParams, gains: ControlGains,
                 hold_s: Optional[float] = None,
                 stage1_timeout_s: Optional[float] = None) -> None:
        self.robot = robot
        self.gains = gains
        self.hold_s = float(gains.hold_s if hold_s is None else hold_s)
        if not (math.isfinite(self.hold_s) and self.hold_s >= 0.0):
            raise ValueError(f'hold_s must be finite and >= 0, got {hold_s!r}')
        # stage 1 that does not meet eq. (19) within this many seconds -> FAILED (None: never);
        # default gains.stage1_timeout_s (controller.stage1_timeout_s, 0 = never)
        if stage1_timeout_s is None:
            self.stage1_timeout_s = float(gains.stage1_timeout_s) or None
        else:
            self.stage1_timeout_s = float(stage1_timeout_s)
            if not self.stage1_timeout_s > 0.0:
                raise ValueError(f'stage1_timeout_s must be > 0, got {stage1_timeout_s!r}')
        self.reset()

    # ----------------------------------------------------------------------------- state
    def reset(self) -> None:
        """Forget any move and return to IDLE (zero force)."""
        self._stage = Stage.IDLE
        self._reason = ''
        self._failure = Failure.NONE
        self._stage_times: dict[Stage, float] = {}
        self._q1d = math.nan
        self._q2d = math.nan
        self._hold_target = math.nan
        self._switch: Optional[PlanRequest] = None
        self._trajectory: Optional[Any] = None
        self._q2_goal = math.nan
        self._direct = False
        self._t_start = math.nan
        # (move start s, fraction reported last): progress never goes back within a move
        self._progress_floor = (math.nan, 0.0)
        self._t0 = math.nan
        self._last_t = math.nan
        self._last_x: Optional[tuple[float, ...]] = None

    @property
    def stage(self) -> Stage:
        """The current :class:`Stage`."""
        return self._stage

    @property
    def reason(self) -> str:
        """Why the controller is FAILED or SAFE ('' otherwise)."""
        return self._reason

    @property
    def failure(self) -> Failure:
        """Why the controller is FAILED or SAFE (:class:`Failure`; NONE otherwise)."""
        return self._failure

    @property
    def stage_times(self) -> dict[Stage, float]:
        """Start time (s) of every stage entered since :meth:`start` (a copy)."""
        return dict(self._stage_times)

    @property
    def q1d(self) -> float:
        """Slider target (m) of the current move (NaN when IDLE)."""
        return self._q1d

    @property
    def q2d(self) -> float:
        """Link target (rad) as requested (NaN when IDLE)."""
        return self._q2d

    @property
    def q2_goal(self) -> float:
        """The equivalent link goal (rad) the plan aims at (q2d ± 2kπ), else q2d."""
        return self._q2_goal if math.isfinite(self._q2_goal) else self._q2d

    @property
    def hold_target(self) -> float:
        """Slider position (m) the stage-1 law holds in the holding stages."""
        return self._hold_target

    @property
    def trajectory(self) -> Optional[Any]:
        """The accepted stage-2 reference (eq. 4, or a direct plan's reference), or None."""
        return self._trajectory

    @property
    def direct(self) -> bool:
        """True for a move begun with :meth:`start_direct` (no stage 1)."""
        return self._direct

    @property
    def plan_t0(self) -> float:
        """Time (s, caller's clock) at which the trajectory's clock reads zero (NaN if none)."""
        return self._t0

    @property
    def stage2_end(self) -> float:
        """Time (s, caller's clock) at which stage 2 ends, t0 + tf (NaN without a plan)."""
        return self._t0 + self._trajectory.tf if self._trajectory is not None else math.nan

    @property
    def hold_end(self) -> float:
        """Time (s) at which the hold ends and the move reports DONE (NaN if not yet known)."""
        start = self._stage_times.get(Stage.HOLD)
        return start + self.hold_s if start is not None else math.nan

    def _enter(self, stage: Stage, t: float) -> None:
        self._stage = stage
        self._stage_times[stage] = t
        if stage is Stage.STAGE2 and self._direct:
            self._hold_target = self._q1d   # direct path: held at the start until now

    # ----------------------------------------------------------------------------- events
    def start(self, q1d: float, q2d: float, t: float) -> None:
        """
        Begin a move to (q1d, q2d) (m, rad) at time ``t`` (s): enter STAGE1.

        Any move under way is dropped (a new goal pre-empts the old one).
        """
        if not all(math.isfinite(v) for v in (q1d, q2d, t)):
            raise ValueError(f'start needs finite q1d, q2d, t; got {(q1d, q2d, t)}')
        self.reset()
        self._q1d = float(q1d)
        self._q2d = float(q2d)
        self._hold_target = float(q1d)
        self._t_start = float(t)
        self._enter(Stage.STAGE1, float(t))

    def start_direct(self, q1d: float, q2d: float, t: float,
                     x: Optional[FloatArray] = None) -> None:
        """
        Begin a direct move to (q1d, q2d) (m, rad) at time ``t`` (s): enter AWAIT_PLAN at once.

        No stage 1 (issue 7): the plan is made from the state measured at the next
        :meth:`update` (or from ``x`` when given, measured at ``t``), and q1 is held where it
        is meanwhile. Any move under way is dropped.
        """
        if not all(math.isfinite(v) for v in (q1d, q2d, t)):
            raise ValueError(f'start_direct needs finite q1d, q2d, t; got {(q1d, q2d, t)}')
        self.reset()
        self._direct = True
        self._q1d = float(q1d)
        self._q2d = float(q2d)
        self._t_start = float(t)
        self._enter(Stage.AWAIT_PLAN, float(t))
        if x is not None:
            self.update(t, x)

    def _record_direct_start(self, t: float) -> None:
        """Direct path: the first finite sample is the plan's start; hold q1 there."""
        x = self._last_x
        self._hold_target = x[Q1]
        self._switch = PlanRequest(x_start=x, t_s=float(t), q1d=self._q1d, q2d=self._q2d,
                                   p2=self.gains.p2, d2=self.gains.d2)

    def update(self, t: float, x: FloatArray) -> Stage:
        """
        Advance the stage machine with the measured state ``x`` at time ``t`` (s).

        STAGE1 → AWAIT_PLAN at the first sample that passes eq. (19); STAGE2 → HOLD once
        t ≥ t0 + tf; HOLD → DONE once hold_s has passed. A non-finite state during a move
        sends the controller to SAFE. Returns the stage after the update.
        """
        self._last_t = float(t)
        if not is_finite_state(x):
            if self._stage in ACTIVE_STAGES:
                self.go_safe('non-finite state measured')
            return self._stage
        self._last_x = tuple(float(v) for v in x)
        if self._stage is Stage.STAGE1:
            if stage1_done(x, self._q1d, self.gains.e1, self.gains.e2):
                self._switch = PlanRequest(
                    x_start=self._last_x, t_s=float(t), q1d=self._q1d, q2d=self._q2d,
                    p2=self.gains.p2, d2=self.gains.d2)
                self._enter(Stage.AWAIT_PLAN, float(t))
            elif (self.stage1_timeout_s is not None
                  and t - self._stage_times[Stage.STAGE1] > self.stage1_timeout_s):
                # no fallback switch: planning from a state eq. (19) does not accept would
                # plan from a moving slider; the goal fails with the measured miss (q1 held)
                self._reason = (
                    f'stage 1 did not end within {self.stage1_timeout_s:g} s: '
                    f'|q1 - q1d| = {abs(x[Q1] - self._q1d):.3g} m, |q1_dot| = '
                    f'{abs(x[DQ1]):.3g} m/s (eq. 19 needs <= {self.gains.e1:g} m, '
                    f'{self.gains.e2:g} m/s)')
                self._failure = Failure.STAGE1_TIMEOUT
                self._enter(Stage.FAILED, float(t))
        elif self._stage is Stage.AWAIT_PLAN and self._switch is None and self._direct:
            self._record_direct_start(t)
        elif self._stage is Stage.AWAIT_PLAN and self._trajectory is not None:
            if t >= self._t0 - TIME_EPS_S:  # a pending plan's start time has come
                self._enter(Stage.STAGE2, self._t0)
        if self._stage is Stage.STAGE2:
            if t >= self.stage2_end - TIME_EPS_S:
                self._enter(Stage.HOLD, float(t))
        if self._stage is Stage.HOLD and t >= self.hold_end - TIME_EPS_S:
            self._enter(Stage.DONE, float(t))
        return self._stage

    def wants_plan(self) -> bool:
        """
        Return True while a plan request exists and no plan has been accepted or rejected.

        Paper path: from the end of stage 1; direct path: from the first update after
        :meth:`start_direct`.
        """
        return (self._stage is Stage.AWAIT_PLAN and self._trajectory is None
                and self._switch is not None)

    def plan_request(self, lead_s: float = 0.0) -> PlanRequest:
        """
        Return what to plan from: by default the measured state at the switch and its time.

        With ``lead_s`` > 0 (s) the request is for stage 2 to start ``lead_s`` after the
        switch: ``x_start`` is then the state predicted at ``t_s`` = switch + lead_s under the
        stage-1 law that holds q1 at q1d meanwhile (:func:`predict_held_state`), so the link's
        drift while the planner runs is part of the plan. Pass ``t0 = request.t_s`` to
        :meth:`accept_plan`. RuntimeError before stage 1 has ended. Direct path: the state
        measured at the first update after :meth:`start_direct`, predicted under the law
        holding q1 at that start position.
        """
        if self._switch is None:
            raise RuntimeError('no plan request: stage 1 has not ended' if not self._direct
                               else 'no plan request: no state measured since start_direct')
        if not (math.isfinite(lead_s) and lead_s >= 0.0):
            raise ValueError(f'lead_s must be finite and >= 0, got {lead_s!r}')
        if lead_s == 0.0:
            return self._switch
        x = predict_held_state(np.array(self._switch.x_start), self._hold_target, lead_s,
                               self.gains, self.robot)
        return replace(self._switch, x_start=tuple(float(v) for v in x),
                       t_s=self._switch.t_s + lead_s)

    @property
    def plan_pending(self) -> bool:
        """True when a plan was accepted whose start time t0 has not been reached yet."""
        return self._stage is Stage.AWAIT_PLAN and self._trajectory is not None

    def accept_plan(self, result: Any, t0: float) -> bool:
        """
        Start stage 2 with a planner result whose trajectory clock starts at ``t0`` (s).

        ``result`` is a ``pr_robot_planner.de_planner.PlanResult`` (or anything with
        ``success``, ``reason``, ``q2_goal`` and ``trajectory(q1d)``), or a
        ``pr_robot_planner.direct_planner.DirectPlan`` (its ``reference`` is tracked). An
        unsuccessful result is passed on to :meth:`reject_plan`. Returns True when stage 2
        started; False when the result was rejected or arrived when no plan was wanted (e.g.
        after a cancel).
        """
        if not self.wants_plan():
            return False
        if not getattr(result, 'success', False):
            self.reject_plan(getattr(result, 'reason', '') or 'planner failed',
                             refused=plan_refused(result))
            return False
        reference = getattr(result, 'reference', None)
        if reference is None:
            reference = result.trajectory(self._q1d)
        return self.accept_trajectory(reference, result.q2_goal, t0)

    def accept_trajectory(self, trajectory: Any, q2_goal: float, t0: float) -> bool:
        """
        Start stage 2 tracking ``trajectory`` from time ``t0`` (s), aiming q2 at ``q2_goal``.

        ``trajectory`` is a :class:`SechTrajectory` or any reference with ``sample(t)`` →
        (pos m, vel m/s, acc m/s²) on its own clock, ``tf`` (s) and ``q1d`` (m), e.g. the
        direct planner's ``SplineTrajectory``.

        The primitive behind :meth:`accept_plan`, for shells that receive the trajectory's
        parameters rather than a result object. If ``t0`` lies after the last :meth:`update`,
        the plan is pending: the stage-1 law keeps holding q1 at q1d and the first update at
        t ≥ t0 enters STAGE2 (the trajectory clock reads t − t0). A ``t0`` in the past starts
        stage 2 at once with the trajectory clock already running. Returns False when no plan
        was wanted.
        """
        if not self.wants_plan():
            return False
        if not math.isclose(trajectory.q1d, self._q1d, rel_tol=0.0, abs_tol=1e-12):
            raise ValueError(f'trajectory ends at q1d={trajectory.q1d}, move is to {self._q1d}')
        if not (math.isfinite(q2_goal) and math.isfinite(t0)):
            raise ValueError(f'need finite q2_goal and t0, got {(q2_goal, t0)}')
        self._trajectory = trajectory
        self._q2_goal = float(q2_goal)
        self._t0 = float(t0)
        if not (math.isfinite(self._last_t) and t0 > self._last_t + TIME_EPS_S):
            self._enter(Stage.STAGE2, float(t0))
        return True

    def replace_trajectory(self, trajectory: SechTrajectory) -> bool:
        """
        Swap the stage-2 reference for a re-planned one on the same clock (issue 7).

        Allowed while a plan is tracked or pending (STAGE2, or AWAIT_PLAN with a plan); keeps
        t0 and q2_goal, so stage 2 now ends at t0 + the new tf. Used by
        :class:`pr_robot_control.correction.Corrector`. Returns False when no plan is active.
        """
        if self._trajectory is None or self._stage not in (Stage.STAGE2, Stage.AWAIT_PLAN):
            return False
        if not math.isclose(trajectory.q1d, self._q1d, rel_tol=0.0, abs_tol=1e-12):
            raise ValueError(f'trajectory ends at q1d={trajectory.q1d}, move is to {self._q1d}')
        self._trajectory = trajectory
        return True

    def reject_plan(self, reason: str, refused: bool = False) -> None:
        """
        End the move as FAILED with ``reason``; the stage-1 law keeps holding q1 at q1d.

        ``refused``: the planner refused the request as invalid before planning (failure
        REFUSED, reported as INVALID_GOAL), else the plan failed (PLAN).
        """
        if self._stage in ACTIVE_STAGES:
            self._reason = reason or 'plan rejected'
            self._failure = Failure.REFUSED if refused else Failure.PLAN
            self._enter(Stage.FAILED, self._now())

    def go_safe(self, reason: str) -> None:
        """Enter SAFE with ``reason``: zero force from now on (lost input, fault)."""
        self._reason = reason or 'safe stop'
        self._failure = Failure.FAULT
        self._enter(Stage.SAFE, self._now())

    def cancel(self) -> None:
        """
        Abandon the move under way: FAILED with reason 'cancelled'.

        The stage-1 law then holds q1 at the slider position of the last :meth:`update`
        (at q1d if there was none), so a cancelled swing stops where it is.
        """
        if self._stage not in ACTIVE_STAGES:
            return
        if self._last_x is not None:
            self._hold_target = self._last_x[Q1]
        self._reason = 'cancelled'
        self._failure = Failure.CANCELLED
        self._enter(Stage.FAILED, self._now())

    def _now(self) -> float:
        if math.isfinite(self._last_t):
            return self._last_t
        return max(self._stage_times.values(), default=0.0)

    # ----------------------------------------------------------------------------- outputs
    def reference(self, t: float) -> tuple[float, float, float]:
        """Return the slider reference (pos, vel, acc) (m, m/s, m/s²) the current stage tracks."""
        if self._stage is Stage.STAGE2:
            return self._trajectory.sample(t - self._t0)
        if self._stage in HOLDING_STAGES:
            return self._hold_target, 0.0, 0.0
        return math.nan, math.nan, math.nan

    def force(self, t: float, x: FloatArray) -> float:
        """
        Return tau1 (N) of the current stage at (t, x); never changes the stage.

        Usable as the law ``u(t, x)`` of :func:`pr_robot_model.dynamics.rk4_step`.
        """
        stage = self._stage
        if stage is Stage.STAGE2:
            return stage2_force(x, self._trajectory.sample(t - self._t0), self.gains,
                                self.robot)
        if stage in HOLDING_STAGES and math.isfinite(self._hold_target):
            return stage1_force(x, self._hold_target, self.gains, self.robot)
        return 0.0   # IDLE, SAFE, or a direct start before its first measured state

    def errors(self, x: FloatArray, t: Optional[float] = None) -> tuple[float, float, float,
                                                                          float]:
        """
        Return [q1 − ref, q2 − q2_goal, q̇1 − ref_dot, q̇2] (m, rad, m/s, rad/s).

        ``ref`` is the current stage's slider reference at ``t`` (s; default: the time of the
        last :meth:`update`); q2_goal is the plan's goal, q2d before a plan. NaN when IDLE/SAFE.
        """
        t = self._last_t if t is None else t
        pos, vel, _ = self.reference(t)
        return (float(x[Q1] - pos), float(x[Q2] - self.q2_goal), float(x[DQ1] - vel),
                float(x[DQ2]))

    def progress(self, t: float) -> Progress:
        """
        Return the :class:`Progress` of the move at time ``t`` (s).

        The fraction never decreases during a move: a re-plan that lengthens tf (corrected
        mode) holds it until time catches up, as a progress bar should.
        """
        start = self._t_start
        stage_start = self._stage_times.get(self._stage, math.nan)
        elapsed = t - start if math.isfinite(start) else 0.0
        stage_elapsed = t - stage_start if math.isfinite(stage_start) else 0.0
        fraction, remaining = 0.0, math.nan
        if self._stage is Stage.DONE:
            fraction, remaining = 1.0, 0.0
        elif self._stage in (Stage.STAGE2, Stage.HOLD):
            end = self.stage2_end + self.hold_s
            total = end - self._t0
            remaining = max(end - t, 0.0)
            fraction = min(max((t - self._t0) / total, 0.0), 1.0) if total > 0 else 1.0
        floor_start, floor = self._progress_floor
        if floor_start == start:   # the same move (a new one has another start)
            fraction = max(fraction, floor)
        self._progress_floor = (start, fraction)
        return Progress(self._stage, elapsed, stage_elapsed, fraction, remaining)
