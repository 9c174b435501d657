"""
Stage-2 fallback to the direct planner (issue 13): when the paper's sech family cannot.

At the switch of eq. (19) the DE planner (:mod:`pr_robot_planner.de_planner`) looks for two
sech pulses (eq. 4) that carry the link to its goal; under a force bound it often finds none
(the paper's stage 2 peaks at 2-40 N: docs/reproduction.md). In the ``corrected`` mode with
``correction.fallback`` the shell then plans stage 2 with the direct planner
(:func:`pr_robot_planner.direct_planner.plan_direct`) from the very state the sech plan was
asked for — the link still moving, q1 at q1d — and stage 2 tracks that B-spline reference
(family ``'bspline5'``) with the same law (eq. 21), re-planned by the
:class:`~pr_robot_control.correction.Corrector` like a direct move.

Objective ``min_effort`` at ``fallback_duration_s`` (default 12 s, about the paper's stage-2
length: 13.5, 12.7, 11.4 s in cases 1-3), under ``direct_headroom`` × the force bound, then
``min_time`` if that fails. Measured from case 2's switch state in the corrected mode (q1 4e-3 m
off, q̇1 −1e-2 m/s, q̇2 0.47 rad/s; 2 N bound): min_effort at 12 s plans in 1.0 s with a peak
of 0.56 N, while min_time fails after 12.8 s (its sampled loop misses by k = 0.26: at the bound
from a moving start); the low peak also leaves the re-plans force to correct model error. The
family that ran is the plan's ``family`` (``'sech2'`` or ``'bspline5'``; the MoveTo result's
``plan.family``, the summary's ``family``).

No ROS import; units SI.
"""

from __future__ import annotations

from typing import Any, Optional

import numpy as np
from pr_robot_model.params import RobotParams

from pr_robot_control.stages import plan_refused, PlanRequest

#: The objectives a fallback tries, in order (module docstring).
FALLBACK_OBJECTIVES = ('min_effort', 'min_time')


def wants_fallback(result: Any, bound_n: float, enabled: bool) -> bool:
    """True when a sech plan ``result`` failed (not refused as invalid) and a fallback may run:
    ``enabled`` and a force bound ``bound_n`` > 0 N (min_time needs one)."""
    return (enabled and bound_n > 0.0 and not getattr(result, 'success', False)
            and not plan_refused(result))


def fallback_plan(request: PlanRequest, sech_result: Any, robot: RobotParams, bound_n: float,
                  headroom: float, duration_s: float, direct_params: Any,
                  control_period_s: float, seed: Optional[int] = None) -> Any:
    """
    Return a direct plan of stage 2 from ``request`` (the switch state): min_effort at
    ``duration_s`` (s), else min_time; or the failed ``sech_result`` with every reason when
    the direct planner fails too. The plan keeps its peak within ``headroom`` × ``bound_n`` (N).
    """
    from dataclasses import replace

    from pr_robot_planner.direct_planner import plan_direct
    reasons = [getattr(sech_result, 'reason', '') or 'sech plan failed']
    for objective in FALLBACK_OBJECTIVES:
        plan = plan_direct(np.array(request.x_start), request.q1d, request.q2d,
                           objective=objective, robot=robot, params=direct_params,
                           max_effort_n=bound_n * headroom, duration_s=duration_s,
                           control_period_s=control_period_s, seed=seed or 0, p2=request.p2,
                           d2=request.d2)
        if plan.success:
            return plan
        reasons.append(f'direct fallback {objective}: {plan.reason}')
    try:
        return replace(sech_result, reason='; '.join(reasons))
    except TypeError:   # not a dataclass: keep the sech result as it is
        return sech_result
