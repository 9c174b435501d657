"""
The slider reference a plan describes, from its fields alone (no ROS import).

A plan — a PlanMove response, a recorded ``Plan`` message, or anything with the same fields
(``success``, ``reason``, ``family``, ``b1``, ``b2``, ``tm``, ``tf``, ``parameters``,
``q2_goal``) — names its trajectory family: the paper's two-pulse sech reference (eq. 4-7,
family ``'sech2'``, or empty from planners older than the field) from (B1, B2, tm, tf), or a
direct plan's reference rebuilt from ``parameters``. The controller and ``bag plot`` both read
plans through :func:`reference_from_plan`, so they cannot disagree on what a plan means.
"""

from __future__ import annotations

import math
from typing import Any, Optional

from pr_robot_planner.sech_trajectory import SechTrajectory

#: ``family`` of the paper's plans (eq. 4-7).
SECH_FAMILY = 'sech2'
#: How a planner's "busy" failure begins (a full queue: try again, not an invalid goal).
BUSY_REASON = 'planner busy'
#: Samples over [0, tf] at which :func:`range_violation` checks a reference's slider position.
RANGE_SAMPLES = 501


def range_violation(ref: Any, q1_min: float, q1_max: float) -> str:
    """
    '' when the reference's slider position stays in [q1_min, q1_max] m, else the reason.

    Checked at :data:`RANGE_SAMPLES` times over [0, tf] (and at both ends): a plan that drives
    the slider off its rail is refused by the planner and by the controller (issue 16).
    """
    tf = float(ref.tf)
    n = RANGE_SAMPLES
    lo, hi = math.inf, -math.inf
    for k in range(n):
        pos = float(ref.sample(tf * k / (n - 1))[0])
        if not math.isfinite(pos):
            return f"the plan's slider reference is not finite at t = {tf * k / (n - 1):.3g} s"
        lo, hi = min(lo, pos), max(hi, pos)
    if lo < q1_min or hi > q1_max:
        return (f'the plan leaves the slider range: its q1 reference spans [{lo:.4g}, '
                f'{hi:.4g}] m, '
                f'the range is [{q1_min}, {q1_max}] m (limits.q1_min/q1_max)')
    return ''


def reference_from_plan(plan: Any, q1d: float, q1_range: Optional[tuple[float, float]] = None
                        ) -> tuple[Optional[Any], float, str]:
    """
    Return ``(reference, q2_goal, '')`` for a usable plan, ``(None, nan, reason)`` otherwise.

    ``reference`` has ``sample(t) -> (Tr, Ṫr, T̈r)`` (m, m/s, m/s²) and ``tf`` (s). A plan
    claiming success with parameters that do not make a trajectory (non-finite, tm ≥ tf, an
    unknown family, an end point other than ``q1d`` m) is a failure too: nothing tracks or
    draws a broken plan. With ``q1_range`` (m, m) a reference that leaves it is one too
    (:func:`range_violation`).
    """
    if not plan.success:
        return None, math.nan, str(plan.reason) or 'planner failed'
    family = str(getattr(plan, 'family', '') or '')
    try:
        if family in ('', SECH_FAMILY):
            ref = SechTrajectory(q1d=q1d, b1=plan.b1, b2=plan.b2, tm=plan.tm, tf=plan.tf)
        else:
            from pr_robot_planner.direct_planner import reference_from_parameters
            ref = reference_from_parameters(family, list(plan.parameters))
            if not (math.isfinite(ref.tf) and abs(float(ref.q1d) - q1d) <= 1e-9):
                raise ValueError(f'the reference ends at q1 = {ref.q1d}, not at the target '
                                 f'{q1d} m')
    except ValueError as exc:
        return None, math.nan, f'planner returned an unusable plan: {exc}'
    if not math.isfinite(plan.q2_goal):
        return None, math.nan, 'planner returned a non-finite q2_goal'
    if q1_range is not None:
        why = range_violation(ref, *q1_range)
        if why:
            return None, math.nan, why
    return ref, float(plan.q2_goal), ''
