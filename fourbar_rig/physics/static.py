"""The static elastic response of the linkage at many crank instants: K0(t) u = f(t).

K0 = B^T k B (FlexibleFourBar.static_stiffness) changes with the crank angle only in the rows
and columns of the two pin elements (their B rotates the pin translations into the link frames;
every other element's B is the identity).  So with S the pin elements' DOFs
(FlexibleFourBar.pin_block) and R the rest, K_RR and K_RS are constant: K_RR (banded, half-band
5) is factorised once (its Cholesky factor has the same band: physics/cholesky.py) and solved
for all instants' loads in one call, and what is left is the Schur system
(K_SS(t) - K_SR K_RR^-1 K_RS) u_S = f_S - K_SR K_RR^-1 f_R of |S| = 10 unknowns an instant,
solved vectorised over the instants.  Used for the quasistatic axial forces (the linear
model's geometric stiffness), which needed a dense n x n solve an instant before.
"""

__all__ = ['StaticCondensation']

from typing import TYPE_CHECKING

import numpy as np

from fourbar_rig.physics.cholesky import cholesky_solve, half_bandwidth

if TYPE_CHECKING:      # the model calls this module: a type-only import, not a cycle
    from fourbar_rig.physics.linkage_fe import FlexibleFourBar


class StaticCondensation:
    """The constant part of K0 = B^T k B condensed onto the pin block S (module docstring):
    K_RR's Cholesky factor and half-bandwidth, K_RR^-1 K_RS and the Schur complement of the
    constant part, computed once for a model (they depend on its element stiffnesses only)."""

    def __init__(self, model: 'FlexibleFourBar') -> None:
        n, S = model.n, model.pin_block()
        R = np.setdiff1d(np.arange(n), S)
        other = np.setdiff1d(np.arange(model.n_el), model.pin_el)
        Kc = np.zeros((model.n_el, 6, 6))
        Kc[other] = model.k[other]
        Kc = model.dense(Kc)                                  # constant part, (n, n)
        KRR = Kc[np.ix_(R, R)]                                # still banded (half-band 5)
        self.band = half_bandwidth(KRR)
        self.model, self.S, self.R = model, S, R
        self.L = np.linalg.cholesky(KRR)
        self.Ys = cholesky_solve(self.L, Kc[np.ix_(R, S)], self.band)    # K_RR^-1 K_RS
        self.KSR = Kc[np.ix_(S, R)]
        self.KSS = Kc[np.ix_(S, S)] - self.KSR @ self.Ys
        local = np.searchsorted(S, model.dof[model.pin_el])   # pin elements' DOFs within S
        self.pin_dofs = [(local[j][ok], ok) for j, ok in enumerate(model.dof[model.pin_el] < n)]

    def solve(self, Bpin: np.ndarray, f: np.ndarray) -> np.ndarray:
        """u (T, n) with K0(t) u = f (T, n), K0 = B^T k B (static_stiffness) at each instant,
        Bpin (T, 2, 6, 6) the pin elements' B (FlexibleFourBar.pin_element_maps): K_RR solved
        for every instant's load in one call, then one small (|S| x |S|) Schur system an
        instant, solved batched."""
        md, S, R = self.model, self.S, self.R
        f = np.atleast_2d(f)
        Yf = cholesky_solve(self.L, f[:, R].T, self.band)     # K_RR^-1 f_R
        KSS = np.broadcast_to(self.KSS, (f.shape[0], len(S), len(S))).copy()
        Kp = np.swapaxes(Bpin, -1, -2) @ md.k[md.pin_el] @ Bpin
        for j, (ix, ok) in enumerate(self.pin_dofs):
            KSS[:, ix[:, None], ix[None, :]] += Kp[:, j][:, ok][:, :, ok]
        rhs = f[:, S] - (self.KSR @ Yf).T
        u = np.empty_like(f)
        u[:, S] = _solve_spd_batch(KSS, rhs)
        u[:, R] = Yf.T - u[:, S] @ self.Ys.T
        return u


def _solve_spd_batch(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x (T, s) with A x = b for T small symmetric positive definite A (T, s, s): Gaussian
    elimination without pivoting (stable for SPD), vectorised over T; a loop of s steps instead
    of T LAPACK calls."""
    A, x = A.copy(), b.copy()
    s = A.shape[-1]
    for k in range(s - 1):
        l = A[:, k + 1:, k] / A[:, k, k, None]
        A[:, k + 1:, k + 1:] -= l[:, :, None] * A[:, k, None, k + 1:]
        x[:, k + 1:] -= l * x[:, k, None]
    for k in range(s - 1, -1, -1):
        x[:, k] = (x[:, k] - np.einsum('tj,tj->t', A[:, k, k + 1:], x[:, k + 1:])) / A[:, k, k]
    return x
