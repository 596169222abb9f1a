"""Banded dynamic time warping (DTW) for the ISO/TS 18571 magnitude score, in O(band) memory.

The DTW of a comparison signal c (n,) against a reference t (n,) is the monotone path of grid
cells (i, j) from (0, 0) to (n-1, n-1), steps (1, 0), (0, 1) or (1, 1), that minimises the sum
of the local costs (c_i - t_j)**2, restricted to the Sakoe-Chiba band |i - j| <= r (Sakoe &
Chiba 1978, "Dynamic programming algorithm optimization for spoken word recognition", IEEE
Trans. ASSP 26(1):43-49):

    D[0, 0] = (c_0 - t_0)**2,  D[i, j] = (c_i - t_j)**2 + min(D[i-1, j], D[i, j-1], D[i-1, j-1])

(D = inf off the band). ISO/TS 18571 (clause 6.3) needs only two sums along the path,
sum |c_i - t_j| and sum |t_j|.

Which path on ties: the one the public reference implementation takes (TU Graz / OpenVT
``objective_rating_metrics``, which runs ``dtwalign.dtw_low`` with the step patterns in the
order (-1, 0), (0, -1), (-1, -1) and backtracks from (n-1, n-1) to the first minimum of D over
the predecessors in that order). Backtracking so picks, at every cell, predecessor
p(i, j) = the first of (i-1, j), (i, j-1), (i-1, j-1) with the least D (ties: vertical, then
horizontal, then diagonal), and the path is the chain of p from (n-1, n-1). The same choice
made forward, carrying (D, sum |c - t|, sum |t|) from p(i, j) to (i, j), gives the sums of that
very path without storing it: memory O(r), two band rows. The comparisons are on the same
floating-point D values as dtwalign's (min then add equals add then min, rounding being
monotone), so even exact ties fall the same way.

Means: a compiled kernel in C (``dtw_kernel.c`` beside this module, built at installation;
the recursion above, nothing else). It sweeps the band by anti-diagonals i + j = k, whose cells
depend only on the two diagonals before, so the loop over a diagonal's cells is branch-free
(selects) and vectorised (on x86-64 also built for AVX2, chosen at load time). Each cell does
the row-wise recursion's operations in its order: the same sums to the bit (3,000 random, tied
and smooth cases against the row-wise kernel it replaced). The row-wise loop branched on every
tie-rule comparison: on noisy signals (random ones: 200 ms for 10,000 samples, radius 999)
mispredicted branches tripled its time, where the sweep takes 47-62 ms on any data, ~2.5 ns a
cell (bench/bench_metrics.py). In NumPy the same anti-diagonal sweep needs ~10 calls a
diagonal: 28-31 ms for a 360-point revolution, 1.5-1.7 s for 10,000 samples. The kernel was a numba
function before; its import and cache load cost a fresh process ~0.5-0.7 s and ~125 MiB, more
than the whole ``fourbar-rig compare`` budget allows, where the C module loads in well under a
millisecond. Memory O(n + r).
"""

import math
from dataclasses import dataclass

import numpy as np

from fourbar_rig.comparison.dtw_kernel import band_sums
from fourbar_rig.errors import MetricsError

__all__ = ['DtwResult', 'banded_dtw', 'standard_radius']


@dataclass(frozen=True)
class DtwResult:
    """Sums along the optimal banded warping path.

    cost : float  sum of (c_i - t_j)**2 [signal unit**2]
    abs_error : float  sum of |c_i - t_j| [signal unit]
    reference_abs : float  sum of |t_j| [signal unit]
    radius : int  band half-width used [samples]
    """

    cost: float
    abs_error: float
    reference_abs: float
    radius: int


def standard_radius(n: int, fraction: float = 0.1) -> int:
    """Band radius of ISO/TS 18571 for n samples: ceil(fraction n) - 1 (>= 0) [samples].

    The standard's window is 10 % of the (phase-corrected) length; the reference
    implementation passes ceil(0.1 n) - 1 to dtwalign's Sakoe-Chiba window |i - j| <= size.
    """
    return max(0, int(math.ceil(fraction * n)) - 1)


def banded_dtw(comparison: np.ndarray, reference: np.ndarray, radius: int) -> DtwResult:
    """Exact DTW of comparison against reference in the Sakoe-Chiba band |i - j| <= radius,
    ties resolved as the module docstring says.

    comparison, reference : (n,) on one uniform grid [one unit]; radius : band half-width
    [samples] >= 0 (0 is the identity path; wider than n - 1 is the full matrix).
    Memory O(radius), time O(n * radius).
    """
    c = np.ascontiguousarray(comparison, dtype=float)
    t = np.ascontiguousarray(reference, dtype=float)
    if c.ndim != 1 or c.shape != t.shape or c.size == 0:
        raise MetricsError(f'DTW needs two 1-D signals of one length >= 1, got shapes '
                           f'{c.shape} and {t.shape}')
    if not (np.all(np.isfinite(c)) and np.all(np.isfinite(t))):
        raise MetricsError('DTW signals must be finite (no NaN or inf)')
    if isinstance(radius, bool) or int(radius) != radius or radius < 0:
        raise MetricsError(f'DTW radius must be an integer >= 0 samples, got {radius!r}')
    r = min(int(radius), c.size - 1)
    cost, err, ref = band_sums(c, t, r)
    return DtwResult(cost=float(cost), abs_error=float(err), reference_abs=float(ref), radius=r)
