"""
The ROS boundary of the planner: PlanMove request → :func:`plan_move` arguments, result → msgs.

Pure functions over messages and the core's dataclasses; the node (``planner_node.py``) does
the threading. State x = [q1, q2, q1_dot, q2_dot] in m, rad, m/s, rad/s; trajectory times in s
relative to the request's ``stamp`` (trajectory time 0, t1 = 0 of eq. 5).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
import math
from typing import Any, Optional

from pr_robot_model.params import ForceLimit, GoalLimits, TrackingGains
from pr_robot_msgs.msg import Plan, PlanOptions
from pr_robot_msgs.srv import PlanMove

from pr_robot_planner.de_planner import PlannerParams, PlanResult
from pr_robot_planner.plan_reference import SECH_FAMILY
# the objectives' codes are defined in ros_objectives (which imports no planner) and re-exported
from pr_robot_planner.ros_objectives import (  # noqa: F401
    DIRECT_OBJECTIVES, OBJECTIVE_CODES, OBJECTIVE_NAMES, SUPPORTED_OBJECTIVES)

#: Trajectory family of the paper's plans: parameters [q1d m, B1 m, B2 m, tm s, tf s].


@dataclass(frozen=True)
class RequestLimits(GoalLimits):
    """
    What a PlanMove request may ask: the shared :class:`~pr_robot_model.params.GoalLimits`
    (slider range, option ranges, the force bound; ``limits.*`` in ``/**``) and the start
    state of a plan, ``limits.max_start_*`` in the ``pr_planner`` section.

    A request outside these gets ``success=false`` with a reason naming the field, before any
    DE run (docs/reliability.md). SI units: m, rad, m/s, rad/s, s. ``max_effort_n`` is the
    suite's one force bound (:class:`~pr_robot_model.params.ForceLimit`, in ``/**``):
    ``options.max_effort_n`` may not exceed it (when it is 0, none: at most its range).
    """

    max_start_offset: float = field(default=0.05, metadata={
        'doc': 'm, |q1 - q1_target| of the start state at most this: the plan starts where '
               'stage 1 ended (eq. 19: q1 at q1d)', 'range': (0.0, 1e3)})
    max_start_q1_speed: float = field(default=0.05, metadata={
        'doc': 'm/s, |q1_dot| of the start state at most this: the slider is at rest at the '
               'end of stage 1 (eq. 19)', 'range': (0.0, 1e3)})
    max_start_q2_speed: float = field(default=20.0, metadata={
        'doc': 'rad/s, |q2_dot| of the start state at most this', 'range': (0.0, 1e6)})


#: N, what options.max_effort_n may be when no force bound is configured (the key's range).
MAX_EFFORT_RANGE = float(next(f for f in fields(ForceLimit)
                              if f.name == 'max_effort_n').metadata['range'][1])

#: |sin q2| and |q2_dot| below this: the link sits on an equilibrium of the passive row
#: (q2_ddot ∝ sin q2, eq. 3) that no slider motion can leave.
STUCK_TOL = 1e-9


#: The float fields of PlanOptions (every one: finite and >= 0, 0 = the configured value).
FLOAT_OPTIONS = ('time_budget_s', 'b_max_m', 'pulse_min_s', 'pulse_max_s', 'max_effort_n',
                 'control_period_s', 'duration_s', 'p2', 'd2')
#: Options of the paper's sech pulses, refused for a direct objective (and the other way round).
SECH_OPTIONS = ('b_max_m', 'pulse_min_s', 'pulse_max_s')
DIRECT_OPTIONS = ('control_period_s', 'duration_s')


def check_target(q1d: float, q2d: float, limits: GoalLimits) -> str:
    """'' for a target (m, rad) inside the slider range and the q2 bound, else the reason."""
    for name, value in (('q1_target', q1d), ('q2_target', q2d)):
        if not math.isfinite(value):
            return f'{name} = {value} is not finite'
    if not limits.q1_min <= q1d <= limits.q1_max:
        return (f'q1_target = {q1d} m is outside the slider range '
                f'[{limits.q1_min}, {limits.q1_max}] m (limits.q1_min/q1_max)')
    if abs(q2d) > limits.max_abs_q2:
        return f'|q2_target| = {abs(q2d)} rad exceeds limits.max_abs_q2 = {limits.max_abs_q2}'
    return ''


def check_options(opts: PlanOptions, limits: GoalLimits, objective: int,
                  duration_s: Optional[float] = None,
                  control_period_s: Optional[float] = None) -> str:
    """
    Return '' for PlanOptions inside their ranges (:class:`GoalLimits`), else the reason.

    The one statement of the option rules, used by the planner for every request and by the
    controller for every MoveTo goal before anything moves (issue 16). ``objective`` is the
    resolved PlanOptions constant (not DEFAULT). Every float field must be finite and >= 0
    (0 = configured); a value > 0 must lie within its range; options the objective does not
    use are refused. For a direct objective the plan's length in control ticks (the
    request's duration, else ``duration_s``, over its period, else ``control_period_s``) is
    bounded by ``limits.max_control_ticks`` when both are known.
    """
    values = {}
    for name in FLOAT_OPTIONS:
        value = float(getattr(opts, name))
        if not math.isfinite(value) or value < 0.0:
            return f'options.{name} = {value} must be finite and >= 0 (0 = configured)'
        values[name] = value
    lim = limits
    bound = lim.max_effort_n or MAX_EFFORT_RANGE
    ranges = {'time_budget_s': (0.0, lim.max_time_budget_s, 'max_time_budget_s'),
              'b_max_m': (0.0, lim.max_b_m, 'max_b_m'),
              'pulse_min_s': (lim.min_pulse_s, lim.max_pulse_s, 'min_pulse_s/max_pulse_s'),
              'pulse_max_s': (lim.min_pulse_s, lim.max_pulse_s, 'min_pulse_s/max_pulse_s'),
              'duration_s': (0.0, lim.max_duration_s, 'max_duration_s'),
              'control_period_s': (lim.min_control_period_s, lim.max_control_period_s,
                                   'min_control_period_s/max_control_period_s'),
              'p2': (lim.min_stage2_gain, lim.max_stage2_gain, 'min/max_stage2_gain'),
              'd2': (lim.min_stage2_gain, lim.max_stage2_gain, 'min/max_stage2_gain')}
    for name, (lo, hi, key) in ranges.items():
        value = values[name]
        if value > hi:
            return f'options.{name} = {value} exceeds its limit {hi} (limits.{key})'
        if 0.0 < value < lo:
            return f'options.{name} = {value} is below its limit {lo} (limits.{key})'
    effort = values['max_effort_n']
    if effort > bound:
        return (f'options.max_effort_n = {effort} N exceeds the force bound limits.max_effort_n'
                f' = {bound:g} N' + ('' if lim.max_effort_n else ' (none configured: its range)'))
    if 0.0 < effort < lim.min_effort_n:
        return (f'options.max_effort_n = {effort} N is below limits.min_effort_n = '
                f'{lim.min_effort_n} N')
    direct = objective in DIRECT_OBJECTIVES
    name = OBJECTIVE_NAMES.get(objective, str(objective))
    for field_name in (SECH_OPTIONS if direct else DIRECT_OPTIONS):
        if values[field_name] > 0.0:
            return (f"options.{field_name} is a bound of the paper's sech pulses, not used by "
                    f'the {name} objective' if direct else
                    f'options.{field_name} is not supported by the paper_k objective '
                    '(used by min_time / min_effort only)')
    if direct:
        duration = values['duration_s'] or duration_s
        period = values['control_period_s'] or control_period_s
        if duration and period and duration / period > lim.max_control_ticks:
            return (f'plan too long: {duration:g} s at a control period of {period:g} s is '
                    f'{duration / period:.3g} ticks > limits.max_control_ticks = '
                    f'{lim.max_control_ticks}')
    return ''


def check_request(request: PlanMove.Request, limits: RequestLimits, epsilon: float,
                  direct: bool = False) -> str:
    """
    Return '' for a request's state and target inside ``limits``, else the specific reason.

    Checks every state field for NaN/inf, the target (:func:`check_target`), the slider range
    of the start, the start state (at rest at q1_target, as the end of stage 1 leaves it;
    ``direct``: at rest anywhere in the range, the direct move starts from it), and the one
    unreachable case the physics decides at once: q2 on sin q2 = 0 with q2_dot = 0 stays
    there whatever the slider does (eq. 3), so any other goal (modulo 2 pi, ``epsilon`` rad)
    cannot be reached. The options are :func:`check_options`' (``job_from_request``).
    """
    state = [float(v) for v in request.state]
    names = ('q1', 'q2', 'q1_dot', 'q2_dot')
    for name, value in zip(names, state):
        if not math.isfinite(value):
            return f'state.{name} = {value} is not finite'
    q1d, q2d = float(request.q1_target), float(request.q2_target)
    lim = limits
    if not lim.q1_min <= state[0] <= lim.q1_max:
        return (f'state.q1 = {state[0]} m is outside the slider range '
                f'[{lim.q1_min}, {lim.q1_max}] m (limits.q1_min/q1_max)')
    why = check_target(q1d, q2d, lim)
    if why:
        return why
    if abs(state[1]) > lim.max_abs_q2:
        return f'|state.q2| = {abs(state[1])} rad exceeds limits.max_abs_q2 = {lim.max_abs_q2}'
    if not direct and abs(state[0] - q1d) > lim.max_start_offset:
        return (f'start state not at the end of stage 1: |q1 - q1_target| = '
                f'{abs(state[0] - q1d):.3g} m > limits.max_start_offset = {lim.max_start_offset}')
    if abs(state[2]) > lim.max_start_q1_speed:
        return (f'start state not at rest: |q1_dot| = {abs(state[2]):.3g} m/s > '
                f'limits.max_start_q1_speed = {lim.max_start_q1_speed}')
    if abs(state[3]) > lim.max_start_q2_speed:
        return (f'|q2_dot| = {abs(state[3]):.3g} rad/s > limits.max_start_q2_speed = '
                f'{lim.max_start_q2_speed}')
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
    """
    The arguments of one planner call, decoded and checked from a request.

    ``objective`` is the PlanOptions constant resolved (never DEFAULT); the paper's k uses
    ``params`` (its ``max_effort`` the request's bound or the configured one); the direct
    objectives use ``direct`` (a ``DirectParams``), ``max_effort_n`` (N), ``duration_s`` (s;
    min_effort: the duration, min_time: the longest allowed) and ``control_period_s`` (s).
    ``p2``, ``d2`` are the stage-2 gains of the loop that will execute the plan (the
    request's ``options.p2`` / ``d2``, else the configured ``controller.p2`` / ``d2``).
    """

    x_start: tuple[float, float, float, float]
    q1d: float
    q2d: float
    params: PlannerParams
    seed: int
    time_budget_s: float
    objective: int = PlanOptions.OBJECTIVE_PAPER_K
    direct: Any = None
    max_effort_n: Optional[float] = None
    duration_s: Optional[float] = None
    control_period_s: float = 1e-3
    p2: float = TrackingGains.p2
    d2: float = TrackingGains.d2

    @property
    def objective_name(self) -> str:
        """'paper_k', 'min_time' or 'min_effort'."""
        return OBJECTIVE_NAMES[self.objective]


def job_from_request(request: PlanMove.Request, params: PlannerParams,
                     limits: Optional[RequestLimits] = None, direct: Any = None,
                     default_objective: int = PlanOptions.OBJECTIVE_PAPER_K,
                     control_period_s: float = 1e-3,
                     gains: TrackingGains = TrackingGains()) -> tuple[Optional[PlanJob], str]:
    """
    Return ``(job, '')`` for a request the planner can run, ``(None, reason)`` otherwise.

    Zero / negative option fields mean "the configured value" (PlanOptions.msg):
    ``OBJECTIVE_DEFAULT`` is ``default_objective``; the direct objectives take their defaults
    from ``direct`` (``DirectParams``; None: they are refused) and ``control_period_s``;
    ``max_effort_n`` bounds the plan of any objective (default the configured force bound,
    ``params.max_effort`` / ``direct.max_effort_n``; a min_time move without any is refused).
    Options an objective does not use (a control period or a duration for the paper's k;
    pulse bounds for a direct move) are refused with a reason rather than silently ignored.
    With ``limits`` the request is also checked by :func:`check_request` (ranges, rest,
    reachability); the planners repeat the finiteness checks of the state and target.
    The job's stage-2 gains are the request's ``options.p2`` / ``options.d2`` (the controller
    sends the gains that will execute the plan), else ``gains`` (the configured ones).
    """
    opts = request.options
    # the stage-2 gains the plan is made for: the request's (the executing controller's), else
    # the configured ones
    gains = TrackingGains(p2=float(opts.p2) if opts.p2 > 0.0 else float(gains.p2),
                          d2=float(opts.d2) if opts.d2 > 0.0 else float(gains.d2))
    if opts.objective not in SUPPORTED_OBJECTIVES:
        return None, (f'objective {opts.objective} is not supported (PlanOptions: '
                      'OBJECTIVE_DEFAULT, _PAPER_K, _MIN_TIME or _MIN_EFFORT)')
    objective = int(opts.objective) or int(default_objective)
    is_direct = objective in DIRECT_OBJECTIVES
    if limits is not None:
        eps = direct.accept_cost if (is_direct and direct is not None) else params.epsilon
        why = check_request(request, limits, eps, direct=is_direct)
        if not why:
            duration = None
            if is_direct and direct is not None:
                duration = (direct.duration_s if objective == PlanOptions.OBJECTIVE_MIN_EFFORT
                            else direct.max_duration_s)
            why = check_options(opts, limits, objective, duration, control_period_s)
        if why:
            return None, why
    else:
        for name in FLOAT_OPTIONS:
            value = float(getattr(opts, name))
            if not math.isfinite(value) or value < 0.0:
                return None, f'options.{name} = {value} must be finite and >= 0 (0 = configured)'
    x = tuple(float(v) for v in request.state)
    q1d, q2d = float(request.q1_target), float(request.q2_target)
    if is_direct:
        name = OBJECTIVE_NAMES[objective]
        if direct is None:
            return None, f'objective {name} is not available in this planner'
        for field_name in ('b_max_m', 'pulse_min_s', 'pulse_max_s'):
            if float(getattr(opts, field_name)) > 0.0:
                return None, (f"options.{field_name} is a bound of the paper's sech pulses, "
                              f'not used by the {name} objective')
        seed = int(opts.seed) if opts.seed >= 0 else int(direct.seed)
        budget = float(opts.time_budget_s) if opts.time_budget_s > 0.0 \
            else float(direct.time_budget_s)
        effort = float(opts.max_effort_n) if opts.max_effort_n > 0.0 else None
        duration = float(opts.duration_s) if opts.duration_s > 0.0 else None
        period = float(opts.control_period_s) if opts.control_period_s > 0.0 \
            else float(control_period_s)
        dp = direct
        if objective == PlanOptions.OBJECTIVE_MIN_TIME and effort is None \
                and not dp.max_effort_n > 0.0:
            return None, ('min_time needs a force bound: options.max_effort_n > 0 N, or the '
                          'force bound limits.max_effort_n (0 = none)')
        if objective == PlanOptions.OBJECTIVE_MIN_TIME and duration is not None:
            if duration < dp.min_duration_s:
                return None, (f'options.duration_s = {duration} s is below the shortest plan '
                              f'direct.min_duration_s = {dp.min_duration_s} s')
            dp = replace(dp, max_duration_s=duration)   # min_time: the longest allowed
        return PlanJob(x, q1d, q2d, params, seed, budget, objective, dp, effort, duration,
                       period, float(gains.p2), float(gains.d2)), ''
    for field_name in ('control_period_s', 'duration_s'):
        if float(getattr(opts, field_name)) > 0.0:
            return None, (f'options.{field_name} is not supported by the paper_k objective '
                          '(used by min_time / min_effort only)')
    pp = params
    if opts.max_effort_n > 0.0:
        pp = replace(pp, max_effort=float(opts.max_effort_n))
    if opts.b_max_m > 0.0:
        pp = replace(pp, b_min=-float(opts.b_max_m), b_max=float(opts.b_max_m))
    if opts.pulse_min_s > 0.0:
        pp = replace(pp, w_min=float(opts.pulse_min_s))
    if opts.pulse_max_s > 0.0:
        # the request's bound on the pulses, bounded force or not
        pp = replace(pp, w_max=float(opts.pulse_max_s), w_max_bounded=float(opts.pulse_max_s))
    if not pp.w_min < pp.w_max:
        return None, (f'pulse bounds empty: pulse_min_s = {pp.w_min} s is not below '
                      f'pulse_max_s = {pp.w_max} s (options or configured)')
    seed = int(opts.seed) if opts.seed >= 0 else int(params.seed)
    budget = float(opts.time_budget_s) if opts.time_budget_s > 0.0 else params.time_budget_s
    return PlanJob(x, q1d, q2d, pp, seed, budget, p2=float(gains.p2), d2=float(gains.d2)), ''


@dataclass(frozen=True)
class Answer:
    """
    A planner result with what every PlanMove response carries besides it (issue 7).

    ``result`` is a :class:`PlanResult` (paper's k) or a ``DirectPlan``; ``objective`` the
    PlanOptions constant used; ``family`` / ``parameters`` the reference (``'sech2'``:
    [q1d, B1, B2, tm, tf]); ``duration_s`` (s), ``effort_n2s`` (∫τ1² dt, N² s) and
    ``peak_force_n`` (N) of the planned sampled closed loop (NaN: not computed / failure).
    """

    result: Any
    objective: int = PlanOptions.OBJECTIVE_PAPER_K
    family: str = ''
    parameters: tuple[float, ...] = ()
    duration_s: float = math.nan
    effort_n2s: float = math.nan
    peak_force_n: float = math.nan


def sech_answer(result: PlanResult, job: PlanJob, effort_n2s: float = math.nan,
                peak_force_n: float = math.nan) -> Answer:
    """Return the :class:`Answer` of a paper-style plan (parameters [q1d, B1, B2, tm, tf])."""
    if not result.success:
        return Answer(result, job.objective)
    return Answer(result, job.objective, SECH_FAMILY,
                  (job.q1d, float(result.b1), float(result.b2), float(result.tm),
                   float(result.tf)), float(result.tf), effort_n2s, peak_force_n)


def direct_answer(plan: Any, job: PlanJob) -> Answer:
    """Return the :class:`Answer` of a ``DirectPlan`` (its own family and parameters)."""
    if not plan.success:
        return Answer(plan, job.objective)
    return Answer(plan, job.objective, str(plan.family),
                  tuple(float(v) for v in plan.parameters), float(plan.duration_s),
                  float(plan.effort_n2s), float(plan.peak_force_n))


#: PlanOptions fields, in the order :func:`request_key` reads them.
#: Every PlanOptions field, read from the interface itself (a field added there is part of the
#: question at once: a hand-kept list missed the stage-2 gains p2 / d2).
OPTION_FIELDS = tuple(PlanOptions.get_fields_and_field_types())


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


def fill_response(response: PlanMove.Response, answer) -> PlanMove.Response:
    """
    Copy an :class:`Answer` (or a bare :class:`PlanResult`) into a PlanMove response.

    NaN where a failure (or a method) has no value: a direct plan has no B1, B2, tm or DE
    generations (b1 = b2 = tm = NaN, generations 0); its ``tf`` is its duration and its
    ``cost`` the terminal error |q2(tf) − q2_goal| + |q̇2(tf)| of the sampled loop. The new
    effort fields are 0 when not computed (Plan.msg).
    """
    if not isinstance(answer, Answer):
        answer = Answer(answer)
    result = answer.result
    response.success = bool(result.success)
    response.reason = '' if result.success else (result.reason or 'planner failed')
    direct = hasattr(result, 'parameters')
    if direct:
        response.b1 = response.b2 = response.tm = math.nan
        response.tf = _f(result.duration_s) if result.success else math.nan
        response.generations = 0
    else:
        response.b1, response.b2 = _f(result.b1), _f(result.b2)
        response.tm, response.tf = _f(result.tm), _f(result.tf)
        response.generations = int(result.generations)
    response.cost = _f(result.cost)
    response.evaluations = int(result.evaluations)
    response.wall_s = _f(result.wall_s)
    response.q2_goal = _f(result.q2_goal)
    response.seed = int(result.seed)
    response.objective = int(answer.objective)
    response.family = answer.family
    response.parameters = [float(v) for v in answer.parameters]
    response.duration_s = _f(answer.duration_s) if result.success else math.nan
    for name in ('effort_n2s', 'peak_force_n'):
        value = float(getattr(answer, name))
        setattr(response, name, value if math.isfinite(value) else 0.0)
    return response


#: The PlanMove response fields, all of which Plan.msg repeats.
RESPONSE_FIELDS = ('success', 'reason', 'b1', 'b2', 'tm', 'tf', 'cost', 'evaluations',
                   'generations', 'wall_s', 'q2_goal', 'seed', 'objective', 'family',
                   'parameters', 'duration_s', 'effort_n2s', 'peak_force_n')


def plan_msg(request: PlanMove.Request, response: PlanMove.Response) -> Plan:
    """Return the ``planner/plans`` message: the request it answers and the response fields."""
    msg = Plan()
    msg.header.stamp = request.stamp
    msg.start_state = [float(v) for v in request.state]
    msg.q1_target = float(request.q1_target)
    msg.q2_target = float(request.q2_target)
    for name in RESPONSE_FIELDS:
        setattr(msg, name, getattr(response, name))
    return msg


def response_dict(response: PlanMove.Response) -> dict[str, Any]:
    """Return a PlanMove response (or a Plan message) as a dict keyed by its field names
    (JSON-safe: NaN → None; a nested message such as a Plan's header is left out)."""
    out: dict[str, Any] = {}
    for name in response.get_fields_and_field_types():
        value = getattr(response, name)
        if hasattr(value, 'get_fields_and_field_types'):
            continue
        if isinstance(value, float) and not math.isfinite(value):
            value = None
        elif not isinstance(value, (bool, int, float, str)):
            value = [float(v) for v in value]   # float64[] (an array.array)
        out[name] = value
    return out
