"""The recorder on sim time at t = 0: dropped before any /clock, written after a /clock of 0.

A move starts at sim time 0, and a plan asked for at its first sample (a direct move, issue 7,
or a stage 1 that ends at once) is published on planner/plans while the clock still reads 0.
It must be in the recording; messages before the first /clock still are not.
"""

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.timeout(60)]


def test_messages_at_sim_time_zero_are_kept_once_a_clock_arrived(ros_context, tmp_path,
                                                                 spin_until):
    from pr_robot_bag.ros_recorder import Recorder
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64MultiArray

    from pr_robot_bag import reader as bag_reader

    pub_node = rclpy.create_node('clock0_pub', context=ros_context)
    rec_node = rclpy.create_node('clock0_rec', context=ros_context, parameter_overrides=[
        Parameter('use_sim_time', value=True)])
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(pub_node)
    ex.add_node(rec_node)
    clock_pub = pub_node.create_publisher(Clock, '/clock', 10)
    pub = pub_node.create_publisher(Float64MultiArray, 'zero/a', QoSProfile(depth=50))
    path = tmp_path / 'zero.mcap'
    rec = Recorder(rec_node, path, regex=r'^/zero/', poll_period_s=0.1)
    try:
        assert spin_until(ex, lambda: rec.recorded_topics == ['/zero/a']
                          and clock_pub.get_subscription_count() >= 2, 15.0)
        pub.publish(Float64MultiArray(data=[1.0]))          # no /clock yet: dropped
        assert spin_until(ex, lambda: rec.dropped_before_clock == 1, 10.0)
        clock_pub.publish(Clock())                           # sim time 0
        assert spin_until(ex, lambda: rec._clock_seen, 10.0)
        pub.publish(Float64MultiArray(data=[2.0]))          # at t = 0: written
        assert spin_until(ex, lambda: rec.message_count == 1, 10.0)
        assert rec.dropped_before_clock == 1
    finally:
        rec.close()
        ex.shutdown()
        rec_node.destroy_node()
        pub_node.destroy_node()
    msgs = list(bag_reader.read_messages(path, topics=['/zero/a']))
    assert [m.log_time_ns for m in msgs] == [0]
