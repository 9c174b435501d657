"""
Load benchmark of the planner node (not a test): N robots, M concurrent PlanMove requests.

One ``pr_planner`` process (the console script, ``config/pr_robot.yaml``) serves ``/plan_move``;
``--robots`` client nodes in the namespaces ``/r1``, ``/r2``, ... (the way ``pr-robot launch
--robots N`` shares one planner) send ``--requests`` requests in total, all at once, round-robin:
robot i asks from the measured stage-1 end state of case (i mod 3) + 1 (eq. 19, RK4 at 1 ms, as
``bench/plan_bench.py`` measures it), each request with its own seed so every response can be
matched to its request (none lost, none swapped). Reported: answered / sent, successes,
latency (call to response, wall) p50/p90/max, the planner's own ``wall_s`` per plan, and the
total wall time. The planner runs ``node.workers`` plans at once; the rest wait in its FIFO.

Run: ``python bench/load_bench.py [--robots 3] [--requests 20] [--budget 10] [--json]`` (on its
own ``ROS_DOMAIN_ID``; the script sets localhost-only discovery).
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import statistics
import subprocess
import sys
import time

HERE = Path(__file__).resolve().parent


def switch_states():
    """The three cases' stage-1 end states and targets: [(x_switch, (q1d, q2d)), ...]."""
    sys.path.insert(0, str(HERE))
    from plan_bench import stage1_end

    from pr_robot_control.laws import load_gains
    from pr_robot_model.params import load_cases, load_robot
    robot, gains = load_robot(), load_gains()
    out = []
    for name, case in sorted(load_cases().items()):
        q1d, q2d = case['target']
        _, x = stage1_end(case['x0'], q1d, robot, gains)
        out.append(([float(v) for v in x], (float(q1d), float(q2d))))
    return out


def percentile(values, q):
    """The q-quantile (0..1) of ``values`` by linear interpolation."""
    v = sorted(values)
    if not v:
        return float('nan')
    pos = q * (len(v) - 1)
    lo = int(pos)
    hi = min(lo + 1, len(v) - 1)
    return v[lo] + (v[hi] - v[lo]) * (pos - lo)


def run_load(context, robots: int, requests: int, budget_s: float, states,
             timeout_s: float = 120.0) -> dict:
    """
    Send ``requests`` PlanMove requests at once from ``robots`` namespaced client nodes.

    ``context`` is an initialised rclpy Context on the planner's domain; ``states`` the list of
    (x_switch, target) the robots ask from (robot i uses ``states[i % len(states)]``). Returns
    the figures (latencies in s) and the per-request records.
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile

    from pr_robot_msgs.srv import PlanMove

    executor = SingleThreadedExecutor(context=context)
    nodes, clients = [], []
    for i in range(robots):
        node = rclpy.create_node('load_client', namespace=f'/r{i + 1}', context=context)
        # depth: a robot with several outstanding requests must not lose a response
        clients.append(node.create_client(PlanMove, '/plan_move',
                                          qos_profile=QoSProfile(depth=1000)))
        nodes.append(node)
        executor.add_node(node)
    try:
        for client in clients:
            if not client.wait_for_service(timeout_sec=60.0):
                raise RuntimeError('no /plan_move service')
        records = []
        t_start = time.perf_counter()
        for k in range(requests):
            robot = k % robots
            x, target = states[robot % len(states)]
            req = PlanMove.Request()
            req.state = x
            req.q1_target, req.q2_target = target
            req.options.seed = 1000 + k
            req.options.time_budget_s = budget_s
            rec = {'request': k, 'robot': f'/r{robot + 1}', 'seed': 1000 + k,
                   'sent': time.perf_counter(), 'answered': None, 'response': None}
            future = clients[robot].call_async(req)

            def done(f, rec=rec):
                rec['answered'] = time.perf_counter()
                rec['response'] = f.result()
            future.add_done_callback(done)
            records.append(rec)
        deadline = time.monotonic() + timeout_s
        while any(r['answered'] is None for r in records) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        total = time.perf_counter() - t_start
    finally:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
    answered = [r for r in records if r['answered'] is not None]
    matched = [r for r in answered if r['response'].seed == r['seed']]
    lat = [r['answered'] - r['sent'] for r in answered]
    plan_wall = [r['response'].wall_s for r in answered]
    return {
        'robots': robots, 'sent': requests, 'answered': len(answered), 'matched': len(matched),
        'success': sum(bool(r['response'].success) for r in answered),
        'latency_s': {'p50': percentile(lat, 0.5), 'p90': percentile(lat, 0.9),
                      'max': max(lat, default=float('nan')),
                      'min': min(lat, default=float('nan'))},
        'plan_wall_s': {'median': statistics.median(plan_wall) if plan_wall else float('nan'),
                        'max': max(plan_wall, default=float('nan'))},
        'total_s': total,
        'reasons': sorted({r['response'].reason for r in answered if not r['response'].success}),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--robots', type=int, default=3)
    parser.add_argument('--requests', type=int, default=20)
    parser.add_argument('--budget', type=float, default=10.0, help='s, per-plan DE budget')
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    import rclpy
    from rclpy.context import Context

    from pr_robot_model.params import config_dir
    states = switch_states()
    exe = str(Path(sys.executable).parent / 'pr_planner')
    params = str(Path(config_dir()) / 'pr_robot.yaml')
    planner = subprocess.Popen([exe, '--ros-args', '--params-file', params],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                               start_new_session=True)
    context = Context()
    rclpy.init(args=[], context=context)
    try:
        result = run_load(context, args.robots, args.requests, args.budget, states)
    finally:
        rclpy.try_shutdown(context=context)
        planner.terminate()
        try:
            planner.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            planner.kill()
            planner.wait()
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        lat = result['latency_s']
        print(f"{result['robots']} robots, {result['sent']} requests at once: "
              f"{result['answered']} answered, {result['matched']} matched to their request, "
              f"{result['success']} succeeded")
        print(f"latency p50 {lat['p50'] * 1e3:.0f} ms, p90 {lat['p90'] * 1e3:.0f} ms, "
              f"max {lat['max'] * 1e3:.0f} ms (min {lat['min'] * 1e3:.0f} ms); plan wall "
              f"median {result['plan_wall_s']['median'] * 1e3:.0f} ms; all answered in "
              f"{result['total_s']:.2f} s")
    return 0 if result['answered'] == result['sent'] == result['matched'] else 1


if __name__ == '__main__':
    sys.exit(main())
