"""
Re-planning stage 2 from a measured state with the controller's sampling included (issue 7).

The DE planner (:mod:`.de_planner`, cost :mod:`.cost`) integrates only the passive row of
eq. (2) under the ideal continuous stage-2 loop. A real controller holds τ1 over each control
period T (zero-order hold); then q̈1 = f1(x) + g11(x)·τ1 is no longer T̈r + ë but depends on
the whole state (q2, q̇2 through f1, g11, eq. 10), so this module integrates the **full 4-state
closed loop**: the model of eq. (1) (RK4, steps ≤ dt) under the stage-2 law of eq. (21)
evaluated once per control tick and held (or, with ``period = 0``, evaluated inside every RK4
stage: the continuous law). :func:`closed_loop_end_states` is that shooting integrator
(numba, one call for a batch of parameter sets: the plain loop ``_py_loop`` over the single
definitions of eq. 4-7, 9-10 and 21, compiled by :func:`pr_robot_model.jit.kernel`);
:func:`refine_trajectory` solves

    r(p) = [q2(tf) − q2_goal, q̇2(tf)] = 0                                          (eq. 8)

— or rather, by default (``at_rest``), the same two residuals of the link's state *once the
hold has brought the slider to rest at q1d* (:func:`rest_residuals`) — for a chosen subset
of the trajectory's parameters p = (B1, B2, tm, tf) by damped Gauss-Newton (minimum-norm
steps in scaled coordinates, forward-difference Jacobian),
starting from the trajectory being tracked and from the measured state x(t) at trajectory
time t. The new parameters take effect at ``t_apply`` ≥ t (default t): between t and t_apply
the old ones are tracked, so a re-plan can be computed ahead of the instant it is applied.

Units: m, rad, m/s, rad/s, N, s. No ROS import.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import time
from typing import Optional, Sequence

import numpy as np
import numpy.typing as npt
from pr_robot_model.feedback import stage2_tau
from pr_robot_model.jit import kernel
from pr_robot_model.params import RobotParams

from pr_robot_planner.closed_loop import loop_step, UNUSED_REFERENCE
from pr_robot_planner.gauss_newton import solve, Solve
from pr_robot_planner.sech_trajectory import sech_sample, SechTrajectory

FloatArray = npt.NDArray[np.float64]


def rest_residuals(end, q1d: float, q2_goal: float, coupling: float):
    """
    Return r = [q2 − q2_goal, q̇2] (shape (P, 2)) of the link once the slider is at rest at q1d.

    ``end`` (P, 4) are states at tf. The sech reference is not at rest at tf (its last pulse
    leaves |Ṫr(tf)| up to ``planner.max_end_speed`` and Tr(tf) − q1d ≈ B2 sech 9), and the
    hold then stops the slider at q1d; through the passive row of eq. (2), I q̈2 = b sin(q2)
    q̈1, that moves the link: with sin q2 ≈ const over the settle (q2 moves by c·|Δq1| ≈
    1e-4 rad), q̇2 − c sin(q2) q̇1 and q2 − c sin(q2) q1 are conserved, so the link ends with

        q̇2∞ = q̇2(tf) − c sin q2(tf) q̇1(tf),
        q2∞ = q2(tf) + c sin q2(tf) (q1d − q1(tf))   (+ q̇2∞ × the hold's duration),

    c = ``coupling`` (1/m, b / I of the plant simulated). Solving these instead of the state
    at tf keeps the link at rest through the hold (a residual q̇2(tf) alone let case 2 coast
    4.7e-3 rad in the 10 s hold: q̇1(tf) = −4.4e-4 m/s gave q̇2∞ = 4.7e-4 rad/s).
    """
    end = np.asarray(end, dtype=float)
    cs = coupling * np.sin(end[:, 1])
    return np.stack([end[:, 1] + cs * (q1d - end[:, 0]) - q2_goal,
                     end[:, 3] - cs * end[:, 2]], axis=1)


#: Parameter names of a trajectory in the order of the parameter vector p.
PARAM_NAMES = ('b1', 'b2', 'tm', 'tf')


def _py_loop(x_start, t_start, t_apply, old, new, model, plant, gains, period, dt, out):
    """
    Integrate the closed loop for each row of ``new`` from (t_start, x_start) to its tf.

    Per control tick the law of eq. (21) (:func:`pr_robot_model.feedback.stage2_tau`, the
    model parameters) at the tick's start along the sech reference of eq. (4)
    (:func:`pr_robot_planner.sech_trajectory.sech_sample`), then RK4 steps ≤ dt of the plant
    (:func:`pr_robot_planner.closed_loop.loop_step`), the force held (``period`` > 0) or the
    law inside every stage (``period`` = 0). ``out[i]`` = (x(tf), peak, effort).
    """
    law = (model[0], model[1], model[2], model[3])
    sim = (plant[0], plant[1], plant[2], plant[3])
    p2, d2, max_effort = gains[0], gains[1], gains[2]
    held = period > 0.0
    for i in range(new.shape[0]):
        tf = new[i, 4]
        x0, x1, x2, x3 = x_start[0], x_start[1], x_start[2], x_start[3]
        tick = 0
        t = t_start
        peak = 0.0
        effort = 0.0
        while t < tf - 1e-12:
            using_old = t < t_apply - 1e-12
            tr = old if using_old else new[i]
            t_next = t_start + (tick + 1) * period if held else t + dt
            t_next = min(t_next, tf)
            if held and using_old:
                t_next = min(t_next, max(t_apply, t + 1e-12))
            pos, vel, acc = sech_sample(t, tr[0], tr[1], tr[2], tr[3], tr[4])
            tau = stage2_tau(x0, x1, x2, x3, pos, vel, acc, p2, d2, max_effort, law[0], law[1],
                             law[2], law[3])
            if not using_old:   # peak and effort of the new parameters only (the past is fixed)
                peak = max(peak, abs(tau))
                effort += tau * tau * (t_next - t)
            while t < t_next - 1e-12:   # held: the steps of one tick; else one step
                h = min(dt, t_next - t)
                mid = end = UNUSED_REFERENCE
                if not held:
                    mid = sech_sample(t + 0.5 * h, tr[0], tr[1], tr[2], tr[3], tr[4])
                    end = sech_sample(t + h, tr[0], tr[1], tr[2], tr[3], tr[4])
                x0, x1, x2, x3 = loop_step(x0, x1, x2, x3, h, tau, held, mid, end, p2, d2,
                                           max_effort, law, sim)
                t += h
            t = t_next
            tick += 1
        out[i, 0], out[i, 1], out[i, 2], out[i, 3], out[i, 4] = x0, x1, x2, x3, peak
        out[i, 5] = effort


_loop = kernel(_py_loop)


def closed_loop_end_states(x_start, t_start: float, trajectories, robot: RobotParams,
                           p2: float, d2: float, max_effort: float = 0.0,
                           period: float = 1e-3, dt: float = 1e-3,
                           t_apply: Optional[float] = None,
                           current: Optional[Sequence[float]] = None,
                           plant: Optional[RobotParams] = None, with_peak: bool = False,
                           with_effort: bool = False):
    """
    Return the states x(tf) (shape (P, 4)) of the closed stage-2 loop for P trajectories.

    ``x_start`` is the state at trajectory time ``t_start`` (s, a control instant);
    ``trajectories`` rows are (q1d, B1, B2, tm, tf) (m, m, m, s, s). The law of eq. (21) is
    applied once per ``period`` s and held (``period = 0``: inside every RK4 stage); the
    model integrates with steps ≤ ``dt``. Until ``t_apply`` the trajectory ``current``
    (same layout) is tracked instead. ``max_effort`` > 0 saturates τ1 (N). The law uses
    ``robot``; the simulated plant is ``plant`` (default ``robot``), e.g. an identified model.
    With ``with_peak`` returns (states, peak |τ1| (N) at the control instants from
    ``t_apply`` on, i.e. of the new parameters); with ``with_effort`` as well, (states, peak,
    effort Σ τ1² Δt (N² s) over the same ticks, held force; the continuous law: per RK4 step).
    """
    new = np.ascontiguousarray(np.atleast_2d(np.asarray(trajectories, dtype=float)))
    xs = np.ascontiguousarray(np.asarray(x_start, dtype=float).reshape(4))
    if t_apply is None or current is None:
        t_apply, old = t_start, new[0].copy()
    else:
        old = np.ascontiguousarray(np.asarray(current, dtype=float).reshape(5))
    model = np.array([robot.m1, robot.m2, robot.l2, robot.J2], dtype=float)
    plant = robot if plant is None else plant
    plant_a = np.array([plant.m1, plant.m2, plant.l2, plant.J2], dtype=float)
    gains = np.array([p2, d2, max_effort], dtype=float)
    out = np.empty((new.shape[0], 6))
    _loop(xs, float(t_start), float(t_apply), old, new, model, plant_a, gains, float(period),
          float(dt), out)
    if with_effort:
        return out[:, :4], out[:, 4], out[:, 5]
    if with_peak:
        return out[:, :4], out[:, 4]
    return out[:, :4]


@dataclass(frozen=True)
class RefineResult:
    """
    Outcome of :func:`refine_trajectory`.

    ``trajectory`` the new reference (the old one when nothing better was found), ``k`` and
    ``k_before`` the predicted k of eq. (8) (rad + rad/s) with the new and the old parameters,
    ``improved`` whether the trajectory changed, ``iterations``, ``simulations`` (closed-loop
    integrations), ``wall_s`` (s), ``cpu_s`` (s, CPU time of the calling thread: what it
    costs on a core of its own) and ``peak`` the predicted peak |τ1| (N) of the returned
    trajectory from ``t_apply`` to tf; ``tail_refused`` see the field.
    """

    trajectory: SechTrajectory
    k: float
    k_before: float
    improved: bool
    iterations: int
    simulations: int
    wall_s: float
    peak: float = math.nan
    cpu_s: float = math.nan
    #: a tail of the whole rest was computed and refused (it predicted no landing:
    #: :func:`~.spline_replan.replan_sech`)
    tail_refused: bool = False


def refine_trajectory(trajectory: SechTrajectory, x: Sequence[float], t: float,
                      q2_goal: float, robot: RobotParams, p2: float, d2: float,
                      free: Sequence[str] = ('b2', 'tf'), max_effort: float = 0.0,
                      period: float = 1e-3, dt: float = 1e-3, t_apply: Optional[float] = None,
                      tol: float = 1e-6, max_iter: int = 6, max_step: float = 0.3,
                      min_pulse_s: float = 2.0, b_limit: float = 3.0,
                      plant: Optional[RobotParams] = None,
                      effort_limit: float = 0.0, at_rest: bool = True,
                      tf_max: float = math.inf) -> RefineResult:
    """
    Re-plan the trajectory's ``free`` parameters from the measured state ``x`` at time ``t``.

    Solves r = [q2(tf) − q2_goal, q̇2(tf)] = 0 on the sampled full-model loop
    (:func:`closed_loop_end_states`, nominal ``robot``) by Gauss-Newton: minimum-norm steps in
    units of 1 m / 1 s, each at most ``max_step`` long, step halving until |r|₁ drops. The
    new parameters apply from ``t_apply`` (default ``t``). Constraints: tm > ``t_apply``
    when tm is free, pulses ≥ ``min_pulse_s``, tf > t_apply + ``min_pulse_s``·½, |B| ≤
    ``b_limit``, tf ≤ ``tf_max`` when tf changes (the move's cap: under noise the (B2, tf)
    re-plans of a pair lengthened tf by ~1.8 s per re-plan, 18 → 231 s, and the horizon with
    it). Stops when |r|₁ ≤ ``tol``. Never raises for a failed solve: it returns the
    old trajectory with ``improved=False``. ``plant``: the model the shooting simulates
    (default ``robot``; the law always uses ``robot``). ``at_rest`` (default): r is the
    link's state once the hold has stopped the slider at q1d (:func:`rest_residuals`, with
    the coupling of ``plant``), so the link stays at the goal through the hold; False: r at
    tf, as in eq. (8).

    ``effort_limit`` > 0 (N) bounds the predicted peak |τ1| of the new parameters (control
    instants from ``t_apply`` to tf): trials are ranked by their excess over the bound first,
    then by |r|₁ (a reference that already exceeds it is first brought down), and when a
    Gauss-Newton step would cross the bound, the step also solves the linearised
    peak = 0.98 × bound (a weighted extra row). ``peak`` of the result is that prediction
    for the returned trajectory (N).
    """
    t0, cpu0 = time.perf_counter(), time.thread_time()
    idx = np.array([PARAM_NAMES.index(n) for n in free], dtype=int)
    t_apply = float(t if t_apply is None else t_apply)
    cur = np.array([trajectory.q1d, trajectory.b1, trajectory.b2, trajectory.tm,
                    trajectory.tf], dtype=float)
    sims = 0
    limit = float(effort_limit)
    coupling = (robot if plant is None else plant).coupling_gain

    def run(rows):
        nonlocal sims
        sims += len(rows)
        end, peak = closed_loop_end_states(x, t, rows, robot, p2, d2, max_effort, period, dt,
                                           t_apply=t_apply, current=cur, plant=plant,
                                           with_peak=True)
        if at_rest:
            return rest_residuals(end, cur[0], q2_goal, coupling), peak
        return np.stack([end[:, 1] - q2_goal, end[:, 3]], axis=1), peak

    def admissible(p):
        b1, b2, tm, tf = p[1], p[2], p[3], p[4]
        if abs(b1) > b_limit or abs(b2) > b_limit:
            return False
        if tm < min_pulse_s or tf - tm < min_pulse_s:
            return False
        if 'tm' in free and tm <= t_apply and tm != trajectory.tm:
            return False
        if tf > tf_max and tf != trajectory.tf:
            return False
        return tf > t_apply + 0.5 * min_pulse_s

    sol = solve(run, cur, 1 + idx, limit=limit, tol=tol, max_iter=max_iter,
                max_step=max_step, admissible=admissible)
    improved, best_p = sol.improved, sol.p
    new = trajectory
    if improved:
        new = SechTrajectory(q1d=trajectory.q1d, b1=float(best_p[1]), b2=float(best_p[2]),
                             tm=float(best_p[3]), tf=float(best_p[4]))
    return refine_result(new, sol, sims, t0, cpu0)


def refine_result(trajectory, sol: Solve, simulations: int, wall0: float,
                  cpu0: float) -> RefineResult:
    """The :class:`RefineResult` of a :func:`~.gauss_newton.solve` that ends with
    ``trajectory``, timed from ``wall0`` (perf_counter) and ``cpu0`` (thread_time)."""
    return RefineResult(trajectory=trajectory, k=sol.k, k_before=sol.k0,
                        improved=sol.improved, iterations=sol.iterations,
                        simulations=simulations, wall_s=time.perf_counter() - wall0,
                        peak=sol.peak, cpu_s=time.thread_time() - cpu0)


_WARM: list = []


def warm_up() -> float:
    """Compile (or load from numba's cache) the shooting kernel once; return the seconds taken."""
    if _WARM:
        return 0.0
    t0 = time.perf_counter()
    closed_loop_end_states(np.array([0.0, 0.5, 0.0, 0.0]), 0.0, [[0.0, 0.1, 0.1, 3.0, 3.01]],
                           RobotParams(), 1.0, 1.8)
    _WARM.append(True)
    return time.perf_counter() - t0
