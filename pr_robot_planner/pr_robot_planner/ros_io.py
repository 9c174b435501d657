"""
The ROS boundary of the planner: PlanMove request → :func:`plan_move` arguments, result → msgs.

Pure functions over messages and the core's dataclasses; the node (``planner_node.py``) does
the threading. State x = [q1, q2, q1_dot, q2_dot] in m, rad, m/s, rad/s; trajectory times in s
relative to the request's ``stamp`` (trajectory time 0, t1 = 0 of eq. 5).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math
from typing import Any, Optional

from pr_robot_msgs.msg import Plan, PlanOptions
from pr_robot_msgs.srv import PlanMove

from pr_robot_planner.de_planner import PlannerParams, PlanResult

#: PlanOptions.objective values this planner implements (k of eq. 8 in both cases).
SUPPORTED_OBJECTIVES = (PlanOptions.OBJECTIVE_DEFAULT, PlanOptions.OBJECTIVE_PAPER_K)


@dataclass(frozen=True)
class RequestLimits:
    """
    What a PlanMove request may ask; YAML keys ``limits.<field>`` in the ``pr_planner`` section.

    A request outside these gets ``success=false`` with a reason naming the field, before any
    DE run (docs/reliability.md). SI units: m, rad, m/s, rad/s, s.
    """

    q1_min: float = field(default=-2.0, metadata={
        'doc': 'm, lower end of the slider range (start state q1 and q1_target)',
        'range': (-1e3, 1e3)})
    q1_max: float = field(default=2.0, metadata={
        'doc': 'm, upper end of the slider range (start state q1 and q1_target)',
        'range': (-1e3, 1e3)})
    max_abs_q2: float = field(default=100.0, metadata={
        'doc': 'rad, |q2| and |q2_target| at most this (angles count modulo 2 pi anyway)',
        'range': (1.0, 1e6)})
    max_start_offset: float = field(default=0.05, metadata={
        'doc': 'm, |q1 - q1_target| of the start state at most this: the plan starts where '
               'stage 1 ended (eq. 19: q1 at q1d)', 'range': (0.0, 1e3)})
    max_start_q1_speed: float = field(default=0.05, metadata={
        'doc': 'm/s, |q1_dot| of the start state at most this: the slider is at rest at the '
               'end of stage 1 (eq. 19)', 'range': (0.0, 1e3)})
    max_start_q2_speed: float = field(default=20.0, metadata={
        'doc': 'rad/s, |q2_dot| of the start state at most this', 'range': (0.0, 1e6)})
    max_time_budget_s: float = field(default=60.0, metadata={
        'doc': 's, options.time_budget_s at most this', 'range': (1e-3, 3600.0)})
    max_b_m: float = field(default=10.0, metadata={
        'doc': 'm, options.b_max_m at most this', 'range': (1e-3, 1e3)})
    min_pulse_s: float = field(default=0.1, metadata={
        'doc': 's, options.pulse_min_s (when given) at least this', 'range': (1e-3, 1e3)})
    max_pulse_s: float = field(default=100.0, metadata={
        'doc': 's, options.pulse_max_s at most this', 'range': (1e-3, 1e3)})


#: |sin q2| and |q2_dot| below this: the link sits on an equilibrium of the passive row
#: (q2_ddot ∝ sin q2, eq. 3) that no slider motion can leave.
STUCK_TOL = 1e-9


def check_request(request: PlanMove.Request, limits: RequestLimits, epsilon: float) -> str:
    """
    Return '' for a request inside ``limits``, else the specific reason it is refused.

    Checks every numeric field for NaN/inf, the slider range, the start state (at rest at
    q1_target, as the end of stage 1 leaves it), the option bounds, and the one unreachable
    case the physics decides at once: q2 on sin q2 = 0 with q2_dot = 0 stays there whatever
    the slider does (eq. 3), so any other goal (modulo 2 pi, ``epsilon`` rad) cannot be
    reached.
    """
    state = [float(v) for v in request.state]
    names = ('q1', 'q2', 'q1_dot', 'q2_dot')
    for name, value in zip(names, state):
        if not math.isfinite(value):
            return f'state.{name} = {value} is not finite'
    q1d, q2d = float(request.q1_target), float(request.q2_target)
    for name, value in (('q1_target', q1d), ('q2_target', q2d)):
        if not math.isfinite(value):
            return f'{name} = {value} is not finite'
    lim = limits
    for name, value in (('state.q1', state[0]), ('q1_target', q1d)):
        if not lim.q1_min <= value <= lim.q1_max:
            return (f'{name} = {value} m is outside the slider range '
                    f'[{lim.q1_min}, {lim.q1_max}] m (limits.q1_min/q1_max)')
    for name, value in (('state.q2', state[1]), ('q2_target', q2d)):
        if abs(value) > lim.max_abs_q2:
            return f'|{name}| = {abs(value)} rad exceeds limits.max_abs_q2 = {lim.max_abs_q2}'
    if abs(state[0] - q1d) > lim.max_start_offset:
        return (f'start state not at the end of stage 1: |q1 - q1_target| = '
                f'{abs(state[0] - q1d):.3g} m > limits.max_start_offset = {lim.max_start_offset}')
    if abs(state[2]) > lim.max_start_q1_speed:
        return (f'start state not at rest: |q1_dot| = {abs(state[2]):.3g} m/s > '
                f'limits.max_start_q1_speed = {lim.max_start_q1_speed}')
    if abs(state[3]) > lim.max_start_q2_speed:
        return (f'|q2_dot| = {abs(state[3]):.3g} rad/s > limits.max_start_q2_speed = '
                f'{lim.max_start_q2_speed}')
    opts = request.options
    for name, top in (('time_budget_s', lim.max_time_budget_s), ('b_max_m', lim.max_b_m),
                      ('pulse_min_s', lim.max_pulse_s), ('pulse_max_s', lim.max_pulse_s)):
        value = float(getattr(opts, name))
        if math.isfinite(value) and value > top:
            return f'options.{name} = {value} exceeds its limit {top}'
    for name in ('pulse_min_s', 'pulse_max_s'):
        value = float(getattr(opts, name))
        if 0.0 < value < lim.min_pulse_s:
            return f'options.{name} = {value} s is below limits.min_pulse_s = {lim.min_pulse_s}'
    if math.isfinite(epsilon) and abs(math.sin(state[1])) < STUCK_TOL \
            and abs(state[3]) < STUCK_TOL:
        gap = abs(math.remainder(q2d - state[1], 2.0 * math.pi))
        if gap > epsilon:
            return (f'q2 target not reachable: the link rests at q2 = {state[1]:.6g} rad where '
                    f'sin q2 = 0, which no slider motion can leave (eq. 3); goal {gap:.3g} rad '
                    'away')
    return ''


@dataclass(frozen=True)
class PlanJob:
    """The arguments of one :func:`plan_move` call, decoded and checked from a request."""

    x_start: tuple[float, float, float, float]
    q1d: float
    q2d: float
    params: PlannerParams
    seed: int
    time_budget_s: float


def job_from_request(request: PlanMove.Request, params: PlannerParams,
                     limits: Optional[RequestLimits] = None
                     ) -> tuple[Optional[PlanJob], str]:
    """
    Return ``(job, '')`` for a request the planner can run, ``(None, reason)`` otherwise.

    Zero / negative option fields mean "the configured value" (PlanOptions.msg). Options this
    planner does not implement (objectives other than k, force bounds, a control period) are
    refused with a reason rather than silently ignored. With ``limits`` the request is also
    checked by :func:`check_request` (ranges, rest, reachability); :func:`plan_move` repeats
    the finiteness checks of the state and target.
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
    if limits is not None:
        why = check_request(request, limits, params.epsilon)
        if why:
            return None, why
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
    if not pp.w_min < pp.w_max:
        return None, (f'pulse bounds empty: pulse_min_s = {pp.w_min} s is not below '
                      f'pulse_max_s = {pp.w_max} s (options or configured)')
    seed = int(opts.seed) if opts.seed >= 0 else int(params.seed)
    budget = float(opts.time_budget_s) if opts.time_budget_s > 0.0 else params.time_budget_s
    x = tuple(float(v) for v in request.state)
    return PlanJob(x, float(request.q1_target), float(request.q2_target), pp, seed,
                   budget), ''


#: PlanOptions fields, in the order :func:`request_key` reads them.
OPTION_FIELDS = ('seed', 'time_budget_s', 'objective', 'b_max_m', 'pulse_min_s', 'pulse_max_s',
                 'max_effort_n', 'control_period_s', 'duration_s')


def request_key(request: PlanMove.Request) -> tuple:
    """
    Return what makes two PlanMove requests the same question (every field but ``attempt``).

    Floats are compared by their bit patterns (``repr``), so NaN fields give equal keys too.
    """
    opts = request.options
    return ((int(request.stamp.sec), int(request.stamp.nanosec)),
            tuple(repr(float(v)) for v in request.state),
            repr(float(request.q1_target)), repr(float(request.q2_target)),
            tuple(repr(getattr(opts, name)) for name in OPTION_FIELDS))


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
