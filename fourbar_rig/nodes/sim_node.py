"""``sim_node``: the virtual rig on the ROS 2 graph.

A timer ticks every ``block_period_s``; each tick advances :class:`fourbar_rig.realtime.stream.RigStream`
one block ahead of the present (wall time since the start x ``real_time_factor``) and hands the
block to a :class:`fourbar_rig.realtime.pacing.Pacer`, which publishes it in groups of
``publish_group`` samples, each group when its last sample falls due (``publish_group`` 0, or
``real_time_factor`` 0: every sample that fell due at once, a block a tick).  Each sample is
stamped with its own simulated instant start + k / sample_rate_hz (start = the node clock when
streaming begins), never with the time it is sent.

Topics (SI units; per-sample messages carry the sample's stamp in the header):

==========================  ==========================  ===========================================
topic                       type                        content
==========================  ==========================  ===========================================
<prefix>/gauges             sensor_msgs/JointState      one a sample: name [coupler_strain,
                                                        rocker_strain], position = surface strain
                                                        at the gauge [1] (the model's, exact)
<prefix>/ideal              sensor_msgs/JointState      one a sample: name [coupler_strain,
                                                        rocker_strain, coupler_w, rocker_w,
                                                        coupler_w_rel, rocker_w_rel], position
                                                        [1, 1, m, m, m, m] (the ideal model)
<prefix>/gauges_measured    sensor_msgs/JointState      with instrumentation only, one a sample:
                                                        name [coupler_volts, rocker_volts,
                                                        coupler_strain, rocker_strain], position
                                                        [V, V, 1, 1] (strain = volts / V-per-strain)
<prefix>/joint_states       sensor_msgs/JointState      every D-th sample: [crank, coupler, rocker]
                                                        link angles [rad] and rates [rad/s], effort
                                                        [crank drive torque N m, 0, 0]; sent in
                                                        batches of 0.2 s (the torque's cost)
<prefix>/trigger            sensor_msgs/TimeReference   one a revolution: header.stamp = pulse as
                                                        the pickup reports it, time_ref = true
                                                        crank-zero instant, source crank_zero_index
<prefix>/rig_config         std_msgs/String             YAML (sim_params.run_record), latched
<prefix>/status             std_msgs/String             JSON once a second: achieved RTF, overruns,
                                                        lateness, process CPU fraction, sim time,
                                                        set-point, publish errors
/clock                      rosgraph_msgs/Clock         with publish_clock: sim time each tick
==========================  ==========================  ===========================================

QoS: every topic reliable, keep-last; per-sample topics depth = one second of samples (a slow
subscriber may stall that long without losing data; keep-all would block the publisher).
A per-sample topic with no subscriber is neither serialised nor sent (checked each tick, so a
subscriber that joins gets samples from the next block on; volatile durability means it could
not have had the earlier ones anyway), counted in the status' ``samples_unsubscribed``; so are
joint states without a subscriber or a live view (checked each 0.2 s batch: their
crank torque, one model call a batch, is then not computed either);
rig_config transient-local depth 1 (a late recorder still gets it).  Parameters:
:class:`fourbar_rig.realtime.sim_parameters.SimParameters`; only ``rpm`` may change while running.  An unknown
``-p`` name, a bad value or a bad configuration is one error line and exit code 2.
"""
import gc
import json
import math
import os
import sys
import threading
import time
from typing import Any

from rcl_interfaces.msg import SetParametersResult
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, TimeReference
from std_msgs.msg import Float64MultiArray, String

from fourbar_rig.config import load_config
from fourbar_rig.errors import ConfigError, FourbarError
from fourbar_rig.live.from_parameters import live_settings_of, open_live_view, score_names
from fourbar_rig.live.settings import layout_path
from fourbar_rig.nodes.entry import node_startup, run_node
from fourbar_rig.nodes.node_parameters import declare_from, refuse_fixed
from fourbar_rig.nodes.sim_topics import checked_serializer, qos
from fourbar_rig.parameters import as_parameters
from fourbar_rig.realtime.dds_profile import profile_environment
from fourbar_rig.realtime.limits import speed_limits
from fourbar_rig.realtime.pacing import Pacer, group_slices
from fourbar_rig.realtime.sim_messages import PER_SAMPLE, qos_depth
from fourbar_rig.realtime.stream import RigStream
from fourbar_rig.realtime.sim_parameters import (RUNTIME_PARAMETERS, SIM_DEFAULTS, SIM_UNITS,
                                    joint_state_decimation, run_record, topic_names,
                                    validate_rpm, validate_sim_params)

__all__ = ['SimNode', 'main']

_NS = 1_000_000_000
USE_SIM_TIME_REFUSED = ('use_sim_time = true: the sim node makes the rig\'s time itself '
                        '(publish_clock:=true gives /clock to the others)')
STATUS_PERIOD_S = 1.0
JOINT_BATCH_S = 0.2     # joint states go out in batches of this much sim time (one torque call)
PACER_SWITCH_INTERVAL_S = 0.001     # s, sys.setswitchinterval in main()
FINAL_ACK_TIMEOUT_S = 5.0           # s, at duration_s: wait this long for reliable subscribers


class SimNode(Node):
    """Wires rclpy to RigStream; ``done`` completes when ``duration_s`` is reached."""

    def __init__(self, node_name: str = 'sim_node', **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.done: Future = Future()
        with node_startup(self):
            self._setup()

    # ------------------------------------------------------------------ setup
    def _read_parameters(self):
        values = declare_from(self, SIM_DEFAULTS, lambda name, default: (
            f'[{SIM_UNITS[name]}] ' if SIM_UNITS[name] else '') + f'default {default!r}')
        if self.get_parameter('use_sim_time').value:
            raise ConfigError(USE_SIM_TIME_REFUSED)
        return validate_sim_params(values)

    def _setup(self):
        self.params = p = self._read_parameters()
        live = live_settings_of(as_parameters(p), p.sample_rate_hz)   # bad value / port: now
        self.cfg = load_config(p.rig_config)
        rpm = p.rpm or self.cfg.rpm
        rtf = p.real_time_factor
        self._chunk_s = p.block_period_s                 # sim seconds a tick at rtf = 0
        self._max_chunk_s = 4 * p.block_period_s * max(rtf, 1.0)
        self.limits = speed_limits(self.cfg, self._max_chunk_s)
        self.limits.check(rpm, 'rpm' if p.rpm else f'speed.rpm of {self.cfg.name}')
        self.decimation = joint_state_decimation(p.sample_rate_hz, p.joint_state_rate_hz)
        self.stream = RigStream(self.cfg, p.sample_rate_hz, p.motor_accel_rpm_s, rpm,
                                start=p.start, torque_every=self.decimation,
                                defer_torque=True)
        self._joint_blocks = []      # blocks whose joint states wait for their batch's torque
        self.topics = topic_names(p.topic_prefix)
        fs, fj = p.sample_rate_hz, p.joint_state_rate_hz
        depth = qos_depth('gauges', fs, fj)
        pub = self.create_publisher
        self._pub = {'gauges': pub(JointState, self.topics['gauges'], qos(depth)),
                     'joint_states': pub(JointState, self.topics['joint_states'],
                                         qos(qos_depth('joint_states', fs, fj))),
                     'trigger': pub(TimeReference, self.topics['trigger'],
                                    qos(qos_depth('trigger', fs, fj))),
                     'rig_config': pub(String, self.topics['rig_config'], qos(1, True)),
                     'status': pub(String, self.topics['status'], qos(10))}
        if p.publish_ideal:
            self._pub['ideal'] = pub(JointState, self.topics['ideal'], qos(depth))
        if self.cfg.instrumentation is not None:
            self._pub['gauges_measured'] = pub(JointState, self.topics['gauges_measured'],
                                               qos(depth))
        if p.publish_clock:
            self._pub['clock'] = pub(Clock, self.topics['clock'], qos(10))
        self._ser = checked_serializer(self.decimation, self._pub)
        self._per_sample = [k for k in PER_SAMPLE if k in self._pub]    # this run's, fixed
        self._wall0, self._waiting = None, False
        self._end_wall: float | None = None    # when the last sample went out (duration_s)
        self._stats = {'ticks': 0, 'overruns': 0, 'worst_lateness_s': 0.0, 'samples': 0,
                       'longest_tick_s': 0.0, 'publish_errors': 0,
                       'unsubscribed': dict.fromkeys(self._per_sample + ['joint_states'], 0)}
        self._last_publish_error = ''
        self._send_lock = threading.Lock()
        # paced: computed one block ahead, released in groups by the pacer thread
        self._paced = rtf > 0 and p.publish_group > 0
        self._lead_s = 2 * p.block_period_s if self._paced else 0.0   # ride out a late tick
        self._pacer = Pacer() if self._paced else None
        self._final_pending = False
        self._interval = dict(self._stats, wall=time.monotonic(), sim=0.0,
                              cpu=time.process_time())
        self.live = open_live_view(live, self.stream.model, p.sample_rate_hz, self.decimation,
                                   p.topic_prefix, self.cfg.instrumentation is not None)
        if self.live is not None:
            self.create_subscription(Float64MultiArray, p.foxglove_scores_topic,
                                     self._on_scores, 10)
            self.get_logger().info(f'Foxglove live view: ws://{p.foxglove_host}:'
                                   f'{self.live.port} (layout {layout_path()})')
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._timer = self.create_timer(p.block_period_s if rtf > 0 else 0.0, self._tick)
        self._status_timer = self.create_timer(STATUS_PERIOD_S, self._report)
        self.get_logger().info(
            f'rig {self.cfg.name} ({self.cfg.source}) at {rpm:g} rpm, {p.sample_rate_hz:g} '
            f'Hz, start {p.start}, real-time factor {rtf:g}; publishing under '
            f'{p.topic_prefix}')

    # ------------------------------------------------------------------ parameters
    def _on_set_parameters(self, params):
        refused = refuse_fixed(params, set(SIM_DEFAULTS) - set(RUNTIME_PARAMETERS),
                               'are fixed while the node runs; restart it to change them')
        if not refused.successful:
            return refused
        if any(q.name == 'use_sim_time' and q.value for q in params):
            # its timers would wait for a /clock nobody sends (the sim is the clock), then
            # release the backlog at once when set back
            return SetParametersResult(successful=False, reason=USE_SIM_TIME_REFUSED)
        for q in params:
            if q.name == 'rpm':
                try:
                    rpm = self.limits.check(validate_rpm(q.value) or self.cfg.rpm)
                    self.stream.set_rpm(rpm)
                except FourbarError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
                self.get_logger().info(f'motor set-point {rpm:g} rpm (ramp at '
                                       f'{self.params.motor_accel_rpm_s:g} rpm/s)')
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ streaming
    def _start(self):
        # paced, the first sample falls due one block after the start: the tick that computes
        # the first block (at once, below) then never makes its groups late
        margin = self.params.block_period_s if self._paced else 0.0
        self._wall0 = time.monotonic() + margin
        self.stream.start_time_ns = self.get_clock().now().nanoseconds + round(margin * 1e9)
        self._ser.start_time_ns = self.stream.start_time_ns        # the triggers' time_ref
        fs = self.params.sample_rate_hz
        extra = {'rpm_effective': self.stream.rpm_setpoint,
                 'start_time_ns': self.stream.start_time_ns,
                 'steps_per_revolution': self.stream.steps_per_revolution,
                 'joint_state_decimation': self.decimation,
                 'joint_state_rate_hz_actual': fs / self.decimation,
                 'topics': {k: v for k, v in self.topics.items() if k in self._pub}}
        self._send('rig_config', self._pub['rig_config'].publish,
                   (String(data=run_record(self.cfg, self.params, extra)),))
        self._interval.update(wall=self._wall0, cpu=time.process_time())

    def _tick(self):
        if self.done.done():
            return
        if self._final_pending:              # the last block is computed: wait for its release
            if self._pacer.pending == 0:
                self._finish()
            return
        if self._wall0 is None:
            want = self.params.wait_for_subscribers
            per_sample = self._per_sample
            if want and min(self._pub[k].get_subscription_count() for k in per_sample) < want:
                if not self._waiting:
                    self._waiting = True
                    self.get_logger().info(f'waiting for {want} subscriber(s) on each of '
                                           + ', '.join(self.topics[k] for k in per_sample))
                return
            self._start()
        w0 = time.monotonic()
        p, st = self.params, self.stream
        rtf = p.real_time_factor
        target = (w0 - self._wall0 + self._lead_s) * rtf if rtf > 0 else st.time_s + self._chunk_s
        target = min(target, st.time_s + self._max_chunk_s)
        if p.duration_s > 0:
            target = min(target, p.duration_s)
        block = st.advance_rel(target)
        final = p.duration_s > 0 and st.time_s >= p.duration_s
        self._publish(block, final)
        if self.live is not None:       # its joint states go with their torque (_publish)
            self.live.publish_block(block, joint_states=False)
        w1 = time.monotonic()
        s = self._stats
        s['ticks'] += 1
        s['samples'] += len(block)
        s['longest_tick_s'] = max(s['longest_tick_s'], w1 - w0)
        if rtf > 0 and w1 - w0 > p.block_period_s:
            s['overruns'] += 1
        if rtf > 0 and len(block) and not self._paced:
            s['worst_lateness_s'] = max(s['worst_lateness_s'],
                                        w1 - (self._wall0 + float(block.t[0]) / rtf))
        if final and self._paced:
            self._final_pending = True
        elif final:
            self._finish()

    def _finish(self):
        self._end_wall = time.monotonic()      # the stream ends here, not after the acks
        # a reliable subscriber that is behind (a busy machine) still gets the tail: the data
        # goes from the writer's history only while this process lives
        unacked = [name for name, pub in self._pub.items()
                   if not pub.wait_for_all_acked(Duration(seconds=FINAL_ACK_TIMEOUT_S))]
        if unacked:
            self.get_logger().warning(f'{unacked}: not every subscriber acknowledged the last '
                                      f'samples within {FINAL_ACK_TIMEOUT_S:g} s')
        self.get_logger().info(f'duration_s = {self.params.duration_s:g} s reached: '
                               f'{self._stats["samples"]} samples')
        self._report()
        self.done.set_result('duration')

    def _emit(self, due_first, due_last, job, count_lateness=True):
        """Run ``job`` now (unpaced) or when sim time ``due_last`` [s] falls due (paced); the
        lateness is counted from ``due_first`` (the oldest sample it publishes)."""
        if not self._paced:
            job()
            return
        rtf = self.params.real_time_factor
        self._pacer.submit(self._wall0 + due_last / rtf, job,
                           self._wall0 + due_first / rtf if count_lateness else math.nan)

    def _send(self, topic, send, items):
        """Publish each item; a failed publish (the middleware refusing, e.g. when a reliable
        history stays full because a subscriber stalls) is counted and reported, not raised."""
        failed = 0
        for item in items:
            try:
                send(item)
            except RuntimeError as exc:      # rclpy's RCLError
                failed += 1
                self._last_publish_error = f'{topic}: {exc}'
        if failed:
            with self._send_lock:            # the pacer thread and the executor both send
                self._stats['publish_errors'] += failed

    def _send_serialised(self, name, items):
        """Publish CDR bytes ``items`` on topic ``name`` (publish_raw where rclpy has it)."""
        pub = self._pub[name]
        with pub.handle:
            self._send(name, getattr(pub.handle, 'publish_raw', pub.publish), items)

    def _subscribed(self, n: int) -> list[str]:
        """The per-sample topics with a subscriber now; the others' ``n`` samples are counted
        as unsent (module docstring)."""
        out = []
        for name in self._per_sample:
            if self._pub[name].get_subscription_count() > 0:
                out.append(name)
            else:
                self._stats['unsubscribed'][name] += n
        return out

    def _joint_states_wanted(self) -> bool:
        """Joint states (and the crank torque they carry) have a reader: a subscriber of the
        topic, or the live view (which logs them too)."""
        return self._pub['joint_states'].get_subscription_count() > 0 or self.live is not None

    def _publish(self, block, final=False):
        pub, ser = self._pub, self._ser
        # topic: bytes a sample, of the topics somebody subscribes to
        payloads = ser.per_sample(block, self._subscribed(len(block))) if len(block) else {}
        group = self.params.publish_group if self._paced else 0
        for sl in group_slices(len(block), group):
            self._emit(float(block.t[sl.start]), float(block.t[sl.stop - 1]),
                       lambda sl=sl: self._send_group(payloads, sl))
        if block.torque_pending is not None:
            self._joint_blocks.append(block)
        first = self._joint_blocks[0].t[0] if self._joint_blocks else None
        if first is not None and (final or block.t[-1] - first >= JOINT_BATCH_S):
            if self._joint_states_wanted():
                self.stream.fill_torque(self._joint_blocks)
                for b in self._joint_blocks:
                    if self.live is not None:
                        self.live.publish_joint_states(b)
                    if len(b):
                        items = [data for _, data in ser.joint_states(b)]
                        self._emit(float(b.t[0]), float(b.t[-1]), lambda items=items:
                                   self._send_serialised('joint_states', items),
                                   count_lateness=False)
            else:              # nobody reads them: no torque (a model call a batch), no bytes
                self._stats['unsubscribed']['joint_states'] += sum(
                    int((b.k % self.decimation == 0).sum()) for b in self._joint_blocks)
            self._joint_blocks = []
        for t, (_, data) in zip(block.trigger_t.tolist(), ser.triggers(block)):
            self._emit(t, t, lambda data=data: self._send_serialised('trigger', [data]),
                       count_lateness=False)
        if 'clock' in pub:
            c = Clock()
            end = self.stream.time_s
            c.clock.sec, c.clock.nanosec = divmod(
                self.stream.start_time_ns + int(round(end * _NS)), _NS)
            self._emit(end, end, lambda c=c: self._send('clock', pub['clock'].publish, (c,)),
                       count_lateness=False)

    def _send_group(self, payloads, sl):
        """Publish samples ``sl`` of every per-sample topic (one group)."""
        for name, items in payloads.items():
            self._send_serialised(name, items[sl])

    def status(self) -> dict[str, Any]:
        """The numbers of the status topic (dict)."""
        s, iv = self._stats, self._interval
        now, sim = time.monotonic(), self.stream.time_s
        wall = max(now - iv['wall'], 1e-9)
        out = {'sim_time_s': sim, 'samples': s['samples'], 'ticks': s['ticks'],
               'real_time_factor_set': self.params.real_time_factor,
               'real_time_factor_achieved': (sim - iv['sim']) / wall,
               # over the streaming, without the wait for the final acknowledgements (up to
               # FINAL_ACK_TIMEOUT_S: a reliable reader acks at the writer's next heartbeat,
               # ~2 s here, which read as a mean of 0.87 for a run that kept real time)
               'real_time_factor_mean': sim / max((self._end_wall or now) - self._wall0, 1e-9),
               'overruns': s['overruns'], 'overruns_interval': s['overruns'] - iv['overruns'],
               'publish_errors': s['publish_errors'],
               'publish_errors_interval': s['publish_errors'] - iv['publish_errors'],
               'worst_lateness_s': (self._pacer.stats.worst_lateness_s if self._paced
                                    else s['worst_lateness_s']),
               'longest_tick_s': s['longest_tick_s'],
               'publish_group': self.params.publish_group if self._paced else 0,
               'paced_jobs_failed': self._pacer.stats.failed if self._paced else 0,
               'cpu_fraction': (time.process_time() - iv['cpu']) / wall,
               'samples_unsubscribed': dict(s['unsubscribed']),
               'rpm_setpoint': self.stream.rpm_setpoint,
               'rpm_mean': float(self.stream.drive.mean_speed(sim))}
        if self.live is not None:
            out['live'] = self.live.status()
        return out

    def _report(self):
        if self._wall0 is None:
            return
        out = self.status()
        self._send('status', self._pub['status'].publish, (String(data=json.dumps(out)),))
        if self.live is not None:
            self.live.publish_status(out, self.get_clock().now().nanoseconds)
        if out['overruns_interval']:
            self.get_logger().warning(
                f'{out["overruns_interval"]} tick(s) overran the {self.params.block_period_s:g}'
                f' s period (longest {out["longest_tick_s"]:.3f} s); worst lateness '
                f'{out["worst_lateness_s"]:.3f} s, achieved real-time factor '
                f'{out["real_time_factor_achieved"]:.3f}')
        if out['publish_errors_interval']:
            self.get_logger().warning(f'{out["publish_errors_interval"]} message(s) could not be '
                                      f'published (last: {self._last_publish_error})')
        self._interval = dict(self._stats, wall=time.monotonic(), sim=self.stream.time_s,
                              cpu=time.process_time())

    def _on_scores(self, msg):
        label = msg.layout.dim[0].label if msg.layout.dim else ''
        self.live.publish_scores(score_names(label, len(msg.data)), msg.data,
                                 self.get_clock().now().nanoseconds)

    def destroy_node(self) -> None:
        if getattr(self, '_pacer', None) is not None:
            self._pacer.stop()                  # before the publishers go
        if getattr(self, 'live', None) is not None:
            self.live.stop()
            self.live = None
        if getattr(self, '_wall0', None) is not None:
            s = self._stats
            worst = self.status()['worst_lateness_s']
            line = (f'stopped at sim time {self.stream.time_s:.3f} s: {s["samples"]} samples, '
                    f'{s["overruns"]} overruns, worst lateness {worst:.3f} s')
            if self.context.ok():
                self.get_logger().info(line)
            else:                       # after SIGINT/SIGTERM rosout is gone with the context
                print(f'[INFO] [{self.get_name()}]: {line}', file=sys.stderr)
        return super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Entry point: 0 on SIGINT/SIGTERM or at duration_s, 2 on bad input (see nodes.entry)."""
    # the pacer thread needs the GIL within ~1 ms while the executor thread steps the model
    # (CPython's default switch interval, 5 ms, lets a group slip by 14 samples)
    sys.setswitchinterval(PACER_SWITCH_INTERVAL_S)
    # the imported modules' objects (~80,000) out of the cyclic collector's view: a full
    # collection scanning them held the GIL for 100-200 ms here, far beyond a group's 1.8 ms
    gc.freeze()
    os.environ.update(profile_environment(os.environ))    # before rclpy.init: see dds_profile
    return run_node(SimNode, args)


if __name__ == '__main__':
    sys.exit(main())
