"""MCAP bags as rosbag2 writes them, plus the rig's metadata: the one import for bag I/O.

ROS-free. The pieces live in their own modules:

* :mod:`fourbar_rig.msgdefs` - schema text and type hash of a type, from the ``.msg`` files;
* :mod:`fourbar_rig.bag_yaml` - ``metadata.yaml`` and QoS serialisation as rosbag2 writes them;
* :mod:`fourbar_rig.bag_writer` - :class:`BagWriter` (chunked, compressed, split by size/time);
* :mod:`fourbar_rig.bag_reader` - :func:`bag_info`, :func:`iter_bag_messages`;
* :mod:`fourbar_rig.bag_export` - :func:`export_csv`;
* :mod:`fourbar_rig.bag_recover` - :func:`recover` a bag whose writer was killed.

Example::

    with BagWriter('run1', compression='zstd') as bag:
        bag.add_rig_metadata({'rig_config': yaml_text, 'software_version': '0.1.0'})
        bag.add_topic('/fourbar/joint_states', 'sensor_msgs/msg/JointState', [qos])
        bag.write('/fourbar/joint_states', cdr_bytes, log_time_ns, publish_time_ns)
    info = bag_info('run1')          # topics, counts, duration, info['rig_metadata']
"""
from fourbar_rig.bag_export import export_csv, flatten_message
from fourbar_rig.bag_reader import BagMessage, bag_files, bag_info, iter_bag_messages
from fourbar_rig.bag_recover import finalize_in_place, recover
from fourbar_rig.bag_writer import (COMPRESSIONS, DEFAULT_CHUNK_SIZE, LIBRARY,
                                    RIG_METADATA_NAME, BagWriter)
from fourbar_rig.bag_yaml import DEFAULT_QOS, parse_qos_profiles, qos_profiles_yaml
from fourbar_rig.msgdefs import message_definition, type_hash

__all__ = ['BagWriter', 'BagMessage', 'bag_info', 'bag_files', 'iter_bag_messages',
           'export_csv', 'flatten_message', 'recover', 'finalize_in_place',
           'message_definition', 'type_hash', 'qos_profiles_yaml', 'parse_qos_profiles',
           'DEFAULT_QOS', 'COMPRESSIONS', 'DEFAULT_CHUNK_SIZE', 'LIBRARY', 'RIG_METADATA_NAME']
