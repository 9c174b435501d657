"""
The planner's evaluation function k of eq. (8), vectorised over a whole DE population.

    k = |q2(tf) − q2_goal| + |q̇2(tf)|                                              (eq. 8)

q2 is integrated from the passive constraint of eq. (2)-(3),

    q̈2 = c · sin(q2) · q̈1,      c = m2 l2 / (m2 l2² + J2)   (``RobotParams.coupling_gain``),

from the measured stage-1 end state x_s = [q1, q2, q̇1, q̇2] (m, rad, m/s, rad/s) at
trajectory time t = 0 to t = tf (s).

The slider acceleration (the one function :func:`slider_acceleration`)
-----------------------------------------------------------------------
Under the stage-2 law (eq. 21, signs fixed) the tracking error e = q1 − Tr obeys
ë + D2 ė + P2 e = 0 exactly, so the slider does not follow Tr itself but

    q̈1(t) = T̈r(t) + ë(t),   e(0) = q1(0) − Tr(0),   ė(0) = q̇1(0) − Ṫr(0),

where Tr is the sech reference of eq. (4)-(7) (:func:`sech_reference`). e(0) is small (the
stage-1 exit tolerance plus B1·sech 9 ≈ 2.5e-4·B1) but the passive joint integrates it for
the whole of stage 2: leaving it out gives final q2 errors of up to ~45 ε1 in the closed loop;
with it the plan is exact for the continuous-time loop. The transient is solved analytically
(:func:`transient_coefficients`, :func:`transient_at`). The q̈1 source is one function,
:func:`slider_acceleration`, in the numpy kernel, and one marked block in the numba kernel: a
later controller model (issue 7: force held over each control period) replaces those. Note
that under a held force q̈1 also depends on q2 (through f1, g11), so that model has to
integrate the full 4-state loop (:mod:`.replan`).

Integration
-----------
Fixed-step RK4, ``n_steps`` steps per pulse: over [0, tm] for the B1 pulse, then over [tm, tf]
for the B2 pulse. In pulse coordinates θ (eq. 5) the passive dynamics of one pulse,
d²q2/dθ² = c sin(q2) B φ''(θ) with φ = sech, do not depend on the pulse's duration (only the
initial drift dq2/dθ = q̇2·w/18 does), so a fixed number of steps per pulse gives the same
accuracy for every duration. The steps are uniform in s ∈ [0, 1] with
u(s) = ½ (1 + sinh(β(2s − 1)) / sinh β) the fraction of the pulse (:func:`stage_grid`): they
crowd where φ'' is large (β = 3: ~25 times smaller error than a uniform grid of the same
size). Error of (q2, q̇2)(tf) against 6000 steps, 300 random candidates per case in the box
|B| ≤ 1.5 m, 3-8 s pulses: 40 steps (the search) median 3-7e-4, worst 0.06-0.74 (violent
spinning candidates; enough to rank them); 600 steps (the final polish) worst 1.2e-5; at the
planned solutions ≤ 7e-8, far below ε1. φ''(θ) at the stage points is shared
by all candidates; each stage also adds the other pulse's tail (kept exactly up to |θ| = 36)
and the switch transient. Two kernels compute the same thing: a numba one
(:func:`passive_end_states`, the fast path, ≈ 8 µs per candidate at 40 steps) and a plain numpy
one on a uniform grid (:func:`passive_end_states_numpy`, the independent reference and the
fallback without numba). The tests check both against solve_ivp of the full 4-state model.
Both are built from the same definitions: eq. (4)-(7) of :mod:`.sech_trajectory`
(``sech_reference``; in pulse form ``pulse_phase`` and ``sech_pulse``, which also give the
stage grid's φ'') and the transient functions here; the numba kernel is the plain function
``_py_kernel`` compiled by :func:`pr_robot_model.jit.kernel`, so it calls those very functions.
"""

from __future__ import annotations

import functools
import math
import time

import numpy as np
import numpy.typing as npt
from pr_robot_model.jit import HAVE_NUMBA, kernel

from pr_robot_planner.sech_trajectory import pulse_phase, sech_pulse, sech_reference, THETA_HALF

FloatArray = npt.NDArray[np.float64]
TWO_PI = 2.0 * math.pi


def transient_coefficients(e0: float, de0: float, p2: float, d2: float):
    """
    Return the closed form of e(t) solving ë + D2 ė + P2 e = 0, e(0) = e0, ė(0) = de0.

    Returns ``(kind, sigma, omega, c1, c2)``: kind 0 (underdamped, D2² < 4 P2):
    e = exp(−σt)(c1 cos ωt + c2 sin ωt); kind 1 (critical): e = exp(−σt)(c1 + c2 t);
    kind 2 (overdamped): e = c1 exp(r1 t) + c2 exp(r2 t) with r1,2 = −σ ± ω.
    Units: e in m, σ and ω in 1/s.
    """
    sigma = 0.5 * d2
    disc = sigma * sigma - p2
    if abs(disc) <= 1e-12 * max(1.0, p2):
        return 1, sigma, 0.0, e0, de0 + sigma * e0
    if disc < 0.0:
        omega = math.sqrt(-disc)
        return 0, sigma, omega, e0, (de0 + sigma * e0) / omega
    omega = math.sqrt(disc)
    r1, r2 = -sigma + omega, -sigma - omega
    c1 = (de0 - r2 * e0) / (r1 - r2)
    return 2, sigma, omega, c1, e0 - c1


def transient_at(t, kind: int, sigma: float, omega: float, c1, c2, p2: float, d2: float):
    """
    Return (e, ė, ë) at time(s) ``t`` (s) of the closed form of :func:`transient_coefficients`.

    ë = −D2 ė − P2 e. Arguments broadcast (numpy arrays or plain floats: the kernel compiles
    this function).
    """
    if kind == 1:
        decay = np.exp(-sigma * t)
        e = decay * (c1 + c2 * t)
        de = decay * (c2 - sigma * (c1 + c2 * t))
    elif kind == 0:
        decay = np.exp(-sigma * t)
        cs, sn = np.cos(omega * t), np.sin(omega * t)
        e = decay * (c1 * cs + c2 * sn)
        de = decay * ((c2 * omega - sigma * c1) * cs - (c1 * omega + sigma * c2) * sn)
    else:
        r1, r2 = -sigma + omega, -sigma - omega
        ea, eb = np.exp(r1 * t), np.exp(r2 * t)
        e = c1 * ea + c2 * eb
        de = r1 * c1 * ea + r2 * c2 * eb
    return e, de, -d2 * de - p2 * e


def switch_transient(t, e0: float, de0: float, p2: float, d2: float):
    """
    Return (e, ė, ë) of the stage-2 tracking error at time(s) ``t`` (s), solved analytically.

    e = q1 − Tr (m) obeys ë + D2 ė + P2 e = 0 (eq. 21 with the signs fixed). Arguments broadcast;
    e0, de0 may be arrays (one per candidate).
    """
    t = np.asarray(t, dtype=float)
    e0 = np.asarray(e0, dtype=float)
    de0 = np.asarray(de0, dtype=float)
    return transient_at(t, *transient_coefficients(e0, de0, p2, d2), p2, d2)


def initial_error(x_start: FloatArray, q1d: float, b1, b2, tm, tf):
    """Return (e(0), ė(0)) = (q1 − Tr(0), q̇1 − Ṫr(0)) in m, m/s for each candidate."""
    pos, vel, _ = sech_reference(0.0, q1d, b1, b2, tm, tf)
    return x_start[0] - pos, x_start[2] - vel


def slider_acceleration(t, x_start: FloatArray, q1d: float, b1, b2, tm, tf,
                        p2: float, d2: float):
    """
    Return q̈1(t) = T̈r(t) + ë(t) (m/s²) of the closed stage-2 loop: the cost's only q̈1 source.

    Arguments broadcast: ``t`` of shape (P, K) against candidate parameters of shape (P, 1).
    """
    e0, de0 = initial_error(x_start, q1d, b1, b2, tm, tf)
    _, _, acc = sech_reference(t, q1d, b1, b2, tm, tf)
    _, _, edd = switch_transient(t, e0, de0, p2, d2)
    return acc + edd


def _grid(tm, tf, n_steps: int):
    """Return stage times (P, 4n+1): 2n+1 points over [0, tm] then 2n over (tm, tf]."""
    s = np.linspace(0.0, 1.0, 2 * n_steps + 1)
    first = tm[:, None] * s[None, :]
    second = tm[:, None] + (tf - tm)[:, None] * s[None, 1:]
    return np.concatenate([first, second], axis=1)


def passive_end_states_numpy(x_start, q1d, b1, b2, tm, tf, coupling, p2=1.0, d2=1.8,
                             n_steps=150):
    """
    Return (q2(tf), q̇2(tf)) arrays (rad, rad/s) for candidate arrays b1, b2 (m), tm, tf (s).

    Plain numpy reference kernel (vectorised over candidates, sequential RK4 in time).
    """
    x_start = np.asarray(x_start, dtype=float)
    b1, b2, tm, tf = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (b1, b2, tm, tf))
    b1, b2, tm, tf = np.broadcast_arrays(b1, b2, tm, tf)
    t = _grid(tm, tf, n_steps)
    acc = coupling * slider_acceleration(t, x_start, q1d, b1[:, None], b2[:, None],
                                         tm[:, None], tf[:, None], p2, d2)
    q = np.full(b1.shape, x_start[1])
    v = np.full(b1.shape, x_start[3])
    for seg, h in ((0, tm / n_steps), (1, (tf - tm) / n_steps)):
        base = seg * 2 * n_steps
        for j in range(n_steps):
            a0, am, a1 = acc[:, base + 2 * j], acc[:, base + 2 * j + 1], acc[:, base + 2 * j + 2]
            k1q, k1v = v, np.sin(q) * a0
            k2q = v + 0.5 * h * k1v
            k2v = np.sin(q + 0.5 * h * k1q) * am
            k3q = v + 0.5 * h * k2v
            k3v = np.sin(q + 0.5 * h * k2q) * am
            k4q = v + h * k3v
            k4v = np.sin(q + h * k3q) * a1
            q = q + h / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q)
            v = v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
    return q, v


@functools.lru_cache(maxsize=16)
def stage_grid(n_steps: int, beta: float):
    """
    Return (u, du/ds, φ''(θ(u))) at the 2n+1 RK4 stage points s = j / (2n) of one pulse.

    u ∈ [0, 1] is the fraction of the pulse's duration, u(s) = ½ (1 + sinh(β(2s − 1)) / sinh β):
    the steps crowd into the pulse's middle, where φ'' = d²sech/dθ² is large, and thin out in
    its tails (β = 0: uniform). Shared by every candidate and both pulses (θ = 9 (2u − 1)).
    """
    s = np.linspace(0.0, 1.0, 2 * n_steps + 1)
    if beta > 0.0:
        z = beta * (2.0 * s - 1.0)
        u = 0.5 * (1.0 + np.sinh(z) / math.sinh(beta))
        du = beta * np.cosh(z) / math.sinh(beta)
    else:
        u, du = s, np.ones_like(s)
    return u, du, sech_pulse(pulse_phase(u, 0.0, 1.0))[2]


def _tail(th):
    """φ''(θ) of :func:`sech_pulse` of another pulse's phase: 0 beyond |θ| = 36 (< 5e-16)."""
    return 0.0 if abs(th) > 36.0 else sech_pulse(th)[2]


def _py_kernel(q20, dq20, q1_0, dq1_0, q1d, b1, b2, tm, tf, coupling, p2, d2, u, du, phi,
               out_q, out_v):
    # One candidate after the other: e(0), ė(0) of the switch transient, then RK4 in s over
    # the B1 pulse (seg 0, duration wa = tm) and the B2 pulse (seg 1, wb = tf − tm) on the
    # shared stage grid u(s); state q = q2, v = q̇2 (d/dt), derivatives taken in s. T̈r is
    # eq. (7) in pulse form: B θ̇² φ''(θ) of the pulse in progress (φ'' on the grid, ``phi``)
    # plus the other pulse's tail at its own phase (eq. 5).
    n = b1.shape[0]
    m = u.shape[0]          # 2 n_steps + 1
    nst = (m - 1) // 2
    hs = 1.0 / nst
    for i in range(n):
        wa, wb = tm[i], tf[i] - tm[i]
        ka, kb = 2.0 * THETA_HALF / wa, 2.0 * THETA_HALF / wb
        tr0, dtr0, _ = sech_reference(0.0, q1d, b1[i], b2[i], tm[i], tf[i])
        kind, sigma, omega, c1, c2 = transient_coefficients(q1_0 - tr0, dq1_0 - dtr0, p2, d2)
        q, v = q20, dq20
        a0 = 0.0
        am = 0.0
        for seg in range(2):
            w = wa if seg == 0 else wb
            own = (b1[i] * ka * ka) if seg == 0 else (b2[i] * kb * kb)
            other = (b2[i] * kb * kb) if seg == 0 else (b1[i] * ka * ka)
            t0 = 0.0 if seg == 0 else wa
            for j in range(m):
                if seg == 1 and j == 0:
                    continue
                t = t0 + w * u[j]
                if seg == 0:
                    tho = pulse_phase(t, wa, tf[i])
                else:
                    tho = pulse_phase(t, 0.0, wa)
                _, _, edd = transient_at(t, kind, sigma, omega, c1, c2, p2, d2)
                # --- q̈1 source (same as slider_acceleration): T̈r + ë, times c ---
                a = coupling * (own * phi[j] + other * _tail(tho) + edd)
                if seg == 0 and j == 0:
                    a0 = a
                    continue
                if j % 2 == 1:
                    am = a
                    continue
                # one RK4 step in s over [s - hs, s]; dq/ds = v dt/ds, dv/ds = a sin q
                ta, tmid, tb = w * du[j - 2], w * du[j - 1], w * du[j]
                k1q, k1v = v * ta, math.sin(q) * a0 * ta
                v2 = v + 0.5 * hs * k1v
                k2q, k2v = v2 * tmid, math.sin(q + 0.5 * hs * k1q) * am * tmid
                v3 = v + 0.5 * hs * k2v
                k3q, k3v = v3 * tmid, math.sin(q + 0.5 * hs * k2q) * am * tmid
                v4 = v + hs * k3v
                k4q, k4v = v4 * tb, math.sin(q + hs * k3q) * a * tb
                q = q + hs / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q)
                v = v + hs / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
                a0 = a
        out_q[i] = q
        out_v[i] = v


_kernel = kernel(_py_kernel)   # nogil: planner threads run in parallel
_WARM = []


def warm_up() -> float:
    """
    Compile (or load from numba's on-disk cache) the kernel once; return the seconds it took.

    The planner calls this before it starts its time budget, so a first plan in a fresh
    process is not cut short by the JIT (measured: ~2-4 s to compile, ~0.5-1 s from the cache).
    Later calls return 0.0 at once.
    """
    if _WARM or not HAVE_NUMBA:
        return 0.0
    t0 = time.perf_counter()
    one = np.ones(1)
    PassiveEndStates([0.0, 0.5, 0.0, 0.0], 0.0, 1.0)(0.1 * one, 0.1 * one, 3.0 * one,
                                                      6.0 * one, 4)
    _WARM.append(True)
    return time.perf_counter() - t0


class PassiveEndStates:
    """
    The cost's integrator bound to one plan request: call with candidate arrays.

    ``PassiveEndStates(x_start, q1d, coupling, p2, d2, grid_beta)(b1, b2, tm, tf, n_steps)``
    returns (q2(tf), q̇2(tf)) like :func:`passive_end_states`, with the per-request constants
    converted once (the planner calls it thousands of times with small batches).
    """

    def __init__(self, x_start, q1d: float, coupling: float, p2: float = 1.0,
                 d2: float = 1.8, grid_beta: float = 3.0) -> None:
        x_start = np.asarray(x_start, dtype=float).reshape(4)
        self._consts = (float(x_start[1]), float(x_start[3]), float(x_start[0]),
                        float(x_start[2]), float(q1d))
        self._gains = (float(coupling), float(p2), float(d2))
        self._x_start, self._q1d = x_start, float(q1d)
        self._grid_beta = float(grid_beta)

    def __call__(self, b1, b2, tm, tf, n_steps: int):
        """Return (q2(tf), q̇2(tf)) for 1-D float arrays b1, b2 (m), tm, tf (s)."""
        if not HAVE_NUMBA:  # pragma: no cover - exercised only where numba is missing
            coupling, p2, d2 = self._gains
            return passive_end_states_numpy(self._x_start, self._q1d, b1, b2, tm, tf,
                                            coupling, p2, d2, 4 * n_steps)
        b1, b2, tm, tf = (np.ascontiguousarray(a, dtype=float) for a in (b1, b2, tm, tf))
        u, du, phi = stage_grid(int(n_steps), self._grid_beta)
        out_q, out_v = np.empty(b1.shape), np.empty(b1.shape)
        _kernel(*self._consts, b1, b2, tm, tf, *self._gains, u, du, phi, out_q, out_v)
        return out_q, out_v


def passive_end_states(x_start, q1d, b1, b2, tm, tf, coupling, p2=1.0, d2=1.8, n_steps=40,
                       grid_beta=3.0):
    """
    Return (q2(tf), q̇2(tf)) arrays (rad, rad/s) for candidate arrays b1, b2 (m), tm, tf (s).

    ``x_start`` is the stage-1 end state [q1, q2, q̇1, q̇2]; ``coupling`` the factor c of
    eq. (2) in 1/m; P2, D2 the stage-2 gains; ``n_steps`` RK4 steps per pulse on the grid of
    :func:`stage_grid` (``grid_beta``). Uses the numba kernel when numba is importable, else
    :func:`passive_end_states_numpy` on a uniform grid of 4 × ``n_steps`` (similar accuracy).
    Arguments broadcast.
    """
    b1, b2, tm, tf = np.broadcast_arrays(*(np.atleast_1d(np.asarray(v, dtype=float))
                                           for v in (b1, b2, tm, tf)))
    return PassiveEndStates(x_start, q1d, coupling, p2, d2, grid_beta)(b1, b2, tm, tf, n_steps)


def wrap_angle(a):
    """Return ``a`` wrapped into [−π, π) (rad)."""
    return (np.asarray(a) + math.pi) % TWO_PI - math.pi


def cost_k(q2_end, dq2_end, q2_goal: float, modulo: bool = False):
    """
    Return k of eq. (8) = |q2(tf) − q2_goal| + |q̇2(tf)|.

    With ``modulo`` the angle error is taken modulo 2π (distance to the nearest q2_goal + 2πn),
    the planner's global-search cost; the reported cost always uses one fixed goal.
    """
    err = np.asarray(q2_end) - q2_goal
    if modulo:
        err = wrap_angle(err)
    return np.abs(err) + np.abs(dq2_end)
