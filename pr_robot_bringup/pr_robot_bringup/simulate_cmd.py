"""
``pr-robot simulate``: one whole two-stage move offline (no ROS graph), as JSON and/or a plot.

Examples::

    pr-robot simulate --case case1 --json
    pr-robot simulate --x0 1 -0.785 0 0 --target 0 0.785 --seed 3 --plot move.png
    pr-robot simulate --case case2 --control-period 0.001 --json
    pr-robot simulate --case case3 --plan-latency 0.2 --json
    pr-robot simulate --case case3 --objective min_time --control-period 0.001 --json
    pr-robot simulate --case case2 --objective min_effort --control-period 0.001 --json

``--objective`` (issue 7): ``paper_k`` (default) is the paper's two-stage method; ``min_time``
(shortest move under |tau1| <= --max-effort, default direct.max_effort_n = 2 N) and
``min_effort`` (least integral of tau1^2 at --duration; default with --case: the paper's total
maneuver time of that case, paper.final_s, else direct.duration_s) run the direct planner from
the start state (no stage 1; docs/direct.md). The summary's ``objective``, ``duration_s``
(start to tf), ``effort_n2s`` and ``peak_force_n`` describe the executed move.

Units: x0 = [q1, q2, q1_dot, q2_dot] in m, rad, m/s, rad/s; target = [q1d, q2d] in m, rad;
times in s. With ``--json`` exactly one JSON object (the summary of
:meth:`pr_robot_control.offline.SimResult.summary`) goes to stdout; logs go to stderr.
Exit 0 when the move reached DONE, 1 when it failed (the reason is logged), 2 on bad usage.
"success" says the move went through stage 2 and the hold; its accuracy is "final.error"
(a warning is logged when an error exceeds 1e-3).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from typing import Any, Optional

LOG = logging.getLogger('pr-robot.simulate')
#: A finished move whose errors at tf exceed this (m, rad, m/s, rad/s) is logged as a warning;
#: "success" itself only says the move went through stage 2 and the hold to DONE.
ACCURACY_WARN = 1e-3


def register(subparsers: Any) -> None:
    """Add the ``simulate`` subcommand to the ``pr-robot`` parser."""
    parser = subparsers.add_parser(
        'simulate', help='run one two-stage move offline (stage 1, plan, stage 2, hold)',
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    where = parser.add_mutually_exclusive_group()
    where.add_argument('--case', help='a case of config/cases.yaml (case1, case2, case3)')
    where.add_argument('--x0', nargs=4, type=float, metavar=('Q1', 'Q2', 'DQ1', 'DQ2'),
                       help='initial state (m, rad, m/s, rad/s); needs --target')
    parser.add_argument('--target', nargs=2, type=float, metavar=('Q1D', 'Q2D'),
                        help='target (m, rad); with --x0 (or to override a case target)')
    parser.add_argument('--seed', type=int, default=0, help='planner seed (default 0)')
    parser.add_argument('--json', action='store_true', help='print the summary as one JSON '
                        'object on stdout')
    parser.add_argument('--plot', metavar='FILE.png', help='save the paper-style figure')
    parser.add_argument('--control-period', type=float, metavar='S', default=None,
                        help='hold tau1 for S seconds (sampled control, as the nodes do); '
                             'default: the law acts continuously inside each RK4 step')
    parser.add_argument('--hold', type=float, metavar='S', default=None,
                        help='hold q1 at q1d for S seconds after tf (default: controller.hold_s)')
    parser.add_argument('--plan-latency', type=float, metavar='S', default=0.0,
                        help='start stage 2 S seconds after the switch (q1 held meanwhile), as '
                             'when the planner runs on a ROS graph (default 0)')
    parser.add_argument('--no-predict', action='store_true',
                        help='with --plan-latency: plan from the state measured at the switch '
                             'instead of the state predicted at the start of stage 2')
    parser.add_argument('--mode', choices=('paper', 'corrected'), default=None,
                        help="stage 2: 'paper' open loop, or 'corrected' re-planned from the "
                             'measured state (issue 7; default: correction.mode of the '
                             'parameters file)')
    parser.add_argument('--plant', nargs='*', default=(), metavar='NAME=FACTOR',
                        help='simulate a robot whose parameters differ from the model the '
                             'controller and planner use, e.g. --plant m2=1.1')
    parser.add_argument('--noise', type=float, metavar='SIGMA', default=0.0,
                        help='sigma (m, rad) of Gaussian noise on the measured q1, q2 '
                             '(needs --control-period)')
    parser.add_argument('--noise-seed', type=int, default=0, help='noise RNG seed (default 0)')
    parser.add_argument('--objective', choices=('paper_k', 'min_time', 'min_effort'),
                        default='paper_k',
                        help="paper_k: the paper's two-stage method (default); min_time / "
                             'min_effort: the direct planner (issue 7)')
    parser.add_argument('--max-effort', type=float, metavar='N', default=None,
                        help='direct objectives: bound on |tau1| (default direct.max_effort_n)')
    parser.add_argument('--duration', type=float, metavar='S', default=None,
                        help="min_effort: the move's duration (default: the case's "
                             'paper.final_s, else direct.duration_s)')
    parser.add_argument('--dt', type=float, metavar='S', default=1e-3,
                        help='integration step (default 0.001 s)')
    parser.add_argument('--params', metavar='FILE',
                        help='parameters file (default: config/pr_robot.yaml)')
    parser.add_argument('--cases', metavar='FILE', help='cases file (default: config/cases.yaml)')
    parser.set_defaults(func=run, parser=parser)


def load_planner_params(path: Optional[str]) -> Any:
    """Return the planner's ``PlannerParams`` from the ``pr_planner`` section of ``path``."""
    from pr_robot_planner import de_planner
    loader = getattr(de_planner, 'load_planner_params', None)
    if loader is not None:
        return loader(path)
    from pr_robot_model.params import from_section, load_section
    return from_section(de_planner.PlannerParams, load_section('pr_planner', path), 'planner')


def parse_factors(items) -> dict[str, float]:
    """Return {'m2': 1.1, ...} from ['m2=1.1', ...]; ValueError on a bad item or name."""
    from dataclasses import fields

    from pr_robot_model.params import RobotParams
    known = {f.name for f in fields(RobotParams)}
    out = {}
    for item in items:
        name, sep, value = item.partition('=')
        if not sep or name not in known:
            raise ValueError(f'bad --plant item {item!r}: need NAME=FACTOR, NAME in '
                             f'{sorted(known)}')
        factor = float(value)
        if not (math.isfinite(factor) and factor > 0.0):
            raise ValueError(f'bad --plant factor in {item!r}: need a positive number')
        out[name] = factor
    return out


def _resolve_move(args: argparse.Namespace) -> tuple[str, list[float], list[float]]:
    """Return (case label, x0, target) from the arguments, or raise ValueError (bad usage)."""
    if args.case is not None:
        from pr_robot_model.params import load_cases
        cases = load_cases(args.cases)
        if args.case not in cases:
            raise ValueError(f'unknown case {args.case!r} (known: {", ".join(sorted(cases))})')
        case = cases[args.case]
        target = list(args.target) if args.target is not None else case['target']
        if args.duration is None and args.objective == 'min_effort':
            args.duration = case['paper'].get('final_s')
        return args.case, case['x0'], target
    if args.x0 is None or args.target is None:
        raise ValueError('give --case NAME, or both --x0 Q1 Q2 DQ1 DQ2 and --target Q1D Q2D')
    return 'custom', list(args.x0), list(args.target)


def _human(summary: dict[str, Any], reason: str) -> str:
    """Return a short readable report of a run's summary."""
    def fmt(values: Optional[list[float]]) -> str:
        return '-' if values is None else '[' + ', '.join(f'{v:+.5f}' for v in values) + ']'
    s1, plan, s2 = summary['stage1'], summary['plan'], summary['stage2']
    lines = [f"{summary['case']}: x0={fmt(summary['x0'])} target={fmt(summary['target'])} "
             f"-> {'DONE' if summary['success'] else 'FAILED: ' + reason}"]
    if s1['end_s'] is not None and s1['max_abs_force'] is not None:
        lines.append(f"  stage 1 ends {s1['end_s']:.3f} s at {fmt(s1['state'])}, "
                     f"max |tau1| {s1['max_abs_force']:.3f} N")
    if summary.get('objective', 'paper_k') != 'paper_k':
        if plan['tf'] is not None:
            lines.append(f"  {summary['objective']} plan: {plan.get('family')} "
                         f"tf={plan['tf']:.4f} s k={plan['cost']:.2e} q2_goal={plan['q2_goal']:.5f} "
                         f"({plan['evaluations']} evaluations, {plan['wall_s']:.3f} s)")
    elif plan['tf'] is not None:
        lines.append(f"  plan b1={plan['b1']:+.5f} b2={plan['b2']:+.5f} tm={plan['tm']:.4f} "
                     f"tf={plan['tf']:.4f} k={plan['cost']:.2e} q2_goal={plan['q2_goal']:.5f} "
                     f"({plan['evaluations']} evaluations, {plan['wall_s']:.3f} s)")
    if s2['end_s'] is not None:
        err = summary['final']['error']
        lines.append(f"  stage 2 ends {s2['end_s']:.3f} s, max |tau1| {s2['max_abs_force']:.3f} N;"
                     f" errors at tf q1 {err['q1']:+.2e} m, q2 {err['q2']:+.2e} rad, "
                     f"dq1 {err['dq1']:+.2e} m/s, dq2 {err['dq2']:+.2e} rad/s")
    if summary.get('effort_n2s') is not None:
        lines.append(f"  move {summary['duration_s']:.3f} s, integral tau1^2 "
                     f"{summary['effort_n2s']:.4g} N^2 s, peak |tau1| "
                     f"{summary['peak_force_n']:.3f} N")
    if summary['hold']['state'] is not None:
        lines.append(f"  after {summary['hold']['duration_s']:.2f} s hold: "
                     f"{fmt(summary['hold']['state'])}")
    return '\n'.join(lines)


def run(args: argparse.Namespace) -> int:
    """Run the ``simulate`` subcommand; return the exit code (0 done, 1 failed, 2 bad usage)."""
    logging.basicConfig(stream=sys.stderr, level=logging.INFO, format='%(name)s: %(message)s')
    parser = args.parser
    try:
        case, x0, target = _resolve_move(args)
    except (ValueError, FileNotFoundError) as exc:
        parser.error(str(exc))
    numbers = list(x0) + list(target)
    if not all(math.isfinite(v) for v in numbers):
        parser.error(f'x0 and target must be finite numbers, got {numbers}')
    for name in ('control_period', 'hold', 'dt', 'plan_latency', 'max_effort', 'duration'):
        value = getattr(args, name)
        if value is not None and not (math.isfinite(value) and value >= 0.0
                                      and (value > 0.0 or name in ('hold', 'plan_latency'))):
            parser.error(f'--{name.replace("_", "-")} must be a positive number, got {value}')

    from pr_robot_model.params import load_robot

    from pr_robot_control.correction import load_correction
    from pr_robot_control.laws import load_gains
    from pr_robot_control.offline import simulate
    try:
        robot = load_robot(args.params)
        gains = load_gains(args.params)
        planner_params = load_planner_params(args.params)
        correction = load_correction(args.params)
        direct_params = None
        if args.objective != 'paper_k':
            from pr_robot_planner.direct_planner import load_direct_params
            direct_params = load_direct_params(args.params)
    except (ValueError, FileNotFoundError) as exc:
        parser.error(f'bad parameters file: {exc}')
    try:
        plant = robot.scaled(**parse_factors(args.plant))
    except ValueError as exc:
        parser.error(str(exc))
    if args.noise < 0.0 or not math.isfinite(args.noise) or (
            args.noise > 0.0 and args.control_period is None):
        parser.error('--noise must be >= 0 and needs --control-period')
    mode = args.mode or correction.mode
    if args.objective != 'paper_k':
        if args.mode == 'corrected':
            parser.error('--mode corrected re-plans the sech reference: use it with '
                         '--objective paper_k')
        mode = 'paper'

    result = simulate(x0, target, robot, gains, planner_params, args.seed, dt=args.dt,
                      control_period=args.control_period, hold_s=args.hold, case=case,
                      plan_latency_s=args.plan_latency, predict=not args.no_predict,
                      mode=mode, correction=correction, plant=plant, noise_std=args.noise,
                      noise_seed=args.noise_seed, objective=args.objective,
                      direct_params=direct_params, max_effort_n=args.max_effort,
                      duration_s=args.duration)
    summary = result.summary()
    if result.success:
        LOG.info('%s: done in %.3f s wall time', case, result.wall_s)
        worst = max(abs(v) for v in summary['final']['error'].values())
        if worst > ACCURACY_WARN:
            LOG.warning('%s: final error at tf up to %.2e (> %g): see final.error', case, worst,
                        ACCURACY_WARN)
    else:
        LOG.error('%s: move failed: %s', case, result.reason)
    if args.plot:
        from pr_robot_bringup.plotting import plot_run
        mode = ('continuous law' if args.control_period is None
                else f'force held {args.control_period:g} s')
        title = (f'{case}: x0 = [{", ".join(f"{v:.4g}" for v in x0)}] → '
                 f'(q1d, q2d) = ({target[0]:.4g} m, {target[1]:.4g} rad), seed {args.seed}, '
                 f'{mode}')
        plot_run(result.t, result.x, result.tau1, result.events(), result.reference(),
                 path=args.plot, title=title, q1d=target[0], q2d=target[1],
                 q2_goal=result.q2_goal)
        LOG.info('figure written to %s', args.plot)
    if args.json:
        sys.stdout.write(json.dumps(summary) + '\n')
    else:
        print(_human(summary, result.reason))
    return 0 if result.success else 1
