"""
Direct multiple shooting of a direct plan with CasADi + IPOPT (issue 15, item 4).

The same problem as the search model of :mod:`.direct_planner`: the clamped quintic B-spline
reference (:mod:`.spline_trajectory`; Tr, Ṫr, T̈r linear in the free control points c at a
fixed u = t / tf, scaled by 1 / tf and 1 / tf²), tracked by the continuous stage-2 law
(eq. 21) on the model of eq. (1):

    q̈1 = v = T̈r − P2 (q1 − Tr) − D2 (q̇1 − Ṫr),   q̈2 = (m2 l2 / (m2 l2² + J2)) sin(q2) v,
    τ1 = (v − f1) / g11 = v det / (m2 l2² + J2) − m2 l2 cos(q2) q̇2²          (eq. 2-3, 10)

with det = (m1 + m2)(m2 l2² + J2) − (m2 l2 sin q2)². Decision variables: c (S − 1), the
states X at the N nodes after the start (RK4 over each of the N equal steps of [0, tf] as an
equality constraint), and tf for ``min_time``. Constraints: the RK4 continuity, the terminal
[q2(tf) − goal, q̇2(tf)] = 0, |τ1| ≤ bound at the N + 1 nodes. Objectives: tf (min_time) or
∫τ1² dt by the trapezoid rule at the nodes (min_effort, tf fixed). IPOPT (bundled with
CasADi 3.7.2, exact Hessian, MUMPS) does a fixed amount of work for a given start (at most
``max_iter`` iterations, no wall-clock option): the result depends on the inputs only, not on
the machine's load.

The equations are written here once more in CasADi symbols (the numba kernel calls
:func:`pr_robot_model.feedback.stage2_tau`, which cannot take symbols);
``tests/unit/test_direct_planner.py`` checks that both give the same end states and forces.
The NLP of one (S, N, objective, IPOPT counts) is built once per process (~1-1.5 s of CasADi's
symbolic derivatives, in a background thread: :func:`prepare`; CasADi releases the GIL while
it builds) and reused for every robot, gains, start and goal: those are the NLP's parameters
p. A caller waits for a build only until its deadline (:class:`BudgetExceeded`; the build goes
on for the next call). Calls are serialised by a lock (the planner node plans on worker
threads); IPOPT stops at the caller's deadline through its iteration callback — only a cap:
a solve that ends before it does exactly the same work at any load. No ROS import.
"""

from __future__ import annotations

import concurrent.futures as cf
from dataclasses import dataclass
import math
import os
import threading
import time
from typing import Optional

import numpy as np
import numpy.typing as npt

from pr_robot_planner.spline_trajectory import CLAMPED, span_basis

FloatArray = npt.NDArray[np.float64]
_LOCK = threading.Lock()            # one IPOPT solve at a time (CasADi functions keep buffers)
_BUILDS: dict = {}                  # _Key -> Future of its _Nlp (built once per process)
_BUILDS_LOCK = threading.Lock()
#: parameters p of every NLP: x0 (4), q1s, q1d, goal, tf (min_effort), m1, m2, l2, J2, P2, D2
N_PAR = 14


class BudgetExceeded(Exception):
    """The caller's deadline came before the NLP was built, the solver free or IPOPT done."""


def node_basis(spans: int, u) -> tuple[FloatArray, FloatArray, FloatArray]:
    """
    Return (P, V, A), each (len(u), S + 5): rows map the full control vector to the spline's
    value, d/du and d²/du² at the normalised times ``u`` ∈ [0, 1].
    """
    basis = span_basis(spans)                       # (S + 5, S, 6)
    u = np.asarray(u, dtype=float)
    j = np.minimum((u * spans).astype(int), spans - 1)
    s = u * spans - j
    powers = np.stack([s ** k for k in range(6)], axis=1)                       # (n, 6)
    d1 = np.stack([k * s ** (k - 1) if k else 0 * s for k in range(6)], axis=1)
    d2 = np.stack([k * (k - 1) * s ** (k - 2) if k > 1 else 0 * s for k in range(6)], axis=1)
    sel = basis[:, j, :]                            # (S + 5, n, 6)
    pos = np.einsum('inl,nl->ni', sel, powers)
    vel = np.einsum('inl,nl->ni', sel, d1) * spans
    acc = np.einsum('inl,nl->ni', sel, d2) * spans ** 2
    return pos, vel, acc


@dataclass(frozen=True)
class _Key:
    """What the structure of an NLP depends on (robot, gains, start, goal are parameters)."""

    spans: int
    steps: int
    min_time: bool
    max_iter: int
    tol: float


@dataclass
class Solution:
    """IPOPT's answer: success, IPOPT's status, tf (s), c (m), node forces (N), iterations."""

    success: bool
    status: str
    tf: float
    c: FloatArray
    forces: FloatArray
    iterations: int


def _stop_callback(ca, nx: int, ng: int, npar: int):
    """IPOPT's iteration callback: stop (User_Requested_Stop) once ``deadline`` has passed."""

    class Stop(ca.Callback):
        def __init__(self) -> None:
            ca.Callback.__init__(self)
            self.deadline = math.inf
            self.stopped = False
            self.construct('stop', {})

        def get_n_in(self):
            return ca.nlpsol_n_out()

        def get_n_out(self):
            return 1

        def get_name_in(self, i):
            return ca.nlpsol_out(i)

        def get_name_out(self, i):
            return 'ret'

        def get_sparsity_in(self, i):
            size = {'f': 1, 'x': nx, 'lam_x': nx, 'g': ng, 'lam_g': ng, 'p': npar,
                    'lam_p': npar}[ca.nlpsol_out(i)]
            return ca.Sparsity.dense(size, 1)

        def eval(self, arg):
            if time.perf_counter() > self.deadline:
                self.stopped = True
                return [1]
            return [0]

    return Stop()


class _Nlp:
    """The NLP of one key: the solver, a rollout function and the variable layout."""

    def __init__(self, key: _Key) -> None:
        import casadi as ca
        self.key = key
        spans, n = key.spans, key.steps
        m = spans - 1
        self.m, self.n = m, n

        u_nodes = np.arange(n + 1) / n
        u_mid = (np.arange(n) + 0.5) / n
        pn, vn, an = node_basis(spans, u_nodes)
        pm, vm, am = node_basis(spans, u_mid)

        c = ca.SX.sym('c', m)
        tf = ca.SX.sym('tf')
        # parameters (N_PAR): x0 (4), q1s, q1d, goal, tf (min_effort; ignored for min_time),
        # the robot (m1, m2, l2, J2) and the stage-2 gains (P2, D2)
        par = ca.SX.sym('p', N_PAR)
        x0, q1s, q1d, goal = par[0:4], par[4], par[5], par[6]
        if not key.min_time:
            tf = par[7]
        m1, m2, l2, j2, p2, d2 = (par[8 + i] for i in range(6))
        inertia = m2 * l2 ** 2 + j2
        ml = m2 * l2
        coupling = ml / inertia
        full = ca.vertcat(q1s * np.ones(CLAMPED), c, q1d * np.ones(CLAMPED))

        def sparse(a):              # the basis rows are zero outside a point's 6 spans
            from scipy.sparse import csc_matrix
            a = np.where(np.abs(a) > 1e-14, a, 0.0)
            return ca.DM(csc_matrix(a))

        def refs(p, v, a):
            return (ca.mtimes(sparse(p), full), ca.mtimes(sparse(v), full) / tf,
                    ca.mtimes(sparse(a), full) / tf ** 2)

        pos_n, vel_n, acc_n = refs(pn, vn, an)
        pos_m, vel_m, acc_m = refs(pm, vm, am)

        # one RK4 step of the closed loop and the force at its start, as a CasADi function
        xk = ca.SX.sym('x', 4)
        ra, rb, re = ca.SX.sym('ra', 3), ca.SX.sym('rb', 3), ca.SX.sym('re', 3)
        hs = ca.SX.sym('h')

        def command(x, r):          # eq. (21): the imposed slider acceleration
            return r[2] - p2 * (x[0] - r[0]) - d2 * (x[2] - r[1])

        def rhs(x, r):              # the closed loop, eq. (2)-(3)
            v = command(x, r)
            return ca.vertcat(x[2], x[3], v, coupling * ca.sin(x[1]) * v)

        k1 = rhs(xk, ra)
        k2 = rhs(xk + hs / 2 * k1, rb)
        k3 = rhs(xk + hs / 2 * k2, rb)
        k4 = rhs(xk + hs * k3, re)
        x_next = xk + hs / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        det = (m1 + m2) * inertia - (ml * ca.sin(xk[1])) ** 2
        tau_k = command(xk, ra) * det / inertia - ml * ca.cos(xk[1]) * xk[3] ** 2  # eq. (10)
        model = ca.vertcat(m1, m2, l2, j2, p2, d2)
        step = ca.Function('step', [xk, ra, rb, re, hs, model], [x_next])
        force = ca.Function('force', [xk, ra, model], [tau_k])

        xs = ca.SX.sym('X', 4, n)           # nodes 1..N
        h = tf / n
        ref_a = ca.horzcat(pos_n[:n], vel_n[:n], acc_n[:n]).T
        ref_b = ca.horzcat(pos_m, vel_m, acc_m).T
        ref_e = ca.horzcat(pos_n[1:], vel_n[1:], acc_n[1:]).T
        ref_all = ca.horzcat(pos_n, vel_n, acc_n).T
        starts = ca.horzcat(x0, xs[:, :n - 1])
        nexts = step.map(n)(starts, ref_a, ref_b, ref_e, h, model)
        gaps = ca.vec(xs - nexts)
        tau = force.map(n + 1)(ca.horzcat(x0, xs), ref_all, model).T
        weights = np.full(n + 1, 1.0 / n)
        weights[0] = weights[-1] = 0.5 / n
        effort = tf * ca.dot(ca.DM(weights), tau ** 2)
        terminal = ca.vertcat(xs[1, n - 1] - goal, xs[3, n - 1])
        g = ca.vertcat(gaps, terminal, tau)
        w = ca.vertcat(c, ca.vec(xs)) if not key.min_time else ca.vertcat(tf, c, ca.vec(xs))
        self.n_gap = 4 * n
        objective = tf if key.min_time else effort
        self.stop = _stop_callback(ca, w.numel(), g.numel(), N_PAR)
        opts = {'print_time': False, 'ipopt.print_level': 0, 'ipopt.sb': 'yes',
                'ipopt.max_iter': key.max_iter, 'ipopt.tol': key.tol,
                'iteration_callback': self.stop}
        self.solver = ca.nlpsol('direct', 'ipopt', {'x': w, 'p': par, 'f': objective, 'g': g},
                                opts)
        self.forces_of = ca.Function('forces', [w, par], [tau])
        # rollout of the same RK4 steps from x0 (the start's states from a control vector)
        roll = step.mapaccum('roll', n)
        states = roll(x0, ref_a, ref_b, ref_e, h, model)
        self.rollout = ca.Function('rollout', [c, tf, par], [states]) if key.min_time \
            else ca.Function('rollout', [c, par], [states])

    @staticmethod
    def parameters(x0, q1d: float, goal: float, tf0: float, robot, p2: float,
                   d2: float) -> FloatArray:
        """The NLP's parameter vector p (:data:`N_PAR`)."""
        return np.concatenate([np.asarray(x0, float), [float(x0[0]), q1d, goal, tf0],
                               [robot.m1, robot.m2, robot.l2, robot.J2, p2, d2]]).astype(float)

    def solve(self, x0, q1d, goal, tf0, c0, bound: float, t_lo: float, t_hi: float, *,
              robot, p2: float, d2: float, deadline: float = math.inf) -> Solution:
        """
        Run IPOPT from (tf0, c0) (the states from the rollout of c0); see the module doc.

        Raises :class:`BudgetExceeded` when ``deadline`` (``time.perf_counter()``) passes
        while waiting for the solver or inside IPOPT.
        """
        key = self.key
        par = self.parameters(x0, q1d, goal, tf0, robot, p2, d2)
        states = np.asarray(self.rollout(c0, tf0, par) if key.min_time
                            else self.rollout(c0, par))
        head = [np.array([tf0])] if key.min_time else []
        w0 = np.concatenate(head + [c0, states.T.reshape(-1)])
        inf = np.inf
        lbx = np.full(w0.size, -inf)
        ubx = np.full(w0.size, inf)
        if key.min_time:
            lbx[0], ubx[0] = t_lo, t_hi
        n_tau = self.n + 1
        lbg = np.concatenate([np.zeros(self.n_gap + 2), np.full(n_tau, -bound)])
        ubg = np.concatenate([np.zeros(self.n_gap + 2), np.full(n_tau, bound)])
        wait = deadline - time.perf_counter()
        if wait <= 0.0 or not _LOCK.acquire(timeout=min(wait, threading.TIMEOUT_MAX)):
            raise BudgetExceeded('waiting for the IPOPT solver')
        try:
            self.stop.deadline, self.stop.stopped = deadline, False
            res = self.solver(x0=w0, p=par, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
            stats = self.solver.stats()
            stopped = self.stop.stopped
            self.stop.deadline = math.inf
        finally:
            _LOCK.release()
        if stopped:
            raise BudgetExceeded(f'IPOPT stopped after {stats.get("iter_count", 0)} iterations')
        w = np.asarray(res['x']).reshape(-1)
        forces = np.asarray(self.forces_of(w, par)).reshape(-1)
        tf = float(w[0]) if key.min_time else float(tf0)
        c = w[1:1 + self.m] if key.min_time else w[:self.m]
        return Solution(bool(stats.get('success', False)), str(stats.get('return_status', '')),
                        tf, np.array(c), forces, int(stats.get('iter_count', 0)))


def _key(spans, steps, min_time, max_iter, tol) -> _Key:
    return _Key(int(spans), int(steps), bool(min_time), int(max_iter), float(tol))


def have_casadi() -> bool:
    """Whether CasADi can be imported."""
    try:
        import casadi  # noqa: F401
    except ImportError:
        return False
    return True


def prepare(*, spans: int, steps: int, min_time: bool, max_iter: int,
            tol: float, nice: int = 0) -> Optional[cf.Future]:
    """
    Start building the NLP of these settings in a background thread (once per process);
    return the Future of its :class:`_Nlp` (None without CasADi). ``nice`` > 0 lowers the
    build thread's CPU priority by that much (Linux: per thread), so that a build beside a
    running move does not take the CPU from the simulator and the controller.
    """
    if not have_casadi():
        return None
    key = _key(spans, steps, min_time, max_iter, tol)
    with _BUILDS_LOCK:
        future = _BUILDS.get(key)
        if future is None or (future.done() and future.exception() is not None):
            future = cf.Future()
            _BUILDS[key] = future
            # not a daemon: a CasADi build still running while the interpreter exits crashed
            # it (segmentation fault); exit waits for the build instead (~1-1.5 s CPU)
            threading.Thread(target=_build_into, args=(key, future, nice), daemon=False,
                             name='nlp-build').start()
    return future


def _build_into(key: _Key, future: cf.Future, nice: int = 0) -> None:
    if nice > 0:
        try:
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(),
                           min(19, os.getpriority(os.PRIO_PROCESS, 0) + nice))
        except (AttributeError, OSError):   # not Linux, or not allowed: build at full priority
            pass
    try:
        future.set_result(_Nlp(key))
    except Exception as exc:   # noqa: BLE001 - handed to the waiting caller
        future.set_exception(exc)


def forget() -> None:
    """Drop every built NLP (the next call builds afresh; tests)."""
    with _BUILDS_LOCK:
        _BUILDS.clear()


def build(*, spans: int, steps: int, min_time: bool, max_iter: int, tol: float,
          deadline: float = math.inf) -> Optional[_Nlp]:
    """
    The NLP of these settings (built, or being built, once per process: :func:`prepare`),
    waiting for it until ``deadline`` at most (:class:`BudgetExceeded`); None without CasADi.
    """
    future = prepare(spans=spans, steps=steps, min_time=min_time, max_iter=max_iter, tol=tol)
    if future is None:
        return None
    wait = deadline - time.perf_counter()
    try:
        return future.result(timeout=None if math.isinf(wait) else max(wait, 0.0))
    except cf.TimeoutError:
        raise BudgetExceeded('the NLP is still being built') from None


def solve(x0, q1d: float, goal: float, tf0: float, c0, *, robot, p2: float, d2: float,
          spans: int, steps: int, min_time: bool, bound: float, t_lo: float, t_hi: float,
          max_iter: int, tol: float, deadline: float = math.inf) -> Optional[Solution]:
    """
    Solve the direct plan's NLP from the start (tf0, c0) (module doc); None without CasADi.

    ``bound`` (N) may be inf (no force bound); for min_effort ``tf0`` is the duration.
    ``deadline`` (``time.perf_counter()`` clock) caps the wait for the NLP and IPOPT:
    :class:`BudgetExceeded` after it.
    """
    nlp = build(spans=spans, steps=steps, min_time=min_time, max_iter=max_iter, tol=tol,
                deadline=deadline)
    if nlp is None:
        return None
    return nlp.solve(x0, float(q1d), float(goal), float(tf0),
                     np.asarray(c0, float).reshape(-1), float(bound), float(t_lo),
                     float(t_hi), robot=robot, p2=float(p2), d2=float(d2), deadline=deadline)
