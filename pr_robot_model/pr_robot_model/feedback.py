"""
The two control laws of the paper as scalar functions, eq. (13) and (21).

Both laws cancel the drift of the slider's row of eq. (9)-(10), q̈1 = f1(x) + g11(x)·τ1, and
impose a chosen slider acceleration u exactly (partial feedback linearisation):

    τ1 = (u − f1) / g11                                        (:func:`pfl_force`)
    stage 1 (eq. 13):  u = −P1 (q1 − q1d) − D1 q̇1              (:func:`stage1_tau`)
    stage 2 (eq. 21):  u = T̈r − P2 (q1 − Tr) − D2 (q̇1 − Ṫr)   (:func:`stage2_tau`)

(the signs of eq. 21 as fixed in :mod:`pr_robot_control.laws`), then τ1 is clipped to
±max_effort (:func:`saturate`, 0 = no bound). These are the one definition of the laws:
:mod:`pr_robot_control.laws` (the controller, the offline runs) calls them with its gain
schema, and the planners' compiled kernels (:mod:`pr_robot_model.jit`) predict the closed
loop with the same functions. They live in the model package because the planner, which
does not depend on the controller package, needs them too.

Units: m, rad, m/s, rad/s, N; gains P in 1/s², D in 1/s; parameters as in
:func:`pr_robot_model.dynamics.drift_gain`. No ROS import, no numba.
"""

from __future__ import annotations

from pr_robot_model.dynamics import drift_gain


def saturate(tau1: float, max_effort: float) -> float:
    """Return tau1 (N) clipped to [−max_effort, max_effort]; ``max_effort = 0`` disables it."""
    if max_effort > 0.0:
        return min(max(tau1, -max_effort), max_effort)
    return tau1


def pfl_force(u: float, q2: float, dq2: float, m1: float, m2: float, l2: float,
              j2: float) -> float:
    """Return τ1 = (u − f1) / g11 (N): the force that makes q̈1 = u (m/s²), eq. (10) cancelled."""
    f1, _, g11, _ = drift_gain(q2, dq2, m1, m2, l2, j2)
    return (u - f1) / g11


def stage1_tau(q1: float, q2: float, dq1: float, dq2: float, q1d: float, p1: float,
               d1: float, max_effort: float, m1: float, m2: float, l2: float,
               j2: float) -> float:
    """
    Return the stage-1 force τ1 (N) of eq. (13): PD on q1 towards ``q1d`` (m), drift cancelled.

    The error e = q1 − q1d then obeys ë + D1 ė + P1 e = 0 (while ``max_effort`` does not bind).
    """
    u = -p1 * (q1 - q1d) - d1 * dq1
    return saturate(pfl_force(u, q2, dq2, m1, m2, l2, j2), max_effort)


def stage2_tau(q1: float, q2: float, dq1: float, dq2: float, pos: float, vel: float,
               acc: float, p2: float, d2: float, max_effort: float, m1: float, m2: float,
               l2: float, j2: float) -> float:
    """
    Return the stage-2 force τ1 (N) of eq. (21) tracking (Tr, Ṫr, T̈r) = (pos, vel, acc).

    The commanded slider acceleration is T̈r − P2 (q1 − Tr) − D2 (q̇1 − Ṫr), so the tracking
    error e = q1 − Tr obeys ë + D2 ė + P2 e = 0 (while ``max_effort`` does not bind).
    """
    u = acc - p2 * (q1 - pos) - d2 * (dq1 - vel)
    return saturate(pfl_force(u, q2, dq2, m1, m2, l2, j2), max_effort)
