"""Element matrices of every instant of a revolution as band rows, for the cyclic steady state.

The model's DOF numbering gives every assembled matrix half-bandwidth HALF_BAND (linkage_fe),
so each row i of the matrix at instant t is stored as its 2 HALF_BAND + 1 entries on columns
i-5..i+5: W (T, n, 11), built by one bincount over all instants and elements.  Products with
a sequence of vectors (T, n) go through the same numbers as one block-diagonal CSR matrix
(scipy.sparse: the loop in C).  The index arrays depend on the mesh and T only, so the
matrices of one revolution (M, C, K) share them (`BandLayout`).
"""

__all__ = ['BandLayout', 'BandRows']

import numpy as np
from scipy.sparse import csr_matrix

from fourbar_rig.physics.linkage_fe import HALF_BAND, FlexibleFourBar


class BandLayout:
    """Where each element entry of T instants goes in W, and the CSR columns of W's entries."""

    def __init__(self, md: FlexibleFourBar, T: int) -> None:
        hb, n = HALF_BAND, md.n
        i, j = md.dof[:, :, None], md.dof[:, None, :]
        ok = np.broadcast_to((i < n) & (j < n), (md.n_el, 6, 6)).ravel()
        slot = (i * (2 * hb + 1) + j - i + hb).ravel()
        self.size = n * (2 * hb + 1)
        idx = slot[None, :] + self.size * np.arange(T)[:, None]
        self.idx = np.where(ok, idx, T * self.size).ravel()     # fixed DOFs: one spare slot
        col = np.arange(n)[:, None] + np.arange(-hb, hb + 1)[None, :]
        col = np.where((col >= 0) & (col < n), col, np.arange(n)[:, None])   # W is 0 there
        self.cols = (col[None] + n * np.arange(T)[:, None, None]).ravel().astype(np.int32)
        self.indptr = np.arange(0, T * self.size + 1, 2 * hb + 1, dtype=np.int32)
        self.n, self.T = n, T


class BandRows:
    """Element matrices Ae (T, n_el, 6, 6) of T instants as band rows W (T, n, 11); with
    ``csr``, also the block-diagonal CSR matrix for `dot`."""

    def __init__(self, lay: BandLayout, Ae: np.ndarray, csr: bool = True) -> None:
        T, n = lay.T, lay.n
        self.W = np.bincount(lay.idx, Ae.ravel(), T * lay.size + 1)[:-1].reshape(T, n, -1)
        self.n = n
        if csr:
            self.A = csr_matrix((self.W.ravel(), lay.cols, lay.indptr), shape=(T * n, T * n))

    def dot(self, x: np.ndarray) -> np.ndarray:
        """The product at every instant: x (T, n) -> (T, n)."""
        return (self.A @ x.ravel()).reshape(x.shape)

    def block(self, rows: np.ndarray, cols: np.ndarray, W: np.ndarray | None = None
              ) -> np.ndarray:
        """Entries (T, len(rows), len(cols)) of the given rows and columns (of W, default this
        one's)."""
        hb = HALF_BAND
        W = self.W if W is None else W
        d = np.asarray(cols)[None, :] - np.asarray(rows)[:, None] + hb
        ok = (d >= 0) & (d <= 2 * hb)
        return np.where(ok, W[:, np.asarray(rows)[:, None], np.clip(d, 0, 2 * hb)], 0.0)

    def mean_csr(self) -> csr_matrix:
        """The time average, as one (n, n) CSR matrix."""
        n, hb = self.n, HALF_BAND
        col = np.arange(n)[:, None] + np.arange(-hb, hb + 1)[None, :]
        W = self.W.mean(axis=0)
        ok = (col >= 0) & (col < n)
        rows = np.broadcast_to(np.arange(n)[:, None], col.shape)
        return csr_matrix((W[ok], (rows[ok], col[ok])), shape=(n, n))
