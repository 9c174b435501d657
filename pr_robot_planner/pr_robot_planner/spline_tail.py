"""
A direct move's reference continued by a fresh B-spline segment: the re-plan tail (issue 13).

A direct plan's reference (:class:`~.spline_trajectory.SplineTrajectory`) has fixed knots on
[0, tf]: re-planning its control points (:func:`~.spline_replan.refine_spline`) can neither
lengthen the move (a min_time plan under model error has no force left to correct with) nor
act in its last spans (no control point begins there; with 16 spans the last 31 % of the move
ran open loop). A :class:`TailSpline` keeps the reference ``head`` up to ``t_join`` and
continues it with a clamped quintic B-spline of its own duration T (free, so a re-plan may
lengthen the move) on S uniform spans, τ = t − t_join ∈ [0, T]:

    Tr(t) = head(t)                        t < t_join
    Tr(t) = Σ_i c_i B_i,5(τ / T)           t_join ≤ t ≤ t_join + T = tf

The first three control points are set by the head's (Tr, Ṫr, T̈r) at t_join, so the reference,
its velocity and acceleration — hence the force of eq. (21) — are continuous at the join; the
last three equal q1d (rest at tf); the S − 1 interior ones (``free``, m) are free. A tail's head
may itself be a tail (one per re-plan). ``sample`` has the contract of the other references
(held at q1s before 0 and at q1d after tf). :func:`pieces` gives any of these references as
quintic pieces on absolute time, what the re-plan's shooting kernel evaluates.

Family name ``'bspline5_tail'``; :meth:`TailSpline.parameters` is a record (the head's
parameters, then t_join, T, S and the free points), not a plan a planner publishes.
Units: m, s. No ROS import.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import functools
import math
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from pr_robot_planner.sech_trajectory import SechTrajectory
from pr_robot_planner.spline_trajectory import (
    CLAMPED, evaluate, span_basis, SplineTrajectory)

FloatArray = npt.NDArray[np.float64]

#: Name of this family (``SimResult.summary()['correction']['trajectory']['family']``).
FAMILY = 'bspline5_tail'

#: s, the piece length of :func:`hermite_pieces` (a sech pulse of the paper lasts 2-10 s)
HERMITE_WIDTH_S = 0.01


@functools.lru_cache(maxsize=32)
def _start_matrix(spans: int) -> FloatArray:
    """A (3, 3): [p, T v / S, T² a / (2 S²)] = A @ c[0:3], the clamped start of S spans."""
    basis = span_basis(spans)
    return np.array([[basis[i, 0, k] for i in range(CLAMPED)] for k in range(CLAMPED)])


def start_controls(start, duration, spans: int) -> FloatArray:
    """
    Return the first three control points (m) giving (Tr, Ṫr, T̈r) = ``start`` (m, m/s, m/s²)
    at τ = 0 for segment durations ``duration`` (s; an array gives one row per duration).
    """
    p, v, a = (float(x) for x in start)
    w = np.asarray(duration, dtype=float) / spans   # span duration s
    rhs = np.stack(np.broadcast_arrays(p, v * w, 0.5 * a * w * w), axis=-1)
    return np.linalg.solve(_start_matrix(spans), rhs[..., None])[..., 0]


def tail_coefficients(start, q1d: float, duration, free) -> FloatArray:
    """(…, S, 6) Horner coefficients of tails with ``duration`` (…) s and ``free`` (…, S − 1) m."""
    free = np.asarray(free, dtype=float)
    spans = free.shape[-1] + 1
    head = start_controls(start, duration, spans)
    head = np.broadcast_to(head, free.shape[:-1] + (CLAMPED,))
    end = np.full(free.shape[:-1] + (CLAMPED,), float(q1d))
    return np.tensordot(np.concatenate([head, free, end], axis=-1), span_basis(spans), axes=1)


@dataclass(frozen=True)
class TailSpline:
    """
    ``head`` (any reference with ``sample``, ``tf``, ``q1s``, ``q1d``) until ``t_join`` (s),
    then a clamped quintic B-spline of ``duration`` (s) with interior controls ``free`` (m).

    ``start`` (derived) is the head's (Tr, Ṫr, T̈r) at t_join; ``coefficients`` the (S, 6)
    Horner coefficients on the local clock τ = t − t_join.
    """

    #: the family name (``'bspline5_tail'``); ``spans`` = len(free) + 1
    family: ClassVar[str] = FAMILY
    head: Any
    t_join: float
    duration: float
    free: tuple[float, ...]
    start: tuple[float, float, float] = field(init=False, compare=False)
    coefficients: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        values = (self.t_join, self.duration) + tuple(self.free)
        if not all(math.isfinite(float(v)) for v in values):
            raise ValueError(f'tail parameters must be finite numbers: {values}')
        if not (self.duration > 0.0 and 0.0 <= self.t_join <= self.head.tf):
            raise ValueError(f'need duration > 0 and 0 <= t_join <= head tf, got '
                             f'{self.duration}, {self.t_join}')
        object.__setattr__(self, 'free', tuple(float(v) for v in self.free))
        start = tuple(float(v) for v in self.head.sample(float(self.t_join)))
        object.__setattr__(self, 'start', start)
        coef = tail_coefficients(start, self.q1d, self.duration, np.array(self.free))
        coef.setflags(write=False)
        object.__setattr__(self, 'coefficients', coef)

    @property
    def q1s(self) -> float:
        """Start of the move (m), the head's."""
        return self.head.q1s

    @property
    def q1d(self) -> float:
        """Target of the move (m), the head's."""
        return self.head.q1d

    @property
    def tf(self) -> float:
        """End of the reference (s): t_join + duration."""
        return float(self.t_join) + float(self.duration)

    def parameters(self) -> tuple[float, ...]:
        """The head's parameters ((B1, B2, tm, tf) for a sech head), then (t_join s,
        duration s, S, free… m): a record."""
        head = self.head
        own = (tuple(head.parameters()) if hasattr(head, 'parameters')
               else (head.b1, head.b2, head.tm, head.tf))   # a sech head (eq. 4)
        return tuple(float(v) for v in own) + (float(self.t_join), float(self.duration),
                                                float(len(self.free) + 1)) + self.free

    def sample(self, t: float) -> tuple[float, float, float]:
        """Return (Tr, Ṫr, T̈r) (m, m/s, m/s²) at trajectory time ``t`` (s), held outside."""
        if math.isnan(t):
            raise ValueError('trajectory sampled at NaN time')
        if t < self.t_join:
            return self.head.sample(t)
        if t > self.tf:
            return self.q1d, 0.0, 0.0
        pos, vel, acc = evaluate(self.coefficients, self.duration, t - self.t_join)
        return float(pos), float(vel), float(acc)

    def sample_array(self, t) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return (Tr, Ṫr, T̈r) arrays at times ``t`` (s) with the same hold contract."""
        t = np.asarray(t, dtype=float)
        head = self.head.sample_array(t)
        own = evaluate(self.coefficients, self.duration, t - self.t_join)
        after = t > self.tf
        before = t < self.t_join
        hold = (self.q1d, 0.0, 0.0)
        return tuple(np.where(before, h, np.where(after, e, o))
                     for h, o, e in zip(head, own, hold))


def root(reference):
    """The reference a chain of tails began with (``reference`` itself if not a tail)."""
    while isinstance(reference, TailSpline):
        reference = reference.head
    return reference


def pieces(reference) -> tuple[FloatArray, FloatArray, FloatArray]:
    """
    Return (starts s, widths s, coefficients (n, 6)) of ``reference`` as n quintic pieces.

    Piece j holds from starts[j] to starts[j + 1] (the last to ``reference.tf``); on it
    Tr = p_j(s) with s = (t − starts[j]) / widths[j] (:func:`~.spline_trajectory.
    horner_sample`). For a :class:`SplineTrajectory` or a :class:`TailSpline` (exact), or a
    :class:`~.sech_trajectory.SechTrajectory` (:func:`hermite_pieces`, interpolated).
    """
    if isinstance(reference, SplineTrajectory):
        n = reference.spans
        width = reference.tf / n
        return (np.arange(n) * width, np.full(n, width),
                np.array(reference.coefficients, dtype=float))
    if isinstance(reference, SechTrajectory):
        return hermite_pieces(reference)
    if isinstance(reference, TailSpline):
        starts, widths, coefs = pieces(reference.head)
        keep = starts < reference.t_join - 1e-12
        n = len(reference.free) + 1
        width = reference.duration / n
        return (np.concatenate([starts[keep], reference.t_join + np.arange(n) * width]),
                np.concatenate([widths[keep], np.full(n, width)]),
                np.concatenate([coefs[keep], reference.coefficients]))
    raise TypeError(f'no pieces for a {type(reference).__name__}')


def hermite_pieces(reference, width: float = HERMITE_WIDTH_S) -> tuple[FloatArray, FloatArray,
                                                                       FloatArray]:
    """
    Return ``reference`` on [0, tf] as quintic Hermite pieces (the :func:`pieces` contract).

    Piece j on [t_j, t_j + w] (w ≤ ``width`` s, uniform) matches (Tr, Ṫr, T̈r) of the
    reference at both ends, so the interpolant is C² and its error O(w⁶) in Tr, O(w⁴) in T̈r:
    for a 4 s pulse of 0.6 m (eq. 4) and w = 0.01 s, 6e-12 m, 2e-9 m/s, 1.5e-6 m/s²
    (tests/unit/test_sech_tail.py). A tail re-plan of a sech move
    (:func:`~.spline_replan.refine_tail`) shoots its head through these pieces.
    """
    tf = float(reference.tf)
    n = max(1, int(math.ceil(tf / width - 1e-9)))
    w = tf / n
    knots = np.arange(n + 1) * w
    pos, vel, acc = (np.asarray(v, dtype=float) for v in reference.sample_array(knots))
    vel, acc = vel * w, acc * w * w   # derivatives in the local variable s = (t − t_j) / w
    p0, v0, a0 = pos[:-1], vel[:-1], acc[:-1]
    dp, v1, a1 = pos[1:] - p0, vel[1:], acc[1:]
    coefs = np.stack([p0, v0, 0.5 * a0,
                      10.0 * dp - 6.0 * v0 - 4.0 * v1 - 1.5 * a0 + 0.5 * a1,
                      -15.0 * dp + 8.0 * v0 + 7.0 * v1 + 1.5 * a0 - a1,
                      6.0 * dp - 3.0 * v0 - 3.0 * v1 - 0.5 * a0 + 0.5 * a1], axis=1)
    return knots[:-1], np.full(n, w), coefs
