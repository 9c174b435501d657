"""
``pr-robot simulate``: one whole two-stage move offline (no ROS graph), as JSON and/or a plot.

Examples::

    pr-robot simulate --case case1 --json
    pr-robot simulate --x0 1 -0.785 0 0 --target 0 0.785 --seed 3 --plot move.png
    pr-robot simulate --case case2 --control-period 0.001 --json
    pr-robot simulate --case case3 --plan-latency 0.2 --json
    pr-robot simulate --case case3 --objective min_time --control-period 0.001 --json
    pr-robot simulate --case case2 --objective min_effort --control-period 0.001 --json

``--max-effort N`` is the run's force bound for every objective (default limits.max_effort_n,
shipped 2 N; 0 = none): the controller saturates at it, plans and re-plans keep within it, and
a plan that cannot fails (PLAN_FAILED, with the reason). The paper's open-loop simulations are
``--mode paper --max-effort 0`` (docs/reproduction.md).

``--objective`` (issue 7): ``paper_k`` (default) is the paper's two-stage method; ``min_time``
(shortest move under |tau1| <= --max-effort, default limits.max_effort_n) and
``min_effort`` (least integral of tau1^2 at --duration; default with --case: the paper's total
maneuver time of that case, paper.final_s, else direct.duration_s) run the direct planner from
the start state (no stage 1; docs/direct.md). The summary's ``objective``, ``duration_s``
(start to tf), ``effort_n2s`` and ``peak_force_n`` describe the executed move.

Units: x0 = [q1, q2, q1_dot, q2_dot] in m, rad, m/s, rad/s; target = [q1d, q2d] in m, rad;
times in s. With ``--json`` exactly one JSON object (the summary of
:meth:`pr_robot_control.offline.SimResult.summary`) goes to stdout; logs go to stderr.
Exit 0 when the move arrived, 1 when it failed or missed (the reason is logged), 2 on bad
usage. "success" is true only when the move reached DONE *and* its errors at the end of the
move ("arrival": the end of the hold, the state a MoveTo result reports) are within the
goal tolerances ``tolerance.*`` of the parameters file (default 1e-3 m, rad, m/s, rad/s),
judged as the controller node judges a goal; "error_code" / "error_name" / "error_string"
are the MoveTo result's (SUCCESSFUL 0, GOAL_TOLERANCE_VIOLATED -5, PLAN_FAILED -10, ...;
docs/nodes.md). "final.error" stays the error at tf.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from typing import Any

from pr_robot_bringup.inputs import (
    bound, check_args, check_steps, HelpFormatter, ranged, UsageError)
from pr_robot_bringup.move_args import (
    add_move_arguments, check_move_args, default_duration, params_error, resolve_move)
from pr_robot_bringup.report import human_summary
from pr_robot_model.params import CORRECTION_MODES, OBJECTIVES

LOG = logging.getLogger('pr-robot.simulate')


def register(subparsers: Any) -> None:
    """Add the ``simulate`` subcommand to the ``pr-robot`` parser."""
    parser = subparsers.add_parser(
        'simulate', help='run one two-stage move offline (stage 1, plan, stage 2, hold)',
        description=__doc__, formatter_class=HelpFormatter)
    add_move_arguments(parser, 'a case of config/cases.yaml (case1, case2, case3)')
    arg = parser.add_argument
    arg('--json', action='store_true', help='print the summary as one JSON object on stdout')
    arg('--plot', metavar='FILE.png', help='save the paper-style figure (its directory must '
        'exist; an existing file only with --overwrite)')
    arg('--overwrite', action='store_true', help='--plot may replace an existing file')
    ranged(arg('--control-period', type=float, metavar='S', default=None,
               help='hold tau1 for S seconds (sampled control, as the nodes do); default: '
                    'correction.control_period_s (1 ms) in the corrected mode, the law acting '
                    "continuously inside each RK4 step in the paper mode (as published)"))
    ranged(arg('--hold', type=float, metavar='S', default=None,
               help='hold q1 at q1d for S seconds after tf (default: controller.hold_s)'))
    ranged(arg('--plan-latency', type=float, metavar='S', default=0.0,
               help='start stage 2 S seconds after the switch (q1 held meanwhile), as when the '
                    'planner runs on a ROS graph (default 0)'))
    arg('--no-predict', action='store_true',
        help='with --plan-latency: plan from the state measured at the switch instead of the '
             'state predicted at the start of stage 2')
    arg('--mode', choices=CORRECTION_MODES, default=None,
        help="stage 2: 'paper' open loop, or 'corrected' re-planned from the measured state "
             '(issue 7; default: correction.mode of the parameters file)')
    arg('--plant', nargs='*', default=(), metavar='NAME=FACTOR',
        help='simulate a robot whose parameters differ from the model the controller and '
             'planner use, e.g. --plant m2=1.1 (FACTOR 1e-3..1e3, the scaled value inside '
             'the range of robot.NAME)')
    ranged(arg('--noise', type=float, metavar='SIGMA', default=0.0,
               help='sigma (m, rad) of Gaussian noise on the measured q1, q2 (needs '
                    '--control-period)'))
    ranged(arg('--noise-seed', type=int, default=0, help='noise RNG seed (default 0)'))
    arg('--objective', choices=OBJECTIVES, default='paper_k',
        help="paper_k: the paper's two-stage method (default); min_time / min_effort: the "
             'direct planner (issue 7)')
    ranged(arg('--max-effort', type=float, metavar='N', default=None,
               help='the force bound |tau1| <= N of this run, every objective: the '
                    "controller's saturation (stage 1 included), the plan and the re-plans "
                    "(default limits.max_effort_n, shipped 2 N; 0 = none, as in the paper's "
                    'simulations)'))
    ranged(arg('--duration', type=float, metavar='S', default=None,
               help="min_effort: the move's duration (default: the case's paper.final_s, else "
                    'direct.duration_s)'))
    ranged(arg('--dt', type=float, metavar='S', default=1e-3,
               help='integration step (default 0.001 s)'))
    parser.set_defaults(func=run, parser=parser)


def parse_factors(items) -> dict[str, float]:
    """Return {'m2': 1.1, ...} from ['m2=1.1', ...]; ValueError on a bad item or name, or a
    factor outside 1e-3..1e3 (``inputs.CLI_BOUNDS['factor']``)."""
    from dataclasses import fields

    from pr_robot_model.params import RobotParams
    known = {f.name for f in fields(RobotParams)}
    out = {}
    for item in items:
        name, sep, value = item.partition('=')
        if not sep or name not in known:
            raise UsageError(f'bad --plant item {item!r}: need NAME=FACTOR, NAME in '
                             f'{sorted(known)}')
        try:
            factor = float(value)
        except ValueError:
            raise UsageError(f'bad --plant item {item!r}: {value!r} is not a number') from None
        bound('factor').check(f'--plant {name} factor', factor)
        out[name] = factor
    return out


def work_bound_s(args: argparse.Namespace, gains: Any, planner_params: Any,
                 direct_params: Any) -> float:
    """The longest simulated time the move may take (s): stage 1 until its timeout, the plan
    latency, the longest plan (two pulses of at most planner.w_max; a direct plan at most
    --duration or direct.max_duration_s) and the hold."""
    hold = args.hold if args.hold is not None else gains.hold_s
    if args.objective == 'paper_k':
        move = gains.stage1_timeout_s + args.plan_latency + 2.0 * planner_params.w_max
    else:
        move = max(args.duration or 0.0, direct_params.max_duration_s)
    return move + hold


def run(args: argparse.Namespace) -> int:
    """Run the ``simulate`` subcommand; return the exit code (0 done, 1 failed, 2 bad usage)."""
    logging.basicConfig(stream=sys.stderr, level=logging.INFO, format='%(name)s: %(message)s')
    parser = args.parser
    check_args(parser, args)
    try:
        case, x0, target = resolve_move(args)
        args.duration = default_duration(args, case)
        if args.duration is not None:
            bound('duration').check('--duration' if case == 'custom' else
                                    f'case {case} duration (paper.final_s)', args.duration)
    except (ValueError, OSError) as exc:
        parser.error(str(exc))
    if args.noise > 0.0 and args.control_period is None:
        parser.error('--noise needs --control-period (noise is drawn per control tick)')

    from pr_robot_control.correction import load_correction
    from pr_robot_control.laws import load_gains
    from pr_robot_control.offline import simulate
    from pr_robot_model.params import flat, from_section, load_robot, load_tolerance
    from pr_robot_planner.de_planner import load_planner_params
    from pr_robot_bringup.move_args import check_params_apply
    try:
        check_params_apply(args.params)
        robot = load_robot(args.params)
        tolerance = load_tolerance(args.params)
        gains = load_gains(args.params)
        planner_params = load_planner_params(args.params)
        correction = load_correction(args.params)
        direct_params = None
        if args.objective != 'paper_k':
            from pr_robot_planner.direct_planner import load_direct_params
            direct_params = load_direct_params(args.params)
    except (ValueError, OSError) as exc:
        parser.error(params_error(args.params, exc))
    if args.max_effort is not None:   # the run's one force bound, for every reader
        from dataclasses import replace
        gains = replace(gains, max_effort=args.max_effort)
        planner_params = replace(planner_params, max_effort=args.max_effort)
        correction = replace(correction, max_effort=args.max_effort)
        if direct_params is not None:
            direct_params = replace(direct_params, max_effort_n=args.max_effort)
    try:
        check_move_args(args, case, x0, target)
        plant = robot.scaled(**parse_factors(args.plant))
        from_section(type(plant), flat(plant, 'robot'), 'robot')   # the scaled values' ranges
        step = min(args.dt, args.control_period or args.dt)
        check_steps(work_bound_s(args, gains, planner_params, direct_params), step,
                    'the move')
    except ValueError as exc:
        parser.error(str(exc))
    if args.objective == 'min_time' and args.max_effort == 0.0:
        parser.error('--objective min_time needs --max-effort > 0 (0 = no bound: a '
                     'minimum-time move needs one)')
    if args.plot:
        _check_plot_path(parser, args.plot, args.overwrite)
    mode = args.mode or correction.mode   # direct objectives too: re-plans of the spline
    if args.control_period is None and mode == 'corrected' and correction.control_period_s > 0:
        # the corrected mode is defined on the sampled loop the nodes run (its re-plans model
        # the force held over correction.control_period_s): by default simulate runs that loop
        args.control_period = correction.control_period_s

    result = simulate(x0, target, robot, gains, planner_params, args.seed, dt=args.dt,
                      control_period=args.control_period, hold_s=args.hold, case=case,
                      plan_latency_s=args.plan_latency, predict=not args.no_predict,
                      mode=mode, correction=correction, plant=plant, noise_std=args.noise,
                      noise_seed=args.noise_seed, objective=args.objective,
                      direct_params=direct_params, max_effort_n=args.max_effort,
                      duration_s=args.duration, tolerance=tolerance)
    summary = result.summary()
    outcome = result.outcome
    plot_failed = False
    if outcome.success:
        LOG.info('%s: done, arrived in %.3f s wall time', case, result.wall_s)
    else:
        LOG.error('%s: move failed (%s %d): %s', case, outcome.code.name, int(outcome.code),
                  outcome.error_string)
    if args.plot:
        from pr_robot_bringup.plotting import plot_run
        mode = ('continuous law' if args.control_period is None
                else f'force held {args.control_period:g} s')
        title = (f'{case}: x0 = [{", ".join(f"{v:.4g}" for v in x0)}] → '
                 f'(q1d, q2d) = ({target[0]:.4g} m, {target[1]:.4g} rad), seed {args.seed}, '
                 f'{mode}')
        try:
            plot_run(result.t, result.x, result.tau1, result.events(), result.reference(),
                     path=args.plot, title=title, q1d=target[0], q2d=target[1],
                     q2_goal=result.q2_goal)
            LOG.info('figure written to %s', args.plot)
        except (OSError, ValueError) as exc:
            LOG.error('--plot %s: not written: %s', args.plot, exc)
            plot_failed = True
    if args.json:
        sys.stdout.write(json.dumps(summary) + '\n')
    else:
        print(human_summary(summary, outcome.error_string))
    return 0 if result.success and not plot_failed else 1


def _check_plot_path(parser: argparse.ArgumentParser, path: str, overwrite: bool) -> None:
    """Usage error unless ``path`` can take a figure: its directory exists and is writable,
    it does not exist (or ``overwrite``), its extension a format matplotlib writes (checked
    before the run, not after it)."""
    import os
    if os.path.lexists(path) and not os.path.isdir(path) and not overwrite:
        parser.error(f'--plot {path}: exists; not overwritten (give --overwrite to replace it)')
    folder = os.path.dirname(path) or '.'
    if not os.path.isdir(folder):
        parser.error(f'--plot {path}: no such directory {folder}')
    if not os.access(folder, os.W_OK):
        parser.error(f'--plot {path}: directory {folder} is not writable')
    if os.path.isdir(path):
        parser.error(f'--plot {path}: is a directory')
    ext = os.path.splitext(path)[1].lstrip('.').lower()
    from matplotlib.backend_bases import FigureCanvasBase
    formats = FigureCanvasBase.get_supported_filetypes()
    if ext and ext not in formats:
        parser.error(f'--plot {path}: unknown figure format .{ext} (one of '
                     f'{", ".join(sorted(formats))})')
