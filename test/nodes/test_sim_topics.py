"""The sim node publishes the bytes of sim_messages.BlockSerializer (what the offline bags hold),
checked once against this installation's rclpy deserialisation (nodes/sim_topics.py)."""
import pytest
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from fourbar_rig.errors import ConfigError
from fourbar_rig.nodes import sim_topics
from fourbar_rig.nodes.sim_topics import checked_serializer


def test_the_serialiser_reads_back_through_rclpy():
    ser = checked_serializer(27, {'gauges', 'ideal', 'joint_states', 'trigger'})
    b = ser.templates['joint_states'].batch([7_000_000_123], [[1, 2, 3, 4, 5, 6, 7, 0, 0]])[0]
    got = deserialize_message(b, JointState)
    assert list(got.name) == ['crank', 'coupler', 'rocker']
    assert (list(got.position), list(got.velocity), list(got.effort)) == (
        [1, 2, 3], [4, 5, 6], [7, 0, 0])
    assert (got.header.stamp.sec, got.header.stamp.nanosec) == (7, 123)


def test_a_layout_this_installation_reads_otherwise_is_one_error(monkeypatch):
    """As if this ROS 2's JointState read the bytes with other names: refused, not published."""
    monkeypatch.setattr(sim_topics, 'IDEAL_NAMES', ['a'] * 6)
    with pytest.raises(ConfigError, match="reads the sim node's ideal bytes"):
        checked_serializer(27, {'gauges', 'ideal'})
