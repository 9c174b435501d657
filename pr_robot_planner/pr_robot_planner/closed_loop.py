"""
One RK4 step of the stage-2 closed loop: the step the planners' shooting kernels share.

The plant is the model of eq. (9) (:func:`pr_robot_model.dynamics.derivative`), the force the
law of eq. (21) (:func:`pr_robot_model.feedback.stage2_tau`) applied either continuously
(evaluated at every RK4 stage) or held over the step (zero-order hold, the sampled
controller). Plain Python on floats: :mod:`.replan` and :mod:`.direct_planner` call it from
their loops, which :func:`pr_robot_model.jit.kernel` compiles together with it. The
simulations' own integrator is :func:`pr_robot_model.dynamics.rk4_step`; the unit tests check
these kernels against it. Units: m, rad, m/s, rad/s, N, s. No ROS import.
"""

from __future__ import annotations

from pr_robot_model.dynamics import derivative
from pr_robot_model.feedback import stage2_tau

#: The reference passed for the stages of a held step (not read).
UNUSED_REFERENCE = (0.0, 0.0, 0.0)


def loop_step(x0, x1, x2, x3, h, tau, held, mid, end, p2, d2, max_effort, law, plant):
    """
    Return the state (4 floats) one RK4 step of ``h`` s after the state (x0, x1, x2, x3).

    ``tau`` (N) is the force at the step's start. ``held``: it acts over the whole step; else
    the law of eq. (21) (gains ``p2``, ``d2``, bound ``max_effort``, model parameters
    ``law`` = (m1, m2, l2, J2)) is evaluated at the other three stages, tracking the
    reference ``mid`` = (Tr, Ṫr, T̈r) at the step's middle and ``end`` at its end. ``plant`` =
    (m1, m2, l2, J2) are the parameters of the integrated model (kg, kg, m, kg m²).
    """
    m1, m2, l2, j2 = plant
    n1, n2, n3, n4 = law
    y0, y1, y2, y3 = x0, x1, x2, x3   # the state at which each stage is taken
    s0 = s1 = s2 = s3 = 0.0           # k1 + 2 k2 + 2 k3 + k4
    for stage in range(4):            # k1 at the start, k2 and k3 at the middle, k4 at the end
        if stage > 0 and not held:
            ref = mid if stage < 3 else end
            tau = stage2_tau(y0, y1, y2, y3, ref[0], ref[1], ref[2], p2, d2, max_effort,
                             n1, n2, n3, n4)
        k0, k1, k2, k3 = derivative(y1, y2, y3, tau, m1, m2, l2, j2)
        weight = 2.0 if stage == 1 or stage == 2 else 1.0
        s0, s1, s2, s3 = s0 + weight * k0, s1 + weight * k1, s2 + weight * k2, s3 + weight * k3
        frac = h if stage == 2 else 0.5 * h
        y0, y1, y2, y3 = x0 + frac * k0, x1 + frac * k1, x2 + frac * k2, x3 + frac * k3
    w = h / 6.0
    return x0 + w * s0, x1 + w * s1, x2 + w * s2, x3 + w * s3
