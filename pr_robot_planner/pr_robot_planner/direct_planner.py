"""
Direct planner (issue 7): one rest-to-rest slider motion from the start state to (q1d, q2d).

Instead of the paper's stage 1 (PD, eq. 13) followed by two sech pulses (eq. 4), the slider
reference Tr(t) on [0, tf] is a clamped quintic B-spline with S spans
(:mod:`.spline_trajectory`): Tr(0) = q1(0), Tr(tf) = q1d and Ṫr = T̈r = 0 at both ends are built
in, the S − 1 interior control points c are free. The executing loop is the existing stage-2
law (eq. 21), which imposes q̈1 = T̈r − P2 (q1 − Tr) − D2 (q̇1 − Ṫr); the passive link follows
from the passive row of eq. (2)-(3), q̈2 = (m2 l2 / (m2 l2² + J2)) sin(q2) q̈1, and the force is
the model's actuated row, τ1 = (q̈1 − f1) / g11 (eq. 10). So a plan is a choice of (tf, c) with

    r(tf, c) = [q2(tf) − q2_goal, q̇2(tf)] = 0,   |τ1(t)| ≤ max_effort_n on [0, tf],   (eq. 8)

q2_goal = q2d + 2πn (several n tried) and the objectives

* ``min_time``:   minimise tf;
* ``min_effort``: minimise E = ∫₀^tf τ1² dt at a given tf (``duration_s``; default
  ``DirectParams.duration_s`` = 23.0 s, the paper's total maneuver time of case 1; the offline
  run ``pr-robot simulate --case caseN --objective min_effort`` passes the case's own
  ``paper.final_s``: 23.0, 24.5, 22.89 s).

Why this family and this method
-------------------------------
*Time scaling.* From rest and with perfect tracking, q̈2 = c sin(q2) q̈1 is invariant under
t → αt: the path q2(u), u = t/tf, depends only on the shape c, and τ1(t) = g(u; c) / tf² with
g = (m1 + m2) q1'' − m2 l2 sin(q2) q2'' − m2 l2 cos(q2) q2'² (derivatives in u; eq. 1). So the
terminal conditions do not depend on tf, the minimum-time tf for a shape is
√(max|g| / max_effort_n), and the minimum-effort shape is the same at every duration
(E = ∫g² du / tf³) until the force bound binds. The planner uses this to find shapes once
at one duration and then solves the real problem with tf as a variable from the scaled shape
(minimum tf, SLSQP with the force bound at the grid points). It does not rely on it: the
search model is the full closed loop (any start velocity).
*Spline.* The boundary conditions cost no constraints and every parameter vector is
admissible; the force is continuous (T̈r is C²); the coefficients are linear in c.
*Global then local.* d/dt(q̇2 / sin q2 − c q̇1) = −cos q2 q̇2² / sin² q2, so a rest-to-rest
motion must take q2 across ±π/2 or through 0/π: motions near the straight line sit on the
edge of the reachable set and local steps from them stall. A short DE (the paper planner's
DE/best/1/bin) over the amplitudes of a few sine modes finds a near-feasible swing (k ≤ 1e-2,
~0.1 s); a *feasible* Gauss-Newton SQP on all 15 control points (restore r = 0 after every
trust-region step) then minimises the effort, or, for min_time, Σ τ^p with p → 16 (towards
the minimax of |τ1|) before the SLSQP over (tf, c). SLSQP and an ℓ1-merit SQP from the same
starts drift off r = 0 (c → r is strongly nonlinear) and were dropped (``docs/direct.md``).
Forward-difference Jacobians of the numba shooting kernel cost well under 1 ms.

Two models
----------
1. Search (``grid_steps`` RK4 steps over [0, tf]): the full 4-state model of eq. (1) under the
   continuous stage-2 law, force constraints at the grid nodes (with ``force_margin``).
2. Execution check and polish: the same loop **sampled** as the controller runs it: τ1 from
   eq. (21) at every control tick (``control_period_s``, default 1 ms), held over the tick,
   RK4 steps of one tick; tf rounded to a whole number of ticks (up for ``min_time``). The
   terminal residual r of this loop is driven below ``tol`` by Gauss-Newton on c (minimum-norm
   steps, forward differences), so the executed move lands (measured |q2 − q2d| ~1e-7 rad).
   The reported duration, effort (Σ τ1² Δt), peak force and cost are of this loop.
   ``control_period_s = 0`` checks the continuous law instead.

The shooting kernel is plain Python compiled by :func:`pr_robot_model.jit.kernel`: it calls the
single definitions of the model (eq. 9-10, :func:`pr_robot_model.dynamics.derivative`) and of
the law (eq. 21, :func:`pr_robot_model.feedback.stage2_tau`, which
:func:`pr_robot_control.laws.stage2_force` applies too) through
:func:`pr_robot_planner.closed_loop.loop_step`; the unit tests compare it with
:func:`pr_robot_model.dynamics.rk4_step` under the stage-2 law.

Bad input never raises: :func:`plan_direct` returns ``success=False`` with a specific
``reason`` (non-finite state, an unknown objective, a start at rest with sin q2 = 0 from which
the link cannot be moved, no solution within the force bound and the longest duration, …).
Units: m, rad, m/s, rad/s, N, s. No ROS import.
"""

from __future__ import annotations

from collections.abc import Callable
import concurrent.futures as cf
from dataclasses import dataclass, field, fields
import math
import threading
import time
from typing import Any, Optional

import numpy as np
import numpy.typing as npt
from pr_robot_model.feedback import stage2_tau
from pr_robot_model.jit import kernel
from pr_robot_model.params import (
    DIRECT_OBJECTIVES, FORCE_KEY, from_section, load_section, RobotParams, TrackingGains)

from pr_robot_planner.closed_loop import loop_step, UNUSED_REFERENCE
from pr_robot_planner.de_planner import differential_evolution
from pr_robot_planner.spline_trajectory import (
    CLAMPED, FAMILY, MAX_SPANS, span_basis, span_coefficients, spline_sample,
    SplineTrajectory)

FloatArray = npt.NDArray[np.float64]
OBJECTIVES = DIRECT_OBJECTIVES   # ('min_time', 'min_effort'), from pr_robot_model.params
TWO_PI = 2.0 * math.pi
#: Families :func:`reference_from_parameters` rebuilds.
FAMILIES = (FAMILY,)


@dataclass(frozen=True)
class DirectParams:
    """
    Settings of the direct planner; YAML keys ``direct.<field>`` in the ``pr_planner`` section.

    SI units (m, s, N, rad).
    """

    spans: int = field(default=16, metadata={
        'doc': 'B-spline spans S (S − 1 free control points)', 'range': (1, MAX_SPANS)})
    grid_steps: int = field(default=120, metadata={
        'doc': 'RK4 steps over [0, tf] of the search model (force checked at the nodes)',
        'range': (8, 100000)})
    starts: int = field(default=4, metadata={
        'doc': 'stop after this many locally optimal shapes (or the best one found twice)',
        'range': (1, 1000)})
    restarts: int = field(default=12, metadata={
        'doc': 'DE runs at most (each a fresh population, amplitudes widening)',
        'range': (1, 10000)})
    modes: int = field(default=4, metadata={
        'doc': 'sine modes of the DE search (amplitudes added to the straight line)',
        'range': (1, 20)})
    de_generations: int = field(default=150, metadata={
        'doc': 'generations per DE run at most', 'range': (1, 100000)})
    de_stop: float = field(default=1e-2, metadata={
        'doc': 'rad: a DE run stops once its terminal miss k is below this', 'range': (0.0, 10.0)})
    de_accept: float = field(default=5e-2, metadata={
        'doc': 'rad: a DE result is polished locally when its k is below this',
        'range': (0.0, 100.0)})
    goal_turns: int = field(default=1, metadata={
        'doc': 'goals q2d + 2πn tried: the nearest to the start angle ± this many',
        'range': (0, 20)})
    max_effort_n: float = field(default=0.0, metadata={
        'doc': 'N, default bound on |τ1| (a request may give its own) = the force bound '
               'limits.max_effort_n; this key is its old name (given > 0, it wins for '
               'pr_planner); 0 = none: min_effort unbounded, min_time needs a request bound',
        'range': (0.0, 1e6), 'value_of': FORCE_KEY})
    duration_s: float = field(default=23.0, metadata={
        'doc': 's, default duration of a min_effort plan (paper, case 1: 23.0 s)',
        'range': (1e-3, 1e4)})
    min_duration_s: float = field(default=0.1, metadata={
        'doc': 's, shortest plan', 'range': (1e-3, 1e4)})
    max_duration_s: float = field(default=60.0, metadata={
        'doc': 's, longest plan: a min_time plan longer than this fails', 'range': (1e-3, 1e4)})
    force_margin: float = field(default=0.99, metadata={
        'doc': 'search model keeps |τ1| ≤ this × the bound (the sampled loop differs a bit)',
        'range': (0.5, 1.0)})
    tol: float = field(default=1e-6, metadata={
        'doc': 'rad, rad/s: terminal residual max(|q2(tf) − q2_goal|, |q̇2(tf)|) of the '
               'sampled loop that the polish reaches', 'range': (1e-12, 1.0)})
    accept_cost: float = field(default=1e-3, metadata={
        'doc': 'rad + rad/s: a plan whose sampled-loop k = |Δq2| + |q̇2| exceeds this fails',
        'range': (1e-12, 10.0)})
    init_amplitude_m: float = field(default=0.8, metadata={
        'doc': 'm, DE bound on each sine-mode amplitude (widened by half every 2 runs)',
        'range': (0.0, 100.0)})
    max_iter: int = field(default=200, metadata={
        'doc': 'iterations per local solve (SQP, SLSQP)', 'range': (1, 100000)})
    rtol: float = field(default=1e-6, metadata={
        'doc': 'a local solve stops when a step lowers its objective by less than this '
               '(relative)', 'range': (1e-15, 1.0)})
    polish_iter: int = field(default=8, metadata={
        'doc': 'Gauss-Newton iterations on the sampled loop', 'range': (0, 1000)})
    time_budget_s: float = field(default=10.0, metadata={
        'doc': 's, wall-time budget of one plan, a cap on every phase (issue 16) — the '
               "kernels' load, the NLP build, DE, IPOPT, shooting's new starts and local "
               'solves, the polish; a collocation plan past it fails with the reason, a '
               'shooting local solve stops at it with its best point',
        'range': (1e-3, 3600.0)})
    seed: int = field(default=0, metadata={'doc': 'default RNG seed', 'range': (0, 2 ** 32 - 1)})
    method: str = field(default='collocation', metadata={
        'doc': "local solve: 'collocation' (CasADi + IPOPT multiple shooting over (tf, c) and "
               "the states, issue 15; falls back to 'shooting' if IPOPT fails) or 'shooting' "
               '(the Gauss-Newton SQP + SLSQP of issue 7)',
        'choices': ('collocation', 'shooting')})
    refine_spans: int = field(default=0, metadata={
        'doc': 'collocation: solve once more on this many spans (> spans), from the best '
               'shape refitted to them (exact for a multiple of spans); 0 = off',
        'range': (0, MAX_SPANS)})
    ipopt_starts: int = field(default=1, metadata={
        'doc': 'collocation: IPOPT solves from this many accepted DE shapes (best kept)',
        'range': (1, 100)})
    de_swings: int = field(default=1, metadata={
        'doc': 'collocation: accepted DE swings ranked (by their time-scaled duration or '
               'effort) before IPOPT starts from the best', 'range': (1, 100)})
    ipopt_max_iter: int = field(default=200, metadata={
        'doc': 'collocation: IPOPT iterations per solve at most (a fixed amount of work)',
        'range': (1, 100000)})
    ipopt_tol: float = field(default=1e-8, metadata={
        'doc': 'collocation: IPOPT tolerance (tol)', 'range': (1e-14, 1.0)})


def load_direct_params(path=None) -> DirectParams:
    """Return the :class:`DirectParams` of the ``pr_planner`` section (``direct.*`` keys)."""
    return from_section(DirectParams, load_section('pr_planner', path), 'direct')


@dataclass(frozen=True)
class DirectPlan:
    """
    Outcome of :func:`plan_direct` (SI units; times on the reference's clock, 0 = start).

    ``reference`` is a :class:`SplineTrajectory` (None on failure); ``parameters`` its flat
    parameters (layout named by ``family``); ``duration_s``, ``effort_n2s`` (∫τ1² dt, N² s),
    ``peak_force_n`` and ``cost`` (|q2(tf) − q2_goal| + |q̇2(tf)|) are of the sampled closed
    loop; ``wall_s`` the planner's wall time; ``method`` the local solve used (``collocation``
    with IPOPT's counts, or ``shooting``, with the reason when it was a fallback).
    """

    success: bool
    reason: str
    objective: str
    family: str = FAMILY
    parameters: tuple[float, ...] = ()
    reference: Any = None
    duration_s: float = math.nan
    effort_n2s: float = math.nan
    peak_force_n: float = math.nan
    q2_goal: float = math.nan
    cost: float = math.nan
    evaluations: int = 0
    wall_s: float = 0.0
    seed: int = 0
    #: how the plan was made: 'collocation (…)' or 'shooting' (with the reason of a fallback)
    method: str = ''

    @property
    def tf(self) -> float:
        """Duration of the motion (s), as ``reference.tf``."""
        return self.duration_s


def reference_from_parameters(family: str, parameters) -> SplineTrajectory:
    """Rebuild the reference of a plan from ``family`` and flat ``parameters`` (ValueError)."""
    if family != FAMILY:
        raise ValueError(f'unknown trajectory family {family!r} (known: {FAMILIES})')
    try:
        values = [float(v) for v in parameters]
    except (TypeError, ValueError) as exc:
        raise ValueError(f'parameters must be numbers: {exc}') from None
    return SplineTrajectory.from_parameters(values)


# ------------------------------------------------------------------------------- kernels
def _py_loop(coef, tf, q1s, q1d, x0, p2, d2, m1, m2, l2, j2, n, held, forces):
    """
    Integrate the stage-2 loop over [0, tf] in n RK4 steps; return (q1, q2, q̇1, q̇2, effort).

    ``held`` = 0: the law inside every RK4 stage (continuous), ``forces[k]`` the force at node
    k (k = 0..n), effort by the trapezoid rule; ``held`` = 1: the force of node k held over
    step k (zero-order hold, one step per control tick), effort Σ τ_k² h, ``forces[n]`` = 0.
    The law is eq. (21) (:func:`pr_robot_model.feedback.stage2_tau`, unsaturated), the step
    :func:`pr_robot_planner.closed_loop.loop_step`; the model is the plant.
    """
    h = tf / n
    model = (m1, m2, l2, j2)
    hold = held == 1
    x0_, x1, x2, x3 = x0[0], x0[1], x0[2], x0[3]
    effort = 0.0
    for k in range(n):
        t = k * h
        pos, vel, acc = spline_sample(coef, tf, q1s, q1d, t)
        tau = stage2_tau(x0_, x1, x2, x3, pos, vel, acc, p2, d2, 0.0, m1, m2, l2, j2)
        forces[k] = tau
        mid = end = UNUSED_REFERENCE
        if not hold:
            mid = spline_sample(coef, tf, q1s, q1d, t + 0.5 * h)
            end = spline_sample(coef, tf, q1s, q1d, t + h)
        x0_, x1, x2, x3 = loop_step(x0_, x1, x2, x3, h, tau, hold, mid, end, p2, d2, 0.0,
                                    model, model)
        if hold:
            effort += forces[k] * forces[k] * h
    if hold:
        forces[n] = 0.0
    else:
        pos, vel, acc = spline_sample(coef, tf, q1s, q1d, tf)
        forces[n] = stage2_tau(x0_, x1, x2, x3, pos, vel, acc, p2, d2, 0.0, m1, m2, l2, j2)
        for k in range(n + 1):
            wk = 0.5 * h if (k == 0 or k == n) else h
            effort += wk * forces[k] * forces[k]
    return x0_, x1, x2, x3, effort


def _py_batch(coefs, tfs, q1s, q1d, x0, p2, d2, m1, m2, l2, j2, n, held, ends, forces,
              efforts):
    """One :func:`_py_loop` run per variant v (coefs[v], tfs[v]): a base and its FD steps."""
    for v in range(coefs.shape[0]):
        out = _loop(coefs[v], tfs[v], q1s, q1d, x0, p2, d2, m1, m2, l2, j2, n, held,
                    forces[v])
        ends[v, 0], ends[v, 1], ends[v, 2], ends[v, 3] = out[0], out[1], out[2], out[3]
        efforts[v] = out[4]


_loop = kernel(_py_loop)
_batch = kernel(_py_batch)


def warm_up() -> float:
    """Compile (or load from numba's cache) the kernels; return the seconds it took."""
    t0 = time.perf_counter()
    coef = span_coefficients(0.0, 0.1, np.zeros(3))
    x0 = np.array([0.0, 0.5, 0.0, 0.0])
    for held in (0, 1):
        _loop(coef, 1.0, 0.0, 0.1, x0, 1.0, 1.8, 1.0, 1.0, 0.5, 0.08, 4, held, np.zeros(5))
        _batch(coef[None], np.ones(1), 0.0, 0.1, x0, 1.0, 1.8, 1.0, 1.0, 0.5, 0.08, 4, held,
               np.zeros((1, 4)), np.zeros((1, 5)), np.zeros(1))
    return time.perf_counter() - t0


#: closed-loop steps per kernel call of a batch that has a deadline (:meth:`_Problem.run`)
BATCH_STEPS = 100_000


class _OverBudget(Exception):
    """A batch of :class:`_Problem` stopped at its deadline."""


_KERNELS_READY: dict = {}               # 'future': the Future of warm_up() (once per process)
_KERNELS_LOCK = threading.Lock()


def kernels_ready(deadline: float = math.inf) -> bool:
    """
    Load the kernels (:func:`warm_up`, once per process, in a thread) and wait for them until
    ``deadline`` (``time.perf_counter()``); False if it passed first (the load goes on).
    """
    with _KERNELS_LOCK:
        future = _KERNELS_READY.get('future')
        if future is None:
            future = _KERNELS_READY['future'] = cf.Future()

            def load() -> None:
                try:
                    future.set_result(warm_up())
                except Exception as exc:   # noqa: BLE001 - handed to the waiting caller
                    future.set_exception(exc)
            # not a daemon (like collocation's builds): exit waits for a load in progress
            threading.Thread(target=load, daemon=False, name='kernel-load').start()
    wait = deadline - time.perf_counter()
    try:
        future.result(timeout=None if math.isinf(wait) else max(wait, 0.0))
    except cf.TimeoutError:
        return False
    return True


def warm_up_collocation(params: 'DirectParams', robot: RobotParams = None,
                        p2: Optional[float] = None, d2: Optional[float] = None,
                        wait: bool = True, nice: int = 0) -> float:
    """
    Build the collocation NLPs of ``params`` for both objectives (~1-1.5 s each, in
    background threads: :func:`pr_robot_planner.collocation.prepare`); with ``wait``, wait for
    them. Return the seconds it took (0 without CasADi). A process pays it once, for any
    robot and gains (parameters of the NLP; ``robot``, ``p2``, ``d2`` are not needed and kept
    for old callers); the planner node starts it before it serves. ``nice``: the build
    threads' lower CPU priority (:func:`pr_robot_planner.collocation.prepare`).
    """
    del robot, p2, d2
    t0 = time.perf_counter()
    try:
        from pr_robot_planner import collocation
    except ImportError:
        return 0.0
    futures = []
    for spans in sorted({params.spans, params.refine_spans} - {0}):
        for min_time in (True, False):
            futures.append(collocation.prepare(
                spans=spans, steps=params.grid_steps, min_time=min_time,
                max_iter=params.ipopt_max_iter, tol=params.ipopt_tol, nice=nice))
    if None in futures:
        return 0.0
    if wait:
        for future in futures:
            future.result()
    return time.perf_counter() - t0


@dataclass
class LoopRun:
    """One integration of the stage-2 loop: end state, ∫τ1² dt (N² s), node forces (N)."""

    end: FloatArray
    effort: float
    forces: FloatArray


def run_loop(reference: SplineTrajectory, x0, robot: RobotParams, p2: float, d2: float,
             n_steps: int, held: bool) -> LoopRun:
    """
    Integrate the stage-2 loop (eq. 21 on the model of eq. 1) along ``reference`` from x0.

    ``held``: the force computed at each of the ``n_steps`` ticks of tf / n_steps seconds and
    held (the controller's sampling); else the continuous law. See :func:`_py_loop`.
    """
    forces = np.zeros(n_steps + 1)
    out = _loop(reference.coefficients, reference.tf, reference.q1s, reference.q1d,
                np.asarray(x0, dtype=float), p2, d2, robot.m1, robot.m2, robot.l2, robot.J2,
                int(n_steps), 1 if held else 0, forces)
    return LoopRun(np.array(out[:4]), float(out[4]), forces)


# ------------------------------------------------------------------------------- problem
@dataclass
class _Eval:
    """One batch run: residual r (2,), forces (n+1,), effort, and optional Jacobians."""

    r: FloatArray
    forces: FloatArray
    effort: float
    end: FloatArray
    jr: Optional[FloatArray] = None     # (2, m) over the free controls
    jf: Optional[FloatArray] = None     # (n+1, m)
    je: Optional[FloatArray] = None     # (m,)
    dr_dt: Optional[FloatArray] = None  # (2,) over tf
    df_dt: Optional[FloatArray] = None  # (n+1,)


class _Problem:
    """
    The shooting problem of one request over the free controls c (m) and the duration tf (s).

    ``held`` False: the search model (continuous law, ``n`` RK4 steps over tf); True: the
    sampled loop (one step per control tick, ``n`` ticks). Jacobians are forward differences,
    all runs of one Jacobian in one numba call (:func:`_batch`).
    """

    def __init__(self, x0, q1d, robot, p2, d2, spans, n_steps, held=False):
        self.x0 = np.asarray(x0, dtype=float)
        self.q1s = float(x0[0])
        self.q1d = float(q1d)
        self.robot = robot
        self.p2, self.d2 = float(p2), float(d2)
        self.m = spans - 1
        self.n = int(n_steps)
        self.held = 1 if held else 0
        self.goal = 0.0
        self.evaluations = 0
        self.free_moving = True  # False: at rest with sin q2 = 0 (r is constant)
        #: time.perf_counter() after which a long batch stops between its runs (_OverBudget)
        self.deadline = math.inf
        self.basis = np.ascontiguousarray(span_basis(spans)[CLAMPED:CLAMPED + self.m])
        self.basis2d = self.basis.reshape(self.m, -1)
        self.fixed = span_coefficients(self.q1s, self.q1d, np.zeros(self.m))

    def coefficients(self, c: FloatArray) -> FloatArray:
        """Return the (S, 6) span coefficients for free controls c."""
        if self.m == 0:
            return self.fixed.copy()
        return self.fixed + (c @ self.basis2d).reshape(self.fixed.shape)

    def end_states(self, tf: float, controls: FloatArray) -> FloatArray:
        """Return the end states (P, 4) of P control vectors (P, m) at duration tf."""
        count = controls.shape[0]
        coefs = np.ascontiguousarray(
            self.fixed[None] + (controls @ self.basis2d).reshape((count,) + self.fixed.shape))
        ends = np.zeros((count, 4))
        forces = np.zeros((count, self.n + 1))
        efforts = np.zeros(count)
        rb = self.robot
        _batch(coefs, np.full(count, tf), self.q1s, self.q1d, self.x0, self.p2, self.d2,
               rb.m1, rb.m2, rb.l2, rb.J2, self.n, self.held, ends, forces, efforts)
        self.evaluations += count
        return ends

    def run(self, tf: float, c: FloatArray, jac: bool = False, jac_t: bool = False) -> _Eval:
        """Integrate at (tf, c); with ``jac`` (``jac_t``) also the Jacobian over c (tf)."""
        c = np.asarray(c, dtype=float)
        base = self.coefficients(c)
        variants = [base[None]]
        tfs = [tf]
        steps = 1e-6 * np.maximum(1.0, np.abs(c))
        if jac and self.m:
            variants.append(base[None] + steps[:, None, None] * self.basis)
            tfs.extend([tf] * self.m)
        t_step = 1e-6 * max(1.0, tf)
        if jac_t:
            variants.append(base[None])
            tfs.append(tf + t_step)
        coefs = np.ascontiguousarray(np.concatenate(variants))
        tfs = np.array(tfs)
        count = coefs.shape[0]
        ends = np.zeros((count, 4))
        forces = np.zeros((count, self.n + 1))
        efforts = np.zeros(count)
        rb = self.robot
        # a long batch (the sampled loop at a fine period) runs in chunks of ~BATCH_STEPS
        # steps, the deadline checked between them: the same numbers, stoppable
        chunk = count if math.isinf(self.deadline) else max(1, BATCH_STEPS // self.n)
        for lo in range(0, count, chunk):
            if lo and time.perf_counter() > self.deadline:
                raise _OverBudget
            hi = min(count, lo + chunk)
            _batch(coefs[lo:hi], tfs[lo:hi], self.q1s, self.q1d, self.x0, self.p2, self.d2,
                   rb.m1, rb.m2, rb.l2, rb.J2, self.n, self.held, ends[lo:hi], forces[lo:hi],
                   efforts[lo:hi])
        self.evaluations += count
        res = np.empty((count, 2))
        res[:, 0] = ends[:, 1] - self.goal
        res[:, 1] = ends[:, 3]
        out = _Eval(res[0], forces[0], float(efforts[0]), ends[0])
        if jac and self.m:
            sl = slice(1, 1 + self.m)
            out.jr = ((res[sl] - res[0]) / steps[:, None]).T
            out.jf = ((forces[sl] - forces[0]) / steps[:, None]).T
            out.je = (efforts[sl] - efforts[0]) / steps
        elif jac:
            out.jr = np.zeros((2, 0))
            out.jf = np.zeros((self.n + 1, 0))
            out.je = np.zeros(0)
        if jac_t:
            out.dr_dt = (res[-1] - res[0]) / t_step
            out.df_dt = (forces[-1] - forces[0]) / t_step
        return out


def _node_weights(n: int) -> FloatArray:
    """Trapezoid weights of the n + 1 grid nodes on [0, 1]."""
    w = np.full(n + 1, 1.0 / n)
    w[0] = w[-1] = 0.5 / n
    return w


def _restore(problem: _Problem, tf: float, c: FloatArray, tol: float, max_iter: int,
             ev: Optional[_Eval] = None, radius: float = 1.0):
    """
    Drive r(c) = 0 by Gauss-Newton with minimum-norm steps (at most ``radius`` m per control
    point, halved on failure). Returns (c, evaluation with Jacobian, success).
    """
    if ev is None or ev.jr is None:
        ev = problem.run(tf, c, jac=True)
    if not problem.free_moving:
        return c, ev, True
    for _ in range(max_iter):
        r = ev.r
        norm = float(np.max(np.abs(r)))
        if not math.isfinite(norm):
            return c, ev, False
        if norm <= tol:
            return c, ev, True
        step = -np.linalg.lstsq(ev.jr, r, rcond=None)[0]
        size = float(np.max(np.abs(step)))
        if size > radius:
            step *= radius / size
        accepted = False
        for _half in range(6):
            trial = problem.run(tf, c + step)
            if np.all(np.isfinite(trial.r)) and np.sum(np.abs(trial.r)) < np.sum(np.abs(r)):
                accepted = True
                break
            step *= 0.5
        if not accepted:
            return c, ev, False
        c = c + step
        ev = problem.run(tf, c, jac=True)
    return c, ev, float(np.max(np.abs(ev.r))) <= tol


def _shape_sqp(problem: _Problem, c0: FloatArray, tf: float, power: int, max_iter: int,
               tol: float, deadline: float, rtol: float = 1e-7
               ) -> tuple[FloatArray, bool, _Eval]:
    """
    Minimise Σ w_k (τ_k / s)^p subject to r = 0 over c at fixed tf (feasible Gauss-Newton SQP).

    p = 2 is the effort ∫τ1² dt (up to the factor tf s²); a large even p approaches the
    minimax of |τ1|, i.e. (time scaling) the minimum duration. The start is first made
    feasible (:func:`_restore`). Each iteration solves the KKT system of the Gauss-Newton
    model (Hessian p(p−1) Σ w τ^(p−2) ∇τ∇τᵀ) with the linearised r = 0, limits the step to a
    trust radius on max |Δc| (m), and restores r = 0 from the trial point by a few
    Gauss-Newton steps; the trial is taken when it is feasible and lowers the objective
    (radius doubled), else the radius shrinks. The shooting map c → r is strongly nonlinear,
    so an ℓ1 merit function alone lets the iterates drift off r = 0; restoring every step
    keeps them on it. Stops when an accepted step lowers the objective by less than ``rtol``
    (relative) or the radius collapses. Returns (c, feasible, evaluation at c).
    """
    w = _node_weights(problem.n)
    c, ev, ok = _restore(problem, tf, np.array(c0, dtype=float), tol, 12)
    if not ok:
        return c, False, ev
    scale = max(float(np.max(np.abs(ev.forces))), 1e-9)
    m = c.size
    radius = 0.1
    moving = problem.free_moving

    def obj(forces):
        return float(np.sum(w * (forces / scale) ** power))

    f_val = obj(ev.forces)
    for _ in range(max_iter):
        if time.perf_counter() > deadline or m == 0:
            break
        y = ev.forces / scale
        jf = ev.jf / scale
        g = power * jf.T @ (w * y ** (power - 1))
        hw = power * (power - 1) * w * y ** (power - 2)
        hess = jf.T @ (hw[:, None] * jf)
        hess += 1e-10 * max(float(np.trace(hess)) / m, 1e-12) * np.eye(m)
        jr = ev.jr if moving else np.zeros((2, m))
        kkt = np.zeros((m + 2, m + 2))
        kkt[:m, :m] = hess
        kkt[:m, m:] = jr.T
        kkt[m:, :m] = jr
        rhs = np.concatenate([-g, -(ev.r if moving else np.zeros(2))])
        try:
            step = np.linalg.lstsq(kkt, rhs, rcond=1e-14)[0][:m]
        except np.linalg.LinAlgError:
            break
        size = float(np.max(np.abs(step)))
        if not math.isfinite(size) or size < 1e-12:
            break
        full = size <= radius
        if not full:
            step *= radius / size
        c_new, ev_new, ok = _restore(problem, tf, c + step, tol, 4, radius=radius)
        f_new = obj(ev_new.forces) if ok else math.inf
        if ok and f_new < f_val:
            rel = (f_val - f_new) <= rtol * max(abs(f_val), 1e-30)
            c, ev, f_val = c_new, ev_new, f_new
            if full:
                radius = min(2.0 * max(radius, size), 2.0)
            else:
                radius = min(2.0 * radius, 2.0)
            if rel:
                break
        else:
            radius = 0.25 * min(radius, size)
            if radius < 1e-7:
                break
    return c, True, ev


def _min_time_slsqp(problem: _Problem, tf0: float, c0: FloatArray, bound: float,
                    max_iter: int, t_lo: float, t_hi: float, deadline: float):
    """
    Minimise tf over (tf, c) with r = 0 and |τ1| ≤ bound at the grid nodes (SLSQP).

    Returns (tf, c, success); used from the time-scaled minimax shape, so it starts feasible.
    """
    from scipy.optimize import minimize  # here: its import costs ~0.7 s of a node's start
    cache: dict[str, Any] = {}

    def ev_at(v):
        key = v.tobytes()
        if cache.get('key') != key:
            cache['key'] = key
            cache['ev'] = problem.run(float(v[0]), v[1:], jac=True, jac_t=True)
        return cache['ev']

    def timed_out(_):
        if time.perf_counter() > deadline:
            raise StopIteration

    cons = [{'type': 'ineq',
             'fun': lambda v: np.concatenate([bound - ev_at(v).forces, bound + ev_at(v).forces]),
             'jac': lambda v: np.vstack([
                 -np.column_stack([ev_at(v).df_dt, ev_at(v).jf]),
                 np.column_stack([ev_at(v).df_dt, ev_at(v).jf])])}]
    if problem.free_moving:
        cons.append({'type': 'eq', 'fun': lambda v: ev_at(v).r,
                     'jac': lambda v: np.column_stack([ev_at(v).dr_dt, ev_at(v).jr])})
    v0 = np.concatenate([[tf0], c0])
    grad = np.zeros(v0.size)
    grad[0] = 1.0
    try:
        with np.errstate(all='ignore'):
            res = minimize(lambda v: float(v[0]), v0, jac=lambda v: grad, constraints=cons,
                           method='SLSQP', bounds=[(t_lo, t_hi)] + [(None, None)] * c0.size,
                           options={'maxiter': max_iter, 'ftol': 1e-9}, callback=timed_out)
        v = res.x
    except StopIteration:
        v = np.frombuffer(cache['key'], dtype=float) if 'key' in cache else v0
    except (ValueError, ArithmeticError, np.linalg.LinAlgError):
        return tf0, c0, False
    return float(v[0]), np.array(v[1:]), bool(np.all(np.isfinite(v)))


def _field_range(cls, name: str) -> tuple[float, float]:
    """The ``metadata['range']`` of a dataclass field."""
    return next(f.metadata['range'] for f in fields(cls) if f.name == name)


def _goals(q2: float, q2d: float, turns: int) -> list[float]:
    """Return q2d + 2πn for the n nearest to q2 and ``turns`` more either side, nearest first."""
    n0 = round((q2 - q2d) / TWO_PI)
    goals = [q2d + TWO_PI * (n0 + k) for k in range(-turns - 1, turns + 2)]
    goals.sort(key=lambda g: abs(g - q2))
    return goals[:2 * turns + 1]


def _fail(reason: str, objective: str, seed: int, t0: float, evaluations: int = 0,
          **kw) -> DirectPlan:
    return DirectPlan(success=False, reason=reason, objective=str(objective),
                      evaluations=evaluations, wall_s=time.perf_counter() - t0, seed=seed, **kw)


def _finite(*values) -> bool:
    try:
        return all(math.isfinite(float(v)) for v in values)
    except (TypeError, ValueError):
        return False


def _polish(problem: _Problem, c0: FloatArray, tf: float, tol: float, max_iter: int,
            deadline: float = math.inf):
    """
    Gauss-Newton on the sampled loop's r(c) = [q2(tf) − goal, q̇2(tf)] (minimum-norm steps),
    no new iteration after ``deadline`` (``time.perf_counter()``; the caller fails then).

    Returns (c, evaluation at c).
    """
    c = np.array(c0, dtype=float)
    ev = problem.run(tf, c, jac=problem.free_moving and max_iter > 0)
    for _ in range(max_iter):
        if not problem.free_moving or time.perf_counter() > deadline:
            break
        r = ev.r
        if not np.all(np.isfinite(r)) or np.max(np.abs(r)) <= tol:
            break
        delta = -np.linalg.lstsq(ev.jr, r, rcond=None)[0]
        improved = False
        for alpha in (1.0, 0.5, 0.25):
            trial = problem.run(tf, c + alpha * delta)
            if np.all(np.isfinite(trial.r)) and np.max(np.abs(trial.r)) < np.max(np.abs(r)):
                c = c + alpha * delta
                improved = True
                break
        if not improved:
            break
        ev = problem.run(tf, c, jac=True)
    return c, ev


def _de_swing(index: int, params: DirectParams, miss, rng,
              hard: Optional[float] = None) -> tuple[FloatArray, float]:
    """
    DE run ``index`` (1-based) over the sine-mode amplitudes (bound widened by half every two
    runs) on the terminal miss; returns (amplitudes, k). Stops at k ≤ ``de_stop``, after 25
    generations without a 30 % gain, after ``de_generations``, or (shooting) at ``hard``.
    """
    amp = params.init_amplitude_m * (1.0 + (index - 1) // 2 * 0.5)
    lo, hi = -amp * np.ones(params.modes), amp * np.ones(params.modes)
    stall = {'best': math.inf, 'since': 0}

    def on_generation(gen, _x, best_k):
        if best_k < stall['best'] * 0.7:
            stall['best'], stall['since'] = best_k, gen
        return (best_k <= params.de_stop or gen - stall['since'] > 25
                or (hard is not None and time.perf_counter() > hard))

    amplitudes, k_best, _ = differential_evolution(
        miss, lo, hi, 0.5, 0.7, 10 * params.modes, params.de_generations, rng, on_generation)
    return amplitudes, k_best


def _collocation_candidates(x0, q1d, goal_arr, search: _Problem, miss, line, modes,
                            objective: str, tf_req: Optional[float], tf_shape: float,
                            params: DirectParams, robot: RobotParams, p2: float, d2: float,
                            margin_bound: float, bound: float, rng, deadline: float,
                            progress) -> tuple[list, str, bool]:
    """
    Phases 1-2 by collocation (issue 15): DE swings, then IPOPT (:mod:`.collocation`).

    DE runs as in the shooting path but stops by its own counts (``de_stop``, 25
    generations without progress, ``de_generations``); from each accepted swing (k ≤
    ``de_accept``) IPOPT solves the full problem (min_time: from the time-scaled duration
    of the swing), until ``ipopt_starts`` solves succeeded or ``restarts`` DE runs are spent.
    ``deadline`` is only a cap (the wall budget): DE, the wait for the NLP's build and IPOPT
    stop at it, and the plan fails; before it the work is the same at any load.
    Returns (candidates (value, goal, tf, c) best first, a note on what IPOPT did, whether
    the wall budget ran out). No candidate: the caller falls back to the shooting path.
    """
    from pr_robot_planner import collocation
    min_time = objective == 'min_time'
    # min_time: tf free up to the schema's limit; a result above max_duration_s then fails
    # with the shooting path's reason ('not reachable ... and duration <= ...')
    t_cap = max(params.max_duration_s, _field_range(DirectParams, 'max_duration_s')[1])
    out, failures, solves = [], 0, 0
    best = math.inf
    status = ''
    swings = []   # (value, index, goal, tf0, c0): accepted DE swings, ranked by their value
    index = 0

    def over(what: str):
        return [], f'{solves} IPOPT solves, {failures} failed; stopped {what}', True

    if collocation.prepare(spans=params.spans, steps=params.grid_steps, min_time=min_time,
                           max_iter=params.ipopt_max_iter, tol=params.ipopt_tol) is None:
        return [], 'CasADi is not installed', False   # (a build runs while DE searches)
    while len(out) < params.ipopt_starts and not (failures >= 2 and not out):
        # more swings until de_swings are in hand (or the DE runs are spent)
        while len(swings) < params.de_swings and index < params.restarts:
            if time.perf_counter() > deadline:
                return over(f'before DE run {index + 1}')
            index += 1
            amplitudes, k_best = _de_swing(index, params, miss, rng, deadline)
            if time.perf_counter() > deadline:
                return over(f'in DE run {index}')
            if progress is not None:
                progress(index, best)
            if k_best > params.de_accept:
                continue
            c0 = line + amplitudes @ modes
            ev = search.run(tf_shape, c0)
            goal = float(goal_arr[np.argmin(np.abs(goal_arr - ev.end[1]))])
            peak = float(np.max(np.abs(ev.forces)))
            if min_time:   # time scaling: the swing's shortest duration under the bound
                tf0 = min(max(tf_shape * math.sqrt(peak / margin_bound),
                              params.min_duration_s), t_cap)
                value = tf0
            else:          # ∫τ1² ∝ 1 / T³ from rest (time scaling)
                tf0 = float(tf_req)
                value = ev.effort * (tf_shape / tf0) ** 3
            swings.append((value, index, goal, tf0, c0))
        if not swings:
            break
        swings.sort(key=lambda v: (v[0], v[1]))
        value0, _, goal, tf0, c0 = swings.pop(0)
        try:
            sol = collocation.solve(
                x0, q1d, goal, tf0, c0, robot=robot, p2=p2, d2=d2, spans=params.spans,
                steps=params.grid_steps, min_time=min_time, bound=margin_bound,
                t_lo=params.min_duration_s, t_hi=t_cap,
                max_iter=params.ipopt_max_iter, tol=params.ipopt_tol, deadline=deadline)
        except collocation.BudgetExceeded as exc:
            return over(f'({exc})')
        if sol is None:
            return [], 'CasADi is not installed', False
        solves += 1
        if sol.success and np.all(np.isfinite(sol.c)):
            effort = float(tf0 * np.sum(_node_weights(params.grid_steps) * sol.forces ** 2))
            value = sol.tf if min_time else effort
            out.append((value, goal, sol.tf, sol.c))
            best = min(best, value)
        else:
            failures += 1
            status = sol.status
    out.sort(key=lambda v: v[0])
    fine = params.refine_spans
    if out and fine > params.spans:
        value, goal, tf, c = out[0]
        c_fine = _refine(x0[0], q1d, c, fine)
        try:
            sol = collocation.solve(
                x0, q1d, goal, tf, c_fine, robot=robot, p2=p2, d2=d2, spans=fine,
                steps=params.grid_steps, min_time=min_time, bound=margin_bound,
                t_lo=params.min_duration_s, t_hi=t_cap,
                max_iter=params.ipopt_max_iter, tol=params.ipopt_tol, deadline=deadline)
        except collocation.BudgetExceeded as exc:
            return over(f'({exc})')
        solves += 1
        if sol is not None and sol.success and np.all(np.isfinite(sol.c)):
            effort = float(tf * np.sum(_node_weights(params.grid_steps) * sol.forces ** 2))
            out.insert(0, (sol.tf if min_time else effort, goal, sol.tf, sol.c))
        else:
            failures += 1
    note = f'{solves} IPOPT solves, {failures} failed' + (f' ({status})' if status else '')
    return out, note, False


def _refine(q1s: float, q1d: float, c: FloatArray, spans: int) -> FloatArray:
    """The free control points on ``spans`` uniform spans of the same spline (knot insertion)."""
    coarse = span_coefficients(q1s, q1d, c)
    u = (np.arange(8 * spans) + 0.5) / (8 * spans)
    from pr_robot_planner.collocation import node_basis
    pos_c, _, _ = node_basis(c.size + 1, u)
    pos_f, _, _ = node_basis(spans, u)
    del coarse
    target = pos_c @ np.concatenate([[q1s] * CLAMPED, c, [q1d] * CLAMPED])
    fixed = pos_f[:, :CLAMPED].sum(axis=1) * q1s + pos_f[:, -CLAMPED:].sum(axis=1) * q1d
    return np.linalg.lstsq(pos_f[:, CLAMPED:-CLAMPED], target - fixed, rcond=None)[0]



def plan_direct(state, q1_target, q2_target, *, objective: str = 'min_time',
                robot: RobotParams, params: DirectParams, max_effort_n: Optional[float] = None,
                duration_s: Optional[float] = None, control_period_s: float = 1e-3,
                seed: int = 0, time_budget_s: Optional[float] = None,
                progress: Optional[Callable[[int, float], None]] = None,
                p2: Optional[float] = None, d2: Optional[float] = None) -> DirectPlan:
    """
    Plan one rest-to-rest slider motion from ``state`` to (q1_target, q2_target) (module doc).

    Parameters
    ----------
    state : sequence of 4 floats
        Start [q1, q2, q̇1, q̇2] (m, rad, m/s, rad/s), normally at rest.
    q1_target, q2_target : float
        Target (m, rad); q2 counts modulo 2π (goals q2d + 2πn, ``params.goal_turns``).
    objective : str
        'min_time' or 'min_effort' (:data:`OBJECTIVES`).
    robot, params : RobotParams, DirectParams
        Model and planner settings.
    max_effort_n : float, optional
        Bound on |τ1| (N) of the sampled loop (default ``params.max_effort_n``; 0 there: none,
        which min_effort accepts and min_time refuses).
    duration_s : float, optional
        min_effort: the duration (s) (None or 0: ``params.duration_s``); min_time: ignored.
    control_period_s : float
        Force hold of the executing controller (s); 0: continuous law.
    seed : int
        RNG seed of the initial shapes (the plan is deterministic given it).
    time_budget_s : float, optional
        Wall-time budget (s, default ``params.time_budget_s``); no new start after it.
    progress : callable, optional
        ``progress(start_index, best_objective)`` after every start.
    p2, d2 : float, optional
        Stage-2 gains of the executing controller (default the schema's ``TrackingGains``,
        ``controller.p2`` / ``controller.d2``).

    """
    t_wall = time.perf_counter()
    try:
        seed = int(seed)
    except (TypeError, ValueError):
        return _fail(f'seed must be an integer, got {seed!r}', objective, 0, t_wall)
    if objective not in OBJECTIVES:
        return _fail(f'unknown objective {objective!r} (known: {", ".join(OBJECTIVES)})',
                     str(objective), seed, t_wall)
    try:
        x0 = np.asarray(state, dtype=float).reshape(4)
    except (TypeError, ValueError):
        return _fail(f'state must be 4 numbers [q1, q2, dq1, dq2], got {state!r}', objective,
                     seed, t_wall)
    if not (np.all(np.isfinite(x0)) and _finite(q1_target, q2_target)):
        return _fail(f'non-finite state or target: state={x0.tolist()}, target='
                     f'({q1_target}, {q2_target})', objective, seed, t_wall)
    q1d, q2d = float(q1_target), float(q2_target)
    bound = params.max_effort_n if max_effort_n is None or max_effort_n == 0.0 else max_effort_n
    if bound == 0.0 and objective == 'min_time':
        return _fail('min_time needs a force bound: options.max_effort_n (or max_effort_n) or '
                     'limits.max_effort_n > 0 N (0 = none)', objective, seed, t_wall)
    if bound == 0.0:   # no force bound: min_effort unconstrained
        bound = math.inf
    elif not (_finite(bound) and bound > 0.0):
        return _fail(f'max_effort_n must be a finite number > 0, got {bound!r}', objective,
                     seed, t_wall)
    bound = float(bound)
    if not (_finite(control_period_s) and 0.0 <= control_period_s <= 1.0):
        return _fail(f'control_period_s must be in [0, 1] s, got {control_period_s!r}',
                     objective, seed, t_wall)
    p2 = TrackingGains.p2 if p2 is None else p2
    d2 = TrackingGains.d2 if d2 is None else d2
    if not (_finite(p2, d2) and p2 > 0.0 and d2 > 0.0):
        return _fail(f'stage-2 gains must be finite and > 0, got p2={p2!r}, d2={d2!r}',
                     objective, seed, t_wall)
    budget = params.time_budget_s if time_budget_s is None else time_budget_s
    if not (_finite(budget) and budget > 0.0):
        return _fail(f'time_budget_s must be > 0, got {budget!r}', objective, seed, t_wall)
    t_lo, t_hi = params.min_duration_s, params.max_duration_s
    if objective == 'min_effort':
        tf_req = params.duration_s if duration_s is None or duration_s == 0.0 else duration_s
        if not (_finite(tf_req) and t_lo <= tf_req <= t_hi):
            return _fail(f'duration_s must be in [{t_lo:g}, {t_hi:g}] s, got {tf_req!r}',
                         objective, seed, t_wall)
        tf_req = float(tf_req)
    else:
        tf_req = None
    deadline = t_wall + budget          # no new global search after this
    # every local solve stops by this: the budget itself, for both methods (a cap, issue 16;
    # shooting's SQP / SLSQP were allowed 1.5x it before)
    hard = deadline

    def solve_by() -> float:
        """Deadline of one local solve: a quarter of the budget, and the hard deadline."""
        return min(hard, time.perf_counter() + 0.25 * budget)

    if not kernels_ready(deadline):
        return _fail(f'time budget exceeded: {budget:g} s (loading the compiled kernels, '
                     'once per process)', objective, seed, t_wall)
    goals = _goals(x0[1], q2d, params.goal_turns)
    at_rest_fixed = abs(math.sin(x0[1])) < 1e-9 and abs(x0[3]) < 1e-12
    if at_rest_fixed:
        # eq. (2): q̈2 = c sin(q2) q̈1 with q̇2 = 0 keeps q2 where it is, whatever the slider does
        if abs(goals[0] - x0[1]) > params.accept_cost:
            return _fail(
                f'not reachable: the link is at rest at q2 = {x0[1]:.6g} rad with sin q2 = 0, '
                'where eq. (2) (q2_ddot = c sin(q2) q1_ddot) cannot move it; target q2 = '
                f'{q2d:.6g} rad (mod 2 pi) differs', objective, seed, t_wall)
        goals = [goals[0]]

    m = params.spans - 1
    search = _Problem(x0, q1d, robot, p2, d2, params.spans, params.grid_steps)
    search.free_moving = not at_rest_fixed
    rng = np.random.default_rng(seed)
    line = x0[0] + (q1d - x0[0]) * (np.arange(1, m + 1) / (m + 1))
    tf_shape = tf_req if tf_req is not None else min(max(10.0, t_lo), t_hi)
    search_tol = 1e-9
    margin_bound = params.force_margin * bound
    power = 2 if objective == 'min_effort' else 16

    # Phase 1: shapes of least effort (force bound off) at tf_shape.
    # Global: DE over the amplitudes of a few sine modes added to the straight line, on the
    # terminal miss k = |q2(tf) − goal| + (tf/π)|q̇2(tf)| (nearest goal). Local: the feasible
    # Gauss-Newton SQP on all S − 1 control points from each DE result. A rest-to-rest motion
    # that stays where cos q2 keeps one sign and sin q2 ≠ 0 cannot exist
    # (d/dt(q̇2 / sin q2 − c q̇1) = −cos q2 q̇2² / sin² q2 vanishes at neither end), so local
    # steps from small motions stall; DE supplies swings large enough to cross those lines.
    u = np.arange(1, m + 1) / (m + 1)
    modes = np.array([np.sin(j * math.pi * u) for j in range(1, params.modes + 1)])
    goal_arr = np.array(goals)
    t_weight = tf_shape / math.pi

    def miss(amplitudes):
        ends = search.end_states(tf_shape, line + amplitudes @ modes)
        k = np.min(np.abs(ends[:, 1:2] - goal_arr[None, :]), axis=1) + t_weight * np.abs(
            ends[:, 3])
        return np.nan_to_num(k, nan=1e9, posinf=1e9)

    def shooting():
        """Phases 1-2 of issue 7 (DE, feasible SQP, SLSQP): (candidates, failure plan)."""
        best = math.inf
        tried = 0
        shapes: list[tuple[float, float, FloatArray, FloatArray]] = []   # (value, goal, c, forces)
        for index in range(1, params.restarts + 1):
            if index > 1 and time.perf_counter() > deadline:
                break
            tried = index
            amplitudes, k_best = _de_swing(index, params, miss, rng, hard)
            if k_best > params.de_accept:
                if progress is not None:
                    progress(index, best)
                continue
            c0 = line + amplitudes @ modes
            end = search.end_states(tf_shape, c0[None])[0]
            search.goal = float(goal_arr[np.argmin(np.abs(goal_arr - end[1]))])
            c, ok, ev = _shape_sqp(search, c0, tf_shape, 2, params.max_iter, search_tol,
                                   solve_by(), rtol=params.rtol)
            if ok:
                peak = float(np.max(np.abs(ev.forces)))
                value = ev.effort if objective == 'min_effort' else tf_shape * math.sqrt(
                    peak / margin_bound)
                shapes.append((value, search.goal, c, ev.forces))
                best = min(best, value)
            if progress is not None:
                progress(index, best)
            # enough: the best value found twice (same basin) among >= 3 solutions
            if len(shapes) >= params.starts or (len(shapes) >= 2 and sum(
                    abs(v[0] - best) <= 1e-4 * best for v in shapes) >= 2):
                break
        if shapes and power != 2:   # min_time: from least effort towards the minimax of |τ1|
            shapes.sort(key=lambda s: s[0])
            refined = []
            for value, goal, c, forces in shapes[:2]:
                search.goal = goal
                for p in (6, power):
                    c2, ok2, ev2 = _shape_sqp(search, c, tf_shape, p, params.max_iter,
                                              search_tol, solve_by(),
                                              rtol=max(params.rtol, 1e-5))
                    if not ok2:
                        break
                    c, forces = c2, ev2.forces
                    value = tf_shape * math.sqrt(float(np.max(np.abs(forces))) / margin_bound)
                refined.append((value, goal, c, forces))
            shapes = refined
        if not shapes:
            return [], _fail(f'no motion to q2 = {q2d:.6g} rad (mod 2 pi) found from '
                             f'{tried} global searches', objective, seed, t_wall,
                             search.evaluations)
        shapes.sort(key=lambda s: s[0])

        # Phase 2: the objective with the force bound at the search model's nodes.
        candidates: list[tuple[float, float, float, FloatArray]] = []   # (value, goal, tf, c)
        for value, goal, c, forces in shapes[:3]:
            search.goal = goal
            peak = float(np.max(np.abs(forces)))
            if objective == 'min_effort':
                if peak <= margin_bound:
                    candidates.append((value, goal, tf_shape, c))
                continue   # the force bound binds: not reachable at this duration with this shape
            tf0 = min(max(value, t_lo), t_hi)
            tf1, c1, ok = _min_time_slsqp(search, tf0, c, margin_bound, params.max_iter, t_lo,
                                          t_hi, solve_by())
            ev = search.run(tf1, c1)
            if ok and np.max(np.abs(ev.r)) <= 1e-7 and np.max(
                    np.abs(ev.forces)) <= margin_bound * (1.0 + 1e-6) and tf1 < tf0:
                candidates.append((tf1, goal, tf1, c1))
            else:   # keep the time-scaled shape itself (feasible by construction from rest)
                candidates.append((tf0, goal, tf0, c))
        if not candidates:
            return [], _fail(f'not reachable within max_effort_n={bound:g} N at duration_s='
                             f'{tf_req:g} s (a min_time plan says the shortest duration)',
                             objective, seed, t_wall, search.evaluations)
        candidates.sort(key=lambda s: s[0])
        return candidates, None

    candidates: list[tuple[float, float, float, FloatArray]] = []   # (value, goal, tf, c)
    ipopt_note = ''
    if params.method == 'collocation' and not at_rest_fixed:
        candidates, ipopt_note, over = _collocation_candidates(
            x0, q1d, goal_arr, search, miss, line, modes, objective, tf_req, tf_shape, params,
            robot, p2, d2, margin_bound, bound, rng, deadline, progress)
        if over:
            return _fail(f'time budget exceeded: {budget:g} s ({ipopt_note})', objective,
                         seed, t_wall, search.evaluations)
    method = f'collocation ({ipopt_note})'
    if not candidates:
        method = 'shooting' + (f' (fallback: {ipopt_note})' if ipopt_note else '')
        candidates, failure = shooting()
        if failure is not None:
            return failure
    if objective == 'min_time' and candidates[0][0] > t_hi:
        return _fail(f'not reachable within max_effort_n={bound:g} N and duration <= '
                     f'{t_hi:g} s (shortest found {candidates[0][0]:.4g} s)', objective, seed,
                     t_wall, search.evaluations)

    # Phase 3: the sampled loop the controller will run; polish; check the bound.
    evals = search.evaluations
    last_reason = ''
    for value, goal, tf, c in candidates:
        for _attempt in range(4):
            if control_period_s > 0.0:
                ticks = max(1, (math.ceil(tf / control_period_s - 1e-9)
                                if tf_req is None else round(tf / control_period_s)))
                tf = ticks * control_period_s
                held = True
            else:
                ticks, held = max(params.grid_steps, int(math.ceil(tf / 1e-3))), False
            loop = _Problem(x0, q1d, robot, p2, d2, len(c) + 1, ticks, held=held)
            loop.goal, loop.free_moving = goal, search.free_moving
            loop.deadline = hard
            try:
                c, ev = _polish(loop, c, tf, params.tol, params.polish_iter, hard)
                over = False
            except _OverBudget:
                over = True
            evals += loop.evaluations
            if over or time.perf_counter() > hard:
                return _fail(f'time budget exceeded: {budget:g} s (in the sampled-loop polish; '
                             f'{method})', objective, seed, t_wall, evals)
            n_forces = ticks if held else ticks + 1
            peak = float(np.max(np.abs(ev.forces[:n_forces])))
            cost = abs(ev.end[1] - goal) + abs(ev.end[3])
            if not math.isfinite(cost) or cost > params.accept_cost:
                last_reason = (f'the sampled closed loop misses the goal: k = {cost:.3g} '
                               f'(> {params.accept_cost:g})')
                break
            if peak <= bound:
                if tf > t_hi + 1e-9:
                    last_reason = (f'not reachable within max_effort_n={bound:g} N and '
                                   f'duration <= {t_hi:g} s')
                    break
                ref = SplineTrajectory(float(x0[0]), q1d, tf, tuple(float(v) for v in c))
                return DirectPlan(
                    success=True, reason='', objective=objective, family=FAMILY,
                    parameters=ref.parameters(), reference=ref, duration_s=tf,
                    effort_n2s=ev.effort, peak_force_n=peak, q2_goal=goal, cost=cost,
                    evaluations=evals, wall_s=time.perf_counter() - t_wall, seed=seed,
                    method=method)
            if tf_req is not None:
                last_reason = (f'not reachable within max_effort_n={bound:g} N at duration_s='
                               f'{tf_req:g} s: the executed loop peaks at {peak:.4g} N')
                break
            # min_time: stretch by the time-scaling factor and try again
            tf *= math.sqrt(peak / bound) * (1.0 + 1e-4)
    return _fail(last_reason or 'no plan passed the sampled closed-loop check', objective,
                 seed, t_wall, evals)
