"""
Oracles for the model of eq. (1)-(3), (9)-(10) and the one integrator ``rk4_step``.

The checks are independent of how ``dynamics.py`` is written: conservation laws of the
Lagrangian system, the passive row of eq. (2) along simulated motion (q̈ from finite
differences of the simulated velocities), and M(q), H(q, q̇) against a Lagrangian built here
from the link-2 centre-of-mass position and differentiated numerically.
"""

import math

import numpy as np
from pr_robot_model.params import RobotParams
import pytest

from pr_robot_model import dynamics

ROBOT = RobotParams()
OTHER_ROBOT = RobotParams(m1=2.5, m2=0.7, l2=0.35, J2=0.02)


def _lagrangian_energy(q, qd, p):
    """Kinetic energy from first principles: slider + link-2 CoM + link-2 rotation (J)."""
    # Link-2 centre of mass at (q1 + l2 cos q2, l2 sin q2), angle measured from the slide axis.
    vx = qd[0] - p.l2 * math.sin(q[1]) * qd[1]
    vy = p.l2 * math.cos(q[1]) * qd[1]
    return 0.5 * p.m1 * qd[0] ** 2 + 0.5 * p.m2 * (vx ** 2 + vy ** 2) + 0.5 * p.J2 * qd[1] ** 2


def _simulate(x0, law, p, t_end, dt):
    xs = [np.asarray(x0, dtype=float)]
    t = 0.0
    for _ in range(int(round(t_end / dt))):
        xs.append(dynamics.rk4_step(xs[-1], t, dt, law, p))
        t += dt
    return np.array(xs)


@pytest.mark.parametrize('p', [ROBOT, OTHER_ROBOT])
@pytest.mark.parametrize('x0', [[0.2, -0.1, 0.3, 1.5], [1.0, -math.pi / 4, -0.4, -2.0],
                                [0.0, 2.9, 0.1, 0.7]])
def test_energy_and_slide_momentum_conserved_without_force(p, x0):
    xs = _simulate(x0, 0.0, p, t_end=8.0, dt=1e-3)
    energy = np.array([dynamics.kinetic_energy(x, p) for x in xs])
    momentum = np.array([dynamics.slide_momentum(x, p) for x in xs])
    assert np.max(np.abs(energy - energy[0])) < 1e-9 * max(1.0, energy[0])
    assert np.max(np.abs(momentum - momentum[0])) < 1e-9
    # The motion is not trivial: the link really turns and the slider really moves.
    assert np.ptp(xs[:, 1]) > 0.5 and np.ptp(xs[:, 0]) > 0.05


def test_kinetic_energy_matches_first_principles():
    rng = np.random.default_rng(1)
    for _ in range(50):
        x = rng.uniform([-1, -math.pi, -2, -3], [1, math.pi, 2, 3])
        for p in (ROBOT, OTHER_ROBOT):
            assert dynamics.kinetic_energy(x, p) == pytest.approx(
                _lagrangian_energy(x[:2], x[2:], p), rel=1e-12, abs=1e-14)


def test_power_balance_with_force():
    """dT/dt = tau1·q̇1 (the passive joint does no work), by central differences in time."""
    def law(t, x):
        return 1.5 * math.sin(1.3 * t) - 0.4 * x[2]

    dt = 1e-3
    xs = _simulate([0.1, 0.4, 0.0, 0.5], law, ROBOT, t_end=6.0, dt=dt)
    ts = np.arange(len(xs)) * dt
    energy = np.array([dynamics.kinetic_energy(x, ROBOT) for x in xs])
    d_energy = (energy[2:] - energy[:-2]) / (2 * dt)
    power = np.array([law(t, x) * x[2] for t, x in zip(ts[1:-1], xs[1:-1])])
    assert np.max(np.abs(power)) > 0.1
    assert np.max(np.abs(d_energy - power)) < 1e-5


@pytest.mark.parametrize('p', [ROBOT, OTHER_ROBOT])
def test_passive_row_residual_vanishes_along_simulated_motion(p):
    """Eq. (2): −m2 l2 sin(q2) q̈1 + (m2 l2² + J2) q̈2 = 0, with q̈ from the simulated q̇."""
    def law(t, x):
        return 2.0 * math.cos(0.9 * t) + 0.5 * math.sin(3.1 * t)

    dt = 1e-3
    xs = _simulate([0.0, 0.7, 0.0, 0.0], law, p, t_end=5.0, dt=dt)
    acc = (xs[2:, 2:] - xs[:-2, 2:]) / (2 * dt)
    residual = (-p.m2 * p.l2 * np.sin(xs[1:-1, 1]) * acc[:, 0]
                + p.passive_inertia * acc[:, 1])
    scale = np.max(np.abs(p.passive_inertia * acc[:, 1]))
    assert scale > 0.1
    assert np.max(np.abs(residual)) < 1e-5 * scale
    # And the model's own derivative satisfies it exactly at every sample.
    for i, x in enumerate(xs[::250]):
        xdot = dynamics.state_derivative(x, law(i * 250 * dt, x), p)
        assert abs(dynamics.passive_row_residual(x, xdot, p)) < 1e-12
        assert xdot[3] == pytest.approx(dynamics.passive_coupling(x[1], xdot[2], p),
                                        rel=1e-12, abs=1e-14)


def _fd_mass_matrix(q, p, h=1e-4):
    """M_ij = ∂²T/∂q̇i∂q̇j of the first-principles T, by central differences at q̇ = 0."""
    m = np.zeros((2, 2))
    for i in range(2):
        for j in range(2):
            def t_at(a, b):
                qd = np.zeros(2)
                qd[i] += a
                qd[j] += b
                return _lagrangian_energy(q, qd, p)
            m[i, j] = (t_at(h, h) - t_at(h, -h) - t_at(-h, h) + t_at(-h, -h)) / (4 * h * h)
    return m


@pytest.mark.parametrize('p', [ROBOT, OTHER_ROBOT])
def test_mass_matrix_against_finite_difference_lagrangian(p):
    for q2 in np.linspace(-math.pi, math.pi, 13):
        q = np.array([0.3, q2])
        assert np.allclose(dynamics.mass_matrix(q2, p), _fd_mass_matrix(q, p), atol=1e-6)


def _euler_lagrange_lhs(x, qdd, p, h=1e-5):
    """d/dt ∂T/∂q̇ − ∂T/∂q for the first-principles T, by finite differences (N, N m)."""
    q, qd = x[:2], x[2:]

    def grad(fun, v):
        out = np.zeros(2)
        for k in range(2):
            e = np.zeros(2)
            e[k] = h
            out[k] = (fun(v + e) - fun(v - e)) / (2 * h)
        return out

    def dt_dqd(q_, qd_):
        return grad(lambda v: _lagrangian_energy(q_, v, p), qd_)

    # d/dt ∂T/∂q̇ along (q + q̇ s, q̇ + q̈ s) at s = 0.
    ddt = (dt_dqd(q + qd * h, qd + qdd * h) - dt_dqd(q - qd * h, qd - qdd * h)) / (2 * h)
    dt_dq = grad(lambda v: _lagrangian_energy(v, qd, p), q)
    return ddt - dt_dq


@pytest.mark.parametrize('p', [ROBOT, OTHER_ROBOT])
def test_equations_of_motion_against_euler_lagrange(p):
    """The model's q̈ (eq. 9-10) satisfies the Euler-Lagrange equations with Q = [tau1, 0]."""
    rng = np.random.default_rng(7)
    for _ in range(20):
        x = rng.uniform([-1, -math.pi, -1.5, -3], [1, math.pi, 1.5, 3])
        tau1 = float(rng.uniform(-3, 3))
        xdot = dynamics.state_derivative(x, tau1, p)
        lhs = _euler_lagrange_lhs(x, xdot[2:], p)
        assert lhs == pytest.approx([tau1, 0.0], abs=2e-5)
        # H of eq. (1) is the velocity-dependent remainder M q̈ + H = [tau1, 0].
        assert dynamics.mass_matrix(x[1], p) @ xdot[2:] + dynamics.bias_forces(x, p) == \
            pytest.approx([tau1, 0.0], abs=1e-12)


def test_rk4_step_is_fourth_order():
    """Halving dt cuts the one-step error ~32x (local error O(dt^5)) for a law and a constant."""
    x0 = np.array([0.2, 0.5, 0.3, 1.0])

    def law(t, x):
        return math.sin(t) - x[0]

    def reference(force, t_end):
        x = x0
        n = 4096
        for k in range(n):
            x = dynamics.rk4_step(x, k * t_end / n, t_end / n, force, ROBOT)
        return x

    for force in (law, 0.7):
        errors = [np.linalg.norm(dynamics.rk4_step(x0, 0.0, h, force, ROBOT)
                                 - reference(force, h)) for h in (0.2, 0.1)]
        assert 20.0 < errors[0] / errors[1] < 45.0
