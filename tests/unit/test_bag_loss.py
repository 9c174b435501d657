"""Loss accounting by lockstep pairing (pr_robot_bag.loss), without ROS."""

from __future__ import annotations

from mcap_ros2._dynamic import serialize_dynamic

from pr_robot_bag import definitions as bag_definitions
from pr_robot_bag import loss as bag_loss

JS = 'sensor_msgs/msg/JointState'


def _js(stamp_ns: int) -> bytes:
    _, text = bag_definitions.message_definition(JS)
    enc = serialize_dynamic(JS, text)[JS]
    sec, nsec = divmod(stamp_ns, 1_000_000_000)
    return enc({'header': {'stamp': {'sec': sec, 'nanosec': nsec}, 'frame_id': 'b'},
                'name': [], 'position': [], 'velocity': [], 'effort': []})


def test_stamp_of_serialized_joint_state():
    assert bag_loss.sample_stamp_ns(_js(12_345_678_901)) == 12_345_678_901
    big = b'\x00\x00\x00\x00' + (3).to_bytes(4, 'big') + (7).to_bytes(4, 'big')
    assert bag_loss.sample_stamp_ns(big) == 3_000_000_007
    assert bag_loss.sample_stamp_ns(b'\x00\x01') is None


def test_pairing_counts_distinct_stamps_per_namespace():
    p = bag_loss.LockstepPairing()
    for k in range(10):
        p.observe('/r1/joint_states', _js(k))
        p.observe('/r2/joint_states', _js(k))
        if k == 4:
            p.observe('/r1/joint_states', _js(k))   # a re-send: counts once
        if k not in (3, 7):
            p.observe('/r1/effort_controller/commands', b'\x00\x01\x00\x00')
        p.observe('/r2/effort_controller/commands', b'\x00\x01\x00\x00')
        p.observe('/r1/controller/status', b'')
    p.observe('/r2/effort_controller/commands', b'\x00\x01\x00\x00')   # one more command
    # r1: 10 samples, 8 commands; the newest sample is not counted (an idle lockstep controller
    # leaves it unanswered), so 1 command is reported lost
    assert p.lost() == {'/r1/effort_controller/commands': 1, '/r2/joint_states': 1}
    assert p.checked() == ['/r1', '/r2']
    keys = bag_loss.custom_data(p.lost(), bag_loss.METHOD, p.checked(), 5)
    assert keys['recording.lost_total'] == '2'
    assert keys['recording.dropped_before_clock'] == '5'
    back = bag_loss.from_custom_data(keys)
    assert back['lost'] == p.lost() and back['total'] == 2 and back['checked'] == '/r1,/r2'
    assert '1 on /r1/effort_controller/commands' in bag_loss.summary_line(back)
    assert bag_loss.from_custom_data({'case': 'x'}) is None
    assert 'not accounted' in bag_loss.summary_line(None)


def test_the_newest_sample_left_unanswered_is_no_loss():
    p = bag_loss.LockstepPairing()
    for k in range(5):
        p.observe('/joint_states', _js(k))
        if k < 4:   # the last sample of an idle graph is not answered
            p.observe('/effort_controller/commands', b'\x00\x01\x00\x00')
    assert p.lost() == {}
    p.observe('/joint_states', _js(5))   # now two unanswered: one is a loss
    assert p.lost() == {'/effort_controller/commands': 1}
