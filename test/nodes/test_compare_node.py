"""compare_node: replaying the golden recording reproduces the offline scores, with the grade
the recording's content implies; problems are reported, not crashed on; bad parameters exit 2.

The golden recording (``test/data/golden_steel.mcap``, written by ``test/data/make_golden.py``)
is the steel preset at 342 rpm whose measured channels went through noise (2.0e-6 strain rms),
a 12-bit converter, 0.1 ms trigger jitter and a +5 % calibration gain error. So against the
model (or against the recording's own ideal channels) the shape is exact and the amplitude 5 %
high: Sprague-Geers M = 0.05 up to the averaged noise, phase error ~0, and the ISO/TS 18571
rating R = 0.4 Z + 0.2 EP + 0.2 EM + 0.2 ES with Z ~ 1 (a 5 % deviation stays inside the
inner corridor of 5 % of max|T|), EP = 1 (no shift), EM = 1 - eps_mag / 0.5 and
ES = 1 - eps_slope / 2 with eps_mag, eps_slope <~ 0.05 + noise: R >~ 0.4 + 0.2 + 0.18 + 0.19
= 0.97 > 0.94, i.e. 'excellent'. Every wait has a timeout; each test has its own Context.
"""
import json
import math
import os
import signal
import subprocess
import sys
import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState, TimeReference
from std_msgs.msg import Empty, Float64MultiArray, String

from support.ros import gauge_message, spin_until
from fourbar_rig.cli.compare import compare_files
from fourbar_rig.comparison.parameters import SCORE_FIELDS
from fourbar_rig.bag.reader import bag_info
from fourbar_rig.nodes.compare_node import CompareNode
from support.replay import replay_bag

DOMAIN = int(os.environ.get('ROS_DOMAIN_ID', '63'))
REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
GOLDEN = os.path.join(REPO, 'test', 'data', 'golden_steel.mcap')
CAL = 0.05                     # the golden recording's calibration gain error
TOPICS = ['/fourbar/gauges_measured', '/fourbar/ideal', '/fourbar/trigger']


def test_golden_recording_is_under_2_mb_and_readable_by_rosbags():
    from rosbags.highlevel import AnyReader
    from pathlib import Path
    assert os.path.getsize(GOLDEN) < 2_000_000
    info = bag_info(GOLDEN)
    counts = {t: info['topics'][t]['message_count'] for t in TOPICS}
    seen = {t: 0 for t in TOPICS}
    with AnyReader([Path(GOLDEN)]) as reader:
        conns = [c for c in reader.connections if c.topic in TOPICS]
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            seen[conn.topic] += 1
            if conn.topic == '/fourbar/gauges_measured':
                assert list(msg.name)[2:] == ['coupler_strain', 'rocker_strain']
    assert seen == counts and counts['/fourbar/trigger'] == 21
    assert counts['/fourbar/gauges_measured'] == counts['/fourbar/ideal'] > 9000


def replay_into(context, tmp_path, name, **params):
    """Replay the golden recording into one CompareNode; returns (scores received as JSON,
    the Float64MultiArray vectors, the last status, the node's report path)."""
    over = [Parameter(k, value=v) for k, v in dict(report_dir=str(tmp_path / name),
                                                   report_on_exit=False, **params).items()]
    node = CompareNode(name, context=context, parameter_overrides=over)
    listener = rclpy.create_node(f'{name}_listener', context=context)
    executor = SingleThreadedExecutor(context=context)
    got, vectors, status = [], [], []
    listener.create_subscription(String, f'/{name}/revolution_scores',
                                 lambda m: got.append(json.loads(m.data)), 100)
    listener.create_subscription(Float64MultiArray, f'/{name}/scores', vectors.append, 100)
    listener.create_subscription(String, f'/{name}/status', lambda m: status.append(
        json.loads(m.data)), QoSProfile(depth=5, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    write = listener.create_publisher(Empty, f'/{name}/write_report', 10)
    executor.add_node(node)
    executor.add_node(listener)
    info = bag_info(GOLDEN)
    n_gauge = info['topics']['/fourbar/gauges_measured']['message_count']
    ideal = params.get('reference') == 'ideal_topic'
    topics = TOPICS if ideal else [t for t in TOPICS if t != '/fourbar/ideal']
    c = node.comparison
    try:
        with replay_bag(GOLDEN, context, rate=1.0, topics=topics, qos_depth=5000) as replay:
            assert spin_until(executor, replay.finished.is_set, 30), 'replay did not finish'
            assert replay.error is None
            assert replay.published == sum(info['topics'][t]['message_count'] for t in topics)
            assert spin_until(executor, lambda: c.n_samples['measured'] == n_gauge
                              and c.n_triggers == 21
                              and (not ideal or c.n_samples['reference'] == n_gauge), 20), \
                f'{c.n_samples} of {n_gauge} samples, {c.n_triggers} of 21 triggers arrived'
        node.process(final=True)
        assert spin_until(executor, lambda: len(got) == c.n_scored, 10)
        write.publish(Empty())
        assert spin_until(executor, lambda: node.reports_written == 1 and status
                          and status[-1].get('report'), 20)
    finally:
        executor.shutdown()
        node.destroy_node()
        listener.destroy_node()
    assert 'sample_gap' not in c.warning_counts and 'samples_stopped' not in c.warning_counts
    return got, vectors, status[-1], tmp_path / name / 'report.json'


@pytest.mark.parametrize('reference', ['model', 'ideal'])
def test_replayed_golden_recording_reproduces_the_offline_scores_and_grade(context, tmp_path,
                                                                           reference):
    params = {'reference': 'ideal_topic'} if reference == 'ideal' else {}
    live, vectors, status, live_json = replay_into(context, tmp_path, f'cmp_{reference}',
                                                   **params)
    offline, _, _ = compare_files(GOLDEN, 'steel_342rpm', tmp_path / 'offline',
                                  reference=reference)
    # 20 trigger intervals; the first (jittered) trigger precedes the first sample
    assert 18 <= len(offline['per_revolution']) == len(live) <= 20
    keys = ('index', 'start_s', 'period_s', 'rpm', 'mean_rpm', 'reference_rpm', 'revolution',
            'average')
    for a, b in zip(offline['per_revolution'], live):
        assert {k: a[k] for k in keys} == {k: b[k] for k in keys}
    # the plottable vector carries the same numbers at the documented indices
    assert len(vectors) == len(live)
    assert vectors[0].layout.dim[0].label.split(',') == list(SCORE_FIELDS)
    i = SCORE_FIELDS.index('coupler_avg_iso_rating')
    assert math.isclose(vectors[-1].data[i], live[-1]['average']['coupler']['iso_rating'])
    live_report = json.loads(live_json.read_text())
    assert live_report['per_revolution'] == offline['per_revolution']
    assert live_report['average'] == offline['average']
    assert (live_json.parent / 'overlay.png').read_bytes()[:4] == b'\x89PNG'
    for link in ('coupler', 'rocker'):
        m = offline['average'][link]
        assert m['iso_grade'] == 'excellent', (link, m['iso_rating'])
        # the magnitude error is the calibration error, to within the averaged noise
        assert abs(m['sprague_geers_m'] - CAL) < 0.005
        assert m['sprague_geers_p'] < 0.01
    assert status['state'] == 'ok' and status['speed_ok']


def test_missing_triggers_a_stopped_channel_and_a_wrong_speed_are_reported(context, tmp_path):
    """Data at 300 rpm (the steel preset says 342), trigger 5 lost, the rocker flat from
    revolution 8: the node keeps scoring and its status names all three problems."""
    over = [Parameter('report_dir', value=str(tmp_path)), Parameter('report_on_exit', value=False)]
    node = CompareNode('cmp_problems', context=context, parameter_overrides=over)
    pub = rclpy.create_node('cmp_rig', context=context)
    gauges = pub.create_publisher(JointState, '/fourbar/gauges_measured', 10000)
    trig = pub.create_publisher(TimeReference, '/fourbar/trigger', 100)
    status = []
    pub.create_subscription(String, '/cmp_problems/status', lambda m: status.append(
        json.loads(m.data)), QoSProfile(depth=5, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(pub)
    period, fs, revs = 0.2, 1000.0, 12
    try:
        assert spin_until(executor, lambda: gauges.get_subscription_count() > 0
                          and trig.get_subscription_count() > 0, 10)
        for k in range(int(revs * period * fs)):
            t = 100.0 + k / fs
            phase = 2 * math.pi * t / period
            rocker = 0.0 if t >= 100.0 + 8 * period else 1e-4 * math.cos(phase)
            gauges.publish(gauge_message(t, 1e-4 * math.sin(phase) + 2e-5 * math.sin(3 * phase),
                                       rocker))
            if k % int(period * fs) == 0 and k != 5 * int(period * fs):
                m = TimeReference()
                m.header.stamp = gauge_message(t, 0, 0).header.stamp
                trig.publish(m)
            if k % 200 == 0:
                executor.spin_once(timeout_sec=0)
        assert spin_until(executor, lambda: node.comparison.n_samples['measured'] == revs * 200,
                          20)
        node.process(final=True)
        want = {'missing_trigger', 'channel_stopped', 'speed_mismatch'}
        assert spin_until(executor, lambda: status and want <= set(status[-1]['warning_counts']),
                          10), status[-1:] if status else 'no status'
    finally:
        executor.shutdown()
        node.destroy_node()
        pub.destroy_node()
    s = status[-1]
    assert s['state'] == 'warning' and s['missing_triggers'] == 1 and not s['speed_ok']
    assert abs(s['mean_rpm'] - 300.0) < 0.01
    c = node.comparison
    assert c.average.count[0] > c.average.count[1] >= 5       # rocker left out once flat
    assert c.last_score.average['coupler'] is not None


def _run(args, timeout=60):
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONPATH=REPO, AMENT_PREFIX_PATH=os.environ.get('AMENT_PREFIX_PATH', sys.prefix))
    code = 'import sys; from fourbar_rig.nodes.compare_node import main; sys.exit(main())'
    r = subprocess.run([sys.executable, '-c', code, '--ros-args'] + args, env=env,
                       capture_output=True, text=True, timeout=timeout)
    return r.returncode, r.stdout, r.stderr


@pytest.mark.parametrize('args, words', [
    (['-p', 'bogus_param:=1'], 'bogus_param'),
    (['-p', 'reference:=oracle'], 'reference'),
    (['-p', 'coupler_field:=position[[x'], 'coupler_field'),
])
def test_bad_parameter_is_one_error_line_and_exit_2(args, words):
    rc, out, err = _run(args)
    assert rc == 2 and words in err and 'Traceback' not in err
    assert err.strip().count('\n') == 0


def test_renamed_installed_node_is_one_node_of_its_name_and_exits_without_rosout_errors(
        context, tmp_path):
    """Launch's ``name=`` is ``-r __node:=NAME`` for the whole process: the companion node of
    the inputs must take NAME_inputs, not NAME too (issue 13 item 2); at SIGINT the node logs
    its summary (and its report, with data) while its context is valid, so rcl never says 'Failed
    to publish log message to rosout' (item 3); a bad parameter is logged under NAME (item 6)."""
    from conftest import installed_prefix
    exe = installed_prefix() / 'lib' / 'fourbar_rig' / 'compare_node'
    name = f'cmp_renamed_{os.getpid()}'
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    env.pop('PYTHONPATH', None)
    bad = subprocess.run([str(exe), '--ros-args', '-r', f'__node:={name}', '-p',
                          'reference:=oracle'], env=env, capture_output=True, text=True,
                         timeout=60)
    assert bad.returncode == 2 and f'[{name}]' in bad.stderr and 'reference' in bad.stderr
    proc = subprocess.Popen([str(exe), '--ros-args', '-r', f'__node:={name}', '-p',
                             f'report_dir:={tmp_path / "report"}'], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    probe = rclpy.create_node('cmp_rename_probe', context=context)
    try:
        end, names = time.monotonic() + 60, []
        while time.monotonic() < end and proc.poll() is None:
            names = [n for n, _ in probe.get_node_names_and_namespaces()]
            if name in names and f'{name}_inputs' in names:
                break
            time.sleep(0.2)
        time.sleep(1.0)                 # a duplicate would show by now
        names = [n for n, _ in probe.get_node_names_and_namespaces()]
    finally:
        probe.destroy_node()
        rc, out = _stop(proc)
    assert names.count(name) == 1 and names.count(f'{name}_inputs') == 1, names
    assert rc == 0 and 'Traceback' not in out, out
    assert 'Failed to publish' not in out and 'context is invalid' not in out, out
    assert out.count(f'[{name}]') >= 2, out         # it logged at close, after the signal


def _proc(module, *params, cwd=REPO):
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONPATH=REPO, AMENT_PREFIX_PATH=os.environ.get('AMENT_PREFIX_PATH', sys.prefix))
    args = [sys.executable, '-m', module, '--ros-args']
    for p in params:
        args += ['-p', p]
    return subprocess.Popen(args, env=env, cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def _stop(proc, timeout_s=30):
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        out = proc.communicate(timeout=timeout_s)[0]
    except subprocess.TimeoutExpired:
        proc.kill()
        out = proc.communicate()[0]
        raise AssertionError(f'{proc.args[2]} did not stop on SIGINT:\n{out[-2000:]}')
    return proc.returncode, out


def test_live_run_recorded_and_compared_offline_reproduces_the_live_scores(context, tmp_path):
    """sim_node (realistic chain) -> compare_node live, recorder_node beside it; then the
    offline comparison of the recording gives the live node's scores exactly. The sim node
    waits for two subscribers on each per-sample topic: on /fourbar/gauges_measured the
    recorder and the compare node as the sim node itself has matched them (the probe seeing
    them is not enough: with one required, a sim that had matched only the recorder could
    start before the compare node), on /fourbar/gauges the two the test opens once both
    listen. The compare node is stopped by SIGINT once its scores have stopped coming, and
    writes its report at exit."""
    import yaml
    from fourbar_rig.config import load_config
    raw = dict(load_config('steel_342rpm').raw, name='steel_342rpm')
    raw['instrumentation'] = {'noise': {'white_rms_V': 0.01, 'seed': 3},
                              'adc': {'range_V': 10.0, 'bits': 12},
                              'trigger': {'jitter_s': 1e-4}, 'rig': {'calibration_gain_error': 0.05}}
    cfg = tmp_path / 'rig.yaml'
    cfg.write_text(yaml.safe_dump(raw))
    bag = tmp_path / 'bag'
    procs = {
        'compare': _proc('fourbar_rig.nodes.compare_node', f'rig_config:={cfg}',
                         f'report_dir:={tmp_path / "live"}'),
        'recorder': _proc('fourbar_rig.nodes.recorder_node', f'output_dir:={bag}',
                          "topics:=['/fourbar/gauges_measured','/fourbar/trigger']",
                          'discovery_period_s:=0.2', 'report_period_s:=0.0'),
        'sim': _proc('fourbar_rig.nodes.sim_node', f'rig_config:={cfg}', 'duration_s:=3.0',
                     'publish_ideal:=false', 'wait_for_subscribers:=2')}
    probe = rclpy.create_node('live_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(probe)
    outs, ready, ran = {}, False, False
    scored = []                          # the compare node's revolution scores as they come
    probe.create_subscription(String, '/compare_node/revolution_scores',
                              lambda m: scored.append(time.monotonic()), 100)
    try:
        ready = spin_until(executor, lambda: probe.count_subscribers('/fourbar/gauges_measured')
                           >= 2 and probe.count_subscribers('/fourbar/trigger') >= 2, 40)
        if ready:
            for _ in range(2):
                probe.create_subscription(JointState, '/fourbar/gauges', lambda m: None, 10)
            ran = spin_until(executor, lambda: procs['sim'].poll() is not None, 40)
            # the compare node may lag on a loaded machine (a fixed 1 s let it score 11 of 16
            # revolutions once): stop it only when no new score came for 2 s
            spin_until(executor, lambda: bool(scored) and time.monotonic() - scored[-1] > 2.0, 40)
    finally:
        executor.shutdown()
        probe.destroy_node()
        for name in ('sim', 'compare', 'recorder'):
            outs[name] = _stop(procs[name])
    logs = '\n'.join(f'--- {k} exit {rc}:\n{out[-1500:]}' for k, (rc, out) in outs.items())
    assert ready and ran, f'{"sim hung" if ready else "no subscribers"}\n{logs}'
    assert all(rc == 0 for rc, _ in outs.values()), logs
    live = json.loads((tmp_path / 'live' / 'report.json').read_text())
    # live scores came while it ran (the last revolutions are decided when it finishes)
    assert 0 < len(scored) <= live['revolutions']['used'], (len(scored), live['revolutions'])
    offline, _, _ = compare_files(bag, str(cfg), tmp_path / 'offline')
    assert live['revolutions']['used'] >= 14, live['revolutions']
    assert 'sample_gap' not in live['warning_counts'], live['warnings']
    assert live['per_revolution'] == offline['per_revolution']
    assert live['average'] == offline['average']
    for link in ('coupler', 'rocker'):
        assert abs(offline['average'][link]['sprague_geers_m'] - 0.05) < 0.005
