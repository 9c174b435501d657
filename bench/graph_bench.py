"""
Benchmark of the ROS graph (pr_sim, pr_planner, pr_controller).

1. **lockstep**: one ``pr-robot launch --case caseN`` per case and graph (1 kHz, lockstep, no
   recording), reported as a real-time factor = simulated move time (stage 1 + stage 2 + hold)
   / wall time from the simulator's resume to the result (start-up excluded, reported
   separately: the whole command's wall outside the move, and the launch's ``timing``); plus
   the largest difference of the final state to ``pr-robot simulate --control-period 0.001``.
   ``--graphs composed separate`` (default: both, run one after the other for each case, so
   they see the same load): pr_sim and pr_controller composed in one ``pr_container`` process
   (the launcher's lockstep default, issue 15) or as separate processes (``--separate``); the
   summary gives the composed / separate ratio of the median RTFs.
2. **realtime**: the same graph in real-time mode (1 kHz) for ``--seconds`` s of case 1; a
   probe node records the arrival time of every ``joint_states`` sample (the simulator's step
   period) and every effort command (the controller's control period) and reports the period
   p50 / p99 / max in ms, next to the nodes' own tick statistics (printed at their exit).
   ``--loops deadline timer`` compares the deadline loop with an executor timer,
   ``--rt-priority 0 80`` normal scheduling with SCHED_FIFO (nodes and probe), ``--pin`` and
   ``--lock-memory`` add CPU pinning and mlockall. Load average and the CPUs' idle / niced /
   steal shares over the window are recorded with every figure.

Both run once per executor (``--executors events single``) so the choice can be seen.
Own ROS domain (``--domain``, default derived from the PID), discovery on localhost only; every
process started here is ended by PID.

    .venv/bin/python bench/graph_bench.py --json
    .venv/bin/python bench/graph_bench.py --skip realtime cpu --executors events --repeat 3
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import tempfile
import time
from typing import Optional

BIN = Path(sys.executable).parent
CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'pr_robot.yaml'



def _stop(procs) -> None:
    """SIGINT every process (the nodes' clean exit), then SIGKILL what has not ended in 10 s."""
    for p in procs:
        p.send_signal(signal.SIGINT)
    for p in procs:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()

def _env(domain: int) -> dict:
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    return env


def _load() -> float:
    return float(Path('/proc/loadavg').read_text().split()[0])


def _cpu_times() -> list[int]:
    """The aggregate 'cpu' line of /proc/stat (user nice system idle iowait irq softirq steal)."""
    return [int(v) for v in Path('/proc/stat').read_text().splitlines()[0].split()[1:9]]


def _shares(before: list[int], after: list[int]) -> dict:
    """Shares of all CPUs' time between two :func:`_cpu_times`: idle, niced work, steal."""
    d = [b - a for a, b in zip(before, after)]
    total = max(sum(d), 1)
    return {'idle': d[3] / total, 'nice': d[1] / total, 'steal': d[7] / total}


_LOOP_LINE = re.compile(r'\[(\w+)\] loop: (\d+) ticks, period p50 ([\d.]+) / p99 ([\d.]+) / max '
                        r'([\d.]+) ms, late p50 ([\d.]+) / p99 ([\d.]+) ms, (\d+) skipped')


def _loop_stats(text: str) -> Optional[dict]:
    """The loop statistics a node prints at exit (pr_robot_runtime.ros_io.spin_node), or None."""
    m = _LOOP_LINE.search(text)
    if m is None:
        return None
    return {'ticks': int(m[2]), 'period_p50_ms': float(m[3]), 'period_p99_ms': float(m[4]),
            'period_max_ms': float(m[5]), 'late_p50_ms': float(m[6]),
            'late_p99_ms': float(m[7]), 'skipped': int(m[8])}


def lockstep_case(case: str, seed: int, executor: str, env: dict, rt_priority: int = 0,
                  graph: str = 'composed') -> dict:
    """One launched lockstep move; return its RTF, wall times and the offline difference.

    ``graph``: 'composed' (pr_sim and pr_controller in one pr_container process, the
    launcher's lockstep default since issue 15) or 'separate' (``--separate``: a process each).
    """
    t0 = time.perf_counter()
    cpu0 = _cpu_times()
    rt = ['--rt-priority', str(rt_priority)] if rt_priority > 0 else []
    kind = ['--separate'] if graph == 'separate' else ['--compose']
    run = subprocess.run([str(BIN / 'pr-robot'), 'launch', '--case', case, '--seed', str(seed),
                          '--json', '--no-record', '--executor', executor, *rt, *kind], env=env,
                         capture_output=True, text=True, timeout=900)
    total = time.perf_counter() - t0
    shares = _shares(cpu0, _cpu_times())
    if run.returncode not in (0, 1) or not run.stdout.strip():
        return {'case': case, 'executor': executor, 'rt_priority': rt_priority, 'graph': graph,
                'error': run.stderr[-800:]}
    g = json.loads(run.stdout)
    off = json.loads(subprocess.run(
        [str(BIN / 'pr-robot'), 'simulate', '--case', case, '--seed', str(seed), '--json',
         '--control-period', '0.001'], env=env, capture_output=True, text=True,
        timeout=300).stdout)
    if g['final']['t_s'] is None:   # no stage 2 (the plan failed): no move to time
        return {'case': case, 'executor': executor, 'rt_priority': rt_priority, 'graph': graph,
                'error': f"no final state: {g.get('error_name')} {g.get('reason')}"}
    sim_s = g['final']['t_s'] + (g['hold']['duration_s'] or 0.0)
    diff = max(abs(a - b) for a, b in zip(g['final']['state'], off['final']['state']))
    return {'case': case, 'executor': executor, 'rt_priority': rt_priority, 'graph': graph,
            # the run went through to its verdict (cases 2 and 3 miss the 1e-3 tolerance at
            # 1 kHz by design: GOAL_TOLERANCE_VIOLATED, exit 1; issue 13)
            'success': g['error_name'] in ('SUCCESSFUL', 'GOAL_TOLERANCE_VIOLATED'),
            'error_name': g['error_name'],
            'timing': g.get('timing'),
            'sim_s': sim_s, 'move_wall_s': g['move_wall_s'],
            'rtf': sim_s / g['move_wall_s'], 'steps_per_s': sim_s / 1e-3 / g['move_wall_s'],
            'launch_wall_s': total, 'final_diff_to_offline': diff,
            'final_error': g['final']['error'], 'load_before': None, 'load_after': _load(),
            'cpu_shares': shares}


def _rtf_summary(rows: list[dict]) -> list[dict]:
    """Per (case, executor, priority, graph): median / min / max RTF of the runs, and how many
    reached the target of 3 (a run that failed counts as a miss)."""
    import statistics
    groups: dict = {}
    for r in rows:
        groups.setdefault((r['case'], r['executor'], r['rt_priority'], r.get('graph')),
                          []).append(r)
    out = []
    for (case, executor, prio, graph), runs in groups.items():
        rtf = [r['rtf'] for r in runs if r.get('success')]
        walls = [r['launch_wall_s'] - r['move_wall_s'] for r in runs if r.get('success')]
        out.append({'case': case, 'executor': executor, 'rt_priority': prio, 'graph': graph,
                    'runs': len(runs),
                    'outside_move_s_median': statistics.median(walls) if walls else None,
                    'load_median': statistics.median(r['load_before'] for r in runs),
                    'failed': len(runs) - len(rtf),
                    'rtf_median': statistics.median(rtf) if rtf else None,
                    'rtf_min': min(rtf, default=None), 'rtf_max': max(rtf, default=None),
                    'runs_at_least_3': sum(v >= 3.0 for v in rtf)})
    return out


def _ratios(summary: list[dict]) -> list[dict]:
    """Composed / separate median RTF per (case, executor, priority), where both were run."""
    by = {(r['case'], r['executor'], r['rt_priority'], r['graph']): r['rtf_median']
          for r in summary}
    out = []
    for (case, executor, prio, graph), rtf in by.items():
        other = by.get((case, executor, prio, 'separate'))
        if graph == 'composed' and rtf and other:
            out.append({'case': case, 'executor': executor, 'rt_priority': prio,
                        'composed_over_separate': rtf / other})
    return out


def _percentiles(periods_ns: list[int], nominal_ms: float = 1.0) -> dict:
    """Period percentiles (ms) and the jitter |period - nominal| percentiles (ms)."""
    import numpy as np
    p = np.asarray(periods_ns, dtype=float) * 1e-6
    jitter = np.abs(p - nominal_ms)
    return {'n': int(p.size), 'p50_ms': float(np.percentile(p, 50)),
            'p99_ms': float(np.percentile(p, 99)), 'max_ms': float(p.max()),
            'p1_ms': float(np.percentile(p, 1)), 'min_ms': float(p.min()),
            'jitter_p50_ms': float(np.percentile(jitter, 50)),
            'jitter_p99_ms': float(np.percentile(jitter, 99)),
            'jitter_max_ms': float(jitter.max()), 'mean_rate_hz': float(1e3 / p.mean())}


def realtime_jitter(seconds: float, executor: str, env: dict, domain: int, loop: str = 'deadline',
                    rt_priority: int = 0, pin: bool = False, lock_memory: bool = False,
                    busy_wait_s: Optional[float] = None, idle_poll: bool = False) -> dict:
    """
    Run sim + controller in realtime mode and measure their periods, seen by a probe and by
    the nodes' own loops.

    ``loop`` is the nodes' realtime loop (``deadline``: pr_robot_runtime.ros_io.spin_periodic;
    ``timer``: an EventsExecutor wall timer); ``rt_priority`` > 0 gives both nodes' threads and
    the whole probe process SCHED_FIFO at that priority, ``pin`` puts pr_sim on CPU 1 and
    pr_controller on CPU 0, ``lock_memory`` mlockalls both nodes, ``busy_wait_s`` sets the
    deadline loop's busy wait (default: the config's 0.1 ms), ``idle_poll`` keeps the two pinned
    CPUs from halting (``sim.idle_poll`` / ``node.idle_poll``).
    """
    os.environ.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    from pr_robot_runtime.ros_io import make_executor
    import rclpy
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    common = ['--ros-args', '--params-file', str(CONFIG), '-p', 'use_sim_time:=true']

    def rt(prefix: str, cpu: int) -> list[str]:
        args = ['-p', f'{prefix}.loop:={loop}', '-p', f'{prefix}.rt_priority:={rt_priority}',
                '-p', f'{prefix}.lock_memory:={"true" if lock_memory else "false"}']
        if busy_wait_s is not None:
            args += ['-p', f'{prefix}.busy_wait_s:={busy_wait_s}']
        if idle_poll:
            args += ['-p', f'{prefix}.idle_poll:=true']
        return args + (['-p', f'{prefix}.cpu:={cpu}'] if pin else [])

    logs = tempfile.TemporaryDirectory(prefix='graph_bench_')
    out = {name: open(Path(logs.name) / f'{name}.log', 'w+') for name in ('sim', 'controller')}
    procs = [
        subprocess.Popen([str(BIN / 'pr_planner'), *common[:-2], '-p', 'use_sim_time:=false'],
                         env=env, start_new_session=True, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL),
        subprocess.Popen([str(BIN / 'pr_controller'), *common,
                          '-p', 'pr_controller:node.mode:=realtime',
                          '-p', f'pr_controller:node.executor:={executor}',
                          '-p', 'pr_controller:node.start_on_launch:=true',
                          '-p', 'pr_controller:node.q1_target:=-0.3',
                          '-p', 'pr_controller:node.q2_target:=0.3',
                          *rt('pr_controller:node', 0)], env=env,
                         start_new_session=True, stdout=out['controller'],
                         stderr=subprocess.STDOUT),
        subprocess.Popen([str(BIN / 'pr_sim'), *common, '-p', 'pr_sim:sim.mode:=realtime',
                          '-p', f'pr_sim:sim.executor:={executor}',
                          '-p', 'pr_sim:sim.x0:=[0.2, -0.1, 0.0, 0.0]', *rt('pr_sim:sim', 1)],
                         env=env, start_new_session=True, stdout=out['sim'],
                         stderr=subprocess.STDOUT),
    ]
    if rt_priority > 0:  # the probe's own threads (DDS ones too) must not add their latency
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(rt_priority))
    rclpy.init(args=[])
    node = rclpy.create_node(f'jitter_probe_{os.getpid()}')
    js, cmd = [], []
    node.create_subscription(JointState, 'joint_states',
                             lambda m: js.append(time.perf_counter_ns()), QoSProfile(depth=100),
                             raw=True)
    node.create_subscription(Float64MultiArray, 'effort_controller/commands',
                             lambda m: cmd.append(time.perf_counter_ns()), QoSProfile(depth=100),
                             raw=True)
    ex = make_executor('events')
    ex.add_node(node)
    try:
        deadline = time.monotonic() + 60.0
        while len(cmd) < 200 and time.monotonic() < deadline:  # graph up, controller running
            ex.spin_once(timeout_sec=0.05)
        js.clear()
        cmd.clear()
        load0 = _load()
        cpu0 = _cpu_times()
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        js_ns, cmd_ns = list(js), list(cmd)
        shares = _shares(cpu0, _cpu_times())
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
        if rt_priority > 0:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        _stop(procs)
    loops = {}
    for name, f in out.items():
        f.seek(0)
        loops[name] = _loop_stats(f.read())
        f.close()
    logs.cleanup()
    import numpy as np
    return {'executor': executor, 'loop': loop, 'rt_priority': rt_priority, 'pin': pin,
            'lock_memory': lock_memory, 'busy_wait_s': busy_wait_s, 'idle_poll': idle_poll,
            'seconds': seconds,
            'load_avg_1min': load0, 'cpu_shares': shares,
            'sim_step_period': _percentiles(np.diff(js_ns).tolist()),
            'control_period': _percentiles(np.diff(cmd_ns).tolist()),
            'sim_loop': loops['sim'], 'controller_loop': loops['controller']}


def _cpu_s(pid: int) -> float:
    """utime + stime of a process in s (/proc/<pid>/stat)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def lockstep_cpu(executor: str, env: dict, domain: int, sim_seconds: float = 10.0,
                 graph: str = 'separate') -> dict:
    """
    CPU time per lockstep step of pr_sim and pr_controller (case 1, first ``sim_seconds``).

    A load-independent figure: on a machine with two free cores the lockstep rate is bounded
    by 1 / (CPU per step of the sim + of the controller + the two DDS hops), whatever else runs.
    ``graph='composed'``: both in one ``pr_container`` process (reported as the pair's CPU per
    step, ``pair_cpu_us_per_step``; the separate graph reports it too, as the sum).
    """
    from pr_robot_bringup.graph import NODES, node_command
    os.environ.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    from pr_robot_runtime.ros_io import make_executor, stamp_ns
    import rclpy
    from rclpy.qos import QoSProfile
    from rosgraph_msgs.msg import Clock

    common = ['--ros-args', '--params-file', str(CONFIG), '-p', 'use_sim_time:=true']
    # the planner reads no clock (as pr-robot launch starts it): on sim time it would wake
    # for every /clock and take CPU from the pair being measured
    planner = subprocess.Popen([str(BIN / 'pr_planner'), *common[:-2],
                                '-p', 'use_sim_time:=false'], env=env, start_new_session=True,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ctl_args = ['-p', f'pr_controller:node.executor:={executor}',
                '-p', 'pr_controller:node.start_on_launch:=true',
                '-p', 'pr_controller:node.q1_target:=-0.3',
                '-p', 'pr_controller:node.q2_target:=0.3']
    sim_args = ['-p', f'pr_sim:sim.executor:={executor}', '-p', 'pr_sim:sim.start_paused:=true',
                '-p', 'pr_sim:sim.x0:=[0.2, -0.1, 0.0, 0.0]']
    quiet = dict(env=env, start_new_session=True, stdout=subprocess.DEVNULL,
                 stderr=subprocess.DEVNULL)
    if graph == 'composed':
        pair = subprocess.Popen([*node_command(*NODES['container']), 'pr_sim', 'pr_controller',
                                 *common, *sim_args, *ctl_args], **quiet)
        ctl = sim = pair
    else:
        ctl = subprocess.Popen([str(BIN / 'pr_controller'), *common, *ctl_args], **quiet)
        sim = subprocess.Popen([str(BIN / 'pr_sim'), *common, *sim_args], **quiet)
    procs = [planner, *{ctl, sim}]
    rclpy.init(args=[])
    node = rclpy.create_node(f'cpu_probe_{os.getpid()}')
    clock = []
    node.create_subscription(Clock, '/clock', lambda m: clock.append(stamp_ns(m.clock)),
                             QoSProfile(depth=100))
    from std_srvs.srv import SetBool
    pause = node.create_client(SetBool, '/pr_sim/pause')
    ex = make_executor('events')
    ex.add_node(node)
    try:
        assert pause.wait_for_service(timeout_sec=60.0)
        deadline = time.monotonic() + 60.0
        while (node.count_subscribers('/joint_states') < 1
               or node.count_publishers('/effort_controller/commands') < 1) and \
                time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        c0 = {p.pid: _cpu_s(p.pid) for p in (ctl, sim)}
        w0 = time.perf_counter()
        future = pause.call_async(SetBool.Request(data=False))
        end_ns = int(sim_seconds * 1e9)
        deadline = time.monotonic() + 600.0
        while (not clock or clock[-1] < end_ns) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        wall = time.perf_counter() - w0
        c1 = {p.pid: _cpu_s(p.pid) for p in (ctl, sim)}
        load = _load()
        del future
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
        _stop(procs)
    steps = (clock[-1] if clock else 0) / 1e6
    per_step = {pid: (c1[pid] - c0[pid]) / steps * 1e6 for pid in c0}
    row = {'executor': executor, 'graph': graph, 'steps': steps, 'wall_s': wall,
           'steps_per_s': steps / wall, 'pair_cpu_us_per_step': sum(per_step.values()),
           'load_avg_1min': load}
    if graph == 'separate':
        row['sim_cpu_us_per_step'] = per_step[sim.pid]
        row['controller_cpu_us_per_step'] = per_step[ctl.pid]
    return row


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--cases', nargs='+', default=['case1', 'case2', 'case3'])
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--executors', nargs='+', default=['events', 'single'])
    parser.add_argument('--seconds', type=float, default=10.0, help='realtime window (s)')
    parser.add_argument('--skip', choices=('lockstep', 'realtime', 'cpu'), nargs='*', default=[])
    parser.add_argument('--loops', nargs='+', choices=('deadline', 'timer'), default=['deadline'],
                        help='realtime part: the nodes\' loop(s) to measure')
    parser.add_argument('--rt-priority', type=int, nargs='+', default=[0], metavar='P',
                        help='lockstep and realtime parts: SCHED_FIFO priorities of the nodes '
                             'to measure (0 = normal scheduling)')
    parser.add_argument('--pin', action='store_true',
                        help='realtime part: pr_sim on CPU 1, pr_controller on CPU 0')
    parser.add_argument('--lock-memory', action='store_true',
                        help='realtime part: mlockall the nodes')
    parser.add_argument('--idle-poll', action='store_true',
                        help='realtime part: the nodes keep their pinned CPUs from halting '
                             '(sim.idle_poll / node.idle_poll; with --pin)')
    parser.add_argument('--busy-wait', type=float, default=None, metavar='S',
                        help="realtime part: the deadline loop's busy wait (default: config)")
    parser.add_argument('--repeat', type=int, default=1, metavar='N',
                        help='lockstep and realtime parts: run each configuration N times '
                             '(interleaved: all cases once, then again), with a summary')
    parser.add_argument('--graphs', nargs='+', choices=('composed', 'separate'),
                        default=['composed', 'separate'],
                        help='lockstep part: the graph(s) to measure, side by side (composed: '
                             'pr_sim + pr_controller in one pr_container process, the default '
                             'of pr-robot launch; separate: --separate)')
    parser.add_argument('--domain', type=int, default=110 + os.getpid() % 100)
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args()
    if args.repeat < 1:
        parser.error('--repeat must be >= 1')
    if args.idle_poll and not args.pin:
        parser.error('--idle-poll needs --pin (the pollers spin on the pinned CPUs)')
    env = _env(args.domain)
    out = {'load_avg_1min_start': _load(), 'cpus': os.cpu_count(), 'lockstep': [],
           'realtime': [], 'cpu': []}
    if 'lockstep' not in args.skip:
        for _ in range(args.repeat):
            for executor in args.executors:
                for prio in args.rt_priority:
                    for case in args.cases:
                        for graph in args.graphs:   # side by side: same case, same minute
                            load = _load()
                            row = lockstep_case(case, args.seed, executor, env,
                                                rt_priority=prio, graph=graph)
                            row['load_before'] = load
                            out['lockstep'].append(row)
                            print(json.dumps(row), file=sys.stderr, flush=True)
        out['lockstep_summary'] = _rtf_summary(out['lockstep'])
        out['lockstep_ratio'] = _ratios(out['lockstep_summary'])
    if 'cpu' not in args.skip:
        for executor in args.executors:
            for graph in args.graphs:
                row = lockstep_cpu(executor, env, args.domain, graph=graph)
                out['cpu'].append(row)
                print(json.dumps(row), file=sys.stderr, flush=True)
    if 'realtime' not in args.skip:
        for _ in range(args.repeat):
            for executor in args.executors:
                for loop in args.loops:
                    for prio in args.rt_priority:
                        row = realtime_jitter(args.seconds, executor, env, args.domain,
                                              loop=loop, rt_priority=prio, pin=args.pin,
                                              lock_memory=args.lock_memory,
                                              busy_wait_s=args.busy_wait,
                                              idle_poll=args.idle_poll)
                        out['realtime'].append(row)
                        print(json.dumps(row), file=sys.stderr, flush=True)
    if args.json:
        print(json.dumps(out))
    else:
        for r in out['lockstep']:
            if 'error' in r:
                print(f"{r['case']} {r['graph']} {r['executor']} FIFO {r['rt_priority']}: ERROR "
                  f"{r['error']}")
                continue
            print(f"{r['case']} {r['graph']} {r['executor']} FIFO {r['rt_priority']}: "
                  f"{r['sim_s']:.2f} s "
                  f"simulated in "
                  f"{r['move_wall_s']:.2f} s (RTF {r['rtf']:.2f}, {r['steps_per_s']:.0f} "
                  f"steps/s), |final - offline| {r['final_diff_to_offline']:.1e}, "
                  f"load {r['load_before']:.1f}, CPUs idle {100 * r['cpu_shares']['idle']:.0f} % "
                  f"/ niced {100 * r['cpu_shares']['nice']:.0f} % / steal "
                  f"{100 * r['cpu_shares']['steal']:.0f} %")
        for r in out.get('lockstep_summary', []):
            if r['rtf_median'] is None:
                print(f"{r['case']} {r['executor']} FIFO {r['rt_priority']}: every run failed")
                continue
            print(f"{r['case']} {r['graph']} {r['executor']} FIFO {r['rt_priority']}: RTF "
                  f"median {r['rtf_median']:.2f}, min {r['rtf_min']:.2f}, max "
                  f"{r['rtf_max']:.2f} over {r['runs']} runs, {r['runs_at_least_3']} of them "
                  f">= 3, {r['failed']} failed; launch wall outside the move (median) "
                  f"{r['outside_move_s_median']:.2f} s; load (median) {r['load_median']:.1f}")
        for r in out.get('lockstep_ratio', []):
            print(f"{r['case']} {r['executor']} FIFO {r['rt_priority']}: composed / separate "
                  f"median RTF {r['composed_over_separate']:.2f}")
        for r in out['cpu']:
            sides = (f"sim {r['sim_cpu_us_per_step']:.0f} us/step, controller "
                     f"{r['controller_cpu_us_per_step']:.0f} us/step, "
                     if r['graph'] == 'separate' else '')
            print(f"lockstep CPU {r['graph']} {r['executor']}: {sides}pair "
                  f"{r['pair_cpu_us_per_step']:.0f} us/step, {r['steps_per_s']:.0f} steps/s "
                  f"(load {r['load_avg_1min']:.1f})")
        for r in out['realtime']:
            tag = (f"{r['executor']} {r['loop']} FIFO {r['rt_priority']}"
                   + (' pinned' if r['pin'] else '') + (' idle-poll' if r['idle_poll'] else ''))
            for key in ('sim_step_period', 'control_period'):
                s = r[key]
                print(f"realtime {tag} {key} (probe): p50 {s['p50_ms']:.3f} ms, p99 "
                      f"{s['p99_ms']:.3f} ms, max {s['max_ms']:.2f} ms, jitter |T - 1 ms| p99 "
                      f"{s['jitter_p99_ms']:.3f} ms, "
                      f"{s['mean_rate_hz']:.1f} Hz (n={s['n']}, load {r['load_avg_1min']:.1f}, "
                      f"steal {100 * r['cpu_shares']['steal']:.0f} %)")
            for key in ('sim_loop', 'controller_loop'):
                s = r[key]
                if s:
                    print(f"realtime {tag} {key} (own ticks): period p50 "
                          f"{s['period_p50_ms']:.3f} / p99 {s['period_p99_ms']:.3f} / max "
                          f"{s['period_max_ms']:.2f} ms, {s['skipped']} skipped")
    return 0


if __name__ == '__main__':
    sys.exit(main())
