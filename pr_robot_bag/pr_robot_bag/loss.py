"""
Loss accounting of a recording (issue 14.1: a lost message is never silent); no ROS import.

How a loss is detected. rclpy 7.1.6 does expose the publisher's sequence number
(``publication_sequence_number`` in a subscription's message info), but only to two-argument
callbacks, which crash the EventsExecutor the recorder needs at 1 kHz (shared notes,
ros_toolchain.md §3); so the recorder counts by **lockstep pairing** instead: in lockstep the
controller answers each joint_states sample exactly once, so per namespace

- samples  = distinct ``header.stamp`` values on ``<ns>/joint_states`` (the simulator's re-sends
  of an unanswered state repeat a stamp and count once),
- commands = messages on ``<ns>/effort_controller/commands``;

``samples - 1 - commands`` > 0 commands are missing from the bag: the newest sample is not
counted, because a lockstep controller with nothing left to do leaves it unanswered so that an
idle graph holds time (issue 15, ``controller.idle_hold``); a lost last command is therefore
not detected. (The reverse, commands > samples,
means joint_states samples were lost; reported on joint_states.) Only valid in lockstep
(``launch`` enables it then); in realtime the controller's rate is independent of the samples.

Where it is written: ``custom_data`` of the bag's rosbag2 metadata (``metadata.yaml`` and the
MCAP ``rosbag2`` record) under ``recording.*`` keys (:func:`custom_data`), and an MCAP metadata
record named :data:`RECORD_NAME` with the same keys; read back by :func:`bag_loss`.
"""

from __future__ import annotations

from typing import Any

#: MCAP metadata record holding the loss keys.
RECORD_NAME = 'pr_robot_recording'
#: The method named in the bag.
METHOD = ('lockstep pairing: one effort command per distinct joint_states stamp '
          '(publisher sequence numbers need 2-argument callbacks, which the EventsExecutor '
          'does not run)')
_SAMPLES = 'joint_states'
_COMMANDS = 'effort_controller/commands'


def sample_stamp_ns(cdr: bytes) -> int | None:
    """``header.stamp`` (ns) of a serialized JointState (any message that starts with a
    Header), or None if the bytes are too short."""
    if len(cdr) < 12:
        return None
    order = 'little' if cdr[1] & 1 else 'big'   # CDR encapsulation: 0x0001 = little endian
    sec = int.from_bytes(cdr[4:8], order, signed=True)
    nsec = int.from_bytes(cdr[8:12], order)
    return sec * 1_000_000_000 + nsec


def _split(topic: str) -> tuple[str, str] | None:
    for kind in (_COMMANDS, _SAMPLES):
        if topic == '/' + kind or topic.endswith('/' + kind):
            return topic[:-len(kind) - 1], kind
    return None


class LockstepPairing:
    """Count samples (distinct stamps) and commands per namespace as messages are written."""

    def __init__(self) -> None:
        self._stamps: dict[str, set[int]] = {}
        self._commands: dict[str, int] = {}
        self._kinds: dict[str, tuple[str, str] | None] = {}

    def observe(self, topic: str, data: bytes) -> None:
        """Account one written message of ``topic``."""
        kind = self._kinds.get(topic, False)
        if kind is False:
            kind = self._kinds[topic] = _split(topic)
        if kind is None:
            return
        ns, what = kind
        if what == _COMMANDS:
            self._commands[ns] = self._commands.get(ns, 0) + 1
        else:
            stamp = sample_stamp_ns(data)
            if stamp is not None:
                self._stamps.setdefault(ns, set()).add(stamp)

    def lost(self) -> dict[str, int]:
        """``{topic: messages missing}`` for every namespace that has both topics."""
        out: dict[str, int] = {}
        for ns in sorted(set(self._stamps) & set(self._commands)):
            samples, commands = len(self._stamps[ns]), self._commands[ns]
            if samples - 1 > commands:   # the newest sample may be unanswered (below)
                out[f'{ns}/{_COMMANDS}'] = samples - 1 - commands
            elif commands > samples:
                out[f'{ns}/{_SAMPLES}'] = commands - samples
        return out

    def checked(self) -> list[str]:
        """Namespaces (``''`` = root) where both topics were seen, i.e. the check applied."""
        return sorted(set(self._stamps) & set(self._commands))


def custom_data(lost: dict[str, int], method: str, checked: list[str],
                dropped_before_clock: int = 0) -> dict[str, str]:
    """The ``recording.*`` keys: ``lost_total``, ``lost.<topic>``, ``loss_method``,
    ``loss_checked`` (the namespaces checked, ``/`` for the root) and, if any,
    ``dropped_before_clock`` (messages not written because no /clock had arrived yet)."""
    out = {'recording.loss_method': method,
           'recording.loss_checked': ','.join(ns or '/' for ns in checked) or 'none',
           'recording.lost_total': str(sum(lost.values()))}
    for topic, n in sorted(lost.items()):
        out[f'recording.lost.{topic}'] = str(n)
    if dropped_before_clock:
        out['recording.dropped_before_clock'] = str(int(dropped_before_clock))
    return out


def from_custom_data(custom: dict[str, Any] | None) -> dict[str, Any] | None:
    """``{'lost': {topic: n}, 'total', 'method', 'checked', 'salvage'}`` from ``custom_data``
    (``salvage``: what ``bag recover`` dropped, ``{corrupt_chunks_skipped, truncated_bytes}``),
    or None when the bag carries neither; ``total`` None: recorded without accounting."""
    if not isinstance(custom, dict):
        return None
    salvage = {k[len('recover.'):]: str(v) for k, v in custom.items()
               if str(k) in ('recover.corrupt_chunks_skipped', 'recover.truncated_bytes')}
    if 'recording.lost_total' not in custom:
        return {'lost': {}, 'total': None, 'method': '', 'checked': '',
                'salvage': salvage} if salvage else None
    lost = {}
    for key, value in custom.items():
        if str(key).startswith('recording.lost.'):
            try:
                lost[str(key)[len('recording.lost.'):]] = int(str(value))
            except ValueError:
                continue
    try:
        total = int(str(custom.get('recording.lost_total')))
    except ValueError:
        total = sum(lost.values())
    return {'lost': lost, 'total': total, 'method': str(custom.get('recording.loss_method', '')),
            'checked': str(custom.get('recording.loss_checked', '')), 'salvage': salvage}


def bag_loss(info: dict[str, Any]) -> dict[str, Any] | None:
    """:func:`from_custom_data` of a :func:`pr_robot_bag.info.bag_info` result (the rosbag2
    custom_data, else the :data:`RECORD_NAME` record)."""
    meta = info.get('metadata') or {}
    rb = meta.get('rosbag2') or {}
    got = from_custom_data(rb.get('custom_data') if isinstance(rb, dict) else None)
    return got if got is not None else from_custom_data(meta.get(RECORD_NAME))


def summary_line(loss: dict[str, Any] | None) -> str:
    """One line for ``bag info`` / the launcher: what was lost, or that nothing was."""
    if loss is None:
        return 'not accounted (recorded without loss accounting)'
    if loss['total'] is None:
        text = 'not accounted (recorded without loss accounting)'
    elif not loss['total']:
        text = f'none detected (checked: {loss["checked"]}; lockstep pairing)'
    else:
        parts = ', '.join(f'{n} on {t}' for t, n in sorted(loss['lost'].items()))
        text = f'{loss["total"]} messages lost: {parts} (lockstep pairing)'
    salvage = loss.get('salvage') or {}
    if salvage:
        names = {'corrupt_chunks_skipped': 'corrupt chunks', 'truncated_bytes': 'trailing bytes'}
        text += '; bag recover dropped ' + ', '.join(
            f'{v} {names.get(k, k)}' for k, v in sorted(salvage.items()))
    return text
