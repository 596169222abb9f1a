"""A bag written without the graph (``fourbar-rig simulate --mcap``) against one recorded from
the live sim node: the installed sim node runs an instrumented rig (seeded noise, trigger
latency and jitter) at real time, the installed recorder records it, and the same run is
generated offline from the start time and parameters in the recorded run record.  Message for
message they must agree: the same topics (status aside), types, schemas, offered QoS and type
hashes, the same stamps, and the same values; and the comparison scores both alike.
"""
import copy
import os
import signal
import subprocess

import numpy as np
import pytest
import yaml

pytest.importorskip('rclpy')
from rclpy.serialization import deserialize_message  # noqa: E402
from sensor_msgs.msg import JointState, TimeReference  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from conftest import child_env, installed_prefix  # noqa: E402
from fourbar_rig.bag.reader import bag_info, iter_bag_messages  # noqa: E402
from fourbar_rig.cli.compare import compare_files  # noqa: E402
from fourbar_rig.comparison.input_map import InputMap  # noqa: E402
from fourbar_rig.config import load_config  # noqa: E402
from fourbar_rig.realtime.offline_bag import generate_bag  # noqa: E402

NS = 10 ** 9
RATE, DURATION = 1000.0, 2.0
TYPES = {'sensor_msgs/msg/JointState': JointState, 'sensor_msgs/msg/TimeReference': TimeReference,
         'std_msgs/msg/String': String}


def record_live(tmp_path, config, prefix):
    lib = installed_prefix() / 'lib' / 'fourbar_rig'
    bag = tmp_path / 'recorded'
    rec = subprocess.Popen([str(lib / 'recorder_node'), '--ros-args',
                            '-p', f'output_dir:={bag}', '-p', f'topic_prefix:={prefix}',
                            '-p', 'discovery_period_s:=0.2'], env=child_env(),
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        sim = subprocess.run([str(lib / 'sim_node'), '--ros-args', '-p', f'rig_config:={config}',
                              '-p', f'topic_prefix:={prefix}', '-p', f'duration_s:={DURATION}',
                              '-p', f'sample_rate_hz:={RATE}', '-p', 'wait_for_subscribers:=1'],
                             env=child_env(), capture_output=True, text=True, timeout=90)
        assert sim.returncode == 0, sim.stderr
    finally:
        rec.send_signal(signal.SIGINT)
        out, _ = rec.communicate(timeout=30)
    assert rec.returncode == 0, out
    return bag


def messages(bag):
    """{topic: [(stamp_ns, message)]} decoded with rclpy, in log-time order."""
    out = {}
    for m in iter_bag_messages(bag):
        msg = deserialize_message(bytes(m.data), TYPES[m.type])
        st = msg.header.stamp if hasattr(msg, 'header') else None
        out.setdefault(m.topic, []).append((st.sec * NS + st.nanosec if st else None, msg))
    return out


def test_generated_bag_agrees_with_the_recorded_run_message_for_message(tmp_path):
    raw = copy.deepcopy(load_config('steel_342rpm').raw)
    raw['instrumentation'] = {'noise': {'white_rms_V': 0.01, 'seed': 7},
                              'trigger': {'latency_s': 2e-4, 'jitter_s': 1e-4}}
    config = tmp_path / 'instrumented.yaml'
    config.write_text(yaml.safe_dump(raw))
    prefix = f'/t_offline_{os.getpid()}'
    recorded = record_live(tmp_path, str(config), prefix)
    run = yaml.safe_load(bag_info(recorded)['rig_metadata']['rig_config'])['run']
    params = {k: run[k] for k in ('rig_config', 'sample_rate_hz', 'joint_state_rate_hz',
                                  'topic_prefix', 'publish_ideal', 'start')}
    generated = tmp_path / 'generated'
    out = generate_bag(load_config(str(config)), str(generated), DURATION, params,
                       run['start_time_ns'])
    n = int(np.floor(DURATION * RATE)) + 1
    assert out.counts[f'{prefix}/gauges'] == n

    info_r, info_g = bag_info(recorded), bag_info(generated)
    assert set(info_r['topics']) - set(info_g['topics']) == {f'{prefix}/status'}
    for topic, tg in info_g['topics'].items():
        tr = info_r['topics'][topic]
        for key in ('type', 'offered_qos_profiles', 'type_hash', 'message_count'):
            assert tg[key] == tr[key], (topic, key, tg[key], tr[key])
    rec, gen = messages(recorded), messages(generated)
    for topic, items in gen.items():
        got = rec[topic]
        assert [s for s, _ in items] == [s for s, _ in got], topic      # every stamp, in order
        if items[0][1].__class__ is JointState:
            a = np.array([list(m.position) + list(m.velocity) + list(m.effort) for _, m in items])
            b = np.array([list(m.position) + list(m.velocity) + list(m.effort) for _, m in got])
            assert list(items[0][1].name) == list(got[0][1].name)
            assert a.shape == b.shape
            for c in range(b.shape[1]):                          # each quantity to round-off
                np.testing.assert_allclose(a[:, c], b[:, c], rtol=0,
                                           atol=1e-12 * np.abs(b[:, c]).max(), err_msg=topic)
        elif items[0][1].__class__ is TimeReference:
            assert [(m.time_ref.sec, m.time_ref.nanosec, m.source, m.header.frame_id)
                    for _, m in items] == [(m.time_ref.sec, m.time_ref.nanosec, m.source,
                                            m.header.frame_id) for _, m in got]
        else:                           # the run record: same rig, same stamps' origin
            ya, yb = yaml.safe_load(items[0][1].data), yaml.safe_load(got[0][1].data)
            assert ya['config'] == yb['config'] and ya['run']['start_time_ns'] == \
                yb['run']['start_time_ns']
    assert len(gen[f'{prefix}/trigger']) >= 4
    # the comparison scores both alike
    imap = InputMap(gauges_topic=f'{prefix}/gauges_measured', trigger_topic=f'{prefix}/trigger')
    rep_r = compare_files(str(recorded), str(config), str(tmp_path / 'rr'), input_map=imap)[0]
    rep_g = compare_files(str(generated), str(config), str(tmp_path / 'rg'), input_map=imap)[0]
    assert rep_r['revolutions']['used'] >= 3
    for key in ('average', 'per_revolution', 'revolutions'):
        assert_same_report(rep_r[key], rep_g[key], key)


def assert_same_report(a, b, where):
    """Equal structure, equal strings, integers and flags, floats equal to round-off: the
    samples agree to 1e-12 of their range, not to the bit (the node's process and this one sum
    the model's products in different orders: OPENBLAS_NUM_THREADS=1 there, not here)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and sorted(a) == sorted(b), where
        for k in a:
            assert_same_report(a[k], b[k], f'{where}.{k}')
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same_report(x, y, f'{where}[{i}]')
    elif isinstance(a, float) and not isinstance(b, bool):
        assert isinstance(b, (int, float)) and b == pytest.approx(a, rel=1e-9, abs=1e-15), \
            (where, a, b)
    else:
        assert a == b and type(a) is type(b), (where, a, b)
