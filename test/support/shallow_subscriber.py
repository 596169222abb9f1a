"""A subscriber with the sensor-data QoS (best effort, keep last 5), as ``ros2 topic hz`` and
shallow bridges subscribe, run as its own process: counts what it gets of one topic.

    python shallow_subscriber.py TOPIC SECONDS [DEPTH] [--executor single_threaded|events]

It prints READY once subscribed and stops after SECONDS or at SIGINT.
Raw (CDR) subscription on the SingleThreadedExecutor (what ``ros2 topic hz`` spins) or rclpy's
EventsExecutor (about 3x faster a message), one Python callback a message.  Prints one JSON line: ``count``, ``unique`` (distinct header stamps),
``first_stamp_ns``, ``last_stamp_ns`` and ``rate_hz`` = (count - 1) / (last - first arrival)
as ``ros2 topic hz`` estimates it (mean of the inter-arrival intervals), ``missing_runs``
{run length: how many} of the gaps in the stamps, ``lateness_p50_s`` / ``_p99_s`` / ``_max_s``
(wall-clock arrival minus header stamp [s] of what it got: the sim node's stamps are wall-clock
anchored at real time), and with ``--stamps`` the sorted stamps.
"""
import argparse
import json
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from fourbar_rig.bag.cdr_peek import header_stamp_ns


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument('topic')
    ap.add_argument('seconds', type=float)
    ap.add_argument('depth', type=int, nargs='?', default=5)
    ap.add_argument('--stamps', action='store_true', help='also print every stamp [ns]')
    ap.add_argument('--executor', choices=('single_threaded', 'events'),
                    default='single_threaded')
    a = ap.parse_args(argv)
    rclpy.init()
    node = rclpy.create_node('shallow_subscriber')
    stamps, arrivals, walls = [], [], []

    def on_message(data):
        arrivals.append(time.monotonic())
        walls.append(time.time_ns())
        stamps.append(header_stamp_ns(data))

    node.create_subscription(JointState, a.topic, on_message,
                             QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=a.depth,
                                        reliability=ReliabilityPolicy.BEST_EFFORT), raw=True)
    ex = SingleThreadedExecutor()
    if a.executor == 'events':        # only its timed spin_once runs callbacks in rclpy 9.1.2
        from rclpy.experimental.events_executor import EventsExecutor
        ex = EventsExecutor()
    ex.add_node(node)
    print('READY', flush=True)
    end = time.monotonic() + a.seconds
    try:
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):    # SIGINT: stop early, report
        pass
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    n = len(stamps)
    runs = {}                             # lengths of the runs of missing samples: how many
    if n > 2:
        st = sorted(set(stamps))
        period = sorted(y - x for x, y in zip(st, st[1:]))[len(st) // 2]
        for x, y in zip(st, st[1:]):
            miss = round((y - x) / period) - 1
            if miss > 0:
                runs[miss] = runs.get(miss, 0) + 1
    span = arrivals[-1] - arrivals[0] if n > 1 else 0.0
    late = sorted((w - s) * 1e-9 for w, s in zip(walls, stamps))
    pct = (lambda f: late[min(n - 1, int(f * n))] if n else None)
    print(json.dumps({'count': n, 'unique': len(set(stamps)),
                      'first_stamp_ns': min(stamps) if n else None,
                      'last_stamp_ns': max(stamps) if n else None,
                      'rate_hz': (n - 1) / span if span > 0 else 0.0,
                      'missing_runs': dict(sorted(runs.items())),
                      'lateness_p50_s': pct(0.5), 'lateness_p99_s': pct(0.99),
                      'lateness_max_s': late[-1] if n else None,
                      'stamps_ns': sorted(set(stamps)) if a.stamps else None}), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
