"""
Dynamics of the planar prismatic-rotational (PR) underactuated robot, eq. (1)-(3), (9)-(10).

System state / input / parameters
---------------------------------
x = [q1, q2, q1_dot, q2_dot] in m, rad, m/s, rad/s (index constants ``Q1, Q2, DQ1, DQ2``).
q1 is the slider position along the slide axis; q2 is the angle of link 2 **measured from the
slide axis** (q2 = 0: link 2 points along +q1). Input tau1 in N acts on the slider; the revolute
joint is passive (tau2 = 0). Horizontal plane, no gravity. Parameters: :class:`RobotParams`.

Derivation (Lagrange). The link-2 centre of mass is at (q1 + l2 cos q2, l2 sin q2), so the
kinetic energy is T = ½ (m1+m2) q̇1² − m2 l2 sin(q2) q̇1 q̇2 + ½ (m2 l2² + J2) q̇2², which gives

    M(q) = [[m1 + m2,         −m2 l2 sin q2],
            [−m2 l2 sin q2,   m2 l2² + J2  ]]                       (eq. 1)
    H(q, q̇) = [−m2 l2 cos(q2) q̇2², 0]ᵀ

and the passive row, the underactuated constraint of eq. (2):

    −m2 l2 sin(q2) q̈1 + (m2 l2² + J2) q̈2 = 0  ⇒  q̈2 = m2 l2 sin(q2) q̈1 / (m2 l2² + J2).

With f = −M⁻¹H and g = M⁻¹[1, 0]ᵀ (eq. 9-10): ẋ = [q̇1, q̇2, f1 + g11 τ1, f2 + g21 τ1].

Eq. (10) and (9) are written once, as functions of plain floats: :func:`drift_gain` and
:func:`derivative`. The array-and-``RobotParams`` forms (:func:`drift_and_gain`,
:func:`state_derivative`), :func:`rk4_step`, the control laws and the planners' compiled
kernels (:mod:`pr_robot_model.jit`) all call those two.
"""

from __future__ import annotations

from collections.abc import Callable
import math
from typing import Union

import numpy as np
import numpy.typing as npt

from pr_robot_model.params import RobotParams

FloatArray = npt.NDArray[np.float64]
Q1, Q2, DQ1, DQ2 = range(4)

#: A force is either a constant tau1 (N) held over the step, or a law u(t, x) -> tau1.
Force = Union[float, Callable[[float, FloatArray], float]]


def mass_matrix(q2: float, p: RobotParams) -> FloatArray:
    """Return M(q) of eq. (1), 2x2 (it depends on q2 only)."""
    c = -p.m2 * p.l2 * math.sin(q2)
    return np.array([[p.m1 + p.m2, c], [c, p.passive_inertia]])


def bias_forces(x: FloatArray, p: RobotParams) -> FloatArray:
    """Return H(q, q̇) of eq. (1): centrifugal/Coriolis terms [−m2 l2 cos(q2) q̇2², 0] (N, N m)."""
    return np.array([-p.m2 * p.l2 * math.cos(x[Q2]) * x[DQ2] ** 2, 0.0])


def drift_gain(q2: float, dq2: float, m1: float, m2: float, l2: float,
               j2: float) -> tuple[float, float, float, float]:
    """
    Return (f1, f2, g11, g21) of eq. (10): [f1, f2] = −M⁻¹H, [g11, g21] = M⁻¹[1, 0]ᵀ.

    From q2 (rad), q̇2 (rad/s) and the parameters of Table 2: m1, m2 (kg), l2 (m), J2 (kg m²).
    f1 in m/s², f2 in rad/s², g11 in 1/kg, g21 in rad/(s² N). g11 > 0 always (M is positive
    definite), so the laws of eq. (13) and (21) never divide by zero. The one definition of
    eq. (10): :func:`drift_and_gain`, :func:`derivative` and the planners' compiled kernels
    (:mod:`pr_robot_model.jit`) all call it.
    """
    s, c = math.sin(q2), math.cos(q2)
    inertia = m2 * l2 ** 2 + j2                 # RobotParams.passive_inertia
    ml = m2 * l2
    det = (m1 + m2) * inertia - (ml * s) ** 2
    centrifugal = ml * c * dq2 ** 2             # −H1
    return (inertia * centrifugal / det, ml * s * centrifugal / det,
            inertia / det, ml * s / det)


def drift_and_gain(x: FloatArray, p: RobotParams) -> tuple[float, float, float, float]:
    """Return (f1, f2, g11, g21) of eq. (10) at the state ``x`` (:func:`drift_gain`)."""
    return drift_gain(x[Q2], x[DQ2], p.m1, p.m2, p.l2, p.J2)


def derivative(q2: float, dq1: float, dq2: float, tau1: float, m1: float, m2: float,
               l2: float, j2: float) -> tuple[float, float, float, float]:
    """
    Return ẋ = f(x) + g(x) τ1 of eq. (9) as four floats (m/s, rad/s, m/s², rad/s²).

    The scalar form of :func:`state_derivative` (q1 does not enter); parameters as in
    :func:`drift_gain`. :func:`rk4_step` and the planners' kernels integrate it.
    """
    f1, f2, g11, g21 = drift_gain(q2, dq2, m1, m2, l2, j2)
    return dq1, dq2, f1 + g11 * tau1, f2 + g21 * tau1


def state_derivative(x: FloatArray, tau1: float, p: RobotParams) -> FloatArray:
    """Return ẋ = f(x) + g(x) τ1 of eq. (9) for the state x and slider force tau1 (N)."""
    return np.array(derivative(x[Q2], x[DQ1], x[DQ2], tau1, p.m1, p.m2, p.l2, p.J2))


def passive_coupling(q2: float, q1_ddot: float, p: RobotParams) -> float:
    """Return q̈2 (rad/s²) = m2 l2 sin(q2) q̈1 / (m2 l2² + J2), the passive row of eq. (2)-(3)."""
    return p.coupling_gain * math.sin(q2) * q1_ddot


def passive_row_residual(x: FloatArray, x_dot: FloatArray, p: RobotParams) -> float:
    """Return −m2 l2 sin(q2) q̈1 + (m2 l2² + J2) q̈2 (N m); zero along any true motion (eq. 2)."""
    return -p.m2 * p.l2 * math.sin(x[Q2]) * x_dot[DQ1] + p.passive_inertia * x_dot[DQ2]


def kinetic_energy(x: FloatArray, p: RobotParams) -> float:
    """Return T = ½ q̇ᵀ M(q) q̇ in J (conserved when tau1 = 0; dT/dt = tau1·q̇1)."""
    qd = np.array([x[DQ1], x[DQ2]])
    return 0.5 * float(qd @ mass_matrix(x[Q2], p) @ qd)


def slide_momentum(x: FloatArray, p: RobotParams) -> float:
    """Return p1 = ∂T/∂q̇1 = (m1+m2) q̇1 − m2 l2 sin(q2) q̇2 in kg m/s (conserved when tau1 = 0)."""
    return (p.m1 + p.m2) * x[DQ1] - p.m2 * p.l2 * math.sin(x[Q2]) * x[DQ2]


def actuator_force(tau1: float, p: RobotParams) -> float:
    """
    The force (N) the slider drive applies for a commanded ``tau1``: clipped to
    ±``p.max_force_n``, the actuator limit (issue 16). The one definition of the plant's
    saturation: pr_sim applies it to every held command, the offline plant
    (:func:`pr_robot_control.offline.simulate`) to every force it integrates.
    """
    limit = p.max_force_n
    return min(max(tau1, -limit), limit)


def rk4_step(x: FloatArray, t: float, dt: float, force: Force, p: RobotParams) -> FloatArray:
    """
    Advance the state by one classical Runge-Kutta step of ``dt`` seconds from time ``t``.

    ``force`` is either a number (tau1 held constant over the step: a sampled controller, zero-
    order hold) or a law ``u(t, x) -> tau1`` evaluated at every RK stage (the control law acting
    continuously, as the paper's Simulink model does). This is the one integrator step that
    every simulation of the suite uses (offline, simulator node, tests). Scalar arithmetic
    (a 4-state step is dominated by per-call overhead, not by flops).
    """
    law = force if callable(force) else None
    tau = 0.0 if law is not None else float(force)
    x0, x1, x2, x3 = (float(v) for v in x)
    m1, m2, l2, j2 = p.m1, p.m2, p.l2, p.J2
    h2 = 0.5 * dt
    if law is not None:
        tau = law(t, np.array((x0, x1, x2, x3)))
    a0, a1, a2, a3 = derivative(x1, x2, x3, tau, m1, m2, l2, j2)
    y0, y1, y2, y3 = x0 + h2 * a0, x1 + h2 * a1, x2 + h2 * a2, x3 + h2 * a3
    if law is not None:
        tau = law(t + h2, np.array((y0, y1, y2, y3)))
    b0, b1, b2, b3 = derivative(y1, y2, y3, tau, m1, m2, l2, j2)
    y0, y1, y2, y3 = x0 + h2 * b0, x1 + h2 * b1, x2 + h2 * b2, x3 + h2 * b3
    if law is not None:
        tau = law(t + h2, np.array((y0, y1, y2, y3)))
    c0, c1, c2, c3 = derivative(y1, y2, y3, tau, m1, m2, l2, j2)
    y0, y1, y2, y3 = x0 + dt * c0, x1 + dt * c1, x2 + dt * c2, x3 + dt * c3
    if law is not None:
        tau = law(t + dt, np.array((y0, y1, y2, y3)))
    d0, d1, d2, d3 = derivative(y1, y2, y3, tau, m1, m2, l2, j2)
    k = dt / 6.0
    return np.array((x0 + k * (a0 + 2.0 * b0 + 2.0 * c0 + d0),
                     x1 + k * (a1 + 2.0 * b1 + 2.0 * c1 + d1),
                     x2 + k * (a2 + 2.0 * b2 + 2.0 * c2 + d2),
                     x3 + k * (a3 + 2.0 * b3 + 2.0 * c3 + d3)))
