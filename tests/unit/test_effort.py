"""Tests of the planner's force limit ``PlannerParams.max_effort`` (issue 7): reject plans."""

from dataclasses import replace

from pr_robot_model.params import load_robot
from pr_robot_planner.de_planner import PlannerParams, plan_move
from pr_robot_planner.replan import closed_loop_end_states

ROBOT = load_robot()
X_START = [-0.3, 0.1, 0.0, 0.02]   # about the paper's case-1 switch state
PP = PlannerParams(time_budget_s=20.0, restarts=15)


def _peak(res):
    row = [[-0.3, res.b1, res.b2, res.tm, res.tf]]
    return closed_loop_end_states(X_START, 0.0, row, ROBOT, 1.0, 1.8, with_peak=True)[1][0]


def test_max_effort_rejects_strong_plans():
    free = plan_move(X_START, -0.3, 0.3, ROBOT, PP, seed=0)
    assert free.success
    # a limit no motion can meet: a clear failure that names the limit
    tiny = plan_move(X_START, -0.3, 0.3, ROBOT, replace(PP, max_effort=1e-3), seed=0)
    assert not tiny.success and 'max_effort' in tiny.reason
    # a limit below the free plan's peak: the plan found (if any) respects it
    limit = 0.8 * _peak(free)
    bounded = plan_move(X_START, -0.3, 0.3, ROBOT, replace(PP, max_effort=limit), seed=0)
    if bounded.success:
        assert _peak(bounded) <= limit
    else:
        assert 'max_effort' in bounded.reason
