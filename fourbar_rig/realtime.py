"""The rig as a stream: advance the model block by block and sample it like the rig's acquisition.

:class:`RigStream` integrates the flexible four-bar on a grid of crank angles (the
configuration's step, 1 deg by default: grid point j sits at mean crank angle psi_j = j 2 pi / N)
and samples it at the acquisition rate: sample k is the instant t_k = k / sample_rate after the
start (integer k, so stamps never drift; ``stamp_ns`` is start + k / rate to the nanosecond).

* Constant speed at the start speed: the one-revolution step maps of
  ``Simulation.revolution_maps`` are reused, x[j+1] = A[j mod N] x[j] + b[j mod N].
* Anything else (a set-point ramp after :meth:`RigStream.set_rpm`, the drive's ripple or drift):
  the crank motion of :class:`fourbar_rig.crank_drive.CrankDrive` with its acceleration,
  stepped by :func:`fourbar_rig.grid_model.grid_steps` (the Newmark algebra of
  ``newmark.step_maps`` on matrices that are exact polynomials in crank speed and acceleration
  at the N grid angles; tested against ``step_maps``).
* Between grid points the state is interpolated in time: u by the cubic Hermite polynomial
  through (u, v) at both ends of the step, v by its derivative, a linearly.  The gauge outputs
  (strain, w, w_rel) are linear in u at the sample's own rigid-body state, so they carry the
  Hermite error, h^4 / 384 max|u''''| (h the step: 0.49 ms at 342 rpm, about 2e-7 of the
  response for the 31 Hz first mode).
* Crank zero-index instants: psi = 2 pi m exactly (there theta = psi), from the closed-form
  inverse of the motion; through ``sensors.TriggerPickup`` when the config has instrumentation.
* Measured channels: the gauge strain (at the gauge's real position) through
  ``sensors.SignalChain``; volts and their strain equivalent.

Every array of a :class:`Block` is computed per block (vectorised); Python loops run only over
the grid steps.  SI units throughout.
"""

__all__ = ['RigStream', 'Block']

import copy
import math
from dataclasses import dataclass, field, fields
from fractions import Fraction

import numpy as np

from .config import parse_config
from .crank_drive import CrankDrive
from .errors import ConfigError
from .grid_model import GaugeMap, GridModel, grid_maps, grid_steps
from .kinematics import LinkageState
from .linkage_fe import FlexibleFourBar
from .newmark import consistent_acceleration
from .outputs import compute_outputs
from .sensors import SignalChain, TriggerPickup
from .simulation import Simulation

LINKS = ('coupler', 'rocker')
_NS = 10 ** 9
_CACHED_SPEEDS = 3      # one-revolution step maps kept (33 MB each on the thesis mesh)


@dataclass
class Block:
    """Samples due in (t_prev, t_end] and the trigger pulses of that interval.

    Per sample (shape (S,)): k (int64 index), t [s since the stream start], stamp_ns (int64,
    absolute), crank/coupler/rocker angle [rad] (crank wrapped to [0, 2 pi)) and speed [rad/s],
    crank_torque [N m] (NaN on samples not selected by ``torque_every``); gauges[link][q] for
    q in strain [1], w [m], w_rel [m], moment [N m] (the ideal model at the gauge point);
    measured_volts, measured_strain (S, 2) [V], [1] in LINKS order, None without
    instrumentation.  Triggers (shape (R,)): trigger_t [s since start] and trigger_stamp_ns as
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

    def __len__(self):
        return int(self.k.size)


class RigStream:
    """The rig advanced incrementally; see the module docstring.

    cfg : RigConfig;  sample_rate_hz [Hz];  motor_accel_rpm_s [rpm/s] of set-point changes;
    rpm : initial set-point [rpm] (None: the config's);  start_time_s [s] (or start_time_ns)
    added to every stamp;  start : 'rest' (zero elastic state, crank already at speed) or
    'steady' (the periodic steady state);  torque_every : crank torque on samples with
    k % torque_every == 0 (about 0.2 ms a sample).
    """

    def __init__(self, cfg, sample_rate_hz=2751.2, motor_accel_rpm_s=100.0, rpm=None,
                 start_time_s=0.0, start='rest', torque_every=1, start_time_ns=None):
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
        self._rate = Fraction(fs).limit_denominator(10 ** 6)
        self.start_time_ns = int(start_time_ns) if start_time_ns is not None \
            else int(round(float(start_time_s) * _NS))
        inst = cfg.instrumentation
        self.drive = CrankDrive(cfg.rpm if rpm is None else rpm, motor_accel_rpm_s,
                                inst.drive if inst is not None else None)
        self.sim = Simulation(cfg)
        self.model, self.scheme = self.sim.model, self.sim.scheme
        self._rev_rpm = self.drive.setpoint + self.drive.error
        A, b, mats, t_rev = self.sim.revolution_maps(self._rev_rpm)
        self._cache = {}
        if self.drive.constant_speed:     # Simulation's own maps serve the start speed
            self._cache[self._rev_rpm] = (A, b, np.ones(A.shape[0], bool))
        self.steps_per_revolution = N = A.shape[0]
        self._dpsi = 2.0 * math.pi / N
        w0 = self._rev_rpm * math.pi / 30.0
        self.grid = GridModel(self.model, self.drive.ripple_angle(np.arange(N) * self._dpsi),
                              w0, w0 * w0, cfg.model.axial_force)
        n = self.model.n
        if start == 'steady':
            x = self.sim.steady_state(self._rev_rpm)._X[0].copy()
        else:
            _, w, a = self.drive.crank_from_psi(np.zeros(1), np.zeros(1))
            M, C, K, f = self.grid.matrices(np.zeros(1, int), w, a)
            x = np.zeros(3 * n)
            x[2 * n:] = consistent_acceleration(M[0], C[0], K[0], f[0], x[:n], x[n:2 * n])
        self._j, self._tj, self._x = 0, 0.0, x
        self._k_next, self._t_prev = 0, -math.inf
        self._pickup = self._chain = None
        self._gauges, self._gauge_offset = GaugeMap(self.model), None
        if inst is not None:
            self._pickup = TriggerPickup(inst)
            self._chain = SignalChain(inst, LINKS, fs)
            if inst.gauge.position_offset_m:
                self._gauge_offset = GaugeMap(_offset_gauge_model(cfg, inst.gauge.position_offset_m))

    # ------------------------------------------------------------------ control
    @property
    def time_s(self):
        """End of the last block [s since the start] (0 before the first)."""
        return max(self._t_prev, 0.0)

    @property
    def rpm_setpoint(self):
        return self.drive.setpoint

    def set_rpm(self, rpm):
        """New motor set-point [rpm], effective from the end of the last block."""
        self.drive.set_rpm(self.time_s, rpm)

    def sample_time(self, k):
        """Instant [s since start] of sample(s) k: k / sample_rate."""
        return np.asarray(k, np.int64) / self.sample_rate_hz

    def stamp_ns(self, k):
        """Absolute stamp [ns] of sample(s) k: start + k / rate exactly (rate as a fraction)."""
        k = np.asarray(k, np.int64)
        num, den = self._rate.numerator, self._rate.denominator
        if float(self._rate) != self.sample_rate_hz and abs(float(self._rate) / self.sample_rate_hz
                                                            - 1) > 1e-12 or 2 * num * den * _NS > 2 ** 62:
            return self.start_time_ns + np.rint(k * (_NS / self.sample_rate_hz)).astype(np.int64)
        q, r = np.divmod(k, num)     # k / rate = q den + r den / num, exact in int64
        return self.start_time_ns + q * (den * _NS) + (2 * r * den * _NS + num) // (2 * num)

    def _stamp_of_time(self, t):
        return self.start_time_ns + np.round(np.asarray(t, float) * _NS).astype(np.int64)

    # ------------------------------------------------------------------ stepping
    def advance(self, t_end_s):
        """Every sample with start + k / rate in (t_prev, t_end_s] [s, absolute]."""
        return self.advance_rel(float(t_end_s) - self.start_time_ns / _NS)

    def advance_rel(self, rel):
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
        X = self._integrate(jj, tj)
        block = self._sample(ks, ts, jj, tj, X)
        self._triggers(block, jj, tj, rel)
        keep = int(np.searchsorted(tj, rel, side='right')) - 1
        self._j, self._tj, self._x = int(jj[keep]), float(tj[keep]), X[keep].copy()
        self._k_next, self._t_prev = k_end + 1, rel
        self.drive.forget_before(self._tj)
        return block

    def _integrate(self, jj, tj):
        """States at grid points jj (times tj), from the kept state at jj[0]."""
        i = jj % self.steps_per_revolution
        rpm = self._step_rpm(tj)
        cached = np.zeros(i.size - 1, bool)
        for r in np.unique(rpm[np.isfinite(rpm)]):
            A, b, have = self._cache_for(float(r))
            need = (rpm == r) & ~have[i[:-1]]
            for s, e in _runs(need):
                _, w, a = self.drive.crank_from_psi(jj[s:e + 1] * self._dpsi, tj[s:e + 1])
                A[i[s:e]], b[i[s:e]] = grid_maps(self.grid, self.scheme, i[s:e + 1], w, a,
                                                 tj[s:e + 1])
                have[i[s:e]] = True
            cached |= rpm == r
        X = np.empty((jj.size, 3 * self.model.n))
        X[0] = self._x
        kind = np.where(cached, rpm, -1.0)          # the cached speed, or -1: step directly
        for s, e in _equal_runs(kind):
            if kind[s] >= 0:
                A, b, _ = self._cache[float(kind[s])]
                x = X[s]
                for k in range(s, e):
                    x = A[i[k]] @ x + b[i[k]]
                    X[k + 1] = x
            else:
                _, w, a = self.drive.crank_from_psi(jj[s:e + 1] * self._dpsi, tj[s:e + 1])
                X[s:e + 1] = grid_steps(self.grid, self.scheme, i[s:e + 1], w, a, tj[s:e + 1],
                                        X[s])
        return X

    def _step_rpm(self, tj):
        """Per step: the constant mean speed [rpm] if both ends lie where it is constant (no
        ramp, no drift: the step maps then repeat every revolution), else NaN."""
        d = self.drive
        if d.drift != 0.0:
            return np.full(tj.size - 1, np.nan)
        seg = np.clip(np.searchsorted(d._t, tj, side='right') - 1, 0, None)
        flat = np.asarray(d._slope) == 0.0
        mean = np.where(flat, np.asarray(d._nset) + d.error, np.nan)
        m0, m1 = mean[seg[:-1]], mean[seg[1:]]
        return np.where((m0 == m1) & (seg[1:] - seg[:-1] <= 1), m0, np.nan)

    def _cache_for(self, rpm):
        """(A, b, have) step maps of one revolution at mean speed ``rpm``, filled as needed."""
        if rpm not in self._cache:
            old = [k for k in self._cache if k != self._rev_rpm]
            while old and len(self._cache) >= _CACHED_SPEEDS:
                del self._cache[old.pop(0)]
            N, m = self.steps_per_revolution, 3 * self.model.n
            self._cache[rpm] = (np.empty((N, m, m)), np.empty((N, m)), np.zeros(N, bool))
        else:
            self._cache[rpm] = self._cache.pop(rpm)        # most recently used last
        return self._cache[rpm]

    def _sample(self, ks, ts, jj, tj, X):
        n, md = self.model.n, self.model
        seg = np.clip(np.searchsorted(tj, ts, side='right') - 1, 0, jj.size - 2)
        h = (tj[seg + 1] - tj[seg])[:, None]
        tau = (ts[:, None] - tj[seg][:, None]) / h
        x0, x1 = X[seg], X[seg + 1]
        t2, t3 = tau * tau, tau * tau * tau
        U = ((2 * t3 - 3 * t2 + 1) * x0[:, :n] + (t3 - 2 * t2 + tau) * h * x0[:, n:2 * n]
             + (3 * t2 - 2 * t3) * x1[:, :n] + (t3 - t2) * h * x1[:, n:2 * n])
        psi = self.drive.psi(ts)
        th2, w2, a2 = self.drive.crank_from_psi(psi, ts)
        th2 = np.mod(th2, 2.0 * math.pi)
        st = md.rigid(th2, w2, a2)
        q = md.local_displacements(U, md.pin_maps(st)[0]) if ts.size else np.zeros((0, md.n_el, 6))
        gauges = self._gauges(q)
        torque = np.full(ts.size, np.nan)
        sel = np.flatnonzero(ks % self.torque_every == 0)
        if sel.size:
            tt = tau[sel]
            V = ((6 * tt * tt - 6 * tt) / h[sel] * (x0[sel, :n] - x1[sel, :n])
                 + (3 * tt * tt - 4 * tt + 1) * x0[sel, n:2 * n] + (3 * tt * tt - 2 * tt) * x1[sel, n:2 * n])
            Acc = (1 - tt) * x0[sel, 2 * n:] + tt * x1[sel, 2 * n:]
            sub = LinkageState(*(getattr(st, f.name)[sel] for f in fields(LinkageState)))
            torque[sel] = compute_outputs(md, sub, U[sel], V, Acc, self.cfg.crank_inertia)[2]
        block = Block(ks, ts, self.stamp_ns(ks), th2, w2, st.theta3, st.omega3, st.theta4,
                      st.omega4, torque, gauges)
        if self._chain is not None:
            g = gauges if self._gauge_offset is None else self._gauge_offset(q)
            eps = np.column_stack([g[name]['strain'] for name in LINKS]) if ts.size \
                else np.zeros((0, len(LINKS)))
            block.measured_volts = self._chain.process(ts, eps)
            block.measured_strain = self._chain.volts_to_strain(block.measured_volts)
        return block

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


def _equal_runs(values):
    """(start, end) of each run of equal values (end exclusive)."""
    v = np.asarray(values)
    if v.size == 0:
        return []
    edges = np.concatenate([[0], np.flatnonzero(v[1:] != v[:-1]) + 1, [v.size]])
    return list(zip(edges[:-1].tolist(), edges[1:].tolist()))


def _runs(mask):
    """(start, end) of each run of True in a boolean array (end exclusive)."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    edges = np.flatnonzero(m[1:] != m[:-1])
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))


def _offset_gauge_model(cfg, offset_m):
    """A model whose gauge points sit ``offset_m`` [m] along the link from the configured ones
    (same mesh and DOFs; only where gauge_readings evaluates changes)."""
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
    return FlexibleFourBar(parse_config(raw, cfg.source))
