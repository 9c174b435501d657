"""
Stage-2 motion planner of §3: differential evolution over (B1, B2, tm, tf) minimising k (eq. 8).

Given the measured stage-1 end state x_s = [q1, q2, q̇1, q̇2] (m, rad, m/s, rad/s) and the target
(q1d, q2d), :func:`plan_move` finds the sech reference Tr of eq. (4) whose closed-loop tracking
(stage-2 law, eq. 21) brings the passive link to q2_goal with q̇2 = 0 at tf, i.e.
k = |q2(tf) − q2_goal| + |q̇2(tf)| ≤ ε1 (paper: ε1 = 4e-4). The cost is :mod:`.cost`.

Search space
------------
DE searches z = (B1, y2, w1, w2) with the pulse durations w1 = tm − t1, w2 = tf − tm (s), so every
candidate satisfies 0 < tm < tf by construction (no rejected corners as with (tm, tf) boxes),
and B2 = y2-th point of [max(b_min, −κ w2), min(b_max, κ w2)], κ = max_end_speed / (18 sech 9
tanh 9): the reference's own slider speed at tf (eq. 6, ≈ 4.4e-3·B2/w2) stays below
``max_end_speed``, which the closed loop inherits as |q̇1(tf)|.

Goal modulo 2π
--------------
The target angle counts modulo 2π. The goals considered are q2d + 2πn for the n nearest to the
start angle and ``goal_turns`` more on either side; the search cost is the distance to the
nearest of them, the polish and the reported cost use that one goal (``q2_goal``).

Why plain DE stalls, and the fix (measurements in ``docs/planner.md``)
---------------------------------------------------------------------
A sech pulse changes q̇2 by about −0.75 sin(2 q2) B²/w whatever the sign of B, so a pulse can
only brake the link if it fires while sin 2q2 has the right sign. Whole regions of the box
therefore have local minima of k on their boundary (a pulse at w_min or w_max, or B2 → 0, the
second pulse switched off): Gauss-Newton started from the stalled DE bests does not lower k in
11 of 12 stalls measured on case 3. DE/best/1 with F = 0.3 contracts the population onto the
current best, so once it sits in such a basin it stays there (1000 generations at one k).
The planner therefore (1) searches pulse durations, not (tm, tf); (2) allows |B| ≤ 1.5 m (with
|B| ≤ 1 case 3 has solutions only at B1 ≈ 0.93-1.0, on the edge of the box); (3) runs short
DE runs, restarted from a fresh Latin-hypercube population when the best k has not halved in
``stall_generations`` generations; (4) polishes each new DE best below ``polish_below`` (that
halves the last tried) by Gauss-Newton on the two residuals [q2(tf) − q2_goal, q̇2(tf)]
(minimum-norm steps, active set at the bounds), first on the coarse search grid, then on the
fine grid (``final_steps``, chord iterations) whose k is the one reported. DE finds the
basin; Newton lands in it (reported k ≤ 1e-2 ε1). Measured: 100/100 seeds on each case,
median 100-250 evaluations, at most 2.5k. Optional search biases (``duration_weight``,
``accel_weight``, off by default) pick shorter or gentler basins; the polish still solves k = 0.

Result
------
:class:`PlanResult` (frozen): success, reason, b1, b2, tm, tf, cost (exact, from a fine
integration), evaluations, generations, wall_s, q2_goal, seed. Bad input never raises: it gives
``success=False`` with a specific ``reason``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
import math
import time
from typing import Optional

import numpy as np
import numpy.typing as npt

from pr_robot_planner.cost import PassiveEndStates, TWO_PI, warm_up
from pr_robot_planner.sech_trajectory import sech_pulse, SechTrajectory, THETA_HALF
from pr_robot_model.params import (
    FORCE_KEY, from_section, load_section, RobotParams, TrackingGains)

FloatArray = npt.NDArray[np.float64]
Progress = Callable[[int, float], None]


@dataclass(frozen=True)
class PlannerParams:
    """
    Settings of the DE planner; YAML keys ``planner.<field>`` in the ``pr_planner`` section.

    Amplitudes in m, durations in s, time budget in s.
    """

    mutation: float = field(default=0.3, metadata={
        'doc': 'DE differential weight F (paper: p_m = 0.3)', 'range': (0.0, 2.0)})
    crossover: float = field(default=0.7, metadata={
        'doc': 'DE crossover probability CR (paper: p_c = 0.7)', 'range': (0.0, 1.0)})
    epsilon: float = field(default=4e-4, metadata={
        'doc': 'success threshold ε1 on k of eq. (8), rad + rad/s', 'range': (1e-12, 10.0)})
    b_min: float = field(default=-1.5, metadata={'doc': 'm, lower bound on B1 and B2',
                                                 'range': (-100.0, 100.0)})
    b_max: float = field(default=1.5, metadata={'doc': 'm, upper bound on B1 and B2',
                                                'range': (-100.0, 100.0)})
    w_min: float = field(default=3.0, metadata={'doc': 's, shortest pulse (tm − t1, tf − tm)',
                                                'range': (1e-3, 1e3)})
    w_max: float = field(default=8.0, metadata={'doc': 's, longest pulse', 'range': (1e-3, 1e3)})
    w_max_bounded: float = field(default=20.0, metadata={
        'doc': 's, longest pulse when a force bound is set (max_effort > 0; used when above '
               'w_max): a bounded plan needs long, gentle pulses (peak T̈r = 324 |B| / w², eq. 7; '
               "2 N needs w up to ~20 s for the paper's cases, issue 13)",
        'range': (1e-3, 1e3)})
    goal_turns: int = field(default=1, metadata={
        'doc': 'equivalent goals q2d + 2πn tried: the nearest to the start angle ± this many',
        'range': (0, 100)})
    popsize: int = field(default=10, metadata={
        'doc': 'population = popsize × 4 parameters', 'range': (2, 1000)})
    maxiter: int = field(default=300, metadata={'doc': 'generations per DE run at most',
                                                'range': (1, 100000)})
    restarts: int = field(default=60, metadata={
        'doc': 'DE runs at most (each a fresh population)', 'range': (1, 10000)})
    stall_generations: int = field(default=6, metadata={
        'doc': 'restart a DE run whose best k has not improved for this many generations',
        'range': (1, 100000)})
    stall_rtol: float = field(default=0.5, metadata={
        'doc': 'relative decrease of the best k that counts as an improvement (0.5: halving)',
        'range': (0.0, 1.0)})
    polish_below: float = field(default=1.0, metadata={
        'doc': 'rad, polish (Gauss-Newton) a new DE best once its k is below this',
        'range': (0.0, 100.0)})
    time_budget_s: float = field(default=5.0, metadata={'doc': 's, wall-time budget of one plan',
                                                        'range': (1e-6, 3600.0)})
    seed: int = field(default=0, metadata={'doc': 'default RNG seed', 'range': (0, 2 ** 32 - 1)})
    search_steps: int = field(default=40, metadata={
        'doc': 'RK4 steps per pulse in the global search', 'range': (4, 100000)})
    final_steps: int = field(default=600, metadata={
        'doc': 'RK4 steps per pulse of the final polish and the reported cost',
        'range': (4, 1000000)})
    duration_weight: float = field(default=0.0, metadata={
        'doc': '1/s, search-cost bias towards short stage 2: adds this × (tf − 2 w_min)',
        'range': (0.0, 10.0)})
    accel_weight: float = field(default=0.0, metadata={
        'doc': 's²/m, search-cost bias towards gentle motion: adds this × the peak reference '
               'acceleration 324 max(|B1|/w1², |B2|/w2²)', 'range': (0.0, 10.0)})
    max_end_speed: float = field(default=5e-4, metadata={
        'doc': 'm/s, bound on the slider speed of the reference itself at tf, |Ṫr(tf)| = '
               '18 |B2| sech 9 tanh 9 / (tf − tm) (eq. 6): caps |B2| for short last pulses',
        'range': (1e-12, 1e3)})
    max_effort: float = field(default=0.0, metadata={
        'doc': 'N, reject solutions whose peak |tau1| on the sampled closed loop (1 ms hold, '
               'nominal model, replan.closed_loop_end_states) exceeds this = the force bound '
               'limits.max_effort_n (or a request\'s options.max_effort_n); this key is its old '
               'name (given > 0, it wins for pr_planner); 0 = no limit',
        'range': (0.0, 1e6), 'value_of': FORCE_KEY})
    grid_beta: float = field(default=3.0, metadata={
        'doc': 'crowding of the RK4 grid into the middle of each pulse (0 = uniform)',
        'range': (0.0, 10.0)})


@dataclass(frozen=True)
class PlanResult:
    """
    Outcome of :func:`plan_move` (SI units; times on the trajectory's clock, t1 = 0).

    ``cost`` is k of eq. (8) against ``q2_goal`` (rad) from the fine integration; NaN when no
    candidate was evaluated. ``wall_s`` is the planner's wall time (s).
    """

    success: bool
    reason: str
    b1: float = math.nan
    b2: float = math.nan
    tm: float = math.nan
    tf: float = math.nan
    cost: float = math.nan
    evaluations: int = 0
    generations: int = 0
    wall_s: float = 0.0
    q2_goal: float = math.nan
    seed: int = 0

    def trajectory(self, q1d: float) -> SechTrajectory:
        """Return the planned reference Tr of eq. (4) towards ``q1d`` (m); needs a success."""
        if not self.success:
            raise ValueError(f'no trajectory in a failed plan: {self.reason}')
        return SechTrajectory(q1d=q1d, b1=self.b1, b2=self.b2, tm=self.tm, tf=self.tf)


#: |Ṫr(tf)| per unit of B2 / (tf − tm): 18 sech 9 tanh 9 (eq. 6 at θ1 = 9), in 1 (m/s per m/s)
END_SPEED_PER_B2_OVER_W2 = 2.0 * THETA_HALF * abs(float(sech_pulse(THETA_HALF)[1]))


def peak_reference_acceleration(b1, b2, w1, w2):
    """Return max |T̈r| (m/s²) ≈ 324 max(|B1|/w1², |B2|/w2²) (eq. 7 at θ = 0, tails ignored)."""
    k = (2.0 * THETA_HALF) ** 2
    return k * np.maximum(np.abs(b1) / w1 ** 2, np.abs(b2) / w2 ** 2)


class _Problem:
    """
    The cost of one plan request, counting evaluations (vectorised over candidates).

    The search vector is z = (B1, y2, w1, w2): B1 (m), the pulse durations w1 = tm, w2 = tf − tm
    (s), and y2 ∈ [0, 1] placing B2 inside [max(b_min, −κ w2), min(b_max, κ w2)], where
    κ = max_end_speed / (18 sech 9 tanh 9) keeps the reference's own end speed |Ṫr(tf)| (eq. 6)
    below max_end_speed: every z in the box is an admissible trajectory.
    """

    def __init__(self, x_start, q1d, coupling, p2, d2, grid_beta, b_min, b_max,
                 max_end_speed):
        self.integrate = PassiveEndStates(x_start, q1d, coupling, p2, d2, grid_beta)
        self.b_min, self.b_max = b_min, b_max
        self.kappa = max_end_speed / END_SPEED_PER_B2_OVER_W2
        self.evaluations = 0

    def decode(self, z: FloatArray) -> FloatArray:
        """Return (B1, B2, w1, w2) rows (m, m, s, s) for search vectors z of shape (P, 4)."""
        z = np.atleast_2d(z)
        x = z.copy()
        lo2 = np.maximum(self.b_min, -self.kappa * z[:, 3])
        hi2 = np.minimum(self.b_max, self.kappa * z[:, 3])
        x[:, 1] = lo2 + (hi2 - lo2) * z[:, 1]
        return x

    def end_states(self, z: FloatArray, n_steps: int):
        """Return (q2(tf), q̇2(tf)) (rad, rad/s) for search vectors z of shape (P, 4)."""
        x = self.decode(z)
        self.evaluations += x.shape[0]
        return self.integrate(x[:, 0], x[:, 1], x[:, 2], x[:, 2] + x[:, 3], n_steps)


def differential_evolution(func: Callable[[FloatArray], FloatArray], lo: FloatArray,
                           hi: FloatArray, mutation: float, crossover: float, npop: int,
                           maxiter: int, rng: np.random.Generator,
                           on_generation: Callable[[int, FloatArray, float], bool]):
    """
    Minimise ``func`` over the box [lo, hi] by DE/best/1/bin (Storn & Price 1997).

    The classic scheme of scipy's default ``best1bin`` with deferred (generation-wise)
    updating, written out so the whole population is one vectorised cost call per generation
    and the search can be stopped, restarted and polished from the caller: ``func`` maps a
    (P, D) array to P costs; mutant = best + F (x_r1 − x_r2) with r1 ≠ r2 ≠ i, binomial
    crossover with probability CR (one gene always from the mutant), genes leaving the box
    redrawn uniformly inside it, greedy selection. The initial population is a Latin
    hypercube. ``on_generation(generation, best_x, best_cost)`` is called after the initial
    population and after every generation; returning True ends the run. Returns
    (best_x, best_cost, generations).
    """
    dim = lo.size
    width = hi - lo
    # Latin hypercube: one sample in each of npop strata per dimension, strata shuffled
    strata = np.argsort(rng.random((npop, dim)), axis=0)
    pop = lo + width * (strata + rng.random((npop, dim))) / npop
    energy = func(pop)
    rows = np.arange(npop)
    generation = 0
    best = int(np.argmin(energy))
    if on_generation(generation, pop[best], float(energy[best])):
        return pop[best], float(energy[best]), generation
    for generation in range(1, maxiter + 1):
        keys = rng.random((npop, npop))
        keys[rows, rows] = 2.0
        pick = np.argpartition(keys, 2, axis=1)[:, :2]          # two distinct others per member
        mutant = pop[best] + mutation * (pop[pick[:, 0]] - pop[pick[:, 1]])
        cross = rng.random((npop, dim)) < crossover
        cross[rows, rng.integers(0, dim, npop)] = True
        trial = np.where(cross, mutant, pop)
        outside = (trial < lo) | (trial > hi)
        if outside.any():
            trial = np.where(outside, lo + width * rng.random((npop, dim)), trial)
        trial_energy = func(trial)
        better = trial_energy <= energy
        pop[better] = trial[better]
        energy[better] = trial_energy[better]
        best = int(np.argmin(energy))
        if on_generation(generation, pop[best], float(energy[best])):
            break
    return pop[best], float(energy[best]), generation


def _newton_polish(problem: _Problem, x0: FloatArray, goal: float, lo: FloatArray,
                   hi: FloatArray, n_steps: int, tol: float, max_iter: int = 12,
                   chord_steps: Optional[int] = None):
    """
    Solve r(x) = [q2(tf) − goal, q̇2(tf)] = 0 from x0 by Gauss-Newton (minimum-norm steps).

    The two residuals of eq. (8) in four unknowns: each step is the least-norm solution of the
    linearised system in bound-scaled coordinates, with a forward-difference Jacobian (the
    point and its four perturbations in one vectorised call), step halving, and parameters
    that sit on a bound and would be pushed across it frozen for that step (active set).
    With ``chord_steps`` the Jacobian is computed once, on that (coarse) grid, and reused
    (chord method): for the final polish from a coarse solution, where the residual on the
    fine grid is small and one cheap evaluation per iteration suffices. Returns (x, k) with
    k = |r|₁ on the ``n_steps`` grid at the best point seen.
    """
    scale = hi - lo
    x = np.clip(x0, lo, hi)
    fd = 1e-6
    best_x, best_k = x, math.inf
    jac = None
    known = None                              # (q, v) at x from the last line search
    for _ in range(max_iter):
        # perturb inwards so that every Jacobian sample lies inside the box
        sign = np.where(x + fd * scale > hi, -1.0, 1.0)
        if chord_steps is not None:
            if jac is None:
                qj, vj = problem.end_states(np.vstack([x, x + np.diag(sign * fd * scale)]),
                                            chord_steps)
                jac = np.vstack([qj[1:] - qj[0], vj[1:] - vj[0]]) / (sign * fd)
            q0, v0 = known if known is not None else problem.end_states(x, n_steps)
            q0, v0 = float(q0[0]), float(v0[0])
        else:
            if known is not None:
                qp, vp = problem.end_states(x + np.diag(sign * fd * scale), n_steps)
                q0, v0 = float(known[0][0]), float(known[1][0])
            else:
                qa, va = problem.end_states(np.vstack([x, x + np.diag(sign * fd * scale)]),
                                            n_steps)
                q0, v0, qp, vp = float(qa[0]), float(va[0]), qa[1:], va[1:]
            jac = np.vstack([qp - q0, vp - v0]) / (sign * fd)       # dr / d(x/scale)
        r = np.array([q0 - goal, v0])
        k = float(np.abs(r).sum())
        if not (math.isfinite(k) and np.all(np.isfinite(jac))):
            break
        if k < best_k:
            best_x, best_k = x, k
        if k <= tol:
            break
        free = np.ones(4, dtype=bool)
        for _ in range(3):
            step = np.zeros(4)
            step[free] = -np.linalg.lstsq(jac[:, free], r, rcond=None)[0]
            z = (x - lo) / scale + step
            pushed = free & (((z < 0.0) & (x <= lo)) | ((z > 1.0) & (x >= hi)))
            if not pushed.any() or free.sum() - pushed.sum() < 2:
                break
            free &= ~pushed
        step = step * scale
        lam = 1.0
        for _ in range(6):
            trial = np.clip(x + lam * step, lo, hi)
            known = problem.end_states(trial, n_steps)
            if float(abs(known[0][0] - goal) + abs(known[1][0])) < k:
                break
            lam *= 0.5
        else:
            break
        x = trial
    else:
        kt = float(abs(known[0][0] - goal) + abs(known[1][0])) if known is not None else math.inf
        if kt < best_k:
            best_x, best_k = x, kt
    return best_x, best_k


def _fail(reason: str, seed: int, t0: float, **kw) -> PlanResult:
    return PlanResult(success=False, reason=reason, seed=seed,
                      wall_s=time.perf_counter() - t0, **kw)


def plan_move(x_start, q1d: float, q2d: float, robot: RobotParams,
              planner_params: PlannerParams, p2: float = TrackingGains.p2,
              d2: float = TrackingGains.d2,
              seed: Optional[int] = None, time_budget_s: Optional[float] = None,
              progress: Optional[Progress] = None) -> PlanResult:
    """
    Plan the stage-2 sech trajectory from the measured stage-1 end state (§3, eq. 4-8).

    Parameters
    ----------
    x_start : array of 4 floats, the state [q1, q2, q̇1, q̇2] (m, rad, m/s, rad/s) at the switch.
    q1d, q2d : target slider position (m) and link angle (rad, counted modulo 2π).
    robot : the plant's parameters (only ``coupling_gain`` enters).
    planner_params : DE settings and bounds.
    p2, d2 : stage-2 gains of eq. (21) (1/s², 1/s) of the loop that will execute the plan
        (the switch transient and the tracking; default the schema's ``TrackingGains``).
    seed : RNG seed (default ``planner_params.seed``); the plan is deterministic given it
        (unless the time budget cuts the search short).
    time_budget_s : wall-time budget (default ``planner_params.time_budget_s``); a first call's
        numba compile/cache load is not charged to it (but is included in ``wall_s``).
    progress : optional ``progress(generation, best_cost)`` called once per DE generation.

    Returns
    -------
    PlanResult; failures (bad input, unreachable, out of time) have ``success=False`` and a
    reason, and never raise.
    """
    t0 = time.perf_counter()
    pp = planner_params
    seed = pp.seed if seed is None else seed
    budget = pp.time_budget_s if time_budget_s is None else time_budget_s
    try:
        seed = int(seed)
        if seed < 0:
            raise ValueError
    except (TypeError, ValueError, OverflowError):
        return _fail(f'bad seed {seed!r}: need a non-negative integer', 0, t0)
    try:
        xs = np.asarray(x_start, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        return _fail(f'bad start state {x_start!r}: need 4 numbers', seed, t0)
    if xs.shape != (4,):
        return _fail(f'bad start state: need 4 numbers [q1, q2, dq1, dq2], got {xs.size}',
                     seed, t0)
    if not np.all(np.isfinite(xs)):
        return _fail(f'start state not finite: {xs.tolist()}', seed, t0)
    try:
        q1d, q2d, p2, d2 = float(q1d), float(q2d), float(p2), float(d2)
        budget = float(budget)
    except (TypeError, ValueError):
        return _fail('target, gains and time budget must be numbers', seed, t0)
    if not (math.isfinite(q1d) and math.isfinite(q2d)):
        return _fail(f'target not finite: ({q1d}, {q2d})', seed, t0)
    if not (math.isfinite(p2) and math.isfinite(d2) and p2 > 0.0 and d2 > 0.0):
        return _fail(f'stage-2 gains must be finite and positive: P2={p2}, D2={d2}', seed, t0)
    if not (math.isfinite(budget) and budget > 0.0):
        return _fail(f'time budget must be positive and finite, got {budget}', seed, t0)
    coupling = robot.coupling_gain
    if not (math.isfinite(coupling)):
        return _fail('robot coupling gain is not finite', seed, t0)
    lo = np.array([pp.b_min, 0.0, pp.w_min, pp.w_min], dtype=float)
    w_hi = max(pp.w_max, pp.w_max_bounded) if pp.max_effort > 0.0 else pp.w_max
    hi = np.array([pp.b_max, 1.0, w_hi, w_hi], dtype=float)
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and pp.b_min < 0.0 < pp.b_max
            and 0.0 < pp.w_min < pp.w_max):
        # w_min <= 0 would allow tf <= tm
        return _fail(f'bad bounds: B in [{pp.b_min}, {pp.b_max}] m, pulse durations in '
                     f'[{pp.w_min}, {pp.w_max}] s (need b_min < 0 < b_max and '
                     f'0 < w_min < w_max, so that 0 < tm < tf)', seed, t0)
    if not (math.isfinite(pp.max_end_speed) and pp.max_end_speed > 0.0):
        return _fail(f'bad planner.max_end_speed = {pp.max_end_speed}', seed, t0)
    for name in ('mutation', 'crossover', 'epsilon'):
        value = getattr(pp, name)
        if not math.isfinite(value) or value < 0.0:
            return _fail(f'bad planner.{name} = {value}', seed, t0)

    problem = _Problem(xs, q1d, coupling, p2, d2, pp.grid_beta, pp.b_min, pp.b_max,
                       pp.max_end_speed)
    rng = np.random.default_rng(seed)
    # the JIT (first plan of a process) counts in wall_s but not against the budget
    deadline = t0 + warm_up() + budget
    eps = pp.epsilon
    # the equivalent goals q2d + 2πn considered: the nearest to the start angle and
    # goal_turns more on either side
    n0 = round((xs[1] - q2d) / TWO_PI)
    goals = q2d + TWO_PI * np.arange(n0 - pp.goal_turns, n0 + pp.goal_turns + 1)
    # best_k: best search cost (with the duration bias); k_any: best unbiased k of any
    # polish (search grid); k, x, goal: the best fine-grid result
    state = {'generations': 0, 'best_k': math.inf, 'k_any': math.inf, 'k': math.inf, 'x': None,
             'goal': math.nan, 'tried': 0, 'effort_rejects': 0, 'peak_min': math.inf}

    bounded = pp.max_effort > 0.0
    # kg, the least effective mass the slider row can show, m1 + m2 − b c sin² q2 at
    # sin² q2 = 1 (eq. 1-2 with q̈2 = c sin q2 q̈1): this × the peak T̈r is a force the
    # reference needs at least (near its peak), so candidates above the bound are penalised
    light_mass = robot.m1 + robot.m2 - robot.m2 * robot.l2 * coupling

    def nearest_goal(q2_end: float) -> float:
        return float(goals[np.argmin(np.abs(goals - q2_end))])

    def search_cost(pop: FloatArray) -> FloatArray:
        q, v = problem.end_states(pop, pp.search_steps)
        k = np.min(np.abs(q[:, None] - goals[None, :]), axis=1) + np.abs(v)
        k = k + pp.duration_weight * (pop[:, 2] + pop[:, 3] - 2.0 * pp.w_min)
        if pp.accel_weight > 0.0 or bounded:
            x = problem.decode(pop)
            acc = peak_reference_acceleration(x[:, 0], x[:, 1], x[:, 2], x[:, 3])
            k = k + pp.accel_weight * acc
            if bounded:   # steer the search to plans the bound admits (checked exactly later)
                k = k + np.maximum(0.0, light_mass * acc / pp.max_effort - 1.0)
        return np.where(np.isfinite(k), k, 1e9)

    def try_polish(x: FloatArray) -> bool:
        """Newton from x on the search grid, then on the fine grid; keep the best exact k."""
        state['tried'] += 1
        q, _ = problem.end_states(x, pp.search_steps)
        goal = nearest_goal(float(q[0]))
        xc, kc = _newton_polish(problem, x, goal, lo, hi, pp.search_steps, tol=1e-3 * eps)
        state['k_any'] = min(state['k_any'], kc)
        if kc > 0.5 * eps:
            return False
        xf, kf = _newton_polish(problem, xc, goal, lo, hi, pp.final_steps, tol=1e-2 * eps,
                                max_iter=5, chord_steps=pp.search_steps)
        if pp.max_effort > 0.0 and kf <= eps:
            from pr_robot_planner.replan import closed_loop_end_states
            b1, b2, w1, w2 = problem.decode(xf)[0]
            _, peak = closed_loop_end_states(xs, 0.0, [[q1d, b1, b2, w1, w1 + w2]], robot, p2,
                                             d2, period=1e-3, with_peak=True)
            if peak[0] > pp.max_effort:     # a solution, but too strong: rejected
                state['effort_rejects'] += 1
                state['peak_min'] = min(state['peak_min'], float(peak[0]))
                return False
        if kf < state['k']:
            state.update(k=kf, x=xf, goal=goal)
        return kf <= eps

    for _ in range(pp.restarts):
        if time.perf_counter() >= deadline:
            break
        run = {'best': math.inf, 'since': 0, 'polished': math.inf}

        def on_generation(generation: int, x: FloatArray, k: float) -> bool:
            if generation > 0:
                state['generations'] += 1
                if progress is not None:
                    progress(state['generations'], k)
            state['best_k'] = min(state['best_k'], k)
            if k < run['best'] * (1.0 - pp.stall_rtol):
                run['best'], run['since'] = k, 0
            else:
                run['since'] += 1
            # polish a new best once it is promising and clearly better than the last try
            if k <= pp.polish_below and k < 0.5 * run['polished']:
                run['polished'] = k
                if try_polish(x.copy()):
                    return True
            return run['since'] >= pp.stall_generations or time.perf_counter() >= deadline

        x_best, k_best, _ = differential_evolution(
            search_cost, lo, hi, pp.mutation, pp.crossover, pp.popsize * lo.size, pp.maxiter,
            rng, on_generation)
        if state['k'] > eps and k_best < run['polished']:
            try_polish(x_best.copy())
        if state['k'] <= eps:
            break

    wall = time.perf_counter() - t0
    common = dict(evaluations=problem.evaluations, generations=state['generations'],
                  wall_s=wall, seed=seed)
    if state['x'] is None or state['k'] > eps:
        k_best = min(state['k'], state['k_any'])
        if not math.isfinite(k_best):
            k_best = state['best_k']
        why = (f'out of the {budget:g} s time budget' if time.perf_counter() >= deadline else
               f'after {pp.restarts} DE runs')
        if state['effort_rejects']:
            why += (f"; {state['effort_rejects']} solutions rejected by max_effort = "
                    f"{pp.max_effort:g} N (the gentlest needed {state['peak_min']:.3g} N)")
        return PlanResult(success=False,
                          reason=f"not reachable within the planner's bounds (best k={k_best:.3g}"
                                 f', {why})', cost=k_best, q2_goal=state['goal'], **common)
    x = problem.decode(state['x'])[0]
    return PlanResult(success=True, reason='ok', b1=float(x[0]), b2=float(x[1]),
                      tm=float(x[2]), tf=float(x[2] + x[3]), cost=float(state['k']),
                      q2_goal=float(state['goal']), **common)


def load_planner_params(path=None) -> PlannerParams:
    """Return the ``planner.*`` keys of the ``pr_planner`` section of ``config/pr_robot.yaml``."""
    return from_section(PlannerParams, load_section('pr_planner', path), 'planner')
