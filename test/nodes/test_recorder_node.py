"""recorder_node against a ~3 kHz rig-like publisher: in-process and as an OS process.

A publisher in the test sends sensor_msgs/JointState and std_msgs/Float64MultiArray pairs at
RATE Hz, message k stamped T0 + k / RATE (JointState header; Float64MultiArray data[0] in s) and
carrying k (position[0], data[1]), plus a latched std_msgs/String rig configuration. Every bag is
read back twice, with mcap + mcap_ros2 and with rosbags, and must hold exactly the k it should,
in order, with their stamps. Every wait has a timeout; each test owns its context.
"""
import os
import signal
import subprocess
import sys
import threading
import time

import pytest
import rclpy
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from fourbar_rig.bag.reader import bag_files, bag_info, iter_bag_messages
from fourbar_rig.bag.recover import recover
from fourbar_rig.nodes.recorder_node import RecorderNode

RATE = 3000.0            # Hz per topic
DURATION = 2.0           # s of publishing
N = int(RATE * DURATION)
DOMAIN = int(os.environ.get('ROS_DOMAIN_ID', '41'))
REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
RIG_YAML = 'preset: steel\nrpm: 300.0\nsample_rate_hz: 2751.2\n'
TYPESTORE = get_typestore(Stores.ROS2_KILTED)
ENV = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
           PYTHONPATH=os.pathsep.join([REPO] + [p for p in [os.environ.get('PYTHONPATH')] if p]))


class RigPublisher:
    """The rig stand-in: publishes k = 0..n-1 on both topics from a thread, paced at RATE."""

    def __init__(self, context, rate=RATE):
        self.rate = rate
        self.node = rclpy.create_node('fake_rig', context=context)
        q = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.js = self.node.create_publisher(JointState, '/fourbar/joint_states', q)
        self.ga = self.node.create_publisher(Float64MultiArray, '/fourbar/gauges', q)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.cfg = self.node.create_publisher(String, '/fourbar/rig_config', latched)
        self.cfg.publish(String(data=RIG_YAML))
        self.t0 = time.time_ns()
        self.sent = 0
        self.thread = None

    def stamp(self, k):
        return self.t0 + round(k * 1e9 / self.rate)

    def wait_for_recorder(self, timeout_s=20.0):
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if min(p.get_subscription_count() for p in (self.js, self.ga, self.cfg)) > 0:
                time.sleep(0.3)          # let the matching settle on both sides
                return True
            time.sleep(0.05)
        return False

    def start(self, n=N):
        def run():
            js, ga = JointState(), Float64MultiArray()
            js.name = ['crank', 'coupler', 'rocker']
            js.velocity = [0.0, 0.0, 0.0]
            start = time.monotonic()
            for k in range(n):
                due = start + k / self.rate
                while (wait := due - time.monotonic()) > 0:
                    time.sleep(wait if wait > 0.002 else 0)
                s = self.stamp(k)
                js.header.stamp.sec, js.header.stamp.nanosec = divmod(s, 1_000_000_000)
                js.position = [float(k), 0.5, -0.5]
                ga.data = [s * 1e-9, float(k), 1e-6 * k]
                self.js.publish(js)
                self.ga.publish(ga)
                self.sent = k + 1
        self.thread = threading.Thread(target=run, daemon=True)
        self.thread.start()

    def join(self, timeout_s=DURATION + 10):
        self.thread.join(timeout_s)
        assert not self.thread.is_alive(), 'publisher thread did not finish'

    def close(self):
        self.node.destroy_node()


def recorded_ks(bag):
    """k per topic and stamps, read with mcap + mcap_ros2 and, separately, with rosbags."""
    ks = {'/fourbar/joint_states': [], '/fourbar/gauges': []}
    stamps = {t: [] for t in ks}
    _, files, _ = bag_files(bag)
    for file in files:
        with open(file, 'rb') as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for _, channel, _, m in reader.iter_decoded_messages(log_time_order=False):
                if channel.topic == '/fourbar/joint_states':
                    ks[channel.topic].append(int(m.position[0]))
                    stamps[channel.topic].append(m.header.stamp.sec * 10**9 +
                                                 m.header.stamp.nanosec)
                elif channel.topic == '/fourbar/gauges':
                    ks[channel.topic].append(int(m.data[1]))
                    stamps[channel.topic].append(m.data[0])
    rb = {t: [] for t in ks}
    with RosbagsReader(str(bag)) as r:
        count = r.message_count
        seen = 0
        for conn, _, raw in r.messages():
            seen += 1
            if conn.topic in rb:
                m = TYPESTORE.deserialize_cdr(raw, conn.msgtype)
                rb[conn.topic].append(int(m.position[0] if conn.topic.endswith('states')
                                          else m.data[1]))
    assert count == seen, 'rosbags: metadata count differs from messages iterated'
    assert rb == ks, 'rosbags and mcap disagree'
    return ks, stamps


def assert_prefix(bag, pub, complete):
    ks, stamps = recorded_ks(bag)
    m = len(ks['/fourbar/joint_states'])
    for topic, got in ks.items():
        if complete:
            assert got == list(range(pub.sent)), f'{topic}: {len(got)} of {pub.sent} recorded'
        else:
            assert 0 < len(got) and got == list(range(len(got))), f'{topic}: gaps'
    assert stamps['/fourbar/joint_states'] == [pub.stamp(k) for k in range(m)]
    g = stamps['/fourbar/gauges']
    assert all(abs(s - pub.stamp(k) * 1e-9) < 1e-6 for k, s in enumerate(g))
    return ks


def start_recorder(bag, *params, preexec_fn=None):
    args = [sys.executable, '-m', 'fourbar_rig.nodes.recorder_node', '--ros-args',
            '-p', f'output_dir:={bag}', '-p', 'array_stamp_index:=0',
            '-p', 'discovery_period_s:=0.2', '-p', 'report_period_s:=0.0']
    for p in params:
        args += ['-p', p]
    return subprocess.Popen(args, env=ENV, cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, preexec_fn=preexec_fn)


def stop(proc, sig=signal.SIGINT, timeout_s=15):
    proc.send_signal(sig)
    try:
        out, _ = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate(timeout=5)
        pytest.fail(f'recorder did not stop within {timeout_s} s after {sig!r}:\n{out}')
    return proc.returncode, out


@pytest.mark.parametrize('executor, rate', [('take', RATE), ('events', RATE),
                                            ('single_threaded', 500.0)])
def test_in_process_recorder_records_every_message(context, tmp_path, executor, rate):
    """The SingleThreadedExecutor variant (message info: source timestamps, sequence numbers)
    receives less than half as much here, so it runs at 500 Hz."""
    bag = tmp_path / 'inproc'
    rec = RecorderNode(context=context, parameter_overrides=[
        Parameter('output_dir', value=str(bag)), Parameter('array_stamp_index', value=0),
        Parameter('discovery_period_s', value=0.2), Parameter('chunk_size', value=65536),
        Parameter('executor', value=executor)])
    spinner = rec.make_executor()
    pub = RigPublisher(context, rate)
    n = int(rate * DURATION)
    try:
        end = time.monotonic() + 15
        while min(p.get_subscription_count() for p in (pub.js, pub.ga)) == 0:
            assert time.monotonic() < end, 'recorder never subscribed'
            spinner.spin_once(timeout_sec=0.05)
        pub.start(n)
        end = time.monotonic() + DURATION + 15
        while (pub.thread.is_alive() or min(r['received'] for r in rec.report().values()
                                            if r['type'] != 'std_msgs/msg/String') < pub.sent):
            assert time.monotonic() < end, f'recorder has {rec.report()} of {pub.sent}'
            spinner.spin_once(timeout_sec=0.05)
        pub.join()
        report = rec.report()
        rec.close()
    finally:
        spinner.shutdown()
        pub.close()
        rec.destroy_node()
    assert report['/fourbar/joint_states']['missing_by_stamps'] == 0
    assert report['/fourbar/gauges']['written'] == n
    assert_prefix(bag, pub, complete=True)
    info = bag_info(bag)
    assert info['rig_metadata']['rig_config'] == RIG_YAML
    assert 'missing_by_stamps: 0' in info['rig_metadata']['recorder_report']
    times = [(m.log_time_ns, m.publish_time_ns) for m in iter_bag_messages(
        bag, ['/fourbar/joint_states'])]
    assert len(times) == n
    if executor in ('take', 'single_threaded'):   # publish time = the sender's source stamp
        assert all(0 < pub_t < log_t for log_t, pub_t in times)
        assert report['/fourbar/joint_states']['missing_by_sequence'] == 0
    else:                                  # no message info: publish time = log time
        assert all(pub_t == log_t for log_t, pub_t in times)


def test_close_writes_what_reached_the_subscriptions_before_the_stop(context, tmp_path):
    """Messages the middleware has delivered (every one acknowledged) but the take loop has not
    taken yet when the recorder stops are written, not dropped with the subscriptions: here
    nothing spins between the publishing and close(), so all of them are such messages."""
    from rclpy.duration import Duration
    bag = tmp_path / 'drain'
    rec = RecorderNode(context=context, parameter_overrides=[
        Parameter('output_dir', value=str(bag)), Parameter('array_stamp_index', value=0),
        Parameter('discovery_period_s', value=0.2), Parameter('executor', value='take')])
    spinner = rec.make_executor()
    pub = RigPublisher(context, RATE)
    try:
        end = time.monotonic() + 15
        while min(p.get_subscription_count() for p in (pub.js, pub.ga, pub.cfg)) == 0:
            assert time.monotonic() < end, 'recorder never subscribed'
            spinner.spin_once(timeout_sec=0.05)
        for _ in range(10):              # the latched config record, before the test's part
            spinner.spin_once(timeout_sec=0.05)
        pub.start(300)
        pub.join()
        assert all(p.wait_for_all_acked(Duration(seconds=10)) for p in (pub.js, pub.ga))
        rec.close()
    finally:
        spinner.shutdown()
        pub.close()
        rec.destroy_node()
    assert_prefix(bag, pub, complete=True)
    assert bag_info(bag)['topics']['/fourbar/gauges']['message_count'] == 300


def test_subprocess_records_late_topics_every_message_and_finishes_on_sigint(context, tmp_path):
    bag = tmp_path / 'sub'
    proc = start_recorder(bag, 'chunk_size:=65536')   # before the topics exist
    pub = None
    try:
        time.sleep(1.0)
        pub = RigPublisher(context)
        assert pub.wait_for_recorder(), 'recorder never subscribed'
        pub.start()
        pub.join()
        time.sleep(1.0)                                 # let the last messages arrive
        code, out = stop(proc, signal.SIGINT)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)
        if pub:
            pub.close()
    assert code == 0, out
    assert_prefix(bag, pub, complete=True)
    info = bag_info(bag)
    assert info['rig_metadata']['rig_config'] == RIG_YAML
    assert info['topics']['/fourbar/rig_config']['message_count'] == 1
    assert len(info['files']) == 1 and info['files'][0]['compression'] == ['zstd']


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_signal_mid_run_leaves_a_finished_bag(context, tmp_path, sig):
    bag = tmp_path / 'mid'
    pub = RigPublisher(context)
    proc = start_recorder(bag, 'compression:=lz4', 'chunk_size:=16384', 'max_bag_size:=20000')
    try:
        assert pub.wait_for_recorder(), 'recorder never subscribed'
        pub.start()
        time.sleep(DURATION / 2)
        code, out = stop(proc, sig)
        pub.join()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)
        pub.close()
    assert code == 0, out
    info = bag_info(bag)         # raises unless every file has its summary and footer
    assert info['metadata_yaml'] and len(info['files']) >= 2
    ks = assert_prefix(bag, pub, complete=False)
    assert len(ks['/fourbar/joint_states']) < N


def test_sigkill_then_recover_keeps_every_complete_chunk(context, tmp_path):
    bag = tmp_path / 'killed'
    pub = RigPublisher(context)
    proc = start_recorder(bag, 'chunk_size:=32768', 'chunk_interval_s:=0.3')
    try:
        assert pub.wait_for_recorder(), 'recorder never subscribed'
        pub.start()
        time.sleep(DURATION * 0.6)
        proc.kill()
        proc.wait(10)
        pub.join()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)
        pub.close()
    mcap_file = bag / 'killed_0.mcap'
    complete = 0                 # counted independently: mcap's stream reader, CRCs checked
    try:
        with open(mcap_file, 'rb') as f:
            for record in StreamReader(f, validate_crcs=True).records:
                complete += isinstance(record, Message)
    except Exception:            # noqa: BLE001 - the stream ends mid-record
        pass
    assert complete > 1000
    result = recover(bag)
    assert result['files'][0]['status'] == 'recovered'
    assert result['message_count'] == complete
    ks = assert_prefix(bag, pub, complete=False)
    assert sum(len(v) for v in ks.values()) + 1 == complete     # + the rig_config message


def test_file_size_limit_stops_cleanly_keeping_what_was_written(context, tmp_path):
    """A write that fails (here: EFBIG from RLIMIT_FSIZE, as a full disk gives ENOSPC) stops
    the recording with exit code 1; what reached the file is kept (recover adds the summary
    when even that did not fit)."""
    import resource
    limit = 1_100_000          # bytes per file; the 1 MiB space reserve still fits

    def limit_file_size():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    bag = tmp_path / 'limited'
    pub = RigPublisher(context)
    proc = start_recorder(bag, 'compression:=none', 'chunk_size:=16384',
                          preexec_fn=limit_file_size)
    try:
        assert pub.wait_for_recorder(), 'recorder never subscribed'
        pub.start()
        pub.join()
        out, _ = proc.communicate(timeout=15)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)
        pub.close()
    assert proc.returncode == 1, out
    assert 'recording stopped' in out and 'Traceback' not in out, out
    assert os.path.getsize(bag / 'limited_0.mcap') <= limit
    recover(bag)                  # no-op when the summary fitted
    ks = assert_prefix(bag, pub, complete=False)
    assert 1000 < len(ks['/fourbar/joint_states']) < N


def test_bad_parameters_fail_at_once_with_one_line(tmp_path):
    (tmp_path / 'file').write_text('x')
    cases = {'unknown parameter': ['bogus_param:=1'],
             'cannot create bag directory': [],
             "compression='gzip'": ['compression:=gzip']}
    procs = {}
    for i, (want, params) in enumerate(cases.items()):
        out_dir = tmp_path / 'file' / 'bag' if not params else tmp_path / f'b{i}'
        procs[want] = start_recorder(out_dir, *params)
    for want, proc in procs.items():
        try:
            out, _ = proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            pytest.fail(f'recorder with a bad parameter ({want}) did not exit')
        assert proc.returncode == 2, out
        assert want in out and 'Traceback' not in out, out
