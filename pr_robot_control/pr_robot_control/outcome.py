"""
What a finished move means: its error code, error string and whether it arrived (issue 13).

One judge for every reporter: the controller node's MoveTo result (:func:`ros_io.result_msg`),
the offline run (:meth:`pr_robot_control.offline.SimResult.summary`, hence ``pr-robot
simulate`` and ``sweep``), and ``pr-robot launch`` (which reports the node's verdict). The
codes are the ``MoveTo.Result`` constants, in the spirit of
``control_msgs/action/FollowJointTrajectory`` (0 = success, negative = failure; the numbers
shared with it, INVALID_GOAL = -1 and GOAL_TOLERANCE_VIOLATED = -5, mean the same there).

Where arrival is judged: on the final error [q1 − q1d, q2 − q2_goal, q̇1, q̇2] (m, rad, m/s,
rad/s) of the state at the end of the move, i.e. the sample at which the stage machine
reached DONE (the end of the hold), the ``final_state`` / ``final_error`` of the MoveTo
result. A move is SUCCESSFUL only if it reached DONE *and* every |error| is within its
tolerance (:class:`pr_robot_model.params.GoalTolerance`); a non-finite error is a miss. No ROS
import here.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import enum
import math

from pr_robot_model.params import GoalTolerance

from pr_robot_control.stages import Failure, Stage


class ErrorCode(enum.IntEnum):
    """The ``MoveTo.Result.error_code`` constants (same names and values)."""

    SUCCESSFUL = 0
    INVALID_GOAL = -1
    GOAL_TOLERANCE_VIOLATED = -5
    PLAN_FAILED = -10
    STAGE1_TIMEOUT = -11
    FAULT = -12
    CANCELED = -13


#: The code of a move that ended in FAILED / SAFE for each :class:`Failure` of the core.
FAILURE_CODES = {
    Failure.PLAN: ErrorCode.PLAN_FAILED,
    Failure.REFUSED: ErrorCode.INVALID_GOAL,
    Failure.STAGE1_TIMEOUT: ErrorCode.STAGE1_TIMEOUT,
    Failure.FAULT: ErrorCode.FAULT,
    Failure.CANCELLED: ErrorCode.CANCELED,
}

#: Names of the four error components, in the order of final_error and goal_tolerance.
COMPONENTS = ('q1', 'q2', 'dq1', 'dq2')
UNITS = ('m', 'rad', 'm/s', 'rad/s')


@dataclass(frozen=True)
class Outcome:
    """A verdict: ``code``, ``error_string`` ('' on success) and the ``success`` it implies."""

    code: ErrorCode
    error_string: str

    @property
    def success(self) -> bool:
        """True if and only if the code is SUCCESSFUL."""
        return self.code is ErrorCode.SUCCESSFUL


def tolerance_misses(error: Sequence[float], tolerance: Sequence[float]) -> list[str]:
    """Return 'q2 |+2.0e-02| > 0.001 rad'-style texts of the components outside tolerance."""
    out = []
    for name, unit, e, tol in zip(COMPONENTS, UNITS, error, tolerance):
        e = float(e)
        if not (math.isfinite(e) and abs(e) <= float(tol)):
            out.append(f'{name} |{e:+.2e}| > {float(tol):g} {unit}')
    return out


def judge(stage: Stage, failure: Failure, reason: str, error: Sequence[float],
          tolerance: GoalTolerance | Sequence[float]) -> Outcome:
    """
    Return the :class:`Outcome` of a move that ended in ``stage`` with final ``error``.

    DONE: SUCCESSFUL when every |error| is within ``tolerance`` (a GoalTolerance or its
    4-list), else GOAL_TOLERANCE_VIOLATED naming the misses. FAILED / SAFE: the code of the
    core's ``failure`` with ``reason``. Any other stage (a move cut short, no result): FAULT.
    """
    tol = tolerance.as_list() if isinstance(tolerance, GoalTolerance) else list(tolerance)
    if stage is Stage.DONE:
        misses = tolerance_misses(error, tol)
        if not misses:
            return Outcome(ErrorCode.SUCCESSFUL, '')
        return Outcome(ErrorCode.GOAL_TOLERANCE_VIOLATED,
                       'goal tolerance violated at the end of the move: ' + ', '.join(misses))
    if stage in (Stage.FAILED, Stage.SAFE):
        code = FAILURE_CODES.get(failure, ErrorCode.FAULT if stage is Stage.SAFE
                                 else ErrorCode.PLAN_FAILED)
        return Outcome(code, reason or stage.name.lower())
    return Outcome(ErrorCode.FAULT, reason or f'the move did not end (stage {stage.name})')


def preempted() -> Outcome:
    """The outcome of a goal replaced by a new one (its status is CANCELED)."""
    return Outcome(ErrorCode.CANCELED, 'preempted by a new goal')
