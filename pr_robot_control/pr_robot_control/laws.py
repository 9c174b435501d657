"""
The two control laws of the paper and the stage-1 exit test, eq. (13), (19), (21).

System state / input / parameters
---------------------------------
x = [q1, q2, q1_dot, q2_dot] in m, rad, m/s, rad/s; tau1 in N on the slider. The model's
ẍ-row of the slider is q̈1 = f1(x) + g11(x)·tau1 (eq. 9-10, from
:func:`pr_robot_model.dynamics.drift_and_gain`), and g11 > 0 always, so both laws cancel the
drift and impose a chosen q̈1 exactly (partial feedback linearisation of the active joint):

    stage 1 (eq. 13):  tau1 = (−P1 (q1 − q1d) − D1 q̇1 − f1) / g11
                       ⇒ ë + D1 ė + P1 e = 0 with e = q1 − q1d;
    stage 2 (eq. 21):  tau1 = (T̈r − P2 (q1 − Tr) − D2 (q̇1 − Ṫr) − f1) / g11
                       ⇒ ë + D2 ė + P2 e = 0 with e = q1 − Tr.

The extracted text of eq. (21) lost its minus signs; the signs above are the ones that make the
tracking error obey the stable second-order equation the paper states (tests check it).
Stage 1 ends at the first time with |q1 − q1d| ≤ e1 and |q̇1| ≤ e2 (eq. 19).

The arithmetic of both laws (and :func:`saturate`) is written once, as scalar functions in
:mod:`pr_robot_model.feedback`, which the planners' kernels compile; this module applies them
to a state array and the gain schema. Gains are a frozen schema, :class:`ControlGains`, read
from the ``controller.*`` keys of the ``pr_controller`` section of ``config/pr_robot.yaml``
(:func:`load_gains`; P2, D2 are in the shared ``/**`` section, which the planner reads too,
and the saturation is the suite's one force bound ``limits.max_effort_n``). No ROS import
here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
import os

import numpy as np
import numpy.typing as npt
from pr_robot_model.dynamics import DQ1, DQ2, Q1, Q2
from pr_robot_model.feedback import saturate as saturate  # re-exported: laws.saturate
from pr_robot_model.feedback import stage1_tau, stage2_tau
from pr_robot_model.params import (
    FORCE_KEY, from_section, load_section, OBJECTIVES, RobotParams, TrackingGains)

FloatArray = npt.NDArray[np.float64]

#: The parameters-file section that holds the controller's keys (the controller node's name).
SECTION = 'pr_controller'
#: The key prefix of :class:`ControlGains` inside that section.
PREFIX = 'controller'


@dataclass(frozen=True)
class ControlGains(TrackingGains):
    """
    Gains, tolerances and timing of the two-stage controller (eq. 13, 19, 21), SI units.

    YAML keys ``controller.<field>`` in the ``pr_controller`` section, except ``p2``, ``d2``
    (:class:`~pr_robot_model.params.TrackingGains`: in ``/**``, the planner plans for them),
    ``max_effort`` (the force bound ``limits.max_effort_n`` of ``/**``; ``controller.max_effort``
    is an old key for it) and ``objective`` (per run, not in the file). With the defaults both
    error equations are ë + 1.8 ė + e = 0 (damping ratio 0.9, natural frequency 1 rad/s).
    """

    p1: float = field(default=1.0, metadata={
        'doc': '1/s^2, stage-1 position gain P1 (eq. 13)', 'range': (1e-6, 1e4)})
    d1: float = field(default=1.8, metadata={
        'doc': '1/s, stage-1 velocity gain D1 (eq. 13)', 'range': (1e-6, 1e4)})
    e1: float = field(default=5e-5, metadata={
        'doc': 'm, stage-1 exit tolerance on |q1 - q1d| (eq. 19)', 'range': (1e-12, 1.0)})
    e2: float = field(default=5e-5, metadata={
        'doc': 'm/s, stage-1 exit tolerance on |q1_dot| (eq. 19)', 'range': (1e-12, 1.0)})
    max_effort: float = field(default=0.0, metadata={
        'doc': 'N, symmetric saturation of tau1 = the force bound limits.max_effort_n; this '
               'key is its old name (given > 0, it wins for pr_controller); 0 means none',
        'range': (0.0, 1e6), 'value_of': FORCE_KEY})
    hold_s: float = field(default=10.0, metadata={
        'doc': 's, time q1 is held at q1d after tf before the move reports DONE',
        'range': (0.0, 1e4)})
    stage1_timeout_s: float = field(default=60.0, metadata={
        'doc': 's (the controller\'s clock: sim time on the graph), stage 1 not ending (eq. 19) '
               'this long -> FAILED with the measured miss, q1 held; 0 = wait for ever (not '
               'offline)', 'range': (0.0, 1e6)})
    objective: str = field(default='paper_k', metadata={
        'doc': "what a move minimises: 'paper_k' (the paper's two-stage method: stage 1 PD, "
               "then the sech plan minimising k), 'min_time' / 'min_effort' (a direct move "
               'planned from the start state, tracked by the stage-2 law); a MoveTo goal may '
               'choose its own with options.objective; per run, not in the YAML',
        'choices': OBJECTIVES})

    def __post_init__(self) -> None:
        if self.objective not in OBJECTIVES:
            raise ValueError(f'controller.objective must be one of {OBJECTIVES}, got '
                             f'{self.objective!r}')


def load_gains(path: str | os.PathLike | None = None) -> ControlGains:
    """Return the :class:`ControlGains` of ``config/pr_robot.yaml`` (or of ``path``)."""
    return from_section(ControlGains, load_section(SECTION, path), PREFIX)


def stage1_force(x: FloatArray, q1d: float, gains: ControlGains, robot: RobotParams) -> float:
    """
    Return the stage-1 force tau1 (N) of eq. (13): PD on q1 towards ``q1d`` (m), drift cancelled.

    Parameters
    ----------
    x : array_like, shape (4,)
        State [q1, q2, q1_dot, q2_dot] (m, rad, m/s, rad/s).
    q1d : float
        Slider target (m).
    gains : ControlGains
        Uses ``p1``, ``d1`` and ``max_effort``.
    robot : RobotParams
        Model parameters (Table 2).

    """
    return stage1_tau(x[Q1], x[Q2], x[DQ1], x[DQ2], q1d, gains.p1, gains.d1, gains.max_effort,
                      robot.m1, robot.m2, robot.l2, robot.J2)


def stage2_force(x: FloatArray, ref: tuple[float, float, float], gains: ControlGains,
                 robot: RobotParams) -> float:
    """
    Return the stage-2 force tau1 (N) of eq. (21): track ``ref`` = (Tr, Ṫr, T̈r) (m, m/s, m/s²).

    :func:`pr_robot_model.feedback.stage2_tau` with ``p2``, ``d2``, ``max_effort`` of ``gains``.
    """
    pos, vel, acc = ref
    return stage2_tau(x[Q1], x[Q2], x[DQ1], x[DQ2], pos, vel, acc, gains.p2, gains.d2,
                      gains.max_effort, robot.m1, robot.m2, robot.l2, robot.J2)


def stage1_done(x: FloatArray, q1d: float, e1: float, e2: float) -> bool:
    """Return True when |q1 − q1d| ≤ e1 (m) and |q̇1| ≤ e2 (m/s): the switch rule of eq. (19)."""
    return abs(x[Q1] - q1d) <= e1 and abs(x[DQ1]) <= e2


def is_finite_state(x: FloatArray) -> bool:
    """Return True when all four entries of the state are finite numbers."""
    # A sum of floats is finite exactly when every term is (inf − inf is NaN).
    return len(x) == 4 and math.isfinite(float(x[0]) + float(x[1]) + float(x[2]) + float(x[3]))
