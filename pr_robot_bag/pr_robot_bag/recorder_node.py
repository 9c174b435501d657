"""
``pr_record``: a node that records the suite's topics to a rosbag2 bag: a bag directory
(``metadata.yaml`` + ``<name>_0.mcap``), or one MCAP file if ``output`` ends in ``.mcap``.

Usage::

    pr_record --ros-args --params-file config/pr_robot.yaml -p output:=runs/x \\
        -p topics:='[joint_states, controller/status]' -p regex:='' -p all:=false \\
        -p use_sim_time:=true -p case:=case1 -p seed:=7

SIGINT or SIGTERM finishes the bag (summary, indexes, statistics, metadata.yaml) and exits 0.
An existing ``output`` is never overwritten: ``pr_record`` says so in one line and exits 1.
The run's parameters go into the ``rosbag2`` record's ``custom_data``: every key of the ``/**``,
``pr_sim``, ``pr_planner`` and ``pr_controller`` sections of ``params_file`` (default: the
suite's ``config/pr_robot.yaml``) as ``<section>.<key>`` (``/**`` keys unprefixed, e.g.
``robot.m1``), then ``case``, ``seed`` and every ``KEY=VALUE`` of ``custom_data``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
import os
import sys
import time
from typing import Any

from pr_robot_runtime.ros_io import announce_changes, init_ros, spin_until_shutdown, stop_signal
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from pr_robot_bag import writer as bag_writer
from pr_robot_bag.ros_recorder import DEFAULT_QOS_DEPTH, Recorder

#: Start of the log line with which ``pr_record`` names the topics whose publishers it has
#: just matched (``matched publishers: /a /b``); a launcher starts the move only once every
#: recorded topic is named (a command published before the match is lost to the bag).
MATCHED_LINE = 'matched publishers: '
#: Wall period (s) of the check for newly matched publishers.
MATCH_CHECK_S = 0.02
#: The suite's topics (relative names: ``-r __ns:=/r1`` records robot r1).
SUITE_TOPICS = ('joint_states', 'effort_controller/commands', 'controller/status',
                'planner/plans', 'sim/status')
#: Types of the suite's topics (design.md), subscribed before their publishers appear.
SUITE_TYPES = {
    'joint_states': 'sensor_msgs/msg/JointState',
    'effort_controller/commands': 'std_msgs/msg/Float64MultiArray',
    'controller/status': 'pr_robot_msgs/msg/ControllerStatus',
    'planner/plans': 'pr_robot_msgs/msg/Plan',
    'sim/status': 'pr_robot_msgs/msg/SimStatus',
    '/clock': 'rosgraph_msgs/msg/Clock',
}
#: Parameter-file sections copied into ``custom_data``.
RUN_SECTIONS = ('/**', 'pr_sim', 'pr_planner', 'pr_controller')


@dataclass(frozen=True)
class RecordParams:
    """
    Parameters of ``pr_record`` (section ``pr_record`` of ``config/pr_robot.yaml``).

    Names are unprefixed so ``-p output:=...`` works as in the launcher's command line.
    """

    output: str = field(default='', metadata={
        'doc': "output bag directory (a single file if it ends in .mcap); "
               "'' = runs/<UTC timestamp>[_<case>]"})
    topics: tuple[str, ...] = field(default=SUITE_TOPICS, metadata={
        'doc': 'topics to record (relative names resolve in the node namespace)'})
    regex: str = field(default='', metadata={'doc': 'also record topics matching this regex'})
    all: bool = field(default=False, metadata={'doc': 'record every visible topic'})
    exclude: str = field(default='', metadata={'doc': 'never record topics matching this'})
    case: str = field(default='', metadata={'doc': 'case name, stored in custom_data'})
    seed: int = field(default=-1, metadata={'doc': 'planner seed of the run; < 0 = not given'})
    custom_data: tuple[str, ...] = field(default=(), metadata={
        'doc': 'extra KEY=VALUE strings for custom_data'})
    params_file: str = field(default='', metadata={
        'doc': "parameter file copied into custom_data; '' = the suite's config"})
    chunk_size: int = field(default=bag_writer.DEFAULT_CHUNK_SIZE, metadata={
        'doc': 'bytes per MCAP chunk before compression (bounds crash loss)'})
    flush_period_s: float = field(default=bag_writer.DEFAULT_FLUSH_PERIOD_S, metadata={
        'doc': 's wall time after which an open chunk is written anyway'})
    qos_depth: int = field(default=DEFAULT_QOS_DEPTH, metadata={
        'doc': 'history depth of the recording subscriptions'})
    poll_period_s: float = field(default=0.5, metadata={'doc': 's between graph polls'})
    drain_s: float = field(default=3.0, metadata={
        'doc': 's (wall) at most, after SIGINT/SIGTERM, to write messages still queued'})
    lockstep: bool = field(default=False, metadata={
        'doc': 'the graph runs in lockstep: count lost messages by pairing (one command per '
               'joint_states stamp) and write the counts into the bag (per-run; launch sets '
               'it)'})


#: The parameter schemas pr_record declares, (prefix, dataclass): unprefixed names
#: (:func:`declare_record_params`); ``pr-robot launch`` checks a parameters file against them.
PARAMETER_SCHEMAS = (('', RecordParams),)

_ROS_TYPES = {str: ParameterType.PARAMETER_STRING, bool: ParameterType.PARAMETER_BOOL,
              int: ParameterType.PARAMETER_INTEGER, float: ParameterType.PARAMETER_DOUBLE}


def declare_record_params(node: Node) -> RecordParams:
    """Declare every :class:`RecordParams` field on ``node`` and return the values."""
    values: dict[str, Any] = {}
    for f in fields(RecordParams):
        default = f.default
        if isinstance(default, tuple):
            desc = ParameterDescriptor(description=f.metadata['doc'],
                                       type=ParameterType.PARAMETER_STRING_ARRAY)
            value = node.declare_parameter(f.name, list(default), desc).value
            values[f.name] = tuple(str(v) for v in (value or []))
        else:
            desc = ParameterDescriptor(description=f.metadata['doc'],
                                       type=_ROS_TYPES[type(default)])
            value = node.declare_parameter(f.name, default, desc).value
            values[f.name] = type(default)(value)
    return RecordParams(**values)


def run_custom_data(params: RecordParams) -> dict[str, str]:
    """Return the ``custom_data`` map of a run (see the module docstring)."""
    from pr_robot_model.params import config_dir, load_section

    out: dict[str, str] = {}
    try:
        path = params.params_file or str(config_dir() / 'pr_robot.yaml')
        out['params_file'] = path
        for section in RUN_SECTIONS:
            own = load_section(section, path) if section != '/**' else load_section('/**', path)
            shared = load_section('/**', path) if section != '/**' else {}
            for key, value in own.items():
                if section != '/**' and key in shared and shared[key] == value:
                    continue  # the /** keys are stored once, unprefixed
                name = key if section == '/**' else f'{section}.{key}'
                out[name] = str(value)
    except (OSError, ValueError) as exc:
        out['params_file_error'] = str(exc)
    if params.case:
        out['case'] = params.case
    if params.seed >= 0:
        out['seed'] = str(params.seed)
    for item in params.custom_data:
        key, sep, value = item.partition('=')
        if sep and key:
            out[key.strip()] = value.strip()
    return out


def default_output(case: str = '') -> str:
    """``runs/<UTC YYYYmmdd_HHMMSS>[_<case>]`` (a bag directory) relative to the working dir."""
    stamp = time.strftime('%Y%m%d_%H%M%S', time.gmtime())
    return f'runs/{stamp}_{case}' if case else f'runs/{stamp}'


def main(args: list[str] | None = None) -> int:
    """Run ``pr_record`` until SIGINT/SIGTERM; the file is finished in ``finally``."""
    # Our own signal handlers only set a flag (ros_io.init_ros, installed before rclpy.init:
    # a signal during start-up still ends in a finished file), so a signal never raises inside
    # the code that finishes the file (rclpy's handlers would raise KeyboardInterrupt wherever
    # the second of two quick signals lands).
    init_ros(args if args is not None else sys.argv)
    node = Node('pr_record')
    recorder = None
    code = 0
    try:
        p = declare_record_params(node)
        output = p.output or default_output(p.case)
        if os.path.lexists(output):
            print(f'pr_record: error: {output} exists; a bag is never overwritten',
                  file=sys.stderr, flush=True)
            return 1
        recorder = Recorder(node, output, topics=p.topics, regex=p.regex or None,
                            all_topics=p.all, exclude=p.exclude or None,
                            custom_data=run_custom_data(p), poll_period_s=p.poll_period_s,
                            qos_depth=p.qos_depth, topic_types=SUITE_TYPES,
                            chunk_size=p.chunk_size,
                            flush_period_s=p.flush_period_s, lockstep_pairing=p.lockstep)
        node.get_logger().info(
            f'recording to {recorder.path} (topics {list(p.topics)}, regex {p.regex!r}, '
            f'all {p.all}; chunk {p.chunk_size} B / {p.flush_period_s} s)')
        announce_matches(node, recorder)
        executor = _executor(node)
        executor.add_node(node)
        spin_until_shutdown(executor, node.context, period_s=0.1)
        drain(executor, node.context, recorder, p.drain_s)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except FileExistsError as exc:  # created between the check and the writer
        print(f'pr_record: error: {exc}', file=sys.stderr, flush=True)
        code = 1
    except Exception as exc:  # a broken run still leaves a finished file (finally)
        node.get_logger().error(f'pr_record failed: {exc!r}')
        code = 1
    finally:
        if recorder is not None:
            recorder.close()
            print(f'[pr_record] finished {recorder.path}: {recorder.message_count} messages on '
                  f'{len(recorder.recorded_topics)} topics'
                  + (f', {recorder.dropped_before_clock} before the first /clock'
                     if recorder.dropped_before_clock else '')
                  + (f'; lost (lockstep pairing): {recorder.lost or "none"}'
                     if recorder.lost is not None else '')
                  + (f' (stopped by {stop_signal()})' if stop_signal() else ''),
                  flush=True)
        node.destroy_node()
        rclpy.try_shutdown()
    return code


def announce_matches(node: Node, recorder: Recorder) -> None:
    """Log the recorded topics with a matched publisher (:data:`MATCHED_LINE`) whenever that
    set changes; checked every :data:`MATCH_CHECK_S` s of wall time."""
    announce_changes(node, lambda: (MATCHED_LINE + ' '.join(sorted(topics))
                                    if (topics := recorder.matched_topics()) else ''),
                     MATCH_CHECK_S)


def drain(executor: Any, context: Any, recorder: Recorder, max_s: float,
          idle_s: float = 0.3) -> int:
    """
    Keep taking queued messages after a stop request; return how many were taken.

    The launcher stops the other nodes first and the recorder last, so a recorder that fell
    behind (CPU-starved on 2 cores) still holds messages in its subscriptions' queues; they
    are written until none has arrived for ``idle_s`` or ``max_s`` has passed (wall).
    """
    if max_s <= 0.0 or not context.ok():
        return 0
    start = recorder.received
    deadline = time.monotonic() + max_s
    last, last_t = recorder.received, time.monotonic()
    while context.ok() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        if recorder.received != last:
            last, last_t = recorder.received, time.monotonic()
        elif time.monotonic() - last_t >= idle_s:
            break
    return recorder.received - start


def _executor(node: Node):
    """EventsExecutor (4x less CPU at 1 kHz, notes §3); SingleThreaded if it is missing."""
    try:
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=node.context)
    except ImportError:
        from rclpy.executors import SingleThreadedExecutor
        return SingleThreadedExecutor(context=node.context)


if __name__ == '__main__':
    sys.exit(main())
