"""``recorder_node``: record the rig's topics into a rosbag2 MCAP bag (see fourbar_rig.bag.recording).

Raw subscriptions: the CDR bytes are never deserialised. Three ways to take them (parameter
``executor``):

* ``take`` (default): no executor callback a message; the subscriptions are taken in a loop
  after one wait (:mod:`fourbar_rig.nodes.raw_take`), with rclpy's message info, and each
  take's messages are written as one batch: log time = the middleware's ``received_timestamp``
  made strictly increasing on each topic (it ties within a delivered group, and bag readers
  order ties differently), publish time = the sender's ``source_timestamp``,
  gaps in each publisher's sequence numbers count as loss; timers and parameter services run on a
  SingleThreadedExecutor between takes, every 10 ms.  The executors' per-message Python cost
  (50-140 us) was the limit; this one's is the bag writer's (~20 us);
* ``events``: rclpy's EventsExecutor, driven by timed ``spin_once`` (its ``spin()`` runs
  no callbacks in the rclpy 9.1.2 wheel). Measured on the 2-core test machine: no loss over
  60 s at 8,400 msg/s (bench/bench_recorder.py). It calls callbacks with the message only (a
  callback taking message info fails with "SystemError: null argument to internal routine"),
  so log time = the callback's wall-clock time and publish time = log time, as rosbag2 on
  Humble records them;
* ``single_threaded``: the SingleThreadedExecutor with rclpy's message info: log time = the
  middleware's ``received_timestamp``, publish time = the sender's ``source_timestamp``, and
  gaps in each publisher's sequence numbers count as loss. Measured there: a bare raw counter
  on it already lost 6 % at 3,000 msg/s (two topics), against none over 60 s at 11,200
  msg/s on ``events``.

A timer polls the graph so topics that appear later are recorded too. The rig's
latched ``<prefix>/rig_config`` (std_msgs/String, YAML) is recorded and also copied into the
bag's ``fourbar_rig`` metadata record. SIGINT/SIGTERM (rclpy's handlers), ``duration_s`` or a
failed write end the recording; the bag is always finished (summary, indexes, metadata.yaml).

Parameters: :class:`fourbar_rig.bag.recording.RecorderParameters`. An unknown ``-p`` name, a bad value
or an unwritable ``output_dir`` is one error line and exit code 2; a full disk stops the
recording keeping what was written, exit code 1.
"""
import gc
import importlib
import sys
import threading
import time
from collections.abc import Mapping
from typing import Any

import rclpy
import rclpy.logging
from rclpy.executors import SingleThreadedExecutor
try:                                         # Jazzy and later; Humble has none
    from rclpy.experimental import EventsExecutor
except ImportError:                          # pragma: no cover - Humble
    EventsExecutor = None  # type: ignore[assignment]
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy)
from rclpy.task import Future

from fourbar_rig.errors import FourbarError
from fourbar_rig.nodes.entry import node_startup, run_node
from fourbar_rig.nodes.node_parameters import declare_from, refuse_fixed
from fourbar_rig.nodes.raw_take import RawSubscriptions, TakeExecutor
from fourbar_rig.bag.recording import RECORDER_DEFAULTS, Recording, adapt_qos_request

__all__ = ['RecorderNode', 'main', 'message_class', 'offered_qos']

DRAIN_ROUNDS = 64    # takes at close (each up to raw_take.MAX_TAKE messages a topic)


def message_class(type_name: str) -> type | None:
    """The Python class of ``pkg/msg/Type`` (None if its package is not installed)."""
    try:
        pkg, ns, name = type_name.split('/')
        return getattr(importlib.import_module(f'{pkg}.{ns}'), name)
    except (ValueError, ImportError, AttributeError):
        return None


def offered_qos(endpoint: Any) -> dict:
    """A publisher's QoS as the core's dict (integer rmw enums, durations in ns)."""
    q = endpoint.qos_profile
    return {'history': int(q.history), 'depth': int(q.depth),
            'reliability': int(q.reliability), 'durability': int(q.durability),
            'deadline_ns': q.deadline.nanoseconds, 'lifespan_ns': q.lifespan.nanoseconds,
            'liveliness': int(q.liveliness),
            'liveliness_lease_duration_ns': q.liveliness_lease_duration.nanoseconds,
            'avoid_ros_namespace_conventions': bool(q.avoid_ros_namespace_conventions)}


class RecorderNode(Node):
    """Wires rclpy to :class:`fourbar_rig.bag.recording.Recording`; ``done`` completes at the end."""

    def __init__(self, node_name: str = 'recorder_node',
                 run_metadata: Mapping[str, Any] | None = None, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.done: Future = Future()
        self.failure: FourbarError | None = None
        self.recording: Recording | None = None
        with node_startup(self):
            self.recording = Recording(self._read_parameters(), run_metadata)
        self.params = p = self.recording.params
        self.add_on_set_parameters_callback(self._refuse_change)
        self._subs: dict[str, Any] = {}
        self._raw = RawSubscriptions(self)
        self._skipped: set[str] = set()
        self.create_timer(p.discovery_period_s, self._discover)
        if p.chunk_interval_s > 0:
            self.create_timer(p.chunk_interval_s, self._flush)
        if p.report_period_s > 0:
            self.create_timer(p.report_period_s, self._log_report)
        if p.duration_s > 0:
            self._deadline = time.monotonic() + p.duration_s
            self.create_timer(min(0.1, p.duration_s), self._check_duration)
        self.get_logger().info(f'recording into {self.recording.writer.bag_dir} '
                               f'({p.compression}, chunks of {p.chunk_size} B)')
        self._discover()

    def _read_parameters(self):
        return declare_from(self, RECORDER_DEFAULTS)

    def _refuse_change(self, params):
        return refuse_fixed(params, RECORDER_DEFAULTS, 'are fixed for a recording; restart it')

    # -- discovery ------------------------------------------------------------------------
    def _discover(self):
        if self.done.done():
            return
        for name, types in self.get_topic_names_and_types():
            if name in self._subs or name in self._raw or name in self._skipped \
                    or not self.recording.selector(name):
                continue
            if len(types) != 1:
                self._skip(name, f'it has several types {types}')
                continue
            cls = message_class(types[0])
            if cls is None:
                self._skip(name, f'its type {types[0]} is not installed')
                continue
            self._subscribe(name, types[0], cls)

    def _skip(self, name, why):
        self._skipped.add(name)
        self.get_logger().warning(f'not recording {name}: {why}')

    def _subscribe(self, name, type_name, cls):
        pubs = self.get_publishers_info_by_topic(name)
        if not pubs:         # only subscribers so far: wait for a publisher to match its QoS
            return
        offers = [offered_qos(e) for e in pubs]
        hashes = {str(e.topic_type_hash) for e in pubs} - {'INVALID'}
        type_hash = hashes.pop() if len(hashes) == 1 else None
        p = self.params
        q = adapt_qos_request(offers, p.qos_reliability, p.qos_durability, p.qos_depth)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=q['depth'],
                         reliability=ReliabilityPolicy(q['reliability']),
                         durability=DurabilityPolicy(q['durability']))
        self.recording.add_topic(name, type_name, offers, type_hash)
        on_message = self.recording.on_message
        if self.params.executor == 'take':
            on_batch = self.recording.on_batch

            def on_raw(topic, datas, infos, now=time.time_ns):
                # log time = the middleware's receive stamp (the take's clock if it gives none),
                # made strictly increasing on the topic by Recording.on_batch; so the topics
                # interleave in a bag as they arrived, not as the take loop visited them
                end = now()
                try:
                    on_batch(topic, datas, [i['received_timestamp'] or end for i in infos],
                             [i['source_timestamp'] for i in infos],
                             [i.get('publication_sequence_number') or 0 for i in infos],
                             [(i.get('publisher_gid') or {}).get('data') for i in infos])
                except FourbarError as exc:
                    self._stop(exc)
            self._raw.add(name, cls, qos, on_raw)
        elif self.params.executor == 'events':
            def callback(data, name=name, now=time.time_ns):
                try:
                    on_message(name, data, now())
                except FourbarError as exc:
                    self._stop(exc)
        else:
            def callback(data, info, name=name):  # type: ignore[misc]
                try:
                    on_message(name, data, info['received_timestamp'] or time.time_ns(),
                               info['source_timestamp'] or None,
                               info.get('publication_sequence_number'),
                               (info.get('publisher_gid') or {}).get('data'))
                except FourbarError as exc:
                    self._stop(exc)

        if self.params.executor != 'take':
            self._subs[name] = self.create_subscription(cls, name, callback, qos, raw=True)
        self.get_logger().info(f'recording {name} [{type_name}] '
                               f'{"reliable" if q["reliability"] == 1 else "best effort"}, '
                               f'{"transient local" if q["durability"] == 1 else "volatile"}')

    # -- timers ---------------------------------------------------------------------------
    def _flush(self):
        if not self.done.done():
            try:
                self.recording.flush()
            except FourbarError as exc:
                self._stop(exc)

    def _check_duration(self):
        if not self.done.done() and time.monotonic() >= self._deadline:
            self.get_logger().info(f'duration_s = {self.params.duration_s} s reached')
            self.done.set_result('duration')

    def _stop(self, exc):
        if not self.done.done():
            self.failure = exc
            self.get_logger().error(str(exc))
            self._drop_subscriptions()
            self.done.set_result('failed')

    def _drop_subscriptions(self):
        for sub in list(self._subs.values()):
            self.destroy_subscription(sub)
        self._subs.clear()
        self._raw.destroy()

    def report(self) -> dict[str, dict[str, Any]]:
        return self.recording.report() if self.recording else {}

    def exit_code(self) -> int:
        """1 after a failed write (the bag keeps what was written), else 0."""
        return 0 if self.failure is None else 1

    def make_executor(self) -> Any:
        """A new executor of the kind the ``executor`` parameter names, with this node added
        (``take``: a TakeExecutor over the node's raw subscriptions)."""
        if self.params.executor == 'take':
            return TakeExecutor(self, self._raw)
        cls = (EventsExecutor if self.params.executor == 'events' and EventsExecutor is not None
               else SingleThreadedExecutor)
        executor = cls(context=self.context)
        executor.add_node(self)
        return executor

    def spin_until_done(self, executor: Any, timeout_s: float | None = None, step_s: float = 0.1,
                        stop: threading.Event | None = None) -> bool:
        """Timed ``spin_once`` until ``done``, the context shuts down, ``stop`` (an Event) is
        set or ``timeout_s`` [s] passes."""
        end = None if timeout_s is None else time.monotonic() + timeout_s
        while not self.done.done() and self.context.ok() and not (stop and stop.is_set()):
            if end is not None and time.monotonic() >= end:
                return False
            executor.spin_once(timeout_sec=step_s)
        return self.done.done()

    def _log(self):
        """The node's logger, or after shutdown one without /rosout (whose publisher is gone)."""
        return self.get_logger() if self.context.ok() else rclpy.logging.get_logger(
            'fourbar_rig.recorder')

    def _log_report(self):
        for topic, r in self.report().items():
            lost = r.get('missing_by_stamps', '-')
            self._log().info(f'{topic}: received {r["received"]}, written {r["written"]}, '
                                   f'missing by stamps {lost}, by sequence '
                                   f'{r["missing_by_sequence"]}')

    def close(self) -> None:
        """Finish the bag (summary, indexes, metadata.yaml) and log the final report."""
        if self.recording is None or self.recording.writer.closed:
            return
        if self.failure is None and self.context.ok():
            # what reached the subscriptions before the stop is written, not dropped with them
            # (a SIGINT right after the rig's last, acknowledged message lost up to a take
            # period of it); bounded: a publisher still sending cannot hold the stop off
            for _ in range(DRAIN_ROUNDS):
                if not self._raw.take_ready(0.0, self.context):
                    break
        self._drop_subscriptions()
        try:
            self.recording.close()
        except FourbarError as exc:
            self.failure = self.failure or exc
            self._log().error(str(exc))
        self._log_report()
        w = self.recording.writer
        self._log().info(f'bag {w.bag_dir}: {w.message_count} messages, '
                               f'{w.bytes_written} bytes in {len(w.files)} file(s)')

    def destroy_node(self) -> None:
        self.close()
        return super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Entry point: 0 on SIGINT/SIGTERM or at duration_s, 1 after a failed write, 2 on bad
    input. SIGINT and SIGTERM only set a flag that the spin loop reads within 0.1 s (see
    nodes.entry): rclpy's own handlers would raise KeyboardInterrupt wherever the interpreter
    is -- in the middle of a write or of opening the next split file -- and leave the bag
    half-finished."""
    gc.freeze()     # the imported modules' objects out of the cyclic collector's scans
    return run_node(RecorderNode, args)


if __name__ == '__main__':
    sys.exit(main())
