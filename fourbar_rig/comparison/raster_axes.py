"""Line plots drawn straight into a raster image with Pillow: panels with data limits, nice ticks,
grid, solid and dashed polylines, translucent bands, a legend and text.

Why not matplotlib here: this draws the comparison's overlay.png, the last step of
``fourbar-rig compare``, whose whole process has a budget of 1.5 s (issue 11), and on the
2-core reference machine ``import matplotlib.figure`` alone took 1.0 s of it (``-X
importtime``, 2026-12-16), Pillow's image, drawing and font modules 25 ms. Pillow does the
rasterising, the FreeType text and the PNG; this module only lays out a few panels. Every other
plot of the package stays matplotlib.

Drawing: the data layer (grid, bands, lines) is drawn at ``SUPERSAMPLE`` times the size and
reduced by box filtering (anti-aliasing); frames, ticks and text are drawn on the reduced
image, where FreeType anti-aliases them itself. Sizes follow matplotlib's defaults at 100 dpi
(a point is 100/72 px), so the figure reads like the package's other plots. Ticks: at most
``max_ticks`` values at a step of 1, 2, 2.5 or 5 times a power of ten (Heckbert, "Nice numbers
for graph labels", Graphics Gems, 1990, as matplotlib's MaxNLocator); limits: the data range
with a 5 % margin (matplotlib's autoscale margin).
"""

__all__ = ['Panel', 'Canvas', 'Key', 'nice_ticks', 'tick_labels', 'data_limits', 'PT', 'DASHED']

import importlib.util
import math
import os
from dataclasses import dataclass
from enum import Enum
from functools import lru_cache

import numpy as np
from PIL import Image, ImageDraw, ImageFont

PT = 100.0 / 72.0                 # px per point at 100 dpi
SUPERSAMPLE = 2
GRID = (231, 231, 231)       # matplotlib's grid colour #b0b0b0 at alpha 0.3 on white
DASHED = (3.7 * 1.5, 1.6 * 1.5)  # matplotlib's '--' at a 1.5 pt line: (on, off) [pt]
Colour = tuple[int, int, int]


class Key(Enum):
    """How a legend entry shows its series."""
    LINE = 'line'
    DASHED = 'dashed'
    PATCH = 'patch'


def nice_ticks(lo: float, hi: float, max_ticks: int = 8) -> np.ndarray:
    """Tick values in [lo, hi] at the smallest step of {1, 2, 2.5, 5} x 10^k giving at most
    ``max_ticks`` ticks (Heckbert 1990)."""
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        raise ValueError(f'tick range [{lo}, {hi}] is empty or not finite')
    magnitude = 10.0 ** math.floor(math.log10((hi - lo) / max_ticks))
    for m in (1.0, 2.0, 2.5, 5.0, 10.0):
        step = m * magnitude
        first, last = math.ceil(lo / step - 1e-9), math.floor(hi / step + 1e-9)
        if last - first + 1 <= max_ticks:
            return np.arange(first, last + 1) * step
    raise AssertionError('unreachable: a step of 10 x magnitude fits')


def tick_labels(ticks: np.ndarray) -> list[str]:
    """Labels with the decimals the step needs and a true minus sign, as matplotlib writes
    them (-0 as 0)."""
    step = float(ticks[1] - ticks[0]) if ticks.size > 1 else 1.0
    decimals = 0
    while decimals < 12 and abs(round(step, decimals) - step) > 1e-9 * abs(step):
        decimals += 1
    return [f'{0.0 if abs(v) < 0.5 * 10.0 ** -decimals else v:.{decimals}f}'.replace('-', '\u2212')
            for v in ticks]


def data_limits(*arrays: np.ndarray | None, margin: float = 0.05) -> tuple[float, float]:
    """(lo, hi): the finite values' range widened by ``margin`` of it on each side; a single
    value v gives v -+ (|v| margin or 1) and no finite value (-1, 1); None arrays are skipped."""
    finite = [a[np.isfinite(a)] for a in arrays if a is not None]
    values = np.concatenate(finite) if finite else np.zeros(0)
    if not values.size:
        return -1.0, 1.0
    lo, hi = float(values.min()), float(values.max())
    pad = (hi - lo) * margin if hi > lo else (abs(lo) * margin or 1.0)
    return lo - pad, hi + pad


@lru_cache(maxsize=None)
def font(size_pt: float) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    """DejaVu Sans (matplotlib's default face, from its installed data or the system's) at
    ``size_pt``; Pillow's built-in face if neither file is there."""
    places = []
    spec = importlib.util.find_spec('matplotlib')      # finds the package, imports nothing
    for d in (spec.submodule_search_locations or []) if spec else []:
        places.append(os.path.join(d, 'mpl-data', 'fonts', 'ttf', 'DejaVuSans.ttf'))
    places.append('/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf')
    size = max(1, round(size_pt * PT))
    for path in places:
        if os.path.isfile(path):
            return ImageFont.truetype(path, size)
    return ImageFont.load_default(size)


@dataclass(frozen=True)
class Panel:
    """An axes box on the final image, ``left, top, right, bottom`` [px], and its data limits."""
    left: float
    top: float
    right: float
    bottom: float
    xlim: tuple[float, float]
    ylim: tuple[float, float]

    def px(self, x: np.ndarray, y: np.ndarray, scale: float = 1.0) -> np.ndarray:
        """(k, 2) pixel coordinates of data points, on an image ``scale`` times the final."""
        (x0, x1), (y0, y1) = self.xlim, self.ylim
        u = self.left + (np.asarray(x, float) - x0) / (x1 - x0) * (self.right - self.left)
        v = self.bottom - (np.asarray(y, float) - y0) / (y1 - y0) * (self.bottom - self.top)
        return np.column_stack([u, v]) * scale


def _runs(mask: np.ndarray) -> list[slice]:
    """The runs of True in a boolean array, as slices."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return [slice(a, b) for a, b in zip(edges[::2], edges[1::2])]


class Canvas:
    """A white image of ``width`` x ``height`` px: draw the data layer first (``band``,
    ``grid``, ``hline``, ``line``, in that order), then ``finish()`` reduces it and the annotation methods draw on the
    final image; ``image`` is the result (RGB)."""

    def __init__(self, width: int, height: int) -> None:
        self.size = (width, height)
        self._data = Image.new('RGB', (width * SUPERSAMPLE, height * SUPERSAMPLE), 'white')
        self._draw = ImageDraw.Draw(self._data)
        self.image: Image.Image | None = None

    # -- the data layer (supersampled) --------------------------------------------------------
    def grid(self, panel: Panel, xticks: np.ndarray, yticks: np.ndarray) -> None:
        s, w = SUPERSAMPLE, max(1, round(0.8 * PT * SUPERSAMPLE))
        for x in xticks:
            u = panel.px([x], [panel.ylim[0]], s)[0, 0]
            self._draw.line([(u, panel.top * s), (u, panel.bottom * s)], GRID, w)
        for y in yticks:
            v = panel.px([panel.xlim[0]], [y], s)[0, 1]
            self._draw.line([(panel.left * s, v), (panel.right * s, v)], GRID, w)

    def hline(self, panel: Panel, y: float, colour: Colour, width_pt: float) -> None:
        if panel.ylim[0] < y < panel.ylim[1]:
            v = panel.px([panel.xlim[0]], [y], SUPERSAMPLE)[0, 1]
            self._draw.line([(panel.left * SUPERSAMPLE, v), (panel.right * SUPERSAMPLE, v)],
                            colour, max(1, round(width_pt * PT * SUPERSAMPLE)))

    def band(self, panel: Panel, x: np.ndarray, lo: np.ndarray, hi: np.ndarray,
             colour: Colour, alpha: float) -> None:
        """The region between lo and hi over each run where both are finite, in ``colour`` at
        ``alpha`` over the white background. Draw it first: the grid and the lines then go
        over it, as matplotlib stacks a fill under grid lines and lines."""
        fill = tuple(round(255 - alpha * (255 - c)) for c in colour)
        for run in _runs(np.isfinite(lo) & np.isfinite(hi)):
            upper = panel.px(x[run], hi[run], SUPERSAMPLE)
            lower = panel.px(x[run], lo[run], SUPERSAMPLE)[::-1]
            self._draw.polygon(np.concatenate([upper, lower]).ravel().tolist(), fill=fill)

    def line(self, panel: Panel, x: np.ndarray, y: np.ndarray, colour: Colour,
             width_pt: float = 1.5, dashes_pt: tuple[float, float] | None = None) -> None:
        """A polyline through the finite points (a gap at each NaN); dashed with (on, off)
        lengths [pt] if given (matplotlib's '--' is (3.7, 1.6) line widths)."""
        s = SUPERSAMPLE
        width = max(1, round(width_pt * PT * s))
        for run in _runs(np.isfinite(y)):
            p = panel.px(x[run], y[run], s)
            if dashes_pt is None:
                self._draw.line(p.ravel().tolist(), colour, width, joint='curve')
                continue
            on, off = (d * PT * s for d in dashes_pt)
            arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
            fine = np.arange(0.0, arc[-1], 0.5)               # every half pixel along the line
            q = np.column_stack([np.interp(fine, arc, p[:, 0]), np.interp(fine, arc, p[:, 1])])
            for dash in _runs(np.mod(fine, on + off) < on):
                if dash.stop - dash.start > 1:
                    self._draw.line(q[dash].ravel().tolist(), colour, width, joint='curve')

    def finish(self) -> None:
        """Reduce the data layer to the final size (box filter): the annotation layer next."""
        self.image = self._data.reduce(SUPERSAMPLE)
        self._ann = ImageDraw.Draw(self.image)

    # -- annotations (final size) -------------------------------------------------------------
    def frame(self, panel: Panel, xticks: np.ndarray, yticks: np.ndarray,
              xlabels: list[str] | None, ylabels: list[str]) -> None:
        """The box, outward tick marks (3.5 pt) and the tick labels (10 pt; x labels only if
        given: panels sharing the x axis label the bottom one)."""
        d, k = self._ann, 3.5 * PT
        d.rectangle([panel.left, panel.top, panel.right, panel.bottom], outline='black')
        f = font(10)
        for x, text in zip(xticks, xlabels or [''] * len(xticks)):
            u = panel.px([x], [panel.ylim[0]])[0, 0]
            d.line([(u, panel.bottom), (u, panel.bottom + k)], 'black')
            if text:
                d.text((u, panel.bottom + k + 3.5 * PT), text, 'black', f, anchor='mt')
        for y, text in zip(yticks, ylabels):
            v = panel.px([panel.xlim[0]], [y])[0, 1]
            d.line([(panel.left - k, v), (panel.left, v)], 'black')
            d.text((panel.left - k - 3.5 * PT, v), text, 'black', f, anchor='rm')

    def text(self, xy: tuple[float, float], text: str, size_pt: float,
             anchor: str = 'ms') -> None:
        self._ann.text(xy, text, 'black', font(size_pt), anchor=anchor)

    def vertical_text(self, xy: tuple[float, float], text: str, size_pt: float) -> None:
        """Text turned 90 degrees counter-clockwise, centred on xy."""
        f = font(size_pt)
        left, top, right, bottom = (round(v) for v in f.getbbox(text))
        strip = Image.new('L', (right - left + 2, bottom - top + 2), 0)
        ImageDraw.Draw(strip).text((1 - left, 1 - top), text, 255, f)
        strip = strip.rotate(90, expand=True)
        assert self.image is not None
        self.image.paste((0, 0, 0), (round(xy[0] - strip.width / 2),
                                     round(xy[1] - strip.height / 2)), strip)

    def legend(self, panel: Panel, entries: list[tuple[str, Colour, Key]],
               avoid: list[np.ndarray]) -> None:
        """A framed legend in the panel corner with the fewest of the ``avoid`` pixel points
        ((k, 2) arrays, final size) under it (matplotlib's 'best', on the four corners).
        entries: (label, colour, Key)."""
        f, pad, sample = font(8), 0.4 * 8 * PT, 2.0 * 8 * PT
        rows = [f.getbbox(label) for label, _, _ in entries]
        height = max(b[3] - b[1] for b in rows) + 4
        w = pad * 3 + sample + max(b[2] - b[0] for b in rows)
        h = pad * 2 + height * len(entries)
        inset = 0.5 * 8 * PT
        corners = [(panel.right - inset - w, panel.top + inset),
                   (panel.left + inset, panel.top + inset),
                   (panel.left + inset, panel.bottom - inset - h),
                   (panel.right - inset - w, panel.bottom - inset - h)]
        pts = np.concatenate(avoid) if avoid else np.zeros((0, 2))

        def covered(c: tuple[float, float]) -> int:
            inside = ((pts[:, 0] >= c[0]) & (pts[:, 0] <= c[0] + w)
                      & (pts[:, 1] >= c[1]) & (pts[:, 1] <= c[1] + h))
            return int(inside.sum())
        x0, y0 = min(corners, key=covered)         # the first of equally good corners
        d = self._ann
        d.rectangle([x0, y0, x0 + w, y0 + h], fill='white', outline=(204, 204, 204))
        for i, (label, colour, style) in enumerate(entries):
            v = y0 + pad + height * (i + 0.5)
            a, b = x0 + pad, x0 + pad + sample
            if style is Key.PATCH:
                fill = tuple(round(255 - 0.25 * (255 - c)) for c in colour)
                d.rectangle([a, v - 0.35 * height, b, v + 0.35 * height], fill=fill)
            elif style is Key.DASHED:
                on, off = (x * PT for x in DASHED)
                for s in np.arange(a, b, on + off):
                    d.line([(s, v), (min(s + on, b), v)], colour, 2)
            else:
                d.line([(a, v), (b, v)], colour, 2)
            d.text((b + pad, v), label, 'black', f, anchor='lm')
