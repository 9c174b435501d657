"""
The text form of a run's summary (``simulate`` and ``launch`` without ``--json``).
"""

from __future__ import annotations

from typing import Any, Optional


def human_summary(summary: dict[str, Any], reason: str) -> str:
    """Return a short readable report of a run's summary."""
    def fmt(values: Optional[list[float]]) -> str:
        return '-' if values is None else '[' + ', '.join(f'{v:+.5f}' for v in values) + ']'
    s1, plan, s2 = summary['stage1'], summary['plan'], summary['stage2']
    name = summary.get('error_name')
    if summary['success']:
        verdict = 'ARRIVED' if name else 'DONE'
    elif name == 'GOAL_TOLERANCE_VIOLATED':
        verdict = 'MISSED: ' + (summary.get('error_string') or reason)
    else:
        verdict = 'FAILED: ' + (summary.get('error_string') or reason)
    lines = [f"{summary['case']}: x0={fmt(summary['x0'])} target={fmt(summary['target'])} "
             f"-> {verdict}"]
    if s1['end_s'] is not None and s1['max_abs_force'] is not None:
        lines.append(f"  stage 1 ends {s1['end_s']:.3f} s at {fmt(s1['state'])}, "
                     f"max |tau1| {s1['max_abs_force']:.3f} N")
    # a direct plan, or a stage-2 fallback's B-spline under paper_k, has no sech parameters
    if plan['tf'] is not None and (summary.get('objective', 'paper_k') != 'paper_k'
                                   or plan.get('b1') is None):
        lines.append(f"  {summary.get('objective', 'paper_k')} plan: {plan.get('family')} "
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
    lines.append(arrival_line(summary))
    return '\n'.join(lines)


def arrival_line(summary: dict[str, Any]) -> str:
    """
    Return the one line of the verdict: the error code and the errors at the end of the move
    against the tolerances (issue 13), e.g. ``  result SUCCESSFUL (0): end errors q1 ...``.
    """
    arrival = summary.get('arrival') or {}
    err, tol = arrival.get('error') or {}, arrival.get('tolerance') or {}
    units = {'q1': 'm', 'q2': 'rad', 'dq1': 'm/s', 'dq2': 'rad/s'}

    def one(k: str) -> str:
        e = err.get(k)
        text = '-' if e is None else f'{e:+.2e}'
        return f"{k} {text} {units[k]} (tol {tol.get(k, float('nan')):g})"
    t_s = arrival.get('t_s')
    at = '' if t_s is None else f' at {t_s:.3f} s'
    return (f"  result {summary.get('error_name', '?')} ({summary.get('error_code', '?')}):"
            f" errors{at} " + ', '.join(one(k) for k in units))
