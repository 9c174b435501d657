"""Tests of ``pr-robot sweep``: the conditions, the table, the parser (no long runs)."""

import math

from pr_robot_bringup.cli import build_parser
from pr_robot_bringup.verb.sweep import conditions, format_table, table
import pytest


def test_conditions_cover_every_single_error_and_the_noise_seeds():
    conds = conditions(['m2', 'l2', 'J2'], [0.05, 0.1], 1e-3, 10)
    assert len(conds) == 1 + 6 + 10
    assert conds[0]['factors'] == {} and conds[0]['noise'] == 0.0
    singles = [c['factors'] for c in conds if c['factors']]
    assert {'m2': 1.1} in singles and {'J2': 1.05} in singles
    assert all(len(f) == 1 for f in singles)
    assert sorted(c['noise_seed'] for c in conds if c['noise'] > 0) == list(range(10))
    assert len(conditions(['m2'], [0.1], 0.0, 10)) == 2
    both = conditions(['m2', 'l2', 'J2'], [0.05, 0.1], 1e-3, 10, combined=True)
    assert len(both) == 1 + 6 + 10 + 6 * 10
    mixed = [c for c in both if c['factors'] and c['noise'] > 0]
    assert len(mixed) == 60 and {'l2': 1.05} in [c['factors'] for c in mixed]
    assert sorted({c['noise_seed'] for c in mixed}) == list(range(10))
    assert len({c['label'] for c in mixed}) == 6


def test_table_takes_medians_and_counts_failures():
    recs = [{'case': 'c', 'label': 'noise', 'mode': 'corrected', 'success': True,
             'q2_error': v, 'dq2': v / 10} for v in (1e-4, 3e-4, 2e-3)]
    recs.append({'case': 'c', 'label': 'noise', 'mode': 'corrected', 'success': False,
                 'q2_error': None, 'dq2': None})
    (row,) = table(recs)
    assert row['runs'] == 4 and row['done'] == 3
    assert row['q2_median'] == pytest.approx(0.5 * (3e-4 + 2e-3))
    assert math.isinf(row['q2_worst'])
    assert '| c | noise | corrected | 3/4 |' in format_table([row])


def test_sweep_is_a_subcommand():
    args = build_parser().parse_args(['sweep', '--cases', 'case1', '--seeds', '2'])
    assert args.command == 'sweep' and args.seeds == 2 and args.modes == ['paper', 'corrected']
    assert args.combined and args.max_effort is None and args.latency is None
    args = build_parser().parse_args(['sweep', '--no-combined', '--max-effort', '20',
                                      '--latency', '0.5'])
    assert not args.combined and args.max_effort == 20.0 and args.latency == 0.5


def test_sweep_bounds_every_mode_and_passes_the_latency():
    from pr_robot_bringup.verb.sweep import run_one
    job = {'case': 'case2', 'label': 'nominal', 'factors': {}, 'noise': 0.0, 'noise_seed': 0,
           'control_period': 1e-3, 'hold': 0.0, 'max_effort': 10.0, 'latency': 0.5}
    corrected = run_one({**job, 'mode': 'corrected'})
    assert corrected['success'] and corrected['stage2_max_force'] <= 10.0
    assert corrected['latency_s'] == 0.5 and corrected['replan_max_sims'] >= 1
    # issue 13: --max-effort is the runs' one bound, the paper mode's plan and saturation too
    bounded = run_one({**job, 'mode': 'paper'})
    assert bounded['peak_force_n'] <= 10.0 + 1e-9
    paper = run_one({**job, 'mode': 'paper', 'max_effort': 0.0})   # as published, unbounded
    # reaches DONE but misses q2 at 1 ms (issue 13: -2.0e-2 rad at tf, the end here)
    assert paper['error_name'] == 'GOAL_TOLERANCE_VIOLATED' and not paper['success']
    assert paper['stage2_max_force'] > 10.0


def test_a_sweep_with_misses_says_how_many_and_why_on_one_line():
    from pr_robot_bringup.verb.sweep import missed_line

    ok = {'success': True, 'error_name': 'SUCCESSFUL', 'error_code': 0}
    miss = {'success': False, 'error_name': 'GOAL_TOLERANCE_VIOLATED', 'error_code': -5}
    failed = {'success': False, 'error_name': 'PLAN_FAILED', 'error_code': -2}
    assert missed_line([ok, ok]) == ''
    assert missed_line([ok, miss, failed, miss]) == (
        '3 of 4 runs did not arrive (2 GOAL_TOLERANCE_VIOLATED, 1 PLAN_FAILED); exit 1')
