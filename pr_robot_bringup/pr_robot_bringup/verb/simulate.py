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
import math
import sys
from typing import Any

from pr_robot_bringup.move_args import add_move_arguments, default_duration, resolve_move
from pr_robot_bringup.report import human_summary
from pr_robot_model.params import CORRECTION_MODES, OBJECTIVES

LOG = logging.getLogger('pr-robot.simulate')


def register(subparsers: Any) -> None:
    """Add the ``simulate`` subcommand to the ``pr-robot`` parser."""
    parser = subparsers.add_parser(
        'simulate', help='run one two-stage move offline (stage 1, plan, stage 2, hold)',
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_move_arguments(parser, 'a case of config/cases.yaml (case1, case2, case3)')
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
    parser.add_argument('--mode', choices=CORRECTION_MODES, default=None,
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
    parser.add_argument('--objective', choices=OBJECTIVES,
                        default='paper_k',
                        help="paper_k: the paper's two-stage method (default); min_time / "
                             'min_effort: the direct planner (issue 7)')
    parser.add_argument('--max-effort', type=float, metavar='N', default=None,
                        help='the force bound |tau1| <= N of this run, every objective: the '
                             "controller's saturation (stage 1 included), the plan and the "
                             're-plans (default limits.max_effort_n, shipped 2 N; 0 = none, '
                             "as in the paper's simulations)")
    parser.add_argument('--duration', type=float, metavar='S', default=None,
                        help="min_effort: the move's duration (default: the case's "
                             'paper.final_s, else direct.duration_s)')
    parser.add_argument('--dt', type=float, metavar='S', default=1e-3,
                        help='integration step (default 0.001 s)')
    parser.set_defaults(func=run, parser=parser)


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


def run(args: argparse.Namespace) -> int:
    """Run the ``simulate`` subcommand; return the exit code (0 done, 1 failed, 2 bad usage)."""
    logging.basicConfig(stream=sys.stderr, level=logging.INFO, format='%(name)s: %(message)s')
    parser = args.parser
    try:
        case, x0, target = resolve_move(args)
        args.duration = default_duration(args, case)
    except (ValueError, FileNotFoundError) as exc:
        parser.error(str(exc))
    numbers = list(x0) + list(target)
    if not all(math.isfinite(v) for v in numbers):
        parser.error(f'x0 and target must be finite numbers, got {numbers}')
    for name in ('control_period', 'hold', 'dt', 'plan_latency', 'max_effort', 'duration'):
        value = getattr(args, name)
        if value is not None and not (math.isfinite(value) and value >= 0.0
                                      and (value > 0.0 or name in ('hold', 'plan_latency',
                                                                'max_effort'))):
            parser.error(f'--{name.replace("_", "-")} must be a positive number, got {value}')

    from pr_robot_control.correction import load_correction
    from pr_robot_control.laws import load_gains
    from pr_robot_control.offline import simulate
    from pr_robot_model.params import load_robot, load_tolerance
    from pr_robot_planner.de_planner import load_planner_params
    try:
        robot = load_robot(args.params)
        tolerance = load_tolerance(args.params)
        gains = load_gains(args.params)
        planner_params = load_planner_params(args.params)
        correction = load_correction(args.params)
        direct_params = None
        if args.objective != 'paper_k':
            from pr_robot_planner.direct_planner import load_direct_params
            direct_params = load_direct_params(args.params)
    except (ValueError, FileNotFoundError) as exc:
        parser.error(f'bad parameters file: {exc}')
    if args.max_effort is not None:   # the run's one force bound, for every reader
        from dataclasses import replace
        gains = replace(gains, max_effort=args.max_effort)
        planner_params = replace(planner_params, max_effort=args.max_effort)
        correction = replace(correction, max_effort=args.max_effort)
        if direct_params is not None:
            direct_params = replace(direct_params, max_effort_n=args.max_effort)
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
                      duration_s=args.duration, tolerance=tolerance)
    summary = result.summary()
    outcome = result.outcome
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
        plot_run(result.t, result.x, result.tau1, result.events(), result.reference(),
                 path=args.plot, title=title, q1d=target[0], q2d=target[1],
                 q2_goal=result.q2_goal)
        LOG.info('figure written to %s', args.plot)
    if args.json:
        sys.stdout.write(json.dumps(summary) + '\n')
    else:
        print(human_summary(summary, outcome.error_string))
    return 0 if result.success else 1
