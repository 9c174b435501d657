"""
The damped Gauss-Newton solve that the stage-2 re-plans share (issue 7, issue 13).

Solves r(p) = 0 (two terminal residuals, rad and rad/s) over a free parameter vector p from
p0 by minimum-norm steps with a forward-difference Jacobian, each step at most ``max_step``
long (in the norm ``step_size``), halved until the trial is better; optionally under a
bound ``limit`` on a predicted peak |τ1| (N): when a step would take the peak over 0.98 ×
the bound, the step also solves the linearised peak = 0.98 × bound (a row weighted 10 /
bound, so 0.1 N of excess weighs as 1e-2 rad). Trials are ranked by their excess over the
bound first (when ``ranked_by_excess``), then by |r|₁. Used by
:func:`pr_robot_planner.replan.refine_trajectory` (sech parameters) and
:func:`pr_robot_planner.spline_replan.refine_spline` (B-spline control points). No ROS import.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import math

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
#: ``run(rows)`` → (residuals (P, 2), peaks (P,)) for P parameter rows (P, n).
RunFn = Callable[[FloatArray], tuple[FloatArray, FloatArray]]


@dataclass(frozen=True)
class Solve:
    """Outcome of :func:`solve`: best parameters, its |r|₁ and peak, the start's, iterations."""

    p: FloatArray
    k: float
    peak: float
    k0: float
    peak0: float
    improved: bool
    iterations: int


def solve(run: RunFn, p0: FloatArray, free: npt.NDArray[np.int_], *, limit: float = 0.0,
          ranked_by_excess: bool = True, tol: float = 1e-6, max_iter: int = 6,
          max_step: float = 0.3, step_size: Callable[[FloatArray], float] = np.linalg.norm,
          admissible: Callable[[FloatArray], bool] = lambda p: True,
          fd: float = 1e-6) -> Solve:
    """
    Gauss-Newton on the entries ``free`` of the parameter vector ``p0`` (module docstring).

    ``run`` predicts the residuals and peaks of parameter rows; ``admissible(p)`` rejects a
    trial before it is run. Never raises for a failed solve: ``improved`` is then False.
    """
    def excess(peak):
        return max(0.0, float(peak) - limit) if limit > 0.0 and ranked_by_excess else 0.0

    def better(k_a, v_a, k_b, v_b):
        """(k_a, excess v_a) better than (k_b, v_b): lower excess first, then lower k."""
        if abs(v_a - v_b) <= 1e-6:   # N: same excess (both feasible, or at a floor)
            return k_a < k_b
        return v_a < v_b

    p = np.array(p0, dtype=float)
    res0, pk0 = run(p[None, :])
    r, peak = res0[0], float(pk0[0])
    k0 = k = float(np.abs(r).sum())
    v0 = v = excess(peak)
    best_p, best_k, best_v, best_peak = p.copy(), k, v, peak
    it = 0
    for it in range(1, max_iter + 1):
        if not math.isfinite(k) or (k <= tol and v <= 1e-6) or free.size == 0:
            break
        rows = np.repeat(p[None, :], len(free), axis=0)
        rows[np.arange(len(free)), free] += fd
        res_j, pk_j = run(rows)
        jac = (res_j - r[None, :]).T / fd           # (2, n_free)
        grad = (pk_j - peak) / fd                    # (n_free,) d peak / d p
        if not np.all(np.isfinite(jac)):
            break
        step = -np.linalg.lstsq(jac, r, rcond=None)[0]
        if limit > 0.0 and np.all(np.isfinite(grad)) and (
                v > 0.0 or peak + float(grad @ step) > 0.98 * limit):
            w = 10.0 / limit
            a_mat = np.vstack([jac, w * grad[None, :]])
            rhs = -np.concatenate([r, [w * (peak - 0.98 * limit)]])
            step = np.linalg.lstsq(a_mat, rhs, rcond=None)[0]
        size = float(step_size(step))
        if size > max_step:
            step *= max_step / size
        lam, accepted = 1.0, False
        for _ in range(5):
            trial = p.copy()
            trial[free] += lam * step
            if admissible(trial):
                res_t, pk_t = run(trial[None, :])
                rt, peak_t = res_t[0], float(pk_t[0])
                kt, vt = float(np.abs(rt).sum()), excess(peak_t)
                if math.isfinite(kt) and better(kt, vt, k, v):
                    p, r, k, v, peak, accepted = trial, rt, kt, vt, peak_t, True
                    break
            lam *= 0.5
        if not accepted:
            break
        if better(k, v, best_k, best_v):
            best_p, best_k, best_v, best_peak = p.copy(), k, v, peak
    improved = better(best_k, best_v, k0, v0)
    return Solve(best_p if improved else np.array(p0, dtype=float),
                 best_k if improved else k0, best_peak if improved else float(pk0[0]),
                 k0, float(pk0[0]), improved, it)
