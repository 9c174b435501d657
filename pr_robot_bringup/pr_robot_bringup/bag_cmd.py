"""
``pr-robot bag``: inspect, replay, plot, export and recover recorded MCAP runs.

Subcommands (registered by :func:`register` on the ``pr-robot`` subparsers):

- ``info FILE [--json]``: duration, topics, types, counts, rates, metadata (``ros2 bag info``);
- ``play FILE [--rate R] [--loop] [--start-offset S] [--topics T ...] [--clock [HZ]]``:
  republish the recorded CDR bytes with the original timing (``--clock`` publishes ``/clock``
  from the bag's log times so sim-time nodes follow the bag);
- ``plot FILE -o FIG.png``: the paper-style figure (q, q̇, τ1, stage switches, planned
  reference) from ``joint_states``, ``effort_controller/commands``, ``controller/status`` and
  ``planner/plans``;
- ``export FILE --csv DIR``: one CSV per decodable topic;
- ``recover FILE [-o OUT]``: rewrite a file cut short by a crash as a finished, indexed file.

Exit codes: 0 success, 1 failure (unreadable file, nothing to plot, ...), 2 bad usage.
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
import sys
import time
from typing import Any

from pr_robot_bag import mcap_io


def register(subparsers: Any) -> None:
    """Add ``bag`` and its subcommands to the ``pr-robot`` subparsers."""
    bag = subparsers.add_parser('bag', help='inspect, replay, plot, export, recover MCAP runs',
                                description=__doc__.split('\n\n')[0].strip())
    sub = bag.add_subparsers(dest='bag_command', metavar='SUBCOMMAND')
    sub.required = True

    p = sub.add_parser('info', help='summary of a bag (like ros2 bag info)')
    p.add_argument('file')
    p.add_argument('--json', action='store_true', help='print the summary as JSON')
    p.set_defaults(func=cmd_info)

    p = sub.add_parser('play', help='republish a bag with its original timing')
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
    p.set_defaults(func=cmd_play)

    p = sub.add_parser('plot', help='paper-style figure of a recorded move')
    p.add_argument('file')
    p.add_argument('-o', '--output', required=True, metavar='FIG.png')
    p.add_argument('--title', default=None)
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser('export', help='export topics as CSV files')
    p.add_argument('file')
    p.add_argument('--csv', required=True, metavar='DIR', help='output directory')
    p.add_argument('--topics', nargs='+', default=None)
    p.set_defaults(func=cmd_export)

    p = sub.add_parser('recover', help='rewrite a truncated bag as a finished, indexed file')
    p.add_argument('file')
    p.add_argument('-o', '--output', default=None,
                   help='output file (default: FILE with .recovered.mcap)')
    p.set_defaults(func=cmd_recover)


#: The name cli.py's first draft called; same function.
add_parser = register


def _fail(msg: str) -> int:
    print(f'pr-robot bag: error: {msg}', file=sys.stderr)
    return 1


def _check_file(path: str) -> str | None:
    if not os.path.isfile(path):
        return f'no such file: {path}'
    with open(path, 'rb') as f:
        if f.read(8) != mcap_io.MCAP_MAGIC:
            return f'not an MCAP file: {path}'
    return None


# ---------------------------------------------------------------------------------------------
# info / export / recover
# ---------------------------------------------------------------------------------------------


def cmd_info(args: argparse.Namespace) -> int:
    """``bag info``."""
    err = _check_file(args.file)
    if err:
        return _fail(err)
    info = mcap_io.bag_info(args.file)
    if args.json:
        print(json.dumps(info, indent=2, default=str))
    else:
        print(mcap_io.format_info(info))
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    """``bag export --csv DIR``."""
    err = _check_file(args.file)
    if err:
        return _fail(err)
    res = mcap_io.export_csv(args.file, args.csv, args.topics)
    for topic, path in sorted(res['files'].items()):
        print(f'{topic}: {res["rows"][topic]} rows -> {path}')
    for topic, reason in sorted(res['skipped'].items()):
        print(f'{topic}: skipped ({reason})')
    if not res['files']:
        return _fail('no decodable topic to export')
    return 0


def cmd_recover(args: argparse.Namespace) -> int:
    """``bag recover``."""
    err = _check_file(args.file)
    if err:
        return _fail(err)
    src = Path(args.file)
    out = Path(args.output) if args.output else src.with_name(src.stem + '.recovered.mcap')
    res = mcap_io.recover(src, out)
    state = 'was complete' if res['complete'] else (
        f'was cut short ({res["truncated_bytes"]} trailing bytes dropped)')
    print(f'{src} {state}: {res["messages"]} messages in {res["chunks"]} complete chunks '
          f'kept, {res["bad_chunks"]} corrupt chunks skipped -> {out}')
    for topic, n in sorted(res['topics'].items()):
        print(f'  {topic}: {n}')
    if res['error']:
        print(f'  note: {res["error"]}')
    return 0


# ---------------------------------------------------------------------------------------------
# plot
# ---------------------------------------------------------------------------------------------


def _find_topic(names: list[str], suffix: str) -> str | None:
    hits = [n for n in names if n == '/' + suffix or n.endswith('/' + suffix)]
    return sorted(hits, key=len)[0] if hits else None


def _stamp_ns(msg: Any) -> int:
    st = msg.header.stamp
    return int(st.sec) * 1_000_000_000 + int(st.nanosec)


def run_arrays(path: str | os.PathLike) -> dict[str, Any]:
    """
    Decode a recorded move into the arrays of ``plotting.plot_run``.

    Time base: the messages' ``header.stamp`` (the sim clock of the sample) when every
    joint_states message has one, else the log times. Stamps are preferred because a recorder
    that falls behind logs messages late (its clock has moved on when it takes them).

    Returns ``t`` (N,) s from the first joint_states sample (re-sent samples with the same stamp
    kept once), ``x`` (N, 4) = [q1, q2, q1_dot, q2_dot] (m, rad, m/s, rad/s; joints by name,
    else by order), ``tau1`` (N,) N, the force applied from each sample on: the next sample's
    measured prismatic effort (the simulator reports the force of the step that led to a sample)
    when every sample has one, else the last effort command logged at or before the sample (NaN
    before the first); ``events`` [(t s, label)] at every stage change of controller/status;
    ``reference`` (t s, Tr m) of the last successful plan on planner/plans (or None); ``q1d``,
    ``q2d``, ``q2_goal``; ``unknown`` ({topic: reason}); ``t0_ns``; ``time_base``.
    """
    import numpy as np  # here, so `bag info` does not pay for it

    info = mcap_io.bag_info(path)
    names = [t['name'] for t in info['topics']]
    js = _find_topic(names, 'joint_states')
    cmd = _find_topic(names, 'effort_controller/commands')
    status = _find_topic(names, 'controller/status')
    plans = _find_topic(names, 'planner/plans')
    wanted = [n for n in (js, cmd, status, plans) if n]
    unknown: dict[str, str] = {}
    rows, t_cmd, u, stages, plan_msgs = [], [], [], [], []
    order = None
    for m in mcap_io.decode_messages(path, wanted, unknown, decoder_for=rclpy_decoder):
        if m.topic == js:
            msg = m.msg
            if order is None:
                order = _joint_order(list(msg.name))
            pos, vel, eff = list(msg.position), list(msg.velocity), list(msg.effort)
            if len(pos) < 2:
                continue
            i, j = order
            v = (vel[i], vel[j]) if len(vel) >= 2 else (math.nan, math.nan)
            e = float(eff[i]) if len(eff) > i else math.nan
            rows.append((_stamp_ns(msg), m.log_time_ns, pos[i], pos[j], v[0], v[1], e))
        elif m.topic == cmd:
            data = list(m.msg.data)
            if data:
                t_cmd.append(m.log_time_ns)
                u.append(float(data[0]))
        elif m.topic == status:
            stages.append((_stamp_ns(m.msg), m.log_time_ns, int(m.msg.stage),
                           str(m.msg.stage_name), m.msg))
        elif m.topic == plans:
            plan_msgs.append((_stamp_ns(m.msg), m.log_time_ns, m.msg))
    if not rows:
        raise ValueError(f'no decodable joint_states in {path} (topics: {names}; '
                         f'unknown: {unknown})')
    arr = np.asarray(rows, dtype=float)
    stamps = np.asarray([r[0] for r in rows], dtype=np.int64)
    logs = np.asarray([r[1] for r in rows], dtype=np.int64)
    use_stamps = bool(np.all(stamps > 0)) or (stamps[0] == 0 and bool(np.all(stamps[1:] > 0)))
    if use_stamps:
        # keep each stamp once (the last copy), in stamp order
        _, last_idx = np.unique(stamps[::-1], return_index=True)
        keep = np.sort(len(stamps) - 1 - last_idx)
        keep = keep[np.argsort(stamps[keep], kind='stable')]
    else:
        keep = np.arange(len(rows))
    base = stamps if use_stamps else logs
    t_ns = base[keep]
    t0 = int(t_ns[0])
    t = (t_ns - t0) * 1e-9
    x = arr[keep, 2:6]
    effort = arr[keep, 6]
    if np.all(np.isfinite(effort)) and len(effort) > 1:
        tau1 = np.append(effort[1:], effort[-1])
    else:
        tau1 = np.full(t.shape, math.nan)
        if t_cmd:
            tc = np.asarray(t_cmd, dtype=np.int64)
            k = np.searchsorted(tc, logs[keep], side='right') - 1
            ok = k >= 0
            tau1[ok] = np.asarray(u)[k[ok]]

    def when(stamp: int, log: int) -> float:
        return ((stamp if use_stamps and stamp > 0 else log) - t0) * 1e-9

    events = []
    last = None
    q1d = q2d = q2_goal = None
    for st, lg, stage, name, msg in sorted(stages, key=lambda r: when(r[0], r[1])):
        if stage != last:
            events.append((when(st, lg), _stage_label(name, stage)))
            last = stage
        q1d, q2d, q2_goal = float(msg.q1_target), float(msg.q2_target), float(msg.q2_goal)
    events = _merge_close_events(events, 0.01 * (float(t[-1]) if len(t) else 0.0))
    reference = None
    for st, lg, p in reversed(plan_msgs):
        family = str(getattr(p, 'family', '') or '')   # absent in bags of older versions
        if bool(p.success) and family not in ('', 'sech2'):
            # a direct plan (issue 7): its reference is rebuilt from (family, parameters)
            from pr_robot_planner.direct_planner import reference_from_parameters
            try:
                ref = reference_from_parameters(family, list(p.parameters))
            except ValueError:
                continue
            tau = np.linspace(0.0, float(ref.tf), 400)
            pos = np.array([ref.sample(float(v))[0] for v in tau])
            reference = (when(st, lg) + tau, pos)
        elif bool(p.success) and float(p.tf) > float(p.tm) > 0.0:
            from pr_robot_planner.sech_trajectory import sech_reference

            tau = np.linspace(0.0, float(p.tf), 400)
            pos, _, _ = sech_reference(tau, float(p.q1_target), float(p.b1), float(p.b2),
                                       float(p.tm), float(p.tf))
            reference = (when(st, lg) + tau, np.asarray(pos))
        else:
            continue
        q1d = float(p.q1_target) if q1d is None else q1d
        q2d = float(p.q2_target) if q2d is None else q2d
        q2_goal = float(p.q2_goal) if q2_goal is None else q2_goal
        break
    return {'t': t, 'x': x, 'tau1': tau1, 'events': events, 'reference': reference,
            'q1d': q1d, 'q2d': q2d, 'q2_goal': q2_goal, 'unknown': unknown, 't0_ns': t0,
            'time_base': 'header.stamp' if use_stamps else 'log_time',
            'topics': {'joint_states': js, 'commands': cmd, 'status': status, 'plans': plans}}


def _merge_close_events(events: list[tuple[float, str]], min_gap_s: float
                        ) -> list[tuple[float, str]]:
    """Drop a stage that lasted less than ``min_gap_s`` (its label would hide the next one)."""
    out: list[tuple[float, str]] = []
    for k, (time_s, label) in enumerate(events):
        if k + 1 < len(events) and events[k + 1][0] - time_s < min_gap_s:
            continue  # e.g. 'await plan' for the few ms the planner took in sim time
        out.append((time_s, label))
    return out


def rclpy_decoder(type_name: str):
    """rclpy's C deserialiser for ``type_name`` if rclpy and its typesupport import, else None."""
    try:
        from rclpy.serialization import deserialize_message

        from pr_robot_bag.recorder import message_class

        cls = message_class(type_name)
    except (ImportError, ValueError):
        return None
    return lambda data: deserialize_message(data, cls)


def _joint_order(names: list[str]) -> tuple[int, int]:
    """Indices of (prismatic, revolute) in a JointState's names; (0, 1) if not named so."""
    try:
        return names.index('prismatic_joint'), names.index('revolute_joint')
    except ValueError:
        return 0, 1


def _stage_label(name: str, stage: int) -> str:
    """'STAGE_2' -> 'stage 2' (the label plotting.plot_run shades), 'STAGE_DONE' -> 'done'."""
    label = (name or f'stage {stage}').strip()
    if label.upper().startswith('STAGE_'):
        label = label[6:]
    label = label.lower().replace('_', ' ')
    return f'stage {label}' if label.isdigit() else label


def cmd_plot(args: argparse.Namespace) -> int:
    """``bag plot FILE -o FIG.png``."""
    err = _check_file(args.file)
    if err:
        return _fail(err)
    try:
        arr = run_arrays(args.file)
    except ValueError as exc:
        return _fail(str(exc))
    from pr_robot_bringup.plotting import plot_run

    info = mcap_io.bag_info(args.file)
    custom = (info['metadata'].get('rosbag2') or {}).get('custom_data') or {}
    title = args.title
    if title is None:
        title = f'{Path(args.file).name}'
        if custom.get('case'):
            title += f' — {custom["case"]}'
        if custom.get('seed'):
            title += f' (seed {custom["seed"]})'
    out = plot_run(arr['t'], arr['x'], arr['tau1'], arr['events'], reference=arr['reference'],
                   path=args.output, title=title, q1d=arr['q1d'], q2d=arr['q2d'],
                   q2_goal=arr['q2_goal'])
    print(f'wrote {out} ({len(arr["t"])} samples, {len(arr["events"])} stage switches, '
          f'plan {"overlaid" if arr["reference"] is not None else "not found"})')
    for topic, reason in sorted(arr['unknown'].items()):
        print(f'  {topic}: not decoded ({reason})')
    return 0


# ---------------------------------------------------------------------------------------------
# play
# ---------------------------------------------------------------------------------------------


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


def cmd_play(args: argparse.Namespace) -> int:
    """``bag play``: publish the raw CDR of every message at its recorded time / rate."""
    err = _check_file(args.file)
    if err:
        return _fail(err)
    try:
        idx_check = play_schedule([0], args.rate)
    except ValueError as exc:
        return _fail(str(exc))
    del idx_check
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rosgraph_msgs.msg import Clock

    from pr_robot_bag.recorder import message_class, profile_to_qos

    info = mcap_io.bag_info(args.file)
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
            return _fail('nothing to play (no topic with an importable type)')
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
        messages = [m for m in mcap_io.read_messages(args.file, sorted(pubs))]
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


def _clock_msg(t_ns: int):
    from rosgraph_msgs.msg import Clock

    msg = Clock()
    msg.clock.sec = int(t_ns // 1_000_000_000)
    msg.clock.nanosec = int(t_ns % 1_000_000_000)
    return msg


#: Wait after ``--wait-for-subscribers`` saw every subscriber, for discovery to finish on the
#: subscribers' side too.
SETTLE_S = 0.5
#: Seconds a publisher waits at the end for its subscribers to acknowledge everything.
ACK_TIMEOUT_S = 5.0
#: A message due within this many seconds is published now instead of sleeping for it: a
#: sleep this short overshoots by more than it waits (and a loaded machine makes it worse).
EARLY_S = 0.0003


def _play_once(node, messages, idx, offsets, pubs, clock_pub, rate, clock_hz) -> int:
    """
    Publish ``messages[idx]`` at ``offsets`` (wall s from now); return how many.

    Late messages are published at once (catching up); messages due within ``EARLY_S`` are not
    waited for. With a clock, ``/clock`` is published before a message whenever the bag time
    has advanced by a clock period (1 / ``clock_hz`` s of bag time) since the last one, and at
    ``clock_hz`` (wall) while waiting between messages: a sim-time subscriber's clock is then at
    most one clock period behind any message it gets.
    """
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
                    clock_pub.publish(_clock_msg(t_ns))
                    last_clock_ns = t_ns
                last_clock_wall = now
            wait = target - now
            if wait <= EARLY_S:
                break
            if clock_pub is not None:
                wait = min(wait, max(0.0, last_clock_wall + clock_period - now))
            time.sleep(min(max(wait - 0.0001, 0.0), 0.05))
        if clock_pub is not None and m.log_time_ns - last_clock_ns >= clock_step_ns:
            clock_pub.publish(_clock_msg(m.log_time_ns))  # clock before the data, as the sim
            last_clock_ns = m.log_time_ns
            last_clock_wall = time.monotonic()
        pubs[m.topic].publish(m.data)  # raw CDR bytes, untouched
        count += 1
    return count
