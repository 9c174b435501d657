"""
``pr-robot bag play FILE [--rate R] [--loop] [--start-offset S] [--topics T ...] [--clock [HZ]]``:
republish the recorded CDR bytes with the original timing (``--clock`` publishes ``/clock`` from
the bag's log times so sim-time nodes follow the bag).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from typing import Any

from pr_robot_bag import info as bag_info
from pr_robot_bag import reader as bag_reader
from pr_robot_bringup.verb.bag import check_file, fail

#: One line for ``pr-robot bag --help``.
HELP = 'republish a bag with its original timing'


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Add the verb's arguments."""
    p.add_argument('file')
    p.add_argument('-r', '--rate', type=float, default=1.0, help='playback speed factor')
    p.add_argument('-l', '--loop', action='store_true', help='play again from the start')
    p.add_argument('--start-offset', type=float, default=0.0, metavar='S',
                   help='skip the first S seconds of the bag')
    p.add_argument('--topics', nargs='+', default=None, help='play only these topics')
    p.add_argument('--clock', type=float, nargs='?', const=100.0, default=None, metavar='HZ',
                   help='publish /clock from the bag time (at every message and at least at '
                        'HZ, default 100); a recorded /clock is then not replayed')
    p.add_argument('--delay', type=float, default=0.0, metavar='S',
                   help='wait S seconds (wall) after creating the publishers')
    p.add_argument('--wait-for-subscribers', type=float, default=0.0, metavar='S',
                   help='wait up to S seconds until every publisher has a subscriber '
                        '(then 0.5 s more for discovery to settle)')
    p.add_argument('--max-loops', type=int, default=0, help='with --loop: stop after N plays')


#: Wait after ``--wait-for-subscribers`` saw every subscriber, for discovery to finish on the
#: subscribers' side too.
SETTLE_S = 0.5


#: Seconds a publisher waits at the end for its subscribers to acknowledge everything.
ACK_TIMEOUT_S = 5.0


#: A message due within this many seconds is published now instead of sleeping for it: a
#: sleep this short overshoots by more than it waits (and a loaded machine makes it worse).
EARLY_S = 0.0003


def play_schedule(log_times_ns: list[int], rate: float, start_offset_s: float = 0.0
                  ) -> tuple[list[int], list[float]]:
    """
    Return ``(indices, wall_offsets_s)`` of the messages to play and when, relative to start.

    Messages before ``first + start_offset_s`` are skipped; the rest are played at
    ``(t - t_start) / rate`` wall seconds after the start, ``t_start`` being the first message
    at or after the offset. Pure function (tested without ROS).
    """
    if rate <= 0.0 or not math.isfinite(rate):
        raise ValueError(f'rate must be > 0, got {rate}')
    if not log_times_ns:
        return [], []
    t_first = log_times_ns[0]
    cut = t_first + int(round(start_offset_s * 1e9))
    idx = [i for i, t in enumerate(log_times_ns) if t >= cut]
    if not idx:
        return [], []
    t_start = log_times_ns[idx[0]]
    return idx, [(log_times_ns[i] - t_start) * 1e-9 / rate for i in idx]


def _play_once(node, messages, idx, offsets, pubs, clock_pub, rate, clock_hz) -> int:
    """
    Publish ``messages[idx]`` at ``offsets`` (wall s from now); return how many.

    Late messages are published at once (catching up); messages due within ``EARLY_S`` are not
    waited for. With a clock, ``/clock`` is published before a message whenever the bag time
    has advanced by a clock period (1 / ``clock_hz`` s of bag time) since the last one, and at
    ``clock_hz`` (wall) while waiting between messages: a sim-time subscriber's clock is then at
    most one clock period behind any message it gets.
    """
    from pr_robot_runtime.ros_io import clock_msg
    import rclpy

    start = time.monotonic()
    clock_period = 1.0 / clock_hz if clock_hz else math.inf
    clock_step_ns = int(clock_period * 1e9) if clock_hz else 0
    last_clock_wall = -math.inf
    last_clock_ns = -1
    t_start_ns = messages[idx[0]].log_time_ns if idx else 0
    count = 0
    for i, off in zip(idx, offsets):
        if count % 256 == 0 and not rclpy.ok(context=node.context):
            break
        m = messages[i]
        target = start + off
        while True:
            now = time.monotonic()
            if clock_pub is not None and now - last_clock_wall >= clock_period:
                t_ns = min(t_start_ns + int((now - start) * rate * 1e9), m.log_time_ns)
                if t_ns > last_clock_ns:
                    clock_pub.publish(clock_msg(t_ns))
                    last_clock_ns = t_ns
                last_clock_wall = now
            wait = target - now
            if wait <= EARLY_S:
                break
            if clock_pub is not None:
                wait = min(wait, max(0.0, last_clock_wall + clock_period - now))
            time.sleep(min(max(wait - 0.0001, 0.0), 0.05))
        if clock_pub is not None and m.log_time_ns - last_clock_ns >= clock_step_ns:
            clock_pub.publish(clock_msg(m.log_time_ns))  # clock before the data, as the sim
            last_clock_ns = m.log_time_ns
            last_clock_wall = time.monotonic()
        pubs[m.topic].publish(m.data)  # raw CDR bytes, untouched
        count += 1
    return count


def main(args: argparse.Namespace) -> int:
    """``bag play``: publish the raw CDR of every message at its recorded time / rate."""
    err = check_file(args.file)
    if err:
        return fail(err)
    try:
        idx_check = play_schedule([0], args.rate)
    except ValueError as exc:
        return fail(str(exc))
    del idx_check
    from pr_robot_bag.ros_recorder import profile_to_qos
    from pr_robot_bag.typesupport import message_class
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rosgraph_msgs.msg import Clock

    info = bag_info.bag_info(args.file)
    rb_topics = {}
    for entry in ((info['metadata'].get('rosbag2') or {}).get('topics_with_message_count')
                  or []):
        tm = entry.get('topic_metadata') or {}
        rb_topics[tm.get('name')] = tm
    wanted = set(args.topics) if args.topics else None
    if wanted is not None:
        wanted = {t if t.startswith('/') else '/' + t for t in wanted}
    rclpy.init(args=[])
    node = rclpy.create_node('pr_bag_play')
    pubs: dict[str, Any] = {}
    code = 0
    try:
        for t in info['topics']:
            name = t['name']
            if wanted is not None and name not in wanted:
                continue
            if args.clock is not None and name == '/clock':
                continue  # rosbag2 drops a recorded /clock when it publishes its own
            try:
                cls = message_class(t['type'])
            except (ImportError, ValueError) as exc:
                print(f'not playing {name}: {exc}', file=sys.stderr)
                continue
            offered = (rb_topics.get(name) or {}).get('offered_qos_profiles') or []
            qos = profile_to_qos(offered[0] if offered else {}, depth=1000)
            pubs[name] = node.create_publisher(cls, name, qos)
        clock_pub = node.create_publisher(Clock, '/clock', 10) if args.clock is not None \
            else None
        if not pubs:
            return fail('nothing to play (no topic with an importable type)')
        if args.wait_for_subscribers > 0:
            deadline = time.monotonic() + args.wait_for_subscribers
            waited = list(pubs.values()) + ([clock_pub] if clock_pub is not None else [])
            while time.monotonic() < deadline and not all(
                    p.get_subscription_count() > 0 for p in waited):
                time.sleep(0.02)
            # the publisher sees the subscription before the subscriber has matched the
            # publisher; a sample sent in between is dropped (seen on a loaded machine)
            time.sleep(SETTLE_S)
        if args.delay > 0:
            time.sleep(args.delay)
        messages = [m for m in bag_reader.read_messages(args.file, sorted(pubs))]
        idx, offsets = play_schedule([m.log_time_ns for m in messages], args.rate,
                                     args.start_offset)
        plays = 0
        while True:
            n = _play_once(node, messages, idx, offsets, pubs, clock_pub, args.rate,
                           args.clock)
            plays += 1
            print(f'played {n} messages ({plays})', flush=True)
            if not args.loop or (args.max_loops and plays >= args.max_loops):
                break
        # reliable samples still in flight are lost if the process ends now (seen: the last
        # 1-4 messages): wait until every subscriber acknowledged them (rosbag2's
        # --wait-for-all-acked), at most ACK_TIMEOUT_S per publisher
        from rclpy.duration import Duration

        for pub in pubs.values():
            pub.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return code
