"""The live view: a Foxglove WebSocket server (the official ``foxglove-sdk``) fed by the rig.

:class:`LiveView` starts the SDK's server on (host, port) and logs, for every block of
``realtime.stream.RigStream``: the per-sample JSON channels of ``live.channels`` (gauges, ideal,
gauges_measured, CDR), joint states every D-th sample, trigger pulses, and scene frames
(``foxglove.SceneUpdate``, protobuf) of the linkage drawn by ``live.scene`` from the block's
local element DOFs every ``round(sample_rate / scene_rate)``-th sample; plus the sim's status and
the comparison's scores when handed them.  Every message's log time is its sample's stamp [ns].

The server runs in the SDK's own (Rust) threads; :meth:`LiveView.publish_block` only encodes
and hands bytes over, and skips a channel no client subscribes to.  Each client has a queue of
``backlog`` messages: when a client reads too slowly the SDK drops that client's oldest
message (its ``send_lossy``), so memory stays bounded and the sim never waits.  The SDK does
not report how many it dropped; it logs "outbox for client ... full" (at most once in 30 s),
counted here as ``slow_client_reports``, with connects and disconnects from its log records.
The magnification of the scene is a Foxglove parameter (``magnification``), settable from the
app's Parameters panel.
"""

__all__ = ['LiveView']

import logging
import math
import threading
from collections.abc import Sequence
from dataclasses import fields
from typing import Any

import foxglove
import numpy as np
from foxglove.channels import SceneUpdateChannel
from foxglove.messages import (Color, KeyValuePair, LinePrimitive, Point3, Pose, SceneEntity,
                               SceneUpdate, SpherePrimitive, TextPrimitive, Timestamp, Vector3)
from foxglove.websocket import Capability

from fourbar_rig.errors import LiveViewError
from fourbar_rig.live.channels import CHANNELS, encode_object, encode_rows, ros2msg_schema
from fourbar_rig.live.scene import LinkageFrames, LinkageGeometry
from fourbar_rig.live.settings import LiveSettings, check_port
from fourbar_rig.physics.kinematics import LinkageState
from fourbar_rig.physics.linkage_fe import FlexibleFourBar
from fourbar_rig.realtime.stream import Block

_NS = 1_000_000_000
_COLORS = {'ground': (0.55, 0.55, 0.55), 'crank': (0.2, 0.4, 0.9), 'coupler': (0.9, 0.35, 0.1),
           'rocker': (0.1, 0.65, 0.3)}
_THICK = 0.008          # [m] drawn link width
_FRAME = 'ground'       # the scene's frame: O2 at the origin, x towards O4, z out of the plane


class _Counts(logging.Handler):
    """Counts the SDK's own log records about clients (its only report of them)."""

    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self.connects = self.disconnects = self.slow_reports = 0

    def emit(self, record: logging.LogRecord) -> None:
        msg = record.getMessage()
        if msg.startswith('Registered client'):
            self.connects += 1
        elif msg.startswith('Unregistered client'):
            self.disconnects += 1
        elif 'outbox for client' in msg:
            self.slow_reports += 1


class _Listener(foxglove.websocket.ServerListener):
    def __init__(self, view: 'LiveView') -> None:
        self.view = view

    def on_subscribe(self, client, channel) -> None:
        with self.view._lock:
            self.view._subscriptions += 1

    def on_unsubscribe(self, client, channel) -> None:
        with self.view._lock:
            self.view._subscriptions -= 1

    def on_get_parameters(self, client, param_names, request_id=None):
        return [foxglove.Parameter('magnification', value=float(self.view.magnification))]

    def on_set_parameters(self, client, parameters, request_id=None):
        for p in parameters:
            v = p.get_value()
            if p.name == 'magnification' and isinstance(v, (int, float)) and \
                    not isinstance(v, bool) and math.isfinite(v) and v >= 0:
                self.view.magnification = float(v)
        return self.on_get_parameters(client, [], request_id)


_HANDLER = _Counts()


def _install_log_counter() -> _Counts:
    log = logging.getLogger('foxglove')
    if _HANDLER not in log.handlers:
        log.addHandler(_HANDLER)
        log.setLevel(logging.INFO)
        log.propagate = False          # counted, not printed on the node's stderr
        foxglove.set_log_level('INFO')
    return _HANDLER


class LiveView:
    """Foxglove server of one rig (see the module docstring).

    settings: LiveSettings; model: FlexibleFourBar (the stream's); sample_rate_hz [Hz];
    joint_decimation: joint states every D-th sample (as the ROS topic); prefix: topic prefix;
    measured: the config has instrumentation (a gauges_measured channel).
    """

    def __init__(self, settings: LiveSettings, model: FlexibleFourBar, sample_rate_hz: float,
                 joint_decimation: int = 28, prefix: str = '/fourbar', measured: bool = False,
                 name: str = 'fourbar_rig') -> None:
        self.settings, self.magnification = settings, settings.magnification
        self.scene_every = max(1, int(round(sample_rate_hz / settings.scene_rate_hz)))
        self.scene_rate_hz = sample_rate_hz / self.scene_every
        self.joint_decimation = int(joint_decimation)
        self.geometry = LinkageGeometry(model)
        self._lock = threading.Lock()
        self._subscriptions = 0
        self.messages = self.frames = self.encode_errors = 0
        base = prefix.rstrip('/')
        keys = ['gauges', 'ideal', 'joint_states', 'trigger'] + (['gauges_measured'] if measured
                                                                   else [])
        self.topics = {k: f'{base}/{CHANNELS[k].suffix}' for k in keys}
        self.topics.update(scene=f'{base}/scene', status=f'{base}/status',
                           scores=f'{base}/scores')
        self._counts = _install_log_counter()
        self._connects0, self._disconnects0 = self._counts.connects, self._counts.disconnects
        self._slow0 = self._counts.slow_reports
        check_port(settings.host, settings.port)
        try:
            self.server = foxglove.start_server(
                name=name, host=settings.host, port=settings.port,
                capabilities=[Capability.Parameters], server_listener=_Listener(self),
                message_backlog_size=settings.backlog)
        except (RuntimeError, OverflowError) as exc:
            raise LiveViewError(f'Foxglove server {settings.host}:{settings.port}: {exc}') from None
        self._ch: dict[str, Any] = {k: foxglove.Channel(
            self.topics[k], message_encoding='cdr', schema=foxglove.Schema(
                name=CHANNELS[k].schema_name, encoding='ros2msg',
                data=ros2msg_schema(CHANNELS[k]))) for k in keys}
        for k in ('status', 'scores'):
            self._ch[k] = foxglove.Channel(self.topics[k], message_encoding='json',
                                           schema={'type': 'object'})
        self._ch['scene'] = SceneUpdateChannel(self.topics['scene'])

    @property
    def port(self) -> int:
        return int(self.server.port)

    # ------------------------------------------------------------------ logging
    def _log(self, key: str, payloads, stamps) -> None:
        ch = self._ch[key]
        for data, ns in zip(payloads, stamps):
            ch.log(data, log_time=int(ns))
        self.messages += len(payloads)

    def publish_joint_states(self, block: Block) -> None:
        """Log a block's joint states (every joint_decimation-th sample), its crank torque
        filled (``RigStream.fill_torque``)."""
        if len(block) and self._ch['joint_states'].base.has_sinks():
            sel = np.flatnonzero(block.k % self.joint_decimation == 0)
            cols = [block.t, block.crank_angle, block.coupler_angle, block.rocker_angle,
                    block.crank_speed, block.coupler_speed, block.rocker_speed,
                    block.crank_torque]
            self._log('joint_states', encode_rows(block.k[sel], [c[sel] for c in cols]),
                      block.stamp_ns[sel])

    def publish_block(self, block: Block, joint_states: bool = True) -> None:
        """Log one stream block (``realtime.stream.Block`` with ``element_q``); its joint
        states too unless ``joint_states`` is False (a caller that fills the torque later
        logs them then, with `publish_joint_states`)."""
        n = len(block)
        if n:
            deg = np.degrees(block.crank_angle)
            g = block.gauges
            rows = {'gauges': [g['coupler']['strain'], g['rocker']['strain']],
                    'ideal': [g[link][q] for q in ('strain', 'w', 'w_rel')
                              for link in ('coupler', 'rocker')]}
            if 'gauges_measured' in self._ch and block.measured_volts is not None:
                rows['gauges_measured'] = list(np.hstack([block.measured_volts,
                                                          block.measured_strain]).T)
            for key, cols in rows.items():
                if self._ch[key].base.has_sinks():
                    self._log(key, encode_rows(block.k, [block.t, deg] + cols),
                              block.stamp_ns)
            if joint_states:
                self.publish_joint_states(block)
            self._publish_scene(block)
        if block.trigger_t.size and self._ch['trigger'].base.has_sinks():
            err = block.trigger_t - block.trigger_ideal_t
            self._log('trigger', encode_rows(block.trigger_revolution,
                                             [block.trigger_t, block.trigger_ideal_t, err]),
                      block.trigger_stamp_ns)

    def _publish_scene(self, block) -> None:
        sel = np.flatnonzero(block.k % self.scene_every == 0)
        if not sel.size or block.element_q is None or not self._ch['scene'].has_sinks():
            return
        st = LinkageState(*(np.asarray(getattr(block.rigid, f.name))[sel]
                            for f in fields(LinkageState)))
        m = float(self.magnification)
        fr = self.geometry.frames(st, block.element_q[sel], m)
        for i, j in enumerate(sel.tolist()):
            ns = int(block.stamp_ns[j])
            msg = scene_update(fr, i, ns, m, float(np.degrees(block.crank_angle[j])))
            self._ch['scene'].log(msg, log_time=ns)
            self.frames += 1

    def publish_status(self, status: dict, stamp_ns: int) -> None:
        """The sim's status dict, with :meth:`status` under ``live``."""
        if self._ch['status'].base.has_sinks():
            self._ch['status'].log(encode_object(dict(status, live=self.status())),
                                   log_time=int(stamp_ns))

    def publish_scores(self, names: Sequence[str], values: Sequence[float], stamp_ns: int) -> None:
        """One revolution's scores (names, floats) as a flat JSON object."""
        self._ch['scores'].log(encode_object(dict(zip(names, (float(v) for v in values)))),
                               log_time=int(stamp_ns))

    def status(self) -> dict:
        """Counters for the status topic: clients now and in all, subscriptions, messages and
        scene frames logged, the SDK's slow-client reports, the per-client backlog bound."""
        c = self._counts
        connects, disconnects = c.connects - self._connects0, c.disconnects - self._disconnects0
        return {'port': self.port, 'clients': connects - disconnects, 'connects': connects,
                'subscriptions': self._subscriptions, 'messages': self.messages,
                'scene_frames': self.frames, 'scene_rate_hz': self.scene_rate_hz,
                'magnification': self.magnification, 'backlog_per_client': self.settings.backlog,
                'slow_client_reports': c.slow_reports - self._slow0}

    def stop(self, timeout_s: float = 2.0) -> bool:
        """Stop serving; False if the SDK's graceful stop did not finish within ``timeout_s``
        [s]: foxglove-sdk 0.30.3 waits without limit for a client that stopped reading to take
        its close frame, so the stop runs in a daemon thread (the SDK releases the GIL) and the
        process exits anyway (the SDK's atexit handler drops its runtime)."""
        for ch in self._ch.values():
            ch.close()
        th = threading.Thread(target=self.server.stop, name='foxglove-stop', daemon=True)
        th.start()
        th.join(timeout_s)
        return not th.is_alive()


def _pt(xy) -> Point3:
    return Point3(x=float(xy[0]), y=float(xy[1]), z=0.0)


def _line(points, rgb, thickness=_THICK) -> LinePrimitive:
    return LinePrimitive(thickness=thickness, points=[_pt(p) for p in points],
                         color=Color(r=rgb[0], g=rgb[1], b=rgb[2], a=1.0))


def scene_update(fr: LinkageFrames, i: int, stamp_ns: int, magnification: float,
                 crank_deg: float) -> SceneUpdate:
    """Frame ``i`` of LinkageFrames ``fr`` as a foxglove SceneUpdate (frame 'ground', z = 0)."""
    ts = Timestamp(*divmod(int(stamp_ns), _NS))
    note = [KeyValuePair(key='magnification', value=f'{magnification:g}'),
            KeyValuePair(key='crank_angle_deg', value=f'{crank_deg:.3f}')]
    ent = []
    for name in ('ground', 'crank', 'coupler', 'rocker'):
        pts = getattr(fr, name)[i]
        ent.append(SceneEntity(timestamp=ts, frame_id=_FRAME, id=name, metadata=note,
                               lines=[_line(pts, _COLORS[name])]))
    pins = [fr.ground[i][0], fr.crank[i][1], fr.pin_b[i], fr.ground[i][1]]
    size = Vector3(x=2 * _THICK, y=2 * _THICK, z=2 * _THICK)
    ent.append(SceneEntity(timestamp=ts, frame_id=_FRAME, id='pins', spheres=[
        SpherePrimitive(pose=Pose(position=Vector3(x=float(p[0]), y=float(p[1]), z=0.0)),
                        size=size, color=Color(r=0.1, g=0.1, b=0.1, a=1.0)) for p in pins]))
    ent.append(SceneEntity(timestamp=ts, frame_id=_FRAME, id='label', texts=[TextPrimitive(
        pose=Pose(position=Vector3(x=0.0, y=-0.12, z=0.0)), billboard=True, font_size=14.0,
        scale_invariant=True, color=Color(r=0.0, g=0.0, b=0.0, a=1.0),
        text=f'elastic displacement x{magnification:g} (true scale: x1); crank '
             f'{crank_deg:.1f} deg')]))
    return SceneUpdate(entities=ent)
