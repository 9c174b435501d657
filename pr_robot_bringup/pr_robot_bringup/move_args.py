"""
The move a command runs: the case / x0 / target / seed arguments of ``simulate`` and
``launch``, and how they resolve against config/cases.yaml.
"""

from __future__ import annotations

import argparse
from typing import Optional

from pr_robot_bringup.inputs import UsageError, check_move, ranged, slider_limits


def add_move_arguments(parser: argparse.ArgumentParser, case_help: str) -> None:
    """Add ``--case | --x0``, ``--target``, ``--seed``, ``--params``, ``--cases``."""
    where = parser.add_mutually_exclusive_group()
    where.add_argument('--case', help=case_help)
    where.add_argument('--x0', nargs=4, type=float, metavar=('Q1', 'Q2', 'DQ1', 'DQ2'),
                       help='initial state (m, rad, m/s, rad/s); needs --target. Allowed: q1 '
                            'in the slider range limits.q1_min..q1_max of pr_planner (-2..2 m '
                            'shipped), |q2| <= limits.max_abs_q2 (100 rad), |dq1| <= 10 m/s, '
                            '|dq2| <= 100 rad/s')
    parser.add_argument('--target', nargs=2, type=float, metavar=('Q1D', 'Q2D'),
                        help='target (m, rad); with --x0 (or to override a case target); '
                             'in the same ranges as x0')
    ranged(parser.add_argument('--seed', type=int, default=0, help='planner seed (default 0)'))
    parser.add_argument('--params', metavar='FILE',
                        help='parameters file (default: config/pr_robot.yaml)')
    parser.add_argument('--cases', '--cases-file', dest='cases', metavar='FILE',
                        help='cases file (default: config/cases.yaml); --cases-file is the '
                             'same option, the name pr-robot sweep uses')


def resolve_move(args: argparse.Namespace, default_case: Optional[str] = None
                 ) -> tuple[str, list[float], list[float]]:
    """
    Return (case label, x0, target) from the arguments, or raise ValueError (bad usage).

    ``default_case`` is used when neither ``--case`` nor ``--x0`` is given.
    """
    if args.case is None and args.x0 is None and default_case is not None:
        args.case = default_case
    if args.case is not None:
        from pr_robot_model.params import load_cases
        try:
            cases = load_cases(args.cases)
        except OSError as exc:
            raise UsageError(f'cases file {args.cases}: {exc.strerror or exc}') from None
        if args.case not in cases:
            raise ValueError(f'unknown case {args.case!r} (known: {", ".join(sorted(cases))})')
        case = cases[args.case]
        target = list(args.target) if args.target is not None else case['target']
        return args.case, case['x0'], target
    if args.x0 is None or args.target is None:
        raise ValueError('give --case NAME, or both --x0 Q1 Q2 DQ1 DQ2 and --target Q1D Q2D')
    return 'custom', list(args.x0), list(args.target)


def default_duration(args: argparse.Namespace, case: str) -> Optional[float]:
    """
    Return the duration (s) of the move, or None for the planner's default.

    ``--duration`` if given; for ``min_effort`` on a case, the case's ``paper.final_s`` (the
    paper's total maneuver time), so ``simulate`` and ``launch`` plan the same move.
    """
    if args.duration is not None:
        return float(args.duration)
    if args.objective != 'min_effort' or args.x0 is not None:
        return None
    from pr_robot_model.params import load_cases
    paper = (load_cases(args.cases).get(case) or {}).get('paper') or {}
    final = paper.get('final_s')
    return float(final) if final is not None else None


def check_move_args(args: argparse.Namespace, case: str, x0, target) -> None:
    """``UsageError`` (one line) unless the parameters file gives every value of the offline
    core's schemas (robot, tolerances, gains, planner, correction, direct planner, request
    limits) inside its range, and the move is inside the configured ranges
    (:func:`pr_robot_bringup.inputs.check_move`, limits of ``--params``)."""
    try:
        from pr_robot_control.correction import load_correction
        from pr_robot_control.laws import load_gains
        from pr_robot_model.params import load_robot, load_tolerance
        from pr_robot_planner.de_planner import load_planner_params
        from pr_robot_planner.direct_planner import load_direct_params
        for load in (load_robot, load_tolerance, load_gains, load_planner_params,
                     load_correction, load_direct_params):
            load(args.params)
        limits = slider_limits(args.params)
    except (ValueError, OSError) as exc:
        raise UsageError(params_error(args.params, exc)) from None
    check_move(x0, target, limits, '' if case == 'custom' else f'case {case}: ')


def params_error(path: Optional[str], exc: BaseException) -> str:
    """One line for a parameters file that cannot be used."""
    text = str(exc) if not isinstance(exc, OSError) else (
        f'{exc.strerror or exc}: {exc.filename or path}')
    return text if text.startswith('parameters file') else (
        f'bad parameters file {path or "(default)"}: {text}')


def check_params_apply(path: Optional[str]) -> None:
    """
    ``ValueError`` (one line) when the parameters file ``path`` has sections but none that
    the suite reads (``/**`` or a node name of the suite, with or without a leading ``/``):
    a cases file or another robot's file given as ``--params`` would otherwise run on the
    defaults without a word. An empty file, or none, is the defaults on purpose.
    """
    if path is None:
        return
    from pr_robot_model.params import read_params_file

    from pr_robot_bringup.graph import NODES
    doc = read_params_file(path)
    names = [name for key, (_, name) in NODES.items() if key != 'container']  # (no params)
    read = {'/**', *names, *(f'/{name}' for name in names)}
    if doc and not read & set(doc):
        given = ', '.join(repr(str(k)) for k in list(doc)[:4]) + (', ...' if len(doc) > 4 else '')
        raise ValueError(f'parameters file {path}: no section the suite reads (/**, '
                         f'{", ".join(names)}); it has {given}')


def add_plan_option_arguments(parser: argparse.ArgumentParser, configured: str) -> None:
    """``--objective``, ``--duration``, ``--max-effort``: the PlanOptions a request or goal may
    override (0 / unset = ``configured``'s setting), for ``plan`` and ``move``."""
    from pr_robot_model.params import OBJECTIVES
    parser.add_argument('--objective', choices=OBJECTIVES, default=None,
                        help=f"objective (default: {configured}'s)")
    parser.add_argument('--duration', type=float, metavar='S', default=0.0,
                        help='direct objectives: PlanOptions.duration_s (0: configured)')
    parser.add_argument('--max-effort', type=float, metavar='N', default=0.0,
                        help='bound on |tau1| of the plan (0: configured)')


def fill_plan_options(options, args: argparse.Namespace) -> None:
    """Set the PlanOptions message ``options`` from :func:`add_plan_option_arguments`'s."""
    if args.objective is not None:
        from pr_robot_planner.ros_objectives import OBJECTIVE_CODES
        options.objective = OBJECTIVE_CODES[args.objective]
    options.duration_s = float(args.duration)
    options.max_effort_n = float(args.max_effort)
