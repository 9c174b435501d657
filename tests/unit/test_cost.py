"""
Tests of the planner's cost (pr_robot_planner.cost): the passive-joint prediction of eq. (2)-(3)
under the closed stage-2 loop against an independent integration of the full 4-state model.
"""

import math

import numpy as np
from pr_robot_model.dynamics import drift_and_gain, state_derivative
from pr_robot_model.params import RobotParams
from pr_robot_planner.sech_trajectory import sech_reference
import pytest
from scipy.integrate import solve_ivp

from pr_robot_planner import cost

ROBOT = RobotParams()
P2, D2 = 1.0, 1.8

# (x_start, q1d, (B1, B2, tm, tf)): stage-1-like end states, mixed signs, short and long pulses
CASES = [
    ([0.1, 3.39, 5e-5, 0.39], 0.1, (0.95, 1.0, 7.5, 11.2)),
    ([-0.3, 0.11, 5e-5, 0.017], -0.3, (-1.0, -0.4, 5.2, 10.1)),
    ([0.0, 4.36, 5e-5, 0.49], 0.0, (0.72, -1.0, 3.6, 10.1)),
    # a start far off the reference: a large switch transient (e(0) = 0.05 m, ė(0) = -0.02 m/s)
    ([0.05, -1.0, -0.02, -0.1], 0.0, (-0.6, 1.2, 4.0, 11.0)),
]


def full_model_end_state(x_start, q1d, params, p2=P2, d2=D2):
    """Integrate the full model (eq. 9) under the stage-2 law (eq. 21, signs fixed)."""
    b1, b2, tm, tf = params

    def rhs(t, x):
        tr, dtr, ddtr = sech_reference(t, q1d, b1, b2, tm, tf)
        f1, _, g11, _ = drift_and_gain(x, ROBOT)
        tau1 = (ddtr - d2 * (x[2] - dtr) - p2 * (x[0] - tr) - f1) / g11
        return state_derivative(x, tau1, ROBOT)

    sol = solve_ivp(rhs, (0.0, tf), np.asarray(x_start, float), method='DOP853',
                    rtol=1e-12, atol=1e-12)
    assert sol.success
    return sol.y[:, -1]


@pytest.mark.parametrize('x_start, q1d, params', CASES)
def test_cost_matches_full_model(x_start, q1d, params):
    x_end = full_model_end_state(x_start, q1d, params)
    b1, b2, tm, tf = params
    q, v = cost.passive_end_states(x_start, q1d, b1, b2, tm, tf, ROBOT.coupling_gain, P2, D2,
                                   n_steps=600)
    assert abs(q[0] - x_end[1]) < 1e-7
    assert abs(v[0] - x_end[3]) < 1e-7
    # the search grid is coarse but still close (it only has to rank candidates)
    q, v = cost.passive_end_states(x_start, q1d, b1, b2, tm, tf, ROBOT.coupling_gain, P2, D2,
                                   n_steps=40)
    assert abs(q[0] - x_end[1]) + abs(v[0] - x_end[3]) < 2e-2


def test_transient_matters():
    """Leaving the switch transient out (e ≡ 0) misses the full model by far more than ε1."""
    x_start, q1d, params = CASES[3]
    x_end = full_model_end_state(x_start, q1d, params)
    b1, b2, tm, tf = params
    tr0, dtr0, _ = sech_reference(0.0, q1d, b1, b2, tm, tf)
    on_ref = [tr0, x_start[1], dtr0, x_start[3]]        # same link state, slider on Tr
    q, v = cost.passive_end_states(on_ref, q1d, b1, b2, tm, tf, ROBOT.coupling_gain,
                                   n_steps=600)
    assert abs(q[0] - x_end[1]) + abs(v[0] - x_end[3]) > 10 * 4e-4


def test_vectorised_equals_one_by_one_and_numpy_kernel():
    rng = np.random.default_rng(3)
    n = 12
    b1, b2 = rng.uniform(-1.5, 1.5, n), rng.uniform(-1.5, 1.5, n)
    tm = rng.uniform(3.0, 8.0, n)
    tf = tm + rng.uniform(3.0, 8.0, n)
    x_start = [0.1, 3.39, 5e-5, 0.39]
    q, v = cost.passive_end_states(x_start, 0.1, b1, b2, tm, tf, ROBOT.coupling_gain,
                                   n_steps=400)
    for i in range(n):
        qi, vi = cost.passive_end_states(x_start, 0.1, b1[i], b2[i], tm[i], tf[i],
                                         ROBOT.coupling_gain, n_steps=400)
        assert qi[0] == q[i] and vi[0] == v[i]
    # the plain numpy kernel (uniform grid) is an independent implementation of the same cost
    qn, vn = cost.passive_end_states_numpy(x_start, 0.1, b1, b2, tm, tf, ROBOT.coupling_gain,
                                           n_steps=1500)
    np.testing.assert_allclose(qn, q, atol=1e-5)
    np.testing.assert_allclose(vn, v, atol=1e-5)


@pytest.mark.parametrize('p2, d2', [(1.0, 1.8), (1.0, 2.0), (1.0, 3.0)])
def test_switch_transient_solves_error_ode(p2, d2):
    """Underdamped, critical and overdamped: ë + D2 ė + P2 e = 0 and the initial values."""
    e0, de0 = 2e-4, -3e-4
    t = np.linspace(0.0, 8.0, 4001)
    e, de, dde = cost.switch_transient(t, e0, de0, p2, d2)
    assert e[0] == pytest.approx(e0, abs=1e-15)
    assert de[0] == pytest.approx(de0, abs=1e-15)
    np.testing.assert_allclose(np.gradient(e, t, edge_order=2), de, atol=1e-8)
    np.testing.assert_allclose(np.gradient(de, t, edge_order=2), dde, atol=1e-8)
    np.testing.assert_allclose(dde + d2 * de + p2 * e, 0.0, atol=1e-18)


@pytest.mark.parametrize('d2', [2.0, 3.0])
def test_kernel_handles_critical_and_overdamped_gains(d2):
    x_start, q1d, params = CASES[3]
    x_end = full_model_end_state(x_start, q1d, params, p2=1.0, d2=d2)
    q, v = cost.passive_end_states(x_start, q1d, *params, ROBOT.coupling_gain, 1.0, d2,
                                   n_steps=600)
    assert abs(q[0] - x_end[1]) + abs(v[0] - x_end[3]) < 2e-7


def test_cost_k_and_modulo():
    assert cost.cost_k(1.0, -0.5, 0.25) == pytest.approx(1.25)
    far = 0.3 + 2 * math.pi + 0.01
    assert cost.cost_k(far, 0.0, 0.3) == pytest.approx(2 * math.pi + 0.01)
    assert cost.cost_k(far, 0.0, 0.3, modulo=True) == pytest.approx(0.01)
    assert float(cost.wrap_angle(math.pi + 0.1)) == pytest.approx(-math.pi + 0.1)
