"""overlay.png, drawn with Pillow (comparison/plots.py, raster_axes.py), read back pixel by pixel:
the axes boxes are found from the image's own black frames, and each trace must sit where the
documented layout puts it (the data range plus a 5 % margin fills the box), with gaps where the
data has none, the reference dashed, the band between mean -+ std. Ticks against Heckbert's rule
worked by hand."""
import numpy as np
import pytest
from PIL import Image

from fourbar_rig.comparison.plots import HEIGHT, MEASURED, SIMULATED, WIDTH, overlay_image
from fourbar_rig.comparison.raster_axes import data_limits, nice_ticks, tick_labels

GRID = np.arange(360.0)


def report(mean, std=None, ref=None, quantity='strain'):
    """A minimal report dict as build_report writes it (JSON nulls as None), both links alike."""
    def listed(a):
        return None if a is None else [None if not np.isfinite(v) else float(v) for v in a]
    trace = {'mean': listed(mean), 'std': listed(std if std is not None else 0 * mean),
             'reference': listed(ref)}
    scored = mean is not None and np.isfinite(mean).any()
    return {'quantity': quantity, 'unit': '1', 'measured': '/data/rig.csv',
            'reference': 'model steel_342rpm' if ref is not None else None,
            'measured_rpm': 342.0 if scored else None,
            'revolutions': {'per_link': {'coupler': 10, 'rocker': 10}},
            'average': {link: {'iso_rating': 0.9, 'iso_grade': 'excellent',
                               'sprague_geers_m': 0.05, 'sprague_geers_p': 0.001}
                        for link in ('coupler', 'rocker')} if scored else None,
            'traces': {'angle_deg': GRID.tolist(), 'coupler': trace, 'rocker': trace}}


def pixels(img):
    assert img.size == (WIDTH, HEIGHT) and img.mode == 'RGB'
    return np.asarray(img, dtype=int)


def near(a, colour, tol=40):
    return np.abs(a - np.array(colour)).sum(axis=-1) < tol


def boxes(a):
    """(top, bottom, left, right) of each axes frame: the rows that are black over most of the
    width, paired top and bottom."""
    black = (a.sum(axis=-1) < 100)
    rows = np.flatnonzero(black.sum(axis=1) > 0.6 * WIDTH)
    cols = np.flatnonzero(black.sum(axis=0) > 0.6 * HEIGHT / 2)
    assert rows.size == 4, rows
    return [(rows[0], rows[1], cols[0], cols[-1]), (rows[2], rows[3], cols[0], cols[-1])]


def rows_of(mask, box, margin=3):
    """Per plot column inside the box: the rows where mask holds (list of arrays)."""
    top, bottom, left, right = box
    inner = mask[top + 1:bottom, left + margin:right - margin + 1]
    return [np.flatnonzero(inner[:, j]) + top + 1 for j in range(inner.shape[1])]


def test_ticks_follow_the_nice_number_rule_worked_by_hand():
    # 224.7 / 8 = 28 -> 10^1; steps 10, 20, 25 give 23, 11, 9 ticks; 50 gives 4
    assert nice_ticks(-93.2, 131.5).tolist() == [-50.0, 0.0, 50.0, 100.0]
    # 360 / 8 = 45 -> 10^1; 10, 20, 25 give 37, 19, 15 ticks; 50 gives 0..350, 8
    assert nice_ticks(0.0, 360.0).tolist() == [50.0 * k for k in range(8)]
    assert nice_ticks(0.0, 1.0, max_ticks=5).tolist() == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert tick_labels(np.array([-50.0, 0.0, 50.0])) == ['\u221250', '0', '50']
    assert tick_labels(np.array([-0.25, 0.0, 0.25])) == ['\u22120.25', '0.00', '0.25']
    assert tick_labels(np.array([0.0, 2e-3, 4e-3])) == ['0.000', '0.002', '0.004']
    with pytest.raises(ValueError):
        nice_ticks(1.0, 1.0)


def test_limits_are_the_data_range_with_a_five_percent_margin():
    assert data_limits(np.array([0.0, np.nan, 10.0])) == (-0.5, 10.5)
    assert data_limits(np.array([2.0])) == (1.9, 2.1)
    assert data_limits(None, np.array([np.nan])) == (-1.0, 1.0)


def test_the_measured_trace_fills_its_box_to_the_five_percent_margin():
    mean = 100e-6 * np.sin(np.radians(GRID))
    a = pixels(overlay_image(report(mean)))
    for box in boxes(a):
        top, bottom = box[0], box[1]
        hits = rows_of(near(a, MEASURED), box)
        assert all(r.size for r in hits)                    # a solid line: every column
        highest = min(r.min() for r in hits)
        lowest = max(r.max() for r in hits)
        inset = (bottom - top) * 0.05 / 1.1                  # 5 % of the range on each side
        assert abs(highest - (top + inset)) <= 2.5 and abs(lowest - (bottom - inset)) <= 2.5
        j = np.mean(np.flatnonzero([r.min() == highest for r in hits]))  # the peak's columns
        assert abs((j + 3) / (box[3] - box[2]) * 360.0 - 90.0) < 3.0    # centred on 90 deg


def test_a_gap_in_the_data_is_a_gap_in_the_line_and_the_reference_is_dashed():
    mean = 100e-6 * np.sin(np.radians(GRID))
    mean[100:140] = np.nan
    ref = 40e-6 * np.sin(np.radians(GRID)) + 300e-6       # well above the measured trace
    a = pixels(overlay_image(report(mean, ref=ref)))
    for box in boxes(a)[:1]:
        left, right = box[2], box[3]
        deg = (np.arange(left + 3, right - 2) - left) / (right - left) * 360.0
        blue = np.array([r.size > 0 for r in rows_of(near(a, MEASURED), box)])
        red = np.array([r.size > 0 for r in rows_of(near(a, SIMULATED), box)])
        gap, solid = (deg > 102) & (deg < 138), (deg < 95) | (deg > 145)
        legend_free = deg < 200                              # the legend sits top right
        assert not blue[gap].any() and blue[solid].all()
        # dashes of 3.7 on, 1.6 off line widths: ~70 % of the columns show red
        assert 0.5 < red[legend_free].mean() < 0.9


def test_the_band_lies_between_mean_minus_and_plus_std():
    mean = 100e-6 * np.sin(np.radians(GRID))
    a = pixels(overlay_image(report(mean, std=np.full(360, 20e-6))))
    band = near(a, tuple(round(255 - 0.25 * (255 - c)) for c in MEASURED), tol=12)
    top, bottom = boxes(a)[1][:2]
    per_unit = (bottom - top) / (1.1 * 240e-6)              # range -120..120 ue plus margins
    heights = [r.max() - r.min() + 1 for r in rows_of(band, boxes(a)[1], margin=20) if r.size]
    # 40 ue of band, minus the ~2 px line over its middle: a column of ~ 40 ue of pixels
    assert len(heights) > 600 and np.median(heights) == pytest.approx(40e-6 * per_unit, abs=3)


def test_nothing_scored_draws_empty_boxes():
    a = pixels(overlay_image(report(np.full(360, np.nan))))
    assert len(boxes(a)) == 2
    assert not near(a, MEASURED).any() and not near(a, SIMULATED).any()


def test_the_png_reads_back(tmp_path):
    from fourbar_rig.comparison.report import save_png
    img = overlay_image(report(100e-6 * np.sin(np.radians(GRID))))
    save_png(img, str(tmp_path / 'o.png'))
    with Image.open(tmp_path / 'o.png') as back:
        assert back.format == 'PNG' and np.array_equal(np.asarray(back), np.asarray(img))
