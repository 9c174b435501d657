"""End-to-end: ``pr_record`` and ``pr-robot bag`` as processes (isolated ROS domain, ended by PID).

- SIGINT to ``pr_record`` gives a finished file the indexed reader opens, with no gap in a
  1 kHz sequence-numbered stream;
- SIGKILL mid-run: ``bag recover`` keeps everything but (at most) the open chunk;
- ``bag play --clock`` drives a fresh sim-time subscriber with the recorded bytes and timing,
  and ``--rate 10`` is ~10x faster;
- ``bag info/export/plot/recover`` on a move shaped like a recorded one (offline simulator).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import signal
import struct
import subprocess
import sys
import time

from mcap.reader import make_reader
import numpy as np
import pytest

from pr_robot_bag import definitions as bag_definitions
from pr_robot_bag import info as bag_info
from pr_robot_bag import metadata as bag_metadata
from pr_robot_bag import reader as bag_reader
from pr_robot_bag import writer as bag_writer

pytestmark = pytest.mark.e2e

BIN = Path(sys.executable).parent
RECORD_TOPICS = '[joint_states, effort_controller/commands]'

# A 1 kHz publisher of sequence-numbered JointState (position[0] = seq, header.stamp = wall
# time of the publish) and Float64MultiArray commands; runs until SIGINT.
PUBLISHER = r"""
import time, rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
rclpy.init()
node = rclpy.create_node('bag_e2e_pub')
qos = QoSProfile(depth=1000)  # deep enough that a recorder stalled <= 0.5 s loses nothing
js = node.create_publisher(JointState, 'joint_states', qos)
cmd = node.create_publisher(Float64MultiArray, 'effort_controller/commands', qos)
seq = [0]
def tick():
    m = JointState()
    t = time.time_ns()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(t, 1_000_000_000)
    m.name = ['prismatic_joint', 'revolute_joint']
    m.position = [float(seq[0]), 0.5]
    m.velocity = [0.0, 0.0]
    m.effort = [0.0, 0.0]
    js.publish(m)
    cmd.publish(Float64MultiArray(data=[float(seq[0])]))
    seq[0] += 1
node.create_timer(0.001, tick)
ex = EventsExecutor(context=node.context)
ex.add_node(node)
print('publishing', flush=True)
try:
    while node.context.ok():
        ex.spin_once(timeout_sec=0.1)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
print('published', seq[0], flush=True)
"""


def _seqs(path: Path) -> tuple[list[int], list[int]]:
    """Sequence numbers and publish wall stamps (ns) of the recorded joint_states."""
    from mcap_ros2.decoder import DecoderFactory

    seqs, stamps = [], []
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, _, _, m in reader.iter_decoded_messages(topics=['/joint_states']):
            seqs.append(int(m.position[0]))
            stamps.append(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec)
    return seqs, stamps


def _start_pair(processes, tmp_path, out, *extra):
    script = tmp_path / 'bag_e2e_pub.py'
    script.write_text(PUBLISHER)
    pub = processes.start([sys.executable, str(script)], name='pub')
    rec = processes.start([str(BIN / 'pr_record'), '--ros-args', '-p', f'output:={out}',
                           '-p', f'topics:={RECORD_TOPICS}', '-p', 'case:=e2e', '-p', 'seed:=11',
                           *extra], name='pr_record')
    assert rec.wait_for_output('recording to', 30.0), processes.describe()
    assert pub.wait_for_output('publishing', 30.0), processes.describe()
    return pub, rec


def _scanned_count(path: Path) -> int:
    try:
        return bag_info.bag_info(path)['message_count']
    except (OSError, ValueError):
        return 0


def test_sigint_gives_finished_file_without_gaps(processes, tmp_path):
    from rosutil import wait_until

    out = tmp_path / 'sigint.mcap'
    pub, rec = _start_pair(processes, tmp_path, out)
    assert wait_until(lambda: _scanned_count(out) > 4000, 40.0), processes.describe()
    assert processes.stop(rec) == 0, rec.output()  # SIGINT first: must end there, exit 0
    assert 'finished' in rec.output()
    processes.stop(pub)
    with open(out, 'rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()  # raises if the file was not finished
        assert summary is not None and summary.statistics.message_count > 4000
        assert reader.get_header().profile == 'ros2'
    seqs, _ = _seqs(out)
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))  # every message, in order
    info = bag_info.bag_info(out)
    assert info['indexed']
    assert info['metadata']['rosbag2']['custom_data']['case'] == 'e2e'
    assert info['metadata']['rosbag2']['custom_data']['seed'] == '11'
    assert info['metadata']['rosbag2']['custom_data']['robot.m1'] == '1.0'
    rates = {t['name']: t['rate_hz'] for t in info['topics']}
    times = [m.log_time_ns for m in bag_reader.read_messages(out, ['/joint_states'])]
    assert rates['/joint_states'] == pytest.approx(
        (len(times) - 1) / ((times[-1] - times[0]) * 1e-9), rel=1e-9)
    assert 500.0 < rates['/joint_states'] < 1100.0  # a 1 kHz timer, slower on a loaded machine


@pytest.mark.parametrize('signals', [(signal.SIGTERM,), (signal.SIGINT, signal.SIGINT,
                                                         signal.SIGTERM)])
def test_sigterm_or_repeated_signals_give_finished_file(processes, tmp_path, signals):
    from rosutil import wait_until

    out = tmp_path / 'sigterm.mcap'
    pub, rec = _start_pair(processes, tmp_path, out)
    assert wait_until(lambda: _scanned_count(out) > 1000, 40.0), processes.describe()
    for sig in signals:  # back to back: the later ones arrive while the file is being finished
        os.kill(rec.pid, sig)
    assert rec.popen.wait(timeout=15) == 0, rec.output()
    processes.stop(pub)
    info = bag_info.bag_info(out)
    assert info['indexed'] and info['message_count'] > 1000


def test_sigkill_then_recover_loses_at_most_the_open_chunk(processes, tmp_path):
    from rosutil import wait_until

    out = tmp_path / 'killed.mcap'
    pub, rec = _start_pair(processes, tmp_path, out)
    assert wait_until(lambda: _scanned_count(out) > 6000, 40.0), processes.describe()
    os.kill(rec.pid, signal.SIGKILL)
    t_kill = time.time_ns()
    assert rec.popen.wait(timeout=10) == -signal.SIGKILL
    processes.stop(pub)
    with open(out, 'rb') as f, pytest.raises(Exception):
        make_reader(f).get_summary()  # no footer: the indexed reader refuses it
    res = subprocess.run([str(BIN / 'pr-robot'), 'bag', 'recover', str(out)], env=processes.env,
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    fixed = out.with_name('killed.recovered.mcap')
    info = bag_info.bag_info(fixed)
    assert info['indexed'] and info['message_count'] > 6000
    seqs, stamps = _seqs(fixed)
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))
    # Lost = what the recorder had taken after the last recovered message. pr_record runs on
    # wall time here, so its log times say when it took each message: the loss spans
    # (t_kill - last recovered log time) of the recorder's own intake, however far it lagged
    # behind the publisher. The writer closes a chunk at 64 KiB or after 1 s, so the loss is
    # under 1 s and under 64 KiB of records at the intake rate before the kill.
    with open(fixed, 'rb') as f:
        msgs = [(m.log_time, len(m.data) + 31) for _, _, m in make_reader(f).iter_messages()]
    log_t = np.array([t for t, _ in msgs])
    lost_s = (t_kill - log_t.max()) * 1e-9
    recent = log_t >= log_t.max() - 500_000_000  # intake over the last 0.5 s kept
    bytes_per_s = sum(n for (_, n), r in zip(msgs, recent) if r) / 0.5
    lost_bytes = lost_s * bytes_per_s
    lost_pub_s = (t_kill - stamps[-1]) * 1e-9  # incl. what was still queued for the recorder
    print(f"SIGKILL loss: {lost_s * 1e3:.0f} ms of the recorder's intake "
          f'(~{lost_bytes / 1024:.0f} KiB of records, ~{lost_s * 2000:.0f} messages); '
          f'{lost_pub_s * 1e3:.0f} ms behind the publisher')
    assert 0.0 <= lost_s <= bag_writer.DEFAULT_FLUSH_PERIOD_S + 0.1  # + kill latency
    assert lost_bytes <= 1.25 * bag_writer.DEFAULT_CHUNK_SIZE  # one open chunk (rate estimate)


# ---------------------------------------------------------------------------------------------
# play
# ---------------------------------------------------------------------------------------------

PLAY_N = 400
PLAY_DT_NS = 5_000_000  # 200 Hz
PLAY_T0_NS = 5_000_000_000  # the bag's clock starts at 5 s (a sim-time recording)


def _play_bag(path: Path, n: int = PLAY_N, dt_ns: int = PLAY_DT_NS) -> list[tuple[int, bytes]]:
    from mcap_ros2._dynamic import serialize_dynamic

    _, text = bag_definitions.message_definition('sensor_msgs/msg/JointState')
    enc = serialize_dynamic('sensor_msgs/msg/JointState', text)['sensor_msgs/msg/JointState']
    out = []
    with bag_writer.BagWriter(path) as w:
        w.add_topic('/joint_states', 'sensor_msgs/msg/JointState', [bag_metadata.qos_profile()])
        for i in range(n):
            t = PLAY_T0_NS + i * dt_ns
            data = enc({'header': {'stamp': {'sec': t // 10**9, 'nanosec': t % 10**9},
                                   'frame_id': ''}, 'name': ['prismatic_joint'],
                        'position': [float(i)], 'velocity': [], 'effort': []})
            w.write('/joint_states', data, t)
            out.append((t, data))
    return out


def _play_and_receive(processes, ros_context, bag: Path, *args: str, expect: int = PLAY_N):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile
    from rosutil import spin_until
    from sensor_msgs.msg import JointState

    node = rclpy.create_node('bag_play_probe', context=ros_context,
                             parameter_overrides=[Parameter('use_sim_time', value=True)])
    got = []

    def on_msg(data: bytes, info: dict) -> None:
        # DDS reception time (system clock): independent of how late this executor runs the
        # callback on a loaded machine; 2-argument callbacks are fine on the ST executor
        got.append((info['received_timestamp'] * 1e-9, data, node.get_clock().now().nanoseconds))

    node.create_subscription(JointState, '/joint_states', on_msg, QoSProfile(depth=1000),
                             raw=True)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    try:
        play = processes.start([str(BIN / 'pr-robot'), 'bag', 'play', str(bag), '--clock',
                                '--wait-for-subscribers', '30', '--delay', '0.5', *args],
                               name='play')
        assert spin_until(ex, lambda: play.poll() is not None and len(got) >= expect, 120.0,
                          step_s=0.001), (len(got), processes.describe())
        spin_until(ex, lambda: False, 0.2, step_s=0.001)  # drain what is still queued
        assert play.poll() == 0, play.output()
    finally:
        ex.shutdown()
        node.destroy_node()
    return got


@pytest.mark.serial   # wall-clock timing of the player (25 ms p95)
def test_play_clock_timing_and_rate(processes, ros_context, tmp_path):
    bag = tmp_path / 'play.mcap'
    sent = _play_bag(bag)
    got = _play_and_receive(processes, ros_context, bag)
    assert [d for _, d, _ in got] == [d for _, d in sent]  # same bytes, same order
    wall = np.array([w for w, _, _ in got])
    bag_s = np.array([(t - sent[0][0]) * 1e-9 for t, _ in sent])
    err = (wall - wall[0]) - bag_s
    err -= np.median(err)
    abs_ms = np.abs(err) * 1e3
    print(f'play timing error: p50 {np.median(abs_ms):.2f} ms, '
          f'p95 {np.percentile(abs_ms, 95):.2f} ms, max {abs_ms.max():.2f} ms')
    # stated tolerance: 25 ms p95, 250 ms max. Measured p95 0.7-4.3 ms at load average ~5 on
    # 2 cores, 16-20 ms at load 13-14; a player that ignores timing is off by up to 2 s.
    assert np.percentile(np.abs(err), 95) <= 0.025
    assert np.abs(err).max() <= 0.250
    # the sim-time probe's clock follows the bag: /clock is published before each message, so
    # when a message is handled the probe's clock is never more than one 100 Hz clock period
    # behind its log time (it can be ahead if the executor handled later /clock messages first)
    sim = np.array([c for _, _, c in got])
    behind = np.array([t for t, _ in sent]) - sim
    assert np.all(sim > 0)
    assert np.all(behind <= 10_000_000)
    assert np.median(np.abs(behind)) <= 10_000_000
    span_1 = wall[-1] - wall[0]
    assert span_1 == pytest.approx(bag_s[-1], rel=0.05)
    # --rate 10 on a 10 s, 20 Hz bag: ~1 s (few messages per second, so a loaded machine
    # cannot make the player CPU-bound; the span then measures the rate alone)
    slow = tmp_path / 'slow.mcap'
    sent_slow = _play_bag(slow, n=200, dt_ns=50_000_000)
    got10 = _play_and_receive(processes, ros_context, slow, '--rate', '10', expect=200)
    assert [d for _, d, _ in got10] == [d for _, d in sent_slow]
    span_10 = got10[-1][0] - got10[0][0]
    print(f'play span: rate 1 {span_1:.3f} s (bag 1.995 s), rate 10 {span_10:.3f} s (bag 9.95 s)')
    assert span_10 == pytest.approx(9.95 / 10.0, rel=0.1)
    # --start-offset 1.5 s keeps the last 100 messages; --loop --max-loops 2 plays them twice
    got_loop = _play_and_receive(processes, ros_context, bag, '--rate', '5', '--start-offset',
                                 '1.5', '--loop', '--max-loops', '2', expect=200)
    tail = [d for _, d in sent[300:]]
    assert [d for _, d, _ in got_loop] == tail + tail


# ---------------------------------------------------------------------------------------------
# info / export / plot / recover on a move
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope='module')
def move_bag(tmp_path_factory):
    import bagsynth

    path = tmp_path_factory.mktemp('move') / 'case1.mcap'
    return bagsynth.write_move_bag(path, case='case1', seed=0, every=10)  # 100 Hz: lean tests


def _cli(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / 'pr-robot'), 'bag', *args], capture_output=True,
                          text=True, timeout=timeout)


def test_info_export_plot_recover_cli(move_bag, tmp_path):
    path = Path(move_bag['path'])
    res = _cli('info', str(path), '--json')
    assert res.returncode == 0, res.stderr
    info = json.loads(res.stdout)
    counts = move_bag['counts']
    assert info['message_count'] == sum(counts.values())
    assert {t['name']: t['count'] for t in info['topics']} == counts
    assert info['duration_s'] == pytest.approx(float(move_bag['result'].t[-1]), abs=1e-6)
    assert {t['name']: t['type'] for t in info['topics']}['/planner/plans'] == \
        'pr_robot_msgs/msg/Plan'
    assert info['metadata']['rosbag2']['custom_data']['case'] == 'case1'
    text = _cli('info', str(path))
    assert text.returncode == 0 and 'Topic: /controller/status' in text.stdout

    res = _cli('export', str(path), '--csv', str(tmp_path / 'csv'))
    assert res.returncode == 0, res.stderr
    lines = (tmp_path / 'csv' / 'controller__status.csv').read_text().splitlines()
    assert len(lines) == counts['/controller/status'] + 1 and 'stage_name' in lines[0]

    png = tmp_path / 'case1.png'
    res = _cli('plot', str(path), '-o', str(png))
    assert res.returncode == 0, res.stderr
    assert 'plan overlaid' in res.stdout
    head = png.read_bytes()[:24]
    assert head[:8] == b'\x89PNG\r\n\x1a\n'
    w, h = struct.unpack('>II', head[16:24])
    assert w > 600 and h > 600 and png.stat().st_size > 30_000

    cut = tmp_path / 'cut.mcap'
    data = path.read_bytes()
    cut.write_bytes(data[:len(data) // 2])
    res = _cli('recover', str(cut), '-o', str(tmp_path / 'fixed.mcap'))
    assert res.returncode == 0, res.stderr
    fixed = bag_info.bag_info(tmp_path / 'fixed.mcap')
    assert fixed['indexed'] and 0.3 * info['message_count'] < fixed['message_count'] < \
        0.7 * info['message_count']


def test_cli_errors(tmp_path):
    assert _cli('info', str(tmp_path / 'missing.mcap')).returncode == 1
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(b'not an mcap file at all')
    assert _cli('info', str(junk)).returncode == 1
    assert _cli('recover', str(junk)).returncode == 1
    assert _cli('frobnicate', str(junk)).returncode == 2


def test_plot_arrays_reproduce_the_run(move_bag):
    """bag plot's decoding returns the simulated trace itself (time base: header stamps)."""
    from pr_robot_bringup.verb.bag import plot as bag_plot

    res = move_bag['result']
    idx = np.asarray(move_bag['samples'])
    arr = bag_plot.run_arrays(move_bag['path'])
    assert arr['time_base'] == 'header.stamp'
    assert arr['t'] == pytest.approx(np.asarray(res.t)[idx], abs=1e-9)
    assert np.array_equal(arr['x'], np.asarray(res.x)[idx])
    assert np.array_equal(arr['tau1'][:-1], np.asarray(res.tau1)[idx][:-1])
    want = [(t, label) for t, label in res.events() if label != 'stage 1' or t > 0.0]
    got = [(t, label) for t, label in arr['events'] if label != 'stage 1' or t > 0.0]
    assert [label for _, label in got] == [label for _, label in want]
    assert [t for t, _ in got] == pytest.approx([t for t, _ in want], abs=1e-9)
    ref_t, ref_q = arr['reference']
    off_t, off_q = res.reference(400)
    assert ref_t == pytest.approx(off_t, abs=1e-9) and ref_q == pytest.approx(off_q, abs=1e-12)


# ---------------------------------------------------------------------------------------------
# bag directories, play options, bad input (issue 14 items 2-3)
# ---------------------------------------------------------------------------------------------


def test_pr_record_writes_a_bag_directory_and_never_overwrites(processes, tmp_path):
    from rosutil import wait_until

    out = tmp_path / 'run1'  # no .mcap: a rosbag2 bag directory
    pub, rec = _start_pair(processes, tmp_path, out)
    mcap = out / 'run1_0.mcap'
    assert wait_until(lambda: _scanned_count(mcap) > 500, 40.0), processes.describe()
    assert not (out / 'metadata.yaml').exists()  # written at the end, as rosbag2 does
    assert processes.stop(rec) == 0, rec.output()
    processes.stop(pub)
    assert sorted(p.name for p in out.iterdir()) == ['metadata.yaml', 'run1_0.mcap']
    info = bag_info.bag_info(out)
    assert info['indexed'] and info['message_count'] > 500
    assert info['metadata']['rosbag2']['custom_data']['case'] == 'e2e'
    seqs, _ = _seqs(mcap)
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))
    before = mcap.read_bytes()
    again = processes.start([str(BIN / 'pr_record'), '--ros-args', '-p', f'output:={out}'],
                            name='pr_record_again')
    assert again.popen.wait(timeout=30) == 1
    assert f'pr_record: error: {out} exists; a bag is never overwritten' in again.output()
    assert mcap.read_bytes() == before


def _v8_bag(tmp_path: Path) -> Path:
    """A bag written by rosbags (metadata version 8: QoS as strings of rmw integers)."""
    from mcap_ros2._dynamic import serialize_dynamic
    from rosbags.rosbag2 import Writer
    from rosbags.rosbag2.writer import StoragePlugin
    from rosbags.typesys import Stores, get_typestore

    _, text = bag_definitions.message_definition('sensor_msgs/msg/JointState')
    enc = serialize_dynamic('sensor_msgs/msg/JointState', text)['sensor_msgs/msg/JointState']
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    store = get_typestore(Stores.ROS2_JAZZY)
    never = QosTime(0, 0)
    latched = Qos(QosHistory.UNKNOWN, 0, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
                  never, never, QosLiveliness.AUTOMATIC, never, False)
    path = tmp_path / 'v8'
    w = Writer(path, version=8, storage_plugin=StoragePlugin.MCAP)
    w.open()
    src = w.add_connection('/src_js', 'sensor_msgs/msg/JointState', typestore=store,
                           offered_qos_profiles=[latched])
    other = w.add_connection('/other', 'sensor_msgs/msg/JointState', typestore=store,
                             offered_qos_profiles=[latched])
    for i in range(PLAY_N):
        t = PLAY_T0_NS + i * PLAY_DT_NS
        data = enc({'header': {'stamp': {'sec': t // 10**9, 'nanosec': t % 10**9},
                               'frame_id': ''}, 'name': ['prismatic_joint'],
                    'position': [float(i)], 'velocity': [], 'effort': []})
        w.write(src, t, data)
        w.write(other, t, data)
    w.close()
    return path


def test_play_remap_exclude_duration_on_a_v8_bag(processes, ros_context, tmp_path):
    import yaml

    bag = _v8_bag(tmp_path)
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    qos = meta['topics_with_message_count'][0]['topic_metadata']['offered_qos_profiles']
    assert meta['version'] == 8 and isinstance(qos, str)  # v8: a YAML string ...
    assert yaml.safe_load(qos)[0]['durability'] == 1  # ... of rmw integers (transient local)
    # the player offers what was recorded: a transient-local publisher
    from pr_robot_bringup.verb.bag import play as bag_play

    info = bag_info.bag_info(bag)
    entry = next(t for t in info['topics'] if t['name'] == '/src_js')
    assert bag_play._qos_for('/src_js', entry, info).durability.name == 'TRANSIENT_LOCAL'
    n = int(0.2e9 // PLAY_DT_NS) + 1  # --playback-duration 0.2 s of a 200 Hz topic
    got = _play_and_receive(processes, ros_context, bag, '--remap', '/src_js:=/joint_states',
                            '--exclude-topics', 'other', '--playback-duration', '0.2',
                            expect=n)
    assert [int(p) for p in _positions(got)] == list(range(n))


def _positions(got) -> list[float]:
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    return [deserialize_message(d, JointState).position[0] for _, d, _ in got]


def test_play_start_paused_resumes_on_its_service(processes, ros_context, tmp_path):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile
    from rosutil import spin_until
    from sensor_msgs.msg import JointState
    from std_srvs.srv import SetBool

    bag = tmp_path / 'p.mcap'
    _play_bag(bag, n=50)
    node = rclpy.create_node('bag_pause_probe', context=ros_context)
    got = []
    node.create_subscription(JointState, '/paused_js', got.append, QoSProfile(depth=100))
    client = node.create_client(SetBool, '/pr_bag_play/pause')
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    try:
        play = processes.start([str(BIN / 'pr-robot'), 'bag', 'play', str(bag),
                                '--start-paused', '--wait-for-subscribers', '30',
                                '--ros-args', '-r', '/joint_states:=/paused_js'], name='play')
        assert spin_until(ex, lambda: client.service_is_ready(), 60.0), processes.describe()
        assert play.wait_for_output('paused: resume with', 60.0), play.output()
        spin_until(ex, lambda: False, 1.0)
        assert got == []  # paused: nothing published
        fut = client.call_async(SetBool.Request(data=False))
        assert spin_until(ex, lambda: fut.done() and len(got) == 50, 60.0), (
            len(got), play.output())
        assert fut.result().success
        assert spin_until(ex, lambda: play.poll() is not None, 30.0)
        assert play.poll() == 0, play.output()
        assert [m.position[0] for m in got] == [float(i) for i in range(50)]
    finally:
        ex.shutdown()
        node.destroy_node()


def test_bad_input_one_line_no_traceback(move_bag, tmp_path):
    path = move_bag['path']
    cases = [
        (('play', path, '--topics', '/nope'), 1, 'no topic /nope in the bag (it has: '),
        (('play', path, '--rate', '-1e3'), 2, '--rate -1000 is outside the allowed 0.001..1000'),
        (('play', path, '--start-offset', '-inf'), 2, "must be finite: '-inf'"),
        (('play', path, '--remap', 'a=b'), 2, '--remap takes FROM:=TO'),
        (('export', path, '--csv', str(tmp_path / 'c'), '--topics', 'nope'), 1,
         'no topic /nope in the bag'),
        (('info', str(tmp_path / 'missing')), 1, 'no such file or directory'),
        (('info', path, path + '.x'), 1, 'no such file or directory'),
        (('recover', path, '-o', path), 1, '(same file); refusing to write over the input'),
    ]
    for args, code, words in cases:
        res = _cli(*args)
        assert res.returncode == code, (args, res.stderr)
        assert 'Traceback' not in res.stderr and words in res.stderr, (args, res.stderr)
        if code == 1:
            assert len(res.stderr.strip().splitlines()) == 1, (args, res.stderr)


def test_info_closed_pipe_topic_names_sort_and_progress(move_bag, tmp_path):
    path = move_bag['path']
    proc = subprocess.Popen([str(BIN / 'pr-robot'), 'bag', 'info', path, '--verbose'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # `bag info | head -0`: the reader is gone before the first write
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0 and err == b'', err.decode()
    res = _cli('info', path, '-t', '--sort', 'count')
    assert res.returncode == 0
    counts = move_bag['counts']
    assert res.stdout.split() == sorted(counts, key=lambda t: counts[t])
    env = dict(os.environ, PR_ROBOT_BAG_PROGRESS_S='0')
    res = subprocess.run([str(BIN / 'pr-robot'), 'bag', 'export', path, '--csv',
                          str(tmp_path / 'csv')], capture_output=True, text=True, env=env,
                         timeout=120)
    assert res.returncode == 0, res.stderr
    assert 'exporting: ' in res.stderr and '% (' in res.stderr
    assert 'exporting' not in res.stdout
