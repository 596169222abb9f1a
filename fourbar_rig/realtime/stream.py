"""The rig as a stream: advance the model block by block and sample it like the rig's acquisition.

:class:`RigStream` integrates the flexible four-bar on a grid of crank angles (the
configuration's step, 1 deg by default: grid point j sits at mean crank angle psi_j = j 2 pi / N)
and samples it at the acquisition rate: sample k is the instant t_k = k / sample_rate after the
start (integer k, so stamps never drift; ``stamp_ns`` is start + k / rate to the nanosecond).

* Stepping with ``model.kinematics: nonlinear``: :class:`fourbar_rig.realtime.corotational_grid.
  CorotationalGridIntegrator` (Newton steps of the co-rotational links on the same grid, any
  crank motion; the gauge strain's axial part is the element's N / EA).
* Stepping (:class:`fourbar_rig.realtime.crank_angle_integrator.CrankAngleIntegrator`): at a constant speed the
  one-revolution step maps are reused, x[j+1] = A[j mod N] x[j] + b[j mod N] (at the start speed
  those of ``Simulation.revolution_maps``); anything else (a set-point ramp after
  :meth:`RigStream.set_rpm`, the drive's drift) follows the crank motion of
  :class:`fourbar_rig.realtime.crank_drive.CrankDrive` with its acceleration through
  ``grid_model.grid_steps`` (the Newmark algebra of ``newmark.step_maps`` on matrices that are
  exact polynomials in crank speed and acceleration at the N grid angles; tested against
  ``step_maps``).
* Between grid points the state is interpolated in time: u by the cubic Hermite polynomial
  through (u, v) at both ends of the step, v by its derivative, a and the viscoelastic internal
  variables linearly.  The gauge outputs
  (strain, w, w_rel) are linear in u at the sample's own rigid-body state, so they carry the
  Hermite error: h^4 / 384 max|u''''| plus h / 4 times the error of Newmark's velocity, the
  slopes (h the step: 0.49 ms at 342 rpm; together about 2e-7 of the response, see the tests).
* Crank zero-index instants: psi = 2 pi m exactly (there theta = psi), from the closed-form
  inverse of the motion; through ``sensors.TriggerPickup`` when the config has instrumentation.
* Measured channels: the gauge strain (at the gauge's real position) through
  ``sensors.SignalChain``; volts and their strain equivalent.

Every array of a :class:`Block` is computed per block (vectorised); Python loops run only over
the grid steps.  SI units throughout.
"""

__all__ = ['RigStream', 'Block', 'offset_gauge_config']

import copy
import math
from dataclasses import dataclass, field, fields
from typing import Any
from fractions import Fraction

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from fourbar_rig.config import RigConfig, parse_config
from fourbar_rig.realtime.crank_drive import CrankDrive
from fourbar_rig.errors import ConfigError
from fourbar_rig.realtime.crank_angle_integrator import CrankAngleIntegrator
from fourbar_rig.realtime.corotational_grid import CorotationalGridIntegrator
from fourbar_rig.realtime.crank_angle_grid import CrankAngleGrid
from fourbar_rig.physics.kinematics import LinkageState
from fourbar_rig.physics.linkage_fe import FlexibleFourBar
from fourbar_rig.physics.newmark import consistent_acceleration, step_maps
from fourbar_rig.physics.nonlinear import correct_gauge_strain
from fourbar_rig.physics.outputs import compute_outputs, gauge_readings
from fourbar_rig.instrumentation.signal_chain import SignalChain, TriggerPickup
from fourbar_rig.physics.simulation import Simulation

LINKS = ('coupler', 'rocker')
_NS = 10 ** 9


@dataclass
class Block:
    """Samples due in (t_prev, t_end] and the trigger pulses of that interval.

    Per sample (shape (S,)): k (int64 index), t [s since the stream start], stamp_ns (int64,
    absolute), crank/coupler/rocker angle [rad] (crank wrapped to [0, 2 pi)) and speed [rad/s],
    crank_torque [N m] (NaN on samples not selected by ``torque_every``); gauges[link][q] for
    q in strain [1], w [m], w_rel [m], moment [N m] (the ideal model at the gauge point);
    measured_volts, measured_strain (S, 2) [V], [1] in LINKS order, None without
    instrumentation; element_q (S, n_el, 6) the local element DOFs
    (``FlexibleFourBar.local_displacements``) and rigid (LinkageState) of the samples, from
    which the live view draws the deformed links.  Triggers (shape (R,)): trigger_t [s since start] and trigger_stamp_ns as
    the pickup reports them, trigger_ideal_t (the true crank-zero instants), trigger_revolution.
    """
    k: np.ndarray
    t: np.ndarray
    stamp_ns: np.ndarray
    crank_angle: np.ndarray
    crank_speed: np.ndarray
    coupler_angle: np.ndarray
    coupler_speed: np.ndarray
    rocker_angle: np.ndarray
    rocker_speed: np.ndarray
    crank_torque: np.ndarray
    gauges: dict
    measured_volts: object = None
    measured_strain: object = None
    trigger_t: np.ndarray = field(default_factory=lambda: np.empty(0))
    trigger_stamp_ns: np.ndarray = field(default_factory=lambda: np.empty(0, np.int64))
    trigger_ideal_t: np.ndarray = field(default_factory=lambda: np.empty(0))
    trigger_revolution: np.ndarray = field(default_factory=lambda: np.empty(0, np.int64))
    torque_pending: Any = field(default=None, repr=False)   # see RigStream.fill_torque
    element_q: object = field(default=None, repr=False)   # (S, n_el, 6) local element DOFs
    rigid: object = field(default=None, repr=False)       # LinkageState of the S samples

    def __len__(self):
        return int(self.k.size)


class RigStream:
    """The rig advanced incrementally; see the module docstring.

    cfg : RigConfig;  sample_rate_hz [Hz];  motor_accel_rpm_s [rpm/s] of set-point changes;
    rpm : initial set-point [rpm] (None: the config's);  start_time_s [s] (or start_time_ns)
    added to every stamp;  start : 'rest' (zero elastic state, crank already at speed) or
    'steady' (the periodic steady state);  torque_every : crank torque on samples with
    k % torque_every == 0;  defer_torque : leave it NaN until :meth:`fill_torque` computes it for
    several blocks at once (``outputs.compute_outputs`` costs ~2 ms a call whatever its size).
    """

    def __init__(self, cfg: RigConfig, sample_rate_hz: float = 2751.2,
                 motor_accel_rpm_s: float = 100.0, rpm: float | None = None,
                 start_time_s: float = 0.0, start: str = 'rest', torque_every: int = 1,
                 start_time_ns: int | None = None, defer_torque: bool = False) -> None:
        if start not in ('rest', 'steady'):
            raise ConfigError(f"start = {start!r} must be 'rest' or 'steady'")
        if cfg.model.axial_force not in ('quasistatic', 'none'):
            raise ConfigError(f'model.axial_force = {cfg.model.axial_force!r}: the real-time rig '
                              "needs a linear model ('quasistatic' or 'none')")
        fs = float(sample_rate_hz) if not isinstance(sample_rate_hz, bool) else -1.0
        if not math.isfinite(fs) or fs <= 0:
            raise ConfigError(f'sample_rate_hz = {sample_rate_hz!r} must be a positive number')
        if isinstance(torque_every, bool) or not isinstance(torque_every, int) or torque_every < 1:
            raise ConfigError(f'torque_every = {torque_every!r} must be an integer >= 1')
        self.cfg, self.sample_rate_hz, self.torque_every = cfg, fs, torque_every
        self.defer_torque = bool(defer_torque)
        self._rate = Fraction(fs).limit_denominator(10 ** 6)
        self.start_time_ns = int(start_time_ns) if start_time_ns is not None \
            else int(round(float(start_time_s) * _NS))
        inst = cfg.instrumentation
        self.drive = CrankDrive(cfg.rpm if rpm is None else rpm, motor_accel_rpm_s,
                                inst.drive if inst is not None else None)
        self.sim = Simulation(cfg)
        self.model, self.scheme = self.sim.model, self.sim.scheme
        rpm0 = self.drive.setpoint + self.drive.error          # the start's mean speed
        A, b, _, t_rev = self.sim.revolution_maps(rpm0)
        self.steps_per_revolution = N = A.shape[0]
        self._dpsi = 2.0 * math.pi / N
        md, axial = self.model, cfg.model.axial_force
        self.grid = None
        self._nonlinear = cfg.model.kinematics == 'nonlinear'
        self._integrator: CrankAngleIntegrator | CorotationalGridIntegrator
        if self._nonlinear:                # co-rotational links: Newton steps on the grid
            self._integrator = CorotationalGridIntegrator(self.drive, md, self.scheme, N)
        else:
            if not md.visco.active:        # grid_model covers elastic links only
                w0 = rpm0 * math.pi / 30.0
                self.grid = CrankAngleGrid(md, self.drive.ripple_angle(np.arange(N) * self._dpsi),
                                           w0, w0 * w0, axial)
            # Simulation's own maps serve the start speed (not with ripple: constant speed)
            self._integrator = CrankAngleIntegrator(self.drive, md, self.scheme, N, axial,
                                                    self.grid, (rpm0, A, b, t_rev)
                                                    if self.drive.constant_speed else None)
        if start == 'steady':
            states = self.sim.steady_state(rpm0).states
            assert states is not None          # a steady state always carries its states
            x = states[0].copy()
        else:                              # undeformed, at rest, with a consistent acceleration
            n = md.n
            M, C, K, f = step_maps(md, np.array([0.0, 1e-4]), self.drive.crank, self.scheme,
                                   axial)[2][:4]
            x = np.zeros(md.state_size)
            x[2 * n:3 * n] = consistent_acceleration(M[0], C[0], K[0], f[0], x[:n], x[n:2 * n])
        self._j, self._tj, self._x = 0, 0.0, x
        self._k_next, self._t_prev = 0, -math.inf
        self._pickup = self._chain = self._gauge_model = None
        if inst is not None:
            self._pickup = TriggerPickup(inst)
            self._chain = SignalChain(inst, LINKS, fs)
            if inst.gauge.position_offset_m:
                self._gauge_model = _offset_gauge_model(cfg, inst.gauge.position_offset_m)

    # ------------------------------------------------------------------ control
    @property
    def time_s(self) -> float:
        """End of the last block [s since the start] (0 before the first)."""
        return max(self._t_prev, 0.0)

    @property
    def rpm_setpoint(self) -> float:
        return self.drive.setpoint

    def set_rpm(self, rpm: float) -> None:
        """New motor set-point [rpm], effective from the end of the last block."""
        self.drive.set_rpm(self.time_s, rpm)

    def sample_time(self, k: ArrayLike) -> np.ndarray:
        """Instant [s since start] of sample(s) k: k / sample_rate."""
        return np.asarray(k, np.int64) / self.sample_rate_hz

    def stamp_ns(self, k: ArrayLike) -> np.ndarray:
        """Absolute stamp [ns] of sample(s) k: start + k / rate, rounded to the ns.  Exact in
        integers when the rate is a short fraction (2751.2 = 13756 / 5), else in float64
        (error < 1e-3 ns for a week of samples)."""
        k = np.asarray(k, np.int64)
        num, den = self._rate.numerator, self._rate.denominator
        if float(self._rate) != self.sample_rate_hz or 2 * num * den * _NS > 2 ** 62:
            return self.start_time_ns + np.rint(k * (_NS / self.sample_rate_hz)).astype(np.int64)
        q, r = np.divmod(k, num)     # k / rate = q den + r den / num, exact in int64
        return self.start_time_ns + q * (den * _NS) + (2 * r * den * _NS + num) // (2 * num)

    def _stamp_of_time(self, t):
        return self.start_time_ns + np.round(np.asarray(t, float) * _NS).astype(np.int64)

    # ------------------------------------------------------------------ stepping
    def advance(self, t_end_s: float) -> 'Block':
        """Every sample with start + k / rate in (t_prev, t_end_s] [s, absolute]."""
        return self.advance_rel(float(t_end_s) - self.start_time_ns / _NS)

    def advance_rel(self, rel: float) -> 'Block':
        """Every sample with k / rate in (t_prev, rel] [s since the start]."""
        rel = float(rel)
        if rel < self.time_s:
            rel = self.time_s
        fs = self.sample_rate_hz
        k_end = int(math.floor(rel * fs))
        while (k_end + 1) / fs <= rel:
            k_end += 1
        while k_end >= 0 and k_end / fs > rel:
            k_end -= 1
        ks = np.arange(self._k_next, k_end + 1, dtype=np.int64)
        ts = ks / fs
        J = int(math.floor(float(self.drive.psi(rel)) / self._dpsi)) + 1
        jj = np.arange(self._j, max(J, self._j + 1) + 1, dtype=np.int64)
        tj = self.drive.time_of_psi(jj * self._dpsi)
        tj[0] = self._tj
        X = self._integrator.states(jj, tj, self._x)
        block = self._sample(ks, ts, jj, tj, X)
        self._triggers(block, jj, tj, rel)
        keep = int(np.searchsorted(tj, rel, side='right')) - 1
        self._j, self._tj, self._x = int(jj[keep]), float(tj[keep]), X[keep].copy()
        self._k_next, self._t_prev = k_end + 1, rel
        self.drive.forget_before(self._tj)
        return block

    def _sample(self, ks, ts, jj, tj, X):
        n, md = self.model.n, self.model
        seg = np.minimum(np.maximum(np.searchsorted(tj, ts, side='right') - 1, 0), jj.size - 2)
        h = (tj[seg + 1] - tj[seg])[:, None]
        tau = (ts[:, None] - tj[seg][:, None]) / h
        x0, x1 = X[seg], X[seg + 1]
        t2, t3 = tau * tau, tau * tau * tau
        U = ((2 * t3 - 3 * t2 + 1) * x0[:, :n] + (t3 - 2 * t2 + tau) * h * x0[:, n:2 * n]
             + (3 * t2 - 2 * t3) * x1[:, :n] + (t3 - t2) * h * x1[:, n:2 * n])
        Hv = (1 - tau) * x0[:, 3 * n:] + tau * x1[:, 3 * n:]       # viscoelastic variables
        psi = self.drive.psi(ts)
        th2, w2, a2 = self.drive.crank_from_psi(psi, ts)
        th2 = np.mod(th2, 2.0 * math.pi)
        st = md.rigid(th2, w2, a2)
        q = (md.local_displacements(U, md.pin_element_maps(st)[0]) if ts.size
             else np.zeros((0, md.n_el, 6)))
        hist = None
        if md.visco.active:
            hist = np.zeros(q.shape)
            hist[:, md.visco.elements] = md.visco.element_history(Hv)
        gauges = gauge_readings(md, q, hist)
        if self._nonlinear:
            correct_gauge_strain(md, q, gauges)
        torque = np.full(ts.size, np.nan)
        sel = np.flatnonzero(ks % self.torque_every == 0)
        pending = None
        if sel.size:
            tt = tau[sel]
            V = ((6 * tt * tt - 6 * tt) / h[sel] * (x0[sel, :n] - x1[sel, :n])
                 + (3 * tt * tt - 4 * tt + 1) * x0[sel, n:2 * n]
                 + (3 * tt * tt - 2 * tt) * x1[sel, n:2 * n])
            Acc = (1 - tt) * x0[sel, 2 * n:3 * n] + tt * x1[sel, 2 * n:3 * n]
            sub = [getattr(st, f.name)[sel] for f in fields(LinkageState)]
            pending = (sel, sub, U[sel], V, Acc, Hv[sel])
        block = Block(ks, ts, self.stamp_ns(ks), th2, w2, st.theta3, st.omega3, st.theta4,
                      st.omega4, torque, gauges, torque_pending=pending, element_q=q, rigid=st)
        if not self.defer_torque:
            self.fill_torque([block])
        if self._chain is not None:
            g = gauges if self._gauge_model is None else gauge_readings(self._gauge_model, q,
                                                                        hist)
            if self._nonlinear and self._gauge_model is not None:
                correct_gauge_strain(self._gauge_model, q, g)
            eps = np.column_stack([g[name]['strain'] for name in LINKS]) if ts.size \
                else np.zeros((0, len(LINKS)))
            block.measured_volts = self._chain.process(ts, eps)
            block.measured_strain = self._chain.volts_to_strain(block.measured_volts)
        return block

    def fill_torque(self, blocks: Sequence['Block']) -> None:
        """Crank torque [N m] of the selected samples of ``blocks``, one compute_outputs call."""
        todo = [b for b in blocks if b.torque_pending is not None]
        if not todo:
            return
        parts = [b.torque_pending for b in todo]
        st = LinkageState(*(np.concatenate([p[1][i] for p in parts])
                            for i in range(len(fields(LinkageState)))))
        U, V, A, H = (np.concatenate([p[i] for p in parts]) for i in (2, 3, 4, 5))
        torque = compute_outputs(self.model, st, U, V, A, self.cfg.crank_inertia, H=H)[2]
        at = 0
        for b, (sel, *_rest) in zip(todo, parts):
            b.crank_torque[sel] = torque[at:at + sel.size]
            b.torque_pending, at = None, at + sel.size

    def _triggers(self, block, jj, tj, rel):
        N = self.steps_per_revolution
        pick = (jj % N == 0) & (tj > self._t_prev) & (tj <= rel)
        ideal, rev = tj[pick], jj[pick] // N
        if self._pickup is not None and ideal.size:
            measured, kept = self._pickup.process(ideal, return_mask=True)
            ideal, rev = ideal[kept], rev[kept]
        else:
            measured = ideal
        block.trigger_t, block.trigger_ideal_t = measured, ideal
        block.trigger_stamp_ns, block.trigger_revolution = self._stamp_of_time(measured), rev


def _offset_gauge_model(cfg, offset_m):
    """A model whose gauge points sit ``offset_m`` [m] along the link from the configured ones
    (same mesh and DOFs; only where gauge_readings evaluates changes)."""
    return FlexibleFourBar(offset_gauge_config(cfg, offset_m))


def offset_gauge_config(cfg: RigConfig, offset_m: float) -> RigConfig:
    """``cfg`` with each link's gauge ``offset_m`` [m] along its segment from the configured
    point (where the instrumentation's gauges really sit)."""
    raw = copy.deepcopy(cfg.raw)
    for name in LINKS:
        spec = cfg.links[name]
        span = next(s.length for s in spec['segments'] if s.name == spec['gauge_segment'])
        x = spec['gauge_position'] * span + offset_m
        if not 0.0 < x < span:
            raise ConfigError(f'instrumentation.gauge.position_offset_m = {offset_m!r} puts the '
                              f'{name} gauge at {x!r} m, outside its span (0, {span!r}) m')
        gauge = raw['links'][name].setdefault('gauge', {}) or {}
        gauge.update(segment=spec['gauge_segment'], position=x / span)
        raw['links'][name]['gauge'] = gauge
    return parse_config(raw, cfg.source)
