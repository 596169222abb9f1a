"""Triangular solves with banded Cholesky factors, and the generalized symmetric eigenproblem.

The model's assembled matrices have half-bandwidth HALF_BAND (linkage_fe; the cyclic
preconditioner's revolution-averaged ones a few more), and the Cholesky factor L of a banded
symmetric positive definite matrix has the same band.  A triangular solve L X = B is then a
loop over the rows, row i one small product of its band L[i, i-b:i] with the rows of X
already solved, vectorised over the right-hand sides and any leading (batch) axes.  It runs
in blocks of s >= b rows (s = max(b, BLOCK)), each of which needs only the block before it:
two small products a block, O(n s m) work in 2 n / s NumPy steps.

`generalized_eigh` solves K phi = lambda M phi (K, M symmetric, M positive definite) by
Cholesky reduction, as LAPACK's sygv does: M = L L^T, A = L^-1 K L^-T (two triangular solves),
A y = lambda y, phi = L^-T y, so that phi^T M phi = I.

In NumPy, not SciPy: with the compiled band product (band_rows) the periodic steady state needs
no SciPy, whose import (~0.3 s of a fresh process: its array-API layer imports numpy.f2py,
numpy.testing and more) was a fifth of a `fourbar-rig compare`'s 1.5 s (issue 11).  The
time-stepping solvers keep LAPACK's band LU (banded.py, realtime/crank_angle_grid.py).
"""

__all__ = ['cholesky_solve', 'generalized_eigh', 'generalized_eigvalsh', 'half_bandwidth',
           'triangular_solve']

import numpy as np

BLOCK = 16      # rows a block at least: fewer NumPy steps, the same answer (measured)


def half_bandwidth(A: np.ndarray) -> int:
    """The largest |i - j| of a nonzero A[..., i, j] (0 for a diagonal or zero matrix)."""
    i, j = np.nonzero(np.any(A != 0, axis=tuple(range(A.ndim - 2))))
    return int(np.max(np.abs(i - j), initial=0))


def triangular_solve(T: np.ndarray, B: np.ndarray, lower: bool,
                     band: int | None = None) -> np.ndarray:
    """X with T X = B: T (..., n, n) lower (or upper) triangular with nonzeros at most
    ``band`` places off the diagonal, B (..., n, m); leading axes broadcast.  Block forward
    substitution (module docstring), the diagonal blocks inverted together; band None: any
    triangular T, inverted whole as one block (meant for small ones, such as the pin block)."""
    if not lower:                   # reversed rows and columns make T lower triangular
        return np.ascontiguousarray(
            triangular_solve(T[..., ::-1, ::-1], B[..., ::-1, :], True, band)[..., ::-1, :])
    n = T.shape[-1]
    s = n if band is None else max(int(band), BLOCK)
    # the diagonal blocks' inverses in one batched call (the last block padded with identity)
    r = np.arange(0, n, s)[:, None, None] + np.arange(s)[:, None]           # (blocks, s, 1)
    c = np.swapaxes(r, 1, 2)
    inside = (r < n) & (c < n)
    Tinv = np.linalg.inv(np.where(inside, T[..., np.minimum(r, n - 1), np.minimum(c, n - 1)],
                                  np.eye(s)))
    X = np.empty(np.broadcast_shapes(T.shape[:-2], B.shape[:-2]) + B.shape[-2:],
                 np.result_type(T, B))
    for b, k in enumerate(range(0, n, s)):
        rows, before, w = slice(k, min(k + s, n)), slice(max(k - s, 0), k), min(s, n - k)
        rhs = B[..., rows, :] - T[..., rows, before] @ X[..., before, :] if k else B[..., rows, :]
        X[..., rows, :] = Tinv[..., b, :w, :w] @ rhs
    return X


def cholesky_solve(L: np.ndarray, B: np.ndarray, band: int | None = None) -> np.ndarray:
    """X with A X = B for A = L L^T, L its lower Cholesky factor (band as triangular_solve)."""
    return triangular_solve(np.swapaxes(L, -1, -2), triangular_solve(L, B, True, band), False,
                            band)


def generalized_eigh(K: np.ndarray, M: np.ndarray, band: int | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues lam (..., n), ascending, of K phi = lam M phi for symmetric K and symmetric
    positive definite M (..., n, n), M's half-bandwidth at most ``band`` (None: any), and the
    eigenvectors phi (..., n, n), M-orthonormal (phi^T M phi = I), column k for lam[k].
    Raises numpy.linalg.LinAlgError if M is not positive definite."""
    L, A = _reduced(K, M, band)
    lam, Y = np.linalg.eigh(A)
    return lam, triangular_solve(np.swapaxes(L, -1, -2), Y, False, band)     # L^-T y


def generalized_eigvalsh(K: np.ndarray, M: np.ndarray, band: int | None = None) -> np.ndarray:
    """The eigenvalues of `generalized_eigh` alone (no eigenvectors computed)."""
    return np.linalg.eigvalsh(_reduced(K, M, band)[1])


def _reduced(K: np.ndarray, M: np.ndarray, band: int | None) -> tuple[np.ndarray, np.ndarray]:
    """M's Cholesky factor L and A = L^-1 K L^-T, symmetrised."""
    L = np.linalg.cholesky(M)
    W = triangular_solve(L, K, True, band)                          # L^-1 K
    A = triangular_solve(L, np.swapaxes(W, -1, -2), True, band)     # L^-1 K L^-T
    return L, 0.5 * (A + np.swapaxes(A, -1, -2))
