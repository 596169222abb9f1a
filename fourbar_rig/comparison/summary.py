"""The comparison report's text summary: a few lines read off the report dict (or its
``report.json``), so that printing it needs neither the comparison engine nor the model."""

__all__ = ['fmt', 'summary_lines']

from fourbar_rig.comparison.state import LINKS


def fmt(value: object, spec: str) -> str:
    """``value`` formatted with ``spec``, or 'n/a' for a missing (None) value."""
    return 'n/a' if value is None else format(value, spec)


def summary_lines(report: dict) -> list[str]:
    """A few lines: speed, revolutions, warnings and the main scores of both links."""
    r = report['revolutions']
    against = report['reference'] or 'no reference (no complete revolution was scored)'
    lines = [f'measured {report["measured"]} against {against}',
             f'speed {fmt(report["measured_rpm"], ".2f")} rpm (config '
             f'{fmt(report["nominal_rpm"], "g")} rpm{"" if report["speed_ok"] else ", MISMATCH"}); '
             f'{r["used"]} revolutions averaged, {len(r["skipped"])} skipped, '
             f'{r["missing_triggers"]} missing triggers']
    if report.get('measured_channels'):
        lines.append(f'measured channels: {report["measured_channels"]}')
    radii = sorted({m['iso_dtw_radius'] for m in (report['average'] or {}).values()
                    if m and m.get('iso_dtw_radius') is not None})
    lines.append(f'ISO/TS 18571 DTW band: {report["iso18571"]["dtw_band"]}'
                 + (f', radius {"/".join(map(str, radii))} samples' if radii else ''))
    for code, count in sorted(report['warning_counts'].items()):
        lines.append(f'warning: {code} x{count}')
    for link in LINKS:
        m = (report['average'] or {}).get(link)
        if not m:
            lines.append(f'{link:<8} no score')
            continue
        lines.append(f'{link:<8} ISO {fmt(m["iso_rating"], ".3f")} {m["iso_grade"]:<9} '
                     f'S-G M {fmt(m["sprague_geers_m"], "+.4f")} P {fmt(m["sprague_geers_p"], ".4f")}'
                     f'  NRMSE {fmt(m["nrmse_rms"], ".4f")}  r {fmt(m["pearson_r"], ".4f")}  '
                     f'lag {fmt(m["phase_lag_deg"], "+.2f")} deg')
    return lines
