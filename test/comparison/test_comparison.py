"""The comparison engine (ROS-free): perfect self-score, the realistic chain's average within the
error its noise and jitter predict, problems as warnings, live = offline, CSV and bad inputs.
"""
import copy
import json
import math
import os
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from fourbar_rig.cli.main import main as compare_main
from fourbar_rig.cli.compare import _input_map
from fourbar_rig.comparison.engine import Comparison
from fourbar_rig.comparison.csv_input import pulse_edges, read_csv
from fourbar_rig.comparison.input_map import InputMap
from fourbar_rig.comparison.inputs import read_mcap
from fourbar_rig.comparison.measured import MeasuredRecord, feed
from fourbar_rig.config import load_config, parse_config
from fourbar_rig.errors import DataError, FourbarError
from fourbar_rig.comparison.message_fields import extract, parse_field
from fourbar_rig.comparison.metrics import compare_traces
from fourbar_rig.realtime.stream import RigStream
from fourbar_rig.comparison.reference_trace import FixedReference, ModelReference, ReferenceTrace
from fourbar_rig.comparison.revolutions import cut_revolutions, synchronous_average
from fourbar_rig.instrumentation.signal_chain import volts_per_strain

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
GOLDEN = os.path.join(REPO, 'test', 'data', 'golden_steel.mcap')
GRID = np.arange(360.0)


@pytest.fixture(scope='module')
def steel():
    cfg = load_config('steel_342rpm')
    return cfg, ModelReference(cfg)


def sampled(trace, rpm, revs, fs, t0=0.0):
    """t (n,), values (n, 2) of a periodic trace (360, 2) turning at rpm, sampled at fs [Hz]
    (periodic linear interpolation on the 1 deg grid), and the exact trigger instants."""
    period = 60.0 / rpm
    t = t0 + np.arange(int(round(revs * period * fs)) + 1) / fs
    ang = ((t - t0) / period * 360.0) % 360.0
    vals = np.column_stack([np.interp(ang, GRID, trace[:, i], period=360.0) for i in range(2)])
    return t, vals, t0 + np.arange(revs + 1) * period


def synthetic_trace():
    th = np.radians(GRID)
    return np.column_stack([1e-4 * np.sin(th) + 3e-5 * np.sin(3 * th + 0.4),
                            8e-5 * np.cos(th) - 2e-5 * np.sin(5 * th)])


class SpeedProbe(FixedReference):
    """A fixed reference that records the speeds it is asked for."""

    def __init__(self, values):
        super().__init__(ReferenceTrace(GRID, values, 'probe'))
        self.asked = []

    def at(self, rpm):
        self.asked.append(rpm)
        return self.trace


def test_model_scored_against_itself_is_perfect(steel):
    cfg, ref = steel
    trace = ref.at(cfg.rpm)
    period = 60.0 / cfg.rpm
    t = np.arange(8 * 360 + 1) * (period / 360.0)        # samples at the grid's own instants
    vals = np.vstack([trace.values] * 8 + [trace.values[:1]])
    comp = Comparison(ref, nominal_rpm=cfg.rpm)
    scores = feed(comp, MeasuredRecord(t, vals, np.arange(9) * period))
    assert len(scores) == 8 and comp.warning_counts == {}
    avg, used = comp.average_scores()
    for metrics in [avg[link] for link in avg] + [s.revolution[k] for s in scores for k in avg]:
        assert metrics['iso_rating'] == pytest.approx(1.0, abs=1e-9)
        assert metrics['iso_grade'] == 'excellent'
        assert abs(metrics['sprague_geers_m']) < 1e-9 and metrics['sprague_geers_p'] < 1e-6
        assert metrics['nrmse_rms'] < 1e-9 and metrics['pearson_r'] > 1 - 1e-12
        assert abs(metrics['phase_lag_deg']) < 1e-6
    assert used.rpm == pytest.approx(cfg.rpm) and ref.simulations >= 1


@pytest.mark.parametrize('seed', [7, 1984])
def test_realistic_chain_average_recovers_the_ideal_within_the_predicted_error(steel, seed):
    """Noise, 12-bit ADC, 0.1 ms trigger jitter and a +5 % calibration error through the rig's
    own chain (RigStream + SignalChain + TriggerPickup). Per grid point of the average over N
    revolutions the error has variance (Var of the mean, triggers shared by neighbours)
        sigma_n^2 w / N  +  (dy/dt)^2 sigma_j^2 ((N - 1) + (1 - f)^2 + f^2) / N^2,
    sigma_n^2 = (white / S)^2 + (q / S)^2 / 12 the sample noise in strain (S volts a strain,
    q = 2 R / 2^bits), w = E[(1 - u)^2 + u^2] = 2/3 from the linear interpolation at a uniform
    sub-sample position u, f = angle / 360 the position between the two triggers, y the measured
    trace; a revolution's own spread has variance sigma_n^2 w + (dy/dt)^2 sigma_j^2
    ((1 - f)^2 + f^2). The Sprague-Geers magnitude error of the average is then c = 0.05 up to
    |delta M| <= (1 + c) rms(error) / rms(ideal) (Cauchy-Schwarz)."""
    cfg, ref = steel
    c, white, jitter, bits, rng = 0.05, 0.01, 1e-4, 12, 10.0
    raw = copy.deepcopy(cfg.raw)
    raw['instrumentation'] = {'noise': {'white_rms_V': white, 'seed': seed},
                              'adc': {'range_V': rng, 'bits': bits},
                              'trigger': {'jitter_s': jitter},
                              'rig': {'calibration_gain_error': c}}
    rig = parse_config(raw)
    stream = RigStream(rig, start='steady')
    block = stream.advance(30 * 60.0 / cfg.rpm + 0.01)
    comp = Comparison(ModelReference(rig), nominal_rpm=cfg.rpm)
    feed(comp, MeasuredRecord(block.t, block.measured_strain, block.trigger_t))
    n = comp.average.count
    assert n.tolist() == [comp.n_revolutions] * 2 and comp.n_revolutions >= 28
    ideal = ref.at(cfg.rpm).values
    volts = volts_per_strain(rig.instrumentation.gauge)
    sigma_n2 = (white / volts) ** 2 + (2 * rng / 2 ** bits / volts) ** 2 / 12
    period = 60.0 / cfg.rpm
    dydt = np.gradient((1 + c) * ideal, period / 360.0, axis=0, edge_order=2)
    f = (GRID / 360.0)[:, None]
    N = n[0]
    ends = (1 - f) ** 2 + f ** 2
    pred_mean = np.sqrt(np.mean(sigma_n2 * 2 / 3 / N + dydt ** 2 * jitter ** 2
                                * ((N - 1) + ends) / N ** 2, axis=0))
    pred_rev = np.sqrt(np.mean(sigma_n2 * 2 / 3 + dydt ** 2 * jitter ** 2 * ends, axis=0))
    err = np.sqrt(np.mean((comp.average.mean - (1 + c) * ideal) ** 2, axis=0))
    spread = np.sqrt(np.mean(comp.average.std ** 2, axis=0))
    # 720 grid values estimate each RMS to ~4 % (1 sigma): the bounds are ~7 sigma wide
    assert np.all((0.7 < err / pred_mean) & (err / pred_mean < 1.3)), (err, pred_mean)
    assert np.all((0.9 < spread / pred_rev) & (spread / pred_rev < 1.1)), (spread, pred_rev)
    avg, used = comp.average_scores()
    assert used.rpm == pytest.approx(cfg.rpm, abs=0.05)
    for i, link in enumerate(('coupler', 'rocker')):
        bound = (1 + c) * 1.3 * pred_mean[i] / np.sqrt(np.mean(ideal[:, i] ** 2))
        assert abs(avg[link]['sprague_geers_m'] - c) < bound + 1e-4, (link, avg[link], bound)
        assert bound < 0.01                                    # a test that can fail
        assert avg[link]['sprague_geers_p'] < 0.01


def test_live_batches_give_the_offline_scores():
    """Decisions depend on the data alone, so any batching gives the same scores."""
    trace = synthetic_trace()
    t, v, trig = sampled(trace, 300.0, 14, 1500.0)
    v = v + np.random.default_rng(3).normal(0, 2e-6, v.shape)
    trig = np.delete(trig + np.random.default_rng(4).normal(0, 1e-4, trig.size), 6)
    offline = Comparison(FixedReference(ReferenceTrace(GRID, trace, 'x')), nominal_rpm=300)
    want = feed(offline, MeasuredRecord(t, v, trig))
    live = Comparison(FixedReference(ReferenceTrace(GRID, trace, 'x')), nominal_rpm=300)
    got, rng, i, j = [], np.random.default_rng(5), 0, 0
    while i < t.size:
        k = int(rng.integers(1, 400))
        live.add_samples(t[i:i + k], v[i:i + k])
        i += k
        while j < trig.size and trig[j] <= t[min(i, t.size - 1)] + 0.05:
            live.add_triggers(trig[j:j + 1])
            j += 1
        got += live.process()
    live.add_triggers(trig[j:])
    got += live.finish()
    assert len(got) == len(want) >= 10
    for a, b in zip(got, want):
        assert a.__dict__ == b.__dict__
    assert live.skipped == offline.skipped and offline.missing_triggers == 1


def test_running_average_matches_synchronous_average():
    trace = synthetic_trace()
    t, v, trig = sampled(trace, 342.0, 10, 2751.2)
    v = v + np.random.default_rng(8).normal(0, 3e-6, v.shape)
    comp = Comparison(None)
    feed(comp, MeasuredRecord(t, v, trig))
    sync = synchronous_average(cut_revolutions(t, v, trig))
    assert comp.average.count.tolist() == [10, 10]
    np.testing.assert_allclose(comp.average.mean, sync.mean, rtol=0, atol=1e-18)
    np.testing.assert_allclose(comp.average.std, sync.std, rtol=1e-9)


def test_missing_spurious_and_stopped_streams_are_warnings_not_crashes():
    trace = synthetic_trace()
    t, v, trig = sampled(trace, 342.0, 20, 2751.2)
    period = 60.0 / 342.0
    v[t > 12.5 * period, 1] = v[np.searchsorted(t, 12.5 * period), 1]   # rocker freezes
    keep = t < 16 * period                                              # then samples stop
    trig = np.sort(np.r_[np.delete(trig, 4), trig[9] + 0.3 * period])   # lost and extra pulse
    probe = SpeedProbe(trace)
    comp = Comparison(probe, nominal_rpm=342.0)
    feed(comp, MeasuredRecord(t[keep], v[keep], trig))
    codes = comp.warning_counts
    assert codes['missing_trigger'] == 1 and codes['spurious_trigger'] >= 1
    assert codes['channel_stopped'] == 1 and codes['samples_stopped'] == 1
    reasons = [s['reason'] for s in comp.skipped]
    assert reasons.count('missing trigger') == 1 and 'spurious trigger' in reasons
    assert comp.missing_triggers == 1
    assert comp.average.count[0] > comp.average.count[1] > 0
    assert comp.last_score.revolution['rocker'] is None
    assert comp.last_score.revolution['coupler']['iso_grade'] == 'excellent'
    assert comp.speed_ok and 'speed_mismatch' not in codes


def test_live_samples_that_lag_the_triggers_are_a_backlog_but_a_stop_is_reported():
    """Live, the triggers and the samples come through separate queues: samples still arriving
    4 revolutions behind the triggers (a busy machine) are not a stopped channel; samples that
    stop while the triggers go on are, before the end (a CI run on 2 loaded cores warned of a
    replayed backlog)."""
    trace = synthetic_trace()
    t, v, trig = sampled(trace, 342.0, 20, 2751.2)
    period = 60.0 / 342.0
    for stop_at in (None, 12.0):
        comp = Comparison(SpeedProbe(trace), nominal_rpm=342.0)
        warned_at = None
        for k in range(1, 81):                        # 80 checks, a quarter revolution apart
            now = k * period / 4
            comp.add_triggers(trig[(trig > now - period / 4) & (trig <= now)])
            lag = now - 4 * period                    # samples 4 revolutions behind
            if stop_at is not None:
                lag = min(lag, stop_at * period)
            sel = (t > lag - period / 4) & (t <= lag) if lag > 0 else np.zeros(t.size, bool)
            comp.add_samples(t[sel], v[sel])
            comp.process()
            if warned_at is None and 'samples_stopped' in comp.warning_counts:
                warned_at = now / period
        if stop_at is None:
            assert warned_at is None, f'a backlog reported stopped at revolution {warned_at}'
        else:    # last moved when the triggers were at stop_at + 4; 3 (stall_revolutions) later
            assert warned_at is not None and stop_at + 7 < warned_at <= stop_at + 8.25
        assert comp.warning_counts.get('samples_stopped', 0) == (stop_at is not None)


def test_infinite_or_absurd_live_samples_are_missing_not_scored():
    """A live stream cannot be refused like a file: a value beyond +-1e12 or infinite is taken
    as missing (its channel's revolution left out, as for NaN), warned once per batch, and no
    score is NaN or made of it.  Before, one 1e300 sample rated the revolution "fair", S-G n/a."""
    trace = synthetic_trace()
    t, v, trig = sampled(trace, 342.0, 10, 2751.2)
    period = 60.0 / 342.0
    bad = v.copy()
    bad[np.searchsorted(t, 5.5 * period), 0] = 1e300                   # coupler, revolution 5
    bad[np.searchsorted(t, 7.5 * period), 1] = np.inf                  # rocker, revolution 7
    comp = Comparison(SpeedProbe(trace), nominal_rpm=342.0)
    feed(comp, MeasuredRecord(t, bad, trig))
    assert comp.warning_counts['sample_out_of_range'] == 1
    traces = cut_revolutions(t, v, trig).traces                        # the clean revolutions
    want = np.column_stack([np.delete(traces[:, :, 0], 5, axis=0).mean(axis=0),
                            np.delete(traces[:, :, 1], 7, axis=0).mean(axis=0)])
    assert traces.shape[0] == 10 and comp.average.count.tolist() == [9, 9]
    np.testing.assert_allclose(comp.average.mean, want, rtol=0, atol=1e-18)
    left_out = {'coupler': 5, 'rocker': 7}
    assert len(comp.scores) >= 8
    for s in comp.scores:
        for link in ('coupler', 'rocker'):
            scored = s.revolution[link]
            assert (scored is None) == (s.index == left_out[link]), (s.index, link)
            if scored is not None:
                assert all(np.isfinite(x) for x in scored.values() if isinstance(x, float))
                assert scored['iso_grade'] == 'excellent'


def test_triggers_that_stop_and_a_sample_gap_are_reported():
    trace = synthetic_trace()
    t, v, trig = sampled(trace, 342.0, 12, 2751.2)
    period = 60.0 / 342.0
    gap = (t > 3.2 * period) & (t < 3.4 * period)
    comp = Comparison(FixedReference(ReferenceTrace(GRID, trace, 'x')))
    feed(comp, MeasuredRecord(t[~gap], v[~gap], trig[:8]))
    assert comp.warning_counts['triggers_stopped'] == 1
    assert comp.warning_counts['sample_gap'] == 1
    assert [s['reason'] for s in comp.skipped] == ['sample gap']
    assert comp.n_revolutions == 6


def test_speed_mismatch_is_warned_and_the_model_runs_at_the_measured_speed(steel):
    cfg, ref = steel
    probe = SpeedProbe(ref.at(cfg.rpm).values)
    t, v, trig = sampled(probe.trace.values, 300.0, 6, 2751.2)
    comp = Comparison(probe, nominal_rpm=cfg.rpm, speed_tolerance=0.01)
    feed(comp, MeasuredRecord(t, v, trig))
    assert comp.warning_counts['speed_mismatch'] == 1 and not comp.speed_ok
    assert probe.asked and all(abs(r - 300.0) < 1e-6 for r in probe.asked)
    assert ref.speed_key(300.04) == 300.0 and ref.speed_key(342.06) == 342.1


def test_a_steady_run_flickering_across_a_rounding_boundary_costs_one_steady_state():
    """The rule of reference_trace: the trace in use is kept while the rounded speed stays
    within one 0.1 rpm step of it; the speeds are the running means of a 5 kHz CSV whose
    trigger quantisation makes them 342.075 then 341.997 rpm (keys 342.1 and 342.0)."""
    ref = ModelReference(load_config('steel_342rpm'))
    first = ref.at(342.075)
    assert first.rpm == 342.1 and ref.simulations == 1
    for rpm in (341.997, 342.010, 342.0265, 341.997):
        assert ref.at(rpm) is first
    assert ref.simulations == 1
    second = ref.at(341.94)                                          # 341.9: two steps off
    assert second.rpm == 341.9 and ref.simulations == 2
    assert ref.at(342.04) is second                                  # 342.0: one step, kept
    assert ref.at(342.06) is first and ref.simulations == 2          # 342.1: cached, in use
    assert ref.at(342.16) is first
    assert ref.at(342.26).rpm == 342.3 and ref.simulations == 3
    ref.prefetch(341.5)                                              # cached, not in use
    assert ref.simulations == 4 and ref.at(342.3).rpm == 342.3


def test_fourier_resample_is_scipy_signal_resample_to_the_bit():
    from scipy import signal
    from fourbar_rig.comparison.reference_trace import fourier_resample
    rng = np.random.default_rng(3)
    for n, num in ((1440, 360), (1441, 360), (360, 1440), (101, 360), (360, 99), (360, 360)):
        x = rng.standard_normal((n, 2))
        assert np.array_equal(fourier_resample(x, num, axis=0), signal.resample(x, num, axis=0))
        assert np.array_equal(fourier_resample(x[:, 0], num), signal.resample(x[:, 0], num))


def write_csv(path, t, v, trig, pulse=True, quantity='strain', scale=1.0):
    with open(path, 'w') as fh:
        if quantity:
            fh.write(f'# quantity: {quantity}\n# from an acquisition system\n')
        if pulse:
            level = np.zeros(t.size)
            idx = np.searchsorted(t, trig)
            level[idx[idx < t.size]] = 1
            fh.write('time_s,coupler,rocker,trigger\n')
            for row in zip(t, v[:, 0] * scale, v[:, 1] * scale, level):
                fh.write('%.9f,%.6e,%.6e,%d\n' % row)
        else:
            fh.write('time_s,coupler,rocker,trigger_time_s\n')
            for k, row in enumerate(zip(t, v[:, 0] * scale, v[:, 1] * scale)):
                fh.write('%.9f,%.6e,%.6e,' % row + (f'{trig[k]:.9f}\n' if k < trig.size else '\n'))


@pytest.mark.parametrize('pulse', [True, False], ids=['pulse-column', 'trigger-times'])
def test_csv_from_an_acquisition_system_is_scored(steel, tmp_path, pulse, capsys):
    cfg, ref = steel
    t, v, trig = sampled(ref.at(cfg.rpm).values, cfg.rpm, 10, 5000.0)
    path = tmp_path / 'rig.csv'
    write_csv(path, t, v, trig, pulse, scale=1.05)
    rec = read_csv(path)
    # a pulse already high on the first row is not an edge: one trigger fewer from the pulse
    assert rec.quantity == 'strain' and rec.triggers_s.size == (10 if pulse else 11)
    rc = compare_main(['compare', str(path), '--config', 'steel_342rpm',
                       '--report', str(tmp_path / 'rep')])
    out = capsys.readouterr().out
    assert rc == 0 and 'report:' in out and str(tmp_path / 'rep') in out
    text = (tmp_path / 'rep' / 'report.json').read_text()
    assert 'NaN' not in text and 'Infinity' not in text
    report = json.loads(text)
    every = set(compare_traces(np.sin(np.radians(GRID)), np.cos(np.radians(GRID)), GRID))
    for link in ('coupler', 'rocker'):
        m = report['average'][link]
        assert every <= set(m)
        assert m['sprague_geers_m'] == pytest.approx(0.05, abs=2e-3)   # the CSV is 5 % high
        # a pulse column puts each trigger on the next sample (< 0.2 ms = 0.41 deg late)
        assert m['iso_grade'] == 'excellent' and abs(m['phase_lag_deg']) < 0.5
    assert report['revolutions']['used'] >= 9 and report['warnings'] == []
    assert (tmp_path / 'rep' / 'overlay.png').read_bytes()[:4] == b'\x89PNG'


def test_w_rel_csv_is_scored_against_the_model_deflection(steel, tmp_path, capsys):
    cfg, _ = steel
    ref = ModelReference(cfg, quantity='w_rel')
    t, v, trig = sampled(ref.at(cfg.rpm).values, cfg.rpm, 5, 4000.0)
    write_csv(tmp_path / 'w.csv', t, v, trig, pulse=False, quantity='w_rel')
    args = ['compare', str(tmp_path / 'w.csv'), '--config', 'steel_342rpm', '--report',
            str(tmp_path / 'r')]
    assert compare_main(args + ['--quantity', 'w_rel']) == 0
    report = json.loads((tmp_path / 'r' / 'report.json').read_text())
    assert report['quantity'] == 'w_rel' and report['unit'] == 'm'
    assert report['average']['rocker']['nrmse_rms'] < 1e-3
    assert compare_main(args + ['--quantity', 'strain']) == 2
    assert "declares quantity 'w_rel'" in capsys.readouterr().err


def test_simulated_other_recording_replaces_the_model(steel, tmp_path):
    cfg, ref = steel
    t, v, trig = sampled(ref.at(cfg.rpm).values, cfg.rpm, 6, 4000.0)
    write_csv(tmp_path / 'a.csv', t, v, trig, scale=1.05)
    write_csv(tmp_path / 'b.csv', t, v, trig)
    assert compare_main(['compare', str(tmp_path / 'a.csv'), '--config', 'steel_342rpm',
                         '--simulated', str(tmp_path / 'b.csv'), '--report',
                         str(tmp_path / 'r')]) == 0
    report = json.loads((tmp_path / 'r' / 'report.json').read_text())
    assert report['reference'].startswith('average of')
    for link in ('coupler', 'rocker'):
        assert report['average'][link]['sprague_geers_m'] == pytest.approx(0.05, abs=1e-5)
        assert report['average'][link]['sprague_geers_p'] < 1e-4


def _bad_csvs(tmp_path):
    ok = 'time_s,coupler,rocker,trigger\n' + ''.join(
        f'{k * 1e-3:.4f},{math.sin(k / 9):.5f},{math.cos(k / 9):.5f},{int(k % 175 == 1)}\n'
        for k in range(800))
    lines = ok.splitlines()
    cut = '\n'.join(lines[:-1] + [','.join(lines[-1].split(',')[:2])])
    cases = {'truncated': (cut, 'line 801: 2 cells'),
             'text': (ok.replace('0.0050,', '0.0050x,', 1), "'0.0050x' is not a number"),
             'columns': (ok.replace('rocker,', 'rockr,', 1), 'needs columns'),
             'two_triggers': (ok.replace('trigger\n', 'trigger,trigger_time_s\n', 1)
                              .replace('\n0.', ',\n0.'), 'exactly one of'),
             'backwards': (ok.replace('0.0030,', '0.0010,', 1), 'strictly increasing'),
             'empty': ('', 'no header row'),
             'no_trigger': (ok.replace(',1\n', ',0\n'), '0 trigger(s)'),
             'quantity': ('# quantity: volts\n' + ok, 'quantity: volts')}
    out = []
    for name, (text, words) in cases.items():
        p = tmp_path / f'{name}.csv'
        p.write_text(text)
        out.append((str(p), words))
    head = open(GOLDEN, 'rb').read()
    (tmp_path / 'cut.mcap').write_bytes(head[:len(head) // 2])
    (tmp_path / 'noise.bin').write_bytes(b'\x00garbage' * 100)
    out += [(str(tmp_path / 'cut.mcap'), 'truncated'), (str(tmp_path / 'noise.bin'),
                                                        'neither a .csv'),
            (str(tmp_path / 'absent.csv'), 'does not exist')]
    return out


def test_corrupt_or_truncated_inputs_are_one_clear_error(tmp_path, capsys):
    for path, words in _bad_csvs(tmp_path):
        rc = compare_main(['compare', path, '--config', 'steel_342rpm', '--report',
                           str(tmp_path / 'r')])
        err = capsys.readouterr().err
        assert rc == 2, path
        assert words in err and err.count('\n') == 1 and 'Traceback' not in err, (path, err)
    with pytest.raises(FourbarError, match='no topic /nope'):
        read_mcap(GOLDEN, InputMap(gauges_topic='/nope'))
    with pytest.raises(FourbarError, match='--map'):
        _input_map(['colour=red'])


def test_field_paths_read_the_documented_layouts():
    stamp = SimpleNamespace(sec=12, nanosec=500_000_000)
    js = SimpleNamespace(header=SimpleNamespace(stamp=stamp), name=['a', 'coupler', 'rocker'],
                         position=[1.0, 2.0, 3.0])
    assert extract(js, 'header.stamp').tolist() == [12.5]
    assert extract(js, 'position[coupler]').tolist() == [2.0]
    assert extract(js, 'position[-1]').tolist() == [3.0]
    assert extract(js, 'position[:]').tolist() == [1.0, 2.0, 3.0]
    assert extract(js, '@log_time', 7.25).tolist() == [7.25]
    dims = [SimpleNamespace(size=2, label='sample'), SimpleNamespace(size=3, label='t,c,r')]
    arr = SimpleNamespace(layout=SimpleNamespace(dim=dims, data_offset=1),
                          data=[9.0, 0.0, 1.0, 2.0, 0.1, 1.1, 2.1])
    assert extract(arr, 'data[:,1]').tolist() == [1.0, 1.1]
    assert extract(arr, 'data[:,r]').tolist() == [2.0, 2.1]
    assert parse_field('data').kind == 'scalar'
    for bad, words in [('position[[x', 'malformed'), ('velocity[0]', "no field 'velocity'"),
                       ('position[elbow]', "'elbow' is not in"), ('position[5]', 'out of range'),
                       ('data[:,q]', "no column 'q'")]:
        with pytest.raises(DataError, match=words.replace('[', r'\[')):
            extract(arr if bad.startswith('data') else js, bad)


def test_pulse_edges_count_rising_steps_only():
    assert pulse_edges([0, 1, 2, 3, 4, 5], [1, 1, 0, 1, 1, 0]).tolist() == [3]


@pytest.mark.parametrize('params, words', [
    ({'n_grid': 10 ** 9}, 'n_grid=1000000000 must be in [16, 100000]'),
    ({'qos_depth': 10 ** 9}, 'qos_depth=1000000000 must be in [1, 1000000]'),
    ({'max_scores': 10 ** 12}, 'max_scores'),
    ({'n_grid': 8}, 'n_grid=8'),
])
def test_compare_parameters_are_bounded_by_what_the_machine_holds(params, words):
    """Accepted, these grew without bound in the running node (issue 13 item 8)."""
    from fourbar_rig.comparison.parameters import CompareParameters, validate_compare_params
    from fourbar_rig.errors import ConfigError
    assert validate_compare_params({}) == CompareParameters()
    with pytest.raises(ConfigError) as err:
        validate_compare_params(params)
    assert words in str(err.value)
