"""
The one rule for what the ``pr-robot`` verbs accept (issue 16.5).

Every numeric argument has a finite range, documented in its ``--help`` line and checked before
any work starts. Where an option sets a parameter of the suite, its range is that parameter's
``metadata['range']`` in the parameter schema (one definition: ``--hold`` is
``controller.hold_s``, ``--dt`` is ``sim.dt_s``, ...); the options that set no parameter have
their range in :data:`CLI_BOUNDS`. A value outside gives one line naming the option, the value
and what is allowed, and exit 2 (the parser's ``error``); so do a bad parameters or cases file
and a move outside the configured slider range (:func:`check_move`). The work a run may need
is bounded too (:func:`check_steps`: at most :data:`MAX_STEPS` integration steps), so a tiny
step is refused, not a hang.

Negative numbers in any notation (``-1e3``, ``-.5``, ``-inf``) are values, not options
(:data:`NEGATIVE_NUMBER`, installed by ``cli.OneLineErrorParser``); ``inf`` and ``nan`` are
refused wherever a finite number is expected.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, fields
import functools
import importlib
import math
import re
from typing import Any, Optional, Sequence

#: argparse takes ``-1``, ``-.5`` for numbers but ``-1e3`` or ``-inf`` for options; this
#: pattern (any float Python reads) makes every parser take them as values.
NEGATIVE_NUMBER = re.compile(
    r'^-(?:(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|inf|infinity|nan)$', re.IGNORECASE)

#: Largest number of integration steps (samples) one offline move may need, counted from the
#: longest the move can last (stage-1 timeout + latency + longest plan + hold) over the step.
#: Measured: ~61 us of CPU and ~380 B per step (case1 --dt 1e-4, 350,000 steps: 25.7 s user
#: CPU, max RSS 326 MB, against 6.6 s and 205 MB at 1 ms), so 1e6 steps are about a minute and
#: 0.6 GB; the shipped cases' bound is 86,000 steps (60 s + 16 s + 10 s at 1 ms).
MAX_STEPS = 1_000_000


@dataclass(frozen=True)
class Bound:
    """A closed range ``lo..hi`` (``lo_open``: ``lo`` itself excluded), in ``unit``.

    ``source`` names the parameter the range comes from ('' for a CLI-only option);
    ``also`` lists special values allowed outside it (``--seed -1``: the planner's own).
    """

    lo: float
    hi: float
    unit: str = ''
    source: str = ''
    lo_open: bool = False
    integer: bool = False
    also: tuple = ()

    def allowed(self) -> str:
        """'0..10000 s (controller.hold_s)', '> 0 and <= 1 s (...)', ..."""
        num = (lambda v: f'{int(v)}') if self.integer else (lambda v: f'{v:g}')
        text = (f'> {num(self.lo)} and <= {num(self.hi)}' if self.lo_open
                else f'{num(self.lo)}..{num(self.hi)}')
        if self.unit:
            text += f' {self.unit}'
        if self.also:
            text += ', or ' + ', '.join(f'{v:g}' for v in self.also)
        if self.source:
            text += f' ({self.source})'
        return text

    def contains(self, value: float) -> bool:
        """True when ``value`` is a finite number inside the range (or one of ``also``)."""
        if value in self.also:
            return True
        if isinstance(value, float) and not math.isfinite(value):
            return False
        if self.integer and value != int(value):
            return False
        above = value > self.lo if self.lo_open else value >= self.lo
        return above and value <= self.hi

    def check(self, name: str, value: float) -> None:
        """``UsageError`` (one line) unless ``value`` is inside."""
        if not self.contains(value):
            raise UsageError(f'{name} {value:g} is outside the allowed {self.allowed()}')


class UsageError(ValueError):
    """A bad argument or input file: one line, exit 2."""


@dataclass(frozen=True)
class Schema:
    """The range of a schema field: ``module:cls.field``, YAML key ``key``."""

    module: str
    cls: str
    field: str
    key: str
    unit: str = ''
    lo_open: bool = False
    also: tuple = ()


#: The options that set a parameter: their range is the schema's (imported when needed).
SCHEMA_BOUNDS: dict[str, Schema] = {
    'hold': Schema('pr_robot_control.laws', 'ControlGains', 'hold_s', 'controller.hold_s', 's'),
    'dt': Schema('pr_robot_sim.sim_node', 'SimNodeParams', 'dt_s', 'sim.dt_s', 's'),
    'control_period': Schema('pr_robot_control.correction', 'CorrectionParams',
                             'control_period_s', 'correction.control_period_s', 's',
                             lo_open=True),
    'latency': Schema('pr_robot_control.correction', 'CorrectionParams', 'latency_s',
                      'correction.latency_s', 's'),
    'max_effort': Schema('pr_robot_model.params', 'ForceLimit', 'max_effort_n',
                         'limits.max_effort_n', 'N'),   # 0 = none
    'duration': Schema('pr_robot_planner.direct_planner', 'DirectParams', 'duration_s',
                       'direct.duration_s', 's'),
    'seed': Schema('pr_robot_planner.de_planner', 'PlannerParams', 'seed', 'planner.seed'),
    'rt_priority': Schema('pr_robot_runtime.ros_io', 'SpinSettings', 'rt_priority',
                          'spin.rt_priority'),
    # pr-robot plan: PlanOptions fields, 0 (or -1 for the seed) = the planner's own
    'plan_seed': Schema('pr_robot_planner.de_planner', 'PlannerParams', 'seed',
                        'planner.seed', also=(-1,)),
    'plan_duration': Schema('pr_robot_planner.direct_planner', 'DirectParams', 'duration_s',
                            'direct.duration_s', 's', also=(0.0,)),
    'plan_max_effort': Schema('pr_robot_model.params', 'ForceLimit', 'max_effort_n',
                              'limits.max_effort_n', 'N'),
}

#: The options that set no parameter of the suite: their ranges, defined here.
CLI_BOUNDS: dict[str, Bound] = {
    'noise': Bound(0.0, 1.0, 'm, rad'),
    'noise_seed': Bound(0, 2 ** 32 - 1, integer=True),
    'plan_latency': Bound(0.0, 60.0, 's'),
    'timeout': Bound(1.0, 86400.0, 's'),
    'wait': Bound(0.1, 3600.0, 's'),
    'connect_timeout': Bound(0.1, 3600.0, 's'),
    'robots': Bound(1, 16, integer=True),
    'seeds': Bound(1, 10000, integer=True),
    'workers': Bound(1, 64, integer=True),
    'errors': Bound(-0.999, 999.0, source='the plant factor 1 + e is 1e-3..1e3'),
    'factor': Bound(1e-3, 1e3),
    # pr-robot bag play
    'rate': Bound(1e-3, 1e3),
    'start_offset': Bound(0.0, 1e9, 's'),
    'delay': Bound(0.0, 3600.0, 's'),
    'wait_for_subscribers': Bound(0.0, 3600.0, 's'),
    'clock': Bound(0.1, 1e4, 'Hz'),
    'max_loops': Bound(0, 1_000_000, integer=True),
    'q1_dot': Bound(-10.0, 10.0, 'm/s'),
    'q2_dot': Bound(-100.0, 100.0, 'rad/s'),
}


@functools.lru_cache(maxsize=None)
def bound(name: str) -> Bound:
    """The :class:`Bound` of ``name`` (a key of :data:`SCHEMA_BOUNDS` or :data:`CLI_BOUNDS`)."""
    if name in CLI_BOUNDS:
        return CLI_BOUNDS[name]
    ref = SCHEMA_BOUNDS[name]
    cls = getattr(importlib.import_module(ref.module), ref.cls)
    f = next(f for f in fields(cls) if f.name == ref.field)
    lo, hi = f.metadata['range']
    return Bound(lo, hi, ref.unit, ref.key, lo_open=ref.lo_open,
                 integer=isinstance(f.default, int) and not isinstance(f.default, bool),
                 also=ref.also)


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Adds each ranged option's allowed values to its help line (resolved at ``--help``)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ''
        name = getattr(action, 'bound', None)
        if name is not None:
            text += f' [allowed: {bound(name).allowed()}]'.replace('%', '%%')
        return text


def ranged(action: argparse.Action, name: Optional[str] = None) -> argparse.Action:
    """Give ``action`` (what ``add_argument`` returned) the range ``name`` (default: its dest)."""
    action.bound = name or action.dest
    return action


def ranged_options(parser: argparse.ArgumentParser, *dests: str) -> None:
    """:func:`ranged` for the options of ``parser`` with these dests (range named as the
    dest), and the help formatter that shows their ranges."""
    for action in parser._actions:   # noqa: SLF001 - argparse has no public list
        if action.dest in dests:
            ranged(action)
    parser.formatter_class = HelpFormatter


def check_args(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Check every ranged option of ``parser`` that was given; ``parser.error`` on the first
    value outside (one line, exit 2). Defaults are not checked (a unit test does)."""
    for action in parser._actions:   # noqa: SLF001 - argparse has no public list
        name = getattr(action, 'bound', None)
        value = getattr(args, action.dest, None)
        if name is None or value is None or value == action.default:
            continue
        for v in value if isinstance(value, (list, tuple)) else [value]:
            try:
                bound(name).check(max(action.option_strings, key=len)
                                  if action.option_strings else action.dest, v)
            except UsageError as exc:
                parser.error(str(exc))


def check_steps(duration_s: float, step_s: float, what: str) -> None:
    """``UsageError`` when ``duration_s / step_s`` exceeds :data:`MAX_STEPS`."""
    steps = duration_s / step_s
    if not steps <= MAX_STEPS:
        raise UsageError(f'{what}: up to {duration_s:g} s of simulated time in steps of '
                         f'{step_s:g} s is {steps:.3g} steps, more than the {MAX_STEPS:,} '
                         'allowed (take a larger step or a shorter move)')


def slider_limits(params_file: Optional[str] = None) -> Any:
    """The configured request limits (``limits.*`` of ``pr_planner``: the slider range)."""
    from pr_robot_model.params import from_section, load_section
    from pr_robot_planner.ros_io import RequestLimits
    return from_section(RequestLimits, load_section('pr_planner', params_file), 'limits')


def check_move(x0: Sequence[float], target: Sequence[float], limits: Any,
               what: str = '') -> None:
    """
    ``UsageError`` unless x0 and the target are inside the configured ranges: q1 in
    ``limits.q1_min..q1_max``, |q2| <= ``limits.max_abs_q2`` (the planner's request limits,
    RequestLimits), the start speeds inside :data:`CLI_BOUNDS` ``q1_dot`` / ``q2_dot``.
    """
    q1 = Bound(limits.q1_min, limits.q1_max, 'm', 'limits.q1_min/q1_max')
    q2 = Bound(-limits.max_abs_q2, limits.max_abs_q2, 'rad', 'limits.max_abs_q2')
    checks = [('x0 q1', q1, x0[0]), ('x0 q2', q2, x0[1]), ('x0 q1_dot', bound('q1_dot'), x0[2]),
              ('x0 q2_dot', bound('q2_dot'), x0[3]), ('target q1', q1, target[0]),
              ('target q2', q2, target[1])]
    for name, b, value in checks:
        b.check(f'{what}{name}', float(value))


def request_bounds() -> list[Bound]:
    """The widest ranges a PlanMove state [q1, q2, q1_dot, q2_dot] and target [q1, q2] may
    have: the ranges of the planner's ``limits.*`` parameters (RequestLimits), which the
    planner then narrows to its configured values."""
    from pr_robot_planner.ros_io import RequestLimits
    meta = {f.name: f.metadata['range'] for f in fields(RequestLimits) if 'range' in f.metadata}
    q1 = Bound(meta['q1_min'][0], meta['q1_max'][1], 'm', 'range of limits.q1_min/q1_max')
    q2 = Bound(-meta['max_abs_q2'][1], meta['max_abs_q2'][1], 'rad', 'range of limits.max_abs_q2')
    dq1 = Bound(-meta['max_start_q1_speed'][1], meta['max_start_q1_speed'][1], 'm/s',
                'range of limits.max_start_q1_speed')
    dq2 = Bound(-meta['max_start_q2_speed'][1], meta['max_start_q2_speed'][1], 'rad/s',
                'range of limits.max_start_q2_speed')
    return [q1, q2, dq1, dq2, q1, q2]
