"""``compare_node``: score measured gauge traces against the simulated ones, live or replayed.

Subscriptions (names, types and field paths are parameters, defaults in
:data:`fourbar_rig.comparison.parameters.COMPARE_DEFAULTS`): the measured gauge channels
(``gauges_topic:=auto``: ``/fourbar/gauges_measured`` as soon as the graph has a publisher of it,
``/fourbar/gauges`` once that alone has had one for ``CHOOSE_GRACE_S``; logged, in the report), the zero-index trigger (``/fourbar/trigger``), with
``reference:=ideal_topic`` the sim node's ideal channels (``/fourbar/ideal``); and
``~/write_report`` std_msgs/Empty, which writes the report now (std_srvs is not installed in
the Kilted wheels, so no Trigger service).

The input subscriptions (reliable, keep-last ``qos_depth``) sit on a companion node
``<name>_inputs`` that no executor spins: every ``process_period_s`` a timer takes all their
queued messages at once with the call rclpy's executor itself uses (~40 us a message against
~290 us through the executor, measured by bench/bench_compare.py), so one process keeps up with
the rig's 2751 samples a second on two topics.

Publications: ``~/revolution_scores`` std_msgs/String (JSON, every metric, one message a
revolution), ``~/scores`` std_msgs/Float64MultiArray (the plottable fields of
:data:`fourbar_rig.comparison.parameters.SCORE_FIELDS`), ``~/status`` std_msgs/String (JSON, transient
local: state 'waiting for <topic>' (an input has delivered nothing) | 'waiting for a complete
revolution' | 'ok' | 'warning' | 'no data' | 'error', counts, speed, the last warnings). Each callback makes one call into :class:`fourbar_rig.comparison.engine.Comparison`. Missing
triggers, a channel that stops, a speed off the configuration's are logged and put in the
status, never raised; a message the field paths cannot read is logged (once a topic) and
counted. The report (report.json, overlay.png) goes to ``report_dir`` on request and at exit.

An unknown ``-p`` name or a bad value is one error line and exit code 2.
"""
import sys
import time
from typing import Any

import numpy as np
import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Empty, Float64MultiArray, MultiArrayDimension, String

from fourbar_rig.comparison.parameters import (COMPARE_DEFAULTS, SCORE_FIELDS, build_engine, report_dir,
                                        score_payload, score_vector, status_payload,
                                        validate_compare_params)
from fourbar_rig.comparison.plots import overlay_image
from fourbar_rig.comparison.report import build_report, summary_lines, write_report
from fourbar_rig.errors import ConfigError, FourbarError
from fourbar_rig.nodes.entry import node_startup, run_node
from fourbar_rig.nodes.node_parameters import declare_from, refuse_fixed
from fourbar_rig.nodes.recorder_node import message_class

__all__ = ['CompareNode', 'main']

CHOOSE_GRACE_S = 1.0   # [s] a <prefix>/gauges publisher alone this long: no gauges_measured


class CompareNode(Node):
    """Wires rclpy to the comparison engine (see the module docstring)."""

    def __init__(self, node_name: str = 'compare_node', **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        with node_startup(self):
            self.params = p = validate_compare_params(self._read_parameters())
            self.comparison, self.inputs, self.cfg = build_engine(p)
            classes = {k: self._type(getattr(p, k))
                       for k in ('gauges_type', 'trigger_type', 'ideal_type')}
        self.add_on_set_parameters_callback(self._refuse_change)
        self.read_errors, self.reports_written = 0, 0
        self.last_report: str | None = None
        self._bad_topics: set[str] = set()
        self._last_msg: float | None = None
        self._state = 'waiting'
        self._pending: dict[str, tuple[list[float], list[float], list[float]]] = {
            name: ([], [], []) for name in self.comparison.n_samples}
        # measured channels: with gauges_topic 'auto' the topic is chosen from the graph and
        # subscribed then (_choose_gauges); until then nothing listens to either candidate
        self._gauges = self.inputs.gauges_candidates()
        self._seen: set[str] = set()
        self._plain_since: float | None = None
        depth = p.qos_depth
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                         reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        # The inputs live on a companion node that no executor spins: the process timer takes
        # their queued messages in bulk (see _drain), as rclpy's executor would one by one.
        # Its name follows this node's actual one: a `-r __node:=X` (what launch's name= gives)
        # applies to every node of the process, so a local remap, which rcl applies before the
        # global ones, names it X_inputs (else two nodes would be called X).
        inputs_name = f'{self.get_name()}_inputs'
        self._inputs_node = Node(inputs_name, context=self.context,
                                 cli_args=['--ros-args', '-r', f'__node:={inputs_name}'],
                                 start_parameter_services=False)
        self._gauges_class, self._qos = classes['gauges_type'], qos
        inputs = []
        if len(self._gauges) == 1:
            inputs.append(self._gauge_input(self._gauges[0]))
        if p.reference == 'ideal_topic':
            inputs.append((classes['ideal_type'], p.ideal_topic,
                           lambda m: self._on_gauges(m, True)))
        inputs.append((classes['trigger_type'], p.trigger_topic, self._on_trigger))
        self._drainable = [(self._inputs_node.create_subscription(cls, topic, cb, qos), cb)
                           for cls, topic, cb in inputs]
        self.create_subscription(Empty, '~/write_report', self._on_write_report, 10)
        self._pub_json = self.create_publisher(String, '~/revolution_scores', 100)
        self._pub_vec = self.create_publisher(Float64MultiArray, '~/scores', 100)
        self._pub_status = self.create_publisher(String, '~/status', latched)
        self.create_timer(p.process_period_s, self.process)
        self.create_timer(p.status_period_s, self._publish_status)
        self._next_summary = time.monotonic() + p.summary_period_s
        self.get_logger().info(
            f'comparing {" or ".join(self._gauges)} (triggers {p.trigger_topic}) against '
            + (f'the model {self.cfg.name}' if p.reference == 'model' else p.ideal_topic)
            + f', {p.quantity}; report into {report_dir(p)}')
        self._publish_status()

    # -- parameters ------------------------------------------------------------------------
    def _read_parameters(self):
        return declare_from(self, COMPARE_DEFAULTS)

    @staticmethod
    def _type(type_name):
        cls = message_class(type_name)
        if cls is None:
            raise ConfigError(f'message type {type_name!r} is not installed (pkg/msg/Type)')
        return cls

    def _refuse_change(self, params):
        return refuse_fixed(params, COMPARE_DEFAULTS, 'are fixed for a comparison; restart it')

    # -- callbacks -------------------------------------------------------------------------
    def _now_s(self):
        return self.get_clock().now().nanoseconds * 1e-9

    def _read_error(self, topic, exc):
        self.read_errors += 1
        if topic not in self._bad_topics:
            self._bad_topics.add(topic)
            self.get_logger().error(f'cannot read {topic}: {exc} (check the *_field parameters)')

    def _gauge_input(self, topic: str) -> tuple:
        return self._gauges_class, topic, lambda m: self._on_gauges(m, False, topic)

    def _on_gauges(self, msg, ideal, topic=None):
        self._last_msg = time.monotonic()
        try:
            t, c, r = self.inputs.sample_lists(msg, self._now_s(), ideal=ideal)
        except FourbarError as exc:
            self._read_error(self.params.ideal_topic if ideal else topic, exc)
            return
        if not ideal:
            self._seen.add(topic)
        acc = self._pending['reference' if ideal else 'measured']
        acc[0].extend(t)
        acc[1].extend(c)
        acc[2].extend(r)

    def _on_trigger(self, msg):
        self._last_msg = time.monotonic()
        try:
            self.comparison.add_triggers(self.inputs.triggers(msg, self._now_s()))
        except FourbarError as exc:
            self._read_error(self.params.trigger_topic, exc)

    def _choose_gauges(self) -> None:
        """With gauges_topic 'auto': subscribe <prefix>/gauges_measured as soon as the graph
        has a publisher of it, <prefix>/gauges once it has had one for CHOOSE_GRACE_S while
        gauges_measured has none (discovery of a node's publishers is not simultaneous)."""
        if len(self._gauges) == 1:
            return
        measured, plain = self._gauges
        if self.count_publishers(measured):
            chosen = measured
        elif self.count_publishers(plain):
            now = time.monotonic()
            self._plain_since = self._plain_since or now
            if now - self._plain_since < CHOOSE_GRACE_S:
                return
            chosen = plain
        else:
            self._plain_since = None
            return
        self._gauges = (chosen,)
        cls, topic, cb = self._gauge_input(chosen)
        self._drainable.insert(0, (self._inputs_node.create_subscription(cls, topic, cb,
                                                                         self._qos), cb))
        self.get_logger().info(f'measured channels: {chosen}')

    def _waiting_for(self) -> str:
        """The inputs that have delivered nothing yet, as text ('' when all have)."""
        missing = []
        if not self._seen:
            missing.append(' or '.join(self._gauges))
        if self.params.reference == 'ideal_topic' and not self.comparison.n_samples['reference']:
            missing.append(self.params.ideal_topic)
        if not self.comparison.n_triggers:
            missing.append(self.params.trigger_topic)
        return ' and '.join(missing)

    def _flush(self):
        """Hand the samples gathered since the last call to the engine, one batch a stream."""
        for stream, (t, c, r) in self._pending.items():
            if t:
                self.comparison.add_samples(np.asarray(t, dtype=float),
                                            np.column_stack([c, r]), stream=stream)
                t.clear()
                c.clear()
                r.clear()

    def _drain(self, limit=100_000):
        """Take every queued input message (gauges first, triggers last) and handle it.

        rclpy's SingleThreadedExecutor costs ~250 us a message here, more than the rig's 2751
        samples a second allow; ``take_message`` under the handle, which is what the executor
        itself calls (rclpy ``executors.py``, humble to kilted), costs ~50 us. Should that call
        fail on some rclpy, the companion node is handed to this node's executor instead.
        """
        for sub, handle in self._drainable:
            for _ in range(limit):
                try:
                    with sub.handle:
                        got = sub.handle.take_message(sub.msg_type, sub.raw)
                except (AttributeError, TypeError) as exc:
                    self._drainable = []
                    self.get_logger().warning(f'bulk take unavailable ({exc}); using the '
                                              f'executor for the inputs')
                    if self.executor is not None:
                        self.executor.add_node(self._inputs_node)
                    return
                if got is None:
                    break
                handle(got[0])

    def process(self, final: bool = False) -> None:
        """Score what is complete, publish each new score, log new warnings."""
        self._choose_gauges()
        self._drain()
        self._flush()
        seen = sum(self.comparison.warning_counts.values())
        for score in (self.comparison.finish() if final else self.comparison.process()):
            self._publish(self._pub_json, String(data=score_payload(score)))
            vec = Float64MultiArray(data=score_vector(score))
            vec.layout.dim = [MultiArrayDimension(label=','.join(SCORE_FIELDS),
                                                  size=len(SCORE_FIELDS),
                                                  stride=len(SCORE_FIELDS))]
            self._publish(self._pub_vec, vec)
        new = sum(self.comparison.warning_counts.values()) - seen
        for w in list(self.comparison.warnings)[-new:] if new > 0 else []:
            self.get_logger().warning(f'{w.code}: {w.message}')
        if self.params.summary_period_s > 0 and time.monotonic() >= self._next_summary:
            self._next_summary = time.monotonic() + self.params.summary_period_s
            self.log_summary()

    def _status_state(self):
        c = self.comparison
        if self.read_errors:
            return 'error'
        waiting = self._waiting_for()
        if waiting:
            return f'waiting for {waiting}'
        if time.monotonic() - self._last_msg > self.params.no_data_timeout_s:
            return 'no data'
        if not c.n_revolutions:
            return 'waiting for a complete revolution'
        recent = {w.code for w in list(c.warnings)[-5:]} - {'speed_recovered',
                                                            'channel_resumed'}
        return 'warning' if (recent or not c.speed_ok) else 'ok'

    def _publish_status(self, extra=None):
        state = self._status_state()
        if state != self._state and state in ('no data', 'error'):
            self.get_logger().warning(f'status: {state}')
        self._state = state
        self._publish(self._pub_status, String(data=status_payload(
            self.comparison, state, dict({'read_errors': self.read_errors,
                                          'report': self.last_report}, **(extra or {})))))

    def _publish(self, publisher, msg):
        if self.context.ok():          # at exit the context may already be shut down
            publisher.publish(msg)

    # -- report ----------------------------------------------------------------------------
    def report(self) -> dict[str, Any]:
        return build_report(self.comparison, f'live {" or ".join(self._gauges)}',
                            self.cfg.name, {'read_errors': self.read_errors},
                            channels=self._gauges[0] if len(self._gauges) == 1 else '')

    def log_summary(self) -> None:
        for line in summary_lines(self.report()):
            self.get_logger().info(line)

    def write_report(self) -> str | None:
        """Write report.json and overlay.png into report_dir; returns the JSON path or None
        (also when no revolution has been scored: no empty report)."""
        if not self.comparison.n_revolutions:
            waiting = self._waiting_for()
            self.get_logger().warning('no revolution scored yet'
                                      + (f' (waiting for {waiting})' if waiting else '')
                                      + '; no report written')
            return None
        try:
            report = self.report()
            path, _ = write_report(report, report_dir(self.params), overlay_image(report))
        except FourbarError as exc:
            self.get_logger().error(str(exc))
            return None
        self.reports_written += 1
        self.last_report = path
        self.get_logger().info(f'report written: {path}')
        self._publish_status()
        return path

    def close(self) -> None:
        """Decide the remaining revolutions, log the summary and (report_on_exit) write it."""
        self.process(final=True)
        if not self.comparison.n_revolutions:
            waiting = self._waiting_for()
            self.get_logger().info('no revolution scored' + (f': no data on {waiting}'
                                                             if waiting else ''))
            return
        self.log_summary()
        if self.params.report_on_exit:
            self.write_report()

    def _on_write_report(self, _msg: Empty) -> None:
        self.write_report()

    def destroy_node(self) -> None:
        inputs = self.__dict__.pop('_inputs_node', None)    # once, and only if it was made
        if inputs is not None:
            inputs.destroy_node()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Entry point: 0 on SIGINT/SIGTERM, 2 on a bad parameter (see nodes.entry)."""
    return run_node(CompareNode, args)


if __name__ == '__main__':
    sys.exit(main())
