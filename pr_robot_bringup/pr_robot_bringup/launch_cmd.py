"""
``pr-robot run``, ``pr-robot launch`` and ``pr-robot plan``: the ROS graph from one command.

Examples::

    pr-robot run pr_robot_sim pr_sim --ros-args --params-file config/pr_robot.yaml
    pr-robot launch --case case1 --seed 0 --json
    pr-robot launch --x0 1 -0.785 0 0 --target 0 0.785 --mode realtime --no-record
    pr-robot launch --mode realtime --rt-priority 80 --cpu 1 0 --lock-memory --idle-poll
    pr-robot launch --case case2 --robots 3
    pr-robot plan --state -0.3 0.11 0 0.017 --target -0.3 0.3 --seed 1 --json
    pr-robot launch --case case1 --objective min_time --json --no-record
    pr-robot plan --state 0 0.5 0 0 --target 0.3 1.2 --objective min_effort --duration 20

``launch`` starts ``pr_sim``, ``pr_planner``, ``pr_controller`` (and ``pr_record`` unless
``--no-record``) as separate processes on the user's ``ROS_DOMAIN_ID`` with ``use_sim_time``
(except the planner, which reads no clock), waits until the graph shows every node's endpoints,
sends the ``move_to`` goal (the simulator starts paused and is resumed once the goal is accepted,
so the move starts at t = 0 from x0, like ``pr-robot simulate``), waits for the result and ends
the processes (SIGINT, then SIGKILL by PID). Its ``--json`` summary is the one of ``pr-robot
simulate``, built from the messages the graph carried (joint_states, controller/status, the plan
in the action result), plus ``"wall_s"`` and ``"mode"``. ``--robots N`` runs N
simulator+controller pairs in namespaces ``/r1`` … ``/rN`` against one planner.

Exit codes: 0 every move reached DONE; 1 a move failed (planner failure, fault, timeout) or a
process died; 2 bad usage; for ``plan``: 0 success, 1 failure response, 2 no planner answered.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
import json
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time
from typing import Any, Optional

#: (package, console script, node name) of the graph's processes.
NODES = {'sim': ('pr_robot_sim', 'pr_sim'), 'planner': ('pr_robot_planner', 'pr_planner'),
         'controller': ('pr_robot_control', 'pr_controller'),
         'record': ('pr_robot_bag', 'pr_record')}
MODES = ('lockstep', 'realtime')
#: s, --correction corrected --mode realtime: default run-ahead of the re-plans (above every
#: re-plan's wall time measured in bench/README.md, 318 ms; docs/robustness.md)
REALTIME_LATENCY_S = 0.5
#: --objective choices: the paper's two-stage method or a direct move (issue 7).
OBJECTIVES = ('paper_k', 'min_time', 'min_effort')


def register(subparsers: Any) -> None:
    """Add ``run``, ``launch`` and ``plan`` to the ``pr-robot`` parser."""
    run = subparsers.add_parser('run', help='run a node of the suite, like ros2 run',
                                description='pr-robot run <package> <executable> [args...]')
    run.add_argument('package')
    run.add_argument('executable')
    run.add_argument('args', nargs=argparse.REMAINDER,
                     help='passed on unchanged (e.g. --ros-args -p name:=value)')
    run.set_defaults(func=run_node, parser=run)

    launch = subparsers.add_parser(
        'launch', help='run one move through the ROS graph (sim, planner, controller)',
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    where = launch.add_mutually_exclusive_group()
    where.add_argument('--case', help='a case of config/cases.yaml (default case1)')
    where.add_argument('--x0', nargs=4, type=float, metavar=('Q1', 'Q2', 'DQ1', 'DQ2'),
                       help='initial state (m, rad, m/s, rad/s); needs --target')
    launch.add_argument('--target', nargs=2, type=float, metavar=('Q1D', 'Q2D'),
                        help='target (m, rad); with --x0 (or to override a case target)')
    launch.add_argument('--seed', type=int, default=0, help='planner seed (default 0)')
    launch.add_argument('--json', action='store_true', help='print the summary as JSON')
    launch.add_argument('--mode', choices=MODES, default='lockstep',
                        help='lockstep (deterministic, as fast as possible; default) or '
                             'realtime (wall-clock timers)')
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
                        help='mlockall pr_sim and pr_controller (sim.lock_memory, '
                             'node.lock_memory)')
    launch.add_argument('--idle-poll', action='store_true',
                        help='realtime: keep the pinned CPUs from halting (a SCHED_IDLE '
                             'spinner on each, sim.idle_poll / node.idle_poll; needs --cpu). '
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
                        help='direct moves: bound on |tau1| (default direct.max_effort_n)')
    launch.add_argument('--correction', choices=('paper', 'corrected'), default=None,
                        help="stage-2 correction of the paper's method (correction.mode; "
                             "default: the params file's)")
    launch.add_argument('--latency', type=float, metavar='S', default=None,
                        help='corrected mode: run-ahead correction.latency_s, a re-plan from '
                             'the state at t applied at t + S (default: the params file\'s; '
                             f'with --mode realtime, which needs S > 0, {REALTIME_LATENCY_S} s)')
    rec = launch.add_mutually_exclusive_group()
    rec.add_argument('--record', metavar='PATH', help='record the run to this .mcap file')
    rec.add_argument('--no-record', action='store_true', help='do not record')
    launch.add_argument('--params', metavar='FILE',
                        help='parameters file (default: config/pr_robot.yaml)')
    launch.add_argument('--cases', metavar='FILE', help='cases file (default: config/cases.yaml)')
    launch.add_argument('--timeout', type=float, default=600.0, metavar='S',
                        help='wall-clock limit of the whole run (default 600 s)')
    launch.add_argument('--log-dir', metavar='DIR',
                        help="keep the nodes' output here (default: a temporary directory)")
    launch.set_defaults(func=run_launch, parser=launch)

    plan = subparsers.add_parser(
        'plan', help='call the running planner (PlanMove), like ros2 service call',
        description='Exit 0 on a successful plan, 1 on a failure response, 2 if no planner '
                    'answers.')
    plan.add_argument('--state', nargs=4, type=float, required=True,
                      metavar=('Q1', 'Q2', 'DQ1', 'DQ2'), help='measured state')
    plan.add_argument('--target', nargs=2, type=float, required=True, metavar=('Q1D', 'Q2D'))
    plan.add_argument('--seed', type=int, default=-1, help="DE seed (default: the planner's)")
    plan.add_argument('--objective', choices=OBJECTIVES, default=None,
                      help="objective (default: the planner's node.objective, paper_k)")
    plan.add_argument('--duration', type=float, metavar='S', default=0.0,
                      help='direct objectives: PlanOptions.duration_s (0: configured)')
    plan.add_argument('--max-effort', type=float, metavar='N', default=0.0,
                      help='direct objectives: bound on |tau1| (0: configured)')
    plan.add_argument('--service', default='/plan_move', help='service name (/plan_move)')
    plan.add_argument('--wait', type=float, default=30.0, metavar='S',
                      help='seconds to wait for the service and the answer (default 30; a '
                           'direct plan may use its whole direct.time_budget_s, 10 s)')
    plan.add_argument('--json', action='store_true', help='print the response as JSON')
    plan.set_defaults(func=run_plan, parser=plan)


# ================================================================================= run
def find_executable(package: str, executable: str) -> Optional[Path]:
    """
    Return the console script ``executable`` of ``package``, or None.

    Looked up like ``ros2 run``: ``<prefix>/lib/<package>/<executable>`` for every prefix of
    ``AMENT_PREFIX_PATH`` (colcon installs), then the ``console_scripts`` entry points of the
    installed distribution ``package`` next to this interpreter (pip / venv installs).
    """
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            cand = Path(prefix) / 'lib' / package / executable
            if cand.is_file() and os.access(cand, os.X_OK):
                return cand
    from importlib.metadata import PackageNotFoundError, distribution
    try:
        dist = distribution(package)
    except PackageNotFoundError:
        return None
    if executable not in {ep.name for ep in dist.entry_points if ep.group == 'console_scripts'}:
        return None
    cand = Path(sys.executable).parent / executable
    return cand if cand.is_file() else None


def run_node(args: argparse.Namespace) -> int:
    """``pr-robot run``: replace this process by the node's console script."""
    path = find_executable(args.package, args.executable)
    if path is None:
        args.parser.error(f'no executable {args.executable!r} in package {args.package!r}')
    os.execv(str(path), [str(path), *args.args])
    return 2  # not reached


# ================================================================================= plan
def run_plan(args: argparse.Namespace) -> int:
    """``pr-robot plan``: one PlanMove call; print the response (``--json``: one object)."""
    from pr_robot_msgs.srv import PlanMove
    from pr_robot_planner.ros_io import response_dict
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    values = list(args.state) + list(args.target)
    rclpy.init(args=[])
    node = rclpy.create_node(f'pr_robot_plan_{os.getpid()}')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        client = node.create_client(PlanMove, args.service)
        if not client.wait_for_service(timeout_sec=args.wait):
            print(f'pr-robot plan: no planner answers on {args.service}', file=sys.stderr)
            return 2
        req = PlanMove.Request()
        req.stamp = node.get_clock().now().to_msg()
        req.state = values[:4]
        req.q1_target, req.q2_target = values[4], values[5]
        req.options.seed = args.seed
        if args.objective is not None:
            from pr_robot_planner.ros_io import OBJECTIVE_CODES
            req.options.objective = OBJECTIVE_CODES[args.objective]
        req.options.duration_s = float(args.duration)
        req.options.max_effort_n = float(args.max_effort)
        future = client.call_async(req)
        executor.spin_until_future_complete(future, timeout_sec=args.wait)
        if not future.done() or future.result() is None:
            print(f'pr-robot plan: no answer from {args.service} within {args.wait} s',
                  file=sys.stderr)
            return 2
        resp = future.result()
        out = response_dict(resp)
        if args.json:
            sys.stdout.write(json.dumps(out) + '\n')
        else:
            for key, value in out.items():
                print(f'{key}: {value}')
        return 0 if resp.success else 1
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


# ================================================================================= launch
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

    def topic(self, name: str) -> str:
        return f'{self.ns}/{name}' if self.ns else f'/{name}'


def _nest(flat: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in flat.items():
        node = out
        parts = key.split('.')
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value
    return out


def write_params(path: Path, params_file: Optional[str], per_node: dict[str, dict]) -> None:
    """
    Write the run's parameters file: every node's config section plus the run's values.

    Sections are keyed ``/**/<node>`` so they also reach namespaced nodes (``/r1/pr_sim``),
    which a plain ``pr_sim:`` key does not; the run's values are written into the same
    sections, because a node section beats a plain ``-p`` override.
    """
    from pr_robot_model.params import load_section
    import yaml
    doc = {}
    for node, values in per_node.items():
        flat = dict(load_section(node, params_file))
        flat.update(values)
        doc[f'/**/{node}'] = {'ros__parameters': _nest(flat)}
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding='utf-8')


class Graph:
    """The launched processes: started with ``start``, ended by PID with ``stop_all``."""

    def __init__(self, log_dir: Path):
        self.log_dir = log_dir
        self.procs: list[tuple[str, subprocess.Popen]] = []

    def start(self, name: str, package: str, exe: str, ros_args: list[str]) -> None:
        path = find_executable(package, exe)
        if path is None:
            raise RuntimeError(f'{exe} of {package} is not installed')
        log = open(self.log_dir / f'{name}.log', 'wb')
        proc = subprocess.Popen([str(path), '--ros-args', *ros_args], stdin=subprocess.DEVNULL,
                                stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        log.close()
        self.procs.append((name, proc))

    def dead(self) -> list[str]:
        return [f'{name} (exit {p.returncode})' for name, p in self.procs
                if p.poll() is not None]

    def stop_all(self, grace_s: float = 10.0) -> dict[str, int]:
        """End every process by PID: SIGINT (the recorder last, so it sees everything), then
        SIGKILL for any still running after ``grace_s``; return name -> exit code."""
        codes = {}
        nodes = [np for np in self.procs if np[0] != 'record']
        record = [np for np in self.procs if np[0] == 'record']
        for batch in (nodes, record):
            for _, proc in batch:
                if proc.poll() is None:
                    proc.send_signal(signal.SIGINT)
            deadline = time.monotonic() + grace_s
            for name, proc in batch:
                try:
                    proc.wait(timeout=max(deadline - time.monotonic(), 0.1))
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
                codes[name] = proc.returncode
        return codes

    def tail(self, lines: int = 12) -> str:
        out = []
        for name, _ in self.procs:
            text = (self.log_dir / f'{name}.log').read_text(errors='replace').splitlines()
            out.append(f'--- {name}:\n' + '\n'.join(text[-lines:]))
        return '\n'.join(out)


def _resolve_move(args) -> tuple[str, list[float], list[float]]:
    from pr_robot_bringup.simulate_cmd import _resolve_move as resolve
    if args.case is None and args.x0 is None:
        args.case = 'case1'
    return resolve(args)


def _wait(executor, predicate, timeout_s: float, graph: Graph, what: str,
          check_s: float = 0.05) -> None:
    """Spin until ``predicate()``; check it (and the processes) every ``check_s`` s only,
    since each spin_once runs one callback and the trace arrives at thousands per second."""
    deadline = time.monotonic() + timeout_s
    next_check = 0.0
    while True:
        now = time.monotonic()
        if now >= next_check:
            if predicate():
                return
            if graph.dead():
                raise RuntimeError(f'while waiting for {what}: process ended: {graph.dead()}')
            if now > deadline:
                raise RuntimeError(f'timed out after {timeout_s:.0f} s waiting for {what}')
            next_check = now + check_s
        executor.spin_once(timeout_sec=0.02)


def _has_node(endpoints, name: str) -> bool:
    return any(info.node_name == name for info in endpoints)


def run_launch(args: argparse.Namespace) -> int:
    """``pr-robot launch``: one move (per robot) through the ROS graph; see the module doc."""
    parser = args.parser
    try:
        case, x0, target = _resolve_move(args)
    except (ValueError, FileNotFoundError) as exc:
        parser.error(str(exc))
    if not all(math.isfinite(v) for v in list(x0) + list(target)):
        parser.error('x0 and target must be finite numbers')
    if not 1 <= args.robots <= 16:
        parser.error('--robots must be 1..16')
    if args.rt_priority is not None and not 0 <= args.rt_priority <= 99:
        parser.error('--rt-priority must be 0..99')
    if args.cpu is not None and (len(args.cpu) > 2 or not all(
            -1 <= c < (os.cpu_count() or 1) for c in args.cpu)):
        parser.error(f'--cpu takes one or two CPUs, each -1..{(os.cpu_count() or 1) - 1}')
    if args.idle_poll and (args.mode != 'realtime' or args.cpu is None or min(args.cpu) < 0):
        parser.error('--idle-poll needs --mode realtime and --cpu (the CPUs to keep awake)')
    if args.hold is not None and not (math.isfinite(args.hold) and args.hold >= 0.0):
        parser.error('--hold must be >= 0')
    for name, value in (('--duration', args.duration), ('--max-effort', args.max_effort)):
        if value is not None and not (math.isfinite(value) and value > 0.0):
            parser.error(f'{name} must be > 0')
        if value is not None and args.objective in (None, 'paper_k'):
            parser.error(f'{name} needs --objective min_time or min_effort')
    if args.correction == 'corrected' and args.objective not in (None, 'paper_k'):
        parser.error("--correction corrected applies to the paper's method (paper_k) only")
    if args.latency is not None and not (math.isfinite(args.latency)
                                         and 0.0 <= args.latency <= 10.0):
        parser.error('--latency must be 0..10 s')
    if args.latency is not None and args.correction != 'corrected':
        parser.error('--latency needs --correction corrected')
    if args.correction == 'corrected' and args.mode == 'realtime':
        if args.latency is None:
            args.latency = REALTIME_LATENCY_S   # re-plans run ahead in the controller's worker
        elif args.latency <= 0.0:
            parser.error('--correction corrected with --mode realtime needs --latency > 0')
    args.duration_s = _move_duration(args, case)
    wall0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix='pr_robot_launch_') as tmp:
        log_dir = Path(args.log_dir) if args.log_dir else Path(tmp)
        log_dir.mkdir(parents=True, exist_ok=True)
        graph = Graph(log_dir)
        robots = [RobotRun(f'/r{i + 1}' if args.robots > 1 else '', list(x0), list(target))
                  for i in range(args.robots)]
        try:
            code, summaries = _launch(args, case, robots, graph, log_dir)
        except RuntimeError as exc:
            print(f'pr-robot launch: {exc}\n{graph.tail()}', file=sys.stderr)
            graph.stop_all()
            return 1
        except BaseException:
            graph.stop_all()   # the nodes run in their own sessions: never leave them behind
            raise
        codes = graph.stop_all()
        bad = {k: v for k, v in codes.items() if v not in (0, -signal.SIGINT)}
        if bad:
            print(f'pr-robot launch: processes exited with {bad}\n{graph.tail()}',
                  file=sys.stderr)
        wall = time.perf_counter() - wall0
    for s in summaries:
        s['wall_s'] = wall
        s['mode'] = args.mode
    out: Any = summaries[0] if args.robots == 1 else {
        'robots': summaries, 'success': all(s['success'] for s in summaries), 'wall_s': wall,
        'mode': args.mode}
    if args.json:
        sys.stdout.write(json.dumps(out) + '\n')
    else:
        from pr_robot_bringup.simulate_cmd import _human
        for s in summaries:
            print((s.get('robot') or '') + ' ' + _human(s, s.get('reason', '')))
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
    if args.correction is not None:
        run_values['pr_controller']['correction.mode'] = args.correction
    if args.latency is not None:
        run_values['pr_controller']['correction.latency_s'] = float(args.latency)
    if args.executor is not None:
        run_values['pr_sim']['sim.executor'] = args.executor
        run_values['pr_controller']['node.executor'] = args.executor
    if args.rt_priority is not None:
        run_values['pr_sim']['sim.rt_priority'] = int(args.rt_priority)
        run_values['pr_controller']['node.rt_priority'] = int(args.rt_priority)
    if args.cpu is not None:
        run_values['pr_sim']['sim.cpu'] = int(args.cpu[0])
        run_values['pr_controller']['node.cpu'] = int(args.cpu[-1])
    if args.lock_memory:
        run_values['pr_sim']['sim.lock_memory'] = True
        run_values['pr_controller']['node.lock_memory'] = True
    if args.idle_poll:
        run_values['pr_sim']['sim.idle_poll'] = True
        run_values['pr_controller']['node.idle_poll'] = True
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
        graph.start(f'sim{tag}', *NODES['sim'], ns + remap + common)
        graph.start(f'controller{tag}', *NODES['controller'], ns + remap + common)
    record_path = None
    if not args.no_record:
        from pr_robot_bag.recorder_node import SUITE_TOPICS
        record_path = args.record or _default_record_path(case)
        topics = [f'{r.ns}/{t}'.lstrip('/') if r.ns else t for r in robots for t in SUITE_TOPICS
                  if t != 'planner/plans'] + ['/planner/plans']
        rec_args = ['-p', f'output:={record_path}', '-p', f'topics:={json.dumps(topics)}',
                    '-p', f'case:={case}', '-p', f'seed:={int(args.seed)}',
                    # many robots: each has its own sim clock (/rN/clock), so the recorder
                    # logs on the wall clock (every message keeps its sim-time header stamp)
                    '-p', f'use_sim_time:={"false" if multi else "true"}']
        if args.params:
            rec_args += ['-p', f'params_file:={args.params}']
        if find_executable(*NODES['record']) is not None:
            graph.start('record', *NODES['record'], rec_args)
        else:
            record_path = None
            print('pr-robot launch: pr_record is not installed; not recording', file=sys.stderr)

    rclpy.init(args=[])
    node = rclpy.create_node(f'pr_robot_launch_{os.getpid()}')
    executor = make_executor('events')
    executor.add_node(node)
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
                                     r.status.append, trace_qos)
            r.action = ActionClient(node, MoveTo, r.topic('move_to'))
            r.pause = node.create_client(SetBool, r.topic('pr_sim/pause'))
        deadline_s = 120.0

        def ready() -> bool:
            if not planner.service_is_ready():
                return False
            # each plan is published once: the recorder must have re-subscribed planner/plans
            # as transient local (it adapts to the planner's offer), so a late data-level match
            # still delivers the plan and no volatile reader of its is left to double it
            if record_path is not None and not any(
                    i.node_name == 'pr_record'
                    and i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                    for i in node.get_subscriptions_info_by_topic('/planner/plans')):
                return False
            for r in robots:
                if not (r.action.server_is_ready() and r.pause.service_is_ready()):
                    return False
                js = node.get_publishers_info_by_topic(r.topic('joint_states'))
                cmd = node.get_publishers_info_by_topic(r.topic('effort_controller/commands'))
                subs = node.get_subscriptions_info_by_topic(r.topic('joint_states'))
                if not (_has_node(js, 'pr_sim') and _has_node(cmd, 'pr_controller')
                        and _has_node(subs, 'pr_controller')
                        and (record_path is None or _has_node(subs, 'pr_record'))):
                    return False
                if not _has_node(subs, node.get_name()):
                    return False
            return True

        _wait(executor, ready, deadline_s, graph, 'the graph to come up')
        run_deadline = time.monotonic() + args.timeout
        for r in robots:
            goal = MoveTo.Goal(q1_target=float(r.target[0]), q2_target=float(r.target[1]))
            goal.options.seed = int(args.seed)
            if args.objective is not None:
                from pr_robot_planner.ros_io import OBJECTIVE_CODES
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
        # the goals are in: start time (the sims start paused, so the move begins at t = 0)
        resumes = [r.pause.call_async(SetBool.Request(data=False)) for r in robots]
        move_wall0 = time.perf_counter()
        _wait(executor, lambda: all(f.done() for f in resumes), 30.0, graph,
              'the simulators to resume')
        _wait(executor, lambda: all(r.result_future.done() for r in robots),
              max(run_deadline - time.monotonic(), 1.0), graph, 'the moves to finish')
        move_wall = time.perf_counter() - move_wall0
        for r in robots:
            wrapped = r.result_future.result()
            r.result, r.status_code = wrapped.result, wrapped.status
        # let the last samples and status messages in flight arrive
        drain_until = time.monotonic() + 0.3
        while time.monotonic() < drain_until:
            executor.spin_once(timeout_sec=0.05)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()

    from pr_robot_model.params import load_robot

    from pr_robot_control.laws import load_gains
    robot = load_robot(args.params)
    gains = load_gains(args.params)
    hold_s = args.hold if args.hold is not None else gains.hold_s
    summaries = []
    from rclpy.serialization import deserialize_message
    for r in robots:
        states = [deserialize_message(b, JointState) for b in r.states]
        s = summary_from_graph(case, r.x0, r.target, args.seed, states, r.status, r.result,
                               robot, hold_s, objective=args.objective)
        s['move_wall_s'] = move_wall  # wall time from the simulators' resume to the results
        if r.ns:
            s['robot'] = r.ns
        if record_path is not None:
            s['record'] = str(record_path)
        summaries.append(s)
    code = 0 if all(s['success'] for s in summaries) else 1
    return code, summaries


def _move_duration(args, case: str) -> Optional[float]:
    """
    Return the PlanOptions.duration_s of the move (s), or None for the planner's default.

    ``--duration`` if given; for ``min_effort`` on a case, the case's ``paper.final_s`` (the
    paper's total maneuver time), which is what ``pr-robot simulate --objective min_effort``
    uses, so both commands plan the same move.
    """
    if args.duration is not None:
        return float(args.duration)
    if args.objective != 'min_effort' or args.x0 is not None:
        return None
    from pr_robot_model.params import load_cases
    paper = (load_cases(args.cases).get(case) or {}).get('paper') or {}
    final = paper.get('final_s')
    return float(final) if final is not None else None


def _default_record_path(case: str) -> str:
    stamp = time.strftime('%Y%m%d_%H%M%S', time.gmtime())
    return f'runs/{stamp}_{case}.mcap'


# ================================================================================= summary
def summary_from_graph(case: str, x0, target, seed: int, states: list, status: list,
                       result: Any, robot: Any, hold_s: float,
                       objective: Optional[str] = None) -> dict[str, Any]:
    """
    Return the ``pr-robot simulate`` summary of a move, built from the graph's messages.

    ``states`` are the joint_states samples (re-sent copies are dropped by stamp), ``status``
    the controller/status messages (published on every stage change, stamped with the sample
    at which the stage began), ``result`` the MoveTo result (its plan is the one tracked).
    The samples, their forces (the effort of sample k+1 is the force held over [t_k, t_k+1])
    and the stages go into :class:`pr_robot_control.offline.SimResult`, whose ``summary()``
    makes the JSON, so both commands report the same quantities the same way.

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
    from pr_robot_planner.ros_io import OBJECTIVE_NAMES
    import numpy as np
    from pr_robot_model.dynamics import rk4_step
    from pr_robot_runtime.ros_io import stamp_ns, state_from_joint_state

    from pr_robot_control.offline import SimResult
    from pr_robot_control.stages import TIME_EPS_S, Stage

    by_ns: dict[int, Any] = {}
    for msg in states:
        by_ns.setdefault(stamp_ns(msg.header.stamp), msg)
    keys = sorted(by_ns)
    if not keys:
        raise RuntimeError('no joint_states received')
    t = np.array(keys, dtype=float) * 1e-9
    x = np.array([state_from_joint_state(by_ns[k]) for k in keys])
    applied = np.array([by_ns[k].effort[0] for k in keys])
    tau = np.append(applied[1:], applied[-1])
    steps = np.diff(np.array(keys))
    step_ns = int(np.median(steps)) if steps.size else 0
    dt = step_ns * 1e-9
    complete = bool(steps.size == 0 or np.all(steps == step_ns))

    changes = sorted((stamp_ns(m.header.stamp), i, Stage(m.stage)) for i, m in enumerate(status))
    stage_times: dict[Stage, float] = {}
    last_change: list[Stage] = []
    for ns, _, st in changes:
        if not last_change or last_change[-1] is not st:
            stage_times.setdefault(st, ns * 1e-9)
            last_change.append(st)
    stage = np.zeros(len(keys), dtype=int)
    j, current = 0, Stage.IDLE
    for i, k in enumerate(keys):
        while j < len(changes) and changes[j][0] <= k:
            current = changes[j][2]
            j += 1
        stage[i] = int(current)
    final_stage = changes[-1][2] if changes else Stage.IDLE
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
    run = SimResult(
        case=case, x0=[float(v) for v in x0], target=[float(v) for v in target], seed=seed,
        t=t, x=x, tau1=tau, stage=stage, plan=plan if plan is not None and plan.success
        else None, stage_times=stage_times, final_stage=final_stage,
        reason=result.reason if result is not None else 'no result',
        q2_goal=float(result.q2_goal) if result is not None else math.nan, hold_s=hold_s,
        control_period=dt, dt=dt, objective=objective)
    summary = run.summary()
    summary['final']['source'] = source
    summary['reason'] = run.reason
    expected = int(round((keys[-1] - keys[0]) / step_ns)) + 1 if step_ns else len(keys)
    summary['trace'] = {'samples': len(keys), 'missing': expected - len(keys), 'dt_s': dt,
                        'complete': complete}
    return summary
