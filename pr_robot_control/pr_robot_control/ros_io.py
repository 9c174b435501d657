"""
The ROS boundary of the controller: core objects ⇄ ControllerStatus, PlanMove, MoveTo messages.

Pure functions; the node (``controller_node.py``) owns the timing and the I/O. State
x = [q1, q2, q1_dot, q2_dot] in m, rad, m/s, rad/s; tau1 in N; time in float seconds in the
core, integer nanoseconds in message stamps.
"""

from __future__ import annotations

import math
from typing import Any, Optional

from pr_robot_model.params import GoalTolerance
from pr_robot_msgs.action import MoveTo
from pr_robot_msgs.msg import ControllerStatus, Plan, PlanOptions
from pr_robot_msgs.srv import PlanMove
from pr_robot_planner.plan_reference import reference_from_plan
from pr_robot_planner.ros_io import RESPONSE_FIELDS
from pr_robot_runtime.ros_io import NS_PER_S, time_msg

from pr_robot_control.outcome import Outcome, judge
from pr_robot_control.stages import PlanRequest, Stage, TwoStageController

#: ``ControllerStatus.stage_name`` per stage (the message's constant names).
STAGE_NAMES = {
    Stage.IDLE: 'STAGE_IDLE', Stage.STAGE1: 'STAGE_1', Stage.AWAIT_PLAN: 'STAGE_AWAIT_PLAN',
    Stage.STAGE2: 'STAGE_2', Stage.HOLD: 'STAGE_HOLD', Stage.DONE: 'STAGE_DONE',
    Stage.FAILED: 'STAGE_FAILED', Stage.SAFE: 'STAGE_SAFE',
}


def _finite_or_nan(values) -> list[float]:
    return [float(v) for v in values]


def plan_request_msg(req: PlanRequest, options: Optional[PlanOptions] = None
                     ) -> PlanMove.Request:
    """
    Return the PlanMove request for the core's :class:`PlanRequest` (the measured switch state).

    ``stamp`` is the switch sample's time, so the returned plan's clock starts there.
    ``options.p2`` / ``options.d2`` carry ``req.p2`` / ``req.d2``, the stage-2 gains that will
    execute the plan, so the planner plans for them (issue 12).
    """
    msg = PlanMove.Request()
    msg.stamp = time_msg(round(req.t_s * NS_PER_S))
    msg.state = [float(v) for v in req.x_start]
    msg.q1_target = float(req.q1d)
    msg.q2_target = float(req.q2d)
    if options is not None:
        msg.options = options
    msg.options.p2, msg.options.d2 = float(req.p2), float(req.d2)
    return msg


def trajectory_from_response(resp: PlanMove.Response, q1d: float,
                             q1_range: Optional[tuple[float, float]] = None
                             ) -> tuple[Optional[Any], float, str]:
    """A PlanMove response's reference: ``plan_reference.reference_from_plan`` (a reference
    leaving ``q1_range``, m, is refused)."""
    return reference_from_plan(resp, q1d, q1_range)


def plan_msg_from(request: PlanMove.Request, resp: Optional[PlanMove.Response]) -> Plan:
    """Return the Plan message of a request and its response (``success=False`` if none)."""
    msg = Plan()
    msg.header.stamp = request.stamp
    msg.start_state = [float(v) for v in request.state]
    msg.q1_target, msg.q2_target = float(request.q1_target), float(request.q2_target)
    if resp is None:
        msg.success, msg.reason = False, 'no plan'
        for name in ('b1', 'b2', 'tm', 'tf', 'cost', 'wall_s', 'q2_goal', 'duration_s'):
            setattr(msg, name, math.nan)
        msg.objective = int(request.options.objective)
        return msg
    for name in RESPONSE_FIELDS:
        setattr(msg, name, getattr(resp, name))
    return msg


def status_msg(core: TwoStageController, t: float, x, tau1: float) -> ControllerStatus:
    """Return the ``controller/status`` message of the controller at sample (t s, x)."""
    msg = ControllerStatus()
    msg.header.stamp = time_msg(max(round(t * NS_PER_S), 0))
    stage = core.stage
    msg.stage = int(stage)
    msg.stage_name = STAGE_NAMES[stage]
    msg.time_in_stage_s = float(core.progress(t).stage_elapsed_s)
    msg.state = _finite_or_nan(x) if x is not None else [math.nan] * 4
    msg.error = _finite_or_nan(core.errors(x, t)) if x is not None else [math.nan] * 4
    msg.effort = float(tau1)
    msg.q1_target, msg.q2_target = float(core.q1d), float(core.q2d)
    msg.q2_goal = float(core.q2_goal)
    msg.reason = core.reason
    return msg


def feedback_msg(core: TwoStageController, t: float, x) -> MoveTo.Feedback:
    """Return the MoveTo feedback (stage, errors, progress 0..1) at sample (t s, x)."""
    fb = MoveTo.Feedback()
    prog = core.progress(t)
    fb.stage = int(core.stage)
    fb.stage_name = STAGE_NAMES[core.stage]
    fb.error = _finite_or_nan(core.errors(x, t))
    fb.progress = float(prog.fraction)
    fb.time_in_stage_s = float(prog.stage_elapsed_s)
    return fb


def result_msg(core: TwoStageController, x, plan: Plan, t_start: float,
               tolerance: GoalTolerance | None = None,
               outcome: Optional[Outcome] = None) -> MoveTo.Result:
    """
    Return the MoveTo result of the move that started at ``t_start`` (s) with final state ``x``.

    ``final_error`` is [q1 − q1_target, q2 − q2_goal, q̇1, q̇2] of ``x``; ``error_code`` /
    ``error_string`` / ``success`` are :func:`pr_robot_control.outcome.judge` of the core's
    stage and that error against ``tolerance`` (default: the schema's, 1e-3 each), unless
    ``outcome`` is given (a pre-emption); ``success`` is true only for SUCCESSFUL. Stage end
    times are seconds since the start (0 for a stage that did not end).
    """
    res = MoveTo.Result()
    tolerance = tolerance if tolerance is not None else GoalTolerance()
    res.final_state = _finite_or_nan(x)
    res.final_error = [float(x[0] - core.q1d), float(x[1] - core.q2_goal), float(x[2]),
                       float(x[3])]
    if outcome is None:
        outcome = judge(core.stage, core.failure, core.reason or STAGE_NAMES[core.stage],
                        res.final_error, tolerance)
    res.goal_tolerance = tolerance.as_list()
    res.error_code = int(outcome.code)
    res.error_string = outcome.error_string
    res.success = outcome.success
    res.reason = outcome.error_string
    res.q2_goal = float(core.q2_goal)
    times = core.stage_times
    if Stage.AWAIT_PLAN in times:
        res.stage1_end_s = float(times[Stage.AWAIT_PLAN] - t_start)
    if Stage.STAGE2 in times and Stage.HOLD in times:
        res.stage2_end_s = float(core.stage2_end - t_start)
    res.plan = plan
    return res


def options_from_goal(goal: MoveTo.Goal, seed: int, time_budget_s: float,
                      objective: int = PlanOptions.OBJECTIVE_DEFAULT,
                      max_effort_n: float = 0.0) -> PlanOptions:
    """
    Return the goal's PlanOptions with the node's defaults filled where the goal has none.

    ``objective`` (the node's ``controller.objective`` as a PlanOptions constant) replaces a
    goal's OBJECTIVE_DEFAULT, so the request names the method the controller runs;
    ``max_effort_n`` (the controller's force bound, N; 0 = none) a goal's 0, so the plan is
    made for the saturation that will execute it.
    """
    opts = goal.options
    if opts.seed < 0 and seed >= 0:
        opts.seed = int(seed)
    if opts.time_budget_s <= 0.0 and time_budget_s > 0.0:
        opts.time_budget_s = float(time_budget_s)
    if opts.objective == PlanOptions.OBJECTIVE_DEFAULT:
        opts.objective = int(objective)
    if opts.max_effort_n <= 0.0 and max_effort_n > 0.0:
        opts.max_effort_n = float(max_effort_n)
    return opts
