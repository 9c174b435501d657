"""
Effort and peak force of a paper-style (sech) plan along its sampled closed loop.

The direct planner reports ∫τ1² dt and max |τ1| of the loop it plans (``direct_planner``);
for the paper's plans (``de_planner.plan_move``) the same two numbers are computed here, so a
PlanMove response carries them for every objective. The loop is the one the controller runs
in stage 2: τ1 of eq. (21) with the drift of eq. (10) cancelled, computed at every control tick
of ``period`` s from the state and held over the tick; the model of eq. (9) integrated by RK4
in steps of at most ``dt``. The loop is :func:`pr_robot_planner.replan.closed_loop_end_states` (the kernel the DE
planner's ``max_effort`` check and the re-plans already use), which sums the effort too.

Effort E = Σ_k τ1,k² Δt_k (N² s) over the ticks of [0, tf] (the last tick ends at tf); peak
= max_k |τ1,k| (N). No ROS import.
"""

from __future__ import annotations

import math
import time

import numpy as np
from pr_robot_model.params import RobotParams

from pr_robot_planner import replan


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
    _, peak, effort = replan.closed_loop_end_states(xs, 0.0, traj, robot, p2, d2, max_effort,
                                                    period=period, dt=dt, with_effort=True)
    return float(effort[0]), float(peak[0])


def warm_up() -> float:
    """Compile (or load from numba's cache) the kernel; return the seconds it took."""
    t0 = time.perf_counter()
    sech_effort((0.0, 0.5, 0.0, 0.0), 0.0, 0.1, -0.1, 1.0, 2.0, RobotParams())
    return time.perf_counter() - t0
