"""The sim node's topics without ROS: names, types, offered QoS, and a block's messages as CDR.

One description of what the rig publishes, shared by the sim node (``fourbar_rig.nodes``) and
by the bag written without a ROS graph (:mod:`fourbar_rig.realtime.offline_bag`), so a
generated bag holds what a recorder would have recorded from the node:

* per-sample topics (``gauges``, ``ideal``, ``gauges_measured``): ``sensor_msgs/JointState``
  with a fixed name list, one a sample, stamp = start + k / rate, positions in SI
  (:data:`GAUGE_NAMES`, :data:`IDEAL_NAMES`, :data:`MEASURED_NAMES`);
* ``joint_states``: ``sensor_msgs/JointState`` [crank, coupler, rocker] every D-th sample:
  angles [rad], rates [rad/s], effort [crank torque N m, 0, 0];
* ``trigger``: ``sensor_msgs/TimeReference``, header stamp = the pulse as the pickup reports it,
  ``time_ref`` = the true crank-zero instant, frame ``crank``, source ``crank_zero_index``;
* ``rig_config``: ``std_msgs/String``, the run record YAML, latched.

QoS (:func:`qos_depth`): reliable, keep-last everywhere; per-sample depth = one second of
samples, joint states max(10, ceil(joint rate)), trigger 100, status and clock 10, rig_config
depth 1 transient local; :func:`offered_qos` is that offer as a recorder sees it.  Serialisation is plain little-endian CDR with zeroed padding
(:mod:`fourbar_rig.bag.cdr_batch`), the bytes a raw subscription hands a recorder.
"""

__all__ = ['LINKS', 'GAUGE_NAMES', 'IDEAL_NAMES', 'MEASURED_NAMES', 'JOINT_NAMES', 'PER_SAMPLE',
           'TOPIC_TYPES', 'qos_depth', 'offered_qos', 'per_sample_rows', 'BlockSerializer']

import math
from collections.abc import Collection
from typing import Dict, List, Tuple

import numpy as np

from fourbar_rig.bag.cdr_batch import (SENTINEL_NSEC, SENTINEL_SEC, CdrTemplate, joint_state_cdr,
                                       sentinel_values, time_reference_cdr)
from fourbar_rig.bag.metadata_yaml import DEFAULT_QOS, INFINITE_NS
from fourbar_rig.realtime.stream import LINKS, Block

_NS = 1_000_000_000
GAUGE_NAMES = [f'{link}_strain' for link in LINKS]
IDEAL_NAMES = [f'{link}_{q}' for q in ('strain', 'w', 'w_rel') for link in LINKS]
MEASURED_NAMES = [f'{link}_volts' for link in LINKS] + [f'{link}_strain' for link in LINKS]
JOINT_NAMES = ['crank', 'coupler', 'rocker']
PER_SAMPLE = ('gauges', 'ideal', 'gauges_measured')
TOPIC_TYPES = {'gauges': 'sensor_msgs/msg/JointState', 'ideal': 'sensor_msgs/msg/JointState',
               'gauges_measured': 'sensor_msgs/msg/JointState',
               'joint_states': 'sensor_msgs/msg/JointState',
               'trigger': 'sensor_msgs/msg/TimeReference', 'rig_config': 'std_msgs/msg/String',
               'status': 'std_msgs/msg/String', 'clock': 'rosgraph_msgs/msg/Clock'}


def qos_depth(topic: str, sample_rate_hz: float, joint_state_rate_hz: float) -> int:
    """History depth [messages] the sim node offers on ``topic`` (a key of TOPIC_TYPES)."""
    if topic in PER_SAMPLE:
        return math.ceil(sample_rate_hz)
    return {'joint_states': max(10, math.ceil(joint_state_rate_hz)), 'trigger': 100,
            'rig_config': 1}.get(topic, 10)


def offered_qos(topic: str) -> dict:
    """The node's offer on ``topic`` as a recorder stores it (rmw integer enums): what the ROS
    graph reports of a publisher in another process -- reliability and durability, history
    unknown (3) with depth 0, deadline, lifespan and lease infinite -- as rosbag2 records it
    too (checked against a live recording in test/nodes/test_offline_bag.py)."""
    return dict(DEFAULT_QOS, history=3, depth=0, reliability=1,
                durability=1 if topic == 'rig_config' else 2, deadline_ns=INFINITE_NS,
                lifespan_ns=INFINITE_NS, liveliness_lease_duration_ns=INFINITE_NS)


def per_sample_rows(block: Block, topics: Collection[str]) -> Dict[str, np.ndarray]:
    """Positions (S, V) of each per-sample topic in ``topics`` present for this block."""
    g = block.gauges
    rows = {}
    if 'gauges' in topics:
        rows['gauges'] = np.column_stack([g[link]['strain'] for link in LINKS])
    if 'ideal' in topics:
        rows['ideal'] = np.column_stack([g[link][q] for q in ('strain', 'w', 'w_rel')
                                         for link in LINKS])
    if 'gauges_measured' in topics and block.measured_volts is not None:
        rows['gauges_measured'] = np.hstack([block.measured_volts, block.measured_strain])
    return rows


def _template(names: List[str], arrays: int = 1) -> CdrTemplate:
    n = len(names)
    s = sentinel_values(n * arrays)
    parts = [s[i * n:(i + 1) * n] for i in range(arrays)] + [[]] * (3 - arrays)
    return CdrTemplate.locate(joint_state_cdr(SENTINEL_SEC, SENTINEL_NSEC, '', list(names),
                                              *parts), n * arrays)


class BlockSerializer:
    """CDR of every message of a Block: ``serialize(block)`` -> {topic: [(stamp_ns, bytes)]}.

    start_time_ns : the stream's start [ns] (trigger ``time_ref`` = start + true instant);
    decimation : joint states on samples with k % decimation == 0 (torque filled);
    topics : the topic keys to produce (of TOPIC_TYPES; status and clock are the node's own).
    """

    def __init__(self, start_time_ns: int, decimation: int, topics: Collection[str]) -> None:
        self.start_time_ns = int(start_time_ns)
        self.decimation = int(decimation)
        self.topics = set(topics)
        self.templates = {'gauges': _template(GAUGE_NAMES), 'ideal': _template(IDEAL_NAMES),
                          'gauges_measured': _template(MEASURED_NAMES),
                          'joint_states': _template(JOINT_NAMES, 3)}

    def per_sample(self, block: Block,
                   only: Collection[str] | None = None) -> Dict[str, List[bytes]]:
        """Bytes of each per-sample topic's messages, in sample order (of the topics in
        ``only`` too, if given: the sim node's topics that have a subscriber)."""
        topics = self.topics if only is None else self.topics & set(only)
        return {name: self.templates[name].batch(block.stamp_ns, values)
                for name, values in per_sample_rows(block, topics).items()}

    def joint_states(self, block: Block) -> List[Tuple[int, bytes]]:
        """(stamp, bytes) of the block's joint states; its torque must be filled."""
        sel = np.flatnonzero(block.k % self.decimation == 0)
        if not sel.size or 'joint_states' not in self.topics:
            return []
        z = np.zeros(sel.size)
        values = np.column_stack([block.crank_angle[sel], block.coupler_angle[sel],
                                  block.rocker_angle[sel], block.crank_speed[sel],
                                  block.coupler_speed[sel], block.rocker_speed[sel],
                                  block.crank_torque[sel], z, z])
        stamps = block.stamp_ns[sel]
        return list(zip(stamps.tolist(), self.templates['joint_states'].batch(stamps, values)))

    def triggers(self, block: Block) -> List[Tuple[int, bytes]]:
        """(stamp, bytes) of the block's crank zero-index pulses."""
        out = []
        for ns, ideal_t in zip(block.trigger_stamp_ns.tolist(), block.trigger_ideal_t.tolist()):
            ideal_ns = self.start_time_ns + int(round(ideal_t * _NS))
            sec, nsec = divmod(int(ns), _NS)
            rsec, rnsec = divmod(ideal_ns, _NS)
            out.append((int(ns), time_reference_cdr(sec, nsec, 'crank', rsec, rnsec,
                                                    'crank_zero_index')))
        return out
