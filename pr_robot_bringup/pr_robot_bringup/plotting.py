"""
The paper-style figure of one move (Figures 2-4): q, q̇ and tau1 against time, stages marked.

System state / input / parameters
---------------------------------
Arrays only, so a simulated run and a recorded bag plot the same way: ``t`` (N,) s,
``x`` (N, 4) = [q1, q2, q1_dot, q2_dot] in m, rad, m/s, rad/s, ``tau1`` (N,) N, ``events`` a
list of (time s, label) stage switches. matplotlib is imported inside :func:`plot_run` with the
Agg backend, so importing this module costs nothing and needs no display.
"""

from __future__ import annotations

from collections.abc import Sequence
import math
import os
from typing import Optional

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

_Q1_COLOUR = 'tab:blue'
_Q2_COLOUR = 'tab:red'
_REF_COLOUR = 'tab:green'
_TAU_COLOUR = 'black'
_EVENT_COLOUR = '0.45'


def _finite(value: Optional[float]) -> bool:
    return value is not None and math.isfinite(value)


#: Width of one stage label ('hold 41.60 s', 8 pt) as a fraction of the axes' width, with margin.
_LABEL_WIDTH = 0.11


def label_levels(times: Sequence[float], t0: float, t1: float,
                 width: float = _LABEL_WIDTH) -> list[tuple[int, bool]]:
    """
    (level, right-aligned) for the stage labels at ``times`` (s, sorted) over the axis
    [t0, t1]: a label near the right edge is right-aligned, and a label that would overlap one
    already placed on its level (each ``width`` of the axes) goes one level up.
    """
    span = (t1 - t0) or 1.0
    placed: list[list[tuple[float, float]]] = []
    out = []
    for time_s in times:
        u = (time_s - t0) / span
        right = u > 0.93
        box = (u - width, u) if right else (u, u + width)
        level = 0
        while level < len(placed) and any(a < box[1] and box[0] < b for a, b in placed[level]):
            level += 1
        if level == len(placed):
            placed.append([])
        placed[level].append(box)
        out.append((level, right))
    return out


def plot_run(t: Sequence[float], x: Sequence[Sequence[float]], tau1: Sequence[float],
             events: Sequence[tuple[float, str]],
             reference: Optional[tuple[Sequence[float], Sequence[float]]] = None,
             path: str | os.PathLike = 'run.png', title: str = '',
             q1d: Optional[float] = None, q2d: Optional[float] = None,
             q2_goal: Optional[float] = None, dpi: int = 110) -> str:
    """
    Draw positions, velocities and the slider force of one move and save it as ``path``.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times (s).
    x : array_like, shape (N, 4)
        States [q1, q2, q1_dot, q2_dot] (m, rad, m/s, rad/s).
    tau1 : array_like, shape (N,)
        Slider force (N).
    events : sequence of (float, str)
        Stage switches (time s, label), drawn as vertical lines on all three axes.
    reference : (array_like, array_like), optional
        The planned stage-2 reference (t s, Tr m), overlaid on q1.
    path : path-like
        Output image (the extension picks the format; PNG recommended).
    title : str
        Figure title.
    q1d, q2d, q2_goal : float, optional
        Slider target (m), requested link angle and the equivalent goal used (rad), drawn as
        dashed lines (q2_goal only when it differs from q2d).
    dpi : int
        Resolution of the saved image.

    Returns
    -------
    str
        The path written.

    """
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt

    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float).reshape(-1, 4)
    tau1 = np.asarray(tau1, dtype=float)
    fig, axes = plt.subplots(3, 1, figsize=(8.0, 7.6), sharex=True, layout='constrained')
    ax_q, ax_v, ax_f = axes
    ax_q2 = ax_q.twinx()

    if reference is not None:  # drawn first and wider, so q1 on top shows the tracking
        ax_q.plot(np.asarray(reference[0]), np.asarray(reference[1]), color=_REF_COLOUR,
                  lw=3.2, alpha=0.45, label='$T_r$ planned (m)')
    ax_q.plot(t, x[:, 0], color=_Q1_COLOUR, lw=1.4, label=r'$q_1$ (m), $\dot q_1$ (m/s)')
    if _finite(q1d):
        ax_q.axhline(q1d, color=_Q1_COLOUR, lw=0.8, ls='--', alpha=0.7,
                     label=f'$q_{{1d}}$ = {q1d:.4g} m')
    ax_q2.plot(t, x[:, 1], color=_Q2_COLOUR, lw=1.6, label=r'$q_2$ (rad), $\dot q_2$ (rad/s)')
    if _finite(q2d):
        ax_q2.axhline(q2d, color=_Q2_COLOUR, lw=0.8, ls='--', alpha=0.7,
                      label=f'$q_{{2d}}$ = {q2d:.4g} rad')
    if _finite(q2_goal) and not (_finite(q2d) and abs(q2_goal - q2d) < 1e-9):
        ax_q2.axhline(q2_goal, color=_Q2_COLOUR, lw=0.8, ls=':',
                      label=f'$q_2$ goal = {q2_goal:.4g} rad')
    ax_q.set_ylabel('$q_1$ (m)', color=_Q1_COLOUR)
    ax_q2.set_ylabel('$q_2$ (rad)', color=_Q2_COLOUR)
    ax_q.tick_params(axis='y', colors=_Q1_COLOUR)
    ax_q2.tick_params(axis='y', colors=_Q2_COLOUR)
    ax_v.plot(t, x[:, 2], color=_Q1_COLOUR, lw=1.4)
    ax_v.plot(t, x[:, 3], color=_Q2_COLOUR, lw=1.4)
    ax_v.axhline(0.0, color='0.6', lw=0.6)
    ax_v.set_ylabel(r'$\dot q_1$ (m/s), $\dot q_2$ (rad/s)')

    ax_f.plot(t, tau1, color=_TAU_COLOUR, lw=1.2, label=r'$\tau_1$ (N)')
    ax_f.axhline(0.0, color='0.6', lw=0.6)
    ax_f.set_ylabel(r'$\tau_1$ (N)')
    ax_f.set_xlabel('time (s)')

    for ax in axes:
        ax.grid(True, lw=0.4, alpha=0.5)
    events = sorted(events)
    t_span = (float(t[0]), float(t[-1])) if len(t) else (0.0, 1.0)
    levels = label_levels([e[0] for e in events], *t_span)
    for k, (time_s, label) in enumerate(events):
        for ax in axes:
            ax.axvline(time_s, color=_EVENT_COLOUR, lw=0.9, ls='-.')
        if label == 'stage 2':  # shade the tracked part up to the next switch
            end = events[k + 1][0] if k + 1 < len(events) else (t[-1] if len(t) else time_s)
            for ax in axes:
                ax.axvspan(time_s, end, color=_REF_COLOUR, alpha=0.06, lw=0)
        level, at_right_edge = levels[k]   # close labels stacked, never over each other
        ax_q.annotate(f'{label} {time_s:.2f} s', xy=(time_s, 1.0),
                      xycoords=('data', 'axes fraction'),
                      xytext=(-2 if at_right_edge else 2, 2 + 10 * level),
                      textcoords='offset points', va='bottom',
                      ha='right' if at_right_edge else 'left', fontsize=8, color='0.2',
                      annotation_clip=False)
    if len(t):
        ax_f.set_xlim(float(t[0]), float(t[-1]))
    # One legend for the figure, under the time axis, so it never hides a curve.
    handles, labels = [], []
    for ax in (ax_q, ax_q2, ax_f):
        h, lab = ax.get_legend_handles_labels()
        handles += h
        labels += lab
    fig.legend(handles, labels, loc='outside lower center', ncol=min(len(labels), 4),
               fontsize=8, frameon=False)
    if title:
        fig.suptitle(title, fontsize=10.5)
    fig.savefig(path, dpi=dpi, bbox_inches='tight')
    plt.close(fig)
    return str(path)
