"""Banded dynamic time warping (DTW) in linear memory, for the ISO/TS 18571 magnitude score.

The DTW of a comparison signal c (n,) against a reference t (n,) is the monotone path of grid
cells (i, j) from (0, 0) to (n-1, n-1), steps (1, 0), (0, 1) or (1, 1), that minimises the sum of
the local costs (c_i - t_j)**2 (squared difference, as the public ISO/TS 18571 implementations
use), restricted to the Sakoe-Chiba band |i - j| <= r (Sakoe & Chiba 1978, "Dynamic programming
algorithm optimization for spoken word recognition", IEEE Trans. ASSP 26(1):43-49).

ISO/TS 18571:2014 (clause 6.3) then needs only two sums along that path, sum |c_i - t_j| and
sum |t_j|; they are carried forward through the recursion, so no path is stored: memory is
O(n * w) for the precomputed band increments (w = 2r + 1) and O(w) for the recursion.

Speed without a compiled kernel: the cells of a row are coupled only through horizontal steps,
D[i, j] = S_i[j] + min_{k <= j} (A[k] - S_i[k-1]), with A[k] = min(D[i-1, k-1], D[i-1, k]) and
S_i the running sum of row i's costs, so a row is a prefix minimum. The n rows are cut into K
segments of B rows: (1) every segment's min-plus transfer matrix (cost from each cell of its
entry row to each cell of its exit row) is computed for all K segments at once, (2) the K
matrices are chained to find where the optimal path crosses each segment boundary, (3) one
forward pass, again over all segments at once, carries the two sums from each known entry
cell to its known exit cell. Python loops run over B rows and K segments (about 2 sqrt(n)), not
over n. Exactness holds because any optimal path restricted to a segment is an optimal path
between its crossing cells; with ties any one optimal path is reported.
"""

from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from fourbar_rig.errors import MetricsError

__all__ = ['DtwResult', 'banded_dtw']

_TRANSFER_MAX_WIDTH = 48   # above this band width w the w**2 transfer work exceeds the row loop


@dataclass(frozen=True)
class DtwResult:
    """Sums along the optimal banded warping path.

    cost : float  sum of (c_i - t_j)**2 [signal unit**2]
    abs_error : float  sum of |c_i - t_j| [signal unit]
    reference_abs : float  sum of |t_j| [signal unit]
    path_length : int  number of cells on the path, n <= path_length <= 2n - 1
    """

    cost: float
    abs_error: float
    reference_abs: float
    path_length: int


def _band_increments(c, t, r):
    """Per-cell increments (n, 3, w): (c_i - t_j)**2, |c_i - t_j|, |t_j|; 0 off the grid.

    Band coordinates: column u of row i is the cell j = i + u - r.
    """
    n, w = c.size, 2 * r + 1
    padded = np.concatenate([np.zeros(r), t, np.zeros(r)])
    window = sliding_window_view(padded, w)            # window[i, u] = t[i + u - r]
    inc = np.empty((n, 3, w))
    np.subtract(c[:, None], window, out=inc[:, 1])
    np.square(inc[:, 1], out=inc[:, 0])
    np.abs(inc[:, 1], out=inc[:, 1])
    np.abs(window, out=inc[:, 2])
    edge = np.arange(min(r, n))                        # rows with cells j < 0 or j > n - 1
    u = np.arange(w)
    inc[edge] *= (u >= r - edge[:, None])[:, None, :]
    tail = np.arange(max(n - r, 0), n)
    inc[tail] *= (u <= n - 1 - tail[:, None] + r)[:, None, :]
    return inc


def _segmentation(n, w):
    """Rows per segment B and segment count K, K * B >= n."""
    if w > _TRANSFER_MAX_WIDTH or n < 64:
        return n, 1
    rows = max(8, int(np.ceil(np.sqrt(2.0 * n))))
    return rows, -(-n // rows)


def _crossings(run0, run, r, rows, segs, last_step):
    """Phases (1) and (2): entry and exit band column of the optimal path in every segment.

    run0, run : (rows, segs, w) exclusive and inclusive running sums of the row costs.
    """
    w = run.shape[2]
    inf = np.inf
    # x[v, k, u]: cost from entry column u of segment k to column v of its current row
    x = np.full((w + 1, segs, w), inf)
    x[np.arange(w), :, np.arange(w)] = 0.0
    a = np.empty((w, segs, w))
    last = None
    for s in range(rows):
        np.minimum(x[:-1], x[1:], out=a)               # diagonal or vertical predecessor
        a -= run0[s].T[:, :, None]
        if s == 0:
            a[:r, 0, :] = inf                          # row 0 is entered at (0, 0) only
        for v in range(1, w):                          # prefix minimum = horizontal steps
            np.minimum(a[v - 1], a[v], out=a[v])
        np.add(a, run[s].T[:, :, None], out=x[:w])
        if s == last_step:
            last = x[:w, segs - 1, :].T.copy()
    cols = np.arange(w)
    best = np.full(w, inf)
    best[r] = 0.0                                      # virtual cell (-1, -1)
    choice = np.empty((segs, w), dtype=np.intp)
    for k in range(segs):
        transfer = last if k == segs - 1 else x[:w, k, :].T
        cand = best[:, None] + transfer
        choice[k] = np.argmin(cand, axis=0)
        best = cand[choice[k], cols]
    entry = np.empty(segs, dtype=np.intp)
    exit_ = np.empty(segs, dtype=np.intp)
    v = r
    for k in range(segs - 1, -1, -1):
        exit_[k] = v
        v = choice[k, v]
        entry[k] = v
    return entry, exit_


def banded_dtw(comparison, reference, radius):
    """Exact DTW of comparison against reference in the Sakoe-Chiba band |i - j| <= radius.

    Parameters
    ----------
    comparison, reference : array_like (n,)  signals on the same uniform grid [any one unit]
    radius : int  band half-width [samples], >= 0; radius 0 is the identity path

    Returns
    -------
    DtwResult  the cost and the sums along the optimal path (see the module docstring).
    Time O(n * w) element operations (O(n * w**2) for w <= 48) in O(sqrt(n)) Python steps,
    memory O(n * w), w = 2 * min(radius, n - 1) + 1.
    """
    c = np.asarray(comparison, dtype=float)
    t = np.asarray(reference, dtype=float)
    if c.ndim != 1 or c.shape != t.shape or c.size == 0:
        raise MetricsError(f'DTW needs two 1-D signals of one length >= 1, got shapes '
                           f'{c.shape} and {t.shape}')
    if not (np.all(np.isfinite(c)) and np.all(np.isfinite(t))):
        raise MetricsError('DTW signals must be finite (no NaN or inf)')
    if int(radius) != radius or radius < 0:
        raise MetricsError(f'DTW radius must be an integer >= 0 samples, got {radius!r}')
    n = c.size
    r = min(int(radius), n - 1)
    w = 2 * r + 1
    rows, segs = _segmentation(n, w)
    inc = _band_increments(c, t, r)
    run = np.zeros((segs * rows, 4, w))                # inclusive running sums along the row
    np.cumsum(inc, axis=2, out=run[:n])
    run0 = np.zeros_like(run)                          # exclusive running sums
    np.subtract(run[:n], inc, out=run0[:n])
    del inc
    run = run.reshape(segs, rows, 4, w).transpose(1, 0, 2, 3)     # (rows, segs, 4, w) views
    run0 = run0.reshape(segs, rows, 4, w).transpose(1, 0, 2, 3)
    last_step = n - 1 - (segs - 1) * rows
    if segs > 1:
        entry, exit_ = _crossings(run0[:, :, 0], run[:, :, 0], r, rows, segs, last_step)
    else:
        entry, exit_ = np.array([r]), np.array([r])
    # phase (3): y[k, q, u] with q = cost, sum |c - t|, sum |t|, cell count
    y = np.zeros((segs, 4, w + 1))
    y[:, 0, :] = np.inf
    y[np.arange(segs), 0, entry] = 0.0
    cols = np.arange(w)
    last = None
    for s in range(rows):
        diagonal = y[:, 0, :-1] <= y[:, 0, 1:]
        p = np.where(diagonal[:, None, :], y[:, :, :-1], y[:, :, 1:])
        p -= run0[s]
        if s == 0:
            p[0, 0, :r] = np.inf
        key = p[:, 0]
        low = np.minimum.accumulate(key, axis=1)
        start = np.maximum.accumulate(cols * (key == low), axis=1)   # where the run began
        gathered = np.take_along_axis(p, np.broadcast_to(start[:, None, :], p.shape), axis=2)
        np.add(gathered, run[s], out=y[:, :, :w])
        if s == last_step:
            last = y[segs - 1, :, :w].copy()
    final = y[:, :, :w].copy()
    final[segs - 1] = last
    total = final[np.arange(segs), :, exit_].sum(axis=0)
    return DtwResult(cost=float(total[0]), abs_error=float(total[1]),
                     reference_abs=float(total[2]), path_length=int(round(total[3])))
