"""Issue 13: the one judge of a finished move (pr_robot_control.outcome) and its codes."""

import itertools
import math

from pr_robot_control.outcome import ErrorCode, judge, preempted
from pr_robot_control.stages import Failure, Stage
from pr_robot_model.params import GoalTolerance
import pytest

TOL = GoalTolerance()   # 1e-3 each


def test_no_code_path_reports_success_outside_tolerance():
    errors = [0.0, 5e-4, -1e-3, 1.0000001e-3, -0.2, math.nan, math.inf]
    for stage, failure in itertools.product(Stage, Failure):
        for error in itertools.product(errors, repeat=2):
            for pos in range(3):   # the bad component anywhere in the vector
                vec = [0.0] * 4
                vec[pos], vec[pos + 1] = error
                out = judge(stage, failure, 'why', vec, TOL)
                within = all(abs(e) <= 1e-3 for e in vec)
                assert out.success == (stage is Stage.DONE and within), (stage, vec)
                assert (out.code is ErrorCode.SUCCESSFUL) == out.success
                assert out.success or out.error_string


@pytest.mark.parametrize('stage, failure, code', [
    (Stage.FAILED, Failure.PLAN, ErrorCode.PLAN_FAILED),
    (Stage.FAILED, Failure.REFUSED, ErrorCode.INVALID_GOAL),
    (Stage.FAILED, Failure.STAGE1_TIMEOUT, ErrorCode.STAGE1_TIMEOUT),
    (Stage.FAILED, Failure.CANCELLED, ErrorCode.CANCELED),
    (Stage.SAFE, Failure.FAULT, ErrorCode.FAULT),
    (Stage.STAGE2, Failure.NONE, ErrorCode.FAULT),   # cut short: never a success
])
def test_each_failure_has_its_code(stage, failure, code):
    out = judge(stage, failure, 'the reason', [0.0] * 4, TOL)
    assert out.code is code and not out.success


def test_a_miss_names_its_components_and_a_preemption_is_cancelled():
    out = judge(Stage.DONE, Failure.NONE, '', [0.0, 2e-2, 0.0, -2.6e-3], TOL)
    assert out.code is ErrorCode.GOAL_TOLERANCE_VIOLATED
    assert 'q2 |+2.00e-02| > 0.001 rad' in out.error_string and 'dq2' in out.error_string
    assert 'q1 ' not in out.error_string
    assert judge(Stage.DONE, Failure.NONE, '', [0.0, 2e-2, 0.0, 0.0],
                 [1e-3, 0.05, 1e-3, 1e-3]).success   # a 4-list works as well
    assert preempted().code is ErrorCode.CANCELED and not preempted().success


def test_core_failures_are_recorded():
    from pr_robot_control.laws import ControlGains
    from pr_robot_control.stages import TwoStageController
    from pr_robot_model.params import RobotParams
    core = TwoStageController(RobotParams(), ControlGains())
    core.start(0.0, 1.0, 0.0)
    core.update(0.0, [1.0, 0.5, 0.0, 0.0])
    core.go_safe('lost')
    assert core.failure is Failure.FAULT
    core.start(0.0, 1.0, 0.0)
    assert core.failure is Failure.NONE
    core.cancel()
    assert core.failure is Failure.CANCELLED
