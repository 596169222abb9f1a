"""The installed sim_node's live Foxglove view, read by real WebSocket clients speaking the
Foxglove protocol (test/support/foxglove_ws.py, no ROS on the client side), and its faults.

One sim process serves, over its run: a reading client (channels advertised, subscribe, decode,
rates from the stamps, values against the model: joint angles against closed-form kinematics,
gauges against Simulation's periodic steady state at the decoded crank angles), a client that
subscribes to everything and never reads, 8 more reading at once, and 20 connect / subscribe /
disconnect cycles, and scores published as the compare node does are relayed; the sim still
ends on time at real time, its memory stays bounded and its status counts the clients.  A port in use or not allowed is one error line, exit 2.
"""
import base64
import json
import math
import os
import signal
import socket
import struct
import subprocess
import threading
import time

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

rclpy = pytest.importorskip('rclpy')
from rclpy.node import Node  # noqa: E402
from std_msgs.msg import Float64MultiArray, MultiArrayDimension  # noqa: E402

from fourbar_rig.config import load_config  # noqa: E402
from fourbar_rig.physics.simulation import Simulation  # noqa: E402
from conftest import child_env  # noqa: E402
from nodes.test_sim_node import installed_sim_node, one_error_line  # noqa: E402
from support.foxglove_ws import FoxgloveClient, decode_scene_update  # noqa: E402

RATE = 2751.2
DURATION = 300.0     # s, a bound: the test stops the node by SIGINT once it has what it needs
                     # (with 14 s the node once finished, on CI, before the 28 connections)
MANY = 8


def free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def connect(port, timeout=60.0):
    end = time.monotonic() + timeout
    while True:
        try:
            return FoxgloveClient(f'ws://127.0.0.1:{port}')
        except OSError:
            if time.monotonic() > end:
                raise
            time.sleep(0.2)


def stalled_client(port, channel_ids):
    """A raw WebSocket client with a 4 kB receive buffer: handshake, subscribe to the channels,
    then never read (so the server's socket and the SDK's queue for it fill up)."""
    s = socket.socket()
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    s.settimeout(10)
    s.connect(('127.0.0.1', port))
    key = base64.b64encode(os.urandom(16)).decode()
    s.sendall((f'GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n'
               f'Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13'
               '\r\nSec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n').encode())
    head = b''
    while b'\r\n\r\n' not in head:
        head += s.recv(1)
    assert b' 101 ' in head.split(b'\r\n')[0], head
    body = json.dumps({'op': 'subscribe', 'subscriptions': [
        {'id': i + 1, 'channelId': c} for i, c in enumerate(channel_ids)]}).encode()
    mask = os.urandom(4)
    assert len(body) < 65536
    frame = bytes([0x81, 0x80 | 126]) + struct.pack('>H', len(body)) + mask + bytes(
        b ^ mask[i % 4] for i, b in enumerate(body))
    s.sendall(frame)
    return s


def rss_kb(pid):
    with open(f'/proc/{pid}/status') as fh:
        return next(int(ln.split()[1]) for ln in fh if ln.startswith('VmRSS'))


def test_port_in_use_or_not_allowed_is_one_error_line():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        s.listen()
        cases = [((f'foxglove_port:={s.getsockname()[1]}',), 'in use'),
                 (('foxglove_port:=70000',), 'foxglove_port'),
                 (('foxglove_port:=8765', 'foxglove_host:=192.0.2.1'),
                  'not an address of this machine')]
        procs = [subprocess.Popen(
            [str(installed_sim_node()), '--ros-args'] + [a for q in params + (
                f'topic_prefix:=/t_fx_bad{i}',) for a in ('-p', q)],
            env=child_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for i, (params, _) in enumerate(cases)]              # at once: start-up is slow
        try:
            for proc, (_, word) in zip(procs, cases):
                proc.stdout_text, proc.stderr_text = proc.communicate(timeout=60)
        finally:
            for proc in procs:
                if proc.poll() is None:
                    proc.kill()
    for proc, (_, word) in zip(procs, cases):
        one_error_line(subprocess.CompletedProcess(proc.args, proc.returncode, proc.stdout_text,
                                                   proc.stderr_text), word)


def test_live_view_of_the_installed_node_with_many_and_misbehaving_clients(ros_context):
    scorer = Node('t_fx_scores', context=ros_context)
    pub = scorer.create_publisher(Float64MultiArray, '/compare_node/scores', 10)
    scores = Float64MultiArray(data=[3.0, 0.97])
    scores.layout.dim.append(MultiArrayDimension(label='index,coupler_avg_iso_rating', size=2,
                                                 stride=2))
    port = free_port()
    proc = subprocess.Popen([str(installed_sim_node()), '--ros-args', '-p',
                             f'foxglove_port:={port}', '-p', f'duration_s:={DURATION}', '-p',
                             'topic_prefix:=/fourbar'], env=child_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    clients, stalled = [], None
    try:
        main = connect(port)
        clients.append(main)
        topics = ['/fourbar/gauges', '/fourbar/ideal', '/fourbar/joint_states',
                  '/fourbar/trigger', '/fourbar/scene', '/fourbar/status', '/fourbar/scores']
        assert main.wait_channels(topics, timeout=20), sorted(main.channels)
        main.subscribe(topics)
        got = main.collect(3.0)

        stalled = stalled_client(port, [main.channels[t]['id'] for t in topics])
        time.sleep(2.0)
        rss0 = rss_kb(proc.pid)
        for _ in range(20):                  # connect, subscribe, go
            c = connect(port)
            assert c.wait_channels(['/fourbar/gauges'])
            c.subscribe(['/fourbar/gauges', '/fourbar/scene'])
            c.close()
        many = [connect(port) for _ in range(MANY)]
        clients += many
        counts = [None] * MANY

        def read(i):
            c = many[i]
            c.wait_channels(['/fourbar/scene'])
            c.subscribe(['/fourbar/scene', '/fourbar/status'])
            counts[i] = c.collect(3.0)
        threads = [threading.Thread(target=read, args=(i,)) for i in range(MANY)]
        for th in threads:
            th.start()
        for th in threads:
            th.join(20)
        for _ in range(10):                  # the compare node's scores, relayed
            pub.publish(scores)
            time.sleep(0.05)
        last = main.collect(2.5)
        status = [json.loads(p) for _, p in last['/fourbar/status']]
        rss1 = rss_kb(proc.pid)
        proc.send_signal(signal.SIGINT)          # an orderly stop: exit code 0
        out, _ = proc.communicate(timeout=60)
    finally:
        scorer.destroy_node()
        for c in clients:
            c.close()
        if stalled is not None:
            stalled.close()
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    assert proc.returncode == 0, out

    # rates from the stamps, every sample in order; the scene >= 30 Hz
    g = got['/fourbar/gauges']
    k = np.array([struct.unpack_from('<q', p, 4)[0] for _, p in g])
    t = np.array([ts for ts, _ in g], float) * 1e-9
    assert len(g) > 2000 and np.all(np.diff(k) >= 1)
    assert abs((k[-1] - k[0]) / (t[-1] - t[0]) - RATE) < 1e-6 * RATE
    assert np.mean(np.diff(k) == 1) > 0.95          # a reading client loses (almost) nothing
    sc = got['/fourbar/scene']
    assert (len(sc) - 1) / ((sc[-1][0] - sc[0][0]) * 1e-9) >= 30.0
    frame = decode_scene_update(sc[-1][1])
    assert {'ground', 'crank', 'coupler', 'rocker', 'label'} <= set(frame)
    assert frame['coupler']['metadata']['magnification'] == '20'

    # values: joint angles against closed-form kinematics, gauges against the steady state
    cfg = load_config('steel_342rpm')
    kin = cfg.linkage
    js = np.array([struct.unpack('<4sq8d', p)[1:] for _, p in got['/fourbar/joint_states']])
    assert len(js) > 100 and np.all(np.diff(js[:, 0]) % 28 == 0)
    th2, th3 = js[:, 2], js[:, 3]
    ax, ay = kin.crank * np.cos(th2), kin.crank * np.sin(th2)
    bx, by = ax + kin.coupler * np.cos(th3), ay + kin.coupler * np.sin(th3)
    np.testing.assert_allclose(np.hypot(bx - kin.ground, by), kin.rocker, atol=1e-9)
    np.testing.assert_allclose(js[:, 5], 342 * math.pi / 30, rtol=1e-9)
    ss = Simulation(cfg).steady_state()
    deg = np.degrees(ss.theta2)
    # the crank torque of every joint state (filled a batch at a time, after its block),
    # against the steady state's at the same crank angle
    tq = ss.crank_torque
    spline = CubicSpline(deg, np.r_[tq[:-1], tq[0]], bc_type='periodic')
    np.testing.assert_allclose(js[:, 8], spline(np.degrees(th2) % 360.0), rtol=0,
                               atol=1e-3 * np.abs(tq).max())
    vals = np.array([struct.unpack('<4sq4d', p)[1:] for _, p in g])
    for col, link in ((3, 'coupler'), (4, 'rocker')):
        ref = ss.gauges[link]['strain']
        spline = CubicSpline(deg, np.r_[ref[:-1], ref[0]], bc_type='periodic')
        np.testing.assert_allclose(vals[:, col], spline(vals[:, 2]), rtol=0,
                                   atol=1e-4 * np.abs(ref).max())

    relayed = [json.loads(p) for _, p in last['/fourbar/scores']]
    assert relayed and relayed[0] == {'index': 3.0, 'coupler_avg_iso_rating': 0.97}
    # many clients at once: every one got the scene at >= 30 Hz
    for c in counts:
        frames = c['/fourbar/scene']
        assert len(frames) > 1
        assert (len(frames) - 1) / ((frames[-1][0] - frames[0][0]) * 1e-9) >= 30.0
    # the sim's own status: clients counted, real time kept, memory bounded
    live = status[-1]['live']
    assert live['connects'] >= 2 + 20 + MANY and live['clients'] >= 2
    assert live['slow_client_reports'] >= 1          # the stalled client's queue filled
    assert abs(status[-1]['real_time_factor_mean'] - 1.0) < 0.05
    assert rss1 - rss0 < 50_000, (rss0, rss1)        # kB; the queues are bounded
