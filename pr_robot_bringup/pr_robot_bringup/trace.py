"""
A run's trace from its messages: joint_states → time, state and force arrays, controller/status →
stage changes. One reading for ``pr-robot launch`` (messages the graph carried) and
``pr-robot bag plot`` (messages of a recording); works on rclpy messages and on messages decoded
from a bag's schema alike (only their fields are read).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Optional, Sequence

import numpy as np
import numpy.typing as npt

#: JointState effort index of the actuated joint when the message does not name its joints.
_UNNAMED_ORDER = (0, 1)


def joint_order(names: Sequence[str]) -> tuple[int, int]:
    """Indices of (prismatic, revolute) in a JointState's names; (0, 1) if not named so."""
    from pr_robot_runtime.ros_io import JOINT_NAMES  # here: the verbs import no ROS until run

    names = list(names)
    try:
        return names.index(JOINT_NAMES[0]), names.index(JOINT_NAMES[1])
    except ValueError:
        return _UNNAMED_ORDER


@dataclass(frozen=True)
class JointTrace:
    """
    The joint_states samples of a run, each sample once, in time order.

    ``t_ns`` (N,) int64: the time base of each sample (``time_base``: 'header.stamp', the sim
    clock of the sample, or 'log_time' when the samples carry no stamps); ``x`` (N, 4) =
    [q1, q2, q̇1, q̇2] (m, rad, m/s, rad/s); ``effort`` (N,) the prismatic effort each sample
    reports (N; the force of the step that led to it), NaN where absent; ``log_ns`` (N,) the
    samples' log times (or None when none were given).
    """

    t_ns: npt.NDArray[np.int64]
    x: npt.NDArray[np.float64]
    effort: npt.NDArray[np.float64]
    log_ns: Optional[npt.NDArray[np.int64]]
    time_base: str

    def applied_force(self) -> npt.NDArray[np.float64]:
        """Force (N) held from each sample to the next: the next sample's reported effort."""
        return np.append(self.effort[1:], self.effort[-1])


def joint_trace(msgs: Sequence[Any], log_times_ns: Optional[Sequence[int]] = None) -> JointTrace:
    """
    Return the :class:`JointTrace` of JointState messages in arrival order.

    Joints are taken by name (else by order); a message with fewer than two positions is
    skipped; a sample re-sent with the same time is kept once (its first copy). Header stamps
    are the time base when every sample has one (the first may be 0: sim time starts there),
    else the log times (``log_times_ns``, one per message). ValueError if no sample is left.
    """
    from pr_robot_runtime.ros_io import stamp_ns

    rows, stamps, logs = [], [], []
    order = None
    for k, msg in enumerate(msgs):
        pos, vel, eff = list(msg.position), list(msg.velocity), list(msg.effort)
        if len(pos) < 2:
            continue
        if order is None:
            order = joint_order(msg.name)
        i, j = order
        v = (vel[i], vel[j]) if len(vel) >= 2 else (math.nan, math.nan)
        rows.append((pos[i], pos[j], v[0], v[1], float(eff[i]) if len(eff) > i else math.nan))
        stamps.append(stamp_ns(msg.header.stamp))
        logs.append(int(log_times_ns[k]) if log_times_ns is not None else 0)
    if not rows:
        raise ValueError('no joint_states samples')
    st = np.asarray(stamps, dtype=np.int64)
    use_stamps = log_times_ns is None or bool(np.all(st[1:] > 0))
    base = st if use_stamps else np.asarray(logs, dtype=np.int64)
    _, first = np.unique(base, return_index=True)   # sorted by time, first copy of each
    arr = np.asarray(rows, dtype=float)[first]
    return JointTrace(t_ns=base[first], x=arr[:, :4], effort=arr[:, 4],
                      log_ns=np.asarray(logs, dtype=np.int64)[first]
                      if log_times_ns is not None else None,
                      time_base='header.stamp' if use_stamps else 'log_time')


def joint_trace_from_cdr(buffers: Sequence[bytes]) -> JointTrace:
    """
    :func:`joint_trace` of serialized JointState messages (the launcher's raw trace).

    Each sample is read straight from its CDR bytes
    (:func:`pr_robot_runtime.ros_io.joint_state_from_cdr`, ~10x cheaper than deserializing a
    message: a 35 s lockstep move is 35,000 samples); one that reader does not take is
    deserialized. The same result as :func:`joint_trace` of the deserialized messages.
    """
    from pr_robot_runtime.ros_io import joint_state_from_cdr

    stamps = np.empty(len(buffers), dtype=np.int64)
    rows = np.empty((len(buffers), 5))
    n = 0
    for buf in buffers:
        fast = joint_state_from_cdr(buf)
        if fast is None:
            fast = _deserialized_sample(buf)
            if fast is None:
                continue
        stamps[n], rows[n, :4], rows[n, 4] = fast
        n += 1
    if n == 0:
        raise ValueError('no joint_states samples')
    _, first = np.unique(stamps[:n], return_index=True)   # sorted by time, first copy of each
    arr = rows[:n][first]
    return JointTrace(t_ns=stamps[:n][first], x=arr[:, :4], effort=arr[:, 4], log_ns=None,
                      time_base='header.stamp')


def _deserialized_sample(buf: bytes) -> Optional[tuple[int, Any, float]]:
    """(stamp ns, x, prismatic effort) of a JointState the CDR reader did not take, or None."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    msg = deserialize_message(buf, JointState)
    try:
        one = joint_trace([msg])
    except ValueError:
        return None
    return int(one.t_ns[0]), one.x[0], float(one.effort[0])


def stage_changes(msgs: Sequence[Any], times_ns: Sequence[int]) -> list[tuple[int, int, Any]]:
    """
    Return ``[(t_ns, stage, msg)]`` of the controller/status messages where the stage changed.

    ``times_ns`` is each message's time on the trace's base (its stamp: the sample at which the
    stage began). Sorted by time (ties in arrival order); a status repeating the stage before
    it is dropped.
    """
    out: list[tuple[int, int, Any]] = []
    for t, _, msg in sorted(((int(t), i, m) for i, (t, m) in enumerate(zip(times_ns, msgs))),
                            key=lambda r: (r[0], r[1])):
        if not out or out[-1][1] != int(msg.stage):
            out.append((t, int(msg.stage), msg))
    return out
