"""
The control laws of eq. (13) and (21) and the switch rule of eq. (19).

The closed-loop tracking error of both laws must follow the analytic solution of
ë + D ė + P e = 0 on the full nonlinear model (the law cancels f1 and divides by g11 exactly).
"""

from dataclasses import fields
import math

import numpy as np
from pr_robot_control.laws import ControlGains
from pr_robot_model.params import RobotParams, config_dir
from pr_robot_planner.sech_trajectory import SechTrajectory
import pytest
import yaml

from pr_robot_control import laws
from pr_robot_model import dynamics

ROBOT = RobotParams()


def analytic_error(t, e0, de0, p, d):
    """Solution of ë + d ė + p e = 0 with e(0) = e0, ė(0) = de0 (any damping)."""
    disc = complex(d * d - 4 * p)
    r1, r2 = (-d + disc ** 0.5) / 2, (-d - disc ** 0.5) / 2
    if abs(r1 - r2) < 1e-9:  # critically damped
        r = r1.real
        return np.exp(r * t) * (e0 + (de0 - r * e0) * t)
    c1 = (de0 - r2 * e0) / (r1 - r2)
    c2 = e0 - c1
    return (c1 * np.exp(r1 * t) + c2 * np.exp(r2 * t)).real


def _run(x0, law, t_end, dt=1e-3):
    xs, ts = [np.asarray(x0, dtype=float)], [0.0]
    for k in range(int(round(t_end / dt))):
        xs.append(dynamics.rk4_step(xs[-1], k * dt, dt, law, ROBOT))
        ts.append((k + 1) * dt)
    return np.array(ts), np.array(xs)


@pytest.mark.parametrize('gains', [ControlGains(), ControlGains(p1=4.0, d1=5.0),
                                   ControlGains(p1=2.25, d1=3.0), ControlGains(p1=9.0, d1=1.0)])
@pytest.mark.parametrize('x0,q1d', [([0.2, -0.1, 0.0, 0.0], -0.3),
                                    ([1.0, -math.pi / 4, 0.3, 1.2], 0.0)])
def test_stage1_error_follows_second_order_solution(gains, x0, q1d):
    ts, xs = _run(x0, lambda t, x: laws.stage1_force(x, q1d, gains, ROBOT), t_end=12.0)
    expected = analytic_error(ts, x0[0] - q1d, x0[2], gains.p1, gains.d1)
    assert np.max(np.abs((xs[:, 0] - q1d) - expected)) < 1e-9
    # The passive link is really being dragged around (the law is not acting on a trivial case).
    assert np.ptp(xs[:, 1]) > 0.05


@pytest.mark.parametrize('gains', [ControlGains(), ControlGains(p2=4.0, d2=5.0),
                                   ControlGains(p2=0.5, d2=0.9)])
def test_stage2_error_follows_second_order_solution(gains):
    traj = SechTrajectory(q1d=0.1, b1=0.45, b2=-0.4, tm=5.5, tf=12.0)
    x0 = [0.1 + 0.03, 3.39, -0.02, 0.39]          # start off the reference on purpose
    ts, xs = _run(x0, lambda t, x: laws.stage2_force(x, traj.sample(t), gains, ROBOT),
                  t_end=traj.tf)
    ref = np.array([traj.sample(t) for t in ts])
    e0 = x0[0] - ref[0, 0]
    de0 = x0[2] - ref[0, 1]
    expected = analytic_error(ts, e0, de0, gains.p2, gains.d2)
    assert np.max(np.abs((xs[:, 0] - ref[:, 0]) - expected)) < 1e-8
    assert np.max(np.abs(xs[:, 2] - ref[:, 1])) < 0.1
    assert np.ptp(xs[:, 0]) > 0.5 * (abs(traj.b1) + abs(traj.b2))


def test_laws_impose_the_commanded_acceleration():
    """Through the model, q̈1 = −P(q1 − r) − D(q̇1 − ṙ) + r̈ at arbitrary states (eq. 13, 21)."""
    gains = ControlGains(p1=2.0, d1=0.7, p2=3.0, d2=1.1)
    rng = np.random.default_rng(3)
    for _ in range(30):
        x = rng.uniform([-1, -math.pi, -1, -3], [1, math.pi, 1, 3])
        ref = tuple(rng.uniform(-1, 1, 3))
        q1d = float(rng.uniform(-1, 1))
        acc1 = dynamics.state_derivative(x, laws.stage1_force(x, q1d, gains, ROBOT), ROBOT)[2]
        assert acc1 == pytest.approx(-2.0 * (x[0] - q1d) - 0.7 * x[2], abs=1e-12)
        acc2 = dynamics.state_derivative(x, laws.stage2_force(x, ref, gains, ROBOT), ROBOT)[2]
        assert acc2 == pytest.approx(ref[2] - 3.0 * (x[0] - ref[0]) - 1.1 * (x[2] - ref[1]),
                                     abs=1e-12)


def test_stage1_done_is_eq19():
    assert laws.stage1_done([0.1 + 4e-5, 2.0, -4e-5, 0.3], 0.1, 5e-5, 5e-5)
    assert laws.stage1_done([0.1 - 5e-5, 2.0, 5e-5, 0.3], 0.1, 5e-5, 5e-5)
    assert not laws.stage1_done([0.1 + 6e-5, 2.0, 0.0, 0.0], 0.1, 5e-5, 5e-5)
    assert not laws.stage1_done([0.1, 2.0, -6e-5, 0.0], 0.1, 5e-5, 5e-5)
    # q2 and q̇2 play no part in the switch (the link is free in stage 1).
    assert laws.stage1_done([0.1, 100.0, 0.0, 50.0], 0.1, 5e-5, 5e-5)


def test_saturation():
    x = np.array([1.0, 0.3, 0.0, 0.0])
    free = laws.stage1_force(x, -0.5, ControlGains(), ROBOT)
    assert abs(free) > 1.0
    clipped = laws.stage1_force(x, -0.5, ControlGains(max_effort=1.0), ROBOT)
    assert clipped == pytest.approx(math.copysign(1.0, free))
    assert laws.saturate(0.4, 1.0) == 0.4 and laws.saturate(-7.0, 0.0) == -7.0


def test_yaml_controller_keys_match_schema():
    """config/pr_robot.yaml ``controller.*`` (``pr_controller`` + the shared P2, D2 in ``/**``)
    ⇄ ControlGains, both directions; the saturation is the shared force bound, the objective
    a per-run key."""
    with open(config_dir() / 'pr_robot.yaml', encoding='utf-8') as stream:
        doc = yaml.safe_load(stream)
    section = doc[laws.SECTION]['ros__parameters'][laws.PREFIX]
    shared = doc['/**']['ros__parameters'][laws.PREFIX]
    assert set(shared) == {'p2', 'd2'} and not set(shared) & set(section)
    section = {**shared, **section}
    assert set(section) == {f.name for f in fields(ControlGains)} - {'max_effort', 'objective'}
    for key, value in section.items():
        assert isinstance(value, float), f'{key} must be written as a float'
    bound = doc['/**']['ros__parameters']['limits']['max_effort_n']
    assert laws.load_gains() == ControlGains(**section, max_effort=bound)


def test_schema_rejects_bad_values(tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text('pr_controller:\n  ros__parameters:\n    controller:\n      p1: -1.0\n')
    with pytest.raises(ValueError):
        laws.load_gains(path)
    path.write_text('pr_controller:\n  ros__parameters:\n    controller:\n      kp: 1.0\n')
    with pytest.raises(ValueError):
        laws.load_gains(path)
