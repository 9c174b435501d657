"""Recorder component on a real DDS graph (private context, the session's isolated domain).

What a real publisher published must equal what independent readers decode from the file:
mcap's reader + mcap-ros2-support for the standard types, rclpy deserialisation for the suite's
own (pr_robot_msgs), message by message, in order.
"""

from __future__ import annotations

import math

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest
import yaml

pytestmark = pytest.mark.ros

N = 120


def _nodes(ros_context, **rec_kwargs):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    pub_node = rclpy.create_node('rec_test_pub', context=ros_context)
    rec_node = rclpy.create_node('rec_test_rec', context=ros_context, **rec_kwargs)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(pub_node)
    ex.add_node(rec_node)
    return pub_node, rec_node, ex


def _joint_state(i, stamp):
    from sensor_msgs.msg import JointState

    m = JointState()
    m.header.stamp = stamp
    m.header.frame_id = 'base_link'
    m.name = ['prismatic_joint', 'revolute_joint']
    m.position = [0.001 * i, math.pi - 0.01 * i]
    m.velocity = [0.5, -0.25 * i]
    m.effort = [float(i), 0.0]
    return m


def test_round_trip_standard_and_suite_types(ros_context, tmp_path, spin_until):
    from pr_robot_bag.ros_recorder import Recorder
    from pr_robot_msgs.msg import ControllerStatus, Plan
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from pr_robot_bag import definitions as bag_definitions
    pub_node, rec_node, ex = _nodes(ros_context)
    qos = QoSProfile(depth=N, reliability=ReliabilityPolicy.RELIABLE)
    pubs = {
        '/joint_states': pub_node.create_publisher(JointState, 'joint_states', qos),
        '/effort_controller/commands': pub_node.create_publisher(
            Float64MultiArray, 'effort_controller/commands', qos),
        '/controller/status': pub_node.create_publisher(ControllerStatus, 'controller/status',
                                                        qos),
        '/planner/plans': pub_node.create_publisher(Plan, 'planner/plans', qos),
    }
    path = tmp_path / 'rt.mcap'
    rec = Recorder(rec_node, path, topics=['joint_states', 'effort_controller/commands',
                                           'controller/status', 'planner/plans'],
                   poll_period_s=0.1, custom_data={'case': 'rt', 'seed': 3})
    try:
        assert spin_until(ex, lambda: len(rec.recorded_topics) == 4
                          and all(p.get_subscription_count() > 0 for p in pubs.values()), 15.0)
        sent: dict[str, list] = {k: [] for k in pubs}
        for i in range(N):
            stamp = pub_node.get_clock().now().to_msg()
            msgs = {
                '/joint_states': _joint_state(i, stamp),
                '/effort_controller/commands': Float64MultiArray(data=[0.5 * i, -1.0]),
            }
            st = ControllerStatus()
            st.header.stamp = stamp
            st.stage = i % 8
            st.stage_name = f'STAGE_{i % 8}'
            st.state = [0.1 * i, 0.2, 0.3, float('nan')]
            st.effort = -0.1 * i
            st.reason = 'ü' * (i % 3)
            msgs['/controller/status'] = st
            if i % 10 == 0:
                p = Plan()
                p.header.stamp = stamp
                p.success = True
                p.b1, p.b2, p.tm, p.tf, p.seed = 0.1 * i, -0.2, 1.0, 2.5, i
                msgs['/planner/plans'] = p
            for topic, m in msgs.items():
                pubs[topic].publish(m)
                sent[topic].append(m)
            ex.spin_once(timeout_sec=0.0)
        total = sum(len(v) for v in sent.values())
        assert spin_until(ex, lambda: rec.message_count >= total, 15.0), (
            rec.message_count, total)
    finally:
        rec.close()
        rec.close()  # idempotent
    assert rec.message_count == total

    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert reader.get_header().profile == 'ros2'
        assert summary.statistics.message_count == total
        by_topic: dict[str, list] = {k: [] for k in pubs}
        raw: dict[str, list] = {k: [] for k in pubs}
        for sch, ch, msg in reader.iter_messages(log_time_order=True):
            raw[ch.topic].append(msg.data)
            # DDS endpoint info and the installed .json agree on the type hash
            assert ch.metadata['topic_type_hash'] == bag_definitions.topic_type_hash(sch.name)
            assert ch.metadata['topic_type_hash'].startswith('RIHS01_')
            prof = yaml.safe_load(ch.metadata['offered_qos_profiles'])
            assert prof[0]['reliability'] == 'reliable'
        f.seek(0)
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, ch, _, obj in reader.iter_decoded_messages(
                topics=['/joint_states', '/effort_controller/commands']):
            by_topic[ch.topic].append(obj)
        meta = [m for m in reader.iter_metadata() if m.name == 'rosbag2'][-1]
    rb = yaml.safe_load(meta.metadata['serialized_metadata'])
    assert rb['custom_data'] == {'case': 'rt', 'seed': '3'}
    # standard types: independent decoder vs what was published, in order
    assert len(by_topic['/joint_states']) == N
    for m, d in zip(sent['/joint_states'], by_topic['/joint_states']):
        assert list(d.name) == list(m.name)
        assert list(d.position) == list(m.position) and list(d.velocity) == list(m.velocity)
        assert d.header.stamp.sec == m.header.stamp.sec
        assert d.header.stamp.nanosec == m.header.stamp.nanosec
    assert [list(d.data) for d in by_topic['/effort_controller/commands']] == [
        list(m.data) for m in sent['/effort_controller/commands']]
    # suite's types: rclpy deserialisation of the recorded bytes == the published message
    for topic, cls in (('/controller/status', ControllerStatus), ('/planner/plans', Plan)):
        got = [deserialize_message(b, cls) for b in raw[topic]]
        assert len(got) == len(sent[topic])
        for g, m in zip(got, sent[topic]):
            assert serialize_message(g) == serialize_message(m)  # NaN-safe equality
    # (the recorded bytes are what DDS delivered; they can differ from a local
    # serialize_message in alignment padding only, so compare re-serialised content)
    assert [serialize_message(deserialize_message(b, JointState)) for b in raw['/joint_states']
            ] == [serialize_message(m) for m in sent['/joint_states']]


def test_selection_late_topics_and_sim_time(ros_context, tmp_path, spin_until):
    from pr_robot_bag.ros_recorder import Recorder
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64MultiArray, String

    from pr_robot_bag import info as bag_info
    from pr_robot_bag import reader as bag_reader
    pub_node, rec_node, ex = _nodes(
        ros_context, parameter_overrides=[Parameter('use_sim_time', value=True)])
    qos = QoSProfile(depth=50)
    clock_pub = pub_node.create_publisher(Clock, '/clock', 10)
    a = pub_node.create_publisher(Float64MultiArray, 'sel/a', qos)
    skip = pub_node.create_publisher(Float64MultiArray, 'sel/skip_me', qos)
    other = pub_node.create_publisher(String, 'other', qos)
    path = tmp_path / 'sel.mcap'
    rec = Recorder(rec_node, path, regex=r'^/sel/', exclude='skip', poll_period_s=0.1)
    try:
        assert spin_until(ex, lambda: rec.recorded_topics == ['/sel/a'], 15.0)
        a.publish(Float64MultiArray(data=[-1.0]))  # before the first /clock: not written
        assert spin_until(ex, lambda: rec.dropped_before_clock == 1, 10.0)
        late = pub_node.create_publisher(Float64MultiArray, 'sel/late', qos)
        assert spin_until(ex, lambda: rec.recorded_topics == ['/sel/a', '/sel/late']
                          and late.get_subscription_count() > 0, 15.0)
        stamps = []
        for k in range(1, 21):
            t_ns = 7_000_000_000 + k * 10_000_000  # sim time 7.01 .. 7.20 s
            c = Clock()
            c.clock.sec, c.clock.nanosec = divmod(t_ns, 1_000_000_000)
            clock_pub.publish(c)
            assert spin_until(ex, lambda t=t_ns: rec_node.get_clock().now().nanoseconds == t,
                              5.0)
            for p in (a, skip, late):
                p.publish(Float64MultiArray(data=[float(k)]))
            other.publish(String(data='x'))
            assert spin_until(ex, lambda k=k: rec.message_count == 2 * k, 5.0)
            stamps.append(t_ns)
    finally:
        rec.close()
    msgs = list(bag_reader.read_messages(path))
    assert {m.topic for m in msgs} == {'/sel/a', '/sel/late'}
    assert [m.log_time_ns for m in msgs if m.topic == '/sel/a'] == stamps  # the sim clock
    info = bag_info.bag_info(path)
    assert info['start_ns'] == stamps[0] and info['message_count'] == 40


def test_record_params_schema_matches_config():
    from dataclasses import fields

    from pr_robot_bag.recorder_node import RecordParams, run_custom_data
    from pr_robot_model.params import load_section

    shared = load_section('/**')   # robot, the force bound, P2/D2, spin: other nodes' keys
    section = {k: v for k, v in load_section('pr_record').items() if k not in shared}
    names = {f.name: f for f in fields(RecordParams)}
    assert section and set(section) <= set(names)
    for key, value in section.items():
        assert type(value) is type(names[key].default), key  # 65536 not 65536.0, 1.0 not 1
        assert value == names[key].default, key  # one default, written once
    # per-run keys must stay out of the file: its node section would beat `-p key:=value`
    assert not {'output', 'topics', 'regex', 'all', 'exclude', 'case', 'seed'} & set(section)
    custom = run_custom_data(RecordParams(case='c', seed=4, custom_data=('a=1', 'b = x=y')))
    assert custom['case'] == 'c' and custom['seed'] == '4'
    assert custom['a'] == '1' and custom['b'] == 'x=y'
    assert custom['robot.m1'] == str(load_section('/**')['robot.m1'])
    assert any(k.startswith('pr_controller.controller.') for k in custom)
    assert 'pr_controller.robot.m1' not in custom  # shared keys stored once, unprefixed


def test_presubscribed_topic_records_from_the_first_message(ros_context, tmp_path, spin_until):
    """A named topic with a known type is subscribed before its publisher exists."""
    from pr_robot_bag.ros_recorder import Recorder, known_type
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray

    from pr_robot_bag import info as bag_info
    from pr_robot_bag import reader as bag_reader
    assert known_type('/r1/joint_states', {'joint_states': 'J', 'states': 'S'}) == 'J'
    assert known_type('/r1/xjoint_states', {'joint_states': 'J'}) is None
    pub_node, rec_node, ex = _nodes(ros_context)
    path = tmp_path / 'pre.mcap'
    types = {'early': 'std_msgs/msg/Float64MultiArray', 'lossy': 'std_msgs/msg/Float64MultiArray'}
    rec = Recorder(rec_node, path, topics=['early', 'ns/lossy', 'untyped'], topic_types=types,
                   poll_period_s=0.2)
    try:
        assert rec.subscribed_topics == ['/early', '/ns/lossy'] and rec.recorded_topics == []
        rec._timer.cancel()  # no graph poll: the first message alone must create the channel
        early = pub_node.create_publisher(Float64MultiArray, 'early', QoSProfile(depth=10))
        assert spin_until(ex, lambda: early.get_subscription_count() == 1, 15.0)
        early.publish(Float64MultiArray(data=[1.0]))
        assert spin_until(ex, lambda: rec.message_count == 1, 10.0)
        assert rec.recorded_topics == ['/early']
        # a best-effort publisher does not match the reliable pre-subscription; the poll
        # re-subscribes with the adapted QoS
        lossy = pub_node.create_publisher(
            Float64MultiArray, 'ns/lossy',
            QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
        rec._timer.reset()
        assert spin_until(ex, lambda: lossy.get_subscription_count() == 1, 15.0)
        assert spin_until(ex, lambda: (lossy.publish(Float64MultiArray(data=[2.0])),
                                       rec.message_count >= 2)[1], 10.0)
    finally:
        rec.close()
    msgs = list(bag_reader.read_messages(path))
    assert [m.topic for m in msgs][:2] == ['/early', '/ns/lossy']
    info = {t['name']: t for t in bag_info.bag_info(path)['topics']}
    assert info['/early']['type_hash'].startswith('RIHS01_')


def test_matched_topics_name_a_topic_once_its_publisher_matched(ros_context, tmp_path,
                                                               spin_until):
    """matched_topics: empty while a pre-subscribed topic has no publisher; the topic once one
    matched; announce_matches logs it once, in the line the launcher waits for."""
    from pr_robot_bag.recorder_node import MATCHED_LINE, announce_matches
    from pr_robot_bag.ros_recorder import Recorder
    from rclpy.qos import QoSProfile
    from std_msgs.msg import Float64MultiArray

    pub_node, rec_node, ex = _nodes(ros_context)
    types = {'m': 'std_msgs/msg/Float64MultiArray', 'n': 'std_msgs/msg/Float64MultiArray'}
    rec = Recorder(rec_node, tmp_path / 'm.mcap', topics=['m', 'n'], topic_types=types)
    logged: list[str] = []
    rec_node.get_logger().info = logged.append   # what announce_matches logs
    try:
        announce_matches(rec_node, rec)
        for _ in range(10):
            ex.spin_once(timeout_sec=0.02)
        assert rec.matched_topics() == [] and logged == []
        pub = pub_node.create_publisher(Float64MultiArray, 'm', QoSProfile(depth=5))
        assert spin_until(ex, lambda: rec.matched_topics() == ['/m'] and logged, 15.0)
        assert pub.get_subscription_count() == 1
        for _ in range(10):
            ex.spin_once(timeout_sec=0.02)
        assert logged == [MATCHED_LINE + '/m']
    finally:
        rec.close()


def test_a_topic_is_adapted_again_until_its_first_message(ros_context, tmp_path, spin_until):
    """A volatile publisher seen first, gone, then a transient-local one: with nothing received
    yet the subscription follows the publishers now there (transient local); before, a stale volatile stranger kept /planner/plans volatile and the
    launcher waited for a transient-local subscription until its deadline."""
    from pr_robot_bag.ros_recorder import Recorder
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from std_msgs.msg import Float64MultiArray

    pub_node, rec_node, ex = _nodes(ros_context)
    types = {'p': 'std_msgs/msg/Float64MultiArray'}
    rec = Recorder(rec_node, tmp_path / 'p.mcap', topics=['p'], topic_types=types,
                   poll_period_s=0.05)

    def durability():
        return [i.qos_profile.durability for i in rec_node.get_subscriptions_info_by_topic('/p')
                if i.node_name == rec_node.get_name()]
    try:
        stale = pub_node.create_publisher(Float64MultiArray, 'p', QoSProfile(depth=5))
        assert spin_until(ex, lambda: '/p' in rec.recorded_topics, 15.0)
        assert durability() == [DurabilityPolicy.VOLATILE]
        pub_node.destroy_publisher(stale)
        latched = pub_node.create_publisher(Float64MultiArray, 'p', QoSProfile(
            depth=5, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        assert spin_until(ex, lambda: durability() == [DurabilityPolicy.TRANSIENT_LOCAL],
                          15.0), durability()
        latched.publish(Float64MultiArray(data=[7.0]))
        assert spin_until(ex, lambda: rec.received >= 1, 15.0)
    finally:
        rec.close()


def test_logged_topics_reads_the_matched_lines(tmp_path):
    """The launcher's reader of pr_record's log: topics of every matched line, nothing else."""
    from pr_robot_bag.recorder_node import MATCHED_LINE
    from pr_robot_bringup.graph import logged_topics

    log = tmp_path / 'record.log'
    assert logged_topics(log, MATCHED_LINE) == set()   # no log yet
    log.write_text('[INFO] [1.5] [pr_record]: recording to x (topics [])\n'
                   f'[INFO] [1.6] [pr_record]: {MATCHED_LINE}/joint_states /r1/sim/status\n'
                   f'[INFO] [1.7] [r1.pr_record]: {MATCHED_LINE}/planner/plans\n'
                   f'[INFO] [1.8] [pr_sim]: not {MATCHED_LINE}/x\n')
    assert logged_topics(log, MATCHED_LINE) == {'/joint_states', '/r1/sim/status',
                                                '/planner/plans'}


def test_logged_counts_reads_each_writers_latest_count(tmp_path):
    """The launcher's reader of the nodes' ``subscribers matched:`` lines: the latest count
    per topic over every log of the launch (a later line wins, a count may drop)."""
    from pr_robot_bringup.graph import logged_counts
    from pr_robot_runtime.ros_io import SUBSCRIBERS_LINE

    assert logged_counts(tmp_path, SUBSCRIBERS_LINE) == {}
    (tmp_path / 'sim.log').write_text(
        f'[INFO] [2.0] [pr_sim]: {SUBSCRIBERS_LINE}/joint_states=1 /sim/status=1\n'
        f'[INFO] [2.5] [pr_sim]: {SUBSCRIBERS_LINE}/joint_states=3 /sim/status=2\n')
    (tmp_path / 'controller.log').write_text(
        f'[INFO] [2.2] [r1.pr_controller]: {SUBSCRIBERS_LINE}/r1/controller/status=2\n'
        f'[INFO] [2.4] [r1.pr_controller]: {SUBSCRIBERS_LINE}/r1/controller/status=1\n'
        '[INFO] [2.6] [r1.pr_controller]: controller ready\n')
    assert logged_counts(tmp_path, SUBSCRIBERS_LINE) == {
        '/joint_states': 3, '/sim/status': 2, '/r1/controller/status': 1}


def test_drain_writes_what_is_queued_at_stop(ros_context, tmp_path, spin_until):
    """Messages queued while the executor did not run are written by the stop-time drain."""
    from pr_robot_bag.ros_recorder import Recorder
    from pr_robot_bag.recorder_node import drain
    from rclpy.qos import QoSProfile
    from std_msgs.msg import Float64MultiArray

    from pr_robot_bag import reader as bag_reader
    pub_node, rec_node, ex = _nodes(ros_context)
    rec = Recorder(rec_node, tmp_path / 'drain.mcap', topics=['q'],
                   topic_types={'q': 'std_msgs/msg/Float64MultiArray'})
    pub = pub_node.create_publisher(Float64MultiArray, 'q', QoSProfile(depth=5000))
    try:
        assert spin_until(ex, lambda: pub.get_subscription_count() == 1, 15.0)
        for i in range(2000):  # no spinning meanwhile: a recorder that fell behind
            pub.publish(Float64MultiArray(data=[float(i)]))
        assert rec.received == 0
        assert drain(ex, ros_context, rec, max_s=20.0) == 2000
    finally:
        rec.close()
    got = [m.data for m in bag_reader.read_messages(tmp_path / 'drain.mcap')]
    assert len(got) == 2000


def test_recorder_writes_a_bag_directory_and_refuses_an_existing_one(ros_context, tmp_path,
                                                                      spin_until):
    """A path without .mcap is a rosbag2 bag directory; metadata.yaml comes at close."""
    from pr_robot_bag.ros_recorder import Recorder
    from rclpy.qos import QoSProfile
    from std_msgs.msg import Float64MultiArray
    import yaml

    from pr_robot_bag import reader as bag_reader
    pub_node, rec_node, ex = _nodes(ros_context)
    out = tmp_path / 'bags' / 'dirbag'
    types = {'d': 'std_msgs/msg/Float64MultiArray'}
    rec = Recorder(rec_node, out, topics=['d'], topic_types=types, custom_data={'case': 'dir'})
    pub = pub_node.create_publisher(Float64MultiArray, 'd', QoSProfile(depth=50))
    try:
        assert rec.path == out
        assert spin_until(ex, lambda: pub.get_subscription_count() == 1, 15.0)
        for i in range(20):
            pub.publish(Float64MultiArray(data=[float(i)]))
        assert spin_until(ex, lambda: rec.message_count == 20, 10.0)
        assert not (out / 'metadata.yaml').exists()
    finally:
        rec.close()
    assert sorted(p.name for p in out.iterdir()) == ['dirbag_0.mcap', 'metadata.yaml']
    meta = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['message_count'] == 20 and meta['custom_data'] == {'case': 'dir'}
    qos = meta['topics_with_message_count'][0]['topic_metadata']['offered_qos_profiles']
    assert qos[0]['reliability'] == 'reliable'  # the publisher's offer, v9 strings
    assert len(list(bag_reader.read_messages(out))) == 20
    with pytest.raises(FileExistsError):
        Recorder(rec_node, out, topics=['d'])
    assert len(list(bag_reader.read_messages(out))) == 20
