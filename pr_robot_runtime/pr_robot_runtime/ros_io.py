"""
The ROS boundary of the simulator: message ⇄ numpy conversions and the parameter helper.

Everything here is a small pure function over messages, except :func:`declare_schema`, the one
helper every node of the suite uses to declare its ROS parameters from a frozen dataclass
schema (``field(metadata={'doc': ..., 'range': (lo, hi), 'choices': (...)})``) and to get a
validated instance of that schema back. The other packages' ``ros_io`` modules import from here
(dependencies go sim ← planner ← control).

State x = [q1, q2, q1_dot, q2_dot] in m, rad, m/s, rad/s; tau1 in N; time is integer
nanoseconds at this boundary (``builtin_interfaces/Time``), float seconds in the core.
"""

from __future__ import annotations

from array import array
from dataclasses import dataclass, field, fields, MISSING
import math
import os
import re
import signal
import struct
import sys
import threading
import time
from typing import Any, Callable, Optional, Sequence

from builtin_interfaces.msg import Time
import numpy as np
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from pr_robot_model.params import from_section, read_params_file

#: Joint names of the robot, in state order (ros2_control joint_state_broadcaster style).
JOINT_NAMES = ('prismatic_joint', 'revolute_joint')
_NAMES = list(JOINT_NAMES)
NS_PER_S = 1_000_000_000
#: History depth of every writer whose topic is recorded and traced (joint_states, the effort
#: commands, controller/status, sim/status): 60 s at 1 kHz. A reliable KEEP_LAST writer drops
#: its oldest sample for a reader that has not acknowledged it once the history is full, so a
#: recorder or launcher that lags (a loaded 2-core machine) loses nothing while it is less than
#: this far behind (with depth 10 the commands lost 5-22 % of a recorded lockstep move; with
#: 10,000, 4 % once the composed pair ran at RTF 2-4 beside a busy core, issue 15).
TRACED_TOPIC_DEPTH = 60_000


# --------------------------------------------------------------------------------- parameters
def _ros_default(value: Any) -> Any:
    """Return the dataclass default as a value rclpy infers the right parameter type from."""
    if isinstance(value, tuple):
        return [float(v) for v in value]
    return value


def _descriptor(f, read_only: bool) -> ParameterDescriptor:
    meta = f.metadata
    desc = ParameterDescriptor(description=meta.get('doc', ''), read_only=read_only)
    choices = meta.get('choices')
    if choices:
        desc.additional_constraints = 'one of: ' + ', '.join(choices)
    lo_hi = meta.get('range')
    if lo_hi is not None and f.type in ('float', float):
        desc.floating_point_range = [FloatingPointRange(
            from_value=float(lo_hi[0]), to_value=float(lo_hi[1]), step=0.0)]
    elif lo_hi is not None and f.type in ('int', int):
        desc.integer_range = [IntegerRange(from_value=int(lo_hi[0]), to_value=int(lo_hi[1]),
                                           step=1)]
    return desc


def _plain(value: Any, default: Any) -> Any:
    if isinstance(default, tuple):
        return tuple(float(v) for v in value)
    return value


def declare_schema(node, cls, prefix: str, read_only: bool = True):
    """
    Declare one ROS parameter per field of the frozen dataclass ``cls`` and return an instance.

    Parameter names are ``<prefix>.<field>`` (``prefix=''`` gives bare names), with the
    dataclass default as the default value, so ``--params-file config/pr_robot.yaml`` and
    ``-p name:=value`` override them; each gets a ``ParameterDescriptor`` with the field's
    ``metadata['doc']`` as description, its ``range`` as floating-point/integer range and its
    ``choices`` as additional constraints. Values are validated by
    :func:`pr_robot_model.params.from_section` (ranges) and against ``choices``; a bad value
    raises ``ValueError``, so a node with a bad parameters file fails at start, loudly.

    Parameters
    ----------
    node : rclpy.node.Node
        The node to declare the parameters on.
    cls : type
        A frozen dataclass whose fields all have defaults (float, int, bool, str or a tuple
        of floats, which becomes a DOUBLE_ARRAY parameter).
    prefix : str
        Dotted name prefix of the parameters (the YAML section key, e.g. ``'robot'``).
    read_only : bool
        Mark the parameters read-only (the nodes read them once at start).

    Returns
    -------
    An instance of ``cls`` built from the declared values.

    """
    values = {}
    for f in fields(cls):
        if f.default is not MISSING:
            default = f.default
        elif f.default_factory is not MISSING:
            default = f.default_factory()
        else:
            raise TypeError(f'{cls.__name__}.{f.name} has no default')
        name = f'{prefix}.{f.name}' if prefix else f.name
        param = node.declare_parameter(name, _ros_default(default), _descriptor(f, read_only))
        value = _plain(param.value, default)
        choices = f.metadata.get('choices')
        if choices and value not in choices:
            raise ValueError(f'parameter {name} = {value!r} is not one of {choices}')
        values[f'{prefix}.{f.name}' if prefix else f'_.{f.name}'] = value
    return from_section(cls, values, prefix if prefix else '_')


# --------------------------------------------------------------------------------- time
def time_msg(stamp_ns: int) -> Time:
    """Return a ``builtin_interfaces/Time`` for ``stamp_ns`` (non-negative integer ns)."""
    sec, nanosec = divmod(int(stamp_ns), NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def stamp_ns(stamp: Time) -> int:
    """Return the integer nanoseconds of a ``builtin_interfaces/Time``."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def clock_msg(now_ns: int) -> Clock:
    """Return the ``rosgraph_msgs/Clock`` message for simulated time ``now_ns`` (ns)."""
    return Clock(clock=time_msg(now_ns))


# --------------------------------------------------------------------------------- joint states
def joint_state_msg(x, tau1: float, now_ns: int, frame_id: str) -> JointState:
    """
    Return the ``sensor_msgs/JointState`` of state ``x`` at simulated time ``now_ns`` (ns).

    Names :data:`JOINT_NAMES`; position [q1 (m), q2 (rad)], velocity [q̇1 (m/s), q̇2 (rad/s)],
    effort [tau1 (N) applied over the step that led here, 0.0 (the revolute joint is passive)].
    """
    msg = JointState()
    msg.header.stamp = time_msg(now_ns)
    msg.header.frame_id = frame_id
    msg.name = _NAMES
    # array.array('d') is taken as is by the generated setters (a list is checked element
    # by element): this is the simulator's per-step hot path
    msg.position = array('d', (float(x[0]), float(x[1])))
    msg.velocity = array('d', (float(x[2]), float(x[3])))
    msg.effort = array('d', (float(tau1), 0.0))
    return msg


def state_from_joint_state(msg: JointState) -> Optional[np.ndarray]:
    """
    Return x = [q1, q2, q̇1, q̇2] from a JointState, or None when it does not describe the robot.

    The joints are looked up by name (any order, extra joints ignored); both joints need a
    position and a velocity. Non-finite values are returned as they are (the caller decides).
    """
    names = list(msg.name)
    try:
        i1, i2 = names.index(JOINT_NAMES[0]), names.index(JOINT_NAMES[1])
    except ValueError:
        return None
    n = len(names)
    if len(msg.position) != n or len(msg.velocity) != n:
        return None
    return np.array([msg.position[i1], msg.position[i2], msg.velocity[i1], msg.velocity[i2]],
                    dtype=float)


# --------------------------------------------------------------------------------- commands
def effort_command_msg(tau1: float) -> Float64MultiArray:
    """Return the effort command ``Float64MultiArray(data=[tau1])`` (N), ros2_control style."""
    return Float64MultiArray(data=array('d', (float(tau1),)))


def effort_from_command(msg: Float64MultiArray) -> tuple[Optional[float], str]:
    """
    Return ``(tau1, '')`` for a valid effort command, ``(None, reason)`` otherwise.

    Valid means exactly one entry (one actuated joint) and a finite value; ros2_control's
    forward_command_controller drops non-finite commands the same way.
    """
    data = list(msg.data)
    if len(data) != 1:
        return None, f'expected 1 value (prismatic_joint effort), got {len(data)}'
    value = float(data[0])
    if not math.isfinite(value):
        return None, f'non-finite effort {value!r}'
    return value, ''


# --------------------------------------------------------------------------------- executors
#: Start of the log line with which a node names its recorded writers' matched-subscription
#: counts when one changes (``subscribers matched: /joint_states=3 /sim/status=2``): a
#: launcher starts a recorded move only once every recorded writer has matched the
#: subscriptions it sees, the recorder's among them (DDS matches the writer and the reader
#: side separately; a writer that matched the recorder late lost it the first 0.55 s).
SUBSCRIBERS_LINE = 'subscribers matched: '


def announce_changes(node, describe: Callable[[], str], period_s: float = 0.02) -> None:
    """Log ``describe()`` whenever it is not empty and differs from the line last logged;
    checked every ``period_s`` s of steady (wall) time. The launcher reads these lines to learn
    what DDS has matched (:data:`SUBSCRIBERS_LINE`, the recorder's ``MATCHED_LINE``)."""
    from rclpy.clock import Clock as RclClock, ClockType

    last = ['']

    def check() -> None:
        line = describe()
        if line and line != last[0]:
            last[0] = line
            node.get_logger().info(line)

    node.create_timer(period_s, check, clock=RclClock(clock_type=ClockType.STEADY_TIME))


def announce_subscribers(node, publishers: Sequence[Any], period_s: float = 0.02) -> None:
    """Log :data:`SUBSCRIBERS_LINE` with every publisher's ``get_subscription_count()``
    whenever one changes (:func:`announce_changes`)."""
    ordered = sorted(publishers, key=lambda pub: pub.topic_name)
    announce_changes(node, lambda: SUBSCRIBERS_LINE + ' '.join(
        f'{pub.topic_name}={pub.get_subscription_count()}' for pub in ordered), period_s)


def make_executor(kind: str = 'events', context=None):
    """
    Return the executor a node of the suite spins on: ``'events'`` or ``'single'``.

    ``'events'`` is ``rclpy.experimental.EventsExecutor`` (measured 1.3-4x faster round trips
    and 4x less timer CPU than the SingleThreadedExecutor here; its subscription callbacks
    must take one argument). ``'single'`` is the SingleThreadedExecutor, needed where a
    callback is a coroutine (the EventsExecutor cannot send the response of an async service
    callback) or for actions.
    """
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    if kind == 'single':
        from rclpy.executors import SingleThreadedExecutor
        return SingleThreadedExecutor(context=context)
    raise ValueError(f"executor must be 'events' or 'single', got {kind!r}")


#: Name of the first SIGINT/SIGTERM received by a node started with :func:`init_ros` ('' none).
_STOP_SIGNAL = ['']


def _on_stop_signal(signum, frame) -> None:
    if not _STOP_SIGNAL[0]:
        _STOP_SIGNAL[0] = signal.Signals(signum).name


def stop_signal() -> str:
    """Return the name of the first SIGINT/SIGTERM since :func:`init_ros` ('' if none)."""
    return _STOP_SIGNAL[0]


def init_ros(args=None) -> None:
    """
    ``rclpy.init`` for the suite's nodes, with SIGINT/SIGTERM handlers that only set a flag.

    rclpy's own handlers raise KeyboardInterrupt wherever Python happens to be; inside a
    subscription callback the EventsExecutor then logs a FATAL exception and the process exits
    non-zero (seen when ``pr-robot launch`` stopped a lockstep controller mid-callback), and in
    the recorder a second quick signal could land in the code that finishes the file. With the
    flag (:func:`stop_signal`), :func:`spin_until_shutdown` returns at its next ``spin_once``
    boundary instead. The handlers are installed before ``rclpy.init``, so a signal during
    start-up is not lost either.
    """
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _on_stop_signal)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)


def spin_until_shutdown(executor, context=None, period_s: float = 0.25) -> None:
    """
    Spin ``executor`` until its context shuts down (SIGINT, SIGTERM, ``rclpy.shutdown``).

    A loop of bounded ``spin_once`` calls rather than ``executor.spin()``: in rclpy 7.1.6 the
    EventsExecutor's ``spin()`` (an infinite wait) busy-loops without running timers and
    ignores shutdown, while ``spin_once(timeout_sec=...)`` behaves (measured). A signal ends
    the loop at most ``period_s`` after it arrived.
    """
    import rclpy
    context = context if context is not None else rclpy.get_default_context()
    next_check = 0.0
    while not _STOP_SIGNAL[0]:
        # Context.ok() takes a lock (a few % of a lockstep step): asked every 50 ms, not per event
        now = time.monotonic()
        if now >= next_check:
            if not context.ok():
                break
            next_check = now + 0.05
        try:
            executor.spin_once(timeout_sec=period_s)
        except Exception:
            if context.ok():
                raise
            break  # entities torn down by the shutdown while spin_once ran (EventsExecutor)


def run_node(name: str, make_node: Callable[[], Any], executor_kind: Optional[str] = None,
             spin: Optional[Callable[[Any, Any], None]] = None, args=None) -> None:
    """
    The console-script ``main()`` of a node of the suite: init, build, spin, tear down.

    :func:`init_ros` (SIGINT/SIGTERM only set a flag), ``node = make_node()``, an executor of
    ``executor_kind`` (default: the node's ``params.executor``) with the node added, then
    ``spin(node, executor)`` (default :func:`spin_until_shutdown`) until a signal or shutdown;
    the node is destroyed and rclpy shut down in any case. A bad parameter (``ValueError`` from
    the schema, any of rclpy's ``ParameterException``: out of range, of the wrong type as in
    ``-p sim.dt_s:=abc``) or a bad node name, and arguments rcl cannot parse (a params file
    that is not YAML) are printed as one line ``<name>: <message>`` and the process exits
    with 2 (issue 16.5).
    """
    run_nodes(name, [make_node], executor_kind,
              None if spin is None else (lambda nodes, executor: spin(nodes[0], executor)),
              args)


def run_nodes(name: str, makers: Sequence[Callable[[], Any]],
              executor_kind: Optional[str] = None,
              spin: Optional[Callable[[list, Any], None]] = None, args=None) -> None:
    """
    :func:`run_node` for several nodes in one process on one executor (a component container).

    The nodes are built in order (``makers``; one rclpy context, so one DDS participant: Fast
    DDS then hands a message between them in memory, without a transport), added to one
    executor of ``executor_kind`` (default: the first node's ``params.executor``) and spun by
    ``spin(nodes, executor)`` (default :func:`spin_until_shutdown`); they are destroyed in
    reverse order. The command line (``--ros-args``) applies to every node, as in a ROS 2
    component container: remaps such as ``__ns`` to all, ``-p node:name:=value`` to one.
    """
    import rclpy
    from rclpy.exceptions import NameValidationException, ParameterException
    from rclpy.executors import ExternalShutdownException
    try:
        # a params file rcl cannot parse: said here in one line (rcl adds an ERROR log line)
        argv = list(sys.argv if args is None else args)
        for flag, path in zip(argv, argv[1:]):
            if flag == '--params-file':
                try:
                    read_params_file(path)
                except OSError as exc:
                    raise ValueError(f'parameters file {path}: {exc.strerror or exc}') from None
        init_ros(args)
    except Exception as exc:   # noqa: BLE001 - ValueError, rclpy's RCLError: bad arguments
        print(f'{name}: {_one_line(exc)}', file=sys.stderr)
        sys.exit(2)
    nodes: list = []
    try:
        for make in makers:
            nodes.append(make())
        kind = executor_kind if executor_kind is not None else nodes[0].params.executor
        executor = make_executor(kind, context=nodes[0].context)
        for node in nodes:
            executor.add_node(node)
        if spin is None:
            spin_until_shutdown(executor, nodes[0].context)
        else:
            spin(nodes, executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, ParameterException, NameValidationException) as exc:
        print(f'{name}: {_one_line(exc)}', file=sys.stderr)
        sys.exit(2)
    finally:
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()


def _one_line(exc: BaseException) -> str:
    """The exception's message on one line, without rcl's source locations (``, at
    /…/parser.c:123``)."""
    text = ' '.join(str(exc).split())
    return re.sub(r',? at \S+\.(?:c|cpp|h):\d+', '', text) or type(exc).__name__


# --------------------------------------------------------------------------------- real time
_MCL_CURRENT, _MCL_FUTURE = 1, 2


def apply_realtime(priority: int = 0, cpu: int = -1, lock_memory: bool = False,
                   all_threads: bool = True) -> tuple[list[str], list[str]]:
    """
    Real-time settings for the calling thread: ``(applied, failed)`` descriptions, never raises.

    What ros2_control's ``ros2_control_node`` does for its control loop (``realtime_tools``'
    ``configure_sched_fifo`` / ``lock_memory`` / ``set_thread_affinity``): ``cpu`` >= 0 pins the
    thread to that CPU (``sched_setaffinity``), ``lock_memory`` locks all current and future
    pages (``mlockall``: no page fault inside the loop), ``priority`` 1-99 switches the thread
    to ``SCHED_FIFO`` at that priority (it then preempts every normal task at once; the
    kernel's RT throttling still leaves others 5 % of each CPU). With ``all_threads`` the
    process's other threads get the priority and the CPU too: the DDS receive and event
    threads are on the path of every message (ros2_control sets only its loop thread; here a
    message handled by a normal-priority DDS thread waited behind other load, and a lockstep
    pair on one CPU avoids waking an idle vCPU for every message). Threads created later
    inherit the settings of their creator. Needs root or
    CAP_SYS_NICE / CAP_IPC_LOCK (or rtprio / memlock limits); a refusal is reported in
    ``failed``, and the node runs on unchanged.
    """
    applied, failed = [], []
    tids = [int(t) for t in os.listdir('/proc/self/task')] if all_threads else []
    if cpu >= 0:
        try:
            os.sched_setaffinity(0, {int(cpu)})
            for tid in tids:
                try:
                    os.sched_setaffinity(tid, {int(cpu)})
                except OSError:
                    pass  # a thread that ended meanwhile
            applied.append(f'CPU {cpu}')
        except (OSError, ValueError) as exc:
            failed.append(f'CPU affinity {cpu}: {exc}')
    if lock_memory:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) == 0:
            applied.append('mlockall')
        else:
            failed.append(f'mlockall: {os.strerror(ctypes.get_errno())}')
    if priority > 0:
        param = os.sched_param(int(priority))
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, param)
            threads = 1
            for tid in tids:
                try:
                    os.sched_setscheduler(tid, os.SCHED_FIFO, param)
                    threads += tid != threading.get_native_id()
                except OSError:
                    pass  # a thread that ended meanwhile
            applied.append(f'SCHED_FIFO {priority} ({threads} threads)')
        except (OSError, ValueError) as exc:
            failed.append(f'SCHED_FIFO {priority}: {exc}')
    return applied, failed


@dataclass(frozen=True)
class SpinSettings:
    """
    How pr_sim and pr_controller are spun: executor, realtime loop, scheduling (keys
    ``spin.<field>`` in ``/**``; the old ``sim.`` / ``node.`` keys are aliases,
    ``pr_robot_model.params.ALIASES``; :func:`spin_node` reads it).
    """

    executor: str = field(default='events', metadata={
        'doc': "'events' (EventsExecutor) or 'single' (SingleThreadedExecutor)",
        'choices': ('events', 'single')})
    loop: str = field(default='deadline', metadata={
        'doc': "realtime mode, console script: 'deadline' (ticks on absolute deadlines, events "
               "handled in between: spin_periodic) or 'timer' (an executor wall timer; always "
               'used when the node is spun by someone else)',
        'choices': ('deadline', 'timer')})
    busy_wait_s: float = field(default=1e-4, metadata={
        'doc': "s, 'deadline' loop: busy-wait this long before each deadline",
        'range': (0.0, 0.01)})
    rt_priority: int = field(default=0, metadata={
        'doc': "SCHED_FIFO priority (1-99) of the node's threads, set after start-up; 0 = "
               'normal scheduling (apply_realtime; needs root or CAP_SYS_NICE)',
        'range': (0, 99)})
    cpu: int = field(default=-1, metadata={
        'doc': "pin the node's threads to this CPU; -1 = no pinning", 'range': (-1, 1023)})
    lock_memory: bool = field(default=False, metadata={
        'doc': 'mlockall the process after start-up (no page faults in the loop)'})
    idle_poll: bool = field(default=False, metadata={
        'doc': "realtime deadline loop: keep the pinned CPU from halting when idle (a "
               "SCHED_IDLE process spins on it, like the kernel's idle=poll; needs cpu >= 0): "
               'in a VM, waking a halted CPU is most of the jitter (start_idle_poll)'})


#: The poller's program: pin to the CPU, drop to SCHED_IDLE, spin. ``-S`` (no site, so no .pth
#: re-exec of the ROS wheels) starts it in ~20 ms.
_IDLE_POLL_CODE = (
    'import ctypes, os, signal, sys\n'
    'ctypes.CDLL(None).prctl(1, signal.SIGKILL, 0, 0, 0)\n'   # PR_SET_PDEATHSIG
    'if os.getppid() != int(sys.argv[2]):\n'                   # the parent died before that
    '    sys.exit(0)\n'
    'os.sched_setaffinity(0, {int(sys.argv[1])})\n'
    'os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))\n'
    'while True:\n'
    '    pass\n')


def start_idle_poll(cpu: int):
    """
    Keep CPU ``cpu`` from halting: start a SCHED_IDLE process that spins on it; return its Popen.

    What the kernel's ``idle=poll`` (or the guest ``haltpoll`` cpuidle driver) does: an idle CPU
    polls instead of halting, so waking the loop thread is a context switch, not a wake-up of a
    halted CPU. In this KVM guest (no cpuidle driver, idle = HLT, a VM exit) that wake-up is the
    largest part of the loop's jitter: 1 kHz control period p99 jitter 0.1-0.3 ms with it against
    0.8-2 ms without (SCHED_FIFO 80, pinned, mlockall, host without steal; bench/README.md). SCHED_IDLE: every
    other task preempts the poller at once, so it only takes time nothing else wants; the CPU
    shows 100 % busy. A separate process, not a thread: a Python thread spinning would hold the
    GIL the loop thread needs. It is SIGKILLed when the thread that started it ends
    (``PR_SET_PDEATHSIG``, set by the poller itself); :func:`spin_node` also ends it on the way
    out. Start it before :func:`apply_realtime`: a child inherits SCHED_FIFO until it drops it.
    """
    import subprocess
    if cpu < 0:
        raise ValueError('idle_poll needs a CPU to poll on (cpu >= 0)')
    if cpu not in os.sched_getaffinity(0):
        raise ValueError(f'idle_poll: CPU {cpu} is not available to this process')
    return subprocess.Popen(
        [sys.executable, '-S', '-c', _IDLE_POLL_CODE, str(int(cpu)), str(os.getpid())],
        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        close_fds=True)


def _stop_process(proc) -> None:
    if proc is not None and proc.poll() is None:
        proc.kill()
        proc.wait()


class LoopStats:
    """
    Tick start times of :func:`spin_periodic` (monotonic ns) and their lateness.

    Keeps the first ``capacity`` ticks (10 min at 1 kHz by default); :meth:`summary` gives the
    period and lateness percentiles in ms, the ticks skipped because the loop was more than a
    period late, and the count.
    """

    def __init__(self, capacity: int = 600_000) -> None:
        self.capacity = capacity
        self.starts = array('q')
        self.late = array('q')
        self.skipped = 0

    def add(self, start_ns: int, deadline_ns: int) -> None:
        if len(self.starts) < self.capacity:
            self.starts.append(start_ns)
            self.late.append(start_ns - deadline_ns)

    def summary(self) -> dict:
        """Return ``{n, skipped, period_ms: {p50, p99, max}, late_ms: {p50, p99, max}}``."""
        out: dict = {'n': len(self.starts), 'skipped': self.skipped}
        if len(self.starts) < 2:
            return out
        starts = np.frombuffer(self.starts, dtype=np.int64)
        for key, values in (('period_ms', np.diff(starts)),
                            ('late_ms', np.frombuffer(self.late, dtype=np.int64))):
            v = values.astype(float) * 1e-6
            out[key] = {'p50': float(np.percentile(v, 50)), 'p99': float(np.percentile(v, 99)),
                        'max': float(v.max())}
        return out


def spin_periodic(executor, period_s: float, tick: Callable[[], None], context=None,
                  busy_wait_s: float = 1e-4, stats: Optional[LoopStats] = None) -> None:
    """
    Call ``tick()`` every ``period_s`` (absolute deadlines) and run the executor in between.

    The loop of ros2_control's ``ros2_control_node`` in one thread: deadline k is
    ``t0 + k * period_s`` on the monotonic clock (no drift: a late tick does not shift the
    next one); until ``busy_wait_s`` before it the executor's events are handled
    (``spin_once`` with the time left as timeout), the rest is a busy wait, then ``tick()``
    runs. After an overrun the loop runs one late tick for the latest deadline passed and
    skips the older ones (counted in ``stats.skipped``) instead of a burst. Ends like
    :func:`spin_until_shutdown` (signal flag or context shutdown).

    Measured here (EventsExecutor, load ~6): ``spin_once(timeout)`` returned 30-40 us late at
    the median and 60-90 us at p99 under SCHED_FIFO, 0.1 ms / 3 ms without it; hence the
    default 0.1 ms busy wait, and a real-time priority (:func:`apply_realtime`) for jitter.
    """
    import rclpy
    context = context if context is not None else rclpy.get_default_context()
    period_ns = max(1, round(period_s * 1e9))
    busy_ns = max(0, round(busy_wait_s * 1e9))
    clock = time.monotonic_ns
    deadline = clock() + period_ns
    next_check = 0
    while not _STOP_SIGNAL[0]:
        if deadline >= next_check:  # Context.ok() takes a lock: asked every ~50 ms
            if not context.ok():
                break
            next_check = deadline + 50_000_000
        left = deadline - clock()
        if left > busy_ns:
            try:
                executor.spin_once(timeout_sec=(left - busy_ns) * 1e-9)
            except Exception:
                if context.ok():
                    raise
                break
            continue
        while clock() < deadline:
            pass
        start = clock()
        tick()
        if stats is not None:
            stats.add(start, deadline)
        deadline += period_ns
        behind = clock() - deadline
        if behind >= period_ns:  # deadlines wholly missed: one late tick for the latest only
            missed = behind // period_ns
            deadline += missed * period_ns
            if stats is not None:
                stats.skipped += missed


def spin_node(node, executor, settings, period_s: Optional[float] = None,
              tick: Optional[Callable[[], None]] = None) -> Optional[dict]:
    """
    Spin a node of the suite with its real-time settings; return the loop statistics or None.

    ``settings`` is a :class:`SpinSettings` (a node's parameter dataclass): they are applied to this thread first
    (:func:`apply_realtime`, :func:`start_idle_poll` on ``cpu``; what was applied is logged, a
    refusal is a warning). With a
    ``tick``, :func:`spin_periodic` calls it every ``period_s`` and the period statistics
    (:class:`LoopStats`) are printed and returned at the end; without, the node just spins
    (:func:`spin_until_shutdown`).
    """
    poller = None
    if settings.idle_poll and tick is None:
        # measured: SCHED_IDLE pollers slowed a lockstep pair (RTF 3.5-3.9 -> 2.3-2.8) — the
        # normal-priority processes around it (launcher, recorder) lose more than the pair wins
        node.get_logger().warning('idle_poll applies to the realtime deadline loop only; '
                                  'ignored')
    elif settings.idle_poll:
        try:
            poller = start_idle_poll(settings.cpu)
            node.get_logger().info(f'idle_poll: CPU {settings.cpu} polls instead of halting '
                                   f'(SCHED_IDLE process {poller.pid})')
        except (OSError, ValueError) as exc:
            node.get_logger().warning(f'real-time setting refused: {exc}')
    stats = LoopStats()
    try:
        if settings.rt_priority or settings.cpu >= 0 or settings.lock_memory:
            applied, failed = apply_realtime(settings.rt_priority, settings.cpu,
                                             settings.lock_memory)
            if applied:
                node.get_logger().info('real-time settings: ' + ', '.join(applied))
            for why in failed:
                node.get_logger().warning(f'real-time setting refused: {why}')
        if tick is None:
            spin_until_shutdown(executor, node.context)
            return None
        spin_periodic(executor, period_s, tick, node.context, busy_wait_s=settings.busy_wait_s,
                      stats=stats)
    finally:
        _stop_process(poller)
        summary = stats.summary()
        if 'period_ms' in summary:
            per, late = summary['period_ms'], summary['late_ms']
            print(f"[{node.get_name()}] loop: {summary['n']} ticks, period p50 "
                  f"{per['p50']:.3f} / p99 {per['p99']:.3f} / max {per['max']:.3f} ms, late "
                  f"p50 {late['p50']:.3f} / p99 {late['p99']:.3f} ms, {summary['skipped']} "
                  'skipped', flush=True)
    return summary


# --------------------------------------------------------------------------------- raw CDR
# The lockstep hot path: rclpy's conversion of a taken message into Python objects costs
# ~40-60 us for a JointState here, reading the few numbers straight from the CDR bytes ~3 us.
# Both readers return None for anything unexpected; callers then use rclpy's deserializer,
# so the fast path can only be faster, never different (tests/ros/test_sim_node.py).
_CDR_LE = b'\x00\x01'
_U32 = struct.Struct('<I')


def _align(pos: int, n: int) -> int:
    """Advance ``pos`` to the next multiple of ``n`` counted from the CDR payload (byte 4)."""
    return pos + (-(pos - 4) % n)


def _doubles(buf, pos: int) -> tuple[tuple[float, ...], int]:
    pos = _align(pos, 4)
    (count,) = _U32.unpack_from(buf, pos)
    pos = _align(pos + 4, 8) if count else pos + 4
    values = struct.unpack_from(f'<{count}d', buf, pos)
    return values, pos + 8 * count


def joint_state_from_cdr(buf) -> Optional[tuple[int, np.ndarray, float]]:
    """
    Return ``(stamp_ns, x, effort_prismatic)`` read from a serialized JointState, or None.

    ``x`` = [q1, q2, q̇1, q̇2] by joint name as :func:`state_from_joint_state`; the effort is
    NaN when the message has none. None for big-endian CDR, other joints, inconsistent
    lengths or a malformed buffer.
    """
    try:
        if bytes(buf[0:2]) != _CDR_LE:
            return None
        sec, nanosec = struct.unpack_from('<iI', buf, 4)
        (n,) = _U32.unpack_from(buf, 12)
        pos = _align(16 + n, 4)                     # past header.frame_id
        (count,) = _U32.unpack_from(buf, pos)
        pos += 4
        names = []
        for _ in range(count):
            (n,) = _U32.unpack_from(buf, pos)
            names.append(bytes(buf[pos + 4:pos + 3 + n]).decode())
            pos = _align(pos + 4 + n, 4)
        position, pos = _doubles(buf, pos)
        velocity, pos = _doubles(buf, pos)
        effort, pos = _doubles(buf, pos)
        if len(position) != count or len(velocity) != count:
            return None
        i1, i2 = names.index(JOINT_NAMES[0]), names.index(JOINT_NAMES[1])
    except (struct.error, ValueError, IndexError, UnicodeDecodeError):
        return None
    x = np.array([position[i1], position[i2], velocity[i1], velocity[i2]], dtype=float)
    tau = effort[i1] if len(effort) == count else math.nan
    return sec * NS_PER_S + nanosec, x, tau


def deserialize_or_none(buf, msg_type):
    """
    rclpy's ``deserialize_message(buf, msg_type)``, or None for a payload that is not one.

    For raw subscriptions: any peer may publish any bytes on a topic, and rclpy raises
    ``RMWError`` for malformed CDR, which in a callback ends the node (issue 16: one
    ``b'\\x00\\x01\\x00'`` killed pr_sim). The caller counts and drops what this refuses.
    """
    try:
        return deserialize_message(bytes(buf), msg_type)
    except Exception:  # noqa: BLE001 - RMWError, TypeError, MemoryError: not a message
        return None


def effort_from_cdr(buf) -> Optional[tuple[Optional[float], str]]:
    """
    Return :func:`effort_from_command`'s ``(tau1, reason)`` for a serialized command, or None.

    Only the usual layout (no ``layout.dim`` entries) is read here; None otherwise.
    """
    try:
        if bytes(buf[0:2]) != _CDR_LE:
            return None
        (dims,) = _U32.unpack_from(buf, 4)
        if dims != 0:
            return None
        values, _ = _doubles(buf, 12)
    except struct.error:
        return None
    if len(values) != 1:
        return None, f'expected 1 value (prismatic_joint effort), got {len(values)}'
    if not math.isfinite(values[0]):
        return None, f'non-finite effort {values[0]!r}'
    return values[0], ''


class _CdrWriter:
    """Little-endian CDR bytes with alignment counted from the payload start (byte 4)."""

    def __init__(self) -> None:
        self.buf = bytearray(b'\x00\x01\x00\x00')

    def align(self, n: int) -> None:
        self.buf += bytes(-(len(self.buf) - 4) % n)

    def u32(self, value: int) -> None:
        self.align(4)
        self.buf += _U32.pack(value)

    def string(self, text: str) -> None:
        data = text.encode() + b'\x00'
        self.u32(len(data))
        self.buf += data


class JointStateCdr:
    """
    Serialized JointState of the robot (:func:`joint_state_msg`'s content) written directly.

    Building a JointState and letting rclpy serialize it costs ~75 us per sample here, this
    ~5 us; ``Publisher.publish`` takes the bytes as they are. The layout is fixed by the
    frame id and the two joint names, so everything but the stamp and the six numbers is a
    template made once.
    """

    def __init__(self, frame_id: str) -> None:
        w = _CdrWriter()
        w.buf += bytes(8)                   # stamp, filled per sample
        w.string(frame_id)
        w.u32(len(JOINT_NAMES))
        for name in JOINT_NAMES:
            w.string(name)
        w.u32(2)
        w.align(8)
        self._head = bytes(w.buf[12:])      # frame_id .. position count + padding
        # position is at an 8-aligned offset and 16 bytes long, so the next sequence count
        # sits 8-aligned too and is followed by 4 bytes of padding
        self._mid = _U32.pack(2) + bytes(4)
        self._stamp = struct.Struct('<iI')
        self._pair = struct.Struct('<dd')

    def __call__(self, x, tau1: float, now_ns: int) -> bytes:
        sec, nanosec = divmod(int(now_ns), NS_PER_S)
        return b''.join((_CDR_LE + b'\x00\x00', self._stamp.pack(sec, nanosec), self._head,
                         self._pair.pack(float(x[0]), float(x[1])), self._mid,
                         self._pair.pack(float(x[2]), float(x[3])), self._mid,
                         self._pair.pack(float(tau1), 0.0)))


_EFFORT_HEAD = b'\x00\x01\x00\x00' + _U32.pack(0) + _U32.pack(0) + _U32.pack(1) + bytes(4)
_DOUBLE = struct.Struct('<d')


def effort_command_cdr(tau1: float) -> bytes:
    """Serialized :func:`effort_command_msg` (``Float64MultiArray(data=[tau1])``), ~1 us."""
    return _EFFORT_HEAD + _DOUBLE.pack(float(tau1))


_CLOCK = struct.Struct('<iI')


def clock_cdr(now_ns: int) -> bytes:
    """Serialized :func:`clock_msg` (``rosgraph_msgs/Clock``)."""
    sec, nanosec = divmod(int(now_ns), NS_PER_S)
    return b'\x00\x01\x00\x00' + _CLOCK.pack(sec, nanosec)
