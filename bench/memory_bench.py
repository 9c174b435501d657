"""
Memory and responsiveness under hostile load (issue 16, item 7; not a test).

Three measurements against console-script processes on this script's own ROS domain
(``config/pr_robot.yaml``, localhost-only discovery):

1. ``pr_planner`` RSS (``/proc/<pid>/status`` VmRSS) over ``--requests`` mixed PlanMove
   requests sent in batches of 100: 70 % hostile ones the planner must refuse (NaN state, q1
   off the rail, a 1e-6 s control period, a 1e-5 N min_time bound, a 600 s plan at 1e-4 s, a
   61 s budget, a 1e6 m pulse bound), 30 % valid paper requests (budget 0.05 s). No valid
   direct request: the direct planner overruns its budget 2-4x (docs/reliability.md), which
   would measure that, not the node. RSS sampled every 1,000 requests.
2. ``pr_controller`` RSS over ``--goals`` mixed MoveTo goals (``pr_sim`` in lockstep behind it),
   in batches of 10: 90 % outside the limits (rejected at arrival), 10 % valid (accepted, each
   pre-empting the previous; the last one cancelled).
3. The time to answer one valid default-budget PlanMove request while ``--hostile`` long
   requests (budget 60 s, pulses too short to ever reach the goal) are queued or running.

Run: ``python bench/memory_bench.py [--requests 10000] [--goals 10000] [--hostile 100]
[--json]``; results go in bench/README.md.
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
import subprocess
import sys
import time

SWITCH = [-0.3, 0.11, 0.0, 0.017]   # case 1's stage-1 end state (approximately)
TARGET = (-0.3, 0.3)
#: Goals sent at once (the action's goal service keeps the rmw default depth, 10).
BATCH = 10


def rss_mb(pid: int) -> float:
    """Resident set size of process ``pid`` in MB."""
    with open(f'/proc/{pid}/status') as f:
        for line in f:
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024.0
    return math.nan


def plan_request(k: int):
    """The k-th request of the mix (deterministic)."""
    from pr_robot_msgs.msg import PlanOptions as O
    from pr_robot_msgs.srv import PlanMove

    req = PlanMove.Request()
    req.stamp.sec = k
    req.state = list(SWITCH)
    req.q1_target, req.q2_target = TARGET
    req.options.seed = k
    kind = k % 10
    o = req.options
    if kind == 0:
        req.state = [math.nan, 0.0, 0.0, 0.0]
    elif kind == 1:
        req.q1_target = 300.0
    elif kind == 2:
        o.objective, o.max_effort_n, o.control_period_s = O.OBJECTIVE_MIN_TIME, 2.0, 1e-6
    elif kind == 3:
        o.objective, o.max_effort_n = O.OBJECTIVE_MIN_TIME, 1e-5
    elif kind == 4:
        o.objective, o.duration_s, o.control_period_s = O.OBJECTIVE_MIN_EFFORT, 600.0, 1e-4
    elif kind == 5:
        o.time_budget_s = 61.0
    elif kind == 6:
        o.b_max_m = 1e6
    else:
        o.time_budget_s = 0.05
    return req


def call_all(executor, client, requests, timeout_s=300.0):
    futures = [client.call_async(r) for r in requests]
    deadline = time.monotonic() + timeout_s
    while not all(f.done() for f in futures) and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    return [f.result() if f.done() else None for f in futures]


def start(name: str, package_args: list[str], log: Path):
    exe = str(Path(sys.executable).parent / name)
    with open(log, 'wb') as out:
        return subprocess.Popen([exe, '--ros-args', *package_args], stdout=out,
                                stderr=subprocess.STDOUT, start_new_session=True)


def stop(proc) -> None:
    proc.terminate()
    try:
        proc.wait(timeout=10.0)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def bench_planner(context, params: str, n: int, hostile: int, log_dir: Path) -> dict:
    from pr_robot_msgs.srv import PlanMove
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile

    proc = start('pr_planner', ['--params-file', params, '-p', 'node.progress_every:=0'],
                 log_dir / 'planner.log')
    node = rclpy.create_node('memory_bench_planner', context=context)
    client = node.create_client(PlanMove, 'plan_move', qos_profile=QoSProfile(depth=5000))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        if not client.wait_for_service(timeout_sec=120.0):
            raise RuntimeError('no plan_move')
        samples = [(0, rss_mb(proc.pid))]
        answered = successes = 0
        t0 = time.perf_counter()
        for start_k in range(0, n, 100):
            batch = [plan_request(k) for k in range(start_k, min(n, start_k + 100))]
            for resp in call_all(executor, client, batch):
                answered += resp is not None
                successes += bool(resp is not None and resp.success)
            if (start_k + 100) % 1000 == 0:
                samples.append((start_k + 100, rss_mb(proc.pid)))
        mixed_s = time.perf_counter() - t0
        # a valid request while `hostile` long ones are queued or running
        long = []
        for k in range(hostile):
            req = plan_request(7)
            req.stamp.sec = 100_000 + k
            req.options.time_budget_s = 60.0
            req.options.pulse_min_s, req.options.pulse_max_s = 0.1, 0.11
            long.append(client.call_async(req))
        valid = plan_request(7)
        valid.stamp.sec, valid.options.time_budget_s = 200_000, 0.0   # the configured 2 s
        t1 = time.perf_counter()
        ok, = call_all(executor, client, [valid], timeout_s=120.0)
        latency = time.perf_counter() - t1
        # the hostile ones beyond the long lane's node.max_queue were answered "busy" at once
        busy = sum(f.done() and 'planner busy' in f.result().reason for f in long)
        return {'requests': n, 'answered': answered, 'succeeded': successes,
                'mixed_wall_s': round(mixed_s, 1),
                'rss_mb': [(k, round(v, 1)) for k, v in samples],
                'rss_growth_mb': round(samples[-1][1] - samples[min(1, len(samples) - 1)][1], 1),
                'hostile_queued': hostile, 'hostile_busy_at_once': busy,
                'valid_latency_s': round(latency, 3),
                'valid_success': bool(ok is not None and ok.success),
                'valid_wall_s': round(ok.wall_s, 3) if ok is not None else None}
    finally:
        executor.shutdown()
        node.destroy_node()
        stop(proc)


def bench_controller(context, params: str, n: int, log_dir: Path) -> dict:
    from pr_robot_msgs.action import MoveTo
    import rclpy
    from rclpy.action import ActionClient
    from rclpy.executors import SingleThreadedExecutor

    sim = start('pr_sim', ['--params-file', params, '-p', 'sim.x0:=[0.1, 0.6, 0.0, 0.0]'],
                log_dir / 'sim.log')
    ctl = start('pr_controller', ['--params-file', params], log_dir / 'controller.log')
    node = rclpy.create_node('memory_bench_controller', context=context)
    action = ActionClient(node, MoveTo, 'move_to')
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        if not action.wait_for_server(timeout_sec=120.0):
            raise RuntimeError('no move_to')
        samples = [(0, rss_mb(ctl.pid))]
        accepted = rejected = 0
        last = None
        t0 = time.perf_counter()
        for start_k in range(0, n, BATCH):
            futures = []
            for k in range(start_k, min(n, start_k + BATCH)):
                q1 = 0.2 if k % 10 == 0 else (5.0, 300.0, 1e300, 1.7e308, -math.inf, 0.2)[k % 6]
                goal = MoveTo.Goal(q1_target=q1, q2_target=1.0)
                if k % 10 and q1 == 0.2:
                    goal.options.time_budget_s = math.nan
                futures.append(action.send_goal_async(goal))
            deadline = time.monotonic() + 60.0
            while not all(f.done() for f in futures) and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
            for f in futures:
                if f.done() and f.result().accepted:
                    accepted += 1
                    last = f.result()
                elif f.done():
                    rejected += 1
            if (start_k + BATCH) % 1000 == 0:
                samples.append((start_k + BATCH, rss_mb(ctl.pid)))
        if last is not None:
            done = last.cancel_goal_async()
            while not done.done():
                executor.spin_once(timeout_sec=0.05)
        return {'goals': n, 'accepted': accepted, 'rejected': rejected,
                'wall_s': round(time.perf_counter() - t0, 1),
                'rss_mb': [(k, round(v, 1)) for k, v in samples],
                'rss_growth_mb': round(samples[-1][1] - samples[min(1, len(samples) - 1)][1], 1),
                'alive': ctl.poll() is None and sim.poll() is None}
    finally:
        executor.shutdown()
        node.destroy_node()
        stop(ctl)
        stop(sim)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--requests', type=int, default=10_000)
    parser.add_argument('--goals', type=int, default=10_000)
    parser.add_argument('--hostile', type=int, default=100)
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    import signal
    import tempfile

    # a SIGTERM (e.g. `timeout`) still ends the node processes started here (finally blocks)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    if 'ROS_DOMAIN_ID' not in os.environ:   # a free id, reserved as the tests reserve theirs
        sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'tests'))
        from rosutil import reserve_domain_id
        domain_id, _lock = reserve_domain_id()
        os.environ['ROS_DOMAIN_ID'] = str(domain_id)

    from pr_robot_model.params import config_dir
    import rclpy
    from rclpy.context import Context
    params = str(Path(config_dir()) / 'pr_robot.yaml')
    log_dir = Path(tempfile.mkdtemp(prefix='memory_bench_'))
    context = Context()
    rclpy.init(args=[], context=context)
    try:
        result = {'planner': bench_planner(context, params, args.requests, args.hostile,
                                           log_dir),
                  'controller': bench_controller(context, params, args.goals, log_dir),
                  'load': os.getloadavg(), 'logs': str(log_dir)}
    finally:
        rclpy.try_shutdown(context=context)
    print(json.dumps(result, indent=None if not args.json else 2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
