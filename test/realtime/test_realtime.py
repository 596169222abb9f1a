"""The rig as a stream (fourbar_rig.realtime.stream, crank_drive, grid_model, cdr_batch): ROS-free.

Sample clock and stamps against exact rational arithmetic, triggers against the period the speed
implies, gauge values against Simulation's periodic steady state (exactly at the grid instants,
within a derived interpolation bound between them), the set-point ramp against its closed form,
the grid stepper against newmark.step_maps, block-size independence, a viscoelastic preset, and
the instrumentation chain against its one-shot definition.
"""
import copy
import math
import subprocess
import sys
from fractions import Fraction

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from fourbar_rig.bag.cdr_batch import SENTINEL_NSEC, SENTINEL_SEC, CdrTemplate, sentinel_values
from fourbar_rig.bag.cdr_peek import header_stamp_ns
from fourbar_rig.config import load_config, parse_config
from fourbar_rig.realtime.crank_drive import CrankDrive
from fourbar_rig.errors import ConfigError, FourbarError
from fourbar_rig.realtime.crank_angle_grid import CrankAngleGrid, grid_maps, grid_steps
from fourbar_rig.physics.newmark import Scheme, propagate, step_maps
from fourbar_rig.physics.outputs import gauge_readings
from fourbar_rig.realtime.stream import LINKS, RigStream
from fourbar_rig.instrumentation.signal_chain import DriveModel, SignalChain, TriggerPickup
from fourbar_rig.physics.simulation import Simulation

RPM = 342.0
PERIOD = 60.0 / RPM
GRID_RATE = RPM / 60.0 * 360      # 2052 Hz: one sample per 1-degree grid step


@pytest.fixture(scope='module')
def cfg():
    return load_config('steel_342rpm')


@pytest.fixture(scope='module')
def steady(cfg):
    sim = Simulation(cfg)
    return sim, sim.steady_state()


def cat(blocks, name):
    return np.concatenate([getattr(b, name) for b in blocks])


def gauge(blocks, link, q):
    return np.concatenate([b.gauges[link][q] for b in blocks])


def run(stream, ends, changes=()):
    """Advance to each end [s since start]; changes: {time: rpm} applied right after that end."""
    out = []
    for t in ends:
        out.append(stream.advance_rel(t))
        if t in dict(changes):
            stream.set_rpm(dict(changes)[t])
    return out


def random_ends(rng, total, must=()):
    """Block ends: tiny (below one sample), ordinary and longer than a revolution."""
    ends, t = [], 0.0
    while t < total:
        t = min(total, t + float(rng.choice([1e-5, 2e-4, 0.013, 0.05, 0.31])))
        ends.append(t)
    return sorted(set(ends) | set(must))


def test_stamps_exact_and_none_missing_across_random_blocks(cfg):
    rng = np.random.default_rng(4)
    start_ns = 1_700_000_000_123_456_789
    rs = RigStream(cfg, start_time_ns=start_ns, start='steady', torque_every=10 ** 6)
    blocks = run(rs, random_ends(rng, 1.5))
    k = cat(blocks, 'k')
    assert k.size == math.floor(1.5 * 2751.2) + 1 and np.array_equal(k, np.arange(k.size))
    assert np.array_equal(cat(blocks, 't'), k / 2751.2)
    rate = Fraction(27512, 10)          # the sample rate as the exact decimal it is
    exact = [start_ns + int(Fraction(int(i) * 10 ** 9) / rate + Fraction(1, 2)) for i in k]
    assert cat(blocks, 'stamp_ns').tolist() == exact
    steps = np.unique(np.diff(cat(blocks, 'stamp_ns')))
    assert set(steps.tolist()) <= {math.floor(1e9 / 2751.2), math.ceil(1e9 / 2751.2)}
    # the absolute-time entry point gives the same samples
    rs2 = RigStream(cfg, start_time_s=100.0, start='steady', torque_every=10 ** 6)
    assert np.array_equal(rs2.advance(100.0 + 0.2).k, np.arange(math.floor(0.2 * 2751.2) + 1))


def test_trigger_once_a_revolution_at_the_period(cfg):
    rs = RigStream(cfg, start='steady', torque_every=10 ** 6)
    blocks = run(rs, np.arange(1, 41) * 0.05)
    trig = cat(blocks, 'trigger_t')
    assert trig.size == math.floor(2.0 / PERIOD) + 1
    np.testing.assert_allclose(trig, np.arange(trig.size) * PERIOD, rtol=0, atol=1e-12)
    assert np.array_equal(cat(blocks, 'trigger_revolution'), np.arange(trig.size))
    # the crank angle at the samples passes 0 between the samples around each trigger
    th, t = cat(blocks, 'crank_angle'), cat(blocks, 't')
    wraps = t[1:][np.diff(th) < 0]
    assert np.all(np.abs(wraps - trig[1:]) < 1 / 2751.2)


def test_gauges_equal_the_steady_state_at_the_grid_instants(cfg, steady):
    _, ss = steady
    rs = RigStream(cfg, sample_rate_hz=GRID_RATE, start='steady')
    blocks = run(rs, [0.03, 0.07, PERIOD + 1e-6])
    assert cat(blocks, 'k').size == 361
    for link in LINKS:
        for q in ('strain', 'w', 'w_rel', 'moment'):
            ref = ss.gauges[link][q]
            got = gauge(blocks, link, q)
            # first revolution: the step maps from the steady state's x0, which the cyclic
            # solver (physics/cyclic.py) found to a residual of 1e-10 of the load
            np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9 * np.abs(ref).max())
    torque = cat(blocks, 'crank_torque')
    # the torque is the first element's equation of motion, so that residual shows in it directly
    # (1.5e-9 of its peak measured; test_periodic.py holds it to 1e-8 against the textbook step)
    np.testing.assert_allclose(torque, ss.crank_torque, rtol=0,
                               atol=1e-8 * np.abs(ss.crank_torque).max())
    np.testing.assert_allclose(cat(blocks, 'coupler_angle'), ss.theta3, atol=1e-10)
    np.testing.assert_allclose(cat(blocks, 'rocker_speed'), ss.omega4, atol=1e-9)


def test_gauges_between_grid_instants_are_the_documented_hermite_interpolant(cfg, steady):
    sim, ss = steady
    md, n = sim.model, sim.model.n
    rs = RigStream(cfg, start='steady')
    blocks = run(rs, [0.04, 0.1, PERIOD])
    t = cat(blocks, 't')
    h = PERIOD / 360
    j = np.minimum((t / h).astype(int), 359)
    tau = (t - ss.t[j]) / h
    X0, X1 = ss.states[j], ss.states[j + 1]
    H = [2 * tau ** 3 - 3 * tau ** 2 + 1, tau ** 3 - 2 * tau ** 2 + tau,
         3 * tau ** 2 - 2 * tau ** 3, tau ** 3 - tau ** 2]
    U = (H[0][:, None] * X0[:, :n] + H[1][:, None] * h * X0[:, n:2 * n]
         + H[2][:, None] * X1[:, :n] + H[3][:, None] * h * X1[:, n:2 * n])
    w = RPM * math.pi / 30
    st = md.rigid(w * t, np.full_like(t, w), np.zeros_like(t))
    ref = gauge_readings(md, md.local_displacements(U, md.pin_element_maps(st)[0]))
    # the stream steps from the steady state's x0, which the cyclic solver found to a residual
    # of 1e-10 of the load: that leaves 0.9e-9 to 1.3e-9 of the peak in the strains (measured
    # with two round-offs of the same solve, 3486eda and its parent); another interpolant
    # than this one differs by its interpolation error, bounded in the next test
    for link in LINKS:
        for q in ('strain', 'w', 'w_rel'):
            np.testing.assert_allclose(gauge(blocks, link, q), ref[link][q], rtol=0,
                                       atol=3e-9 * np.abs(ref[link][q]).max())


@pytest.mark.parametrize('q', ['strain', 'w'])
def test_gauges_between_grid_instants_within_the_interpolation_bound(cfg, steady, q):
    """Against a periodic cubic spline through the steady state's grid values.  Both
    interpolants err by at most C h^4 max|g''''| (Hermite C = 1/384, the spline 5/384; h^4 g''''
    is estimated by the 4th difference of the grid values, with a factor 2 margin), and the
    Hermite one also carries Newmark's velocity error e = v - s' (its slopes): at most
    max(|h10| + |h11|) h max|e| = h max|e| / 4."""
    sim, ss = steady
    md, n = sim.model, sim.model.n
    rs = RigStream(cfg, start='steady', torque_every=10 ** 6)
    b = rs.advance_rel(PERIOD)
    h = PERIOD / 360
    st = md.rigid(ss.theta2, ss.omega2, np.zeros_like(ss.t))
    rates = gauge_readings(md, md.local_displacements(ss.states[:, n:2 * n], md.pin_element_maps(st)[0]))
    for link in LINKS:
        g = ss.gauges[link][q].copy()
        g[-1] = g[0]                       # periodic to its residual (~1e-7)
        spline = CubicSpline(ss.t, g, bc_type='periodic')
        slope_error = np.max(np.abs(rates[link][q] - spline(ss.t, 1)))
        d4 = np.max(np.abs(np.diff(np.concatenate([g[-5:-1], g, g[1:5]]), 4)))
        bound = h * slope_error / 4 + 2 * d4 * 6 / 384
        err = np.max(np.abs(b.gauges[link][q] - spline(np.mod(b.t, PERIOD))))
        assert err <= bound, f'{link}.{q}: {err:.3g} > bound {bound:.3g}'
        assert bound < 2e-6 * np.abs(g).max()          # the bound itself is tight


def test_rpm_change_ramps_the_crank_and_the_response_follows(cfg):
    accel, new = 1000.0, 300.0
    rs = RigStream(cfg, motor_accel_rpm_s=accel, start='steady', torque_every=10 ** 6)
    t_change = 0.5
    ends = np.round(np.arange(1, 81) * 0.05, 10)
    blocks = run(rs, ends, changes={t_change: new})
    t, w = cat(blocks, 't'), cat(blocks, 'crank_speed') * 30 / math.pi
    t_ramp = t_change + (RPM - new) / accel
    expected = np.where(t <= t_change, RPM, np.where(t >= t_ramp, new,
                                                     RPM - accel * (t - t_change)))
    np.testing.assert_allclose(w, expected, rtol=0, atol=1e-9)
    trig = cat(blocks, 'trigger_t')
    periods = np.diff(trig)
    before, after = periods[trig[1:] <= t_change], periods[trig[:-1] >= t_ramp]
    np.testing.assert_allclose(before, PERIOD, rtol=1e-12)
    np.testing.assert_allclose(after, 60 / new, rtol=1e-12)
    during = periods[(trig[1:] > t_change) & (trig[:-1] < t_ramp)]
    assert during.size and np.all((during > PERIOD) & (during < 60 / new))
    # the response: a transient about the new steady state that decays at the damping's rate:
    # C = a M (mass-proportional, a = 2 zeta 2 pi f) damps every mode as e^(-a t / 2)
    sim = Simulation(cfg)
    ref = sim.steady_state(new)
    g = ref.gauges['coupler']['w'].copy()
    g[-1] = g[0]
    spline = CubicSpline(ref.theta2, g, bc_type='periodic')
    dev = np.abs(gauge(blocks, 'coupler', 'w') - spline(cat(blocks, 'crank_angle')))
    window = lambda t0: dev[(t >= t0) & (t < t0 + 0.3)].max()       # > one period of mode 1
    assert window(t_ramp) > 0.02 * np.abs(g).max()                   # a real transient
    rate = math.log(window(1.0) / window(3.0)) / 2.0
    expected = cfg.damping.coefficients()[0] / 2                     # 1.95 1/s
    assert abs(rate / expected - 1) < 0.2, (rate, expected)


def test_block_size_does_not_change_the_stream(cfg):
    """Sample indices, stamps and triggers are identical; values agree to 1e-8 of their peak,
    not bitwise: BLAS rounds a product differently with the operands' memory alignment, and the
    stiff axial DOFs amplify round-off (see the grid-stepper test)."""
    rng = np.random.default_rng(11)
    changes = {0.4: 310.0, 1.1: RPM}
    streams = [RigStream(cfg, motor_accel_rpm_s=150.0, start='steady', torque_every=5)
               for _ in range(2)]
    a = run(streams[0], np.round(np.arange(1, 37) * 0.05, 10), changes)
    b = run(streams[1], random_ends(rng, 1.8, must=changes), changes)
    for name in ('k', 'stamp_ns', 'trigger_t', 'trigger_revolution'):
        assert np.array_equal(cat(a, name), cat(b, name)), name
    for link in LINKS:
        x, y = gauge(a, link, 'strain'), gauge(b, link, 'strain')
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-8 * np.abs(x).max())
    ta, tb = cat(a, 'crank_torque'), cat(b, 'crank_torque')
    assert np.array_equal(np.isnan(ta), np.isnan(tb)) and np.isnan(ta).sum() > 0
    np.testing.assert_allclose(ta[~np.isnan(ta)], tb[~np.isnan(tb)], rtol=0,
                               atol=1e-8 * np.nanmax(np.abs(ta)))


def test_start_from_rest_starts_undeformed(cfg):
    rs = RigStream(cfg, start='rest', torque_every=10 ** 6)
    b = rs.advance_rel(0.02)
    for link in LINKS:
        assert b.gauges[link]['w'][0] == 0.0 and b.gauges[link]['strain'][0] == 0.0
        assert np.abs(b.gauges[link]['w']).max() > 0


def test_bad_arguments_are_one_config_error(cfg):
    for kwargs, word in (({'sample_rate_hz': 0.0}, 'sample_rate_hz'), ({'start': 'run'}, 'start'),
                         ({'motor_accel_rpm_s': -1.0}, 'motor_accel_rpm_s'),
                         ({'torque_every': 0}, 'torque_every')):
        with pytest.raises(ConfigError, match=word):
            RigStream(cfg, **kwargs)
    raw = copy.deepcopy(cfg.raw)
    raw['model']['axial_force'] = 'lagged'
    with pytest.raises(ConfigError, match='axial_force'):
        RigStream(parse_config(raw))
    rs = RigStream(cfg, torque_every=10 ** 6)
    with pytest.raises(ConfigError, match='rpm'):
        rs.set_rpm(-5.0)


# ---------------------------------------------------------------------- the pieces
def test_crank_drive_is_the_drive_model_and_its_ramp_is_exact():
    from fourbar_rig.instrumentation.settings import parse_instrumentation
    inst = parse_instrumentation({'drive': {'setpoint_error_rpm': 0.5, 'ripple_fraction': 0.01,
                                            'ripple_phase_deg': 30.0, 'drift_rpm_per_s': 0.2}})
    d = CrankDrive(RPM, 100.0, inst.drive)
    t = np.linspace(0, 5, 50001)
    th, w, a = d.crank(t)
    dm = DriveModel(inst)
    np.testing.assert_allclose(th, dm.angle(t, RPM), rtol=0, atol=1e-12 * th.max())
    np.testing.assert_allclose(w, dm.speed(t, RPM) * math.pi / 30, rtol=1e-13)
    fd = np.gradient(w, t, edge_order=2)
    np.testing.assert_allclose(a[5:-5], fd[5:-5], rtol=0, atol=1e-4 * np.abs(a).max())
    # a ramp: psi continuous, the inverse exact, the speed linear in time
    d = CrankDrive(RPM, 100.0)
    d.set_rpm(0.3, 400.0)
    t = np.linspace(0, 1.5, 3001)
    psi = d.psi(t)
    np.testing.assert_allclose(d.time_of_psi(psi), t, rtol=0, atol=1e-12)
    n = d.mean_speed(t)
    np.testing.assert_allclose(n, np.clip(RPM + 100.0 * (t - 0.3), RPM, 400.0), atol=1e-9)
    np.testing.assert_allclose(np.diff(psi) / np.diff(t), (n[1:] + n[:-1]) / 2 * math.pi / 30,
                               rtol=1e-9)
    with pytest.raises(ConfigError, match='motor_accel_rpm_s'):
        CrankDrive(RPM, 0.0)


@pytest.mark.parametrize('scheme', [Scheme.newmark(), Scheme.generalized_alpha(0.8)],
                         ids=['newmark', 'generalized_alpha'])
def test_grid_stepper_equals_newmark_step_maps(cfg, steady, scheme):
    """Through a ramp with drive ripple: grid_maps / grid_steps against newmark.step_maps +
    propagate.  The maps agree to 1e-9 of their largest entry; the states (from the same x0) in
    displacement to 1e-8 (round-off through 720 steps; the stiff axial DOFs' accelerations are
    ill-conditioned, so a is not compared)."""
    sim, ss = steady
    md, n = sim.model, sim.model.n
    from fourbar_rig.instrumentation.settings import parse_instrumentation
    drive = parse_instrumentation({'drive': {'ripple_fraction': 0.02}}).drive
    d = CrankDrive(RPM, 300.0, drive)
    d.set_rpm(0.05, 280.0)
    N, dpsi = 360, 2 * math.pi / 360
    gm = CrankAngleGrid(md, d.ripple_angle(np.arange(N) * dpsi), 36.0, 100.0)
    j = np.arange(721)
    t = d.time_of_psi(j * dpsi)
    _, w, a = d.crank_from_psi(j * dpsi, t)
    A, b, _ = step_maps(md, t, d.crank, scheme, 'quasistatic')
    A2, b2 = grid_maps(gm, scheme, j % N, w, a, t)
    assert np.max(np.abs(A2 - A)) <= 1e-9 * np.max(np.abs(A))
    assert np.max(np.abs(b2 - b)) <= 1e-9 * np.max(np.abs(b))
    X = propagate(A, b, ss.states[0])
    X2 = grid_steps(gm, scheme, j % N, w, a, t, ss.states[0])
    assert np.max(np.abs(X2[:, :n] - X[:, :n])) <= 1e-8 * np.max(np.abs(X[:, :n]))


def test_cached_revolution_maps_equal_direct_stepping(steady):
    """CrankAngleIntegrator at a new constant speed: the first revolution fills the maps (grid_maps),
    the second reuses them; both against grid_steps all the way."""
    from fourbar_rig.realtime.crank_angle_integrator import CrankAngleIntegrator
    sim, ss = steady
    d = CrankDrive(300.0, 100.0)
    N, dpsi = 360, 2 * math.pi / 360
    gm = CrankAngleGrid(sim.model, np.arange(N) * dpsi, 31.4, 100.0)
    integ = CrankAngleIntegrator(d, sim.model, sim.scheme, N, 'quasistatic', gm)
    j = np.arange(2 * N + 1)
    t = d.time_of_psi(j * dpsi)
    first = integ.states(j[:400], t[:400], ss.states[0])
    X = np.vstack([first, integ.states(j[399:], t[399:], first[-1])[1:]])
    assert integ.maps_for(300.0)[3].all()         # (R, r, c, have): every step filled
    _, w, a = d.crank_from_psi(j * dpsi, t)
    ref = grid_steps(gm, sim.scheme, j % N, w, a, t, ss.states[0])
    n = sim.model.n
    assert np.max(np.abs(X[:, :n] - ref[:, :n])) <= 1e-8 * np.max(np.abs(ref[:, :n]))


def test_viscoelastic_preset_streams_its_steady_state_and_follows_a_ramp():
    """Composite links carry internal variables in the state: the stream reuses Simulation's
    maps at the start speed (grid instants: exactly the steady state, the moment with its
    viscoelastic part too) and steps a ramp through newmark.step_maps."""
    cfg = load_config('composite_280rpm')
    ss = Simulation(cfg).steady_state()
    rpm = cfg.rpm
    rs = RigStream(cfg, sample_rate_hz=rpm / 60 * 360, start='steady', motor_accel_rpm_s=2000.0)
    period = 60 / rpm
    b = rs.advance_rel(period * (1 + 1e-9))
    assert rs.model.visco.active and len(b) == 361
    for link in LINKS:
        for q in ('strain', 'w_rel', 'moment'):
            ref = ss.gauges[link][q]
            np.testing.assert_allclose(b.gauges[link][q], ref, rtol=0,
                                       atol=1e-9 * np.abs(ref).max())
    np.testing.assert_allclose(b.crank_torque, ss.crank_torque, rtol=0,
                               atol=1e-9 * np.abs(ss.crank_torque).max())
    rs.set_rpm(rpm - 20.0)                         # a 10 ms ramp, then a revolution of maps
    blocks = [rs.advance_rel(period + 0.05 * k) for k in range(1, 11)]
    trig = cat([b] + blocks, 'trigger_t')
    np.testing.assert_allclose(np.diff(trig)[-1], 60 / (rpm - 20.0), rtol=1e-12)
    assert np.all(np.isfinite(gauge(blocks, 'coupler', 'moment')))


def test_instrumented_stream_is_the_chain_applied_in_one_shot(cfg):
    raw = copy.deepcopy(cfg.raw)
    raw['instrumentation'] = {
        'noise': {'white_rms_V': 0.01, 'hum_amplitude_V': 0.02, 'seed': 7},
        'filter': {'order': 2, 'cutoff_hz': 200.0}, 'adc': {'range_V': 10.0, 'bits': 12},
        'trigger': {'latency_s': 2e-4, 'miss_probability': 0.3},
        'drive': {'setpoint_error_rpm': 0.5, 'ripple_fraction': 0.005, 'drift_rpm_per_s': 0.01}}
    icfg = parse_config(raw)
    inst = icfg.instrumentation
    rs = RigStream(icfg, start='steady', torque_every=10 ** 6)
    blocks = run(rs, np.round(np.arange(1, 31) * 0.05, 10))
    t = cat(blocks, 't')
    eps = np.column_stack([gauge(blocks, link, 'strain') for link in LINKS])
    volts = SignalChain(inst, LINKS, 2751.2).process(t, eps)
    np.testing.assert_array_equal(np.vstack([b.measured_volts for b in blocks]), volts)
    chain = SignalChain(inst, LINKS, 2751.2)
    np.testing.assert_allclose(np.vstack([b.measured_strain for b in blocks]),
                               volts / chain.volts_per_strain, rtol=1e-15)
    np.testing.assert_allclose(cat(blocks, 'crank_speed'), DriveModel(inst).speed(t, RPM)
                               * math.pi / 30, rtol=1e-12)
    ideal = cat(blocks, 'trigger_ideal_t')
    _, mask = TriggerPickup(inst).process(np.zeros(50), return_mask=True)   # misses: 1 draw a pulse
    measured = cat(blocks, 'trigger_t')
    np.testing.assert_allclose(measured - ideal, 2e-4, rtol=0, atol=1e-15)
    assert 0 < ideal.size < math.floor(1.5 / (60 / (RPM + 0.5))) + 1     # some pulses missed
    revs = cat(blocks, 'trigger_revolution')
    assert np.all(np.diff(revs) >= 1)
    np.testing.assert_array_equal(revs, np.flatnonzero(mask)[:revs.size])


def test_cdr_template_writes_stamps_and_values():
    # a hand-made little-endian CDR message: header (Time, empty frame_id) + float64 sequence
    def encode(sec, nsec, values):
        import struct
        body = struct.pack('<iI', sec, nsec) + struct.pack('<I', 1) + b'\x00'
        body += b'\x00' * (-len(body) % 4) + struct.pack('<I', len(values))
        body += b'\x00' * (-len(body) % 8) + struct.pack(f'<{len(values)}d', *values)
        return b'\x00\x01\x00\x00' + body
    tpl = CdrTemplate.locate(encode(SENTINEL_SEC, SENTINEL_NSEC, sentinel_values(3)), 3)
    stamps = np.array([0, 1_700_000_000_999_999_999, 5 * 10 ** 9 + 7], np.int64)
    values = np.random.default_rng(3).standard_normal((3, 3))
    out = tpl.batch(stamps, values)
    for data, ns, row in zip(out, stamps.tolist(), values.tolist()):
        assert data == encode(ns // 10 ** 9, ns % 10 ** 9, row)
        assert header_stamp_ns(data) == ns
    with pytest.raises(FourbarError, match='sentinel'):
        CdrTemplate.locate(encode(1, 2, [0.0, 0.0, 0.0]), 3)
