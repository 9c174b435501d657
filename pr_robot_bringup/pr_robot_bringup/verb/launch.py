"""
``pr-robot launch``: one move through the ROS graph, from one command.

Examples::

    pr-robot launch --case case1 --seed 0 --json
    pr-robot launch --x0 1 -0.785 0 0 --target 0 0.785 --mode realtime --no-record
    pr-robot launch --mode realtime --rt-priority 80 --cpu 1 0 --lock-memory --idle-poll
    pr-robot launch --case case2 --robots 3
    pr-robot launch --case case1 --objective min_time --json --no-record

``launch`` starts ``pr_sim``, ``pr_planner``, ``pr_controller`` (and ``pr_record`` unless
``--no-record``) as separate processes on the user's ``ROS_DOMAIN_ID`` with ``use_sim_time``
(except the planner, which reads no clock), waits until the graph shows every node's endpoints,
sends the ``move_to`` goal (the simulator starts paused and is resumed once the goal is accepted,
so the move starts at t = 0 from x0, like ``pr-robot simulate``), waits for the result and ends
the processes (SIGINT, then SIGKILL by PID). Its ``--json`` summary is the one of ``pr-robot
simulate``, built from the messages the graph carried (joint_states, controller/status, the plan
in the action result), plus ``"wall_s"`` and ``"mode"``. ``--robots N`` runs N
simulator+controller pairs in namespaces ``/r1`` … ``/rN`` against one planner.

Exit codes: 0 every move arrived (reached DONE within its goal tolerance, the controller's
``tolerance.*``: the MoveTo result's error_code SUCCESSFUL); 1 a move missed its tolerance
(GOAL_TOLERANCE_VIOLATED) or failed (planner failure, fault, timeout) or a process died; 2 bad
usage. The summary carries the node's ``error_code`` / ``error_name`` / ``error_string`` and
``arrival`` (the final state and errors at the end of the move, and the tolerances); with
``--json`` the verdict line (code and final errors) also goes to stderr.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
import json
import math
import os
from pathlib import Path
import signal
import sys
import tempfile
import time
from typing import Any, Optional

from pr_robot_bringup.graph import (
    NODES, Graph, check_node_sections, find_executable, logged_counts, logged_topics,
    ready_times, write_params)
from pr_robot_bringup.inputs import bound, check_args, ranged_options
from pr_robot_bringup.move_args import (
    add_move_arguments, check_move_args, check_params_apply, default_duration, params_error,
    resolve_move)
from pr_robot_bringup.progress import LaunchProgress
from pr_robot_bringup.report import arrival_line, human_summary
from pr_robot_bringup.trace import joint_trace, joint_trace_from_cdr, stage_changes
from pr_robot_model.params import CORRECTION_MODES, LOOP_MODES as MODES, OBJECTIVES


#: The launcher's recorder: history depth of its subscriptions (messages; 120 s of a 1 kHz
#: topic) and the longest it may take to write what is still queued when it is stopped (s).
RECORD_QUEUE_DEPTH = 120_000
RECORD_DRAIN_S = 60.0
#: s a recorded launch waits, once everything else is up, for the recorded writers to match
#: every subscription of the launch (the recorder's too); then it starts anyway, saying so
WRITER_MATCH_WAIT_S = 10.0


#: --objective choices: the paper's two-stage method or a direct move (issue 7).


def register(subparsers: Any) -> None:
    """Add ``launch`` to the ``pr-robot`` parser."""
    launch = subparsers.add_parser(
        'launch', help='run one move through the ROS graph (sim, planner, controller)',
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_move_arguments(launch, 'a case of config/cases.yaml (default case1)')
    launch.add_argument('--json', action='store_true', help='print the summary as JSON')
    launch.add_argument('--mode', choices=MODES, default='lockstep',
                        help='lockstep (deterministic, as fast as possible; default) or '
                             'realtime (wall-clock timers)')
    composing = launch.add_mutually_exclusive_group()
    composing.add_argument('--compose', action='store_true',
                           help='lockstep: run pr_sim and pr_controller as nodes of one process '
                                'on one executor (pr_container; the default for lockstep '
                                'with --no-record)')
    composing.add_argument('--separate', action='store_true',
                           help='run pr_sim and pr_controller as separate processes (the '
                                'default for realtime and for a recorded lockstep run)')
    launch.add_argument('--executor', choices=('events', 'single'), default=None,
                        help="executor of pr_sim and pr_controller (default: the config's)")
    launch.add_argument('--rt-priority', type=int, default=None, metavar='P',
                        help='SCHED_FIFO priority 1-99 of pr_sim and pr_controller (all their '
                             "threads; needs root or CAP_SYS_NICE; default: the config's, 0)")
    launch.add_argument('--cpu', type=int, nargs='+', default=None, metavar=('S', 'C'),
                        help='pin pr_sim and pr_controller (all their threads) to CPU S; '
                             'with C too: pr_sim on S, pr_controller on C '
                             "(default: the config's, -1 = no pinning)")
    launch.add_argument('--lock-memory', action='store_true',
                        help='mlockall pr_sim and pr_controller (spin.lock_memory)')
    launch.add_argument('--idle-poll', action='store_true',
                        help='realtime: keep the pinned CPUs from halting (a SCHED_IDLE '
                             'spinner on each, spin.idle_poll; needs --cpu). '
                             'The real-time set-up measured here: --mode realtime '
                             '--rt-priority 80 --cpu 1 0 --lock-memory --idle-poll')
    launch.add_argument('--robots', type=int, default=1, metavar='N',
                        help='N namespaced sim+controller pairs /r1../rN, one planner')
    launch.add_argument('--hold', type=float, metavar='S', default=None,
                        help='hold q1 at q1d for S seconds after tf (default: controller.hold_s)')
    launch.add_argument('--objective', choices=OBJECTIVES, default=None,
                        help="paper_k: the paper's two-stage method (default); min_time / "
                             'min_effort: a direct move from x0 (controller.objective)')
    launch.add_argument('--duration', type=float, metavar='S', default=None,
                        help='direct moves: duration of a min_effort move (default: the '
                             "case's paper.final_s, as pr-robot simulate; else direct."
                             'duration_s), the longest allowed for min_time (default: '
                             'direct.max_duration_s)')
    launch.add_argument('--max-effort', type=float, metavar='N', default=None,
                        help='direct moves: bound on |tau1| (default limits.max_effort_n; with '
                             'none set, min_time needs this)')
    launch.add_argument('--correction', choices=CORRECTION_MODES, default=None,
                        help="stage-2 correction: re-plans of the sech reference or of a direct "
                             "move's spline (correction.mode; "
                             "default: the params file's)")
    launch.add_argument('--latency', type=float, metavar='S', default=None,
                        help='corrected mode: run-ahead correction.latency_s, a re-plan from '
                             'the state at t applied at t + S (default: the params file\'s; '
                             'with --mode realtime, which needs S > 0: '
                             'correction.realtime_latency_s, 0.5 s shipped)')
    rec = launch.add_mutually_exclusive_group()
    rec.add_argument('--record', metavar='PATH',
                     help='record the run to this rosbag2 bag directory (one file if PATH ends '
                          'in .mcap); never overwritten')
    rec.add_argument('--no-record', action='store_true', help='do not record')
    launch.add_argument('--timeout', type=float, default=600.0, metavar='S',
                        help='wall-clock limit of the whole run (default 600 s)')
    launch.add_argument('--log-dir', metavar='DIR',
                        help="keep the nodes' output here (default: a temporary directory)")
    launch.add_argument('--quiet', action='store_true',
                        help='no progress lines (stage changes, plan time, result) on stderr')
    ranged_options(launch, 'robots', 'rt_priority', 'hold', 'duration', 'max_effort', 'latency',
                   'timeout')
    launch.set_defaults(func=run_launch, parser=launch)



class Timeline:
    """
    Wall-clock marks of one launch (s since its start) and the ``timing`` JSON made of them.

    ``timing`` (issue 15): ``processes_s`` (every node process started), ``nodes_ready_s``
    (when each node said it was ready, from its log: imports, parameters, the planner's
    warm-up), ``planner_warmup_s`` (the planner's numba warm-up, its own figure),
    ``discovery_s`` (from the last node ready to the launcher seeing every endpoint matched),
    ``startup_s`` (launch start to the simulators' resume: everything before the move),
    ``move_s`` (= ``move_wall_s``), ``end_s`` (result to simulators paused and the last
    messages in), ``summary_s`` (the launcher's own node torn down and the summary built from
    the trace), ``stop_s`` (the nodes' processes stopped, the recorder last), ``shutdown_s``
    (from the result to the end: ``end_s`` + ``summary_s`` + ``stop_s``), ``total_s``;
    ``awaited_s``: each condition the graph wait found missing, with the last time (s since
    the start) it was still missing — what ``discovery_s`` was spent on.
    """

    def __init__(self) -> None:
        self.t0 = time.perf_counter()
        self.epoch0 = time.time()
        self.at: dict[str, float] = {}
        self.awaited: dict[str, float] = {}

    def mark(self, name: str) -> None:
        self.at[name] = time.perf_counter() - self.t0

    def missing(self, what: str) -> None:
        """The graph wait found ``what`` missing now."""
        self.awaited.pop(what, None)   # re-inserted: the last one missing is the dict's last
        self.awaited[what] = time.perf_counter() - self.t0

    def last_missing(self) -> str:
        """What the graph wait found missing last ('' if nothing yet)."""
        return next(reversed(self.awaited), '')

    def timing(self, ready: dict[str, Any], total_s: float) -> dict[str, Any]:
        at = self.at
        nodes = {k: v for k, v in ready.items() if k.startswith('pr_')}

        def span(a: str, b: str) -> Optional[float]:
            return at[b] - at[a] if a in at and b in at else None
        last_ready = max(nodes.values(), default=None)
        return {
            'processes_s': at.get('processes'), 'nodes_ready_s': nodes,
            'planner_warmup_s': ready.get('planner_warmup_s'),
            'discovery_s': (max(at['ready'] - last_ready, 0.0)
                            if 'ready' in at and last_ready is not None else None),
            'graph_ready_s': at.get('ready'), 'startup_s': at.get('resumed'),
            'move_s': span('resumed', 'result'), 'end_s': span('result', 'drained'),
            'summary_s': span('drained', 'summarised'), 'stop_s': span('summarised', 'stopped'),
            'shutdown_s': (total_s - at['result']) if 'result' in at else None,
            'total_s': total_s,
            'awaited_s': dict(sorted(self.awaited.items(), key=lambda kv: kv[1]))}


@dataclass
class RobotRun:
    """One robot of a launch: its namespace, its move and what the graph told about it."""

    ns: str
    x0: list[float]
    target: list[float]
    states: list = field(default_factory=list)     # JointState messages, in arrival order
    status: list = field(default_factory=list)     # ControllerStatus messages
    goal_handle: Any = None
    result: Any = None                              # MoveTo.Result
    status_code: int = 0
    paused: Any = None                              # the end-of-move pause call

    def topic(self, name: str) -> str:
        return f'{self.ns}/{name}' if self.ns else f'/{name}'


def _wait(executor, predicate, timeout_s: float, graph: Graph, what: str,
          check_s: float = 0.05, missing=None) -> None:
    """Spin until ``predicate()``; check it (and the processes) every ``check_s`` s only,
    since each spin_once runs one callback and the trace arrives at thousands per second.
    ``missing()``, if given, says what was still awaited when the wait timed out."""
    deadline = time.monotonic() + timeout_s
    next_check = 0.0
    while True:
        now = time.monotonic()
        if now >= next_check:
            _raise_if_ending()
            if predicate():
                return
            if graph.dead():
                raise RuntimeError(f'while waiting for {what}: process ended: {graph.dead()}')
            if now > deadline:
                still = f' ({missing()})' if missing is not None and missing() else ''
                raise RuntimeError(f'timed out after {timeout_s:.0f} s waiting for {what}{still}')
            next_check = now + check_s
        executor.spin_once(timeout_sec=0.02)


def _pause(r: RobotRun) -> None:
    """Pause the robot's simulator (its ``pr_sim/pause`` service): the move has ended."""
    from std_srvs.srv import SetBool
    r.paused = r.pause.call_async(SetBool.Request(data=True))


def _has_node(endpoints, name: str) -> bool:
    return any(info.node_name == name for info in endpoints)


#: The signal that asked the launch to end, once one came (SIGINT or SIGTERM).
_ENDING: list[int] = []


def _end_on_signal(signum, frame) -> None:
    """SIGINT / SIGTERM: remember it, then raise (KeyboardInterrupt / SystemExit(143)).

    The raise lands wherever the main thread runs Python next — also inside a subscription
    callback that the events executor calls from C++, which may swallow it (a Ctrl-C once let
    the whole move finish with exit 0). So the remembered signal is raised again by the wait
    loops (:func:`_raise_if_ending`), outside any callback."""
    _ENDING.append(signum)
    _raise_if_ending()


def _raise_if_ending() -> None:
    if _ENDING:
        if _ENDING[0] == signal.SIGINT:
            raise KeyboardInterrupt
        raise SystemExit(143)


def run_launch(args: argparse.Namespace) -> int:
    """``pr-robot launch``: one move (per robot) through the ROS graph; see the module doc."""
    parser = args.parser
    check_args(parser, args)   # every numeric option inside its range (pr_robot_bringup.inputs)
    try:
        case, x0, target = resolve_move(args, default_case='case1')
        check_move_args(args, case, x0, target)
        # every node section as the nodes will read it, before any process starts
        check_params_apply(args.params)
        check_node_sections(args.params, [NODES[k][1] for k in (
            'planner', 'sim', 'controller', *(() if args.no_record else ('record',)))])
    except (ValueError, OSError) as exc:
        parser.error(params_error(args.params, exc) if isinstance(exc, ValueError)
                     and str(exc).startswith('pr_') else str(exc))
    if args.cpu is not None and (len(args.cpu) > 2 or not all(
            -1 <= c < (os.cpu_count() or 1) for c in args.cpu)):
        parser.error(f'--cpu takes one or two CPUs, each -1..{(os.cpu_count() or 1) - 1}')
    if args.idle_poll and (args.mode != 'realtime' or args.cpu is None or min(args.cpu) < 0):
        parser.error('--idle-poll needs --mode realtime and --cpu (the CPUs to keep awake)')
    if args.compose and args.mode != 'lockstep':
        parser.error('--compose is for --mode lockstep (a realtime node runs its own deadline '
                     'loop, in its own process)')
    # composed by default only when nothing is recorded: on 2 CPUs the composed pair can outrun
    # the recorder beside a busy process (a fresh-clone CI run lost 729 of 51,599 joint_states);
    # recording wins over speed unless --compose is asked for
    args.composed = args.mode == 'lockstep' and not args.separate and (
        args.compose or bool(args.no_record))
    for name, value in (('--duration', args.duration), ('--max-effort', args.max_effort)):
        if value is not None and args.objective in (None, 'paper_k'):
            parser.error(f'{name} needs --objective min_time or min_effort')
    # the mode the controller will run: --correction, else the parameters file's (shipped:
    # corrected, issue 13)
    correction_mode = args.correction
    if correction_mode is None:
        from pr_robot_control.correction import load_correction
        try:
            correction_mode = load_correction(args.params).mode
        except (ValueError, FileNotFoundError) as exc:
            parser.error(f'bad parameters file: {exc}')
    if args.latency is not None and correction_mode != 'corrected':
        parser.error('--latency needs --correction corrected')
    if correction_mode == 'corrected' and args.mode == 'realtime' and args.latency is not None \
            and args.latency <= 0.0:   # None: the controller's correction.realtime_latency_s
        parser.error('--correction corrected with --mode realtime needs --latency > 0')
    if args.record and os.path.lexists(args.record):   # before any node starts
        parser.error(f'--record {args.record}: it exists; a bag is never overwritten '
                     '(give another path)')
    try:
        args.duration_s = default_duration(args, case)
        if args.duration_s is not None and args.duration is None:
            bound('duration').check(f'case {case} duration (paper.final_s)', args.duration_s)
    except (ValueError, OSError) as exc:
        parser.error(str(exc))
    wall0 = time.perf_counter()
    args.clock = clock = Timeline()
    # SIGTERM ends the launch like Ctrl-C does (nodes stopped in order, bag finished), exit 143;
    # both are remembered and raised again by the wait loops (_end_on_signal)
    _ENDING.clear()
    signal.signal(signal.SIGTERM, _end_on_signal)
    signal.signal(signal.SIGINT, _end_on_signal)
    with tempfile.TemporaryDirectory(prefix='pr_robot_launch_') as tmp:
        log_dir = Path(args.log_dir) if args.log_dir else Path(tmp)
        log_dir.mkdir(parents=True, exist_ok=True)
        graph = Graph(log_dir)
        graph.record_grace_s = RECORD_DRAIN_S + 10.0   # its drain, then the file's end
        robots = [RobotRun(f'/r{i + 1}' if args.robots > 1 else '', list(x0), list(target))
                  for i in range(args.robots)]
        try:
            code, summaries = _launch(args, case, robots, graph, log_dir)
        except RuntimeError as exc:
            print(f'pr-robot launch: {exc}\n{graph.tail()}', file=sys.stderr)
            graph.stop_all()
            return 1
        except (KeyboardInterrupt, SystemExit) as exc:
            graph.stop_all()   # the nodes run in their own sessions: never leave them behind
            what = 'interrupted' if isinstance(exc, KeyboardInterrupt) else 'terminated'
            print(f'pr-robot launch: {what}; the nodes were stopped'
                  + ('' if args.no_record else ' and the recording finished'), file=sys.stderr)
            return 130 if isinstance(exc, KeyboardInterrupt) else 143
        except BaseException:
            graph.stop_all()   # the nodes run in their own sessions: never leave them behind
            raise
        codes = graph.stop_all()
        clock.mark('stopped')
        bad = {k: v for k, v in codes.items() if v not in (0, -signal.SIGINT)}
        if bad:
            print(f'pr-robot launch: processes exited with {bad}\n{graph.tail()}',
                  file=sys.stderr)
        wall = time.perf_counter() - wall0
        timing = clock.timing(ready_times(log_dir, clock.epoch0), wall)
    _add_record_loss(summaries)
    for s in summaries:
        s['wall_s'] = wall
        s['startup_wall_s'] = timing['startup_s']
        s['shutdown_wall_s'] = timing['shutdown_s']
        s['timing'] = timing
        s['mode'] = args.mode
        s['graph'] = 'composed' if args.composed else 'separate'
    out: Any = summaries[0] if args.robots == 1 else {
        'robots': summaries, 'success': all(s['success'] for s in summaries), 'wall_s': wall,
        'mode': args.mode, 'timing': timing}
    if args.json:
        for s in summaries:   # the verdict, readable (make demo shows it)
            print((s.get('robot') or s['case']) + arrival_line(s), file=sys.stderr)
        sys.stdout.write(json.dumps(out) + '\n')
    else:
        for s in summaries:
            print((s.get('robot') or '') + ' ' + human_summary(s, s.get('reason', '')))
        print(f'wall time {wall:.2f} s ({args.mode})')
    return code if not bad else 1


def _launch(args, case: str, robots: list[RobotRun], graph: Graph, log_dir: Path
            ) -> tuple[int, list[dict]]:
    from pr_robot_msgs.action import MoveTo
    from pr_robot_msgs.msg import ControllerStatus
    from pr_robot_msgs.srv import PlanMove
    from pr_robot_runtime.ros_io import make_executor
    import rclpy
    from rclpy.action import ActionClient
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_srvs.srv import SetBool

    multi = len(robots) > 1
    run_values = {
        'pr_sim': {'sim.mode': args.mode, 'sim.x0': [float(v) for v in robots[0].x0],
                   'sim.start_paused': True},
        'pr_controller': {'node.mode': args.mode, 'node.plan_seed': int(args.seed)},
        'pr_planner': {},
    }
    if args.hold is not None:
        run_values['pr_controller']['controller.hold_s'] = float(args.hold)
    if args.objective is not None:
        run_values['pr_controller']['controller.objective'] = args.objective
        if args.objective != 'paper_k':   # the first plan is direct: warm it before serving
            run_values['pr_planner']['node.warm_up_direct'] = 'first'
    if args.correction is not None:
        run_values['pr_controller']['correction.mode'] = args.correction
    if args.latency is not None:
        run_values['pr_controller']['correction.latency_s'] = float(args.latency)
    if args.executor is not None:
        run_values['pr_sim']['spin.executor'] = args.executor
        run_values['pr_controller']['spin.executor'] = args.executor
    if args.rt_priority is not None:
        run_values['pr_sim']['spin.rt_priority'] = int(args.rt_priority)
        run_values['pr_controller']['spin.rt_priority'] = int(args.rt_priority)
    if args.cpu is not None:
        run_values['pr_sim']['spin.cpu'] = int(args.cpu[0])
        run_values['pr_controller']['spin.cpu'] = int(args.cpu[-1])
    if args.lock_memory:
        run_values['pr_sim']['spin.lock_memory'] = True
        run_values['pr_controller']['spin.lock_memory'] = True
    if args.idle_poll:
        run_values['pr_sim']['spin.idle_poll'] = True
        run_values['pr_controller']['spin.idle_poll'] = True
    params = log_dir / 'params.yaml'
    write_params(params, args.params, run_values)
    common = ['--params-file', str(params), '-p', 'use_sim_time:=true']
    # the planner never reads a clock (plans are stamped from the request); on sim time its
    # SingleThreadedExecutor woke for every /clock: ~75 us of CPU per lockstep step (measured)
    graph.start('planner', *NODES['planner'],
                ['--params-file', str(params), '-p', 'use_sim_time:=false'])
    for r in robots:
        ns = ['-r', f'__ns:={r.ns}'] if r.ns else []
        # many robots: each pair keeps its own sim clock (/rN/clock) and shares one planner
        remap = ['-r', '/clock:=clock', '-r', 'plan_move:=/plan_move'] if multi else []
        tag = r.ns.strip('/') or ''
        if args.composed:   # one process, one executor: pr_container (issue 15)
            graph.start(f'pair{tag}', *NODES['container'], ns + remap + common,
                        node_args=(NODES['sim'][1], NODES['controller'][1]))
        else:
            graph.start(f'sim{tag}', *NODES['sim'], ns + remap + common)
            graph.start(f'controller{tag}', *NODES['controller'], ns + remap + common)
    record_path = None
    if not args.no_record:
        from pr_robot_bag.recorder_node import MATCHED_LINE, SUITE_TOPICS
        from pr_robot_runtime.ros_io import SUBSCRIBERS_LINE
        record_path = args.record or _default_record_path(case)
        if os.path.lexists(record_path):
            raise RuntimeError(f'{record_path} exists; a bag is never overwritten '
                               '(give another --record PATH)')
        per_robot = [t for t in SUITE_TOPICS if t != 'planner/plans']
        topics = [f'{r.ns}/{t}'.lstrip('/') if r.ns else t for r in robots
                  for t in per_robot] + ['/planner/plans']
        rec_args = ['-p', f'output:={record_path}', '-p', f'topics:={json.dumps(topics)}',
                    '-p', f'case:={case}', '-p', f'seed:={int(args.seed)}',
                    # many robots: each has its own sim clock (/rN/clock), so the recorder
                    # logs on the wall clock (every message keeps its sim-time header stamp)
                    '-p', f'use_sim_time:={"false" if multi else "true"}',
                    # the composed lockstep pair can run ahead of the recorder on a loaded
                    # machine (a busy core: 16 % of a case-1 move lost with 10 s of queue and
                    # 3 s of drain): a queue for a whole move, and time to write it at the end
                    '-p', f'qos_depth:={RECORD_QUEUE_DEPTH}', '-p', f'drain_s:={RECORD_DRAIN_S}']
        if args.params:
            rec_args += ['-p', f'params_file:={args.params}']
        if args.mode == 'lockstep':   # one command per sample: the recorder counts what it lost
            rec_args += ['-p', 'lockstep:=true']
        if find_executable(*NODES['record']) is not None:
            graph.start('record', *NODES['record'], rec_args)
        else:
            record_path = None
            print('pr-robot launch: pr_record is not installed; not recording', file=sys.stderr)
    args.clock.mark('processes')

    from rclpy.signals import SignalHandlerOptions
    # no rclpy signal handlers: Ctrl-C is a KeyboardInterrupt here, handled by run_launch
    from pr_robot_bringup.discovery import announcing_often
    with announcing_often():   # its participant only, re-announced every 0.25 s (discovery.py)
        rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node(f'pr_robot_launch_{os.getpid()}')
    executor = make_executor('events')
    executor.add_node(node)
    progress = LaunchProgress(enabled=not args.quiet)   # stage changes, plan, result: stderr
    try:
        trace_qos = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                               reliability=ReliabilityPolicy.RELIABLE)
        planner = node.create_client(PlanMove, '/plan_move')
        for r in robots:
            # raw: keep the CDR bytes, decode after the run (the launcher then costs the
            # lockstep pair almost nothing)
            node.create_subscription(JointState, r.topic('joint_states'), r.states.append,
                                     trace_qos, raw=True)
            node.create_subscription(ControllerStatus, r.topic('controller/status'),
                                     lambda m, r=r: (r.status.append(m),
                                                     progress.status(r.ns, m)), trace_qos)
            r.action = ActionClient(node, MoveTo, r.topic('move_to'))
            r.pause = node.create_client(SetBool, r.topic('pr_sim/pause'))
        deadline_s = 120.0

        waited: dict[str, float] = {}   # when each bounded wait (waiting()) began

        warned: set[str] = set()

        def not_yet(what: str) -> bool:
            args.clock.missing(what)
            return False

        def waiting(key: str, what: str, warning: str) -> bool:
            """A bounded wait: True (still ``what``) for WRITER_MATCH_WAIT_S from its first
            call, then False with ``warning`` printed once (the move starts anyway)."""
            if time.monotonic() - waited.setdefault(key, time.monotonic()) < WRITER_MATCH_WAIT_S:
                args.clock.missing(what)
                return True
            if key not in warned:
                warned.add(key)
                print(f'pr-robot launch: warning: after {WRITER_MATCH_WAIT_S:g} s {warning}; '
                      'starting anyway', file=sys.stderr, flush=True)
            return False

        def ready() -> bool:
            if not planner.service_is_ready():
                return not_yet('the /plan_move service')
            # each plan is published once: the recorder must have re-subscribed planner/plans
            # as transient local (it adapts to the planner's offer), so a late data-level match
            # still delivers the plan and no volatile reader of its is left to double it
            # (a bounded wait too: the recorder adapts to every publisher, as rosbag2 does, so
            # a volatile stranger on /planner/plans keeps it volatile; a parallel test run
            # had one for minutes and the launch waited until its 120 s deadline)
            if record_path is not None and not any(
                    i.node_name == 'pr_record'
                    and i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                    for i in node.get_subscriptions_info_by_topic('/planner/plans')):
                others = sorted({i.node_name for i in node.get_publishers_info_by_topic(
                    '/planner/plans') if i.qos_profile.durability
                    != DurabilityPolicy.TRANSIENT_LOCAL})
                if waiting('latched', "pr_record's transient-local /planner/plans subscription",
                           "pr_record's /planner/plans subscription is not transient local "
                           f'(publishers that are not: {", ".join(others) or "none seen"}; a '
                           'plan sent before the recorder matched the planner would be '
                           'missing from the bag)'):
                    return False
            for r in robots:
                if not (r.action.server_is_ready() and r.pause.service_is_ready()):
                    return not_yet(f"{r.topic('move_to')} or {r.topic('pr_sim/pause')}")
                js = node.get_publishers_info_by_topic(r.topic('joint_states'))
                cmd = node.get_publishers_info_by_topic(r.topic('effort_controller/commands'))
                subs = node.get_subscriptions_info_by_topic(r.topic('joint_states'))
                if not (_has_node(js, 'pr_sim') and _has_node(cmd, 'pr_controller')
                        and _has_node(subs, 'pr_controller')
                        and (record_path is None or _has_node(subs, 'pr_record'))):
                    return not_yet(f"the endpoints of {r.topic('joint_states')} and "
                                   f"{r.topic('effort_controller/commands')}")
                if not _has_node(subs, node.get_name()):
                    return not_yet(f"the launcher's {r.topic('joint_states')} subscription")
            # the recorder itself must have matched every recorded publisher: the launcher's
            # view of the graph is not the recorder's, and a command published before the
            # recorder matched the controller is lost to the bag (a loaded CI run: the first
            # 0.35 s of commands, 359 messages, issue 14.1)
            if record_path is not None:
                matched = logged_topics(graph.log_dir / 'record.log', MATCHED_LINE)
                unmatched = [r.topic(t) for r in robots for t in per_robot
                             if r.topic(t) not in matched]
                if unmatched:
                    return not_yet("pr_record's match of " + ' '.join(unmatched))
                # ... and every recorded writer must have matched the subscriptions the
                # launcher sees, the recorder's among them: DDS matches the two sides apart
                # (a CI run lost the first 0.55 s of commands after the recorder had matched)
                # (only the launch's own nodes are counted: a stranger's subscription, e.g. a
                # dead process's not yet expired or one with an incompatible QoS, may never
                # match; a CI run waited for one until the deadline)
                counts = logged_counts(graph.log_dir, SUBSCRIBERS_LINE)
                ours = {'pr_record', 'pr_controller', 'pr_sim', node.get_name()}
                short = []
                for r in robots:
                    for t in per_robot:
                        subs = [i for i in node.get_subscriptions_info_by_topic(r.topic(t))
                                if i.node_name in ours]
                        if not _has_node(subs, 'pr_record') or counts.get(r.topic(t), -1) < len(
                                subs):
                            short.append(r.topic(t))
                # a bounded wait: then the move starts and the bag counts any loss
                if short and waiting('writers', 'the recorded writers of ' + ' '.join(short),
                                     f'the recorded writers of {", ".join(short)} have not '
                                     'matched every subscription (the bag counts what it '
                                     'misses)'):
                    return False
            return True

        _wait(executor, ready, deadline_s, graph, 'the graph to come up',
              missing=args.clock.last_missing)
        args.clock.mark('ready')
        run_deadline = time.monotonic() + args.timeout
        for r in robots:
            goal = MoveTo.Goal(q1_target=float(r.target[0]), q2_target=float(r.target[1]))
            goal.options.seed = int(args.seed)
            if args.objective is not None:
                from pr_robot_planner.ros_objectives import OBJECTIVE_CODES
                goal.options.objective = OBJECTIVE_CODES[args.objective]
            if args.duration_s is not None:
                goal.options.duration_s = float(args.duration_s)
            if args.max_effort is not None:
                goal.options.max_effort_n = float(args.max_effort)
            r.goal_future = r.action.send_goal_async(goal)
        _wait(executor, lambda: all(r.goal_future.done() for r in robots), 30.0, graph,
              'the move_to goals to be accepted')
        for r in robots:
            r.goal_handle = r.goal_future.result()
            if not r.goal_handle.accepted:
                raise RuntimeError(f'{r.ns or "/"}move_to goal rejected')
            r.result_future = r.goal_handle.get_result_async()
            # the move is over when its result comes: pause that simulator at once, so sim
            # time (and the recording) stops at the end of the move, not seconds later
            r.result_future.add_done_callback(lambda _f, r=r: _pause(r))
            r.result_future.add_done_callback(
                lambda f, r=r: progress.result(r.ns, f.result().result if f.result() else None))
        # the goals are in: start time (the sims start paused, so the move begins at t = 0)
        resumes = [r.pause.call_async(SetBool.Request(data=False)) for r in robots]
        move_wall0 = time.perf_counter()
        args.clock.mark('resumed')
        _wait(executor, lambda: all(f.done() for f in resumes), 30.0, graph,
              'the simulators to resume')
        _wait(executor, lambda: all(r.result_future.done() for r in robots),
              max(run_deadline - time.monotonic(), 1.0), graph, 'the moves to finish')
        move_wall = time.perf_counter() - move_wall0
        args.clock.mark('result')
        for r in robots:
            wrapped = r.result_future.result()
            r.result, r.status_code = wrapped.result, wrapped.status
        _wait(executor, lambda: all(r.paused is not None and r.paused.done() for r in robots),
              30.0, graph, 'the simulators to pause at the end of the move')
        # let the last samples and status messages in flight arrive: until every robot's
        # last status shows its move over (the DONE / FAILED / SAFE / IDLE line, published
        # on the change, may still be queued behind samples) and none came for 0.1 s (a
        # queue being worked through keeps it going); at most 5 s
        over = (ControllerStatus.STAGE_IDLE, ControllerStatus.STAGE_DONE,
                ControllerStatus.STAGE_FAILED, ControllerStatus.STAGE_SAFE)
        drain_until = time.monotonic() + 5.0
        seen, quiet_since = -1, time.monotonic()
        while time.monotonic() < drain_until:
            _raise_if_ending()
            count = sum(len(r.states) + len(r.status) for r in robots)
            if count != seen:
                seen, quiet_since = count, time.monotonic()
            elif time.monotonic() - quiet_since >= 0.1 and all(
                    r.status and int(r.status[-1].stage) in over for r in robots):
                break
            executor.spin_once(timeout_sec=0.02)
        args.clock.mark('drained')
        graph.interrupt_nodes()   # the move is over: they stop while the summary is built
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()

    from pr_robot_control.laws import load_gains
    from pr_robot_model.params import load_robot
    robot = load_robot(args.params)
    gains = load_gains(args.params)
    hold_s = args.hold if args.hold is not None else gains.hold_s
    summaries = []
    for r in robots:
        # the raw samples (CDR bytes), read without deserializing them (joint_trace_from_cdr)
        s = summary_from_graph(case, r.x0, r.target, args.seed, r.states, r.status, r.result,
                               robot, hold_s, objective=args.objective)
        s['move_wall_s'] = move_wall  # wall time from the simulators' resume to the results
        if r.ns:
            s['robot'] = r.ns
        if record_path is not None:
            s['record'] = str(record_path)
        summaries.append(s)
    code = 0 if all(s['success'] for s in summaries) else 1
    args.clock.mark('summarised')
    return code, summaries


def _add_record_loss(summaries: list[dict[str, Any]]) -> None:
    """
    Once the recorder has finished: ``record_loss`` of each robot's summary from the bag's own
    loss accounting (:mod:`pr_robot_bag.loss`; ``{'lost': {topic: n}, 'total', 'method'}``,
    that robot's topics only; None if the bag has none), and one stderr line per robot whose
    recording lost messages.
    """
    from pr_robot_bag.bag import BagError

    from pr_robot_bag import info as bag_info
    from pr_robot_bag import loss as bag_loss

    cache: dict[str, Any] = {}
    for s in summaries:
        path = s.get('record')
        if not path:
            continue
        if path not in cache:
            try:
                cache[path] = bag_loss.bag_loss(bag_info.bag_info(path))
            except (BagError, OSError) as exc:
                cache[path] = {'lost': {}, 'total': None, 'method': '',
                               'error': f'cannot read the recording: {exc}'}
        loss = cache[path]
        if loss is None:
            s['record_loss'] = None
            continue
        ns = s.get('robot', '')
        mine = {t: n for t, n in loss['lost'].items()
                if not ns or t.startswith(ns + '/')}
        s['record_loss'] = {'lost': mine, 'total': sum(mine.values())
                            if loss['total'] is not None else None,
                            'method': loss['method'], **({'error': loss['error']}
                                                        if 'error' in loss else {})}
        if 'error' in loss:
            print(f'pr-robot launch: {path}: {loss["error"]}', file=sys.stderr)
        elif mine:
            what = ', '.join(f'{n} on {t}' for t, n in sorted(mine.items()))
            print(f'pr-robot launch: the recording {path} lost {sum(mine.values())} messages: '
                  f'{what} (counted by lockstep pairing)', file=sys.stderr)


def _default_record_path(case: str) -> str:
    """``runs/<UTC timestamp>_<case>``: a rosbag2 bag directory."""
    stamp = time.strftime('%Y%m%d_%H%M%S', time.gmtime())
    return f'runs/{stamp}_{case}'


def summary_from_graph(case: str, x0, target, seed: int, states: list, status: list,
                       result: Any, robot: Any, hold_s: float,
                       objective: Optional[str] = None) -> dict[str, Any]:
    """
    Return the ``pr-robot simulate`` summary of a move, built from the graph's messages.

    ``states`` are the joint_states samples, messages or their CDR bytes (re-sent copies are
    dropped by stamp), ``status``
    the controller/status messages (published on every stage change, stamped with the sample
    at which the stage began), ``result`` the MoveTo result (its plan is the one tracked).
    The samples, their forces (the effort of sample k+1 is the force held over [t_k, t_k+1])
    and the stages go into :class:`pr_robot_control.offline.SimResult`, whose ``summary()``
    makes the JSON, so both commands report the same quantities the same way.

    ``success``, ``error_code``, ``error_name``, ``error_string`` and ``arrival`` are the
    controller node's verdict (the MoveTo result: its final_state at the end of the move,
    judged against its goal_tolerance), not re-judged here; no result is a FAULT.

    ``final`` is the state at tf. The simulator steps on a fixed grid and tf falls between two
    samples; like ``pr-robot simulate`` (which shortens that one step), the state at tf is
    the last sample before tf advanced by the core's ``rk4_step`` over the remaining
    tf - t_k (< dt) with the force the controller held over that step.
    ``final.source`` says whether that was needed ('substep') or a sample fell on tf.

    ``objective`` ('paper_k', 'min_time', 'min_effort'; default: the one the tracked plan
    names, else 'paper_k') goes into the summary with ``duration_s``, ``effort_n2s`` and
    ``peak_force_n`` of the executed move, as ``pr-robot simulate --objective`` reports them
    (:meth:`~pr_robot_control.offline.SimResult.maneuver`).
    """
    import numpy as np
    from pr_robot_control.offline import SimResult
    from pr_robot_control.outcome import ErrorCode, Outcome
    from pr_robot_control.stages import TIME_EPS_S, Stage
    from pr_robot_model.params import GoalTolerance
    from pr_robot_model.dynamics import rk4_step
    from pr_robot_planner.ros_objectives import OBJECTIVE_NAMES
    from pr_robot_runtime.ros_io import stamp_ns

    try:
        raw = bool(states) and isinstance(states[0], (bytes, bytearray, memoryview))
        trace = joint_trace_from_cdr(states) if raw else joint_trace(states)
    except ValueError:
        raise RuntimeError('no joint_states received') from None
    keys = trace.t_ns
    t = keys * 1e-9
    x = trace.x
    tau = trace.applied_force()
    steps = np.diff(keys)
    step_ns = int(np.median(steps)) if steps.size else 0
    dt = step_ns * 1e-9
    complete = bool(steps.size == 0 or np.all(steps == step_ns))

    changes = stage_changes(status, [stamp_ns(m.header.stamp) for m in status])
    stage_times: dict[Stage, float] = {}
    for ns, st, _ in changes:
        stage_times.setdefault(Stage(st), ns * 1e-9)
    stage = np.zeros(len(keys), dtype=int)
    j, current = 0, Stage.IDLE
    for i, k in enumerate(keys):
        while j < len(changes) and changes[j][0] <= k:
            current = Stage(changes[j][1])
            j += 1
        stage[i] = int(current)
    final_stage = Stage(changes[-1][1]) if changes else Stage.IDLE
    # times from the start of the move (stage 1), as pr-robot simulate counts them
    # (a direct move has no stage 1: it starts with AWAIT_PLAN)
    t_move = stage_times.get(Stage.STAGE1, stage_times.get(Stage.AWAIT_PLAN, 0.0))
    if t_move != 0.0:
        t = t - t_move
        stage_times = {st: ts - t_move for st, ts in stage_times.items()}
    plan = result.plan if result is not None else None
    if objective is None:
        objective = OBJECTIVE_NAMES.get(int(plan.objective), 'paper_k') if plan is not None \
            else 'paper_k'
    source = None
    if plan is not None and plan.success and Stage.STAGE2 in stage_times:
        tf_abs = stage_times[Stage.STAGE2] + float(plan.tf)
        k = int(np.searchsorted(t, tf_abs + TIME_EPS_S, side='right')) - 1
        if k >= 0 and abs(t[k] - tf_abs) <= TIME_EPS_S:
            source = 'sample'
        elif 0 <= k < len(t) - 1:
            x_tf = rk4_step(x[k], t[k], tf_abs - t[k], float(tau[k]), robot)
            t = np.insert(t, k + 1, tf_abs)
            x = np.insert(x, k + 1, x_tf, axis=0)
            tau = np.insert(tau, k + 1, tau[k])
            stage = np.insert(stage, k + 1, int(Stage.HOLD))
            source = 'substep'
    # the verdict is the controller node's (its MoveTo result, judged at the end of the move
    # against the goal's tolerance), with the state it judged; no result: a FAULT
    if result is not None:
        given = Outcome(ErrorCode(int(result.error_code)), result.error_string)
        end_t = stage_times.get(final_stage, float(t[-1]) if len(t) else math.nan)
        end = (end_t, [float(v) for v in result.final_state])
        tolerance = GoalTolerance(*[float(v) for v in result.goal_tolerance])
    else:
        given, end, tolerance = Outcome(ErrorCode.FAULT, 'no result'), None, None
    run = SimResult(
        case=case, x0=[float(v) for v in x0], target=[float(v) for v in target], seed=seed,
        t=t, x=x, tau1=tau, stage=stage, plan=plan if plan is not None and plan.success
        else None, stage_times=stage_times, final_stage=final_stage,
        reason=result.reason if result is not None else 'no result',
        q2_goal=float(result.q2_goal) if result is not None else math.nan, hold_s=hold_s,
        control_period=dt, dt=dt, objective=objective, tolerance=tolerance,
        given_outcome=given, given_end=end)
    summary = run.summary()
    summary['final']['source'] = source
    summary['reason'] = run.reason
    expected = int(round((keys[-1] - keys[0]) / step_ns)) + 1 if step_ns else len(keys)
    summary['trace'] = {'samples': len(keys), 'missing': expected - len(keys), 'dt_s': dt,
                        'complete': complete}
    return summary
