"""Element matrices of every instant of a revolution as band diagonals, for the cyclic steady
state.

The model's DOF numbering gives every assembled matrix half-bandwidth HALF_BAND (linkage_fe),
so the matrix at instant t is stored by its 2 HALF_BAND + 1 diagonals, indexed by column as
scipy's DIA format does: D[d, t, j] = A_t[j - (d - HALF_BAND), j] (zero where that row is
outside the instant), built by one bincount over all instants and elements.  Over a sequence
of vectors (T, n) the T matrices are one block-diagonal matrix with the same 2 HALF_BAND + 1
diagonals (the entries crossing instants are the zeros), so a product is one DIA product
(scipy.sparse: a loop in C over contiguous diagonals, no index arrays to read: 30 % less time
than the same numbers as CSR, measured).  The index arrays depend on the mesh and T only, so
the matrices of one revolution (M, C, K) share them (`BandLayout`).
"""

__all__ = ['BandLayout', 'BandRows']

import numpy as np
from scipy.sparse import csr_matrix, dia_matrix

from fourbar_rig.physics.linkage_fe import HALF_BAND, FlexibleFourBar


class BandLayout:
    """Where each element entry of T instants goes among the diagonals D (2 HALF_BAND + 1, T,
    n)."""

    def __init__(self, md: FlexibleFourBar, T: int) -> None:
        hb, n = HALF_BAND, md.n
        i, j = md.dof[:, :, None], md.dof[:, None, :]
        ok = np.broadcast_to((i < n) & (j < n), (md.n_el, 6, 6)).ravel()
        self.size = (2 * hb + 1) * T * n
        slot = np.where(ok, ((j - i + hb) * (T * n) + j).ravel(), self.size)  # fixed DOFs:
        self.idx = (slot[None, :] + n * np.arange(T)[:, None]).ravel()    # a spare row of T n
        self.n, self.T = n, T


class BandRows:
    """Element matrices Ae (T, n_el, 6, 6) of T instants as diagonals D (2 HALF_BAND + 1, T,
    n); with ``dia``, also the block-diagonal DIA matrix for `dot`."""

    def __init__(self, lay: BandLayout, Ae: np.ndarray, dia: bool = True) -> None:
        T, n, hb = lay.T, lay.n, HALF_BAND
        D = np.bincount(lay.idx, Ae.ravel(), lay.size + T * n)[:lay.size]
        self.D = D.reshape(2 * hb + 1, T, n)
        self.n = n
        self._mean: csr_matrix | None = None
        if dia:
            self.A = dia_matrix((self.D.reshape(2 * hb + 1, T * n), np.arange(-hb, hb + 1)),
                                shape=(T * n, T * n))

    def dot(self, x: np.ndarray) -> np.ndarray:
        """The product at every instant: x (T, n) -> (T, n)."""
        return (self.A @ x.ravel()).reshape(x.shape)

    def block(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Entries (T, len(rows), len(cols)) of the given rows and columns."""
        hb, D = HALF_BAND, self.D
        rows, cols = np.asarray(rows), np.asarray(cols)
        d = cols[None, :] - rows[:, None] + hb
        ok = (d >= 0) & (d <= 2 * hb)
        out = np.where(ok[:, :, None], D[np.clip(d, 0, 2 * hb), :, cols[None, :]], 0.0)
        return np.ascontiguousarray(out.transpose(2, 0, 1))

    def mean_csr(self) -> csr_matrix:
        """The time average, as one (n, n) CSR matrix (made once)."""
        if self._mean is not None:
            return self._mean
        n, hb = self.n, HALF_BAND
        rows = np.arange(n)[None, :] - np.arange(-hb, hb + 1)[:, None]     # (2 hb + 1, n)
        cols = np.broadcast_to(np.arange(n)[None, :], rows.shape)
        ok = (rows >= 0) & (rows < n)
        self._mean = csr_matrix((self.D.mean(axis=1)[ok], (rows[ok], cols[ok])), shape=(n, n))
        return self._mean
