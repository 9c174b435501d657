"""
Loss is never silent (issue 14.1): a recorder whose subscriptions keep 5 messages misses most
of a burst of commands; the bag itself (custom_data, the pr_robot_recording record) and
``bag info`` say how many on which topic. Without the burst the same check reports none.
"""

from __future__ import annotations

import time

import pytest

pytestmark = pytest.mark.ros

N = 200


def _run(ros_context, tmp_path, spin_until, name: str, burst: bool):
    from pr_robot_bag.recorder_node import SUITE_TYPES
    from pr_robot_bag.ros_recorder import Recorder
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    pub_node = rclpy.create_node(f'loss_pub_{name}', context=ros_context)
    rec_node = rclpy.create_node(f'loss_rec_{name}', context=ros_context)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(pub_node)
    ex.add_node(rec_node)
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    js = pub_node.create_publisher(JointState, f'{name}/joint_states', qos)
    cmd = pub_node.create_publisher(Float64MultiArray, f'{name}/effort_controller/commands', qos)
    path = tmp_path / f'{name}.mcap'
    rec = Recorder(rec_node, path, topics=[f'{name}/joint_states',
                                           f'{name}/effort_controller/commands'],
                   topic_types=SUITE_TYPES, qos_depth=5, lockstep_pairing=True,
                   poll_period_s=0.1)
    try:
        assert spin_until(ex, lambda: js.get_subscription_count() == 1
                          and cmd.get_subscription_count() == 1, 15.0)
        for i in range(N):
            m = JointState()
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(1_000_000 * i, 1_000_000_000)
            m.name = ['prismatic_joint', 'revolute_joint']
            m.position = [0.0, 0.0]
            js.publish(m)
            if i % 10 == 9:   # re-send of a sample: the same stamp counts once
                js.publish(m)
            if not burst:
                cmd.publish(Float64MultiArray(data=[float(i)]))
            want = rec.received + 1 + (i % 10 == 9) + (not burst)
            assert spin_until(ex, lambda w=want: rec.received >= w, 10.0)
        if burst:   # the recorder does not spin: its 5-deep queue keeps the last few
            for i in range(N):
                cmd.publish(Float64MultiArray(data=[float(i)]))
            time.sleep(0.5)
        last, quiet = -1, time.monotonic()
        while time.monotonic() - quiet < 0.5:   # take whatever arrived
            ex.spin_once(timeout_sec=0.05)
            if rec.received != last:
                last, quiet = rec.received, time.monotonic()
    finally:
        rec.close()
        pub_node.destroy_node()
        rec_node.destroy_node()
    return path


def test_a_burst_lost_by_the_recorder_is_reported_in_the_bag(ros_context, tmp_path,
                                                            spin_until):
    from pr_robot_bringup.cli import main as cli_main

    from pr_robot_bag import info as bag_info
    from pr_robot_bag import loss as bag_loss

    path = _run(ros_context, tmp_path, spin_until, 'burst', burst=True)
    info = bag_info.bag_info(path)
    counts = {t['name']: t['count'] for t in info['topics']}
    got = counts.get('/burst/effort_controller/commands', 0)
    assert counts['/burst/joint_states'] == N + N // 10
    assert got < N // 2   # the 5-deep queue overflowed
    loss = info['loss']
    lost = N - 1 - got   # the newest sample is not counted (loss.py)
    assert loss['lost'] == {'/burst/effort_controller/commands': lost}
    assert loss['total'] == lost and 'lockstep pairing' in loss['method']
    custom = info['metadata']['rosbag2']['custom_data']   # the bag's own metadata
    assert custom['recording.lost./burst/effort_controller/commands'] == str(lost)
    assert info['metadata'][bag_loss.RECORD_NAME]['recording.lost_total'] == str(lost)
    text = bag_info.format_info(info)
    assert f'Lost:              {lost} messages lost: {lost} on ' \
           '/burst/effort_controller/commands' in text
    assert cli_main(['bag', 'info', str(path)]) == 0


def test_no_loss_is_reported_as_none(ros_context, tmp_path, spin_until):
    from pr_robot_bag import info as bag_info

    path = _run(ros_context, tmp_path, spin_until, 'calm', burst=False)
    info = bag_info.bag_info(path)
    assert {t['name']: t['count'] for t in info['topics']}['/calm/effort_controller/commands'] \
        == N
    assert info['loss']['total'] == 0 and info['loss']['lost'] == {}
    assert info['loss']['checked'] == '/calm'
    assert 'Lost:              none detected' in bag_info.format_info(info)
