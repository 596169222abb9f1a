"""The comparison's report (ROS-free): a JSON document and a PNG overlay, plus a text summary.

``report.json`` (every NaN or inf written as null; keys):

* ``quantity``, ``unit`` ('1' for strain, 'm' for w_rel / w), ``measured``, ``reference``
  (labels: file, model and speed...), ``measured_channels`` (the topic the measured channels
  came from, e.g. ``/fourbar/gauges_measured`` or ``/fourbar/gauges``, or the CSV columns),
  ``config``, ``nominal_rpm``, ``measured_rpm``, ``reference_rpm``, ``speed_ok``;
* ``iso18571``: the DTW band of the magnitude score, ``dtw_band`` (text), ``dtw_band_fraction``
  [-] or ``dtw_band_samples``, ``dtw_radius_rule``; the radius each rating used is its
  ``iso_dtw_radius`` [samples] of ``iso_n_overlap`` phase-corrected samples;
* ``revolutions``: ``used``, ``per_link`` counts, ``skipped`` (each ``start_s``, ``end_s``,
  ``reason``, ``missing``), ``missing_triggers``, ``period_s`` statistics;
* ``warnings`` (``code``, ``message``, ``t_s``; the most recent 200) and ``warning_counts``;
* ``average``: per link every metric of :func:`fourbar_rig.comparison.metrics.compare_traces` of the
  synchronous average against the reference, plus ``spread_rms`` (RMS over the grid of the
  revolution-to-revolution standard deviation) and ``sem_rms`` (the same / sqrt(n)), in the
  quantity's unit;
* ``per_revolution``: per scored revolution ``index``, ``start_s``, ``period_s``, ``rpm``,
  ``mean_rpm``, ``reference_rpm``, and per link the revolution's and the running average's
  metrics; ``revolution_statistics``: per link mean, std, min, max of every numeric metric;
* ``traces``: ``angle_deg`` and per link ``mean``, ``std``, ``reference`` on the grid.

``overlay.png``: coupler and rocker, measured average with a +-1 sigma band and the reference
against crank angle, like Wang (1984) Figs. 5-2 and 5-4: the image is built by
:func:`fourbar_rig.comparison.plots.overlay_image` and handed to :func:`write_report` by its
caller (the CLI, the node), so this module and whatever imports it load no drawing library.
"""
import json
import math
import os
from typing import Any, Protocol

import numpy as np

from fourbar_rig import __version__
from fourbar_rig.comparison.engine import Comparison
from fourbar_rig.comparison.state import LINKS
from fourbar_rig.errors import DataError
from fourbar_rig.comparison.reference_trace import QUANTITIES
from fourbar_rig.comparison.summary import fmt, summary_lines

__all__ = ['build_report', 'write_report', 'save_png', 'summary_lines', 'json_safe', 'REPORT_JSON',
           'REPORT_PNG', 'fmt', 'Picture']

REPORT_JSON, REPORT_PNG = 'report.json', 'overlay.png'


class Picture(Protocol):
    """What `write_report` needs of an overlay: a Pillow ``Image``'s ``save``."""

    def save(self, fp: str, format: str | None = None, **params: Any) -> Any: ...


def save_png(image: Picture, path: str) -> None:
    """The overlay as PNG at zlib level 3: 25 ms against 50 ms at Pillow's default 6 for the
    800 x 650 overlay, 53 against 50 kB (measured 2026-12-16)."""
    image.save(path, format='PNG', compress_level=3)


def json_safe(x: Any) -> Any:
    """x with numpy scalars/arrays as Python numbers/lists and every NaN or inf as None."""
    if isinstance(x, dict):
        return {str(k): json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    if isinstance(x, np.ndarray):
        return json_safe(x.tolist())
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer, int)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    return x


def _stats(values):
    v = np.asarray([x for x in values if x is not None], dtype=float)
    v = v[np.isfinite(v)]
    if not v.size:
        return None
    return {'mean': v.mean(), 'std': v.std(ddof=1) if v.size > 1 else float('nan'),
            'min': v.min(), 'max': v.max(), 'n': int(v.size)}


def _revolution_statistics(scores):
    out = {}
    for link in LINKS:
        rows = [s.revolution.get(link) for s in scores if s.revolution.get(link)]
        keys = [k for k, v in (rows[0].items() if rows else ()) if isinstance(v, float)]
        out[link] = {k: _stats([r[k] for r in rows]) for k in keys}
        if rows:
            grades = [r['iso_grade'] for r in rows]
            out[link]['iso_grade_counts'] = {g: grades.count(g) for g in sorted(set(grades))}
    return out


def build_report(comp: Comparison, measured_label: str, config_name: str = '',
                 extra: dict | None = None, channels: str = '') -> dict:
    """The report dict of a finished :class:`fourbar_rig.comparison.engine.Comparison`;
    channels : where the measured channels came from (topic or CSV columns)."""
    average, ref = comp.average_scores()
    band = comp.dtw_band
    mean, std = comp.average.mean, comp.average.std
    n = comp.average.count
    for i, link in enumerate(LINKS):
        m = average[link]
        if m is not None:
            spread = float(np.sqrt(np.nanmean(std[:, i] ** 2))) if n[i] > 1 else float('nan')
            m['spread_rms'] = spread
            m['sem_rms'] = spread / math.sqrt(n[i]) if n[i] else float('nan')
            m['n_revolutions'] = int(n[i])
    periods = [s.period_s for s in comp.scores]
    report = {
        'fourbar_rig_version': __version__, 'quantity': comp.quantity,
        'unit': QUANTITIES.get(comp.quantity, ''), 'measured': measured_label,
        'measured_channels': channels,
        'reference': ref.label if ref is not None else None, 'config': config_name,
        'nominal_rpm': comp.nominal_rpm, 'measured_rpm': comp.mean_rpm,
        'reference_rpm': ref.rpm if ref is not None else None, 'speed_ok': comp.speed_ok,
        'revolutions': {'used': comp.n_revolutions, 'per_link': dict(zip(LINKS, n.tolist())),
                        'skipped': comp.skipped, 'missing_triggers': comp.missing_triggers,
                        'period_s': _stats(periods)},
        'warnings': [w.__dict__ for w in comp.warnings], 'warning_counts': comp.warning_counts,
        'iso18571': {'dtw_band': band.describe(), 'dtw_band_fraction': band.fraction,
                     'dtw_band_samples': band.samples,
                     'dtw_radius_rule': ("radius = ceil(fraction n') - 1 samples of the n' "
                                         "phase-corrected samples" if band.samples is None
                                         else 'radius = dtw_band_samples')},
        'average': average,
        'per_revolution': [{'index': s.index, 'start_s': s.start_s, 'period_s': s.period_s,
                            'rpm': s.rpm, 'mean_rpm': s.mean_rpm,
                            'reference_rpm': s.reference_rpm, 'revolution': s.revolution,
                            'average': s.average} for s in comp.scores],
        'revolution_statistics': _revolution_statistics(comp.scores),
        'traces': {'angle_deg': comp.grid,
                   **{link: {'mean': mean[:, i], 'std': std[:, i],
                             'reference': ref.values[:, i] if ref is not None else None}
                      for i, link in enumerate(LINKS)}},
    }
    report.update(extra or {})
    return json_safe(report)


def write_report(report: dict[str, Any], directory: str | os.PathLike[str],
                 overlay: Picture | None = None) -> tuple[str, str | None]:
    """Write report.json and, given its image (`fourbar_rig.comparison.plots.overlay_image`),
    overlay.png into directory (created); returns both paths (None for no image). The JSON is
    complete on disk before the PNG is started: a PNG that cannot be written loses no score."""
    ppath = None
    try:
        os.makedirs(directory, exist_ok=True)
        jpath = os.path.join(directory, REPORT_JSON)
        tmp = jpath + '.tmp'
        with open(tmp, 'w', encoding='utf-8') as fh:
            json.dump(report, fh, indent=1, allow_nan=False)
        os.replace(tmp, jpath)
        if overlay is not None:
            ppath = os.path.join(directory, REPORT_PNG)
            save_png(overlay, ppath)
    except OSError as exc:
        raise DataError(f'cannot write the report into {directory}: '
                        f'{exc.strerror or exc}') from None
    return jpath, ppath
