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
The NLP of one (robot, gains, S, N, objective) is built once and cached (~0.5-1 s); calls are
serialised by a lock (the planner node plans on worker threads). No ROS import.
"""

from __future__ import annotations

from dataclasses import dataclass
import functools
import threading
from typing import Optional

import numpy as np
import numpy.typing as npt

from pr_robot_planner.spline_trajectory import CLAMPED, span_basis

FloatArray = npt.NDArray[np.float64]
_LOCK = threading.Lock()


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
    spans: int
    steps: int
    min_time: bool
    m1: float
    m2: float
    l2: float
    j2: float
    p2: float
    d2: float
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


class _Nlp:
    """The cached NLP of one key: the solver, a rollout function and the variable layout."""

    def __init__(self, key: _Key) -> None:
        import casadi as ca
        self.key = key
        spans, n = key.spans, key.steps
        m = spans - 1
        self.m, self.n = m, n
        inertia = key.m2 * key.l2 ** 2 + key.j2
        ml = key.m2 * key.l2
        coupling = ml / inertia

        u_nodes = np.arange(n + 1) / n
        u_mid = (np.arange(n) + 0.5) / n
        pn, vn, an = node_basis(spans, u_nodes)
        pm, vm, am = node_basis(spans, u_mid)

        c = ca.SX.sym('c', m)
        tf = ca.SX.sym('tf')
        # parameters: x0 (4), q1s, q1d, goal, tf (min_effort; ignored for min_time)
        par = ca.SX.sym('p', 8)
        x0, q1s, q1d, goal = par[0:4], par[4], par[5], par[6]
        if not key.min_time:
            tf = par[7]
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
            return r[2] - key.p2 * (x[0] - r[0]) - key.d2 * (x[2] - r[1])

        def rhs(x, r):              # the closed loop, eq. (2)-(3)
            v = command(x, r)
            return ca.vertcat(x[2], x[3], v, coupling * ca.sin(x[1]) * v)

        k1 = rhs(xk, ra)
        k2 = rhs(xk + hs / 2 * k1, rb)
        k3 = rhs(xk + hs / 2 * k2, rb)
        k4 = rhs(xk + hs * k3, re)
        x_next = xk + hs / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        det = (key.m1 + key.m2) * inertia - (ml * ca.sin(xk[1])) ** 2
        tau_k = command(xk, ra) * det / inertia - ml * ca.cos(xk[1]) * xk[3] ** 2  # eq. (10)
        step = ca.Function('step', [xk, ra, rb, re, hs], [x_next])
        force = ca.Function('force', [xk, ra], [tau_k])

        xs = ca.SX.sym('X', 4, n)           # nodes 1..N
        h = tf / n
        ref_a = ca.horzcat(pos_n[:n], vel_n[:n], acc_n[:n]).T
        ref_b = ca.horzcat(pos_m, vel_m, acc_m).T
        ref_e = ca.horzcat(pos_n[1:], vel_n[1:], acc_n[1:]).T
        ref_all = ca.horzcat(pos_n, vel_n, acc_n).T
        starts = ca.horzcat(x0, xs[:, :n - 1])
        nexts = step.map(n)(starts, ref_a, ref_b, ref_e, h)
        gaps = ca.vec(xs - nexts)
        tau = force.map(n + 1)(ca.horzcat(x0, xs), ref_all).T
        weights = np.full(n + 1, 1.0 / n)
        weights[0] = weights[-1] = 0.5 / n
        effort = tf * ca.dot(ca.DM(weights), tau ** 2)
        terminal = ca.vertcat(xs[1, n - 1] - goal, xs[3, n - 1])
        g = ca.vertcat(gaps, terminal, tau)
        w = ca.vertcat(c, ca.vec(xs)) if not key.min_time else ca.vertcat(tf, c, ca.vec(xs))
        self.n_gap = 4 * n
        objective = tf if key.min_time else effort
        opts = {'print_time': False, 'ipopt.print_level': 0, 'ipopt.sb': 'yes',
                'ipopt.max_iter': key.max_iter, 'ipopt.tol': key.tol}
        self.solver = ca.nlpsol('direct', 'ipopt', {'x': w, 'p': par, 'f': objective, 'g': g},
                                opts)
        self.forces_of = ca.Function('forces', [w, par], [tau])
        # rollout of the same RK4 steps from x0 (the start's states from a control vector)
        roll = step.mapaccum('roll', n)
        self.rollout = ca.Function('rollout', [c, tf, par], [roll(x0, ref_a, ref_b, ref_e, h)]) \
            if key.min_time else ca.Function('rollout', [c, par],
                                             [roll(x0, ref_a, ref_b, ref_e, h)])

    def solve(self, x0, q1d, goal, tf0, c0, bound: float, t_lo: float,
              t_hi: float) -> Solution:
        """Run IPOPT from (tf0, c0) (the states from the rollout of c0); see the module doc."""
        key = self.key
        par = np.concatenate([np.asarray(x0, float), [float(x0[0]), q1d, goal, tf0]])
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
        with _LOCK:
            res = self.solver(x0=w0, p=par, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
            stats = self.solver.stats()
        w = np.asarray(res['x']).reshape(-1)
        forces = np.asarray(self.forces_of(w, par)).reshape(-1)
        tf = float(w[0]) if key.min_time else float(tf0)
        c = w[1:1 + self.m] if key.min_time else w[:self.m]
        return Solution(bool(stats.get('success', False)), str(stats.get('return_status', '')),
                        tf, np.array(c), forces, int(stats.get('iter_count', 0)))


@functools.lru_cache(maxsize=16)
def _nlp(key: _Key) -> _Nlp:
    return _Nlp(key)


def _key(robot, p2, d2, spans, steps, min_time, max_iter, tol) -> _Key:
    return _Key(int(spans), int(steps), bool(min_time), float(robot.m1), float(robot.m2),
                float(robot.l2), float(robot.J2), float(p2), float(d2), int(max_iter),
                float(tol))


def build(*, robot, p2: float, d2: float, spans: int, steps: int, min_time: bool,
          max_iter: int, tol: float) -> Optional[_Nlp]:
    """Build (or take from the cache) the NLP of these settings; None without CasADi."""
    try:
        import casadi  # noqa: F401
    except ImportError:
        return None
    return _nlp(_key(robot, p2, d2, spans, steps, min_time, max_iter, tol))


def solve(x0, q1d: float, goal: float, tf0: float, c0, *, robot, p2: float, d2: float,
          spans: int, steps: int, min_time: bool, bound: float, t_lo: float, t_hi: float,
          max_iter: int, tol: float) -> Optional[Solution]:
    """
    Solve the direct plan's NLP from the start (tf0, c0) (module doc); None without CasADi.

    ``bound`` (N) may be inf (no force bound); for min_effort ``tf0`` is the duration.
    """
    nlp = build(robot=robot, p2=p2, d2=d2, spans=spans, steps=steps, min_time=min_time,
                max_iter=max_iter, tol=tol)
    if nlp is None:
        return None
    return nlp.solve(x0, float(q1d), float(goal), float(tf0),
                           np.asarray(c0, float).reshape(-1), float(bound), float(t_lo),
                           float(t_hi))
