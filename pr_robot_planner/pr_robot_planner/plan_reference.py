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


def reference_from_plan(plan: Any, q1d: float) -> tuple[Optional[Any], float, str]:
    """
    Return ``(reference, q2_goal, '')`` for a usable plan, ``(None, nan, reason)`` otherwise.

    ``reference`` has ``sample(t) -> (Tr, Ṫr, T̈r)`` (m, m/s, m/s²) and ``tf`` (s). A plan
    claiming success with parameters that do not make a trajectory (non-finite, tm ≥ tf, an
    unknown family, an end point other than ``q1d`` m) is a failure too: nothing tracks or
    draws a broken plan.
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
    return ref, float(plan.q2_goal), ''
