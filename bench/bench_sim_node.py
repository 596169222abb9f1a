#!/usr/bin/env python3
"""CPU use, sample lateness and what a shallow subscriber gets from the sim node at real time.

Runs ``sim_node`` as its own OS process (``python -m fourbar_rig.nodes.sim_node``) six times in
a row, each for the same simulated time, on the default preset (steel_342rpm):

00. ``ros2 topic hz`` alone, as the issue states the condition: paced (groups of 5), the
   depth-5 subscriber below the only reader of any per-sample topic (its own arrivals give the
   lateness); nobody takes <prefix>/ideal, which the node then neither serialises nor sends;
0. the same with <prefix>/ideal taken by the second subscriber process;
1. after: paced publishing (``publish_group`` 5: each 50 ms block released in groups of 5
   samples as they fall due) with the node's Fast DDS profile (realtime/dds_profile.py);
2. paced with Fast DDS's defaults (a profile file stating them: the node then loads none of its
   own), i.e. before that profile;
3. before: the same node publishing each block at once (``publish_group:=0``, the old way);
4. the baseline: paced, with the model replaced by a stub that returns zero-valued blocks
   (``--baseline-child``), i.e. the cost of publishing alone.

A third subscriber process takes <prefix>/gauges with the sensor-data QoS (best effort, keep
last 5, raw, on the SingleThreadedExecutor as ``ros2 topic hz`` spins; test/support/
shallow_subscriber.py): the fraction of the samples it gets and the rate it measures
((n - 1) / arrival span, what ``ros2 topic hz`` averages).

In runs 1-4 this process also takes <prefix>/gauges (raw, reliable, a recorder's QoS) and
measures its lateness; a second subscriber process takes <prefix>/ideal in every run, so both
per-sample topics go to remote readers.

Reported: process CPU time / wall time of each over a window after warm-up (from
/proc/<pid>/stat), their ratio, the node's own worst lateness (wall time a block's oldest sample
was published minus its due time, from <prefix>/status), and the lateness a subscriber sees
(receive wall time minus the header stamp: the stamps are wall-clock anchored at real time).

    python bench/bench_sim_node.py [--quick] [--seconds S] [--shallow-executor events]
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
PREFIX = '/bench_rig'
SHALLOW = ROOT / 'test' / 'support' / 'shallow_subscriber.py'
RATE = 2751.2
CLK_TCK = os.sysconf('SC_CLK_TCK')


def cpu_seconds(pid):
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK      # utime + stime


def run_child(baseline):
    """The node itself (in the child process); with baseline=True the model is a stub."""
    import numpy as np
    from fourbar_rig.nodes import sim_node
    from fourbar_rig.realtime.stream import LINKS, Block, RigStream

    if baseline:
        class NullStream(RigStream):
            """RigStream's sampling clock and stamps without the model (zero values)."""

            def __init__(self, cfg, sample_rate_hz, motor_accel_rpm_s, rpm, **kw):
                from fourbar_rig.realtime.crank_drive import CrankDrive
                from fractions import Fraction
                self.cfg, self.sample_rate_hz, self.start_time_ns = cfg, sample_rate_hz, 0
                self._rate = Fraction(sample_rate_hz).limit_denominator(10 ** 6)
                self.drive = CrankDrive(rpm, motor_accel_rpm_s)
                self.steps_per_revolution, self._k_next, self._t_prev = 360, 0, 0.0
                self.model = None                # the live view (off here) draws from it

            def advance_rel(self, rel):
                rel = max(float(rel), self._t_prev)
                k_end = int(rel * self.sample_rate_hz)
                ks = np.arange(self._k_next, k_end + 1, dtype=np.int64)
                self._k_next, self._t_prev = k_end + 1, rel
                z = np.zeros(ks.size)
                g = {link: {q: z for q in ('strain', 'w', 'w_rel', 'moment')} for link in LINKS}
                return Block(ks, ks / self.sample_rate_hz, self.stamp_ns(ks), z, z, z, z, z, z,
                             z, g)

        sim_node.RigStream = NullStream
    return sim_node.main()


def fast_executor():
    """rclpy's EventsExecutor (about 20,000 msg/s here against 7,000 for the
    SingleThreadedExecutor, so the listeners keep up); only its timed spin_once runs callbacks in
    the rclpy 9.1.2 wheel, which is all this uses."""
    try:
        from rclpy.experimental.events_executor import EventsExecutor
        return EventsExecutor()
    except ImportError:
        from rclpy.executors import SingleThreadedExecutor
        return SingleThreadedExecutor()


def run_sink(seconds):
    """A second subscriber process taking <prefix>/ideal (raw, counted only), as a recorder
    would, so the node delivers both per-sample topics to a remote reader."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    rclpy.init()
    node = Node('bench_sim_node_sink')
    node.create_subscription(JointState, f'{PREFIX}/ideal', lambda data: None,
                             QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE),
                             raw=True)
    executor = fast_executor()
    executor.add_node(node)
    end = time.monotonic() + seconds
    try:
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


# Fast DDS's own default (0 s), stated: the node loads no profile of its own when one is set
DEFAULTS_PROFILE = ('<?xml version="1.0" encoding="UTF-8" ?>\n'
                    '<dds xmlns="http://www.eprosima.com"><profiles>'
                    '<data_writer profile_name="fastdds_defaults" is_default_profile="true">'
                    '<times><nack_supression_duration><sec>0</sec><nanosec>0</nanosec>'
                    '</nack_supression_duration></times></data_writer></profiles></dds>\n')


def measure(seconds, baseline, group, shallow_executor, warmup_s=2.0, dds_defaults=False,
            gauge_listener=True, ideal_sink=True):
    import numpy as np
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from fourbar_rig.bag.cdr_peek import header_stamp_ns

    rclpy.init()
    node = Node('bench_sim_node_listener')
    executor = fast_executor()
    executor.add_node(node)
    spin_once = executor.spin_once
    lateness, status = [], []
    q = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)

    def on_sample(data):
        lateness.append(time.time_ns() - header_stamp_ns(data))

    if gauge_listener:
        node.create_subscription(JointState, f'{PREFIX}/gauges', on_sample, q, raw=True)
    node.create_subscription(String, f'{PREFIX}/status',
                             lambda m: status.append(json.loads(m.data)), 10)
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get('PYTHONPATH', ''),
               OPENBLAS_NUM_THREADS='1')
    node_env = dict(env)
    if dds_defaults:
        defaults = Path(tempfile.mkdtemp()) / 'fastdds_defaults.xml'
        defaults.write_text(DEFAULTS_PROFILE)
        node_env['FASTDDS_DEFAULT_PROFILES_FILE'] = str(defaults)
    cmd = [sys.executable, str(Path(__file__).resolve()),
           '--baseline-child' if baseline else '--rig-child', '--ros-args',
           '-p', f'topic_prefix:={PREFIX}', '-p', f'duration_s:={seconds + warmup_s + 1.0}',
           # wait_for_subscribers counts every per-sample topic: without the ideal sink the node
           # starts on its own, seconds after the subscriber (its start-up: discovery is done)
           '-p', f'wait_for_subscribers:={int(ideal_sink)}', '-p', f'publish_group:={group}',
           '--log-level', 'warn']
    sink = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), '--sink-child',
                             str(seconds + warmup_s + 30)], env=env) if ideal_sink else None
    # the shallow subscriber listens to the measurement window only (it starts before the node
    # and stops at SIGINT; the node's whole run is counted, the span from its arrivals)
    shallow = subprocess.Popen([sys.executable, str(SHALLOW), f'{PREFIX}/gauges',
                                str(seconds + warmup_s + 90), '5', '--executor', shallow_executor],
                               env=env, stdout=subprocess.PIPE, text=True)
    shallow.stdout.readline()                                  # READY
    proc = subprocess.Popen(cmd, env=node_env)
    try:
        deadline = time.monotonic() + 60
        while not status and time.monotonic() < deadline and proc.poll() is None:
            spin_once(timeout_sec=0.05)
        if not status:
            raise RuntimeError('the sim node published no status within 60 s')
        t_end = time.monotonic() + warmup_s
        while time.monotonic() < t_end:
            spin_once(timeout_sec=0.01)
        lateness.clear()
        w0, c0 = time.monotonic(), cpu_seconds(proc.pid)
        t_end = w0 + seconds
        while time.monotonic() < t_end:
            spin_once(timeout_sec=0.01)
        w1, c1 = time.monotonic(), cpu_seconds(proc.pid)
        received = len(lateness)
        deadline = time.monotonic() + 30
        while proc.poll() is None and time.monotonic() < deadline:
            spin_once(timeout_sec=0.05)
        shallow.send_signal(2)
        out, _ = shallow.communicate(timeout=30)
        shallow_report = json.loads([ln for ln in out.splitlines() if ln.startswith('{')][-1])
    finally:
        for p in (proc, sink, shallow):
            if p is not None and p.poll() is None:
                p.terminate()
                p.wait(timeout=10)
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown()
    lat = np.array(lateness[:received]) * 1e-9
    last = status[-1]
    published = int(last['samples'])
    sub = {f'sub_lateness_{k}_s': float(np.percentile(lat, p)) if lat.size else float('nan')
           for k, p in (('p50', 50), ('p99', 99), ('max', 100))}
    if not gauge_listener:        # the depth-5 subscriber's own arrivals, its whole run
        sub = {f'sub_lateness_{k}_s': shallow_report[f'lateness_{k}_s'] or float('nan')
               for k in ('p50', 'p99', 'max')}
    rate = received / (w1 - w0) if gauge_listener else \
        shallow_report['count'] / max(published / RATE, 1e-9)       # over the node's run
    return {'cpu_fraction': (c1 - c0) / (w1 - w0), 'received_per_s': rate,
            'node_worst_lateness_s': last['worst_lateness_s'], 'overruns': last['overruns'],
            **sub,
            'rtf': last['real_time_factor_mean'], 'publish_errors': last['publish_errors'],
            'shallow_fraction': shallow_report['unique'] / max(published, 1),
            'shallow_rate_hz': shallow_report['rate_hz']}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--quick', action='store_true', help='4 s windows instead of 20 s')
    ap.add_argument('--seconds', type=float, default=None, help='measurement window [s]')
    ap.add_argument('--shallow-executor', choices=('single_threaded', 'events'),
                    default='single_threaded', help='executor of the depth-5 subscriber')
    ap.add_argument('--rig-child', action='store_true', help=argparse.SUPPRESS)
    ap.add_argument('--baseline-child', action='store_true', help=argparse.SUPPRESS)
    ap.add_argument('--sink-child', type=float, help=argparse.SUPPRESS)
    args, ros_args = ap.parse_known_args()
    if args.sink_child:
        return run_sink(args.sink_child)
    if args.rig_child or args.baseline_child:
        return run_child(args.baseline_child)    # rclpy reads the --ros-args of sys.argv
    os.environ.setdefault('ROS_DOMAIN_ID', '61')
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    seconds = args.seconds or (4.0 if args.quick else 20.0)
    ex = args.shallow_executor
    only = measure(seconds, False, 4, ex, gauge_listener=False, ideal_sink=False)
    alone = measure(seconds, False, 4, ex, gauge_listener=False)
    rig = measure(seconds, False, 4, ex)
    defaults = measure(seconds, False, 4, ex, dds_defaults=True)
    before = measure(seconds, False, 0, ex)
    base = measure(seconds, True, 4, ex)
    load = os.getloadavg()[0]
    print(f'sim_node, steel_342rpm at real time, {seconds:g} s window ({RATE} Hz; gauges and ideal '
          f'each taken by another process; load average {load:.1f} on {os.cpu_count()} cores):')
    for name, r in (('ros2 topic hz alone', only), ('after, one gauges reader', alone),
                    ('after: paced, groups of 5', rig),
                    ('paced, Fast DDS defaults', defaults),
                    ('before: a block at once', before), ('baseline (publishing only)', base)):
        print(f'  {name:27s} CPU {100 * r["cpu_fraction"]:5.1f} % of a core, '
              f'{r["received_per_s"]:6.0f} msg/s received, RTF {r["rtf"]:.3f}, '
              f'{r["overruns"]} overruns, {r["publish_errors"]} publish errors, node worst '
              f'lateness {r["node_worst_lateness_s"]:.4f} s, '
              f'subscriber lateness p50/p99/max {r["sub_lateness_p50_s"]:.4f}/'
              f'{r["sub_lateness_p99_s"]:.4f}/{r["sub_lateness_max_s"]:.4f} s; '
              f'best-effort depth-5 subscriber ({ex}) got '
              f'{100 * r["shallow_fraction"]:.1f} %, measured {r["shallow_rate_hz"]:.1f} Hz')
    print(f'  ros2 topic hz alone: the depth-5 subscriber the only reader of any per-sample topic '
          f'(nobody takes ideal, which the node then does not send); one gauges reader: the same '
          f'with ideal taken by another process (lateness from the depth-5 arrivals in both); '
          f'the other lines add a reliable gauges reader')
    print(f'  paced / before: depth-5 fraction {rig["shallow_fraction"] / max(before["shallow_fraction"], 1e-9):.1f}x, '
          f'worst lateness {rig["node_worst_lateness_s"] / max(before["node_worst_lateness_s"], 1e-9):.2f}x, '
          f'CPU {rig["cpu_fraction"] / max(before["cpu_fraction"], 1e-9):.2f}x '
          f'(targets: >= 99 %, rate within 1 % of {RATE} Hz, worst lateness < 0.010 s)')
    print(f'  node profile / Fast DDS defaults, paced: CPU '
          f'{rig["cpu_fraction"] / max(defaults["cpu_fraction"], 1e-9):.2f}x, depth-5 fraction '
          f'{rig["shallow_fraction"] / max(defaults["shallow_fraction"], 1e-9):.2f}x, worst lateness '
          f'{rig["node_worst_lateness_s"] / max(defaults["node_worst_lateness_s"], 1e-9):.2f}x')
    print(f'  ratio rig / baseline CPU: {rig["cpu_fraction"] / max(base["cpu_fraction"], 1e-9):.2f}'
          f'; model share {100 * (rig["cpu_fraction"] - base["cpu_fraction"]):.1f} % of a core'
          f' (target: rig under 25 %)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
