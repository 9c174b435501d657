"""
The move a command runs: the case / x0 / target / seed arguments of ``simulate`` and
``launch``, and how they resolve against config/cases.yaml.
"""

from __future__ import annotations

import argparse
from typing import Optional


def add_move_arguments(parser: argparse.ArgumentParser, case_help: str) -> None:
    """Add ``--case | --x0``, ``--target``, ``--seed``, ``--params``, ``--cases``."""
    where = parser.add_mutually_exclusive_group()
    where.add_argument('--case', help=case_help)
    where.add_argument('--x0', nargs=4, type=float, metavar=('Q1', 'Q2', 'DQ1', 'DQ2'),
                       help='initial state (m, rad, m/s, rad/s); needs --target')
    parser.add_argument('--target', nargs=2, type=float, metavar=('Q1D', 'Q2D'),
                        help='target (m, rad); with --x0 (or to override a case target)')
    parser.add_argument('--seed', type=int, default=0, help='planner seed (default 0)')
    parser.add_argument('--params', metavar='FILE',
                        help='parameters file (default: config/pr_robot.yaml)')
    parser.add_argument('--cases', metavar='FILE', help='cases file (default: config/cases.yaml)')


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
        cases = load_cases(args.cases)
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
