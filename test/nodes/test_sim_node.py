"""sim_node on a real ROS 2 graph: in this process on an executor, and as the installed
``lib/fourbar_rig/sim_node`` started as ``ros2 run`` would (found through the ament index).

Each test has its own rclpy Context and topic prefix in an isolated domain (ROS_DOMAIN_ID,
localhost discovery); every wait has a deadline.  Published values are compared with
``RigStream`` run in the test for the same configuration and parameters.
"""
import copy
import json
import math
import os
import signal
import subprocess
import time

import numpy as np
import pytest
import yaml

rclpy = pytest.importorskip('rclpy')
from rcl_interfaces.msg import Parameter as ParameterMsg  # noqa: E402
from rcl_interfaces.msg import ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402
from sensor_msgs.msg import JointState, TimeReference  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from conftest import child_env, installed_prefix  # noqa: E402
from support.ros import spin_until
from fourbar_rig.config import load_config, parse_config  # noqa: E402
from fourbar_rig.nodes.sim_node import SimNode  # noqa: E402
from fourbar_rig.realtime.stream import LINKS, RigStream  # noqa: E402

RPM, NEW_RPM = 342.0, 300.0
NS = 10 ** 9


def stamp_ns(header):
    return header.stamp.sec * NS + header.stamp.nanosec


def fast_executor(ctx):
    """rclpy's EventsExecutor where it exists (about 20,000 msg/s here, against 7,000 for the
    SingleThreadedExecutor: the listener keeps up with 5,500 msg/s on a loaded machine); only
    its timed spin_once / spin_until_future_complete are used (the untimed spin never runs
    callbacks in the rclpy 9.1.2 wheel)."""
    try:
        from rclpy.experimental.events_executor import EventsExecutor
    except ImportError:
        return SingleThreadedExecutor(context=ctx)
    return EventsExecutor(context=ctx)


class Listener:
    """Subscribes to every sim topic under ``prefix``; per-sample topics raw (bytes)."""

    def __init__(self, node, prefix):
        self.raw = {'gauges': [], 'ideal': [], 'gauges_measured': []}
        self.msgs = {'trigger': [], 'joint_states': [], 'status': [], 'rig_config': []}
        q = QoSProfile(depth=6000, reliability=ReliabilityPolicy.RELIABLE)
        for name in self.raw:
            node.create_subscription(JointState, f'{prefix}/{name}', self.raw[name].append, q,
                                     raw=True)
        for name, cls in (('trigger', TimeReference), ('joint_states', JointState),
                          ('status', String)):
            node.create_subscription(cls, f'{prefix}/{name}', self.msgs[name].append, q)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        node.create_subscription(String, f'{prefix}/rig_config', self.msgs['rig_config'].append,
                                 latched)

    def samples(self, name):
        msgs = [deserialize_message(b, JointState) for b in self.raw[name]]
        return (np.array([stamp_ns(m.header) for m in msgs], np.int64),
                np.array([list(m.position) for m in msgs]), msgs)

    def run_record(self):
        return yaml.safe_load(self.msgs['rig_config'][0].data)


def check_stamps(stamps, start_ns, rate, count):
    """Exactly start + round(k / rate) for k = 0..count-1: none missing, none extra."""
    k = np.arange(count)
    assert stamps.size == count, f'{stamps.size} samples, expected {count}'
    from fractions import Fraction
    r = Fraction(rate).limit_denominator(10 ** 6)
    exact = [start_ns + int(Fraction(int(i) * NS) / r + Fraction(1, 2)) for i in k]
    assert stamps.tolist() == exact


def reference(cfg, rate, t_end, change=None, accel=100.0):
    """RigStream samples up to t_end [s], with an rpm change at ``change`` = (t, rpm)."""
    rs = RigStream(cfg, sample_rate_hz=rate, motor_accel_rpm_s=accel, start='steady',
                   torque_every=10 ** 6)
    blocks = []
    if change is not None:
        blocks.append(rs.advance_rel(change[0]))
        rs.set_rpm(change[1])
    blocks.append(rs.advance_rel(t_end))
    return {f'{link}_{q}': np.concatenate([b.gauges[link][q] for b in blocks])
            for link in LINKS for q in ('strain', 'w', 'w_rel')}


def close(a, b, rel=1e-8):
    np.testing.assert_allclose(a, b, rtol=0, atol=rel * np.max(np.abs(b)))


# ---------------------------------------------------------------------- in this process
def start_in_process(ctx, prefix, **params):
    overrides = [Parameter(k, value=v) for k, v in {**dict(
        topic_prefix=prefix, sample_rate_hz=500.0, joint_state_rate_hz=50.0,
        wait_for_subscribers=1), **params}.items()]
    return SimNode(context=ctx, parameter_overrides=overrides)


def test_in_process_topics_stamps_values_and_rpm_change(ros_context):
    prefix, rate, duration, accel = f'/t_sim_inproc_{os.getpid()}', 500.0, 3.0, 1000.0
    ex = SingleThreadedExecutor(context=ros_context)
    listener_node = Node('t_sim_listener', context=ros_context)
    listener = Listener(listener_node, prefix)
    sim = start_in_process(ros_context, prefix, duration_s=duration, motor_accel_rpm_s=accel)
    try:
        ex.add_node(sim)
        ex.add_node(listener_node)
        assert spin_until(ex, lambda: sim.stream.time_s >= 1.0, 20)
        assert sim.set_parameters([Parameter('rpm', value=NEW_RPM)])[0].successful
        t_change = sim.stream.time_s
        bad = sim.set_parameters([Parameter('rpm', value=-3.0)])[0]
        assert not bad.successful and 'rpm' in bad.reason
        fixed = sim.set_parameters([Parameter('sample_rate_hz', value=100.0)])[0]
        assert not fixed.successful and 'sample_rate_hz' in fixed.reason
        assert sim.get_parameter('rpm').value == NEW_RPM
        ex.spin_until_future_complete(sim.done, timeout_sec=30)
        assert sim.done.done()
        count = math.floor(duration * rate) + 1
        assert spin_until(ex, lambda: len(listener.raw['ideal']) >= count, 10)
        spin_until(ex, lambda: False, 0.3)              # nothing more may arrive
    finally:
        ex.shutdown()
        sim.destroy_node()
        listener_node.destroy_node()
    for name in ('gauges', 'ideal', 'trigger', 'joint_states', 'status', 'rig_config'):
        assert listener.raw.get(name) or listener.msgs.get(name), f'nothing on {prefix}/{name}'
    assert not listener.raw['gauges_measured']         # no instrumentation in the preset
    record = listener.run_record()
    assert record['config']['name'] == 'steel_342rpm' and record['run']['sample_rate_hz'] == rate
    start = record['run']['start_time_ns']
    stamps, values, msgs = listener.samples('gauges')
    check_stamps(stamps, start, rate, count)
    assert list(msgs[0].name) == ['coupler_strain', 'rocker_strain']
    ref = reference(load_config('steel_342rpm'), rate, duration, (t_change, NEW_RPM), accel)
    for c, link in enumerate(LINKS):
        close(values[:, c], ref[f'{link}_strain'])
    istamps, ivalues, imsgs = listener.samples('ideal')
    assert np.array_equal(istamps, stamps)
    for c, name in enumerate(imsgs[0].name):
        close(ivalues[:, c], ref[name])
    trig = (np.array([stamp_ns(m.header) for m in listener.msgs['trigger']]) - start) / NS
    period = np.diff(trig)                         # stamps relative to the start: no rounding
    np.testing.assert_allclose(period[trig[1:] <= t_change], 60 / RPM, atol=2e-9)
    t_ramp = t_change + (RPM - NEW_RPM) / accel
    np.testing.assert_allclose(period[trig[:-1] >= t_ramp], 60 / NEW_RPM, atol=2e-9)
    js = listener.msgs['joint_states']
    assert len(js) == math.floor((count - 1) / 10) + 1          # every 10th sample at 50 Hz
    assert [stamp_ns(m.header) for m in js] == stamps[::10].tolist()
    w = np.array([m.velocity[0] for m in js]) * 30 / math.pi
    assert w[0] == pytest.approx(RPM) and w[-1] == pytest.approx(NEW_RPM)
    assert all(math.isfinite(m.effort[0]) and list(m.name) == ['crank', 'coupler', 'rocker']
               for m in js)
    status = json.loads(listener.msgs['status'][-1].data)
    assert status['samples'] == count and status['rpm_setpoint'] == NEW_RPM


def test_in_process_a_topic_nobody_subscribes_to_is_not_sent_and_counted(ros_context):
    """Lazy per-sample topics: /ideal without a subscriber is neither serialised nor sent;
    every sample is either sent or counted in samples_unsubscribed; a subscriber that joins
    later gets every sample from a block on (a contiguous tail).  Joint states, which nobody
    takes here, are counted there too."""
    prefix, rate, duration = f'/t_sim_lazy_{os.getpid()}', 500.0, 3.0
    ex = SingleThreadedExecutor(context=ros_context)
    node = Node('t_sim_lazy_listener', context=ros_context)
    q = QoSProfile(depth=6000, reliability=ReliabilityPolicy.RELIABLE)
    got = {'gauges': [], 'ideal': [], 'status': []}
    node.create_subscription(JointState, f'{prefix}/gauges', got['gauges'].append, q, raw=True)
    node.create_subscription(String, f'{prefix}/status', got['status'].append, q)
    sim = start_in_process(ros_context, prefix, duration_s=duration, wait_for_subscribers=0)
    try:
        ex.add_node(sim)
        ex.add_node(node)
        assert spin_until(ex, lambda: sim.stream.time_s >= 1.0, 20)
        node.create_subscription(JointState, f'{prefix}/ideal', got['ideal'].append, q,
                                 raw=True)
        ex.spin_until_future_complete(sim.done, timeout_sec=30)
        assert sim.done.done()
        spin_until(ex, lambda: False, 0.5)
        final = sim.status()
    finally:
        ex.shutdown()
        sim.destroy_node()
        node.destroy_node()
    count = math.floor(duration * rate) + 1
    unsent = final['samples_unsubscribed']
    assert final['samples'] == count and 'gauges_measured' not in unsent
    assert len(got['gauges']) + unsent['gauges'] == count
    assert len(got['gauges']) > count / 2                      # matched within the first second
    ideal = [stamp_ns(deserialize_message(b, JointState).header) for b in got['ideal']]
    assert 0 < len(ideal) < count - rate / 2                    # joined after a second
    assert len(ideal) + unsent['ideal'] == count
    # nobody took joint states: none sent (no torque computed), every one counted
    assert unsent['joint_states'] == -(-count // sim.decimation)
    step = NS / rate
    assert np.all(np.abs(np.diff(ideal) - step) <= 1)           # contiguous: nothing skipped
    gauges = [stamp_ns(deserialize_message(b, JointState).header) for b in got['gauges']]
    assert ideal[-1] == gauges[-1]                              # the tail up to the last sample


def run_variant(ctx, tmp_path, raw, tag, topic, timeout_s, rate=500.0, duration=1.0):
    """Run the in-process node on the configuration ``raw`` for ``duration`` [s] until every
    sample of ``topic`` has arrived; returns (listener, the destroyed node, sample count)."""
    path = tmp_path / f'{tag}.yaml'
    path.write_text(yaml.safe_dump(raw))
    prefix = f'/t_sim_{tag}_{os.getpid()}'
    ex = SingleThreadedExecutor(context=ctx)
    listener_node = Node(f't_sim_listener_{tag}', context=ctx)
    listener = Listener(listener_node, prefix)
    sim = start_in_process(ctx, prefix, duration_s=duration, rig_config=str(path))
    count = math.floor(duration * rate) + 1
    try:
        ex.add_node(sim)
        ex.add_node(listener_node)
        ex.spin_until_future_complete(sim.done, timeout_sec=timeout_s)
        assert sim.done.done()
        assert spin_until(ex, lambda: len(listener.raw[topic]) >= count, 10)
    finally:
        ex.shutdown()
        sim.destroy_node()
        listener_node.destroy_node()
    return listener, sim, count


def test_in_process_instrumented_preset_publishes_the_measured_channels(ros_context, tmp_path):
    raw = copy.deepcopy(load_config('steel_342rpm').raw)
    raw['instrumentation'] = {'noise': {'white_rms_V': 0.01, 'seed': 3},
                              'trigger': {'latency_s': 2e-4}}
    rate = 500.0
    listener, sim, count = run_variant(ros_context, tmp_path, raw, 'inst', 'gauges_measured', 30)
    vps = sim.stream._chain.volts_per_strain
    stamps, values, msgs = listener.samples('gauges_measured')
    assert list(msgs[0].name) == ['coupler_volts', 'rocker_volts', 'coupler_strain',
                                  'rocker_strain']
    check_stamps(stamps, listener.run_record()['run']['start_time_ns'], rate, count)
    np.testing.assert_allclose(values[:, 2:], values[:, :2] / vps, rtol=1e-15)
    _, ideal, _ = listener.samples('gauges')
    noise = values[:, 2:] - ideal                     # white noise 0.01 V -> strain
    assert 0.5 < np.std(noise) * vps / 0.01 < 1.5
    trig = listener.msgs['trigger']
    lat = [stamp_ns(m.header) - (m.time_ref.sec * NS + m.time_ref.nanosec) for m in trig]
    assert lat and all(abs(x - 200_000) <= 1 for x in lat)


def test_in_process_bad_parameters_raise_one_config_error(ros_context):
    from fourbar_rig.errors import ConfigError
    for params, word in (({'rig_config': 'no_such_rig'}, 'no_such_rig'),
                         ({'rmp': 300.0}, 'rmp'), ({'block_period_s': 0.0}, 'block_period_s')):
        with pytest.raises(ConfigError, match=word):
            start_in_process(ros_context, '/t_sim_bad', **params)


# ---------------------------------------------------------------------- installed executable
def installed_sim_node():
    exe = installed_prefix() / 'lib' / 'fourbar_rig' / 'sim_node'
    assert exe.is_file() and os.access(exe, os.X_OK), f'{exe} missing or not executable'
    return exe


def run_sim(*params, timeout=30):
    cmd = [str(installed_sim_node()), '--ros-args'] + [a for p in params for a in ('-p', p)]
    return subprocess.run(cmd, env=child_env(), capture_output=True, text=True, timeout=timeout)


def one_error_line(proc, word):
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    lines = [ln for ln in (proc.stdout + proc.stderr).splitlines() if ln.strip()]
    assert len(lines) == 1, lines
    assert word in lines[0] and 'Traceback' not in lines[0]


def test_installed_bad_config_fails_with_one_line():
    one_error_line(run_sim('rig_config:=no_such_rig'), 'no_such_rig')


def test_installed_bad_and_unknown_parameters_fail_with_one_line():
    one_error_line(run_sim('sample_rate_hz:=-5.0'), 'sample_rate_hz')
    one_error_line(run_sim('rmp:=300.0'), 'rmp')
    one_error_line(run_sim('rpm:=1e9'), 'beyond what the model can run')
    one_error_line(run_sim('real_time_factor:=1000.0'), 'beyond what this machine can run')


def test_installed_start_up_error_is_logged_under_the_remapped_name():
    cmd = [str(installed_sim_node()), '--ros-args', '-r', '__node:=renamed_sim', '-p',
           'sample_rate_hz:=-5.0']
    proc = subprocess.run(cmd, env=child_env(), capture_output=True, text=True, timeout=30)
    one_error_line(proc, 'sample_rate_hz')
    assert '[renamed_sim]' in proc.stderr and '[sim_node]' not in proc.stderr, proc.stderr


def set_rpm_service(node, executor, value, node_name, name='rpm'):
    """Set one parameter through the node's /set_parameters service (what `ros2 param set`
    calls); returns its SetParametersResult."""
    client = node.create_client(SetParameters, f'/{node_name}/set_parameters')
    assert client.wait_for_service(timeout_sec=10)
    pv = (ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=value)
          if isinstance(value, bool) else
          ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value))
    request = SetParameters.Request(parameters=[ParameterMsg(name=name, value=pv)])
    future = client.call_async(request)
    executor.spin_until_future_complete(future, timeout_sec=10)
    assert future.done()
    return future.result().results[0]


def test_installed_node_streams_every_sample_and_follows_an_rpm_change(ros_context):
    exe = installed_sim_node()
    prefix, rate, duration, accel = f'/t_sim_proc_{os.getpid()}', 2751.2, 4.0, 1000.0
    ex = fast_executor(ros_context)
    node = Node('t_sim_proc_listener', context=ros_context)
    listener = Listener(node, prefix)
    ex.add_node(node)
    name = f'sim_node_{os.getpid()}'
    # half real time: 2,751 msg/s for gauges + ideal, so a listener on a machine busy with
    # other tests still keeps up (the node's history holds one second of samples)
    cmd = [str(exe), '--ros-args', '-r', f'__node:={name}', '-p', f'topic_prefix:={prefix}',
           '-p', f'duration_s:={duration}', '-p', 'wait_for_subscribers:=1',
           '-p', f'motor_accel_rpm_s:={accel}', '-p', 'real_time_factor:=0.5']
    proc = subprocess.Popen(cmd, env=child_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        assert spin_until(ex, lambda: len(listener.raw['gauges']) > 1.5 * rate, 30)
        refused = set_rpm_service(node, ex, -1.0, name)
        assert not refused.successful and 'rpm' in refused.reason
        # the sim is the clock: with use_sim_time its timers would wait for a /clock nobody
        # sends (issue 13 item 1)
        refused = set_rpm_service(node, ex, True, name, 'use_sim_time')
        assert not refused.successful and 'use_sim_time' in refused.reason
        # 1e9 rpm killed the node allocating 18.5 GiB (item 8): refused, and the run goes on
        refused = set_rpm_service(node, ex, 1e9, name)
        assert not refused.successful and 'beyond what the model can run' in refused.reason
        assert set_rpm_service(node, ex, NEW_RPM, name).successful
        n_before = len(listener.raw['gauges'])
        count = math.floor(duration * rate) + 1
        done = spin_until(ex, lambda: proc.poll() is not None and len(listener.raw['gauges'])
                          >= count and len(listener.raw['ideal']) >= count, 30)
        assert done, (f'after 30 s: exit code {proc.poll()}, {len(listener.raw["gauges"])} '
                      f'gauges and {len(listener.raw["ideal"])} ideal of {count}')
        spin_until(ex, lambda: False, 0.3)
    finally:
        if proc.poll() is None:
            proc.kill()
        out, err = proc.communicate(timeout=10)
        ex.shutdown()
        node.destroy_node()
    assert proc.returncode == 0, err
    assert 'Traceback' not in err
    record = listener.run_record()
    assert record['run']['topic_prefix'] == prefix
    stamps, values, _ = listener.samples('gauges')
    check_stamps(stamps, record['run']['start_time_ns'], rate, count)
    ref = reference(load_config('steel_342rpm'), rate, (n_before - 1) / rate)
    for c, link in enumerate(LINKS):          # before the change: the core's values
        close(values[:n_before, c], ref[f'{link}_strain'])
    istamps, ivalues, imsgs = listener.samples('ideal')
    assert np.array_equal(istamps, stamps) and list(imsgs[0].name)[2] == 'coupler_w'
    close(ivalues[:n_before, 2], ref['coupler_w'])
    trig = np.array([stamp_ns(m.header) for m in listener.msgs['trigger']])
    period = np.diff(trig) / NS
    assert trig.size >= 20
    np.testing.assert_allclose(period[:5], 60 / RPM, atol=2e-9)
    np.testing.assert_allclose(period[-3:], 60 / NEW_RPM, atol=2e-9)
    transition = period[(period > 60 / RPM + 1e-6) & (period < 60 / NEW_RPM - 1e-6)]
    assert 1 <= transition.size <= 2                   # the 42 ms ramp falls in one or two
    w = np.array([m.velocity[0] for m in listener.msgs['joint_states']]) * 30 / math.pi
    assert w[0] == pytest.approx(RPM) and w[-1] == pytest.approx(NEW_RPM)
    assert np.any((w < RPM - 1) & (w > NEW_RPM + 1))   # samples inside the ramp


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_installed_node_stops_promptly_on_a_signal(ros_context, sig):
    exe = installed_sim_node()
    prefix = f'/t_sim_signal_{os.getpid()}_{int(sig)}'
    ex = SingleThreadedExecutor(context=ros_context)
    node = Node('t_sim_signal_listener', context=ros_context)
    listener = Listener(node, prefix)
    ex.add_node(node)
    proc = subprocess.Popen([str(exe), '--ros-args', '-p', f'topic_prefix:={prefix}'],
                            env=child_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        assert spin_until(ex, lambda: len(listener.msgs['status']) >= 1, 30)
        proc.send_signal(sig)
        t0 = time.monotonic()
        proc.wait(timeout=5)
        elapsed = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
        out, err = proc.communicate(timeout=10)
        ex.shutdown()
        node.destroy_node()
    # measured 0.4-1.0 s (the node's own stop takes 0.03 s, Python's interpreter teardown the
    # rest); 2 s keeps a loaded CI machine from failing it and still tells a stop from a hang
    assert elapsed < 2.0, f'{elapsed:.2f} s from {sig.name} to exit'
    assert proc.returncode == 0, err
    assert 'Traceback' not in err and 'stopped at sim time' in err
    assert 'Failed' not in err and 'ERROR' not in err, err


def test_in_process_nonlinear_kinematics_publishes_the_nonlinear_stream(ros_context, tmp_path):
    """model.kinematics: nonlinear (co-rotational links) on the graph: every sample of 1 s, the
    gauges those of the ROS-free RigStream with the same configuration."""
    raw = copy.deepcopy(load_config('steel_342rpm').raw)
    raw['model']['kinematics'] = 'nonlinear'
    rate, duration = 500.0, 1.0
    listener, _, count = run_variant(ros_context, tmp_path, raw, 'nl', 'gauges', 60, rate,
                                     duration)
    assert listener.run_record()['config']['model']['kinematics'] == 'nonlinear'
    stamps, values, _ = listener.samples('gauges')
    check_stamps(stamps, listener.run_record()['run']['start_time_ns'], rate, count)
    ref = reference(parse_config(raw), rate, duration)
    for c, link in enumerate(LINKS):
        close(values[:, c], ref[f'{link}_strain'])
