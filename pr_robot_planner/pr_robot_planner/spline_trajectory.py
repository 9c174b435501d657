"""
A rest-to-rest slider reference q1(t) as a clamped quintic B-spline (direct planner, issue 7).

    Tr(t) = Σ_i c_i B_i,5(t / tf),   t ∈ [0, tf]

on the knot vector [0]*6, 1/S, 2/S, …, (S−1)/S, [1]*6 (S uniform spans, S + 5 control points
c_i, m). The boundary conditions are built in: the first three control points equal the start
position q1s and the last three the target q1d, so Tr(0) = q1s, Tr(tf) = q1d and
Ṫr = T̈r = 0 at both ends (a clamped B-spline's value, first and second derivative at an end
depend only on its first, two and three control points). The S − 1 interior control points are
free: any choice gives an admissible rest-to-rest reference, so an optimiser needs no
constraints to keep the boundary conditions (the reason for this family: the paper's two sech
pulses, eq. 4, are a 4-parameter special case in spirit, but reach only a few targets; see
``docs/direct.md``).

The spline is kept as one quintic polynomial per span in the local variable s ∈ [0, 1]
(``coefficients``, shape (S, 6), coefficient of s^k in column k), evaluated by Horner's rule;
u = t / tf, span j = ⌊u S⌋, s = u S − j:

    Tr = p_j(s),   Ṫr = p_j'(s) S / tf,   T̈r = p_j''(s) S² / tf².

The coefficients are linear in the control points: :func:`span_basis` gives the (S + 5, S, 6)
tensor, computed once per S from scipy's B-spline and cached.

``sample(t)`` contract (the same as :class:`pr_robot_planner.sech_trajectory.SechTrajectory`):
for 0 ≤ t ≤ tf it returns (Tr, Ṫr, T̈r) (m, m/s, m/s²); for t < 0 it returns (q1s, 0, 0)
(hold the start); for t > tf it returns (q1d, 0, 0); a NaN time raises ValueError.

Flat parameters (family ``'bspline5'``): (q1s, q1d, tf, c_3, …, c_{S+1}) — start (m), target
(m), duration (s), the S − 1 free control points (m); :meth:`SplineTrajectory.parameters` and
:meth:`SplineTrajectory.from_parameters` convert exactly. No ROS import.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import functools
import math

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

#: Name of this family in ``DirectPlan.family`` / ``reference_from_parameters``.
FAMILY = 'bspline5'
#: Spline degree (quintic: T̈r is C², the force of eq. 21 is continuous).
DEGREE = 5
#: Control points fixed at each end (value, first and second derivative).
CLAMPED = 3
#: Spans allowed (a DirectParams range; 1 span = the quintic rest-to-rest polynomial).
MIN_SPANS, MAX_SPANS = 1, 200


@functools.lru_cache(maxsize=32)
def span_basis(spans: int) -> FloatArray:
    """
    Return B (S + 5, S, 6): coefficients of s^k on span j contributed by control point i.

    So ``coefficients = np.tensordot(controls, B, axes=1)`` for a control vector of length
    S + 5. Read-only array (cached per S).
    """
    from scipy.interpolate import BSpline, PPoly
    if not (MIN_SPANS <= spans <= MAX_SPANS):
        raise ValueError(f'spans must be in [{MIN_SPANS}, {MAX_SPANS}], got {spans!r}')
    knots = np.concatenate([np.zeros(DEGREE + 1), np.arange(1, spans) / spans,
                            np.ones(DEGREE + 1)])
    n_ctrl = spans + DEGREE
    basis = np.zeros((n_ctrl, spans, DEGREE + 1))
    for i in range(n_ctrl):
        unit = np.zeros(n_ctrl)
        unit[i] = 1.0
        pp = PPoly.from_spline(BSpline(knots, unit, DEGREE))
        starts = pp.x[:-1]
        keep = np.diff(pp.x) > 0.0
        for c_col, x0 in zip(pp.c[:, keep].T, starts[keep]):
            j = int(round(x0 * spans))
            # PPoly: Σ c[r] (x − x0)^(5−r) with x − x0 = s / S
            for r in range(DEGREE + 1):
                k = DEGREE - r
                basis[i, j, k] = c_col[r] / spans ** k
    basis.setflags(write=False)
    return basis


def full_controls(q1s: float, q1d: float, free: FloatArray) -> FloatArray:
    """Return the S + 5 control points (m): q1s ×3, the S − 1 ``free`` ones, q1d ×3."""
    free = np.asarray(free, dtype=float).reshape(-1)
    return np.concatenate([np.full(CLAMPED, float(q1s)), free, np.full(CLAMPED, float(q1d))])


def span_coefficients(q1s: float, q1d: float, free: FloatArray) -> FloatArray:
    """Return the (S, 6) Horner coefficients of the spline with interior controls ``free``."""
    free = np.asarray(free, dtype=float).reshape(-1)
    return np.tensordot(full_controls(q1s, q1d, free), span_basis(free.size + 1), axes=1)


def evaluate(coefficients: FloatArray, tf: float, t) -> tuple[FloatArray, FloatArray,
                                                              FloatArray]:
    """
    Return (Tr, Ṫr, T̈r) at times ``t`` (s, array) inside [0, tf], by Horner's rule per span.

    Times outside [0, tf] are clamped to it (positions of the end, derivatives of the end
    span); :meth:`SplineTrajectory.sample` applies the hold contract instead.
    """
    spans = coefficients.shape[0]
    u = np.clip(np.asarray(t, dtype=float) / tf, 0.0, 1.0)
    j = np.minimum((u * spans).astype(int), spans - 1)
    s = u * spans - j
    c = coefficients[j]
    pos = c[..., 5]
    vel = 5.0 * c[..., 5]
    acc = 20.0 * c[..., 5]
    for k in (4, 3, 2, 1, 0):
        pos = pos * s + c[..., k]
    for k in (4, 3, 2, 1):
        vel = vel * s + k * c[..., k]
    for k in (4, 3, 2):
        acc = acc * s + k * (k - 1) * c[..., k]
    scale = spans / tf
    return pos, vel * scale, acc * scale * scale


def spline_sample(coefficients, tf: float, q1s: float, q1d: float,
                  t: float) -> tuple[float, float, float]:
    """
    Return (Tr, Ṫr, T̈r) (m, m/s, m/s²) at one time ``t`` (s) with the ``sample`` contract.

    Plain scalar code (Horner's rule on the (S, 6) ``coefficients``), so compiled kernels
    (:func:`pr_robot_model.jit.kernel`) call it as it is; :func:`evaluate` is the array form.
    """
    if t > tf:
        return q1d, 0.0, 0.0
    if t < 0.0:
        return q1s, 0.0, 0.0
    spans = coefficients.shape[0]
    u = t / tf
    j = min(int(u * spans), spans - 1)
    return horner_sample(coefficients[j], u * spans - j, spans / tf)


def horner_sample(c, s: float, k: float) -> tuple[float, float, float]:
    """
    Return (p(s), k p'(s), k² p''(s)) of the quintic p(s) = Σ c[i] s^i (Horner's rule).

    One span of a reference whose local variable is s = k (t − start): (Tr, Ṫr, T̈r) in m,
    m/s, m/s² for ``k`` = 1 / (span duration s). Plain scalar code (kernels call it).
    """
    pos = ((((c[5] * s + c[4]) * s + c[3]) * s + c[2]) * s + c[1]) * s + c[0]
    vel = (((5.0 * c[5] * s + 4.0 * c[4]) * s + 3.0 * c[3]) * s + 2.0 * c[2]) * s + c[1]
    acc = ((20.0 * c[5] * s + 12.0 * c[4]) * s + 6.0 * c[3]) * s + 2.0 * c[2]
    return pos, vel * k, acc * k * k


def support_start(index: int, spans: int) -> float:
    """
    Return u = t / tf (in [0, 1]) where the basis function of control point ``index`` of the
    full control vector begins (knot ``index``): max(0, index − 5) / S. Changing a control
    point leaves Tr and its first four derivatives unchanged before that instant.
    """
    return max(0, index - DEGREE) / spans


@dataclass(frozen=True)
class SplineTrajectory:
    """
    The clamped quintic B-spline reference (m, s): start ``q1s``, target ``q1d``, duration
    ``tf`` > 0 and the S − 1 free interior control points ``free`` (S ≥ 1 spans).

    ``coefficients`` (derived, not compared) holds the per-span polynomials.
    """

    q1s: float
    q1d: float
    tf: float
    free: tuple[float, ...]
    coefficients: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        values = (self.q1s, self.q1d, self.tf) + tuple(self.free)
        if not all(isinstance(v, (int, float, np.floating)) and math.isfinite(v)
                   for v in values):
            raise ValueError(f'spline parameters must be finite numbers: {values}')
        if not self.tf > 0.0:
            raise ValueError(f'need tf > 0, got {self.tf}')
        if not (MIN_SPANS <= len(self.free) + 1 <= MAX_SPANS):
            raise ValueError(f'need 0 to {MAX_SPANS - 1} free control points, got '
                             f'{len(self.free)}')
        object.__setattr__(self, 'free', tuple(float(v) for v in self.free))
        coefficients = span_coefficients(self.q1s, self.q1d, np.array(self.free))
        coefficients.setflags(write=False)
        object.__setattr__(self, 'coefficients', coefficients)

    @property
    def spans(self) -> int:
        """Number of spline spans S."""
        return len(self.free) + 1

    @property
    def family(self) -> str:
        """The family name of the flat parameters (``'bspline5'``)."""
        return FAMILY

    def parameters(self) -> tuple[float, ...]:
        """Return the flat parameters (q1s, q1d, tf, free...) (m, m, s, m...)."""
        return (float(self.q1s), float(self.q1d), float(self.tf)) + self.free

    @classmethod
    def from_parameters(cls, parameters) -> 'SplineTrajectory':
        """Rebuild from :meth:`parameters` (ValueError on a bad length or value)."""
        values = [float(v) for v in parameters]
        if len(values) < 3:
            raise ValueError(f'bspline5 needs at least 3 parameters (q1s, q1d, tf), got '
                             f'{len(values)}')
        return cls(values[0], values[1], values[2], tuple(values[3:]))

    def sample(self, t: float) -> tuple[float, float, float]:
        """Return (Tr, Ṫr, T̈r) (m, m/s, m/s²) at trajectory time ``t`` (s), held outside."""
        if math.isnan(t):
            raise ValueError('trajectory sampled at NaN time')
        if t > self.tf:
            return self.q1d, 0.0, 0.0
        if t < 0.0:
            return self.q1s, 0.0, 0.0
        pos, vel, acc = evaluate(self.coefficients, self.tf, t)
        return float(pos), float(vel), float(acc)

    def sample_array(self, t) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return (Tr, Ṫr, T̈r) arrays at times ``t`` (s) with the same hold contract."""
        t = np.asarray(t, dtype=float)
        pos, vel, acc = evaluate(self.coefficients, self.tf, t)
        before, after = t < 0.0, t > self.tf
        pos = np.where(before, self.q1s, np.where(after, self.q1d, pos))
        vel = np.where(before | after, 0.0, vel)
        acc = np.where(before | after, 0.0, acc)
        return pos, vel, acc
