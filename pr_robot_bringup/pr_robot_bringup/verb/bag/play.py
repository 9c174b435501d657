"""
``pr-robot bag play BAG [options] [--ros-args ...]``: republish the recorded CDR bytes with the
original timing, as ``ros2 bag play`` does.

Options as ``ros2 bag play``: ``--rate``, ``--loop``, ``--start-offset``, ``--playback-duration``,
``--topics``, ``--exclude-topics``, ``--remap from:=to`` (or ``--ros-args -r from:=to``, passed
to the player node as is), ``--clock [HZ]`` (``/clock`` from the bag's log times, so sim-time
nodes follow the bag), ``--start-paused``, ``--delay``, ``--wait-for-subscribers``.

Pause / resume: the player node ``pr_bag_play`` serves ``~/pause`` (``std_srvs/srv/SetBool``:
true pauses, false resumes; as ``pr_sim``'s pause service); on a terminal, Enter toggles
pause. While paused nothing is published and ``/clock`` stands still. Topics whose type has no
Python typesupport (``import pkg.msg`` fails) cannot be published by rclpy and are skipped with
one line each; service-event channels are not replayed (services are not called), one line each.
"""

from __future__ import annotations

import argparse
import math
import select
import sys
import threading
import time
from typing import Any

from pr_robot_bag import info as bag_info
from pr_robot_bag import reader as bag_reader
from pr_robot_bag.metadata import parse_qos_profiles
from pr_robot_bringup.verb.bag import Progress, add_bag_argument, fail, load_bag, number, usage

#: One line for ``pr-robot bag --help``.
HELP = 'republish a bag with its original timing (like ros2 bag play)'


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Add the verb's arguments."""
    add_bag_argument(p)
    p.add_argument('-r', '--rate', type=number(float), default=1.0,
                   help='playback speed factor (> 0)')
    p.add_argument('-l', '--loop', action='store_true', help='play again from the start')
    p.add_argument('--start-offset', type=number(float), default=0.0, metavar='S',
                   help='skip the first S seconds of the bag (>= 0)')
    p.add_argument('--playback-duration', type=number(float, allow_inf=True), default=-1.0,
                   metavar='S', help='play only S seconds of bag time from the start (offset); '
                                     '< 0 or inf: to the end (default)')
    p.add_argument('--topics', nargs='+', default=None, help='play only these topics')
    p.add_argument('--exclude-topics', nargs='+', default=None, metavar='TOPIC',
                   help='do not play these topics')
    p.add_argument('-m', '--remap', nargs='+', default=[], metavar='FROM:=TO',
                   help='publish topic FROM as TO (as --ros-args -r FROM:=TO)')
    p.add_argument('--clock', type=number(float), nargs='?', const=100.0, default=None,
                   metavar='HZ',
                   help='publish /clock from the bag time (at every message and at least at '
                        'HZ, default 100); a recorded /clock is then not replayed')
    p.add_argument('--start-paused', action='store_true',
                   help='start paused; resume with the ~/pause service (SetBool false) or '
                        'Enter on a terminal')
    p.add_argument('--delay', type=number(float), default=0.0, metavar='S',
                   help='wait S seconds (wall) after creating the publishers (>= 0)')
    p.add_argument('--wait-for-subscribers', type=number(float), default=0.0, metavar='S',
                   help='wait up to S seconds until every publisher has a subscriber '
                        '(then 0.5 s more for discovery to settle)')
    p.add_argument('--max-loops', type=number(int), default=0,
                   help='with --loop: stop after N plays')
    p.add_argument('--ros-args', nargs=argparse.REMAINDER, default=[], dest='ros_args',
                   metavar='...', help='ROS arguments for the player node (-r from:=to, ...)')


#: Wait after ``--wait-for-subscribers`` saw every subscriber, for discovery to finish on the
#: subscribers' side too.
SETTLE_S = 0.5


#: Seconds a publisher waits at the end for its subscribers to acknowledge everything.
ACK_TIMEOUT_S = 5.0


#: A message due within this many seconds is published now instead of sleeping for it: a
#: sleep this short overshoots by more than it waits (and a loaded machine makes it worse).
EARLY_S = 0.0003


def play_schedule(log_times_ns: list[int], rate: float, start_offset_s: float = 0.0,
                  duration_s: float = -1.0) -> tuple[list[int], list[float]]:
    """
    Return ``(indices, wall_offsets_s)`` of the messages to play and when, relative to start.

    Messages before ``first + start_offset_s`` are skipped, and with ``duration_s`` >= 0 those
    after ``first + start_offset_s + duration_s``; the rest are played at
    ``(t - t_start) / rate`` wall seconds after the start, ``t_start`` being the first message
    at or after the offset. Pure function (tested without ROS).
    """
    if rate <= 0.0 or not math.isfinite(rate):
        raise ValueError(f'rate must be > 0, got {rate}')
    if start_offset_s < 0.0 or not math.isfinite(start_offset_s):
        raise ValueError(f'start offset must be >= 0, got {start_offset_s}')
    if not log_times_ns:
        return [], []
    t_first = log_times_ns[0]
    cut = t_first + int(round(start_offset_s * 1e9))
    end = math.inf
    if duration_s >= 0.0 and math.isfinite(duration_s):
        end = cut + int(round(duration_s * 1e9))
    idx = [i for i, t in enumerate(log_times_ns) if cut <= t <= end]
    if not idx:
        return [], []
    t_start = log_times_ns[idx[0]]
    return idx, [(log_times_ns[i] - t_start) * 1e-9 / rate for i in idx]


def parse_remaps(items: list[str]) -> list[str]:
    """``['a:=b']`` -> ``['-r', 'a:=b']`` (rcl's remap arguments); raises ValueError."""
    out = []
    for item in items:
        src, sep, dst = item.partition(':=')
        if not sep or not src or not dst:
            raise ValueError(f'--remap takes FROM:=TO, got {item!r}')
        out += ['-r', item]
    return out


class Pause:
    """Paused flag shared by the playing loop, the ~/pause service and the keyboard."""

    def __init__(self, paused: bool) -> None:
        self.paused = paused
        self.changed = threading.Event()

    def set(self, paused: bool) -> None:
        if paused != self.paused:
            self.paused = paused
            print('paused' if paused else 'resumed', file=sys.stderr, flush=True)
        self.changed.set()

    def wait(self, node: Any) -> float:
        """Block while paused (until resumed or shutdown); return the seconds waited."""
        import rclpy

        if not self.paused:
            return 0.0
        t0 = time.monotonic()
        while self.paused and rclpy.ok(context=node.context):
            if sys.stdin is not None and sys.stdin.isatty():
                ready, _, _ = select.select([sys.stdin], [], [], 0.05)
                if ready:
                    sys.stdin.readline()
                    self.set(False)
            else:
                self.changed.wait(0.05)
                self.changed.clear()
        return time.monotonic() - t0


def _poll_key(pause: Pause) -> None:
    """Enter on a terminal toggles pause (checked between messages, without blocking)."""
    if sys.stdin is not None and sys.stdin.isatty():
        ready, _, _ = select.select([sys.stdin], [], [], 0.0)
        if ready:
            sys.stdin.readline()
            pause.set(not pause.paused)


def _play_once(node, messages, idx, offsets, pubs, clock_pub, rate, clock_hz,
               pause: Pause | None = None, progress: Progress | None = None) -> int:
    """
    Publish ``messages[idx]`` at ``offsets`` (wall s from now); return how many.

    Late messages are published at once (catching up); messages due within ``EARLY_S`` are not
    waited for. With a clock, ``/clock`` is published before a message whenever the bag time
    has advanced by a clock period (1 / ``clock_hz`` s of bag time) since the last one, and at
    ``clock_hz`` (wall) while waiting between messages: a sim-time subscriber's clock is then at
    most one clock period behind any message it gets. While paused the schedule is shifted by
    the pause.
    """
    from pr_robot_runtime.ros_io import clock_msg
    import rclpy

    start = time.monotonic()
    clock_period = 1.0 / clock_hz if clock_hz else math.inf
    clock_step_ns = int(clock_period * 1e9) if clock_hz else 0
    last_clock_wall = -math.inf
    last_clock_ns = -1
    t_start_ns = messages[idx[0]].log_time_ns if idx else 0
    span_ns = messages[idx[-1]].log_time_ns - t_start_ns if idx else 0
    count = 0
    for i, off in zip(idx, offsets):
        if count % 256 == 0:
            if not rclpy.ok(context=node.context):
                break
            if progress is not None:
                progress(messages[i].log_time_ns - t_start_ns, span_ns, 's of bag time', 1e-9)
        m = messages[i]
        if pause is not None:
            if count % 64 == 0:
                _poll_key(pause)
            start += pause.wait(node)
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
            if pause is not None and pause.paused:
                start += pause.wait(node)
                target = start + off
                continue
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


def _key(name: str) -> str:
    """Names compared as absolute: ``joint_states`` and ``/joint_states`` are one topic."""
    return '/' + name.lstrip('/')


def _normalize(names: list[str] | None) -> set[str] | None:
    return None if names is None else {_key(t) for t in names}


def select_topics(info: dict[str, Any], topics: list[str] | None,
                  exclude: list[str] | None, clock: bool) -> tuple[list[dict], list[str]]:
    """
    Return ``(topic entries to play, one-line notes)`` for ``--topics`` / ``--exclude-topics``.

    Raises ValueError naming what is wrong: a ``--topics`` name the bag does not have.
    """
    by_name = {_key(t['name']): t for t in info['topics']}
    wanted = _normalize(topics)
    excluded = _normalize(exclude) or set()
    notes = []
    if wanted is not None:
        missing = sorted(wanted - set(by_name))
        if missing:
            have = ', '.join(sorted(by_name)) or 'none'
            raise ValueError(f'no topic {", ".join(missing)} in the bag (it has: {have})')
    for name in sorted(excluded - set(by_name)):
        notes.append(f'--exclude-topics {name}: no such topic in the bag')
    out = []
    for t in info['topics']:
        name = t['name']
        if (wanted is not None and _key(name) not in wanted) or _key(name) in excluded:
            continue
        if clock and name == '/clock':
            notes.append('not playing /clock: --clock publishes its own')
            continue  # rosbag2 drops a recorded /clock when it publishes its own
        if t.get('service_event'):
            notes.append(f'not playing {name}: a service event channel (services are not '
                         'called on replay)')
            continue
        out.append(t)
    return out, notes


def _qos_for(name: str, t: dict[str, Any], info: dict[str, Any]):
    from pr_robot_bag.ros_recorder import profile_to_qos

    offered = t.get('offered_qos_profiles') or []
    for entry in ((info['metadata'].get('rosbag2') or {}).get('topics_with_message_count')
                  or []):
        tm = entry.get('topic_metadata') if isinstance(entry, dict) else None
        if isinstance(tm, dict) and tm.get('name') == name:
            offered = parse_qos_profiles(tm.get('offered_qos_profiles')) or offered
    return profile_to_qos(offered[0] if offered else {}, depth=1000)


def main(args: argparse.Namespace) -> int:
    """``bag play``: publish the raw CDR of every message at its recorded time / rate."""
    bag = load_bag(args.file)
    try:
        play_schedule([0], args.rate, args.start_offset)
        if args.delay < 0 or args.wait_for_subscribers < 0 or args.max_loops < 0:
            raise ValueError('--delay, --wait-for-subscribers and --max-loops must be >= 0')
        if args.clock is not None and args.clock <= 0:
            raise ValueError(f'--clock HZ must be > 0, got {args.clock:g}')
        ros_args = parse_remaps(args.remap) + list(args.ros_args or [])
    except ValueError as exc:
        return usage(str(exc))
    info = bag_info.bag_info(bag)
    try:
        chosen, notes = select_topics(info, args.topics, args.exclude_topics,
                                      args.clock is not None)
    except ValueError as exc:
        return fail(str(exc))
    from pr_robot_bag.typesupport import message_class
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock
    from std_srvs.srv import SetBool

    for note in notes:
        print(note, file=sys.stderr)
    try:
        rclpy.init(args=['pr_bag_play', '--ros-args', *ros_args] if ros_args else [])
    except Exception as exc:  # rcl's parse error for malformed --ros-args
        return usage(f'bad --ros-args: {str(exc).splitlines()[0]}')
    node = rclpy.create_node('pr_bag_play')
    pubs: dict[str, Any] = {}
    pause = Pause(args.start_paused)

    def on_pause(request: Any, response: Any) -> Any:
        pause.set(bool(request.data))
        response.success = True
        response.message = 'paused' if pause.paused else 'playing'
        return response

    node.create_service(SetBool, '~/pause', on_pause)
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    stop = threading.Event()
    spinner = threading.Thread(target=_spin, args=(executor, node, stop), daemon=True)
    spinner.start()
    try:
        skipped = []
        for t in chosen:
            name = t['name']
            try:
                cls = message_class(t['type'])
            except (ImportError, ValueError) as exc:
                print(f'not playing {name}: {exc}', file=sys.stderr)
                skipped.append(name)
                continue
            pubs[name] = node.create_publisher(cls, name, _qos_for(name, t, info))
        clock_pub = node.create_publisher(Clock, '/clock', 10) if args.clock is not None \
            else None
        if not pubs:
            events = [t for t in info['topics'] if t.get('service_event')]
            why = (f'none of {", ".join(skipped)} has a Python typesupport' if skipped
                   else 'the bag has service events only' if events and not chosen
                   and len(events) == len(info['topics'])
                   else 'every topic was excluded' if info['topics'] else 'the bag has no topics')
            return fail(f'nothing to play: {why}')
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
        progress = Progress('reading')
        messages = list(bag_reader.read_messages(bag, sorted(pubs), progress))
        progress.finish()
        idx, offsets = play_schedule([m.log_time_ns for m in messages], args.rate,
                                     args.start_offset, args.playback_duration)
        if pause.paused:
            print('paused: resume with `ros2 service call /pr_bag_play/pause '
                  'std_srvs/srv/SetBool "{data: false}"`' +
                  (' or Enter' if sys.stdin is not None and sys.stdin.isatty() else ''),
                  file=sys.stderr, flush=True)
        plays = 0
        while True:
            progress = Progress('playing')
            n = _play_once(node, messages, idx, offsets, pubs, clock_pub, args.rate,
                           args.clock, pause, progress)
            progress.finish()
            plays += 1
            print(f'played {n} messages (play {plays})', flush=True)   # (--loop counts them)
            if not args.loop or (args.max_loops and plays >= args.max_loops) \
                    or not rclpy.ok(context=node.context):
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
        stop.set()
        spinner.join(timeout=2.0)
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _spin(executor: Any, node: Any, stop: threading.Event) -> None:
    """Serve ~/pause until ``stop`` (a daemon thread; rcl_wait releases the GIL)."""
    import rclpy

    try:
        while not stop.is_set() and rclpy.ok(context=node.context):
            executor.spin_once(timeout_sec=0.1)
    except Exception:  # shutdown races: the context or node went away
        pass
