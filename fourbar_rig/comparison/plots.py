"""The comparison's overlay figure (matplotlib ``Figure``, no pyplot state): coupler and rocker,
measured synchronous average with a +-1 sigma band and the reference against crank angle, like
Wang (1984) Figs. 5-2 and 5-4, titled with the ISO/TS 18571 rating and Sprague-Geers M, P."""

__all__ = ['overlay_figure']

import os
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from fourbar_rig.comparison.state import LINKS
from fourbar_rig.comparison.summary import fmt

PLOT_SCALE = {'strain': (1e6, 'µε'), 'w_rel': (1e3, 'mm'), 'w': (1e3, 'mm')}


def overlay_figure(report: dict[str, Any]) -> Figure:
    """The overlay of a report dict (:func:`fourbar_rig.comparison.report.build_report`)."""
    scale, unit = PLOT_SCALE.get(report['quantity'], (1.0, report.get('unit', '')))
    tr = report['traces']
    deg = np.asarray(tr['angle_deg'], dtype=float)
    fig = Figure(figsize=(8, 6.5), dpi=100)    # 800 x 650 px
    axes = fig.subplots(2, 1, sharex=True)
    for ax, link in zip(axes, LINKS):
        mean = np.asarray(tr[link]['mean'], dtype=float) * scale
        std = np.asarray([np.nan if v is None else v for v in tr[link]['std']], float) * scale
        if np.any(np.isfinite(mean)):
            n = report['revolutions']['per_link'][link]
            ax.plot(deg, mean, color='C0', label=f'measured, average of {n} revolutions')
            if np.any(np.isfinite(std)):
                ax.fill_between(deg, mean - std, mean + std, color='C0', alpha=0.25,
                                label='measured ±1σ')
        if tr[link]['reference'] is not None:
            ax.plot(deg, np.asarray(tr[link]['reference'], float) * scale, color='C3',
                    ls='--', label='simulated')
        m = (report['average'] or {}).get(link)
        if m:
            ax.set_title(f'{link}: ISO/TS 18571 {fmt(m["iso_rating"], ".3f")} ({m["iso_grade"]}), '
                         f'Sprague-Geers M {fmt(m["sprague_geers_m"], "+.3f")} P '
                         f'{fmt(m["sprague_geers_p"], ".3f")}', fontsize=9)
        ax.set_ylabel(f'{link} midspan {report["quantity"]} [{unit}]')
        ax.grid(True, alpha=0.3)
        ax.axhline(0.0, color='k', lw=0.5)
    if axes[0].get_legend_handles_labels()[0]:     # nothing to label without data
        axes[0].legend(fontsize=8, loc='best')
    axes[-1].set_xlabel('crank angle [deg]')
    axes[-1].set_xlim(0, 360)
    axes[-1].set_xticks(range(0, 361, 45))
    rpm = report.get('measured_rpm')
    fig.suptitle(f'{os.path.basename(str(report["measured"]))} vs '
                 f'{report["reference"] or "no reference (nothing scored)"}'
                 + (f', measured at {rpm:.1f} rpm' if rpm else ''), fontsize=10)
    # fixed margins (inches from the edges, for the 8 x 6.5 in figure and these font sizes):
    # tight_layout measured every tick label by drawing the figure once more (~0.1 s of the
    # ~1 s a `fourbar-rig compare` process takes)
    fig.subplots_adjust(left=0.85 / 8, right=1 - 0.2 / 8, bottom=0.5 / 6.5, top=1 - 0.55 / 6.5,
                        hspace=0.2)
    return fig
