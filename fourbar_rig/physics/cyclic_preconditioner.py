"""The preconditioner of the cyclic steady state (cyclic.py): the revolution-averaged system,
diagonal per harmonic in the averaged modes, in coordinates where the pin block's stiffness is
constant.

Over a periodic sequence the time-discrete kinematic relations of the integrator are diagonal
in the discrete Fourier transform (z_j = exp(2 pi i j/N)): per harmonic j the displacement's
harmonic gives u, v, a as Tu, Tv, Ta times it, and the inertia weight of the
generalized-alpha equation is W_m/W_f (`transfer`; Chung & Hulbert 1993 for the scheme).  The
averaged system is then one complex n x n matrix per harmonic; its mass and stiffness are
diagonal in the averaged undamped modes (one eigenproblem, cholesky.py), its damping and each
viscoelastic element's complex modulus at that harmonic are replaced by their modal diagonals
(the full averaged matrices per harmonic, solved exactly, took as many GMRES iterations:
measured).

The average alone fails on the pin elements, whose stiffness B^T k B (~1e9 N/m) turns with the
links: on the pin block S (FlexibleFourBar.pin_block) the preconditioner works in coordinates
u_S = T(t) u~_S, T = L(t)^-T Lbar^T from the Cholesky factors of K_SS(t) and of its average, in
which that block's stiffness is constant.  T is upper triangular, so it mixes the DOFs ordered
first and leaves the last nearly alone; those are the coupler's (S from the rocker side): the
coupler's inner node couples to elements that shrink with the mesh while the pin element does
not, and T's variation there leaked into the averaged system (steel preset, 32 elements a
span: 42 GMRES iterations in the natural order, 15 reversed; 9-20 for every preset and mesh
measured).  What the average leaves out (the pin block's mass and damping in these
coordinates, the geometric stiffness F(t) kG, the frame terms) GMRES corrects.
"""

__all__ = ['Transfer', 'averaged_preconditioner', 'instant_products', 'transfer']

from dataclasses import dataclass
from typing import Callable

import numpy as np

from fourbar_rig.errors import SolverError
from fourbar_rig.physics.band_rows import BandRows
from fourbar_rig.physics.cholesky import generalized_eigh, half_bandwidth, triangular_solve
from fourbar_rig.physics.linkage_fe import HALF_BAND, FlexibleFourBar
from fourbar_rig.physics.step_algebra import Scheme


@dataclass
class Transfer:
    """Per harmonic j = 0..N/2 (N steps of h): z_j, u, v, a of the unknown's harmonic (Tu, Tv,
    Ta; where the Newmark relation is singular the unknown is a there: Tu = Tv = 0) and the
    inertia weight Wr = W_m / W_f of the generalized-alpha equation."""
    z: np.ndarray
    Tu: np.ndarray
    Tv: np.ndarray
    Ta: np.ndarray
    Wr: np.ndarray


def transfer(sc: Scheme, N: int, h: float) -> Transfer:
    """The scheme's per-harmonic relations (module docstring), or SolverError where the
    periodic problem has no unique solution."""
    z = np.exp(2j * np.pi * np.arange(N // 2 + 1) / N)
    am, af, be, ga = sc.alpha_m, sc.alpha_f, sc.beta, sc.gamma
    wf = (1 - af) * z + af
    if np.min(np.abs(wf)) < 1e-12:
        raise SolverError('generalized-alpha with rho_inf = 1 and an even number of steps has a '
                          'Floquet multiplier 1: no unique periodic steady state')
    d = (1 - ga) + ga * z + ((0.5 - be) + be * z) * (z - 1)
    sing = np.abs(d) < 1e-12
    d = np.where(sing, 1.0, d)
    Tu = np.where(sing, 0.0, 1.0)
    Tv = np.where(sing, 0.0, ((1 - ga) + ga * z) * (z - 1) / (h * d))
    Ta = np.where(sing, 4.0 / (h * h), (z - 1) ** 2 / (h * h * d))
    return Transfer(z, Tu, Tv, Ta, ((1 - am) * z + am) / wf)


def instant_products(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A_t x_t at every instant t: A (r, c, T) with the instants last, x (c, T) DOF-major ->
    (r, T): one einsum with the instants innermost (24.6 us for the pin block's 10 x 10 at 360
    instants, 57 with the instants first; three calls a GMRES product; measured)."""
    return np.einsum('ijt,jt->it', A, x)


def _averaged(rows: BandRows, T: np.ndarray, S: np.ndarray, rest: np.ndarray,
              near: np.ndarray) -> np.ndarray:
    """The time average of T^ A(t) T (T the identity off S), dense (n, n): on the rows S (and
    their other columns ``rest``) and the columns S of the rows ``near`` it differs from A's
    mean.  Sums over instants as GEMMs on the (instant, DOF) axes flattened."""
    N, s = T.shape[:2]
    out = rows.mean()
    Tt = T.transpose(2, 0, 1).reshape(s, N * s)                       # [j, (t, i)]: T_t^T
    out[np.ix_(S, S)] = Tt @ (rows.block(S, S) @ T).reshape(N * s, s) / N
    out[np.ix_(S, rest)] = Tt @ rows.block(S, rest).reshape(N * s, -1) / N
    An = rows.block(near, S)                                          # (N, |near|, s)
    out[np.ix_(near, S)] = An.transpose(1, 0, 2).reshape(len(near), N * s) @ \
        T.reshape(N * s, s) / N
    return out


def averaged_preconditioner(md: FlexibleFourBar, Bpin: np.ndarray, Mr: BandRows,
                            Cr: BandRows, Kr: BandRows, tf: Transfer, N: int, h: float
                            ) -> Callable[[np.ndarray], np.ndarray]:
    """R (n, N/2+1) -> Y ~ rfft(A^-1 r) for the cyclic operator A of the model's matrices over
    one revolution (Mr, Cr, Kr; Bpin (N, 2, 6, 6): the pin elements' maps), as in the module
    docstring, on the DFT over the instants (R = rfft(r) of a DOF-major sequence r (n, N),
    harmonic j in column j): the transform of the pin block's coordinates T(t), which varies
    over the instants, applied to the pin block's few rows by FFTs of those rows only."""
    n, S = md.n, md.pin_block()[::-1]          # rocker side first: module docstring
    KSS = Kr.block(S, S)
    KSS = 0.5 * (KSS + np.swapaxes(KSS, 1, 2))
    L, Lbar = np.linalg.cholesky(KSS), np.linalg.cholesky(KSS.mean(axis=0))
    T = triangular_solve(np.swapaxes(L, 1, 2), Lbar.T, False)
    R = np.setdiff1d(np.arange(n), S)
    near = R[(R >= S.min() - HALF_BAND) & (R <= S.max() + HALF_BAND)]
    win = np.arange(max(S.min() - HALF_BAND, 0), min(S.max() + HALF_BAND + 1, n))
    rest = np.setdiff1d(win, S)                    # the other columns rows S reach
    Mb, Cb, Kb = (_averaged(rows, T, S, rest, near) for rows in (Mr, Cr, Kr))
    sym = lambda A: 0.5 * (A + A.T)
    Mb = sym(Mb)
    lam, Phi = generalized_eigh(sym(Kb), Mb, half_bandwidth(Mb))
    c = np.sum(Phi * (sym(Cb) @ Phi), axis=0)
    z, Tu, Tv, Ta, Wr = tf.z, tf.Tu, tf.Tv, tf.Ta, tf.Wr
    kz = np.broadcast_to(lam, (z.size, n)).astype(complex)
    vl = md.visco
    if vl.active:
        decay, gain = vl.factors(np.array([h]))
        ke = md.k[vl.elements].copy()                                      # (n_ve, 6, 6)
        for j, e in enumerate(md.pin_el):          # a viscoelastic pin element: B^T k B
            at = np.flatnonzero(vl.elements == e)
            if at.size:
                Bj = Bpin[:, j]
                ke[at[0]] = np.mean(np.swapaxes(Bj, -1, -2) @ md.k[e] @ Bj, axis=0)
        Pg = np.concatenate([Phi, np.zeros((1, n))])[md.dof[vl.elements]]  # (n_ve, 6, n)
        de = np.einsum('eai,eab,ebi->ei', Pg, ke, Pg)
        kappa = (gain[0] / vl.E0[:, None]) * (z[:, None, None] - 1) / (z[:, None, None] - decay[0])
        kz = kz + np.einsum('jeb,ei->ji', kappa, de)
    dg = Wr[:, None] * Ta[:, None] + Tv[:, None] * c + Tu[:, None] * kz
    # an averaged mode at a harmonic (undamped links, Newmark): keep its inverse bounded, as if
    # damped 1 % -- the true system's resonances lie elsewhere, GMRES corrects the difference
    floor = 0.02 * (np.abs(Wr * Ta)[:, None] + np.abs(Tu[:, None] * kz))
    mag = np.abs(dg)
    unit = np.where(mag > 0, dg / np.where(mag > 0, mag, 1.0), 1.0)          # dg's phase
    inv = 1.0 / np.where(mag < floor, floor * unit, dg)

    PhiS = np.ascontiguousarray(Phi[S].T)                                   # (n, |S|)
    invT = np.ascontiguousarray(inv.T)                                      # (n, N/2+1)
    rfft, irfft = np.fft.rfft, np.fft.irfft

    def modal(A: np.ndarray, X: np.ndarray) -> np.ndarray:
        """A X for real A and complex X (columns: harmonics), one real GEMM on X's floats."""
        return (A @ np.ascontiguousarray(X).view(float)).view(complex)

    Tl, TTl = (np.ascontiguousarray(T.transpose(p)) for p in ((1, 2, 0), (2, 1, 0)))

    def solve(R: np.ndarray) -> np.ndarray:
        RS = rfft(instant_products(TTl, irfft(R[S], N, axis=1)), axis=1)        # T^T r_S
        Z = modal(Phi.T, R)
        Z += modal(PhiS, RS - R[S])
        Z *= invT
        Y = modal(Phi, Z)
        Y[S] = rfft(instant_products(Tl, irfft(Y[S], N, axis=1)), axis=1)       # u_S = T u~_S
        return Y
    return solve
