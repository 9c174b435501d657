"""Effort and peak force of a paper-style plan (``plan_metrics.sech_effort``).

Checked against an independent loop built from the suite's own pieces: ``SechTrajectory``
(eq. 4-5), ``laws.stage2_force`` (eq. 21) held over each 1 ms tick and ``dynamics.rk4_step``;
the peak also against the DE planner's ``replan.closed_loop_end_states(with_peak=True)``.
"""

import numpy as np
from pr_robot_control.laws import ControlGains, stage2_force
from pr_robot_model.dynamics import rk4_step
from pr_robot_model.params import RobotParams
from pr_robot_planner.sech_trajectory import SechTrajectory
import pytest

from pr_robot_planner import plan_metrics, replan

X0 = (0.1, 0.6, 0.002, -0.01)      # a small switch transient
PLAN = dict(q1d=0.1, b1=0.4, b2=-0.3, tm=1.2, tf=2.5)


def _reference_loop(robot, period):
    traj = SechTrajectory(**PLAN)
    gains = ControlGains(p2=1.0, d2=1.8)
    x, t, effort, peak = np.array(X0, dtype=float), 0.0, 0.0, 0.0
    n = int(round(PLAN['tf'] / period))
    for k in range(n):
        t_next = min((k + 1) * period, PLAN['tf'])
        tau = stage2_force(x, traj.sample(t), gains, robot)
        effort += tau * tau * (t_next - t)
        peak = max(peak, abs(tau))
        x = rk4_step(x, t, t_next - t, tau, robot)
        t = t_next
    return effort, peak


def test_effort_and_peak_equal_an_independent_sampled_loop():
    robot = RobotParams()
    effort, peak = plan_metrics.sech_effort(X0, *PLAN.values(), robot, period=1e-3)
    ref_effort, ref_peak = _reference_loop(robot, 1e-3)
    assert effort > 0.0 and peak > 0.0
    assert effort == pytest.approx(ref_effort, rel=1e-9)
    assert peak == pytest.approx(ref_peak, rel=1e-9)
    _, dp_peak = replan.closed_loop_end_states(X0, 0.0, [list(PLAN.values())], robot, 1.0, 1.8,
                                               period=1e-3, with_peak=True)
    assert peak == pytest.approx(float(dp_peak[0]), rel=1e-12)


def test_bad_input_gives_nan():
    robot = RobotParams()
    assert all(np.isnan(plan_metrics.sech_effort((np.nan, 0, 0, 0), *PLAN.values(), robot)))
    bad = dict(PLAN, tf=float('inf'))
    assert all(np.isnan(plan_metrics.sech_effort(X0, *bad.values(), robot)))
