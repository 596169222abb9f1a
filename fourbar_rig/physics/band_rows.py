"""Matrices of every instant of a revolution as band diagonals, for the cyclic steady state.

The model's DOF numbering gives every assembled matrix half-bandwidth HALF_BAND (linkage_fe),
so the matrix at instant t is stored by its 2 HALF_BAND + 1 diagonals, indexed by column as
scipy's DIA format does: D[d, j, t] = A_t[j - (d - HALF_BAND), j] (zero where that row is
outside the matrix), DOF-major with the instants last (so an instant's block of rows and
columns and the revolution's mean are gathers and a reduction over contiguous rows).  On
sequences of vectors stored the same way, x[j, t] (n, T) -- the layout the cyclic steady
state keeps, whose FFTs over the instants run along contiguous rows -- the T matrices are one
band matrix with the 2 HALF_BAND + 1 diagonals at offsets (d - HALF_BAND) T, so a product is
one pass of a compiled loop (``band_kernel.c`` beside this module, built at installation) over
D as it is stored, no copy and no index arrays.  Why compiled: the steady state needs no
SciPy then (its import, ~0.3 s a fresh process, was a fifth of a `fourbar-rig compare`'s
budget, issue 11), and the loop took 15-33 % less time than the scipy.sparse DIA product it
replaced (0.47 -> 0.40 ms at the thesis mesh's n 54 x 360 instants, 3.7 -> 2.5 ms at n 204,
measured 2026-12-16); numba (~0.2 s, ~67 MiB at import) loads only for the nonlinear models
(test_architecture).  The mean matrix times a spectrum is the same loop on the mean's
diagonals (ND, n).

`band_terms` assembles M, C, K of a revolution straight into this storage, without the
(T, n_el, 6, 6) element arrays of FlexibleFourBar.terms: every element but the two pin
elements has its DOFs in its link's frame (B = I), so its matrices are constants plus the
frame terms' coefficients (linkage_fe.frame_coefficients: F, a, -w^2, w, 2 w) times constant
matrices (frame_basis), and w, a are the link's.  Per instant the band is then one product of
(1, each link's a, -w^2, w) with the links' summed bands, plus the axial forces times each
element's geometric-stiffness band (a sparse product), plus the two pin elements' matrices
(linkage_fe.pin_transform), scattered.  Measured against the element route: the same numbers
(test_band_rows.py) and, at the thesis mesh, a third of its time and memory.
"""

__all__ = ['BandLayout', 'BandRows', 'band_terms', 'pair_dot']

import numpy as np

from fourbar_rig.physics.band_kernel import band_dot
from fourbar_rig.physics.kinematics import LinkageState
from fourbar_rig.physics.linkage_fe import (HALF_BAND, FlexibleFourBar, frame_basis,
                                            frame_coefficients, frame_matrices, pin_transform)


class BandLayout:
    """Where the entries of a model's element matrices go among the diagonals of T instants:
    ``diag``, ``col`` (n_el, 36) their diagonal (ND = 2 HALF_BAND + 1 of them) and column, the
    diagonal ND (an extra one that stays zero) for a fixed DOF's entry."""

    def __init__(self, md: FlexibleFourBar, T: int) -> None:
        hb, n = HALF_BAND, md.n
        i, j = md.dof[:, :, None], md.dof[:, None, :]
        ok = np.broadcast_to((i < n) & (j < n), (md.n_el, 6, 6)).reshape(md.n_el, 36)
        nd = 2 * hb + 1
        self.diag = np.where(ok, (j - i + hb).reshape(md.n_el, 36), nd)
        self.col = np.where(ok, np.broadcast_to(j, (md.n_el, 6, 6)).reshape(md.n_el, 36), 0)
        rows = np.arange(n)[None, :] - np.arange(-hb, hb + 1)[:, None]     # (ND, n)
        self.inside = (rows >= 0) & (rows < n)                # entries inside the matrix ...
        self.dense_rc = (rows[self.inside], np.broadcast_to(np.arange(n), rows.shape)[self.inside])
        self.n, self.T, self.nd = n, T, nd                    # ... and their (row, column)

    def band(self, Ae: np.ndarray, elements: np.ndarray) -> np.ndarray:
        """The diagonals (ND, n) of the sum of the given elements' matrices Ae (len, 36)."""
        at = self.diag[elements] * self.n + self.col[elements]
        return np.bincount(at.ravel(), Ae.ravel(), (self.nd + 1) * self.n)[:-self.n].reshape(
            self.nd, self.n)

    def elements(self, Ae: np.ndarray) -> np.ndarray:
        """Diagonals (ND + 1, n, T) of element matrices Ae (T, n_el, 6, 6) of every element."""
        T, n = Ae.shape[0], self.n
        at = ((self.diag * n + self.col) * T)[None] + np.arange(T)[:, None, None]
        D = np.bincount(at.ravel(), Ae.ravel(), (self.nd + 1) * T * n).reshape(-1, n, T)
        D[-1] = 0.0
        return D


class BandRows:
    """The diagonals D (ND + 1, n, T) of T instants' matrices (`BandLayout`; D[ND] zero)."""

    def __init__(self, lay: BandLayout, D: np.ndarray) -> None:
        self.D, self.lay = D, lay
        self._mean: np.ndarray | None = None

    def block(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Entries (T, len(rows), len(cols)) of the given rows and columns."""
        hb, nd = HALF_BAND, self.lay.nd
        rows, cols = np.asarray(rows), np.asarray(cols)
        d = cols[None, :] - rows[:, None] + hb
        d = np.where((d >= 0) & (d < nd), d, nd)
        return np.ascontiguousarray(self.D[d, cols[None, :]].transpose(2, 0, 1))

    def mean_band(self) -> np.ndarray:
        """The time average as diagonals (ND, n)."""
        if self._mean is None:
            self._mean = self.D[:-1].mean(axis=2)
        return self._mean

    def mean(self) -> np.ndarray:
        """The time average, dense (n, n) (a new array each call)."""
        out = np.zeros((self.lay.n, self.lay.n))
        out[self.lay.dense_rc] = self.mean_band()[self.lay.inside]
        return out

    def mean_dot(self, x: np.ndarray) -> np.ndarray:
        """The time average times x (n, m) float64, C-contiguous -> (n, m)."""
        y = np.empty_like(x)
        band_dot(self.mean_band(), x, y, False)
        return y


def pair_dot(Cr: BandRows, v: np.ndarray, Kr: BandRows, u: np.ndarray,
             out: np.ndarray) -> np.ndarray:
    """C_t v_t + K_t u_t at every instant, DOF-major sequences v, u (n, T), C-contiguous, into
    out (n, T): one pass over each matrix's diagonals (module docstring)."""
    nd = Cr.lay.nd
    band_dot(Cr.D[:nd], v, out, False)
    band_dot(Kr.D[:nd], u, out, True)
    return out


def band_terms(md: FlexibleFourBar, lay: BandLayout, st: LinkageState, F: np.ndarray,
               B: tuple[np.ndarray, np.ndarray, np.ndarray],
               k_scale: np.ndarray | None = None, out: np.ndarray | None = None
               ) -> tuple[BandRows, BandRows, BandRows]:
    """BandRows of M, C, K at the T instants of the rigid state
    ``st`` with axial forces F (T, n_el) [N] and the pin elements' maps B (pin_element_maps):
    FlexibleFourBar.terms' matrices, assembled as in the module docstring.  k_scale (n_el,):
    a constant factor on each element's material stiffness (viscoelastic relaxed modulus);
    out: an array (3, ND + 1, n, T) to hold the three, overwritten (e.g. one kept from a
    previous revolution of the same size)."""
    T, n, nd = F.shape[0], lay.n, lay.nd
    pins = md.pin_el
    free = np.setdiff1d(np.arange(md.n_el), pins)             # B = I: constant frames
    k = md.k if k_scale is None else md.k * np.asarray(k_scale)[:, None, None]
    basis = frame_basis(md.kg1, md.G, md.N, md.cD)            # (n_el, 5, 2, 36)
    _, w_el, a_el = md.link_rates(st)                         # (T, n_el) each
    link = md.link[free]
    # per link l: (a, -w^2, w) on the K part, 2 w on the C part (an element's are its link's)
    first = np.array([np.flatnonzero(md.link == l)[0] for l in range(2)])
    coef = frame_coefficients(w_el[:, first], a_el[:, first], 0.0)      # (T, 2 links, 5)
    bandsK = [lay.band(k[free].reshape(-1, 36), free)]
    bandsC = [lay.band(md.c[free].reshape(-1, 36), free)]
    for l in range(2):
        el = free[link == l]
        bandsK += [lay.band(basis[el, i, 0], el) for i in (1, 2, 3)]
        bandsC.append(lay.band(basis[el, 4, 1], el))
    XK = np.concatenate([np.ones((T, 1)), coef[:, :, 1:4].reshape(T, 6)], axis=1)
    XC = np.concatenate([np.ones((T, 1)), coef[:, :, 4]], axis=1)
    DM, DC, DK = np.empty((3, nd + 1, n, T)) if out is None else out
    for D, X, bands in ((DK, XK, bandsK), (DC, XC, bandsC)):      # one GEMM (ND n, c) (c, T)
        Bc = np.ascontiguousarray(np.array(bands).transpose(1, 2, 0)).reshape(nd * n, -1)
        np.matmul(Bc, X.T, out=D[:nd].reshape(nd * n, T))
    DM[:nd] = lay.band(md.m[free].reshape(-1, 36), free)[:, :, None]
    # the axial forces: in a set of free elements without a shared DOF, column j of the band
    # is one element's (its F(t) times its kG's column): a pass over the band per such set
    Fz = np.concatenate([F.T, np.zeros((1, T))])              # owner -1: no element
    tmp = np.empty((n, T))
    for group in _disjoint_groups(md, free):
        Kg = lay.band(basis[group, 0, 0], group)
        FE = Fz[_column_owner(md, group)]                         # (n, T)
        for d in range(nd):
            DK[d] += np.multiply(FE, Kg[d][:, None], out=tmp)
    for D in (DM, DC, DK):
        D[nd] = 0.0
    w, a = (x[:, pins, None, None] for x in (w_el, a_el))
    Cl, Kl = frame_matrices(md.c[pins], k[pins], md.kg1[pins], md.G[pins], md.N[pins],
                            md.cD[pins], w, a, F[:, pins, None, None])
    for D, A in zip((DM, DC, DK), pin_transform(B, md.m[pins], Cl, Kl)):
        for j in range(len(pins)):                   # one element at a time: no repeated slot
            ok = lay.diag[pins[j]] < nd
            D[lay.diag[pins[j]][ok], lay.col[pins[j]][ok]] += A[:, j].reshape(T, 36)[:, ok].T
    return BandRows(lay, DM), BandRows(lay, DC), BandRows(lay, DK)


def _disjoint_groups(md: FlexibleFourBar, elements: np.ndarray) -> list[np.ndarray]:
    """The elements split greedily into sets whose members share no free DOF (two sets for
    the chains of a link)."""
    groups: list[list[int]] = []
    used: list[set[int]] = []
    for e in elements:
        dofs = {int(d) for d in md.dof[e] if d < md.n}
        for g, u in zip(groups, used):
            if not dofs & u:
                g.append(int(e))
                u |= dofs
                break
        else:
            groups.append([int(e)])
            used.append(dofs)
    return [np.array(g) for g in groups]


def _column_owner(md: FlexibleFourBar, group: np.ndarray) -> np.ndarray:
    """(n,): the element of ``group`` (members share no DOF) with DOF j, -1 where none has."""
    owner = np.full(md.n, -1)
    for e in group:
        d = md.dof[e]
        owner[d[d < md.n]] = e
    return owner
