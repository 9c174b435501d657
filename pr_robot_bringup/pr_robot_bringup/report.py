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
