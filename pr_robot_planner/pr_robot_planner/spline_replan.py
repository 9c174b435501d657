"""
Re-planning a direct move's B-spline reference from a measured state (issue 13).

A direct plan (:mod:`.direct_planner`) is a clamped quintic B-spline slider reference Tr(t)
(:mod:`.spline_trajectory`) tracked by the stage-2 law of eq. (21); q2 is open loop: the plan
predicts it with the nominal model. :func:`refine_spline` closes the loop on a receding
horizon, as :func:`pr_robot_planner.replan.refine_trajectory` does for the sech family: from
the state x measured at trajectory time t, it solves

    r(c) = [q2(tf + hold) − q2_goal, q̇2(tf + hold)] = 0

by minimum-norm Gauss-Newton over the interior control points c_i whose basis function
begins at or after ``t_apply`` (knot i ≥ t_apply / tf, :func:`~.spline_trajectory.
support_start`). Those points do not change Tr or its first four derivatives before
t_apply, so the swap is continuous and the past is untouched; q1's end conditions are built
into the family. The residual is taken at the **end of the hold** (the instant a move is
judged, issue 13): the shooting runs the sampled stage-2 loop to tf (τ1 of eq. 21 per control
tick, held, saturated at the controller's bound) and then the hold law of eq. (13) at q1d for
``hold_s`` (RK4 steps ≤ ``hold_dt`` s, law inside the steps: the hold's force is smooth), so
the slider's own settling after tf — which moves the link through eq. (2) — is part of the
prediction. The model the law uses is ``robot``; the simulated plant ``plant`` (e.g. the
identified one of :class:`pr_robot_control.correction.Corrector`).

Force bound ``effort_limit`` (N): the shooting records the law's unsaturated demand; when a
step would take its peak over 0.98 × the bound the step also solves the linearised
peak = 0.98 × bound (a weighted row, as in :func:`~.replan.refine_trajectory`). Where the
controller saturates (``max_effort`` > 0) the applied force never exceeds the bound, so
trials are ranked by |r|₁ (a landing that saturates briefly is accepted); without it, by the
excess over the bound first.

Units: m, rad, m/s, rad/s, N, s. No ROS import.
"""

from __future__ import annotations

from dataclasses import replace
import math
import time
from typing import Optional, Sequence

import numpy as np
import numpy.typing as npt
from pr_robot_model.feedback import saturate, stage2_tau
from pr_robot_model.jit import kernel
from pr_robot_model.params import RobotParams

from pr_robot_planner.closed_loop import loop_step, UNUSED_REFERENCE
from pr_robot_planner.gauss_newton import solve
from pr_robot_planner.replan import refine_result, refine_trajectory, RefineResult
from pr_robot_planner.sech_trajectory import SechTrajectory
from pr_robot_planner.spline_tail import pieces, tail_coefficients, TailSpline
from pr_robot_planner.spline_trajectory import (
    CLAMPED, evaluate, horner_sample, span_basis, SplineTrajectory, support_start)

FloatArray = npt.NDArray[np.float64]


def _py_shoot(starts, widths, coefs, ends, q1d, x_start, t_start, law, plant, gains, period,
              hold_s, hold_dt, out):
    """
    Integrate the loop for each reference ``v`` from (t_start, x_start).

    Reference v is piecewise quintic (:func:`~.spline_tail.pieces`): piece j from
    ``starts[v, j]`` (s) for ``widths[v, j]`` s, coefficients ``coefs[v, j]``, ending at
    ``ends[v]`` (its tf). Stage 2 to tf: per control tick of ``period`` s the law of eq. (21)
    along it (:func:`~.spline_trajectory.horner_sample`), saturated at gains[4] (0: none) and
    held over the tick. Then the hold to tf + ``hold_s``: eq. (13) at q1d with (P1, D1) =
    gains[2:4] — eq. (21) with the constant reference (q1d, 0, 0) — inside RK4 steps ≤
    ``hold_dt``. ``out[v]`` = (x(tf), x(tf + hold_s), peak unsaturated |τ1| from t_start on).
    """
    p2, d2, p1, d1, bound = gains[0], gains[1], gains[2], gains[3], gains[4]
    still = (q1d, 0.0, 0.0)
    n_pieces = starts.shape[1]
    for v in range(coefs.shape[0]):
        tf = ends[v]
        x0, x1, x2, x3 = x_start[0], x_start[1], x_start[2], x_start[3]
        t = t_start
        tick = 0
        j = 0
        peak = 0.0
        while t < tf - 1e-12:
            t_next = min(t_start + (tick + 1) * period, tf)
            while j < n_pieces - 1 and t >= starts[v, j + 1] - 1e-12:
                j += 1
            w = widths[v, j]
            pos, vel, acc = horner_sample(coefs[v, j], (t - starts[v, j]) / w, 1.0 / w)
            demand = stage2_tau(x0, x1, x2, x3, pos, vel, acc, p2, d2, 0.0, law[0], law[1],
                                law[2], law[3])
            peak = max(peak, abs(demand))
            tau = saturate(demand, bound)
            x0, x1, x2, x3 = loop_step(x0, x1, x2, x3, t_next - t, tau, True,
                                       UNUSED_REFERENCE, UNUSED_REFERENCE, p2, d2, bound,
                                       law, plant)
            t = t_next
            tick += 1
        out[v, 0], out[v, 1], out[v, 2], out[v, 3] = x0, x1, x2, x3
        n = max(1, int(math.ceil(hold_s / hold_dt - 1e-9))) if hold_s > 0.0 else 0
        h = hold_s / n if n > 0 else 0.0
        for _k in range(n):
            tau = stage2_tau(x0, x1, x2, x3, q1d, 0.0, 0.0, p1, d1, bound, law[0], law[1],
                             law[2], law[3])
            x0, x1, x2, x3 = loop_step(x0, x1, x2, x3, h, tau, False, still, still, p1, d1,
                                       bound, law, plant)
        out[v, 4], out[v, 5], out[v, 6], out[v, 7] = x0, x1, x2, x3
        out[v, 8] = peak


_shoot = kernel(_py_shoot)


def _params(robot: RobotParams) -> FloatArray:
    return np.array([robot.m1, robot.m2, robot.l2, robot.J2], dtype=float)


def shoot_pieces(starts, widths, coefs, ends, q1d: float, x_start, t_start: float,
                 robot: RobotParams, p2: float, d2: float, p1: float, d1: float,
                 max_effort: float = 0.0, period: float = 1e-3, hold_s: float = 0.0,
                 hold_dt: float = 1e-2, plant: Optional[RobotParams] = None) -> FloatArray:
    """
    Return (P, 9) rows (x(tf), x(tf + hold_s), peak demand N) for P piecewise references.

    ``starts``, ``widths`` (P, n) s, ``coefs`` (P, n, 6), ``ends`` (P,) s as in
    :func:`_py_shoot`; ``x_start`` is the state at trajectory time ``t_start`` (s, a control
    instant, inside the pieces).
    """
    coefs = np.ascontiguousarray(np.asarray(coefs, dtype=float))
    n_var = coefs.shape[0]
    out = np.empty((n_var, 9))
    plant = robot if plant is None else plant
    gains = np.array([p2, d2, p1, d1, max_effort], dtype=float)
    period = float(period) if period > 0.0 else 1e-3
    _shoot(np.ascontiguousarray(np.broadcast_to(starts, coefs.shape[:2]), dtype=float),
           np.ascontiguousarray(np.broadcast_to(widths, coefs.shape[:2]), dtype=float),
           coefs, np.ascontiguousarray(np.broadcast_to(ends, (n_var,)), dtype=float),
           float(q1d), np.ascontiguousarray(np.asarray(x_start, dtype=float).reshape(4)),
           float(t_start), _params(robot), _params(plant), gains, period, float(hold_s),
           float(hold_dt), out)
    return out


def shoot_spline(reference: SplineTrajectory, x_start, t_start: float, free_values,
                 free_index, robot: RobotParams, p2: float, d2: float, p1: float, d1: float,
                 max_effort: float = 0.0, period: float = 1e-3, hold_s: float = 0.0,
                 hold_dt: float = 1e-2, plant: Optional[RobotParams] = None) -> FloatArray:
    """
    Return (P, 9) rows (x(tf), x(tf + hold_s), peak demand N) for P variants of ``reference``.

    Variant v sets the free control points at positions ``free_index`` (into
    ``reference.free``) to ``free_values[v]`` (m). ``x_start`` is the state at trajectory
    time ``t_start`` (s, a control instant); the rest as in :func:`_py_shoot`.
    """
    values = np.atleast_2d(np.asarray(free_values, dtype=float))
    base = np.array(reference.free, dtype=float)
    idx = np.asarray(free_index, dtype=int)
    controls = np.repeat(base[None, :], values.shape[0], axis=0)
    controls[:, idx] = values
    basis = span_basis(reference.spans)[CLAMPED:CLAMPED + base.size]
    fixed = reference.coefficients - np.tensordot(base, basis, axes=1)
    coefs = fixed[None] + np.tensordot(controls, basis, axes=1)
    starts, widths, _ = pieces(reference)
    return shoot_pieces(starts, widths, coefs, float(reference.tf), reference.q1d, x_start,
                        t_start, robot, p2, d2, p1, d1, max_effort, period, hold_s, hold_dt,
                        plant)


def free_points(reference: SplineTrajectory, t_apply: float) -> FloatArray:
    """Indices into ``reference.free`` of the points whose support begins at or after
    ``t_apply`` (s): the ones a re-plan applied then may change."""
    spans = reference.spans
    u = float(t_apply) / reference.tf
    return np.array([k for k in range(spans - 1)
                     if support_start(k + CLAMPED, spans) >= u - 1e-12], dtype=int)


def replan_horizon(reference: SplineTrajectory, min_free: int = 2) -> float:
    """Latest trajectory time (s) with at least ``min_free`` re-plannable control points."""
    spans = reference.spans
    starts = sorted((support_start(k + CLAMPED, spans) for k in range(spans - 1)),
                    reverse=True)
    if len(starts) < min_free:
        return -math.inf
    return starts[min_free - 1] * reference.tf


def refine_spline(reference: SplineTrajectory, x: Sequence[float], t: float, q2_goal: float,
                  robot: RobotParams, p2: float, d2: float, p1: float, d1: float,
                  hold_s: float, max_effort: float = 0.0, period: float = 1e-3,
                  t_apply: Optional[float] = None, tol: float = 1e-6, max_iter: int = 6,
                  max_step: float = 0.2, plant: Optional[RobotParams] = None,
                  effort_limit: float = 0.0, hold_dt: float = 1e-2) -> RefineResult:
    """
    Re-plan the control points of ``reference`` that act after ``t_apply`` (module doc).

    ``x`` is the measured (or filtered) state at trajectory time ``t`` (s); the new points
    apply from ``t_apply`` (default ``t``; until then the reference is the same anyway).
    Minimum-norm Gauss-Newton steps (at most ``max_step`` m per point, halved until |r|₁
    drops), stop at |r|₁ ≤ ``tol``. Never raises for a failed solve: returns the old
    reference with ``improved=False``. ``peak`` of the result is the predicted peak demand
    (N) from t on.
    """
    t0, cpu0 = time.perf_counter(), time.thread_time()
    t_apply = float(t if t_apply is None else t_apply)
    idx = free_points(reference, t_apply)
    limit = float(effort_limit or max_effort)
    ranked_by_excess = limit > 0.0 and not max_effort > 0.0
    sims = 0

    def run(rows):
        nonlocal sims
        sims += len(rows)
        out = shoot_spline(reference, x, t, rows, idx, robot, p2, d2, p1, d1, max_effort,
                           period, hold_s, hold_dt, plant)
        return np.stack([out[:, 5] - q2_goal, out[:, 7]], axis=1), out[:, 8]

    p = np.array(reference.free, dtype=float)[idx]
    sol = solve(run, p, np.arange(idx.size), limit=limit, ranked_by_excess=ranked_by_excess,
                tol=tol, max_iter=max_iter, max_step=max_step,
                step_size=lambda step: float(np.max(np.abs(step))))
    improved, best_p = sol.improved, sol.p
    new = reference
    if improved:
        free = np.array(reference.free, dtype=float)
        free[idx] = best_p
        new = SplineTrajectory(reference.q1s, reference.q1d, reference.tf,
                               tuple(float(c) for c in free))
    return refine_result(new, sol, sims, t0, cpu0)


#: s, a tail after a sech reference has a span per this much of its duration (within
#: ``spans`` ... ``max_spans`` of :func:`refine_tail`): a 25 s rest needs 20 spans to land
#: (a pair under +10 % m2: 6 or 12 spans left it 4.0 or 9.2 rad off)
SECH_TAIL_SPAN_S = 1.0

#: a tail re-plan lengthens the move only when its predicted peak demand is at least this
#: share of the force bound (the move is held back by the bound)
FORCE_BOUND_SHARE = 0.9


def _fit_tail(reference, t_join: float, duration: float, start, spans: int,
              stretch: float = 1.0) -> FloatArray:
    """Interior controls (m) of the tail of ``duration`` s closest (least squares in
    position) to ``reference`` after ``t_join`` slowed down ``stretch`` times (its remaining
    part at τ / stretch): a re-plan's first guess."""
    if spans < 2:
        return np.zeros(0)
    m = 8 * spans
    tau = (np.arange(m) + 0.5) / m * duration
    target = reference.sample_array(t_join + tau / stretch)[0]
    base = evaluate(tail_coefficients(start, reference.q1d, duration, np.zeros(spans - 1)),
                    duration, tau)[0]
    basis = span_basis(spans)[CLAMPED:CLAMPED + spans - 1]
    a_mat = np.stack([evaluate(basis[i], duration, tau)[0] for i in range(spans - 1)], axis=1)
    return np.linalg.lstsq(a_mat, target - base, rcond=None)[0]


def refine_tail(reference, x: Sequence[float], t: float, q2_goal: float, robot: RobotParams,
                p2: float, d2: float, p1: float, d1: float, hold_s: float,
                max_effort: float = 0.0, period: float = 1e-3,
                t_apply: Optional[float] = None, tol: float = 1e-6, max_iter: int = 6,
                max_step: float = 0.2, plant: Optional[RobotParams] = None,
                effort_limit: float = 0.0, hold_dt: float = 1e-2, spans: int = 6,
                min_duration: float = 0.2, stretches: Sequence[float] = (1.0, 1.1, 1.25, 1.5, 2.0),
                accept: float = 1e-4, max_spans: int = 20,
                skip_below: float = 0.0, latest_end: float = math.inf) -> RefineResult:
    """
    Re-plan the move after ``t_apply`` as a fresh tail (:class:`~.spline_tail.TailSpline`).

    For each factor λ of ``stretches`` in turn the tail lasts T = λ·T0 (T0 = tf − t_apply,
    at least ``min_duration``; λ > 1 lengthens the move, which lowers the force it needs
    about λ² times: the way out when the remaining plan saturates), its interior control
    points start from the tracked reference's remaining part slowed down λ times and are
    solved by Gauss-Newton as in :func:`refine_spline` (the same residual, shooting and force
    handling); the first λ whose predicted |r|₁ is at most ``accept`` is taken, else the best.
    A longer tail is tried only while the last solve's predicted peak demand is at least
    ``FORCE_BOUND_SHARE`` × the bound (a move the bound holds back; without this rule one
    re-plan after another stretched the min_effort case 3 with l2 × 0.9, peak 0.12 N, from
    23 s to 90.6 s).
    Spans: enough for the tracked reference's pieces (at least ``spans``, at most
    ``max_spans``; after a sech reference, whose pieces are interpolants, one per
    ``SECH_TAIL_SPAN_S``).
    ``latest_end`` (s, trajectory clock): no stretched tail ends later (the move's cap;
    a tail never ends before the reference would). ``skip_below`` (rad + rad/s, 0: never):
    return the reference unchanged, without a solve, when it already predicts |r|₁ at most
    this (a sech move's tails, :mod:`pr_robot_control.correction`). The tail replaces the reference only when it predicts a smaller |r|₁
    than the reference itself (``k_before``). ``x`` is the state at trajectory time ``t`` ≤
    ``t_apply`` < tf (s). Never raises for a failed solve.
    """
    t0, cpu0 = time.perf_counter(), time.thread_time()
    ta = float(t if t_apply is None else t_apply)
    q1d = reference.q1d
    limit = float(effort_limit or max_effort)
    ranked_by_excess = limit > 0.0 and not max_effort > 0.0
    args = (robot, p2, d2, p1, d1, max_effort, period, hold_s, hold_dt, plant)
    starts, widths, coefs = pieces(reference)
    old = shoot_pieces(starts[None], widths[None], coefs[None], float(reference.tf), q1d, x, t,
                       *args)
    k_old = float(abs(old[0, 5] - q2_goal) + abs(old[0, 7]))
    sims = 1
    if k_old <= skip_below:
        return RefineResult(trajectory=reference, k=k_old, k_before=k_old, improved=False,
                            iterations=0, simulations=sims, wall_s=time.perf_counter() - t0,
                            peak=float(old[0, 8]), cpu_s=time.thread_time() - cpu0)
    keep = starts < ta - 1e-12   # the pieces tracked until the tail takes over
    s_a, w_a, c_a = starts[keep], widths[keep], coefs[keep]
    start = reference.sample(ta)
    dur0 = max(float(reference.tf) - ta, min_duration)
    # the tracked span's length (a sech head has no spans: its pieces are interpolants)
    width = (SECH_TAIL_SPAN_S if isinstance(reference, SechTrajectory)
             else float(widths[max(int(np.sum(keep)) - 1, 0)]))
    n_spans = int(min(max(spans, math.ceil(dur0 / width - 1e-9)), max_spans))
    local = np.arange(n_spans) / n_spans

    def run_with(dur):
        def run(rows):
            nonlocal sims
            sims += len(rows)
            n_var = rows.shape[0]
            tail = tail_coefficients(start, q1d, np.full(n_var, dur), rows)
            all_starts = np.concatenate([np.broadcast_to(s_a, (n_var, s_a.size)),
                                         np.broadcast_to(ta + dur * local,
                                                         (n_var, n_spans))], axis=1)
            all_widths = np.concatenate([np.broadcast_to(w_a, (n_var, w_a.size)),
                                         np.full((n_var, n_spans), dur / n_spans)], axis=1)
            all_coefs = np.concatenate([np.broadcast_to(c_a, (n_var,) + c_a.shape), tail],
                                       axis=1)
            out = shoot_pieces(all_starts, all_widths, all_coefs, ta + dur, q1d, x, t, *args)
            return np.stack([out[:, 5] - q2_goal, out[:, 7]], axis=1), out[:, 8]
        return run

    best = None   # (k, duration, Solve)
    iterations = 0
    last = None
    for stretch in stretches:
        # no tail ends after latest_end (the move's cap), none is shorter than the rest
        dur = min(dur0 * float(stretch), max(latest_end - ta, dur0))
        if last is not None and dur <= last + 1e-9:
            break   # capped: no longer tail to try
        last = dur
        p = _fit_tail(reference, ta, dur, start, n_spans, float(stretch))
        sol = solve(run_with(dur), p, np.arange(p.size), limit=limit,
                    ranked_by_excess=ranked_by_excess, tol=tol, max_iter=max_iter,
                    max_step=max_step, step_size=lambda step: float(np.max(np.abs(step))))
        iterations += sol.iterations
        if math.isfinite(sol.k) and (best is None or sol.k < best[0]):
            best = (sol.k, dur, sol)
        if best is not None and best[0] <= accept:
            break
        if not (limit > 0.0 and sol.peak >= FORCE_BOUND_SHARE * limit):
            break   # not held back by the bound: a longer move would not land it better
    better = best is not None and best[0] < k_old
    if better:
        k, dur, sol = best
        new = TailSpline(reference, ta, dur, tuple(float(v) for v in sol.p))
        peak = sol.peak
    else:
        k, new, peak = k_old, reference, float(old[0, 8])
    return RefineResult(trajectory=new, k=k, k_before=k_old, improved=better,
                        iterations=iterations, simulations=sims,
                        wall_s=time.perf_counter() - t0, peak=peak,
                        cpu_s=time.thread_time() - cpu0)


def replan_direct(reference, x: Sequence[float], t: float, q2_goal: float,
                  robot: RobotParams, p2: float, d2: float, p1: float, d1: float,
                  hold_s: float, t_apply: Optional[float] = None, tail_spans: int = 6,
                  tail_above: float = 1e-4, tail_min_s: float = 0.2,
                  skip_below: float = 0.0, latest_end: float = math.inf,
                  **kwargs) -> Optional[RefineResult]:
    """
    One re-plan of a direct move (the Corrector's): the plan's own control points while at
    least two act after ``t_apply`` (:func:`refine_spline`), and a tail
    (:func:`refine_tail`) where they cannot land (predicted |r|₁ above ``tail_above``), after
    that horizon, or once the reference is a tail already. None when less than
    ``tail_min_s`` s of the reference is left after t_apply. ``kwargs`` go to both,
    ``skip_below`` and ``latest_end`` to :func:`refine_tail` (a sech move's tails; the
    cap). A sech reference (or a tail of one) gets only tails.
    """
    ta = float(t if t_apply is None else t_apply)
    if reference.tf - ta < tail_min_s:
        return None
    common = (x, t, q2_goal, robot, p2, d2, p1, d1, hold_s)
    res = None
    if isinstance(reference, SplineTrajectory) and ta <= replan_horizon(reference) + 1e-9:
        res = refine_spline(reference, *common, t_apply=t_apply, **kwargs)
        if res.k <= tail_above:
            return res
    tail = refine_tail(reference, *common, t_apply=t_apply, spans=tail_spans,
                       min_duration=tail_min_s, accept=tail_above, skip_below=skip_below,
                       latest_end=latest_end,
                       **kwargs)
    if res is None or tail.k < res.k:
        if res is not None:   # both counted
            tail = replace(tail, k_before=res.k_before, **_costs(tail, res))
        return tail
    return replace(res, **_costs(tail, res))


def _costs(a: RefineResult, b: RefineResult) -> dict:
    """The work of two re-plans together (one result stands for both)."""
    return dict(simulations=a.simulations + b.simulations, wall_s=a.wall_s + b.wall_s,
                cpu_s=a.cpu_s + b.cpu_s, iterations=a.iterations + b.iterations)


def replan_sech(reference: SechTrajectory, x: Sequence[float], t: float, q2_goal: float,
                robot: RobotParams, p2: float, d2: float, p1: float, d1: float,
                hold_s: float, tail_if_above: float = math.inf, tail_lands: float = 1e-4,
                tail_spans: int = 6,
                tail_min_s: float = 0.2, latest_end: float = math.inf,
                sech: Optional[dict] = None, **kwargs) -> RefineResult:
    """
    One re-plan of a sech move before its horizon (the Corrector's): its parameters
    (:func:`~.replan.refine_trajectory`, options ``sech`` and ``kwargs``), and where that
    still predicts an end-of-hold miss |r|₁ above ``tail_if_above`` (the two pulses cannot
    land this plant: a pair under +10 % m2 predicted 5.7 rad + rad/s), a tail of the whole
    rest (:func:`refine_tail` from the re-planned reference, a span per
    ``SECH_TAIL_SPAN_S``, ``kwargs`` with twice ``max_iter``: from that pair's switch 6
    Gauss-Newton iterations left 0.37, 12 left 4.7e-5). The tail is taken only when it
    predicts a landing (|r|₁ ≤ ``tail_lands``): one that merely predicts less can be a local
    minimum the later tail re-plans never leave (a pair under +10 % l2 then ended 0.2 rad/s
    off, where the sech re-plans alone left 0.11 rad); a refused tail sets ``tail_refused``
    on the sech result. Counts of both.
    """
    res = refine_trajectory(reference, x, t, q2_goal, robot, p2, d2, **(sech or {}),
                            tf_max=latest_end, **kwargs)
    ta = float(t if kwargs.get('t_apply') is None else kwargs['t_apply'])
    if not res.k > tail_if_above or res.trajectory.tf - ta < tail_min_s:
        return res
    more = dict(kwargs, max_iter=2 * int(kwargs.get('max_iter', 6)))
    tail = refine_tail(res.trajectory, x, t, q2_goal, robot, p2, d2, p1, d1, hold_s,
                       spans=tail_spans, min_duration=tail_min_s, accept=tail_lands,
                       latest_end=latest_end, **more)
    if tail.improved and tail.k <= tail_lands:
        return replace(tail, k_before=res.k_before, **_costs(tail, res))
    return replace(res, tail_refused=True, **_costs(tail, res))


_WARM: list = []


def warm_up() -> float:
    """Compile (or load from numba's cache) the shooting kernel once; return the seconds."""
    if _WARM:
        return 0.0
    t0 = time.perf_counter()
    ref = SplineTrajectory(0.0, 0.1, 1.0, (0.02, 0.05, 0.08))
    shoot_spline(ref, [0.0, 0.5, 0.0, 0.0], 0.0, [ref.free], [0, 1, 2], RobotParams(),
                 1.0, 1.8, 1.0, 1.8, 2.0, 1e-3, 0.1)
    _WARM.append(True)
    return time.perf_counter() - t0
