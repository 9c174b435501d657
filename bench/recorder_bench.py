"""
Recorder benchmark: what ``pr_record`` sustains and costs, and how fast ``bag info`` is.

Runs (each in its own ROS domain, loopback discovery; every process ended by PID):

1. ``rate``: a JointState + Float64MultiArray publisher pair at ``--rate-hz`` each (default 1 kHz,
   the suite's lockstep rate) for ``--seconds``; reports messages recorded / published and the
   recorder's CPU share (utime + stime from /proc over the window, % of one core).
2. ``flood``: the same pair published as fast as one Python process can for ``--seconds``
   (reliable, depth 1000); reports the message rate the recorder wrote and its CPU share.
3. ``info``: ``bag info`` on a 30 s, 1 kHz two-topic file (60 000 messages): in-process
   ``bag_info.bag_info`` (median of 5) and the ``pr-robot bag info`` command (wall, incl. start-up).
4. ``lockstep``: ``pr_sim`` in lockstep mode with a stand-in controller process (answers each
   joint_states with a Float64MultiArray force at once, EventsExecutor, 1-argument callback), for
   ``--seconds`` without and then with ``pr_record`` (use_sim_time, default topics): lockstep
   steps/s in both runs, messages recorded and the recorder's CPU share. (``pr_controller`` did not
   exist when this was written; the stand-in has the same topic traffic.)

Usage: ``.venv/bin/python bench/recorder_bench.py [--seconds 10] [--rate-hz 1000] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import signal
import statistics
import subprocess
import sys
import tempfile
import time

BIN = Path(sys.executable).parent
TICK = os.sysconf('SC_CLK_TCK')

PUBLISHER = r"""
import sys, time, rclpy
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
rate, seconds = float(sys.argv[1]), float(sys.argv[2])
rclpy.init()
node = rclpy.create_node('bench_pub')
qos = QoSProfile(depth=1000)
js = node.create_publisher(JointState, 'joint_states', qos)
cmd = node.create_publisher(Float64MultiArray, 'effort_controller/commands', qos)
deadline = time.monotonic() + 30.0
while time.monotonic() < deadline and (js.get_subscription_count() == 0
                                       or cmd.get_subscription_count() == 0):
    time.sleep(0.01)
m = JointState()
m.name = ['prismatic_joint', 'revolute_joint']
m.velocity = [0.0, 0.0]
m.effort = [0.0, 0.0]
print('start', flush=True)
n = 0
t0 = time.monotonic()
period = 1.0 / rate if rate > 0 else 0.0
while True:
    now = time.monotonic()
    if now - t0 >= seconds:
        break
    if period:
        target = t0 + n * period
        if target > now:
            time.sleep(target - now)
    m.header.stamp = node.get_clock().now().to_msg()
    m.position = [float(n), 0.5]
    js.publish(m)
    cmd.publish(Float64MultiArray(data=[float(n)]))
    n += 1
print('sent', 2 * n, time.monotonic() - t0, flush=True)
time.sleep(1.0)  # let the last messages reach the recorder
"""


# Stand-in controller for the lockstep run: one command per joint_states, at once.
CONTROLLER = r"""
import math, sys, time, rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
seconds = float(sys.argv[1])
rclpy.init()
node = rclpy.create_node('bench_ctl')
pub = node.create_publisher(Float64MultiArray, 'effort_controller/commands', QoSProfile(depth=10))
n = [0]
t = [None, None]
def on_state(m):
    if t[0] is None:
        t[0] = time.monotonic()
    n[0] += 1
    q1, v1 = m.position[0], m.velocity[0]
    s = m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
    pub.publish(Float64MultiArray(data=[0.5 * math.sin(s) - q1 - 2.0 * v1]))
node.create_subscription(JointState, 'joint_states', on_state, QoSProfile(depth=10))
ex = EventsExecutor(context=node.context)
ex.add_node(node)
print('ready', flush=True)
while node.context.ok() and (t[0] is None or time.monotonic() - t[0] < seconds):
    ex.spin_once(timeout_sec=0.05)
print('steps', n[0], time.monotonic() - t[0], flush=True)
"""


def run_lockstep(seconds: float, domain: int, tmp: Path, record: bool) -> dict:
    """Lockstep pr_sim + stand-in controller, with or without pr_record."""
    from pr_robot_bag import info as bag_info
    env = _env(domain)
    repo = Path(__file__).resolve().parents[1]
    params = str(repo / 'config' / 'pr_robot.yaml')
    script = tmp / 'bench_ctl.py'
    script.write_text(CONTROLLER)
    out = tmp / 'bench_lockstep.mcap'
    procs = []
    try:
        rec = None
        if record:
            rec = subprocess.Popen([str(BIN / 'pr_record'), '--ros-args', '--params-file', params,
                                    '-p', f'output:={out}', '-p', 'use_sim_time:=true'],
                                   env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                   text=True)
            procs.append(rec)
            rec.stdout.readline()
        ctl = subprocess.Popen([sys.executable, str(script), str(seconds)], env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        procs.append(ctl)
        ctl.stdout.readline()
        sim = subprocess.Popen([str(BIN / 'pr_sim'), '--ros-args', '--params-file', params],
                               env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        procs.append(sim)
        cpu0 = _cpu_s(rec.pid) if rec else 0.0
        wall0 = time.monotonic()
        line = ''
        while not line.startswith('steps'):
            line = ctl.stdout.readline()
            if not line:
                raise RuntimeError('stand-in controller ended without a count')
        wall1 = time.monotonic()
        cpu1 = _cpu_s(rec.pid) if rec else 0.0
        _, steps, ctl_s = line.split()
    finally:
        codes = [_stop(p) for p in reversed(procs)]
    res = {'record': record, 'steps': int(steps), 'seconds': float(ctl_s),
           'steps_per_s': int(steps) / float(ctl_s)}
    if record:
        info = bag_info.bag_info(out)
        res.update(recorded=info['message_count'],
                   topics={t['name']: t['count'] for t in info['topics']},
                   sim_duration_s=info['duration_s'],
                   recorder_cpu_percent=100.0 * (cpu1 - cpu0) / (wall1 - wall0),
                   recorder_exit=codes[-1])
    return res


def _cpu_s(pid: int) -> float:
    with open(f'/proc/{pid}/stat') as f:
        parts = f.read().rsplit(')', 1)[1].split()
    return (int(parts[11]) + int(parts[12])) / TICK  # utime, stime


def _env(domain: int) -> dict:
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    return env


def _stop(p: subprocess.Popen) -> int:
    for sig, wait in ((signal.SIGINT, 10), (signal.SIGTERM, 5), (signal.SIGKILL, 5)):
        if p.poll() is not None:
            break
        p.send_signal(sig)
        try:
            p.wait(timeout=wait)
        except subprocess.TimeoutExpired:
            continue
    return p.wait()


def run_pair(rate_hz: float, seconds: float, domain: int, tmp: Path) -> dict:
    """Publish the pair at ``rate_hz`` (0 = as fast as possible) while pr_record records."""
    from pr_robot_bag import info as bag_info
    env = _env(domain)
    out = tmp / f'bench_{int(rate_hz)}.mcap'
    script = tmp / 'bench_pub.py'
    script.write_text(PUBLISHER)
    rec = subprocess.Popen([str(BIN / 'pr_record'), '--ros-args', '-p', f'output:={out}',
                            '-p', 'topics:=[joint_states, effort_controller/commands]'],
                           env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    pub = subprocess.Popen([sys.executable, str(script), str(rate_hz), str(seconds)], env=env,
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        line = pub.stdout.readline()
        if not line.startswith('start'):
            raise RuntimeError(f'publisher did not start: {line}')
        cpu0, wall0 = _cpu_s(rec.pid), time.monotonic()
        line = pub.stdout.readline()
        cpu1, wall1 = _cpu_s(rec.pid), time.monotonic()
        _, sent, pub_s = line.split()
        pub.wait(timeout=30)
    finally:
        _stop(pub)
        code = _stop(rec)
    info = bag_info.bag_info(out)
    recorded = info['message_count']
    return {'rate_hz_per_topic': rate_hz, 'seconds': float(pub_s), 'sent': int(sent),
            'recorded': recorded, 'recorded_per_s': recorded / float(pub_s),
            'recorder_cpu_percent': 100.0 * (cpu1 - cpu0) / (wall1 - wall0),
            'recorder_exit': code, 'file_bytes': info['size_bytes'],
            'bytes_per_message': info['size_bytes'] / max(1, recorded)}


def make_30s_bag(path: Path) -> None:
    """30 s of JointState + Float64MultiArray at 1 kHz each (60 000 messages)."""
    from mcap_ros2._dynamic import serialize_dynamic

    from pr_robot_bag import definitions as bag_definitions
    from pr_robot_bag import metadata as bag_metadata
    from pr_robot_bag import writer as bag_writer
    _, js = bag_definitions.message_definition('sensor_msgs/msg/JointState')
    _, fa = bag_definitions.message_definition('std_msgs/msg/Float64MultiArray')
    ejs = serialize_dynamic('sensor_msgs/msg/JointState', js)['sensor_msgs/msg/JointState']
    efa = serialize_dynamic('std_msgs/msg/Float64MultiArray', fa)[
        'std_msgs/msg/Float64MultiArray']
    with bag_writer.BagWriter(path, custom_data={'case': 'bench'}) as w:
        w.add_topic('/joint_states', 'sensor_msgs/msg/JointState', [bag_metadata.qos_profile()])
        w.add_topic('/effort_controller/commands', 'std_msgs/msg/Float64MultiArray',
                    [bag_metadata.qos_profile()])
        for i in range(30_000):
            t = i * 1_000_000
            w.write('/joint_states', ejs({
                'header': {'stamp': {'sec': t // 10**9, 'nanosec': t % 10**9}, 'frame_id': ''},
                'name': ['prismatic_joint', 'revolute_joint'], 'position': [1e-3 * i, 0.5],
                'velocity': [0.1, 0.2], 'effort': [0.3, 0.0]}), t)
            w.write('/effort_controller/commands',
                    efa({'layout': {'dim': [], 'data_offset': 0}, 'data': [0.3]}), t)


def run_info(tmp: Path) -> dict:
    from pr_robot_bag import info as bag_info
    path = tmp / 'info_30s_1khz.mcap'
    make_30s_bag(path)
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        info = bag_info.bag_info(path)
        times.append(time.perf_counter() - t0)
    assert info['message_count'] == 60_000
    cli = []
    for _ in range(3):
        t0 = time.perf_counter()
        subprocess.run([str(BIN / 'pr-robot'), 'bag', 'info', str(path)], check=True,
                       capture_output=True)
        cli.append(time.perf_counter() - t0)
    return {'messages': info['message_count'], 'file_bytes': info['size_bytes'],
            'bag_info_s_median': statistics.median(times),
            'cli_s_median': statistics.median(cli), 'cli_s_max': max(cli)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seconds', type=float, default=10.0)
    ap.add_argument('--rate-hz', type=float, default=1000.0)
    ap.add_argument('--domain', type=int, default=120 + os.getpid() % 60)
    ap.add_argument('--skip', nargs='*', default=[],
                    choices=['rate', 'flood', 'info', 'lockstep'])
    ap.add_argument('--json', action='store_true')
    args = ap.parse_args()
    out = {'cores': os.cpu_count(), 'load_avg_1min_at_start': os.getloadavg()[0]}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        if 'rate' not in args.skip:
            out['rate'] = run_pair(args.rate_hz, args.seconds, args.domain, tmp)
        if 'flood' not in args.skip:
            out['flood'] = run_pair(0.0, args.seconds, args.domain, tmp)
        if 'info' not in args.skip:
            out['info'] = run_info(tmp)
        if 'lockstep' not in args.skip:
            out['lockstep_without_recorder'] = run_lockstep(args.seconds, args.domain, tmp, False)
            out['lockstep_with_recorder'] = run_lockstep(args.seconds, args.domain, tmp, True)
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for k, v in out.items():
            print(f'{k}: {v}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
