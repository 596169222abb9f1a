"""Paced publishing: a subscriber with the sensor-data QoS (best effort, keep last 5) in
another process gets (nearly) every gauge sample at the default 2751.2 Hz, where the same node
publishing each 50 ms block at once (``publish_group:=0``) lets it keep only a part of a burst.

Counts, not timings: the subscriber reports the distinct sample stamps it received; the node
publishes exactly floor(duration x rate) + 1.  What a burst leaves a depth-5 subscriber depends on
how fast the two processes run against each other (5 of every 137 if the burst is instantaneous;
11 % measured on a quiet machine here, 23 % on a CI machine whose publisher was slower), and paced,
what is lost is lost while one of the two processes was descheduled (measured here: 93.5 % quiet,
80-92 % under a load of 8 on 2 cores, 54 % under 14; bench/bench_sim_node.py gives the figure).
So the test asks only what holds on any machine: nothing twice or extra, paced keeps a third
of the samples and at least twice what bursts leave (an unpaced node kept 7-23 % wherever it
was measured).
"""
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip('rclpy')
from conftest import child_env, installed_prefix  # noqa: E402

from fourbar_rig.realtime.sim_parameters import SimParameters  # noqa: E402

SUBSCRIBER = Path(__file__).resolve().parent.parent / 'support' / 'shallow_subscriber.py'
RATE, DURATION = 2751.2, 3.0
GROUP = SimParameters.publish_group          # the default


def shallow_run(prefix, group):
    """What a best-effort depth-5 subscriber process got from one run of the sim node."""
    env = child_env()
    sub = subprocess.Popen([sys.executable, str(SUBSCRIBER), f'{prefix}/gauges',
                            str(DURATION + 25.0), '5', '--executor', 'events'],
                           env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert sub.stdout.readline().strip() == 'READY', sub.stderr.read()
        sim = subprocess.run([str(installed_prefix() / 'lib' / 'fourbar_rig' / 'sim_node'),
                              '--ros-args', '-p', f'topic_prefix:={prefix}',
                              '-p', f'duration_s:={DURATION}', '-p', 'wait_for_subscribers:=1',
                              '-p', 'publish_ideal:=false', '-p', f'publish_group:={group}'],
                             env=env, capture_output=True, text=True, timeout=DURATION + 60)
        assert sim.returncode == 0, sim.stderr
        sub.send_signal(2)                      # SIGINT: print the counts and exit
        out, err = sub.communicate(timeout=20)
    finally:
        if sub.poll() is None:
            sub.kill()
            sub.communicate(timeout=10)
    lines = [ln for ln in out.splitlines() if ln.startswith('{')]
    assert lines, err
    return json.loads(lines[-1])


def test_a_depth_5_best_effort_subscriber_gets_every_paced_sample():
    expected = math.floor(DURATION * RATE) + 1
    paced = shallow_run(f'/t_pace_{os.getpid()}', GROUP)
    burst = shallow_run(f'/t_burst_{os.getpid()}', 0)
    assert paced['unique'] == paced['count'] <= expected      # nothing twice, nothing extra
    summary = json.dumps({k: v for k, v in paced.items() if k != 'stamps_ns'})
    assert burst['unique'] == burst['count'] <= expected
    assert paced['unique'] >= max(expected / 3, 2 * burst['unique']), (summary, burst['unique'])
