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
  tm + ``stop_fraction``·(tf − tm): (B2, tf), from the state measured at that tick.

The new reference replaces the old on the same clock (:meth:`TwoStageController.replace_
trajectory`). Mode ``paper`` does nothing (the paper's open loop, reproducible).

For a shell (the controller node or :mod:`pr_robot_control.offline`): build the controller
with ``corrected_gains(gains, params)`` (the stage-1 exit tolerance of the mode), build one
``Corrector(robot, gains, params)`` and call ``corrector.step(core, t, x)`` once per control
tick right after ``core.update(t, x)`` (and after accepting a plan), before computing the
force. It returns the :class:`~pr_robot_planner.replan.RefineResult` of a re-plan or None.
The computation is synchronous; its time is in ``bench/README.md`` (a shell with a tighter
cycle can pass ``t_apply`` = a later tick: see :meth:`Corrector.step`).

Model error: the passive row of eq. (2), q̈2 = c·sin(q2)·q̈1, holds for the real plant with
its true c = m2 l2 / (m2 l2² + J2). With ``identify_coupling`` the corrector fits c by least
squares to the measured velocity increments of every control tick since the start of the move
(Δq̇2 ≈ c·sin(q2)·Δq̇1) and the re-plans simulate a plant whose J2 gives that c; the control
law keeps the nominal model throughout (the plant's error is not told to the controller).

Noise: with ``filter_gain`` < 1 the positions used for re-planning come from a fixed-gain
filter (predict with the measured velocities over the control period, blend in the measured
positions by ``filter_gain``); the law itself uses the raw measurement.

Units SI; no ROS import. Keys ``correction.<field>`` of the ``pr_controller`` section.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math
import os
from typing import Optional

import numpy as np
import numpy.typing as npt
from pr_robot_planner.replan import RefineResult, refine_trajectory, warm_up
from pr_robot_sim.params import RobotParams, from_section, load_section

from pr_robot_control.laws import ControlGains, SECTION
from pr_robot_control.stages import ACTIVE_STAGES, Stage, TwoStageController

FloatArray = npt.NDArray[np.float64]
MODES = ('paper', 'corrected')


@dataclass(frozen=True)
class CorrectionParams:
    """Settings of the stage-2 correction; YAML keys ``correction.<field>`` (SI units)."""

    mode: str = field(default='paper', metadata={
        'doc': "'paper' (open loop, as published) or 'corrected' (receding-horizon re-plans)"})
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
    filter_gain: float = field(default=1.0, metadata={
        'doc': 'blend of the measured positions per control tick in the re-plan state '
               '(1: raw measurement)', 'range': (1e-4, 1.0)})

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
    ``history`` lists (trajectory time s, RefineResult) of every re-plan of the current move.
    """

    def __init__(self, robot: RobotParams, gains: ControlGains, params: CorrectionParams,
                 period: Optional[float] = None) -> None:
        self.robot = robot
        self.gains = gains
        self.params = params
        self.period = float(params.control_period_s if period is None else period)
        if self.enabled:
            warm_up()   # the kernel's JIT (seconds in a fresh process) not in the first re-plan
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
        self._est: Optional[FloatArray] = None
        self._prev: Optional[FloatArray] = None
        self._sab = 0.0
        self._saa = 0.0

    def coupling_estimate(self) -> float:
        """Return the identified c (1/m), the nominal one until enough motion was seen."""
        nominal = self.robot.coupling_gain
        if self._saa <= 1e-12:
            return nominal
        c = self._sab / self._saa
        return c if 0.5 * nominal < c < 2.0 * nominal else nominal

    def plant_model(self) -> RobotParams:
        """Return the model the re-plans simulate: nominal, J2 set to give the identified c."""
        if not self.params.identify_coupling:
            return self.robot
        r = self.robot
        ml = r.m2 * r.l2
        j2 = ml / self.coupling_estimate() - ml * r.l2
        return replace(r, J2=j2) if j2 > 0.0 else r

    def _identify(self, x: FloatArray) -> None:
        prev, self._prev = self._prev, x.copy()
        if prev is None:
            return
        a = math.sin(0.5 * (prev[1] + x[1])) * (x[2] - prev[2])
        self._sab += a * (x[3] - prev[3])
        self._saa += a * a

    def _estimate(self, x: FloatArray) -> FloatArray:
        x = np.asarray(x, dtype=float).reshape(4)
        g = self.params.filter_gain
        if g >= 1.0 or self._est is None:
            self._est = x.copy()
            return self._est
        pred = self._est.copy()
        pred[0] += self.period * x[2]   # predict positions with the measured velocities
        pred[1] += self.period * x[3]
        pred[2:] = x[2:]
        pred[:2] += g * (x[:2] - pred[:2])
        self._est = pred
        return pred

    def step(self, ctl: TwoStageController, t: float, x: FloatArray,
             t_apply: Optional[float] = None) -> Optional[RefineResult]:
        """
        Re-plan if one is due at time ``t`` (s, caller's clock) with the measured ``x``.

        Call once per control tick after ``ctl.update``. ``t_apply`` (s, caller's clock,
        ≥ t) applies the new parameters from a later tick (the plan then also predicts the
        state meanwhile). Returns the re-plan's result, None when none was due.
        """
        if not self.enabled:
            return None
        est = self._estimate(x)
        if ctl.stage in ACTIVE_STAGES:
            self._identify(np.asarray(x, dtype=float).reshape(4))
        else:
            self._prev = None
            self._sab = self._saa = 0.0
        if ctl.stage is not Stage.STAGE2 or ctl.trajectory is None:
            return None
        if ctl.plan_t0 != self._t0:   # a new move (or a new plan): start over
            self.history = []
            self._t0 = ctl.plan_t0
            self._next = 0.0
        tt = t - self._t0
        traj = ctl.trajectory
        if tt < self._next - 1e-9 or tt > traj.tm + self.params.stop_fraction * (traj.tf
                                                                                 - traj.tm):
            return None
        first = not self.history
        free = ('b1', 'b2', 'tm', 'tf') if first else ('b2', 'tf')
        ta = None if t_apply is None else t_apply - self._t0
        res = refine_trajectory(traj, est, tt, ctl.q2_goal, self.robot, self.gains.p2,
                                self.gains.d2, free=free, max_effort=self.gains.max_effort,
                                period=self.period, dt=self.params.dt_s, t_apply=ta,
                                tol=self.params.tol, max_iter=self.params.max_iter,
                                plant=self.plant_model())
        if res.improved:
            ctl.replace_trajectory(res.trajectory)
        self.history.append((tt, res))
        self._next = tt + self.params.replan_period_s
        return res
