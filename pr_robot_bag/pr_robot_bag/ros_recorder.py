"""
Recorder component: attach to any rclpy node and record topics to a rosbag2 bag (a bag
directory, or one MCAP file).

Shaped like tf2's ``TransformListener``: ``Recorder(node, path, ...)`` creates its subscriptions
and timer on the given node and does nothing else to it; ``close()`` finishes the file (call it
in ``finally``). Subscriptions are raw (``raw=True``): the CDR bytes DDS delivers are written
untouched (no decode/re-encode). Callbacks take one argument, because rclpy's EventsExecutor
crashes on two-argument (message-info) callbacks (shared/notes/ros_toolchain.md §3); so the
``publish_time`` of a record is its ``log_time``.

``log_time`` is ``node.get_clock().now()``: sim time when the node has ``use_sim_time`` set.
As ``ros2 bag record --use-sim-time`` does, nothing is written before the first ``/clock``
(messages arriving while no ``/clock`` has been received are counted in
``dropped_before_clock``). Once a ``/clock`` has arrived, messages at sim time 0 are written
(log time 0): a move starts at t = 0, and a plan asked for at its first sample (a direct move,
or a stage 1 that ends at once) is published while the clock still reads 0.

Topics are found by polling the graph every ``poll_period_s`` (default 0.5 s): a topic that
appears later in the run is attached when it is first seen, with the QoS adapted to its
publishers as rosbag2 does (reliable only if every publisher is, transient-local only if every
publisher is) and its publishers' offered profiles written to the channel metadata.

With ``lockstep_pairing`` (the graph runs in lockstep) the recorder counts what the bag is
missing (:mod:`pr_robot_bag.loss`: one command per distinct joint_states stamp) and writes it
into the bag at :meth:`Recorder.close` (custom_data ``recording.*`` and an MCAP metadata record).
"""

from __future__ import annotations

import os
import re
from typing import Any, Iterable

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from pr_robot_bag import loss as bag_loss
from pr_robot_bag import metadata as bag_metadata
from pr_robot_bag import writer as bag_writer
from pr_robot_bag.typesupport import message_class

#: Default history depth of the recorder's subscriptions: a 1 kHz topic survives a 10 s lag of
#: the recorder's executor (measured: a CPU-starved recorder fell 1.8 s behind a lockstep move
#: and lost ~1000 messages with depth 1000); ~1 MB per topic when full.
DEFAULT_QOS_DEPTH = 10000




def _policy_name(value: Any) -> str:
    name = getattr(value, 'name', str(value))
    return str(name).lower()


def qos_to_profile(qos: QoSProfile) -> dict[str, Any]:
    """Convert an rclpy ``QoSProfile`` (e.g. from endpoint info) to :func:`bag_metadata.qos_profile`."""
    return bag_metadata.qos_profile(
        history=_policy_name(qos.history), depth=int(qos.depth),
        reliability=_policy_name(qos.reliability), durability=_policy_name(qos.durability),
        deadline_ns=qos.deadline.nanoseconds, lifespan_ns=qos.lifespan.nanoseconds,
        liveliness=_policy_name(qos.liveliness),
        liveliness_lease_duration_ns=qos.liveliness_lease_duration.nanoseconds,
        avoid_ros_namespace_conventions=bool(qos.avoid_ros_namespace_conventions))


def profile_to_qos(profile: dict[str, Any] | str | None, depth: int = 10) -> QoSProfile:
    """
    Return a publisher QoS for a recorded offered profile (``bag play``): keep_last(depth).

    ``profile`` is one profile of any metadata version (a dict with string or integer
    policies), or a profiles YAML string (its first profile is used).
    """
    if not isinstance(profile, dict):
        parsed = bag_metadata.parse_qos_profiles(profile or '')
        profile = parsed[0] if parsed else {}
    elif any(isinstance(profile.get(k), int) and not isinstance(profile.get(k), bool)
             for k in ('reliability', 'durability')):
        profile = bag_metadata.parse_qos_profiles([profile])[0]
    rel = (ReliabilityPolicy.BEST_EFFORT if profile.get('reliability') == 'best_effort'
           else ReliabilityPolicy.RELIABLE)
    dur = (DurabilityPolicy.TRANSIENT_LOCAL if profile.get('durability') == 'transient_local'
           else DurabilityPolicy.VOLATILE)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=rel,
                      durability=dur)


def adapted_qos(offers: list[QoSProfile], depth: int) -> QoSProfile:
    """rosbag2's ``adapt_request_to_offers``: the request that matches every publisher."""
    reliable = bool(offers) and all(o.reliability == ReliabilityPolicy.RELIABLE for o in offers)
    latched = bool(offers) and all(o.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                   for o in offers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class Recorder:
    """
    Record topics of the graph ``node`` lives in to ``path`` (see the module docstring).

    Parameters
    ----------
    node
        Any rclpy node; its clock gives ``log_time``.
    path
        Output bag: a rosbag2 bag directory, or one file if it ends in ``.mcap``; it must not
        exist (``FileExistsError``).
    topics
        Topic names to record (relative names are resolved in the node's namespace); hidden
        topics are allowed when named.
    regex
        Record every visible topic whose name ``re.search``-matches this pattern.
    all_topics
        Record every visible (non-hidden) topic.
    exclude
        Pattern of topics never recorded (``re.search``), applied after the selection.
    custom_data
        String map for the ``rosbag2`` record's ``custom_data`` (the run's parameters).
    poll_period_s
        Graph poll and chunk-flush timer period, wall time (s).
    qos_depth
        History depth of the subscriptions.
    topic_types
        ``{name: type}``: named topics whose name is, or ends with ``/`` + , a key are
        subscribed to at once, before any publisher exists (``joint_states`` matches
        ``/r1/joint_states``); the graph poll still adapts the QoS to the publishers.
    lockstep_pairing
        Count the messages the bag misses by lockstep pairing (:mod:`pr_robot_bag.loss`) and
        write the figures into it at close; only meaningful when the graph runs in lockstep.
    writer_kwargs
        Passed to :class:`bag_writer.BagWriter` (``chunk_size``, ``flush_period_s``, ...).

    With none of ``topics``, ``regex``, ``all_topics`` given nothing is recorded.

    """

    def __init__(self, node: Node, path: str | os.PathLike,
                 topics: Iterable[str] | None = None, regex: str | None = None,
                 all_topics: bool = False, exclude: str | None = None,
                 custom_data: dict[str, Any] | None = None, poll_period_s: float = 0.5,
                 qos_depth: int = DEFAULT_QOS_DEPTH,
                 topic_types: dict[str, str] | None = None, lockstep_pairing: bool = False,
                 **writer_kwargs: Any) -> None:
        self._node = node
        self._pairing = bag_loss.LockstepPairing() if lockstep_pairing else None
        self._topics = {node.resolve_topic_name(t) for t in (topics or [])}
        self._regex = re.compile(regex) if regex else None
        self._all = bool(all_topics)
        self._exclude = re.compile(exclude) if exclude else None
        self._depth = int(qos_depth)
        self.writer = bag_writer.BagWriter(path, custom_data=custom_data, **writer_kwargs)
        #: what a reader opens: the bag directory, or the ``.mcap`` file
        self.path = self.writer.bag_path
        self._subs: dict[str, Any] = {}
        self._sub_types: dict[str, str] = {}
        self._sub_qos: dict[str, tuple[Any, Any]] = {}
        self._skipped: dict[str, str] = {}
        self._sim_time = bool(node.get_parameter('use_sim_time').value) \
            if node.has_parameter('use_sim_time') else False
        self.dropped_before_clock = 0
        self._clock_seen = False
        if self._sim_time:   # the clock reads 0 both before the first /clock and at t = 0
            from rosgraph_msgs.msg import Clock as ClockMsg
            self._clock_sub = node.create_subscription(
                ClockMsg, '/clock', self._on_clock, QoSProfile(depth=1), raw=True)
        self.received = 0  # callbacks run (written + dropped before the first /clock)
        self._closed = False
        # Topics named with a known type are subscribed now (reliable, volatile), so DDS matches
        # them the moment a publisher appears instead of at the next graph poll: a lockstep
        # move starts stepping at once and the first second would otherwise be missed.
        for topic in sorted(self._topics):
            type_name = known_type(topic, topic_types or {})
            if type_name and self.wanted(topic):
                self._subscribe(topic, type_name, [])
        # wall (steady) clock: a sim-time timer would not fire before the first /clock
        self._timer = node.create_timer(poll_period_s, self._on_timer,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.poll()

    # -- graph -----------------------------------------------------------------------------
    def wanted(self, topic: str) -> bool:
        """True if ``topic`` (absolute name) is selected for recording."""
        if self._exclude is not None and self._exclude.search(topic):
            return False
        if topic in self._topics:
            return True
        hidden = any(part.startswith('_') for part in topic.split('/'))
        if hidden:
            return False
        if self._all:
            return True
        return bool(self._regex is not None and self._regex.search(topic))

    def _subscribe(self, topic: str, type_name: str, offers: list[QoSProfile]) -> bool:
        try:
            cls = message_class(type_name)
        except (ImportError, ValueError) as exc:
            self._skipped[topic] = str(exc)
            self._node.get_logger().warning(f'not recording {topic}: {exc}')
            return False
        qos = adapted_qos(offers, self._depth) if offers else QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=self._depth,
            reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
        old = self._subs.pop(topic, None)
        if old is not None:
            self._node.destroy_subscription(old)
        self._subs[topic] = self._node.create_subscription(
            cls, topic, self._make_callback(topic), qos, raw=True)
        self._sub_types[topic] = type_name
        self._sub_qos[topic] = (qos.reliability, qos.durability)
        return True

    def _register(self, topic: str, infos: list[Any] | None = None) -> None:
        """Create the topic's channel with its publishers' offered QoS (once)."""
        if topic in self.writer.topics:
            return
        if infos is None:
            infos = self._node.get_publishers_info_by_topic(topic)
        self.writer.add_topic(topic, self._sub_types[topic],
                              [qos_to_profile(i.qos_profile) for i in infos],
                              type_hash=_hash_from_endpoints(infos) or None)

    def poll(self) -> list[str]:
        """Attach to every wanted topic that has publishers now; return the new ones."""
        if self._closed:
            return []
        new = []
        for topic, types in self._node.get_topic_names_and_types():
            if topic in self._skipped or not types or not self.wanted(topic):
                continue
            known = topic in self._subs
            rec = self.writer.topics.get(topic)
            if known and rec is not None and rec.count > 0:
                continue   # recording: its subscription stays as it is
            infos = self._node.get_publishers_info_by_topic(topic)
            if not infos:
                continue  # only subscribers so far: wait for a publisher to learn the QoS
            type_name = types[0]
            offers = [i.qos_profile for i in infos]
            if known:
                if self._sub_types[topic] != type_name:
                    self._skipped[topic] = (f'published as {type_name}, '
                                            f'expected {self._sub_types[topic]}')
                    self._node.get_logger().warning(f'not recording {topic}: '
                                                    f'{self._skipped[topic]}')
                    self._node.destroy_subscription(self._subs.pop(topic))
                    continue
                # adapted again until its first message: a publisher that came or went since
                # (e.g. a best-effort one; a stale volatile one gone, so a transient-local
                # planner's plans are subscribed as such)
                want = adapted_qos(offers, self._depth)
                if (want.reliability, want.durability) != self._sub_qos[topic]:
                    self._subscribe(topic, type_name, offers)
                self._register(topic, infos)
                continue
            if self._subscribe(topic, type_name, offers):
                self._register(topic, infos)
                new.append(topic)
        return new

    def _make_callback(self, topic: str):
        writer = self.writer
        # the clock's handle directly: 3 us per reading instead of 20 us for Clock.now() (which
        # builds a Time object); the node, hence the clock, outlives the subscription
        clock_handle = self._node.get_clock().handle
        sim = self._sim_time
        pairing = self._pairing

        def on_message(data: bytes) -> None:  # one argument: EventsExecutor-safe
            if self._closed:
                return
            self.received += 1
            t = clock_handle.get_now().nanoseconds
            if sim and t == 0 and not self._clock_seen:
                self.dropped_before_clock += 1
                return
            if topic not in writer.topics:
                self._register(topic)  # pre-subscribed topic: first message before a poll
            writer.write(topic, data, t, t)
            if pairing is not None:
                pairing.observe(topic, data)

        return on_message

    def _on_clock(self, _data: bytes) -> None:
        self._clock_seen = True

    def _on_timer(self) -> None:
        if self._closed:
            return
        self.poll()
        self.writer.maybe_flush()

    # -- state -----------------------------------------------------------------------------
    @property
    def recorded_topics(self) -> list[str]:
        """Topics with a channel in the file (a publisher was seen or a message arrived)."""
        return sorted(self.writer.topics)

    @property
    def subscribed_topics(self) -> list[str]:
        """Topics with a recording subscription (including pre-subscribed ones)."""
        return sorted(self._subs)

    def matched_topics(self) -> list[str]:
        """Subscribed topics with at least one DDS-matched publisher: from then on a reliable
        publisher's messages reach the recorder (before, they are lost to it, unnoticed)."""
        return sorted(t for t, sub in self._subs.items() if sub.get_publisher_count() > 0)

    @property
    def skipped_topics(self) -> dict[str, str]:
        """Topics that could not be recorded, with the reason (e.g. no typesupport)."""
        return dict(self._skipped)

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return self.writer.message_count

    @property
    def lost(self) -> dict[str, int] | None:
        """``{topic: messages missing}`` by lockstep pairing so far (None: not counted)."""
        return self._pairing.lost() if self._pairing is not None else None

    def _write_loss(self) -> None:
        if self._pairing is None or self.writer.finished:
            return
        keys = bag_loss.custom_data(self._pairing.lost(), bag_loss.METHOD,
                                    self._pairing.checked(), self.dropped_before_clock)
        self.writer.custom_data.update(keys)
        self.writer.add_metadata(bag_loss.RECORD_NAME, keys)

    def close(self) -> None:
        """Stop recording, destroy the subscriptions and finish the file. Idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            try:
                self._node.destroy_timer(self._timer)
                for sub in self._subs.values():
                    self._node.destroy_subscription(sub)
                if self._sim_time:
                    self._node.destroy_subscription(self._clock_sub)
            except Exception:  # node or context already gone: the file still gets finished
                pass
        finally:
            try:
                self._write_loss()
            finally:
                self.writer.finish()

    def __enter__(self) -> 'Recorder':
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def known_type(topic: str, topic_types: dict[str, str]) -> str | None:
    """Type of ``topic`` (absolute) from ``topic_types`` by exact name or ``/``-suffix."""
    best = None
    for key, type_name in topic_types.items():
        k = key.strip('/')
        if topic.strip('/') == k or topic.endswith('/' + k):
            if best is None or len(k) > len(best[0]):
                best = (k, type_name)
    return best[1] if best else None


def _hash_from_endpoints(infos: list[Any]) -> str:
    """Return the RIHS01 hash DDS reports for the topic's publishers, or ''."""
    for info in infos:
        th = getattr(info, 'topic_type_hash', None)
        if th is None:
            continue
        text = str(th)
        m = re.search(r'RIHS01_[0-9a-f]{64}', text)
        if m:
            return m.group(0)
        value = getattr(th, 'value', None)
        version = getattr(th, 'version', None)
        if value is not None and version == 1:
            return 'RIHS01_' + bytes(value).hex()
    return ''
