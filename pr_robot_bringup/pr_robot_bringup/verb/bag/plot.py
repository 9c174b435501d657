"""
``pr-robot bag plot FILE -o FIG.png``: the paper-style figure (q, q̇, τ1, stage switches,
planned reference) from ``joint_states``, ``effort_controller/commands``, ``controller/status``
and ``planner/plans``.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

from pr_robot_bag.bag import as_bag
from pr_robot_bag.outputs import atomic_file, check_output
from pr_robot_bag.typesupport import rclpy_decoder
from pr_robot_planner.plan_reference import reference_from_plan

from pr_robot_bag import info as bag_info
from pr_robot_bag import reader as bag_reader
from pr_robot_bringup.trace import joint_trace, stage_changes
from pr_robot_bringup.verb.bag import Progress, add_bag_argument, fail, load_bag

#: One line for ``pr-robot bag --help``.
HELP = 'paper-style figure of a recorded move'


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Add the verb's arguments."""
    add_bag_argument(p)
    p.add_argument('-o', '--output', required=True, metavar='FIG.png')
    p.add_argument('--overwrite', action='store_true',
                   help='replace an existing FIG (never a file of the bag)')
    p.add_argument('--title', default=None)


def _find_topic(names: list[str], suffix: str) -> str | None:
    hits = [n for n in names if n == '/' + suffix or n.endswith('/' + suffix)]
    return sorted(hits, key=len)[0] if hits else None


def run_arrays(path: Any, progress: Any = None) -> dict[str, Any]:
    """
    Decode a recorded move (a bag, or what :func:`open_bag` takes) into the arrays of
    ``plotting.plot_run``; ``progress(done, total)`` is called while the bag is read.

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
    from pr_robot_runtime.ros_io import stamp_ns

    bag = as_bag(path)
    info = bag_info.bag_info(bag)
    names = [t['name'] for t in info['topics']]
    js = _find_topic(names, 'joint_states')
    cmd = _find_topic(names, 'effort_controller/commands')
    status = _find_topic(names, 'controller/status')
    plans = _find_topic(names, 'planner/plans')
    wanted = [n for n in (js, cmd, status, plans) if n]
    unknown: dict[str, str] = {}
    js_msgs, js_logs, t_cmd, u, stages, plan_msgs = [], [], [], [], [], []
    for m in bag_reader.decode_messages(bag, wanted, unknown, decoder_for=rclpy_decoder,
                                        progress=progress):
        if m.topic == js:
            js_msgs.append(m.msg)
            js_logs.append(m.log_time_ns)
        elif m.topic == cmd:
            data = list(m.msg.data)
            if data:
                t_cmd.append(m.log_time_ns)
                u.append(float(data[0]))
        elif m.topic == status:
            stages.append((stamp_ns(m.msg.header.stamp), m.log_time_ns, m.msg))
        elif m.topic == plans:
            plan_msgs.append((stamp_ns(m.msg.header.stamp), m.log_time_ns, m.msg))
    try:
        trace = joint_trace(js_msgs, js_logs)
    except ValueError:
        raise ValueError(f'no decodable joint_states in {bag.path} (topics: '
                         f'{", ".join(names) or "none"}'
                         + (f'; not decoded: {unknown}' if unknown else '') + ')') from None
    use_stamps = trace.time_base == 'header.stamp'
    t0 = int(trace.t_ns[0])
    t = (trace.t_ns - t0) * 1e-9
    x = trace.x
    if np.all(np.isfinite(trace.effort)) and len(trace.effort) > 1:
        tau1 = trace.applied_force()
    else:
        tau1 = np.full(t.shape, math.nan)
        if t_cmd:
            tc = np.asarray(t_cmd, dtype=np.int64)
            k = np.searchsorted(tc, trace.log_ns, side='right') - 1
            ok = k >= 0
            tau1[ok] = np.asarray(u)[k[ok]]

    def when(stamp: int, log: int) -> float:
        return ((stamp if use_stamps and stamp > 0 else log) - t0) * 1e-9

    changes = stage_changes([r[2] for r in stages],
                            [st if use_stamps and st > 0 else lg for st, lg, _ in stages])
    events = [((tn - t0) * 1e-9, _stage_label(str(msg.stage_name), stage))
              for tn, stage, msg in changes]
    q1d = q2d = q2_goal = None
    if changes:
        last = changes[-1][2]
        q1d, q2d, q2_goal = float(last.q1_target), float(last.q2_target), float(last.q2_goal)
    events = _merge_close_events(events, 0.01 * (float(t[-1]) if len(t) else 0.0))
    reference = None
    for st, lg, p in reversed(plan_msgs):
        ref, _, _ = reference_from_plan(p, float(p.q1_target))
        if ref is None:
            continue
        tau = np.linspace(0.0, float(ref.tf), 400)
        pos = np.array([ref.sample(float(v))[0] for v in tau])
        reference = (when(st, lg) + tau, pos)
        q1d = float(p.q1_target) if q1d is None else q1d
        q2d = float(p.q2_target) if q2d is None else q2d
        q2_goal = float(p.q2_goal) if q2_goal is None else q2_goal
        break
    return {'t': t, 'x': x, 'tau1': tau1, 'events': events, 'reference': reference,
            'q1d': q1d, 'q2d': q2d, 'q2_goal': q2_goal, 'unknown': unknown, 't0_ns': t0,
            'time_base': trace.time_base,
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


def _stage_label(name: str, stage: int) -> str:
    """'STAGE_2' -> 'stage 2' (the label plotting.plot_run shades), 'STAGE_DONE' -> 'done'."""
    label = (name or f'stage {stage}').strip()
    if label.upper().startswith('STAGE_'):
        label = label[6:]
    label = label.lower().replace('_', ' ')
    return f'stage {label}' if label.isdigit() else label


def main(args: argparse.Namespace) -> int:
    """``bag plot BAG -o FIG.png``."""
    bag = load_bag(args.file)
    inputs = [*bag.files] + ([bag.directory] if bag.directory is not None else [])
    check_output(args.output, inputs, args.overwrite)   # before the bag is read
    progress = Progress('reading')
    try:
        arr = run_arrays(bag, progress)
    except ValueError as exc:
        return fail(str(exc))
    finally:
        progress.finish()
    from pr_robot_bringup.plotting import plot_run

    info = bag_info.bag_info(bag)
    custom = (info['metadata'].get('rosbag2') or {}).get('custom_data') or {}
    title = args.title
    if title is None:
        title = bag.name
        if custom.get('case'):
            title += f' — {custom["case"]}'
        if custom.get('seed'):
            title += f' (seed {custom["seed"]})'
    with atomic_file(check_output(args.output, inputs, args.overwrite), args.overwrite,
                     keep_suffix=True) as tmp:
        plot_run(arr['t'], arr['x'], arr['tau1'], arr['events'], reference=arr['reference'],
                 path=tmp, title=title, q1d=arr['q1d'], q2d=arr['q2d'], q2_goal=arr['q2_goal'])
    out = args.output
    print(f'wrote {out} ({len(arr["t"])} samples, {len(arr["events"])} stage switches, '
          f'plan {"overlaid" if arr["reference"] is not None else "not found"})')
    for topic, reason in sorted(arr['unknown'].items()):
        print(f'  {topic}: not decoded ({reason})')
    return 0
