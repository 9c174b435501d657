"""The stage-2 reference of eq. (4)-(7): derivatives, boundary values and the sample() contract."""

import math

import numpy as np
from pr_robot_planner.sech_trajectory import THETA_HALF, SechTrajectory, sech_reference
import pytest

SECH9 = 1.0 / math.cosh(THETA_HALF)
TRAJS = [SechTrajectory(q1d=-0.3, b1=0.42, b2=-0.37, tm=6.2, tf=13.5),
         SechTrajectory(q1d=0.1, b1=-0.8, b2=0.55, tm=3.0, tf=11.4),
         SechTrajectory(q1d=0.0, b1=0.05, b2=0.9, tm=8.0, tf=9.0)]


@pytest.mark.parametrize('traj', TRAJS)
def test_derivatives_match_finite_differences(traj):
    h = 1e-5
    for t in np.linspace(0.01, traj.tf - 0.01, 157):
        pos_p, vel_p, _ = traj.sample(t + h)
        pos_m, vel_m, _ = traj.sample(t - h)
        _, vel, acc = traj.sample(t)
        vel_scale = 18 * (abs(traj.b1) / traj.tm + abs(traj.b2) / (traj.tf - traj.tm))
        assert vel == pytest.approx((pos_p - pos_m) / (2 * h), abs=1e-6 * vel_scale)
        assert acc == pytest.approx((vel_p - vel_m) / (2 * h), abs=1e-5 * vel_scale ** 2)


@pytest.mark.parametrize('traj', TRAJS)
def test_boundary_and_joint_values(traj):
    """θ2 = −9 at t1 = 0, θ2 = 9 = −θ1 at tm, θ1 = 9 at tf: each pulse leaves sech 9 behind."""
    q1d, b1, b2, tm, tf = traj.q1d, traj.b1, traj.b2, traj.tm, traj.tf
    far1 = 1.0 / math.cosh(THETA_HALF * (tm + tf) / (tf - tm))   # pulse 1 seen at t = 0
    far2 = 1.0 / math.cosh(THETA_HALF * (2 * tf - tm) / tm)       # pulse 2 seen at t = tf
    pos0, vel0, _ = traj.sample(0.0)
    assert pos0 == pytest.approx(q1d + b1 * SECH9 + b2 * far1, abs=1e-15)
    assert abs(vel0) < 18 * abs(b1) / tm * SECH9 * 1.01 + 1e-12
    pos_m, _, _ = traj.sample(tm)
    assert pos_m == pytest.approx(q1d + (b1 + b2) * SECH9, abs=1e-15)
    pos_f, vel_f, acc_f = sech_reference(tf, q1d, b1, b2, tm, tf)
    assert pos_f == pytest.approx(q1d + b2 * SECH9 + b1 * far2, abs=1e-15)
    assert abs(vel_f) < 1e-2 * (abs(b1) + abs(b2)) and abs(acc_f) < 1e-1 * (abs(b1) + abs(b2))
    # The pulse peaks: θ2 = 0 at tm/2 and θ1 = 0 at (tm + tf)/2 carry the full amplitude.
    assert traj.sample(tm / 2)[0] == pytest.approx(q1d + b1, abs=1e-3 * abs(b2) + 1e-12)
    assert traj.sample((tm + tf) / 2)[0] == pytest.approx(q1d + b2, abs=1e-3 * abs(b1) + 1e-12)
    assert traj.sample(tm / 2)[1] == pytest.approx(0.0, abs=1e-3 * abs(b2) + 1e-12)


def test_sample_contract_outside_and_nan():
    traj = TRAJS[0]
    start = traj.sample(0.0)[0]
    assert traj.sample(-1.0) == (start, 0.0, 0.0)
    assert traj.sample(-1e-9) == (start, 0.0, 0.0)
    assert traj.sample(traj.tf + 1e-9) == (traj.q1d, 0.0, 0.0)
    assert traj.sample(1e6) == (traj.q1d, 0.0, 0.0)
    with pytest.raises(ValueError):
        traj.sample(math.nan)
    inside = traj.sample(traj.tf)
    assert inside[0] != traj.q1d and abs(inside[0] - traj.q1d) < 1e-3


@pytest.mark.parametrize('args', [(0.0, 0.1, 0.1, 5.0, 5.0), (0.0, 0.1, 0.1, 0.0, 5.0),
                                  (0.0, 0.1, 0.1, 6.0, 5.0), (math.nan, 0.1, 0.1, 1.0, 2.0),
                                  (0.0, math.inf, 0.1, 1.0, 2.0)])
def test_invalid_parameters_raise(args):
    with pytest.raises(ValueError):
        SechTrajectory(*args)


def test_vectorised_reference_matches_scalar_samples():
    traj = TRAJS[1]
    tt = np.linspace(0.0, traj.tf, 41)
    pos, vel, acc = sech_reference(tt, traj.q1d, traj.b1, traj.b2, traj.tm, traj.tf)
    for k, t in enumerate(tt):
        assert (pos[k], vel[k], acc[k]) == pytest.approx(traj.sample(float(t)), abs=1e-14)
    # Broadcasting over a population of parameter sets (the planner's use).
    b1 = np.array([[0.1], [0.2], [-0.3]])
    pos2, _, _ = sech_reference(tt[None, :], 0.0, b1, 0.0, traj.tm, traj.tf)
    assert pos2.shape == (3, 41)
    assert pos2[2] == pytest.approx(-3 * pos2[0], rel=1e-12)
