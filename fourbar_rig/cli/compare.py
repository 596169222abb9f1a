"""``fourbar-rig compare``: score a recording or a CSV against the model or another recording.

Synopsis::

    fourbar-rig compare MEASURED --config CONFIG --report DIR
                        [--simulated OTHER | --reference model|ideal]
                        [--quantity strain|w_rel|w] [--n-grid N] [--speed-tolerance F]
                        [--dtw-band BAND] [--map KEY=VALUE ...]

MEASURED, OTHER : an MCAP recording (``.mcap`` file or rosbag2 directory) or a CSV (columns in
:mod:`fourbar_rig.comparison.csv_input`). CONFIG : preset name or YAML, the model and the nominal
speed. ``--simulated OTHER`` compares against OTHER's synchronous average instead of the model;
``--reference ideal`` against MEASURED's own ideal channels (MCAP). ``--map`` sets a field of
:class:`fourbar_rig.comparison.input_map.InputMap` (topics, field paths, scale), e.g.
``--map coupler_field=data[3]``; the measured channels of an MCAP are
``/fourbar/gauges_measured`` when it has that topic, else ``/fourbar/gauges`` (``--map
gauges_topic=...`` picks one). ``--dtw-band`` sets the ISO/TS 18571 DTW band: ``standard``
(default, 10 % of the phase-corrected length), a fraction (``0.2``), a percentage (``20%``) or
whole samples (``36``). Prints the summary and where the report went. Exit status 0,
1 when no revolution could be scored, 2 with one line on stderr for bad input (FourbarError).

``register_compare(sub)`` adds the sub-command to an argparse subparsers
(fourbar_rig/cli/main.py). One process, one image: overlay.png is drawn with Pillow
(comparison/raster_axes.py says why not matplotlib), so the model's libraries are the largest
thing resident (issue 11's time and memory budget; bench/bench_metrics.py for the figures).
"""

import argparse
import os
import sys
from typing import Any

from fourbar_rig.errors import ConfigError, DataError, MetricsError

__all__ = ['register_compare', 'register', 'cmd_compare', 'compare_files', 'QUANTITY_CHOICES']

# the gauge quantities of fourbar_rig.comparison.reference_trace.QUANTITIES, named here so that
# building the parser imports no numerical module (the CLI starts in < 0.3 s)
QUANTITY_CHOICES = ('strain', 'w_rel', 'w')


def _input_map(pairs):
    from fourbar_rig.comparison.input_map import InputMap
    fields = InputMap.__dataclass_fields__
    kw = {}
    for pair in pairs or ():
        key, sep, value = pair.partition('=')
        if not sep or key not in fields:
            raise ConfigError(f'--map {pair!r}: need KEY=VALUE with KEY one of '
                              f'{", ".join(fields)}')
        if key == 'scale':
            try:
                value = float(value)
            except ValueError:
                raise ConfigError(f'--map scale={value!r} is not a number') from None
        kw[key] = value
    return InputMap(**kw)


def _read(path, quantity, imap, with_reference=False):
    """The measured record of a CSV or an MCAP recording.  A CSV is read without loading the
    MCAP library (~1 MiB of the process' memory, issue 11's budget); anything else, and a CSV
    asked for ideal channels (the error that it has none), goes through read_measured."""
    if str(path).lower().endswith('.csv') and not with_reference and os.path.isfile(path):
        from fourbar_rig.comparison.csv_input import read_csv
        return read_csv(path, quantity)
    from fourbar_rig.comparison.inputs import read_measured
    return read_measured(path, quantity, imap, with_reference)


def _average_of(path, quantity, imap, n_grid):
    """FixedReference of another recording's synchronous average, and its Comparison."""
    from fourbar_rig.comparison.engine import Comparison
    from fourbar_rig.comparison.measured import feed
    from fourbar_rig.comparison.reference_trace import FixedReference, ReferenceTrace
    rec = _read(path, quantity, imap)
    comp = Comparison(None, quantity=quantity, n_grid=n_grid)
    feed(comp, rec)
    if not comp.average.count.all():
        raise ConfigError(f'--simulated {path}: no complete revolution on '
                          f'{"both links" if not comp.average.count.any() else "one link"}')
    trace = ReferenceTrace(comp.grid, comp.average.mean, f'average of {rec.label}',
                           comp.mean_rpm, comp.average.std)
    return FixedReference(trace), comp


def compare_files(measured: str | os.PathLike[str], config: str,
                  report_dir: str | os.PathLike[str],
                  simulated: str | os.PathLike[str] | None = None, reference: str = 'model',
                  quantity: str | None = None, n_grid: int = 360, speed_tolerance: float = 0.01,
                  input_map: Any = None, dtw_band: Any = 'standard', overlay: bool = True
                  ) -> tuple[dict[str, Any], str, str | None]:
    """Run one offline comparison; returns (report dict, json path, png path).
    dtw_band : DtwBand or its text (see the module docstring). overlay False: no PNG (png
    path None)."""
    from fourbar_rig.comparison.engine import Comparison
    from fourbar_rig.comparison.input_map import InputMap
    from fourbar_rig.comparison.iso18571 import DtwBand
    from fourbar_rig.comparison.measured import feed
    from fourbar_rig.comparison.reference_trace import ModelReference, StreamReference
    from fourbar_rig.comparison.report import build_report, write_report
    from fourbar_rig.config import load_config
    if not isinstance(dtw_band, DtwBand):
        try:
            dtw_band = DtwBand.parse(dtw_band)
        except MetricsError as exc:
            raise ConfigError(f'--dtw-band: {exc}') from None
    cfg = load_config(config)
    imap = input_map or InputMap()
    if simulated is not None and reference != 'model':
        raise ConfigError('--simulated and --reference ideal exclude each other')
    rec = _read(measured, quantity, imap, with_reference=reference == 'ideal')
    q = quantity or rec.quantity or 'strain'
    extra, other = {}, None
    if simulated is not None:
        ref, other = _average_of(simulated, q, imap, n_grid)
        extra['reference_warnings'] = [w.__dict__ for w in other.warnings]
    elif reference == 'ideal':
        ref = StreamReference(f'ideal channels of {rec.label}')
    else:
        ref = ModelReference(cfg, q, n_grid)
    comp = Comparison(ref, quantity=q, n_grid=n_grid, nominal_rpm=cfg.rpm,
                      speed_tolerance=speed_tolerance, dtw_band=dtw_band)
    if rec.config_name and rec.config_name != cfg.name:
        comp.warn('config_mismatch', f'{rec.label} was recorded with rig configuration '
                  f'{rec.config_name!r}, compared with {cfg.name!r}')
    if other is not None and other.n_revolutions:
        if abs(other.mean_rpm / cfg.rpm - 1.0) > speed_tolerance:
            comp.warn('reference_speed_mismatch', f'{simulated} runs at {other.mean_rpm:.2f} '
                      f'rpm, the configuration at {cfg.rpm:g} rpm')
    feed(comp, rec)
    report = build_report(comp, rec.label, cfg.name, extra, channels=rec.channels)
    jpath, _ = write_report(report, report_dir)
    return report, jpath, (_write_overlay(report, jpath) if overlay else None)


def _write_overlay(report: dict[str, Any], jpath: str) -> str:
    """overlay.png beside report.json (already written: nothing scored is lost if the PNG
    cannot be written, a DataError naming it)."""
    from fourbar_rig.comparison.plots import overlay_image
    from fourbar_rig.comparison.report import REPORT_PNG, save_png
    ppath = os.path.join(os.path.dirname(jpath), REPORT_PNG)
    try:
        save_png(overlay_image(report), ppath)
    except OSError as exc:
        raise DataError(f'cannot write the overlay {ppath}: {exc.strerror or exc}') from None
    return ppath


def cmd_compare(args: argparse.Namespace) -> int:
    """Score, write report.json, print the summary, draw overlay.png; exit status 0, or 1
    when no revolution was scored."""
    from fourbar_rig.comparison.summary import summary_lines
    report, jpath, _ = compare_files(args.measured, args.config, args.report, args.simulated,
                                     args.reference, args.quantity, args.n_grid,
                                     args.speed_tolerance, _input_map(args.map), args.dtw_band,
                                     overlay=False)
    for line in summary_lines(report):
        print(line)
    sys.stdout.flush()
    ppath = _write_overlay(report, jpath)
    print(f'report: {jpath}')
    print(f'overlay: {ppath}')
    return 0 if report['per_revolution'] else 1


def register_compare(sub: "argparse._SubParsersAction[argparse.ArgumentParser]"
              ) -> argparse.ArgumentParser:
    """Add ``compare`` to an argparse subparsers object."""
    c = sub.add_parser('compare', help='score measured traces against the model or another '
                                       'recording',
                       description=__doc__.split('\n\n')[0])
    c.add_argument('measured', help='MCAP recording (.mcap or bag directory) or CSV')
    c.add_argument('--config', required=True, help='preset name or YAML path')
    c.add_argument('--report', required=True, metavar='DIR',
                   help='directory for report.json and overlay.png')
    g = c.add_mutually_exclusive_group()
    g.add_argument('--simulated', metavar='OTHER',
                   help='compare against this recording\'s (or CSV\'s) average instead')
    g.add_argument('--reference', choices=('model', 'ideal'), default='model',
                   help='model (default) or the recording\'s own ideal channels')
    c.add_argument('--quantity', choices=QUANTITY_CHOICES, default=None,
                   help='gauge quantity of the channels (default: the CSV\'s declaration, '
                        'else strain)')
    c.add_argument('--n-grid', type=int, default=360, help='grid points a revolution')
    c.add_argument('--speed-tolerance', type=float, default=0.01,
                   help='allowed |measured/configured speed - 1| (default 0.01)')
    c.add_argument('--dtw-band', default='standard', metavar='BAND',
                   help='ISO/TS 18571 DTW band: standard (10 %% of the length, default), a '
                        'fraction (0.2), a percentage (20%%) or samples (36)')
    c.add_argument('--map', action='append', metavar='KEY=VALUE',
                   help='input mapping for MCAP topics/fields (repeatable)')
    c.set_defaults(func=cmd_compare)
    return c


register = register_compare
