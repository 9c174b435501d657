"""
The paper's oscillating reference for the slider in stage 2, eq. (4)-(7).

    Tr(t) = q1d + B1 sech θ2 + B2 sech θ1                                       (eq. 4)
    θ2 = 9 (2t − t1 − tm) / (tm − t1),   θ1 = 9 (2t − tm − tf) / (tf − tm)     (eq. 5)

Times are in seconds on the trajectory's own clock, t1 = 0 the start of stage 2 (the plan is
relative to the moment it starts being tracked); positions in m. θ2 sweeps [−9, 9] over
[t1, tm] and θ1 sweeps [−9, 9] over [tm, tf], so each sech pulse is one "swing" of the slider.

With θ̇ = 18/w (w the pulse's duration) and d/dθ sech = −sech tanh,
d²/dθ² sech = sech tanh² − sech³:

    Ṫr = −18 B1 sech θ2 tanh θ2 / (tm − t1) − 18 B2 sech θ1 tanh θ1 / (tf − tm)           (eq. 6)
    T̈r = 324 B1 (sech θ2 tanh² θ2 − sech³ θ2) / (tm − t1)²
        + 324 B2 (sech θ1 tanh² θ1 − sech³ θ1) / (tf − tm)²                             (eq. 7)

``sample(t)`` contract: for t1 ≤ t ≤ tf it returns (Tr, Ṫr, T̈r) from the formulas above; for
t < t1 it returns (Tr(t1), 0, 0) (hold the start point); for t > tf it returns (q1d, 0, 0), the
hold target of stage "hold"; a NaN time raises ValueError (:func:`sech_sample`). The formulas
accept arrays too (:func:`sech_reference`), which the planner uses over a whole population at
once, and plain floats, so the planners' numba kernels compile these very functions.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

#: Half-width of each pulse in θ: sech(9) ≈ 2.47e-4, the residue left at a pulse's ends.
THETA_HALF = 9.0


def pulse_phase(t, start, end):
    """
    Return θ = 9 (2t − start − end) / (end − start) of eq. (5) at time(s) ``t`` (s).

    The phase of the sech pulse that spans [start, end] (s): θ sweeps [−9, 9] over it, at the
    rate θ̇ = 18 / (end − start). Arguments broadcast.
    """
    return THETA_HALF * (2.0 * t - start - end) / (end - start)


def sech_pulse(th):
    """
    Return (φ, φ', φ'') of the unit pulse φ(θ) = sech θ of eq. (4) at phase(s) ``th``.

    φ' = −sech θ tanh θ and φ'' = sech θ tanh² θ − sech³ θ = sech θ (1 − 2 sech² θ): times
    B θ̇ and B θ̇² they are the terms of eq. (6) and (7). Broadcasts; a phase so large that cosh
    overflows gives (0, −0, 0).
    """
    s = 1.0 / np.cosh(th)
    return s, -s * np.tanh(th), s * (1.0 - 2.0 * s * s)


def sech_reference(t, q1d, b1, b2, tm, tf, t1=0.0):
    """
    Return (Tr, Ṫr, T̈r) of eq. (4), (6), (7) at time(s) ``t`` (s), with no clamping.

    All arguments broadcast (numpy arrays allowed): units m, m, m, s, s, s. The one definition
    of eq. (4)-(7) (with :func:`pulse_phase` and :func:`sech_pulse`): the controller samples
    it (:func:`sech_sample`), the planners' kernels compile it (:mod:`pr_robot_model.jit`).
    """
    w2 = tm - t1
    w1 = tf - tm
    s2, ds2, dds2 = sech_pulse(pulse_phase(t, t1, tm))
    s1, ds1, dds1 = sech_pulse(pulse_phase(t, tm, tf))
    k2, k1 = 2.0 * THETA_HALF / w2, 2.0 * THETA_HALF / w1   # θ̇ of each pulse (1/s)
    pos = q1d + b1 * s2 + b2 * s1
    vel = k2 * b1 * ds2 + k1 * b2 * ds1
    acc = k2 ** 2 * b1 * dds2 + k1 ** 2 * b2 * dds1
    return pos, vel, acc


def sech_sample(t: float, q1d: float, b1: float, b2: float, tm: float,
                tf: float) -> tuple[float, float, float]:
    """
    Return (Tr, Ṫr, T̈r) at trajectory time ``t`` (s, one number) per the module's contract.

    (Tr(0), 0, 0) before 0, (q1d, 0, 0) after tf, :func:`sech_reference` in between; a NaN
    time gives NaN (:meth:`SechTrajectory.sample` refuses it).
    """
    if t > tf:
        return q1d, 0.0, 0.0
    if t < 0.0:
        return sech_reference(0.0, q1d, b1, b2, tm, tf)[0], 0.0, 0.0
    return sech_reference(t, q1d, b1, b2, tm, tf)


@dataclass(frozen=True)
class SechTrajectory:
    """
    The stage-2 reference of eq. (4) with its parameters (m, m, m, s, s; t1 = 0).

    ``tm`` is the joint of the two pulses and ``tf`` the end of stage 2, both measured from the
    start of the trajectory; 0 < tm < tf is required.
    """

    q1d: float
    b1: float
    b2: float
    tm: float
    tf: float

    def __post_init__(self) -> None:
        values = (self.q1d, self.b1, self.b2, self.tm, self.tf)
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f'trajectory parameters must be finite: {values}')
        if not 0.0 < self.tm < self.tf:
            raise ValueError(f'need 0 < tm < tf, got tm={self.tm}, tf={self.tf}')

    def sample(self, t: float) -> tuple[float, float, float]:
        """Return (Tr, Ṫr, T̈r) at trajectory time ``t`` (s) per the module's contract."""
        if math.isnan(t):
            raise ValueError('trajectory sampled at NaN time')
        pos, vel, acc = sech_sample(t, self.q1d, self.b1, self.b2, self.tm, self.tf)
        return float(pos), float(vel), float(acc)

    def sample_array(self, t) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return (Tr, Ṫr, T̈r) arrays at times ``t`` (s) with the contract of :meth:`sample`."""
        t = np.asarray(t, dtype=float)
        pos, vel, acc = sech_reference(np.clip(t, 0.0, self.tf), self.q1d, self.b1, self.b2,
                                       self.tm, self.tf)
        after = t > self.tf
        pos = np.where(after, self.q1d, pos)
        vel = np.where((t < 0.0) | after, 0.0, vel)
        acc = np.where((t < 0.0) | after, 0.0, acc)
        return pos, vel, acc
