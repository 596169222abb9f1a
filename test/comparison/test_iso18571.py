"""ISO/TS 18571 as the standard's reference implementation scores it: its published examples,
cases whose scores follow by hand, an independent DTW with the reference's tie order, bad input.

Published values: README of TU Graz / OpenVT ``objective_rating_metrics`` (the ISO/TS 18571
reference implementation): time_ = np.arange(0, 0.150, 0.0001) (10 kHz, 1500 samples),
reference sin(20 t), comparison 1.3 sin(20 t) -> R 0.713 (Z 0.478, EP 1, EM 0.760, ES 0.85 from
the same package); example 2, the same sine on time bases 0.01 s apart, cut to the common span,
-> R 0.815. The standard's Annex C signals are not public, so they are not here.
"""

import math

import numpy as np
import pytest

from fourbar_rig.comparison.dtw import banded_dtw, standard_radius
from fourbar_rig.comparison.iso18571 import STANDARD_BAND, DtwBand, iso_rating, phase_shift
from fourbar_rig.errors import MetricsError


def published_example_1():
    time_ = np.arange(0, 0.150, 0.0001)
    return np.sin(time_ * 20) * 1.3 + 0.00, np.sin(time_ * 20)     # comparison, reference


def test_published_example_1_scores_every_printed_digit():
    comp, ref = published_example_1()
    assert ref.size == 1500
    r = iso_rating(comp, ref)
    assert round(r.corridor, 3) == 0.478
    assert r.phase == 1.0 and r.shift_samples == 0
    assert round(r.magnitude, 3) == 0.760
    assert round(r.slope, 3) == 0.850
    assert round(r.overall, 3) == 0.713
    assert r.dtw_radius == 149 and r.n_overlap == 1500        # ceil(0.1 * 1500) - 1


def test_published_example_2_cut_to_the_common_time_span():
    time_ = np.arange(0, 0.150, 0.0001)
    ref = np.vstack((time_ + 0.02, np.sin(time_ * 20))).T
    comp = np.vstack((time_ + 0.03, np.sin(time_ * 20))).T
    start, end = max(ref[0, 0], comp[0, 0]), min(ref[-1, 0], comp[-1, 0])
    ref_cut = ref[(ref[:, 0] >= start) & (ref[:, 0] <= end), 1]
    comp_cut = comp[(comp[:, 0] >= start) & (comp[:, 0] <= end), 1]
    r = iso_rating(comp_cut, ref_cut)
    assert round(r.overall, 3) == 0.815
    # comp_cut[i] = sin(20 t_i), ref_cut[i] = sin(20 (t_i + 0.01)): C[i + 100] = T[i]
    assert r.shift_samples == 100
    assert r.phase == pytest.approx(1 - 100 / (0.2 * ref_cut.size), rel=1e-12)
    assert r.dtw_radius == math.ceil(0.1 * (ref_cut.size - 100)) - 1


# hand-derivable cases on a rectangular pulse t in {0, 1}: the diagonal is the only optimal
# warping path, so the magnitude error is the unwarped one -----------------------------------

N, LO, HI = 400, 100, 300                                # pulse high on [LO, HI)


def rect():
    t = np.zeros(N)
    t[LO:HI] = 1.0
    return t


def corridor_by_hand(dev, tmax):
    inner, outer = 0.05 * tmax, 0.5 * tmax
    return float(np.mean([1.0 if d <= inner else 0.0 if d >= outer
                          else ((outer - d) / (outer - inner)) ** 2 for d in dev]))


def test_identical_traces_score_one():
    t = rect()
    r = iso_rating(t, t)
    assert (r.corridor, r.phase, r.magnitude, r.slope, r.overall) == (1.0, 1.0, 1.0, 1.0, 1.0)
    assert r.grade == 'excellent' and r.shift_samples == 0


@pytest.mark.parametrize('amp', [0.7, 0.96, 1.3])
def test_pure_scaling(amp):
    t = rect()
    r = iso_rating(amp * t, t)
    e = abs(amp - 1.0)
    # high samples deviate by e, low ones by 0; warping cannot pair values more cheaply
    z = ((HI - LO) * (1.0 if e <= 0.05 else ((0.5 - e) / 0.45) ** 2) + (N - HI + LO)) / N
    assert r.corridor == pytest.approx(z, rel=1e-12)
    assert r.shift_samples == 0 and r.phase == 1.0
    assert r.magnitude_error == pytest.approx(e, rel=1e-12)
    assert r.magnitude == pytest.approx(max(0.0, 1 - e / 0.5), rel=1e-12)
    assert r.slope == pytest.approx(1 - e / 2.0, rel=1e-12)   # the derivative scales too
    assert r.overall == pytest.approx(0.4 * z + 0.2 + 0.2 * max(0.0, 1 - e / 0.5)
                                      + 0.2 * (1 - e / 2.0), rel=1e-12)


@pytest.mark.parametrize('offset', [0.02, 0.1, -0.2])
def test_constant_offset(offset):
    t = rect()
    r = iso_rating(t + offset, t)
    b = abs(offset)
    z = 1.0 if b <= 0.05 else ((0.5 - b) / 0.45) ** 2
    assert r.corridor == pytest.approx(z, rel=1e-12)
    assert r.shift_samples == 0 and r.phase == 1.0            # correlation ignores an offset
    # every pairing costs >= b**2 and the path has >= N cells: the diagonal, sum|c-t| = N b
    assert r.magnitude_error == pytest.approx(N * b / (HI - LO), rel=1e-9)
    assert r.magnitude == pytest.approx(max(0.0, 1 - N * b / (HI - LO) / 0.5), abs=1e-9)
    assert r.slope == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize('k', [-23, -1, 4, 40, 79])
def test_pure_shift_by_k_samples(k):
    """c[i] = f(i - k): after the phase correction the overlap is exact, EM = ES = 1."""
    i = np.arange(500.0)

    def f(x):
        return np.exp(-((x - 240.0) / 30.0) ** 2)

    t, c = f(i), f(i - k)
    r = iso_rating(c, t)
    assert r.shift_samples == k
    assert r.phase == pytest.approx(1 - abs(k) / (0.2 * 500), rel=1e-12)
    assert r.magnitude == 1.0 and r.slope == 1.0
    z = corridor_by_hand(np.abs(c - t), 1.0)
    assert r.corridor == pytest.approx(z, rel=1e-12)
    assert r.n_overlap == 500 - abs(k)
    assert r.dtw_radius == math.ceil(0.1 * (500 - abs(k))) - 1


def test_equal_correlation_either_way_takes_the_left_shift():
    """rho(d) = rho(-d) by symmetry: the standard's minimum shift, then rho_L (d > 0) first."""
    i = np.arange(401.0)

    def p(x):
        return np.exp(-((x - 200.0) / 8.0) ** 2)

    t = p(i)
    c = p(i - 30) + p(i + 30)                          # mirror-symmetric about the centre
    d, rho = phase_shift(c, t)
    assert d == 30
    assert rho == pytest.approx(phase_shift(c[::-1], t[::-1])[1], rel=1e-12)


# the DTW against an independent full-matrix implementation with the reference's tie order ---

def dtwalign_like_sums(c, t, radius, order=((-1, 0), (0, -1), (-1, -1))):
    """Full accumulated-cost matrix in the band |i - j| <= radius, then dtwalign's backtrack:
    from (n-1, n-1) to the first of the predecessors (in ``order``) with the least D."""
    n = len(c)
    big = math.inf
    acc = [[big] * n for _ in range(n)]
    for i in range(n):
        for j in range(max(0, i - radius), min(n, i + radius + 1)):
            x = (c[i] - t[j]) * (c[i] - t[j])
            if i == j == 0:
                acc[i][j] = x
                continue
            cands = [acc[i + di][j + dj] if i + di >= 0 and j + dj >= 0 else big
                     for di, dj in order]
            acc[i][j] = min(cands) + x
    i = j = n - 1
    path = [(i, j)]
    while i or j:
        cands = [acc[i + di][j + dj] if i + di >= 0 and j + dj >= 0 else big
                 for di, dj in order]
        k = cands.index(min(cands))
        i, j = i + order[k][0], j + order[k][1]
        path.append((i, j))
    return (acc[n - 1][n - 1], sum(abs(c[a] - t[b]) for a, b in path),
            sum(abs(t[b]) for _, b in path))


@pytest.mark.parametrize('n,radius,seed', [(1, 0, 0), (2, 1, 1), (40, 3, 2), (60, 5, 3),
                                           (90, 8, 4), (57, 56, 5), (120, 11, 6)])
def test_dtw_ties_fall_as_in_the_reference_implementation(n, radius, seed):
    """Small integers make many equal-cost paths; the sums along them differ."""
    rng = np.random.default_rng(seed)
    c = rng.integers(0, 3, n).astype(float)
    t = rng.integers(0, 3, n).astype(float)
    res = banded_dtw(c, t, radius)
    cost, err, ref = dtwalign_like_sums(c.tolist(), t.tolist(), radius)
    assert (res.cost, res.abs_error, res.reference_abs) == (cost, err, ref)


@pytest.mark.parametrize('n,radius,seed', [(301, 29, 7), (256, 255, 8), (203, 1, 9)])
def test_dtw_equals_the_full_matrix_on_long_diagonals(n, radius, seed):
    """Real-valued and tied data on diagonals long enough for the kernel's vector loop and its
    remainder, a full-matrix band and the narrowest nontrivial one.  The accumulated cost is
    the same recursion (equal to the bit); the path sums are added in the opposite order
    (the reference sums its backtracked path), so they agree to round-off: another path
    would differ by a whole term."""
    rng = np.random.default_rng(seed)
    c, t = rng.standard_normal(n), rng.standard_normal(n)
    c[::3] = np.round(c[::3])
    t[::3] = np.round(t[::3])
    res = banded_dtw(c, t, radius)
    cost, err, ref = dtwalign_like_sums(c.tolist(), t.tolist(), radius)
    assert res.cost == cost
    assert (res.abs_error, res.reference_abs) == pytest.approx((err, ref), rel=1e-13, abs=0)


def test_the_tie_order_matters_for_the_sums():
    """With the diagonal preferred the same data take other paths: the test above has teeth."""
    rng = np.random.default_rng(11)
    differ = 0
    for _ in range(20):
        c = rng.integers(0, 3, 60).astype(float).tolist()
        t = rng.integers(0, 3, 60).astype(float).tolist()
        a = dtwalign_like_sums(c, t, 6)
        b = dtwalign_like_sums(c, t, 6, order=((-1, -1), (-1, 0), (0, -1)))
        differ += a[1:] != b[1:]
    assert differ > 0


def test_standard_band_radius():
    assert [standard_radius(n) for n in (1, 9, 10, 11, 1500, 1300, 10000)] == \
        [0, 0, 0, 1, 149, 129, 999]


def test_dtw_band_specifications():
    assert DtwBand.parse('standard') == STANDARD_BAND == DtwBand.parse('0.1')
    assert DtwBand.parse('10%') == STANDARD_BAND
    assert DtwBand.parse('25%').radius(400) == 99
    assert DtwBand.parse('36') == DtwBand(fraction=None, samples=36)
    assert DtwBand.parse('36').radius(400) == 36
    assert STANDARD_BAND.describe() == 'standard (10 % of the length)'
    assert DtwBand.parse('7').describe() == '7 samples'
    assert DtwBand.parse('0').radius(400) == 0                  # the identity path
    for bad in ('-3', '1.5', 'wide', '0%', '-0.1'):
        with pytest.raises(MetricsError, match='DTW band'):
            DtwBand.parse(bad)


def test_a_wider_band_never_costs_more():
    comp, ref = published_example_1()
    narrow = iso_rating(comp, ref, dtw_band=DtwBand(fraction=None, samples=10))
    standard = iso_rating(comp, ref)
    assert narrow.dtw_radius == 10
    assert standard.magnitude_error < narrow.magnitude_error      # the 0.447 vs 0.760


# bad input: one MetricsError naming the trace, never a traceback or NaN ----------------------

def test_bad_input_names_the_trace():
    t = rect()
    cases = [((t[:10], t[:10]), 'comparison trace has 10 samples'),
             ((t, t[:10]), 'reference trace has 10 samples'),
             ((np.where(np.arange(N) == 7, np.nan, t), t), 'comparison trace has 1 NaN or inf'),
             ((t, np.where(np.arange(N) == 9, np.inf, t)), 'reference trace has 1 NaN or inf'
                                                            r'.*index 9'),
             ((t, t[:-1]), 'comparison trace has 400 samples, the reference 399'),
             ((t, np.full(N, 2.0)), 'reference trace is constant'),
             ((t.reshape(20, 20), t.reshape(20, 20)), 'comparison trace must be 1-D')]
    for args, words in cases:
        with pytest.raises(MetricsError, match=words):
            iso_rating(*args)


def test_a_constant_comparison_trace_has_a_documented_finite_score():
    t = rect()
    r = iso_rating(np.full(N, 0.5), t)
    assert r.shift_samples == 0 and r.phase == 1.0      # no correlation at any shift: d = 0
    values = (r.corridor, r.magnitude, r.slope, r.overall)
    assert all(math.isfinite(v) and 0.0 <= v <= 1.0 for v in values)
    assert r.slope == 0.5                              # eps_slope = sum|0 - t'| / sum|t'| = 1
