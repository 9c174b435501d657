"""
Effort and peak force of a paper-style (sech) plan along its sampled closed loop.

The direct planner reports ∫τ1² dt and max |τ1| of the loop it plans (``direct_planner``);
for the paper's plans (``de_planner.plan_move``) the same two numbers are computed here, so a
PlanMove response carries them for every objective. The loop is the one the controller runs
in stage 2: τ1 of eq. (21) with the drift of eq. (10) cancelled, computed at every control tick
of ``period`` s from the state and held over the tick; the model of eq. (9) integrated by RK4
in steps of at most ``dt``. The arithmetic is the kernel of :mod:`pr_robot_planner.replan`
(its ``_force`` / ``_deriv``), which the DE planner's ``max_effort`` check already uses: the
peak here equals ``replan.closed_loop_end_states(..., with_peak=True)``'s.

Effort E = Σ_k τ1,k² Δt_k (N² s) over the ticks of [0, tf] (the last tick ends at tf); peak
= max_k |τ1,k| (N). No ROS import.
"""

from __future__ import annotations

import math
import time

import numpy as np
from pr_robot_sim.params import RobotParams

from pr_robot_planner import replan


def _py_effort(x_start, traj, model, gains, period, dt, out):
    """Integrate the held-force stage-2 loop along ``traj`` (q1d, B1, B2, tm, tf) to tf."""
    m1, m2, l2, j2 = model[0], model[1], model[2], model[3]
    p2, d2, max_effort = gains[0], gains[1], gains[2]
    tf = traj[4]
    x0, x1, x2, x3 = x_start[0], x_start[1], x_start[2], x_start[3]
    t = 0.0
    tick = 0
    peak = 0.0
    effort = 0.0
    while t < tf - 1e-12:
        t_next = min((tick + 1) * period, tf)
        tau = replan._force(x0, x1, x2, x3, t, traj, m1, m2, l2, j2, p2, d2, max_effort)
        peak = max(peak, abs(tau))
        effort += tau * tau * (t_next - t)
        while t < t_next - 1e-12:
            h = min(dt, t_next - t)
            a1 = replan._deriv(x0, x1, x2, x3, tau, m1, m2, l2, j2)
            y0, y1 = x0 + 0.5 * h * a1[0], x1 + 0.5 * h * a1[1]
            y2, y3 = x2 + 0.5 * h * a1[2], x3 + 0.5 * h * a1[3]
            a2 = replan._deriv(y0, y1, y2, y3, tau, m1, m2, l2, j2)
            y0, y1 = x0 + 0.5 * h * a2[0], x1 + 0.5 * h * a2[1]
            y2, y3 = x2 + 0.5 * h * a2[2], x3 + 0.5 * h * a2[3]
            a3 = replan._deriv(y0, y1, y2, y3, tau, m1, m2, l2, j2)
            y0, y1 = x0 + h * a3[0], x1 + h * a3[1]
            y2, y3 = x2 + h * a3[2], x3 + h * a3[3]
            a4 = replan._deriv(y0, y1, y2, y3, tau, m1, m2, l2, j2)
            x0 += h / 6.0 * (a1[0] + 2.0 * a2[0] + 2.0 * a3[0] + a4[0])
            x1 += h / 6.0 * (a1[1] + 2.0 * a2[1] + 2.0 * a3[1] + a4[1])
            x2 += h / 6.0 * (a1[2] + 2.0 * a2[2] + 2.0 * a3[2] + a4[2])
            x3 += h / 6.0 * (a1[3] + 2.0 * a2[3] + 2.0 * a3[3] + a4[3])
            t += h
        t = t_next
        tick += 1
    out[0], out[1] = effort, peak


if replan.HAVE_NUMBA:
    _effort = replan.numba.njit(cache=True, nogil=True)(_py_effort)
else:  # pragma: no cover
    _effort = _py_effort


def sech_effort(x_start, q1d: float, b1: float, b2: float, tm: float, tf: float,
                robot: RobotParams, p2: float = 1.0, d2: float = 1.8, period: float = 1e-3,
                dt: float = 1e-3, max_effort: float = 0.0) -> tuple[float, float]:
    """
    Return (∫τ1² dt in N² s, max |τ1| in N) of the stage-2 loop along a sech plan (module doc).

    ``x_start`` is the state at the plan's time 0; (q1d, B1, B2, tm, tf) the reference of
    eq. (4)-(5) in m and s; ``p2``, ``d2`` the gains of eq. (21); ``period`` the control tick
    (s, > 0); ``max_effort`` > 0 saturates τ1 (N). (nan, nan) for non-finite input.
    """
    traj = np.array([q1d, b1, b2, tm, tf], dtype=float)
    xs = np.asarray(x_start, dtype=float).reshape(4)
    if not (np.all(np.isfinite(traj)) and np.all(np.isfinite(xs)) and period > 0.0
            and dt > 0.0 and tf > 0.0):
        return math.nan, math.nan
    model = np.array([robot.m1, robot.m2, robot.l2, robot.J2], dtype=float)
    out = np.zeros(2)
    _effort(np.ascontiguousarray(xs), traj, model, np.array([p2, d2, max_effort]),
            float(period), float(dt), out)
    return float(out[0]), float(out[1])


def warm_up() -> float:
    """Compile (or load from numba's cache) the kernel; return the seconds it took."""
    t0 = time.perf_counter()
    sech_effort((0.0, 0.5, 0.0, 0.0), 0.0, 0.1, -0.1, 1.0, 2.0, RobotParams())
    return time.perf_counter() - t0
