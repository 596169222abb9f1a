"""The sim node's messages: names, QoS, and their serialisation a block at a time.

``checked_serializer`` gives the :class:`fourbar_rig.realtime.sim_messages.BlockSerializer` the
offline bags use, checked against rclpy's deserialisation, so a block's messages -- per-sample
gauges, joint states, triggers -- become bytes for ``publish_raw`` in one numpy pass (3 us a
message instead of 14 us for a message object), the same bytes a generated bag holds.
"""
from collections.abc import Collection

import numpy as np
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState, TimeReference

from fourbar_rig.bag.cdr_batch import time_reference_cdr
from fourbar_rig.errors import ConfigError
from fourbar_rig.realtime.sim_messages import (GAUGE_NAMES, IDEAL_NAMES, JOINT_NAMES,
                                               MEASURED_NAMES, BlockSerializer)

__all__ = ['GAUGE_NAMES', 'IDEAL_NAMES', 'MEASURED_NAMES', 'qos', 'checked_serializer']

_NS = 1_000_000_000


def qos(depth: int, latched: bool = False) -> QoSProfile:
    """Reliable keep-last ``depth``; transient local when ``latched`` (rig_config)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=int(depth),
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE)


def checked_serializer(decimation: int, topics: Collection[str]) -> BlockSerializer:
    """The :class:`~fourbar_rig.realtime.sim_messages.BlockSerializer` of ``topics`` (the bytes
    the offline bags hold, so a live and a generated recording agree message for message), its
    templates checked once against rclpy's deserialisation of this ROS 2 installation: a
    mismatch is one ConfigError, never wrong data.  The serialiser's ``start_time_ns`` is the
    caller's to set (the trigger's time_ref)."""
    ser = BlockSerializer(0, decimation, topics)
    stamps = np.array([1_234_567_890_123_456_789, 5], np.int64)
    for key, names, arrays in (('gauges', GAUGE_NAMES, 1), ('ideal', IDEAL_NAMES, 1),
                               ('gauges_measured', MEASURED_NAMES, 1),
                               ('joint_states', JOINT_NAMES, 3)):
        n = len(names)
        values = np.random.default_rng(1).standard_normal((2, n * arrays))
        for b, ns, row in zip(ser.templates[key].batch(stamps, values), stamps.tolist(),
                              values.tolist()):
            got = deserialize_message(b, JointState)
            parts = [row[i * n:(i + 1) * n] for i in range(arrays)] + [[]] * (3 - arrays)
            if ([list(got.name), list(got.position), list(got.velocity), list(got.effort)]
                    != [list(names)] + parts or got.header.frame_id
                    or got.header.stamp.sec * _NS + got.header.stamp.nanosec != ns):
                raise ConfigError(f'this ROS 2 installation reads the sim node\'s {key} bytes '
                                  f'as {got!r}: its sensor_msgs/JointState does not match')
    got = deserialize_message(time_reference_cdr(1, 2, 'crank', 3, 4, 'crank_zero_index'),
                              TimeReference)
    if (got.header.stamp.sec, got.header.stamp.nanosec, got.header.frame_id, got.time_ref.sec,
            got.time_ref.nanosec, got.source) != (1, 2, 'crank', 3, 4, 'crank_zero_index'):
        raise ConfigError(f'this ROS 2 installation reads the sim node\'s trigger bytes as '
                          f'{got!r}: its sensor_msgs/TimeReference does not match')
    return ser
