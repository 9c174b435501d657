"""
Re-planning a direct move's B-spline reference from a measured state (issue 13).

A direct plan (:mod:`.direct_planner`) is a clamped quintic B-spline slider reference Tr(t)
(:mod:`.spline_trajectory`) tracked by the stage-2 law of eq. (21); q2 is open loop: the plan
predicts it with the nominal model. :func:`refine_spline` closes the loop on a receding
horizon, as :func:`pr_robot_planner.replan.refine_trajectory` does for the sech family: from
the state x measured at trajectory time t, it solves

    r(c) = [q2(tf + hold) − q2_goal, q̇2(tf + hold)] = 0

by minimum-norm Gauss-Newton over the interior control points c_i whose basis function
begins at or after ``t_apply`` (knot i ≥ t_apply / tf, :func:`~.spline_trajectory.
support_start`). Those points do not change Tr or its first four derivatives before
t_apply, so the swap is continuous and the past is untouched; q1's end conditions are built
into the family. The residual is taken at the **end of the hold** (the instant a move is
judged, issue 13): the shooting runs the sampled stage-2 loop to tf (τ1 of eq. 21 per control
tick, held, saturated at the controller's bound) and then the hold law of eq. (13) at q1d for
``hold_s`` (RK4 steps ≤ ``hold_dt`` s, law inside the steps: the hold's force is smooth), so
the slider's own settling after tf — which moves the link through eq. (2) — is part of the
prediction. The model the law uses is ``robot``; the simulated plant ``plant`` (e.g. the
identified one of :class:`pr_robot_control.correction.Corrector`).

Force bound ``effort_limit`` (N): the shooting records the law's unsaturated demand; when a
step would take its peak over 0.98 × the bound the step also solves the linearised
peak = 0.98 × bound (a weighted row, as in :func:`~.replan.refine_trajectory`). Where the
controller saturates (``max_effort`` > 0) the applied force never exceeds the bound, so
trials are ranked by |r|₁ (a landing that saturates briefly is accepted); without it, by the
excess over the bound first.

Units: m, rad, m/s, rad/s, N, s. No ROS import.
"""

from __future__ import annotations

import math
import time
from typing import Optional, Sequence

import numpy as np
import numpy.typing as npt
from pr_robot_model.feedback import saturate, stage2_tau
from pr_robot_model.jit import kernel
from pr_robot_model.params import RobotParams

from pr_robot_planner.closed_loop import loop_step, UNUSED_REFERENCE
from pr_robot_planner.gauss_newton import solve
from pr_robot_planner.replan import refine_result, RefineResult
from pr_robot_planner.spline_trajectory import (
    CLAMPED, span_basis, spline_sample, SplineTrajectory, support_start)

FloatArray = npt.NDArray[np.float64]


def _py_shoot(coefs, tf, q1s, q1d, x_start, t_start, law, plant, gains, period, hold_s,
              hold_dt, out):
    """
    Integrate the loop for each coefficient set ``coefs[v]`` from (t_start, x_start).

    Stage 2 to tf: per control tick of ``period`` s the law of eq. (21) along the spline
    (:func:`~.spline_trajectory.spline_sample`), saturated at gains[4] (0: none) and held
    over the tick. Then the hold to tf + ``hold_s``: eq. (13) at q1d with (P1, D1) = gains[2:4]
    — eq. (21) with the constant reference (q1d, 0, 0) — inside RK4 steps ≤ ``hold_dt``.
    ``out[v]`` = (x(tf), x(tf + hold_s), peak unsaturated |τ1| from t_start on).
    """
    p2, d2, p1, d1, bound = gains[0], gains[1], gains[2], gains[3], gains[4]
    still = (q1d, 0.0, 0.0)
    for v in range(coefs.shape[0]):
        coef = coefs[v]
        x0, x1, x2, x3 = x_start[0], x_start[1], x_start[2], x_start[3]
        t = t_start
        tick = 0
        peak = 0.0
        while t < tf - 1e-12:
            t_next = min(t_start + (tick + 1) * period, tf)
            pos, vel, acc = spline_sample(coef, tf, q1s, q1d, t)
            demand = stage2_tau(x0, x1, x2, x3, pos, vel, acc, p2, d2, 0.0, law[0], law[1],
                                law[2], law[3])
            peak = max(peak, abs(demand))
            tau = saturate(demand, bound)
            x0, x1, x2, x3 = loop_step(x0, x1, x2, x3, t_next - t, tau, True,
                                       UNUSED_REFERENCE, UNUSED_REFERENCE, p2, d2, bound,
                                       law, plant)
            t = t_next
            tick += 1
        out[v, 0], out[v, 1], out[v, 2], out[v, 3] = x0, x1, x2, x3
        n = max(1, int(math.ceil(hold_s / hold_dt - 1e-9))) if hold_s > 0.0 else 0
        h = hold_s / n if n > 0 else 0.0
        for _k in range(n):
            tau = stage2_tau(x0, x1, x2, x3, q1d, 0.0, 0.0, p1, d1, bound, law[0], law[1],
                             law[2], law[3])
            x0, x1, x2, x3 = loop_step(x0, x1, x2, x3, h, tau, False, still, still, p1, d1,
                                       bound, law, plant)
        out[v, 4], out[v, 5], out[v, 6], out[v, 7] = x0, x1, x2, x3
        out[v, 8] = peak


_shoot = kernel(_py_shoot)


def _params(robot: RobotParams) -> FloatArray:
    return np.array([robot.m1, robot.m2, robot.l2, robot.J2], dtype=float)


def shoot_spline(reference: SplineTrajectory, x_start, t_start: float, free_values,
                 free_index, robot: RobotParams, p2: float, d2: float, p1: float, d1: float,
                 max_effort: float = 0.0, period: float = 1e-3, hold_s: float = 0.0,
                 hold_dt: float = 1e-2, plant: Optional[RobotParams] = None) -> FloatArray:
    """
    Return (P, 9) rows (x(tf), x(tf + hold_s), peak demand N) for P variants of ``reference``.

    Variant v sets the free control points at positions ``free_index`` (into
    ``reference.free``) to ``free_values[v]`` (m). ``x_start`` is the state at trajectory
    time ``t_start`` (s, a control instant); the rest as in :func:`_py_shoot`.
    """
    values = np.atleast_2d(np.asarray(free_values, dtype=float))
    base = np.array(reference.free, dtype=float)
    idx = np.asarray(free_index, dtype=int)
    controls = np.repeat(base[None, :], values.shape[0], axis=0)
    controls[:, idx] = values
    basis = span_basis(reference.spans)[CLAMPED:CLAMPED + base.size]
    fixed = reference.coefficients - np.tensordot(base, basis, axes=1)
    coefs = np.ascontiguousarray(fixed[None] + np.tensordot(controls, basis, axes=1))
    out = np.empty((values.shape[0], 9))
    plant = robot if plant is None else plant
    gains = np.array([p2, d2, p1, d1, max_effort], dtype=float)
    period = float(period) if period > 0.0 else 1e-3
    _shoot(coefs, float(reference.tf), float(reference.q1s), float(reference.q1d),
           np.ascontiguousarray(np.asarray(x_start, dtype=float).reshape(4)), float(t_start),
           _params(robot), _params(plant), gains, period, float(hold_s), float(hold_dt), out)
    return out


def free_points(reference: SplineTrajectory, t_apply: float) -> FloatArray:
    """Indices into ``reference.free`` of the points whose support begins at or after
    ``t_apply`` (s): the ones a re-plan applied then may change."""
    spans = reference.spans
    u = float(t_apply) / reference.tf
    return np.array([k for k in range(spans - 1)
                     if support_start(k + CLAMPED, spans) >= u - 1e-12], dtype=int)


def replan_horizon(reference: SplineTrajectory, min_free: int = 2) -> float:
    """Latest trajectory time (s) with at least ``min_free`` re-plannable control points."""
    spans = reference.spans
    starts = sorted((support_start(k + CLAMPED, spans) for k in range(spans - 1)),
                    reverse=True)
    if len(starts) < min_free:
        return -math.inf
    return starts[min_free - 1] * reference.tf


def refine_spline(reference: SplineTrajectory, x: Sequence[float], t: float, q2_goal: float,
                  robot: RobotParams, p2: float, d2: float, p1: float, d1: float,
                  hold_s: float, max_effort: float = 0.0, period: float = 1e-3,
                  t_apply: Optional[float] = None, tol: float = 1e-6, max_iter: int = 6,
                  max_step: float = 0.2, plant: Optional[RobotParams] = None,
                  effort_limit: float = 0.0, hold_dt: float = 1e-2) -> RefineResult:
    """
    Re-plan the control points of ``reference`` that act after ``t_apply`` (module doc).

    ``x`` is the measured (or filtered) state at trajectory time ``t`` (s); the new points
    apply from ``t_apply`` (default ``t``; until then the reference is the same anyway).
    Minimum-norm Gauss-Newton steps (at most ``max_step`` m per point, halved until |r|₁
    drops), stop at |r|₁ ≤ ``tol``. Never raises for a failed solve: returns the old
    reference with ``improved=False``. ``peak`` of the result is the predicted peak demand
    (N) from t on.
    """
    t0, cpu0 = time.perf_counter(), time.thread_time()
    t_apply = float(t if t_apply is None else t_apply)
    idx = free_points(reference, t_apply)
    limit = float(effort_limit or max_effort)
    ranked_by_excess = limit > 0.0 and not max_effort > 0.0
    sims = 0

    def run(rows):
        nonlocal sims
        sims += len(rows)
        out = shoot_spline(reference, x, t, rows, idx, robot, p2, d2, p1, d1, max_effort,
                           period, hold_s, hold_dt, plant)
        return np.stack([out[:, 5] - q2_goal, out[:, 7]], axis=1), out[:, 8]

    p = np.array(reference.free, dtype=float)[idx]
    sol = solve(run, p, np.arange(idx.size), limit=limit, ranked_by_excess=ranked_by_excess,
                tol=tol, max_iter=max_iter, max_step=max_step,
                step_size=lambda step: float(np.max(np.abs(step))))
    improved, best_p = sol.improved, sol.p
    new = reference
    if improved:
        free = np.array(reference.free, dtype=float)
        free[idx] = best_p
        new = SplineTrajectory(reference.q1s, reference.q1d, reference.tf,
                               tuple(float(c) for c in free))
    return refine_result(new, sol, sims, t0, cpu0)


_WARM: list = []


def warm_up() -> float:
    """Compile (or load from numba's cache) the shooting kernel once; return the seconds."""
    if _WARM:
        return 0.0
    t0 = time.perf_counter()
    ref = SplineTrajectory(0.0, 0.1, 1.0, (0.02, 0.05, 0.08))
    shoot_spline(ref, [0.0, 0.5, 0.0, 0.0], 0.0, [ref.free], [0, 1, 2], RobotParams(),
                 1.0, 1.8, 1.0, 1.8, 2.0, 1e-3, 0.1)
    _WARM.append(True)
    return time.perf_counter() - t0
