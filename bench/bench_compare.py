"""Benchmark: the comparison's cost - every metric of two long traces, and one revolution in
the compare node. Run as a script (not collected by pytest):

    python bench/bench_compare.py [--quick]

1. `compare_traces` (all metrics, ISO/TS 18571 included) and `iso_rating` alone of two traces
   of n samples (n = 2.5k, 5k, 10k, 20k): best-of-R wall time (time.perf_counter) and peak traced
   memory (tracemalloc), with bytes per sample to show the growth is linear; the issue's budget
   is 100 ms for the ISO rating at 10k samples.
2. One revolution in the engine (steel preset, 2751.2 Hz, 360-point grid, model reference
   cached): cut + running average + scoring the revolution and the running average for both
   links, per revolution; baseline in the same process: the four `compare_traces` calls alone.
3. One revolution of input in the node: 482 sensor_msgs/JointState messages (342 rpm at
   2751.2 Hz) read by the compiled field paths, against the baseline of re-parsing each path
   per message (`message_fields.extract`); and, through a real rclpy loop-back, taking the
   messages by the executor's callback path against the bulk take the node uses.
--quick: fewer sizes and repetitions (what CI runs so the script cannot rot).
"""
import argparse
import pathlib
import sys
import time
import tracemalloc

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from fourbar_rig.comparison.engine import Comparison  # noqa: E402
from fourbar_rig.comparison.input_map import InputMap  # noqa: E402
from fourbar_rig.comparison.measured import MeasuredRecord, feed  # noqa: E402
from fourbar_rig.config import load_config  # noqa: E402
from fourbar_rig.comparison.iso18571 import iso_rating  # noqa: E402
from fourbar_rig.comparison.message_fields import extract  # noqa: E402
from fourbar_rig.comparison.metrics import compare_traces  # noqa: E402
from fourbar_rig.comparison.reference_trace import ModelReference  # noqa: E402


def best(fn, repeat):
    out = float('inf')
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        out = min(out, time.perf_counter() - t)
    return out


def peak_bytes(fn):
    tracemalloc.start()
    tracemalloc.reset_peak()
    fn()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak


def traces(n, seed=0):
    theta = np.arange(n) * (2 * np.pi / n)
    ref = np.sin(theta) + 0.5 * np.sin(3 * theta + 1.0) + 0.2 * np.cos(7 * theta)
    noise = 0.01 * np.random.default_rng(seed).standard_normal(n)
    meas = 1.05 * np.roll(ref, max(1, n // 120)) + noise
    return meas, ref, np.arange(n) * (360.0 / n)


def bench_metrics(sizes, repeat):
    print('1. every metric of two n-sample traces')
    print(f'{"n":>7} {"compare_traces ms":>18} {"iso_rating ms":>14} {"peak MB":>9} '
          f'{"B/sample":>9}')
    for n in sizes:
        m, r, a = traces(n)
        t_all = best(lambda: compare_traces(m, r, a), repeat)
        t_iso = best(lambda: iso_rating(m, r), repeat)
        peak = peak_bytes(lambda: compare_traces(m, r, a))
        print(f'{n:>7} {t_all * 1e3:>18.1f} {t_iso * 1e3:>14.1f} {peak / 1e6:>9.2f} '
              f'{peak / n:>9.0f}')
        if n == 10_000:
            print(f'        ISO rating at 10k: {t_iso * 1e3:.1f} ms = {t_iso / 0.1:.2f} x the '
                  f'100 ms budget')


def bench_engine(revs, repeat):
    cfg = load_config('steel_342rpm')
    ref = ModelReference(cfg)
    trace = ref.at(cfg.rpm).values
    period, fs = 60.0 / cfg.rpm, 2751.2
    t = np.arange(int(revs * period * fs) + 2) / fs
    ang = (t / period * 360.0) % 360.0
    vals = np.column_stack([np.interp(ang, np.arange(360.0), trace[:, i], period=360.0)
                            for i in range(2)])
    vals = vals + np.random.default_rng(1).normal(0, 2e-6, vals.shape)
    trig = np.arange(revs + 1) * period

    def engine():
        c = Comparison(ref, nominal_rpm=cfg.rpm)
        feed(c, MeasuredRecord(t, vals, trig))
        return c
    n = engine().n_revolutions
    t_engine = best(engine, repeat) / n
    grid = np.arange(360.0)
    t_base = best(lambda: [compare_traces(vals[:360, i % 2], trace[:, i % 2], grid)
                           for i in range(4)], repeat * 3)
    print(f'2. one revolution in the engine ({n} revolutions, 360-point grid)')
    print(f'   engine {t_engine * 1e3:.2f} ms/rev; baseline 4 x compare_traces '
          f'{t_base * 1e3:.2f} ms; ratio {t_engine / t_base:.2f}; '
          f'{t_engine / period * 100:.1f} % of a {period * 1e3:.0f} ms revolution')


def jointstates(k):
    from sensor_msgs.msg import JointState
    msgs = []
    for i in range(k):
        m = JointState(name=['coupler_volts', 'rocker_volts', 'coupler_strain',
                             'rocker_strain'], position=[0.1, 0.2, 1e-4 * i, -1e-4 * i])
        m.header.stamp.sec, m.header.stamp.nanosec = 1_700_000_000, i * 363_467
        msgs.append(m)
    return msgs


def bench_inputs(repeat, loopback):
    try:
        msgs = jointstates(482)
    except ImportError:
        print('3. skipped: sensor_msgs is not installed')
        return
    im = InputMap()
    t_fast = best(lambda: [im.sample_lists(m, 0.0) for m in msgs], repeat)
    paths = (im.time_field, im.coupler_field, im.rocker_field)
    t_slow = best(lambda: [[extract(m, p) for p in paths] for m in msgs], repeat)
    print('3. one revolution of input (482 JointState messages)')
    print(f'   compiled field paths {t_fast * 1e3:.2f} ms/rev; baseline re-parsed paths '
          f'{t_slow * 1e3:.2f} ms/rev; ratio {t_slow / t_fast:.1f}')
    if loopback:
        per_cb, per_take = take_costs(len(msgs) * (2 if repeat < 3 else 6))
        print(f'   rclpy loop-back: executor callback {per_cb * 1e6:.0f} us/msg, bulk take '
              f'{per_take * 1e6:.0f} us/msg (ratio {per_cb / per_take:.1f}); a revolution '
              f'costs {482 * per_take * 1e3:.1f} ms of a 175 ms revolution')


def take_costs(n):
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import JointState
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(__import__('os').environ.get('ROS_DOMAIN_ID', 63)))
    costs = []
    try:
        for mode in ('callback', 'take'):
            node = rclpy.create_node(f'bench_{mode}', context=ctx)
            got = []
            sub = node.create_subscription(JointState, f'/bench_{mode}', got.append,
                                           QoSProfile(depth=n))
            pub = node.create_publisher(JointState, f'/bench_{mode}', QoSProfile(depth=n))
            end = time.monotonic() + 5
            while pub.get_subscription_count() == 0 and time.monotonic() < end:
                time.sleep(0.01)
            for m in jointstates(n):
                pub.publish(m)
            time.sleep(0.3)
            ex = SingleThreadedExecutor(context=ctx)
            t0 = time.perf_counter()
            end = time.monotonic() + 20
            if mode == 'callback':
                ex.add_node(node)
                while len(got) < n and time.monotonic() < end:
                    ex.spin_once(timeout_sec=0.05)
            else:
                while len(got) < n and time.monotonic() < end:
                    with sub.handle:
                        r = sub.handle.take_message(sub.msg_type, sub.raw)
                    if r is not None:
                        got.append(r[0])
            costs.append((time.perf_counter() - t0) / max(len(got), 1))
            ex.shutdown()
            node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    return costs


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--quick', action='store_true', help='one short pass (CI)')
    ap.add_argument('--no-loopback', action='store_true', help='skip the rclpy part')
    a = ap.parse_args()
    repeat = 2 if a.quick else 7
    bench_metrics([5_000, 10_000] if a.quick else [2_500, 5_000, 10_000, 20_000], repeat)
    bench_engine(6 if a.quick else 30, 1 if a.quick else 3)
    bench_inputs(repeat, not a.no_loopback)
    return 0


if __name__ == '__main__':
    sys.exit(main())
