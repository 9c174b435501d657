"""
The ROS boundary of the planner: PlanMove request → :func:`plan_move` arguments, result → msgs.

Pure functions over messages and the core's dataclasses; the node (``planner_node.py``) does
the threading. State x = [q1, q2, q1_dot, q2_dot] in m, rad, m/s, rad/s; trajectory times in s
relative to the request's ``stamp`` (trajectory time 0, t1 = 0 of eq. 5).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
from typing import Any, Optional

from pr_robot_msgs.msg import Plan, PlanOptions
from pr_robot_msgs.srv import PlanMove

from pr_robot_planner.de_planner import PlannerParams, PlanResult

#: PlanOptions.objective values this planner implements (k of eq. 8 in both cases).
SUPPORTED_OBJECTIVES = (PlanOptions.OBJECTIVE_DEFAULT, PlanOptions.OBJECTIVE_PAPER_K)


@dataclass(frozen=True)
class PlanJob:
    """The arguments of one :func:`plan_move` call, decoded and checked from a request."""

    x_start: tuple[float, float, float, float]
    q1d: float
    q2d: float
    params: PlannerParams
    seed: int
    time_budget_s: float


def job_from_request(request: PlanMove.Request, params: PlannerParams
                     ) -> tuple[Optional[PlanJob], str]:
    """
    Return ``(job, '')`` for a request the planner can run, ``(None, reason)`` otherwise.

    Zero / negative option fields mean "the configured value" (PlanOptions.msg). Options this
    planner does not implement (objectives other than k, force bounds, a control period) are
    refused with a reason rather than silently ignored. The numeric checks of the state and
    target are left to :func:`plan_move`, which reports them the same way.
    """
    opts = request.options
    if opts.objective not in SUPPORTED_OBJECTIVES:
        return None, (f'objective {opts.objective} is not supported (this planner minimises '
                      'k of eq. 8: OBJECTIVE_DEFAULT or OBJECTIVE_PAPER_K)')
    for name in ('time_budget_s', 'b_max_m', 'pulse_min_s', 'pulse_max_s', 'max_effort_n',
                 'control_period_s'):
        value = float(getattr(opts, name))
        if not math.isfinite(value) or value < 0.0:
            return None, f'options.{name} = {value} must be finite and >= 0 (0 = configured)'
    if opts.max_effort_n > 0.0:
        return None, 'options.max_effort_n is not supported by this planner (no force bound)'
    if opts.control_period_s > 0.0:
        return None, 'options.control_period_s is not supported by this planner'
    pp = params
    if opts.b_max_m > 0.0:
        pp = replace(pp, b_min=-float(opts.b_max_m), b_max=float(opts.b_max_m))
    if opts.pulse_min_s > 0.0:
        pp = replace(pp, w_min=float(opts.pulse_min_s))
    if opts.pulse_max_s > 0.0:
        pp = replace(pp, w_max=float(opts.pulse_max_s))
    seed = int(opts.seed) if opts.seed >= 0 else int(params.seed)
    budget = float(opts.time_budget_s) if opts.time_budget_s > 0.0 else params.time_budget_s
    x = tuple(float(v) for v in request.state)
    return PlanJob(x, float(request.q1_target), float(request.q2_target), pp, seed,
                   budget), ''


def failure_result(reason: str, seed: int = 0, wall_s: float = 0.0) -> PlanResult:
    """Return a failed :class:`PlanResult` carrying ``reason`` (for refused requests)."""
    return PlanResult(success=False, reason=reason, seed=max(int(seed), 0), wall_s=wall_s)


def _f(value: Any) -> float:
    return float(value) if value is not None else math.nan


def fill_response(response: PlanMove.Response, result: PlanResult) -> PlanMove.Response:
    """Copy a :class:`PlanResult` into a PlanMove response (NaN where a failure has no value)."""
    response.success = bool(result.success)
    response.reason = '' if result.success else (result.reason or 'planner failed')
    response.b1, response.b2 = _f(result.b1), _f(result.b2)
    response.tm, response.tf = _f(result.tm), _f(result.tf)
    response.cost = _f(result.cost)
    response.evaluations = int(result.evaluations)
    response.generations = int(result.generations)
    response.wall_s = _f(result.wall_s)
    response.q2_goal = _f(result.q2_goal)
    response.seed = int(result.seed)
    return response


def plan_msg(request: PlanMove.Request, response: PlanMove.Response) -> Plan:
    """Return the ``planner/plans`` message: the request it answers and the response fields."""
    msg = Plan()
    msg.header.stamp = request.stamp
    msg.start_state = [float(v) for v in request.state]
    msg.q1_target = float(request.q1_target)
    msg.q2_target = float(request.q2_target)
    for name in ('success', 'reason', 'b1', 'b2', 'tm', 'tf', 'cost', 'evaluations',
                 'generations', 'wall_s', 'q2_goal', 'seed'):
        setattr(msg, name, getattr(response, name))
    return msg


def response_dict(response: PlanMove.Response) -> dict[str, Any]:
    """Return a PlanMove response as a dict keyed by its field names (JSON-safe: NaN → None)."""
    out: dict[str, Any] = {}
    for name in response.get_fields_and_field_types():
        value = getattr(response, name)
        if isinstance(value, float) and not math.isfinite(value):
            value = None
        out[name] = value
    return out
