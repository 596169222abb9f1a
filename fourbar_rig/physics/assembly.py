"""Assembly of element arrays into the reduced (constrained) vectors and matrices.

A model numbers its unknowns 0..n-1 and gives each element's 6 DOFs (u1, w1, t1, u2, w2, t2)
their global numbers in ``dof`` (n_el, 6); the number n marks a fixed DOF (a clamp, the crank
pin's prescribed motion), whose entries are dropped.  Vectorised over leading axes (time
instants) with ``np.bincount`` on flat indices: no Python loop over elements."""

__all__ = ['ElementAssembly', 'per_element']

import numpy as np


class ElementAssembly:
    """Gather, scatter and dense assembly for a model with ``n`` unknowns, ``n_el`` elements
    and the DOF map ``dof`` (n_el, 6) (entries equal to n are fixed)."""

    n: int
    n_el: int
    dof: np.ndarray

    def gather(self, x: np.ndarray) -> np.ndarray:
        """(n, ...) reduced vector(s) -> (n_el, 6, ...) element vectors (zeros where fixed)."""
        xp = np.concatenate([x, np.zeros((1,) + x.shape[1:])])
        return xp[self.dof]

    def scatter(self, ve: np.ndarray) -> np.ndarray:
        """(..., n_el, 6) element vectors -> (..., n) assembled (leading axes kept)."""
        lead = ve.shape[:-2]
        flat = ve.reshape(-1, self.n_el * 6)
        idx = self.dof.ravel()[None, :] + (self.n + 1) * np.arange(flat.shape[0])[:, None]
        out = np.bincount(idx.ravel(), flat.ravel(), (self.n + 1) * flat.shape[0])
        return out.reshape(-1, self.n + 1)[:, :-1].reshape(lead + (self.n,))

    def dense(self, Ae: np.ndarray) -> np.ndarray:
        """(..., n_el, 6, 6) element matrices -> dense (..., n, n)."""
        n = self.n
        flat_index = self.__dict__.get('_dense_flat')
        if flat_index is None:
            i, j = np.broadcast_arrays(self.dof[:, :, None], self.dof[:, None, :])
            flat_index = np.where((i < n) & (j < n), i * n + j, n * n).ravel()
            self._dense_flat = flat_index
        lead = Ae.shape[:-3]
        flat = Ae.reshape(-1, self.n_el * 36)
        size = n * n + 1
        idx = flat_index[None, :] + size * np.arange(flat.shape[0])[:, None]
        out = np.bincount(idx.ravel(), flat.ravel(), size * flat.shape[0])
        return out.reshape(-1, size)[:, :-1].reshape(lead + (n, n))


def per_element(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A_e x_e at every instant: A (n_e, r, c), x (T, n_e, c) -> (T, n_e, r).  One einsum an
    element: the same sums, to the bit, as one einsum over (T, n_e), in a fifth of its time
    (measured: 0.35 against 1.7 ms for the loads of 360 instants of the thesis mesh, 2.1
    against 9.1 ms at 32 elements a span)."""
    out = np.empty(x.shape[:2] + A.shape[1:2])
    for e in range(A.shape[0]):
        out[:, e] = np.einsum('ij,tj->ti', A[e], x[:, e])
    return out
