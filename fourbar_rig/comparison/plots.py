"""The comparison's overlay image (overlay.png): coupler and rocker, the measured synchronous
average with a +-1 sigma band and the reference against crank angle, like Wang (1984)
Figs. 5-2 and 5-4, each titled with its ISO/TS 18571 rating and Sprague-Geers M, P.

A Pillow image, 800 x 650 px, laid out as the matplotlib figure it replaces (8 x 6.5 in at
100 dpi, the same margins and font sizes): raster_axes.py says why it is not matplotlib (the
import alone was two thirds of ``fourbar-rig compare``'s time budget)."""

__all__ = ['overlay_image', 'WIDTH', 'HEIGHT', 'MEASURED', 'SIMULATED']

import os
from typing import Any

import numpy as np
from PIL import Image

from fourbar_rig.comparison.raster_axes import (DASHED, PT, Canvas, Key, Panel, data_limits,
                                                 nice_ticks, tick_labels)
from fourbar_rig.comparison.state import LINKS
from fourbar_rig.comparison.summary import fmt

PLOT_SCALE = {'strain': (1e6, 'µε'), 'w_rel': (1e3, 'mm'), 'w': (1e3, 'mm')}
WIDTH, HEIGHT = 800, 650
MEASURED, SIMULATED = (31, 119, 180), (214, 39, 40)        # matplotlib's C0 and C3
# margins [px] (the old figure's subplots_adjust: 0.85 in left, 0.2 in right, 0.5 in bottom,
# 0.55 in top) and the gap between the panels (0.2 of a panel's height)
LEFT, RIGHT, BOTTOM, TOP, GAP = 85, WIDTH - 20, HEIGHT - 50, 55, 0.2


def _panels(n: int, ylims: list[tuple[float, float]]) -> list[Panel]:
    height = (BOTTOM - TOP) / (n + GAP * (n - 1))
    return [Panel(LEFT, TOP + i * height * (1 + GAP), RIGHT, TOP + i * height * (1 + GAP) + height,
                  (0.0, 360.0), ylims[i]) for i in range(n)]


def _trace(values: list[float | None] | None, scale: float) -> np.ndarray | None:
    if values is None:
        return None
    return np.asarray([np.nan if v is None else v for v in values], float) * scale


def overlay_image(report: dict[str, Any]) -> Image.Image:
    """The overlay of a report dict (:func:`fourbar_rig.comparison.report.build_report`)."""
    scale, unit = PLOT_SCALE.get(report['quantity'], (1.0, report.get('unit', '')))
    tr = report['traces']
    deg = np.asarray(tr['angle_deg'], dtype=float)
    data = {link: (_trace(tr[link]['mean'], scale), _trace(tr[link]['std'], scale),
                   _trace(tr[link]['reference'], scale)) for link in LINKS}
    ylims = []
    for mean, std, ref in data.values():
        band = [mean - std, mean + std] if mean is not None and std is not None else []
        ylims.append(data_limits(mean, ref, *band))
    panels = _panels(len(LINKS), ylims)
    xticks = np.arange(0.0, 361.0, 45.0)
    canvas = Canvas(WIDTH, HEIGHT)
    yticks = [nice_ticks(*p.ylim) for p in panels]
    drawn: dict[str, list[Any]] = {}
    for panel, link, ticks in zip(panels, LINKS, yticks):
        mean, std, ref = data[link]
        entries, points = [], []
        measured = mean is not None and bool(np.any(np.isfinite(mean)))
        if measured and std is not None and np.any(np.isfinite(std)):
            canvas.band(panel, deg, mean - std, mean + std, MEASURED, 0.25)
        canvas.grid(panel, xticks, ticks)
        canvas.hline(panel, 0.0, (0, 0, 0), 0.5)
        if measured:
            n = report['revolutions']['per_link'][link]
            entries.append((f'measured, average of {n} revolutions', MEASURED, Key.LINE))
            if std is not None and np.any(np.isfinite(std)):
                entries.append(('measured ±1σ', MEASURED, Key.PATCH))
            canvas.line(panel, deg, mean, MEASURED)
            points.append(panel.px(deg, mean))
        if ref is not None and np.any(np.isfinite(ref)):
            canvas.line(panel, deg, ref, SIMULATED, dashes_pt=DASHED)
            entries.append(('simulated', SIMULATED, Key.DASHED))
            points.append(panel.px(deg, ref))
        drawn[link] = [entries, points]
    canvas.finish()
    for i, (panel, link, ticks) in enumerate(zip(panels, LINKS, yticks)):
        last = i == len(panels) - 1
        canvas.frame(panel, xticks, ticks, tick_labels(xticks) if last else None,
                     tick_labels(ticks))
        canvas.vertical_text((panel.left - 62, (panel.top + panel.bottom) / 2),
                             f'{link} midspan {report["quantity"]} [{unit}]', 10)
        m = (report['average'] or {}).get(link)
        if m:
            canvas.text(((panel.left + panel.right) / 2, panel.top - 6 * PT),
                        f'{link}: ISO/TS 18571 {fmt(m["iso_rating"], ".3f")} '
                        f'({m["iso_grade"]}), Sprague-Geers M '
                        f'{fmt(m["sprague_geers_m"], "+.3f")} P '
                        f'{fmt(m["sprague_geers_p"], ".3f")}', 9)
        if i == 0 and drawn[link][0]:                   # nothing to label without data
            canvas.legend(panel, *drawn[link])
    bottom = panels[-1]
    canvas.text(((bottom.left + bottom.right) / 2, HEIGHT - 6), 'crank angle [deg]', 10,
                anchor='md')
    rpm = report.get('measured_rpm')
    canvas.text((WIDTH / 2, 8), f'{os.path.basename(str(report["measured"]))} vs '
                f'{report["reference"] or "no reference (nothing scored)"}'
                + (f', measured at {rpm:.1f} rpm' if rpm else ''), 10, anchor='mt')
    assert canvas.image is not None
    return canvas.image
