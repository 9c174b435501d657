"""
Closed-loop correction of the passive joint during stage 2 (issue 7): the ``corrected`` mode.

The paper's stage 2 (eq. 21 tracking the sech reference of eq. 4) is open loop in q2: the plan
is made once, at the switch, for the ideal continuous loop and the nominal model. A held
force (1 ms zero-order hold), model error or noise then leave q2(tf) off the goal. In the
``corrected`` mode the :class:`Corrector` re-plans on a receding horizon from the measured
state, with the controller's sampling and the full 4-state model included
(:func:`pr_robot_planner.replan.refine_trajectory`):

* at the start of stage 2 (t = t0): all four parameters (B1, B2, tm, tf) from the DE plan,
  now on the sampled loop (this removes the hold error of the plain method);
* then every ``replan_period_s`` (0.25 s) while the trajectory time is before
  tm + ``stop_fraction``·(tf − tm): (B2, tf), from the state measured at that tick (where a
  re-plan still predicts an end-of-hold miss above ``sech_tail_above``, the two pulses
  cannot land this plant: then a tail of the whole rest, below, if it predicts a landing;
  after ``sech_tail_free_tries`` refused ones, none for ``sech_tail_retry_s``, doubled after
  each further refusal);
* after that horizon (``sech_tail``, the default), every ``replan_period_s`` until
  ``tail_min_s`` before the end, where the tracked reference predicts an end-of-hold miss
  |r|₁ above ``tail_above``: the rest of stage 2 as a fresh B-spline tail of free duration
  (:func:`pr_robot_planner.spline_replan.refine_tail`, the re-plan that lands direct moves),
  continuous in Tr, Ṫr, T̈r at the swap. Without it the last 30 % of the second pulse ran open
  loop: under ±10 % plant error 10 of 138 moves ended with q̇2 ≈ 0.1 rad/s and missed.

The new reference replaces the old on the same clock (:meth:`TwoStageController.replace_
trajectory`). The re-plans solve for the link's state once the hold has stopped the slider
(:func:`pr_robot_planner.replan.rest_residuals`), so the link stays at the goal through the
hold (with ``controller.hold_s`` = 0 the move ends at tf and they solve eq. 8 at tf).
``corrected`` is the shipped default (issue 13); mode ``paper`` does nothing (the paper's
open loop, reproducible: ``--mode paper``).

For a shell (the controller node or :mod:`pr_robot_control.offline`): build the controller
with ``corrected_gains(gains, params)`` (the stage-1 exit tolerance of the mode), build one
``Corrector(robot, gains, params)`` and call ``corrector.step(core, t, x)`` once per control
tick right after ``core.update(t, x)`` (and after accepting a plan), before computing the
force. It returns the :class:`~pr_robot_planner.replan.RefineResult` of a re-plan or None.
The computation is synchronous; its time is in ``bench/README.md`` (a shell with a tighter
cycle can pass ``t_apply`` = a later tick: see :meth:`Corrector.step`).

Model error: the plant's motion depends on three inertia combinations, a = m1 + m2,
b = m2 l2 and I = m2 l2² + J2 (eq. 1-2): with M(q2) = [[a, −b sin q2], [−b sin q2, I]]

    passive row (eq. 2):   I q̈2 = b sin(q2) q̈1,  i.e. q̈2 = c sin(q2) q̈1,  c = b / I;
    slider row (eq. 1):    a q̈1 − b (sin(q2) q̈2 + cos(q2) q̇2²) = τ1,
                           i.e. d/dt (a q̇1 − b sin(q2) q̇2) = τ1 (momentum along the rail).

With ``identify_coupling`` the corrector fits c by least squares to the measured velocity
increments of every control tick since the start of the move (Δq̇2 ≈ c·sin(q2)·Δq̇1). With
``identify_inertia`` as well, it fits (a, b) and an offset to the rail momentum,
a q̇1(t) − b sin(q2) q̇2(t) + κ = ∫ τ1 dt (the force it applied, held per tick), which is exact
at the samples whatever happens between them; then I = b / c. The re-plans simulate the plant
(m1 nominal, m2 = a − m1, l2 = b / m2, J2 = I − m2 l2²) while the simulated law keeps the
nominal model, as the real law does (the plant's error is not told to the controller). An
estimate that is ill-conditioned (too little motion yet) or implausible (outside 0.5-2× the
nominal values, or a singular mass matrix) falls back to the nominal value.

Run-ahead (``latency_s`` = L > 0): a re-plan due at the tick t is computed from the state
measured at t for parameters that take effect at t + L (the shooting tracks the old reference
until then, :func:`~pr_robot_planner.replan.refine_trajectory` ``t_apply``) and the Corrector
swaps the reference only at the first tick at or after t + L. A real-time shell computes it in
another thread and must have it by t + L; offline the latency is exactly L whatever the
machine's speed. L is rounded up to whole control periods. A real-time shell passes an
``executor`` (e.g. a one-thread ``ThreadPoolExecutor``; the shooting kernel releases the GIL):
the re-plan then runs there while the control loop goes on, and a re-plan not finished by
t + L is dropped (counted in ``Corrector.late``), the old reference kept.

Force limit (the suite's force bound ``limits.max_effort_n`` > 0, N; ``correction.max_effort``
is an old key for it): a re-plan only accepts
parameters whose predicted peak |τ1| over the rest of stage 2 (at the control instants, sampled
loop) is within the bound; if the tracked reference already exceeds it, a re-plan first lowers
the predicted peak.

Noise: with ``filter_gain`` < 1 the positions used for re-planning come from a fixed-gain
filter (predict with the measured velocities over the whole control periods since the previous
call, trapezoid rule, then blend in the measured positions by ``filter_gain``); the law itself
uses the raw measurement (the shell's).

Units SI; no ROS import. Keys ``correction.<field>`` of the ``pr_controller`` section.
"""

from __future__ import annotations

from concurrent.futures import Executor, Future
from dataclasses import dataclass, field, replace
import math
import os
from typing import Any, Optional

import numpy as np
import numpy.typing as npt
from pr_robot_planner.replan import RefineResult, warm_up
from pr_robot_planner.sech_trajectory import SechTrajectory
from pr_robot_planner.spline_replan import replan_direct, replan_sech
from pr_robot_planner.spline_replan import warm_up as warm_up_spline
from pr_robot_planner.spline_tail import root, TailSpline
from pr_robot_planner.spline_trajectory import SplineTrajectory
from pr_robot_model.params import (
    CORRECTION_MODES, FORCE_KEY, from_section, load_section, RobotParams)

from pr_robot_control.laws import ControlGains, SECTION
from pr_robot_control.stages import ACTIVE_STAGES, Stage, TwoStageController

FloatArray = npt.NDArray[np.float64]
MODES = CORRECTION_MODES   # ('paper', 'corrected'), defined once in pr_robot_model.params


@dataclass(frozen=True)
class CorrectionParams:
    """Settings of the stage-2 correction; YAML keys ``correction.<field>`` (SI units)."""

    mode: str = field(default='corrected', metadata={
        'doc': "'paper' (open loop, as published) or 'corrected' (receding-horizon re-plans)",
        'choices': MODES})
    replan_period_s: float = field(default=0.25, metadata={
        'doc': 's (trajectory clock), time between re-plans during stage 2',
        'range': (1e-3, 100.0)})
    stop_fraction: float = field(default=0.7, metadata={
        'doc': 'no re-plans after tm + this × (tf − tm) (the pulse has too little authority '
               'left)', 'range': (0.0, 1.0)})
    control_period_s: float = field(default=1e-3, metadata={
        'doc': 's, the force hold the re-plans assume (0: continuous law)',
        'range': (0.0, 1.0)})
    dt_s: float = field(default=1e-3, metadata={
        'doc': 's, integration step of the re-plan shooting', 'range': (1e-5, 0.1)})
    tol: float = field(default=1e-6, metadata={
        'doc': 'rad + rad/s, re-plan stops at predicted k ≤ this', 'range': (0.0, 1.0)})
    max_iter: int = field(default=6, metadata={
        'doc': 'Gauss-Newton iterations per re-plan', 'range': (1, 100)})
    stage1_exit: float = field(default=1e-2, metadata={
        'doc': 'm and m/s, the stage-1 exit tolerances e1 = e2 of eq. (19) in the corrected '
               'mode (0: keep controller.e1/e2); under model error the paper\'s 5e-5 may never '
               'be met (the mis-cancelled drift keeps q1 oscillating), and the plan and '
               're-plans include any switch transient', 'range': (0.0, 1.0)})
    identify_coupling: bool = field(default=True, metadata={
        'doc': 'estimate the coupling c of eq. (2) online and let the re-plans simulate a '
               'plant with that c (the law keeps the nominal model)'})
    filter_gain: float = field(default=0.01, metadata={
        'doc': 'blend of the measured positions per control tick in the re-plan state '
               '(1: raw measurement)', 'range': (1e-4, 1.0)})
    identify_inertia: bool = field(default=True, metadata={
        'doc': 'with identify_coupling: also fit a = m1 + m2 and b = m2 l2 to the rail '
               'momentum (slider row of eq. 1), so the re-plans simulate the whole plant'})
    max_effort: float = field(default=0.0, metadata={
        'doc': 'N, bound on the predicted peak |tau1| of a re-plan = the force bound '
               'limits.max_effort_n; this key is its old name (given > 0, it wins for '
               'pr_controller); 0 = none',
        'range': (0.0, 1e6), 'value_of': FORCE_KEY})
    direct_headroom: float = field(default=0.96, metadata={
        'doc': 'direct moves (min_time, min_effort): the plan keeps its peak |tau1| within '
               'this × the force bound, leaving the re-plans force to correct model error '
               '(the controller saturates at the bound itself)', 'range': (0.1, 1.0)})
    tail_spans: int = field(default=6, metadata={
        'doc': 'direct moves: spans of the fresh B-spline tail a re-plan may continue the move '
               'with (duration free: the move may lengthen; pr_robot_planner.spline_tail), '
               "where the plan's own control points cannot land it or none acts any more",
        'range': (1, 50)})
    tail_above: float = field(default=1e-4, metadata={
        'doc': "rad + rad/s, direct moves: a re-plan of the plan's control points that "
               'predicts a larger end-of-hold miss |r|1 is followed by a tail re-plan',
        'range': (0.0, 1.0)})
    tail_min_s: float = field(default=0.2, metadata={
        'doc': 's, direct moves: no re-plan takes effect later than this before the end of '
               'the reference (and no tail is shorter)', 'range': (1e-3, 100.0)})
    tail_max_factor: float = field(default=3.0, metadata={
        'doc': 'no re-plan (tail or sech) ends stage 2 later than this × the planned stage-2 '
               'duration (without it, tails under ±10 % plant error stretched a 12 s stage 2 to '
               '176 s and still missed, and noisy sech re-plans lengthened one to 231 s)',
        'range': (1.0, 100.0)})
    sech_tail: bool = field(default=True, metadata={
        'doc': 'sech moves: after the horizon of stop_fraction, re-plan the rest of stage 2 '
               'as a B-spline tail (as direct moves do) where the sech reference predicts an '
               'end-of-hold miss |r|1 above tail_above (false: open loop after the horizon)'})
    sech_tail_above: float = field(default=1e-2, metadata={
        'doc': 'rad + rad/s, sech moves with sech_tail: a re-plan of the sech parameters that '
               'still predicts a larger end-of-hold miss |r|1 is followed by a tail of the '
               'whole rest of stage 2 (the two pulses cannot land this plant)',
        'range': (0.0, 1e3)})
    sech_tail_free_tries: int = field(default=4, metadata={
        'doc': 'sech moves: after each of the first this many refused tails of the whole rest '
               'the next re-plan tries again (the state has moved on: pair15 under -10 % l2 '
               'landed on the second try, 0.25 s after the first); then sech_tail_retry_s',
        'range': (0, 1000)})
    sech_tail_retry_s: float = field(default=0.5, metadata={
        'doc': 's (trajectory clock), sech moves: after sech_tail_free_tries refused tails of '
               'the whole rest none is tried for this long, doubled after each further refusal '
               '(under noise they were tried every re-plan at up to 45 s each)',
        'range': (0.0, 1e3)})
    fallback: bool = field(default=True, metadata={
        'doc': 'where the sech plan at the switch fails (e.g. no two-pulse motion within the '
               'force bound), stage 2 tracks a min_time direct plan from the switch state '
               '(pr_robot_control.fallback); needs a force bound'})
    fallback_duration_s: float = field(default=12.0, metadata={
        'doc': 's, duration of a fallback stage 2 (min_effort; about the paper\'s stage-2 '
               'length)', 'range': (0.1, 1e4)})
    latency_s: float = field(default=0.0, metadata={
        'doc': 's, run-ahead: a re-plan from the state at t takes effect at t + this '
               '(rounded up to control periods; 0: at once)', 'range': (0.0, 10.0)})
    realtime_latency_s: float = field(default=0.5, metadata={
        'doc': 's, the run-ahead a realtime loop uses when latency_s is 0 (a re-plan takes '
               '25-200 ms of CPU, more than a 1 ms control tick; bench/replan_bench.py)',
        'range': (1e-3, 10.0)})

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f'correction.mode must be one of {MODES}, got {self.mode!r}')


def corrected_gains(gains: ControlGains, params: CorrectionParams) -> ControlGains:
    """Return the gains the controller uses in ``params.mode`` (exit tolerances replaced)."""
    if params.mode != 'corrected' or params.stage1_exit <= 0.0:
        return gains
    return replace(gains, e1=params.stage1_exit, e2=params.stage1_exit)


def load_correction(path: str | os.PathLike | None = None) -> CorrectionParams:
    """Return the ``correction.*`` keys of the ``pr_controller`` section (defaults if none)."""
    return from_section(CorrectionParams, load_section(SECTION, path), 'correction')


class Corrector:
    """
    Receding-horizon re-planner of stage 2 (see the module docstring); one per controller.

    ``period`` overrides ``params.control_period_s`` (the offline simulator passes its own).
    ``history`` lists (trajectory time s, RefineResult) of every re-plan of the current move
    (the time it was computed from; with a latency it takes effect ``latency`` s later).
    """

    def __init__(self, robot: RobotParams, gains: ControlGains, params: CorrectionParams,
                 period: Optional[float] = None, executor: Optional[Executor] = None) -> None:
        self.robot = robot
        #: run-ahead re-plans are submitted here (a real-time shell's worker thread) instead
        #: of being computed inside :meth:`step`; one not done by its t_apply is dropped
        self.executor = executor

        self.gains = gains
        self.params = params
        self.period = float(params.control_period_s if period is None else period)
        lat = float(params.latency_s)
        if lat > 0.0 and self.period > 0.0:   # whole control periods (the shooting's ticks)
            lat = math.ceil(lat / self.period - 1e-9) * self.period
        self.latency = lat
        #: N, the re-plans' bound on the predicted peak |tau1| (0: none)
        self.effort_limit = float(params.max_effort or gains.max_effort)
        if self.enabled:
            warm_up()   # the kernels' JIT (seconds in a fresh process) not in the first re-plan
            warm_up_spline()
        self.reset()

    @property
    def enabled(self) -> bool:
        """True in the ``corrected`` mode."""
        return self.params.mode == 'corrected'

    def reset(self) -> None:
        """Forget the current move."""
        self.history: list[tuple[float, RefineResult]] = []
        self._t0 = math.nan
        self._next = math.nan
        self._planned_tf = math.inf
        self._est: Optional[FloatArray] = None
        self._est_t = math.nan   # time of the sample last blended into _est
        self._pending: Optional[tuple[float, Any]] = None   # (t_apply, result or Future)
        self._pending_from = math.nan
        self._submitted = 0
        self._backoff()
        #: re-plans of this move dropped: not done by their t_apply (executor only)
        self.late = 0
        self._forget_motion()

    def _backoff(self, refused_at: Optional[float] = None) -> None:
        """Forget the whole-rest tails' back-off (no argument), or start the next wait after
        one was refused at trajectory time ``refused_at`` (s)."""
        if refused_at is None:
            self._tail_not_before = 0.0
            self._tail_wait = self.params.sech_tail_retry_s
            self._tail_refusals = 0
            return
        self._tail_refusals += 1
        if self._tail_refusals <= self.params.sech_tail_free_tries:
            return   # tried again at the next re-plan
        self._tail_not_before = refused_at + self._tail_wait
        self._tail_wait *= 2.0

    def _forget_motion(self) -> None:
        self._prev: Optional[FloatArray] = None
        self._prev_t = math.nan
        self._tau = 0.0
        self._impulse = 0.0
        self._sab = 0.0
        self._saa = 0.0
        self._nn = np.zeros((3, 3))
        self._ny = np.zeros(3)

    # ------------------------------------------------------------------ identification
    def coupling_estimate(self) -> float:
        """Return the identified c (1/m), the nominal one until enough motion was seen."""
        nominal = self.robot.coupling_gain
        if self._saa <= 1e-12:
            return nominal
        c = self._sab / self._saa
        return c if 0.5 * nominal < c < 2.0 * nominal else nominal

    def inertia_estimate(self) -> tuple[float, float]:
        """
        Return the identified (a, b) = (m1 + m2 in kg, m2 l2 in kg m) of the slider row.

        Least squares of the rail momentum (module docstring); the nominal values while the
        fit is ill-conditioned or implausible.
        """
        r = self.robot
        a0, b0 = r.m1 + r.m2, r.m2 * r.l2
        nn = self._nn
        if nn[2, 2] < 10.0:   # fewer than ten samples
            return a0, b0
        scale = np.sqrt(np.maximum(np.diag(nn), 1e-300))
        ns = nn / np.outer(scale, scale)
        eig = np.linalg.eigvalsh(ns)
        if eig[0] < 1e-9 * eig[-1]:
            return a0, b0
        sol = np.linalg.solve(ns, self._ny / scale) / scale
        a, b = float(sol[0]), float(sol[1])
        if not (0.5 * a0 < a < 2.0 * a0 and 0.5 * b0 < b < 2.0 * b0):
            return a0, b0
        return a, b

    def plant_model(self) -> RobotParams:
        """
        Return the model the re-plans simulate: nominal, or the identified plant.

        With ``identify_coupling`` only: J2 set to give the identified c. With
        ``identify_inertia`` too: m2, l2, J2 from the identified (a, b, I = b / c), m1 kept.
        """
        if not self.params.identify_coupling:
            return self.robot
        r = self.robot
        c = self.coupling_estimate()
        if self.params.identify_inertia:
            a, b = self.inertia_estimate()
            if (a, b, c) == (r.m1 + r.m2, r.m2 * r.l2, r.coupling_gain):
                return r   # nothing identified yet
            m2 = a - r.m1
            inertia = b / c
            if m2 > 0.0 and a * inertia > b * b:   # M(q2) positive definite for every q2
                l2 = b / m2
                return replace(r, m2=m2, l2=l2, J2=inertia - m2 * l2 * l2)
        ml = r.m2 * r.l2
        j2 = ml / c - ml * r.l2
        return replace(r, J2=j2) if j2 > 0.0 and c != r.coupling_gain else r

    def _identify(self, t: float, x: FloatArray) -> None:
        prev, self._prev = self._prev, x.copy()
        prev_t, self._prev_t = self._prev_t, float(t)
        if prev is None:
            self._add_momentum_row(x)
            return
        a = math.sin(0.5 * (prev[1] + x[1])) * (x[2] - prev[2])
        self._sab += a * (x[3] - prev[3])
        self._saa += a * a
        self._impulse += self._tau * (float(t) - prev_t)   # the force held since prev
        self._add_momentum_row(x)

    def _add_momentum_row(self, x: FloatArray) -> None:
        phi = np.array([x[2], -math.sin(x[1]) * x[3], 1.0])
        self._nn += np.outer(phi, phi)
        self._ny += phi * self._impulse

    def _estimate(self, x: FloatArray, t: float) -> FloatArray:
        x = np.asarray(x, dtype=float).reshape(4)
        g = self.params.filter_gain
        prev_t, self._est_t = self._est_t, float(t)
        if g >= 1.0 or self._est is None:
            self._est = x.copy()
            return self._est
        # whole control periods since the previous call: 1 when every tick is seen (offline,
        # lockstep); more where a real-time shell missed samples (a fixed 1 made the
        # estimate lag by (missed motion) / filter_gain)
        n = 1
        if self.period > 0.0 and math.isfinite(prev_t):
            n = max(1, round((float(t) - prev_t) / self.period))
        h = self.period * n
        pred = self._est.copy()
        # predict the positions with the measured velocities (trapezoid over the time since)
        pred[0] += 0.5 * h * (pred[2] + x[2])
        pred[1] += 0.5 * h * (pred[3] + x[3])
        pred[2:] = x[2:]
        pred[:2] += g * (x[:2] - pred[:2])
        self._est = pred
        return pred

    # ------------------------------------------------------------------ re-planning
    def step(self, ctl: TwoStageController, t: float, x: FloatArray,
             t_apply: Optional[float] = None) -> Optional[RefineResult]:
        """
        Re-plan if one is due at time ``t`` (s, caller's clock) with the measured ``x``.

        Call once per control tick after ``ctl.update`` and before ``ctl.force(t, x)`` (the
        Corrector takes that force as the one held until the next call, for the
        identification). ``t_apply`` (s, caller's clock, ≥ t) applies the new parameters
        from a later tick (the plan then also predicts the state meanwhile) and the
        reference is swapped at once; with ``params.latency_s`` > 0 (and no ``t_apply``)
        the Corrector itself holds the result and swaps the reference at the first call
        with t ≥ t + latency. With an ``executor`` (and a latency) the re-plan is submitted
        there and this returns at once; at t + latency a finished result is applied (and
        recorded in ``history``), an unfinished one is dropped (``late`` += 1) and the old
        reference kept. Returns the re-plan's result when it was computed in this call, None
        otherwise.
        """
        if not self.enabled:
            return None
        xa = np.asarray(x, dtype=float).reshape(4)
        est = self._estimate(xa, t)
        if ctl.stage in ACTIVE_STAGES:
            self._identify(t, xa)
        else:
            self._forget_motion()
        res = self._replan(ctl, t, est, t_apply)
        if ctl.stage in ACTIVE_STAGES:
            self._tau = float(ctl.force(t, xa))   # what the shell holds until the next tick
        return res

    def _replan(self, ctl: TwoStageController, t: float, est: FloatArray,
                t_apply: Optional[float]) -> Optional[RefineResult]:
        p = self.params
        sech = isinstance(ctl.trajectory, SechTrajectory)
        spline = isinstance(ctl.trajectory, (SplineTrajectory, TailSpline))
        if ctl.stage is not Stage.STAGE2 or not (spline or sech):
            self._pending = None   # nothing to re-plan (or a reference of another family)
            return None
        if ctl.plan_t0 != self._t0:   # a new move (or a new plan): start over
            self.history = []
            self._t0 = ctl.plan_t0
            self._next = 0.0
            self._pending = None
            self._submitted = 0
            self._backoff()
            #: s, the planned stage 2 (the cap tail_max_factor is a multiple of it)
            self._planned_tf = float(root(ctl.trajectory).tf)
        tt = t - self._t0
        if self._pending is not None and tt >= self._pending[0] - 1e-9:
            due = self._pending[1]
            self._pending = None
            if isinstance(due, Future):   # computed in the executor
                if not due.done():
                    due.cancel()
                    self.late += 1
                    due = None
                else:
                    due = due.result()
                    if due is not None:
                        self.history.append((self._pending_from, due))
                        if due.tail_refused:
                            self._backoff(self._pending_from)
            if due is not None and due.improved:
                ctl.replace_trajectory(due.trajectory)
        if self._pending is not None:   # one re-plan in flight at a time
            return None
        traj = ctl.trajectory   # the family again: a result applied above may be a tail
        sech = isinstance(traj, SechTrajectory)
        spline = isinstance(traj, (SplineTrajectory, TailSpline))
        if sech:   # (B1, B2, tm, tf) re-plans until the sech horizon, then tails (sech_tail)
            late = traj.tm + p.stop_fraction * (traj.tf - traj.tm)
            if p.sech_tail and tt > late:
                spline = True
        if spline:   # until tail_min_s before the end (a tail re-plan: spline_replan)
            late = traj.tf - p.tail_min_s - self.latency
        if tt < self._next - 1e-9 or tt > late:
            return None
        first = self._submitted == 0
        self._submitted += 1
        free = ('b1', 'b2', 'tm', 'tf') if first else ('b2', 'tf')
        if t_apply is not None:
            ta, hold = t_apply - self._t0, False
        elif self.latency > 0.0:
            ta, hold = tt + self.latency, True
        else:
            ta, hold = None, False
        g = self.gains
        kwargs = dict(max_effort=g.max_effort, period=self.period, t_apply=ta, tol=p.tol,
                      max_iter=p.max_iter, plant=self.plant_model(),
                      effort_limit=self.effort_limit)
        if spline:   # a direct move: its control points after t_apply, or a fresh tail
            refine: Any = replan_direct
            args: tuple = (traj, est.copy(), tt, ctl.q2_goal, self.robot, g.p2, g.d2, g.p1,
                           g.d1, ctl.hold_s)
            kwargs.update(tail_spans=p.tail_spans, tail_above=p.tail_above,
                          tail_min_s=p.tail_min_s,
                          # a sech move's tail only where its reference predicts a miss
                          skip_below=p.tail_above if isinstance(
                              root(traj), SechTrajectory) else 0.0,
                          latest_end=p.tail_max_factor * self._planned_tf)
        else:   # the sech parameters; where they cannot land the plant, a tail of the rest
            refine = replan_sech
            args = (traj, est.copy(), tt, ctl.q2_goal, self.robot, g.p2, g.d2, g.p1, g.d1,
                    ctl.hold_s)
            # the move ends at the end of the hold: aim at the link's state once the hold has
            # stopped the slider (without a hold: at tf, eq. 8)
            kwargs.update(sech=dict(free=free, dt=p.dt_s, at_rest=ctl.hold_s > 0.0),
                          tail_if_above=(p.sech_tail_above if p.sech_tail
                                         and tt >= self._tail_not_before - 1e-9
                                         else math.inf),
                          tail_lands=p.tail_above,
                          tail_spans=p.tail_spans, tail_min_s=p.tail_min_s,
                          latest_end=p.tail_max_factor * self._planned_tf)
        self._next = tt + max(p.replan_period_s, self.latency)
        if hold and self.executor is not None:
            self._pending = (ta, self.executor.submit(refine, *args, **kwargs))
            self._pending_from = tt
            return None
        res = refine(*args, **kwargs)
        if res is None:   # nothing left to re-plan
            return None
        if res.tail_refused:
            self._backoff(tt)
        if hold:
            self._pending = (ta, res)
        elif res.improved:
            ctl.replace_trajectory(res.trajectory)
        self.history.append((tt, res))
        return res
