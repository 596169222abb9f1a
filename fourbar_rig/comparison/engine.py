"""The comparison engine: measured gauge traces against a simulated one, revolution by revolution.

Samples (t [s], coupler and rocker values in the quantity's SI unit) and zero-index trigger
instants (same time base) arrive in any batches, live or from a file; :meth:`Comparison.process`
turns every newly complete revolution into a :class:`RevolutionScore`. Offline and live runs of
the same data give the same scores, because every decision depends on the data alone:

* Trigger interval k is judged once the intervals up to k + 2 are known (two revolutions of
  look-ahead; at :meth:`Comparison.finish` with what there is), against the median m of the
  intervals k - 18 .. k + 2: 'missing trigger' if T_k > max_ratio m (round(T_k / m) - 1
  triggers missing), 'spurious trigger' if T_k or a neighbour is < min_ratio m (the rule of
  :mod:`fourbar_rig.comparison.revolutions`, applied causally).
* A usable interval is resampled onto the crank-angle grid by ``revolutions.cut_revolutions``
  once samples cover it; one with a sample spacing over GAP_FACTOR (5) times the median
  spacing (lost messages) is skipped as 'sample gap'. A link whose samples in it are not all
  finite, or are constant (a channel that stopped), is left out of that link's average, with
  one warning when it stops and one when it resumes.
* The synchronous average and its spread are running (Welford's update: mean, sum of squared
  deviations), so memory does not grow with the run; the spread is the sample standard
  deviation over revolutions (ddof = 1).
* The measured speed is 60 / mean(accepted periods) [rpm]. The simulated trace comes from the
  reference at that speed (`fourbar_rig.comparison.reference_trace`: the model's steady state cached per
  rounded speed, another recording's average, or a second sample stream cut at the same
  triggers). A measured speed off the configuration's by more than ``speed_tolerance``
  (fraction) is a warning, as are triggers or samples that stop while the other stream goes
  on for ``stall_revolutions`` periods.

Each revolution is scored, and so is the running average after it, with
:func:`fourbar_rig.comparison.metrics.compare_traces` for both links. Problems are warnings
(:class:`Problem`), never exceptions: a bad batch (wrong shape) still raises DataError.
"""
from collections import deque
from dataclasses import dataclass, field

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from fourbar_rig.comparison.state import (LINKS, LOOKAHEAD, MAX_SAMPLE_MAGNITUDE, WINDOW, Problem,
                                          RevolutionScore, SampleBuffer, Welford,
                                          classify_interval, out_of_range)
from fourbar_rig.errors import DataError, FourbarError
from fourbar_rig.comparison.iso18571 import STANDARD_BAND, DtwBand
from fourbar_rig.comparison.metrics import compare_traces
from fourbar_rig.comparison.reference_trace import (FixedReference, ModelReference, ReferenceTrace,
                                                    StreamReference)

Reference = ModelReference | FixedReference | StreamReference
"""Where the reference revolution comes from: the model, a fixed trace, or an ideal stream."""
from fourbar_rig.comparison.revolutions import angle_grid, cut_revolutions

__all__ = ['Comparison', 'RevolutionScore', 'Problem', 'LINKS']

MAX_WARNINGS = 200        # warning events kept (all are counted)
GAP_FACTOR = 5.0          # a sample spacing this many times the median is a gap [-]
KEEP_UNTRIGGERED_S = 10.0  # samples kept without any trigger or nominal speed [s]


@dataclass
class _Stream:
    buffer: SampleBuffer = field(default_factory=SampleBuffer)
    alive: list = field(default_factory=lambda: [True, True])


class Comparison:
    """Measured against reference, incrementally (see the module docstring).

    reference : `fourbar_rig.comparison.reference_trace` ModelReference, FixedReference or StreamReference, or
        None (average only, no scores); quantity : 'strain' [1], 'w_rel' or 'w' [m];
    n_grid : grid points a revolution; nominal_rpm : the configuration's speed [rpm] (None: no
    speed check); speed_tolerance : allowed |measured / nominal - 1| [-];
    max_ratio, min_ratio : trigger interval limits [-]; stall_revolutions : periods one stream
    may run ahead of the other before a warning [-]; dtw_band : ISO/TS 18571 DTW band
    (`fourbar_rig.comparison.iso18571.DtwBand`, default the standard's);
    max_scores : per-revolution scores kept for the report (the most recent).
    """

    def __init__(self, reference: Reference | None = None, *, quantity: str = 'strain',
                 n_grid: int = 360, nominal_rpm: float | None = None,
                 speed_tolerance: float = 0.01, max_ratio: float = 1.5, min_ratio: float = 0.5,
                 stall_revolutions: float = 3.0, dtw_band: DtwBand = STANDARD_BAND,
                 max_scores: int = 10000) -> None:
        if not 0.0 < speed_tolerance < 1.0:
            raise DataError(f'speed_tolerance = {speed_tolerance!r} must be a fraction in (0, 1)')
        if not stall_revolutions > 1.0:
            raise DataError(f'stall_revolutions = {stall_revolutions!r} must be > 1')
        self.reference, self.quantity = reference, quantity
        self.grid = angle_grid(n_grid)
        self.nominal_rpm = None if nominal_rpm is None else float(nominal_rpm)
        self.speed_tolerance, self.stall_revolutions = float(speed_tolerance), stall_revolutions
        self.ratios, self.dtw_band = (min_ratio, max_ratio), dtw_band
        self._streams = {'measured': _Stream()}
        if isinstance(reference, StreamReference):
            self._streams['reference'] = _Stream()
            self._ref_avg = Welford((self.grid.size, 2))
        self.average = Welford((self.grid.size, 2))
        self._trig: list[float] = []
        self._k, self._trig0 = 0, 0
        self._periods_sum, self._n_periods = 0.0, 0
        self.skipped: list[dict[str, Any]] = []
        self.scores: deque[RevolutionScore] = deque(maxlen=max_scores)
        self.warnings: deque[Problem] = deque(maxlen=MAX_WARNINGS)
        self.warning_counts: dict[str, int] = {}
        self._flags: set[str] = set()
        self._progress: dict[str, tuple[float, float]] = {}   # _stopped: (newest, ahead then)
        self.last_score = None
        self.n_scored = 0
        self.n_samples = {name: 0 for name in self._streams}   # samples taken, per stream
        self.n_triggers = 0

    # ------------------------------------------------------------------ input
    def add_samples(self, t_s: ArrayLike, values: ArrayLike, stream: str = 'measured') -> None:
        """Append samples: t_s (n,) [s], values (n, 2) in LINKS order [quantity unit].

        Samples not later than the last one are dropped (counted in a 'time_not_increasing'
        warning); values that are infinite or beyond +-MAX_SAMPLE_MAGNITUDE (a broken
        acquisition) become missing (NaN: that channel's revolution is left out of the
        average), counted in a 'sample_out_of_range' warning. stream : 'measured', or
        'reference' for a StreamReference.
        """
        if stream not in self._streams:
            raise DataError(f'stream {stream!r}: this comparison takes '
                            f'{sorted(self._streams)}')
        bad = out_of_range(values)
        if np.any(bad):
            values = np.where(bad, np.nan, np.asarray(values, dtype=float))
            rows = bad.reshape(np.asarray(t_s).size, -1).any(axis=1)
            self.warn('sample_out_of_range', f'{int(np.count_nonzero(bad))} {stream} value(s) '
                      f'infinite or beyond +-{MAX_SAMPLE_MAGNITUDE:g} (SI units) taken as '
                      f'missing', float(np.asarray(t_s, dtype=float).ravel()[np.argmax(rows)]))
        dropped = self._streams[stream].buffer.append(t_s, values)
        self.n_samples[stream] += int(np.asarray(t_s).size) - dropped
        if dropped:
            self.warn('time_not_increasing', f'{dropped} {stream} sample(s) not later than the '
                       f'previous one were dropped', float(np.asarray(t_s).ravel()[0]))

    def add_triggers(self, times_s: ArrayLike) -> None:
        """Append zero-index trigger instants [s]; ones not later than the last are dropped."""
        dropped = 0
        for t in np.asarray(times_s, dtype=float).ravel():
            if not np.isfinite(t) or (self._trig and t <= self._trig[-1]):
                dropped += 1
                continue
            self._trig.append(float(t))
            self.n_triggers += 1
        if dropped:
            self.warn('trigger_not_increasing', f'{dropped} trigger instant(s) not later than '
                       f'the previous one (or not finite) were dropped')
        self._flags.discard('triggers_stopped')

    # ------------------------------------------------------------------ derived state
    @property
    def mean_rpm(self) -> float:
        """60 / mean accepted period [rpm]; nan before the first revolution."""
        return 60.0 * self._n_periods / self._periods_sum if self._n_periods else float('nan')

    @property
    def n_revolutions(self) -> int:
        return self._n_periods

    @property
    def missing_triggers(self) -> int:
        return int(sum(s['missing'] for s in self.skipped))

    def _typical_period(self):
        iv = np.diff(self._trig[-21:])
        if iv.size:
            return float(np.median(iv))
        return 60.0 / self.nominal_rpm if self.nominal_rpm else float('nan')

    def warn(self, code: str, message: str, t_s: float = float("nan")) -> None:
        """Record a Problem (also for callers: e.g. a configuration that does not match)."""
        self.warning_counts[code] = self.warning_counts.get(code, 0) + 1
        self.warnings.append(Problem(code, message, float(t_s)))

    # ------------------------------------------------------------------ processing
    def process(self, final: bool = False) -> list[RevolutionScore]:
        """Score every revolution that can now be decided; returns the new RevolutionScores."""
        out = []
        intervals = np.diff(self._trig) if len(self._trig) > 1 else np.empty(0)
        while self._k < intervals.size:
            k = self._k
            verdict = classify_interval(intervals, k, final, *self.ratios)
            if verdict is None:
                break
            a, b = self._trig[k], self._trig[k + 1]
            reason, missing = verdict
            if reason is None:
                bufs = [s.buffer for s in self._streams.values()]
                if any(buf.first_t is None or buf.last_t is None or buf.last_t < b
                       for buf in bufs) and not final:
                    break                          # wait for samples to cover it
                if any(buf.first_t is None or buf.last_t is None or buf.first_t > a
                       or buf.last_t < b for buf in bufs):
                    reason = 'outside the record'
            if reason is None:
                score = self._revolution(self._trig0 + k, a, b)
                if score is not None:
                    out.append(score)
            else:
                self._skip(a, b, reason, missing)
            self._k += 1
            for s in self._streams.values():
                s.buffer.trim_before(b)
        self._forget()
        self._check_stall(final)
        return out

    def _forget(self):
        """Bound the memory of an endless run: drop old trigger instants (keeping the median
        window), and while every interval is decided, samples older than 2 max_ratio typical
        periods before the newest (an interval that long is a missing trigger anyway)."""
        drop = self._k - (WINDOW + LOOKAHEAD + 2)
        if drop > 500:
            del self._trig[:drop]
            self._k -= drop
            self._trig0 += drop
        if self._k < len(self._trig) - 1:
            return
        period = self._typical_period()
        keep = 2.0 * self.ratios[1] * period if np.isfinite(period) else KEEP_UNTRIGGERED_S
        for s in self._streams.values():
            last = s.buffer.last_t
            if last is not None and (not self._trig or last - self._trig[-1] > keep):
                s.buffer.trim_before(last - keep)

    def finish(self) -> list[RevolutionScore]:
        """Decide the remaining intervals with what there is; returns their scores."""
        return self.process(final=True)

    def _skip(self, a, b, reason, missing):
        self.skipped.append({'start_s': a, 'end_s': b, 'reason': reason, 'missing': int(missing)})
        if len(self.skipped) > 10 * MAX_WARNINGS:
            del self.skipped[:MAX_WARNINGS]
        if reason == 'missing trigger':
            self.warn('missing_trigger', f'trigger interval {b - a:.4f} s from t = {a:.4f} s is '
                       f'{missing + 1} revolutions long: ~{missing} trigger(s) missing; skipped', a)
        elif reason == 'spurious trigger':
            self.warn('spurious_trigger', f'trigger interval {b - a:.4f} s from t = {a:.4f} s '
                       f'is (next to) one too short for a revolution; skipped', a)

    def _check_stall(self, final):
        period = self._typical_period()
        if not np.isfinite(period) or not self._trig:
            return
        limit = self.stall_revolutions * period
        for name, s in self._streams.items():
            last = s.buffer.last_t
            flag = f'{name}_stopped'
            if last is not None and self._stopped(name, last, self._trig[-1], limit, final):
                if flag not in self._flags:
                    self._flags.add(flag)
                    self.warn('samples_stopped', f'{name} samples end at t = {last:.4f} s while '
                               f'triggers go on to {self._trig[-1]:.4f} s: the channel stopped',
                               last)
            elif last is not None:
                self._flags.discard(flag)
        last = max((s.buffer.last_t for s in self._streams.values()
                    if s.buffer.last_t is not None), default=None)
        if last is not None and self._stopped('trigger', self._trig[-1], last, limit, final) \
                and 'triggers_stopped' not in self._flags:
            self._flags.add('triggers_stopped')
            self.warn('triggers_stopped', f'no trigger after t = {self._trig[-1]:.4f} s while '
                       f'samples go on to {last:.4f} s', self._trig[-1])

    def _stopped(self, key: str, newest: float, ahead: float, limit: float, final: bool) -> bool:
        """Whether a stream whose newest instant is ``newest`` [s] has stopped while another
        stream has reached ``ahead`` [s]: it is more than ``limit`` [s] behind and -- unless
        this is the final decision, when everything has arrived -- it has not moved since the
        other was ``limit`` earlier.  Live streams arrive through separate queues: on a busy
        machine the gauge samples can lag the triggers by more than ``limit`` while still
        arriving, and that is a backlog, not a stopped channel (a CI run on 2 loaded cores
        warned so of the replayed ideal channels)."""
        seen = self._progress.get(key)
        if seen is None or seen[0] != newest:          # moved (or first seen): note where
            seen = self._progress[key] = (newest, ahead)
        return ahead - newest > limit and (final or ahead - seen[1] > limit)

    def _cut(self, stream, name, a, b):
        t, y = stream.buffer.window(a, b)
        trace = cut_revolutions(t, y, [a, b], self.grid.size).traces[0]
        used = np.all(np.isfinite(y), axis=0) & (np.ptp(np.nan_to_num(y), axis=0) > 0.0)
        for i, link in enumerate(LINKS):
            if stream.alive[i] and not used[i]:
                self.warn('channel_stopped', f'{name} {link} channel is flat or missing from '
                           f't = {a:.4f} s; left out of its average', a)
            elif not stream.alive[i] and used[i]:
                self.warn('channel_resumed', f'{name} {link} channel is back at t = {a:.4f} s', a)
            stream.alive[i] = bool(used[i])
        return trace, used

    def _gap(self, a, b):
        """Largest sample spacing in [a, b] of any stream if > GAP_FACTOR x its median, else 0."""
        worst = 0.0
        for s in self._streams.values():
            dt = np.diff(s.buffer.window(a, b)[0])
            if dt.size and dt.max() > GAP_FACTOR * np.median(dt):
                worst = max(worst, float(dt.max()))
        return worst

    def _revolution(self, k, a, b):
        period = b - a
        gap = self._gap(a, b)
        if gap:
            self._skip(a, b, 'sample gap', 0)
            self.warn('sample_gap', f'samples missing for {gap:.4f} s in the revolution from '
                       f't = {a:.4f} s; skipped', a)
            return None
        trace, used = self._cut(self._streams['measured'], 'measured', a, b)
        ref_rev = None
        if 'reference' in self._streams:
            ref_rev, ref_used = self._cut(self._streams['reference'], 'reference', a, b)
            used = used & ref_used
            self._ref_avg.update(ref_rev, ref_used)
        self.average.update(trace, used)
        self._periods_sum += period
        self._n_periods += 1
        mean_rpm = self.mean_rpm
        self._check_speed(mean_rpm, a)
        score = RevolutionScore(k, a, period, 60.0 / period, mean_rpm, float('nan'),
                                dict(zip(LINKS, map(bool, used))), {}, {},
                                dict(zip(LINKS, map(int, self.average.count))))
        ref_trace = self._reference_at(mean_rpm, a)
        if ref_trace is not None:
            score.reference_rpm = ref_trace.rpm
            ref_mean = ref_trace.values
            if ref_rev is None:
                ref_rev = ref_mean
            for i, link in enumerate(LINKS):
                score.revolution[link] = (self._metrics(trace[:, i], ref_rev[:, i], link, a)
                                          if used[i] else None)
                score.average[link] = (self._metrics(self.average.mean[:, i], ref_mean[:, i],
                                                     link, a)
                                       if self.average.count[i] else None)
        self.scores.append(score)
        self.last_score = score
        self.n_scored += 1
        return score

    def _check_speed(self, mean_rpm, t):
        if self.nominal_rpm is None:
            return
        off = abs(mean_rpm / self.nominal_rpm - 1.0) > self.speed_tolerance
        if off and 'speed' not in self._flags and self._n_periods >= 3:
            self._flags.add('speed')
            self.warn('speed_mismatch', f'measured speed {mean_rpm:.2f} rpm differs from the '
                       f'configuration\'s {self.nominal_rpm:g} rpm by more than '
                       f'{100 * self.speed_tolerance:g} %', t)
        elif not off and 'speed' in self._flags:
            self._flags.discard('speed')
            self.warn('speed_recovered', f'measured speed {mean_rpm:.2f} rpm is back within '
                       f'{100 * self.speed_tolerance:g} % of {self.nominal_rpm:g} rpm', t)

    @property
    def speed_ok(self) -> bool:
        """False while the measured speed is off the configuration's (see speed_tolerance)."""
        return 'speed' not in self._flags

    def _reference_at(self, rpm, t):
        if self.reference is None:
            return None
        if isinstance(self.reference, StreamReference):
            return self.reference.from_average(self.grid, self._ref_avg, rpm)
        try:
            return self.reference.at(rpm)
        except FourbarError as exc:
            if 'reference' not in self._flags:
                self._flags.add('reference')
                self.warn('reference_failed', f'no simulated trace at {rpm:.2f} rpm: {exc}', t)
            return None

    def _metrics(self, measured, reference, link, t):
        try:
            return compare_traces(measured, reference, self.grid, dtw_band=self.dtw_band)
        except FourbarError as exc:
            self.warn('metrics_failed', f'{link}: {exc}', t)
            return None

    # ------------------------------------------------------------------ results
    def average_scores(self) -> tuple[dict[str, dict[str, Any] | None], ReferenceTrace | None]:
        """{link: metrics of the running average against the reference at the mean speed}."""
        ref = self._reference_at(self.mean_rpm, float('nan')) if self._n_periods else None
        out: dict[str, dict[str, Any] | None] = {}
        for i, link in enumerate(LINKS):
            ok = ref is not None and self.average.count[i] > 0
            out[link] = (self._metrics(self.average.mean[:, i], ref.values[:, i], link,
                                       float('nan')) if ref is not None and ok else None)
        return out, ref
