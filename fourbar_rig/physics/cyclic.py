"""The periodic steady state of the linear model as one cyclic system, by preconditioned GMRES.

At constant crank speed the time-discrete equations of one revolution (N steps of h, instants
k = 0..N-1, instant N = instant 0) are, with p_k = M_k a_k and q_k = C_k v_k + K_k u_k + H_k h_k
- f_k (step_algebra's residual form; H h the viscoelastic internal forces, viscoelastic.py):

  (1-am) p[k+1] + am p[k] + (1-af) q[k+1] + af q[k] = 0,
  (z-1) v = h ((1-gamma) + gamma z) a,   (z-1) u = h v + h^2 ((1/2-beta) + beta z) a,
  (z - d) h = (z-1) W Q u                  (z: the shift k -> k+1, d = exp(-h/tau))

The kinematic and internal-variable relations are time-invariant, so over a periodic sequence
they are diagonal in the discrete Fourier transform (z_j = exp(2 pi i j/N)): the unknown is the
displacement sequence u alone (N n numbers), v, a and h follow by FFT, and the operator
u -> W_m p + W_f q costs O(N n) (band products at every instant, vectorised).  Where the
Newmark relation is singular (beta = 1/4, gamma = 1/2 at z = -1, N even) that harmonic carries
a instead (u and v have none there).

GMRES solves it, right-preconditioned by the revolution-averaged system, which FFT
diagonalises harmonic by harmonic; within a harmonic the averaged M, C, K are replaced by their
diagonals in the averaged undamped modes (one eigh), each mode's viscoelastic stiffness
by its complex modulus at that harmonic.  The average alone fails on the pin elements, whose
stiffness turns with the links (B^T k B, ~1e9 N/m, 200-500 GMRES iterations measured): on the
pin block S (FlexibleFourBar.pin_block) the preconditioner works in coordinates
u_S = T(t) u~_S, T = L(t)^-T Lbar^T from the Cholesky factors of K_SS(t) and of its average,
in which that block's stiffness is constant.  T is upper triangular, so it mixes the DOFs
ordered first and leaves the last nearly alone; those are the coupler's (S from the rocker
side): the coupler's inner node couples to elements that shrink with the mesh while the pin
element does not, and T's variation there leaked into the averaged system (steel preset, 32
elements a span: 42 iterations in the natural order, 15 reversed; 9-20 for every preset and
mesh measured).  Memory: O(N n).
"""

__all__ = ['PeriodicSolution', 'cyclic_steady_state', 'gmres']

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from scipy.linalg import eigh
from scipy.sparse import csr_matrix
from threadpoolctl import threadpool_limits  # type: ignore[import-untyped]

from fourbar_rig.errors import SolverError
from fourbar_rig.physics.linkage_fe import HALF_BAND, FlexibleFourBar
from fourbar_rig.physics.newmark import axial_forces_for
from fourbar_rig.physics.step_algebra import Scheme


@dataclass
class PeriodicSolution:
    """states (N+1, m): (u, v, a[, h]) at the N+1 instants of the revolution (the last equal to
    the first); F (N+1, n_el): the geometric stiffness' axial forces [N]; iterations: GMRES
    iterations; residual: max |equation residual| over max |f| (the discrete equations)."""
    states: np.ndarray
    F: np.ndarray
    iterations: int
    residual: float


def _transfer(sc: Scheme, N: int, h: float) -> tuple[np.ndarray, ...]:
    """Per harmonic j = 0..N/2: u, v, a of the unknown's harmonic (Tu, Tv, Ta) and W_m / W_f."""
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
    return z, Tu, Tv, Ta, ((1 - am) * z + am) / wf


class _Rows:
    """Element matrices (N, n_el, 6, 6) of every instant as band rows W (N, n, 11): row i's
    entries on columns i-5..i+5; `dot` multiplies by a sequence of vectors (N, n), through the
    same numbers as one block-diagonal CSR matrix (scipy.sparse: the product in C)."""

    def __init__(self, md: FlexibleFourBar, Ae: np.ndarray) -> None:
        hb, n, T = HALF_BAND, md.n, Ae.shape[0]
        i, j = md.dof[:, :, None], md.dof[:, None, :]
        ok = np.broadcast_to((i < n) & (j < n), (md.n_el, 6, 6)).ravel()
        slot = (i * (2 * hb + 1) + j - i + hb).ravel()[ok]
        size = n * (2 * hb + 1)
        idx = (slot[None, :] + size * np.arange(T)[:, None]).ravel()
        self.W = np.bincount(idx, Ae.reshape(T, -1)[:, ok].ravel(), T * size).reshape(T, n, -1)
        self.n = n
        col = np.arange(n)[:, None] + np.arange(-hb, hb + 1)[None, :]
        col = np.where((col >= 0) & (col < n), col, np.arange(n)[:, None])   # W is 0 there
        cols = (col[None] + n * np.arange(T)[:, None, None]).ravel()
        self.A = csr_matrix((self.W.ravel(), cols, np.arange(0, T * size + 1, 2 * hb + 1)),
                            shape=(T * n, T * n))

    def dot(self, x: np.ndarray) -> np.ndarray:
        return (self.A @ x.ravel()).reshape(x.shape)

    def dense(self, rows: np.ndarray) -> np.ndarray:
        """Full rows (N, len(rows), n) of the given row indices."""
        hb = HALF_BAND
        out = np.zeros((self.W.shape[0], len(rows), self.n + 2 * hb))
        for a, r in enumerate(rows):
            out[:, a, r:r + 2 * hb + 1] = self.W[:, r]
        return out[:, :, hb:hb + self.n]


def _upper_solve(U: np.ndarray, B: np.ndarray) -> np.ndarray:
    """X with U X = B for upper triangular U (T, s, s), B (T, s, c), vectorised over T."""
    X = np.empty_like(B)
    for k in range(U.shape[1] - 1, -1, -1):
        X[:, k] = (B[:, k] - np.einsum('tj,tjc->tc', U[:, k, k + 1:], X[:, k + 1:])) \
            / U[:, k, k, None]
    return X


def cyclic_steady_state(md: FlexibleFourBar, sc: Scheme, period: float, N: int,
                          crank: Callable[[Any], tuple[Any, Any, Any]],
                          axial_force: str = 'quasistatic', tol: float = 1e-10,
                          max_iterations: int = 150) -> PeriodicSolution:
    """The periodic response of N steps over one ``period`` [s] of the crank motion ``crank``
    (t -> (theta2, omega2, alpha2), periodic), as in the module docstring.  On one BLAS thread:
    the products are small (threads only cost here) and the result is then the same to the
    bit whatever the process's thread count (a recorded run and its offline bag compare equal)."""
    with threadpool_limits(1):
        return _solve(md, sc, period, N, crank, axial_force, tol, max_iterations)


def _solve(md: FlexibleFourBar, sc: Scheme, period: float, N: int,
           crank: Callable[[Any], tuple[Any, Any, Any]], axial_force: str, tol: float,
           max_iterations: int) -> PeriodicSolution:
    h = period / N
    t = np.arange(N) * h
    st = md.rigid(*crank(t))
    F = axial_forces_for(md, st, axial_force)
    vl = md.visco
    tr = md.terms(st, F, k_scale=vl.k_scales() if vl.active else None)
    f = md.scatter(tr.f)
    n = md.n
    z, Tu, Tv, Ta, Wr = _transfer(sc, N, h)
    Mr, Cr, Kr = _Rows(md, tr.M), _Rows(md, tr.C), _Rows(md, tr.K)
    rfft, irfft = np.fft.rfft, np.fft.irfft
    if vl.active:
        decay, gain = vl.factors(np.array([h]))
        VTk = np.swapaxes(vl.V, 1, 2) @ md.k[vl.elements]                  # (n_ve, 3, 6)
        Wb = (gain[0] / vl.E0[:, None])[:, :, None, None] * VTk[:, None]    # (n_ve, nb, 3, 6)
        Th = ((z[:, None, None] - 1) / (z[:, None, None] - decay[0]))[..., None]
        pin_ve = np.flatnonzero(np.isin(vl.elements, md.pin_el))

    plain = bool(np.all(Tu == 1.0))          # u is the unknown itself (no Newmark Nyquist)
    Tva = np.stack([Tv, Ta], axis=1)[:, :, None]

    def states(y: np.ndarray) -> tuple[np.ndarray, ...]:
        Y = rfft(y, axis=0)
        u = y if plain else irfft(Tu[:, None] * Y, N, axis=0)
        v, a = np.moveaxis(irfft(Tva * Y[:, None], N, axis=0), 1, 0)
        if not vl.active:
            return u, v, a, np.zeros((N, 0))
        s = md.local_displacements(u, tr.Bp)[:, vl.elements]             # (N, n_ve, 6)
        w = np.einsum('ebij,tej->tebi', Wb, s)
        return u, v, a, irfft(Th * rfft(w, axis=0), N, axis=0).reshape(N, -1)

    def residual(y: np.ndarray) -> np.ndarray:
        u, v, a, hv = states(y.reshape(N, n))
        q = Cr.dot(v) + Kr.dot(u)
        if vl.active:
            fe = np.zeros((N, md.n_el, 6))
            fe[:, vl.elements] = vl.element_history(hv)
            p = vl.elements[pin_ve]
            fe[:, p] = np.einsum('teji,tej->tei', tr.Bp[:, p], fe[:, p])
            q += md.scatter(fe)
        return (irfft(Wr[:, None] * rfft(Mr.dot(a), axis=0), N, axis=0) + q).ravel()

    precondition = _preconditioner(md, tr, Mr, Cr, Kr, z, Tu, Tv, Ta, Wr, N, h)
    w, count = gmres(lambda x: residual(precondition(x)), f.ravel(), tol, max_iterations)
    y = precondition(w)
    r = np.max(np.abs(residual(y) - f.ravel())) / np.max(np.abs(f))
    if not r < 1e2 * tol:
        raise SolverError(f'periodic steady state: GMRES reached a residual of {r:.2g} of the '
                          f'load in {count} iterations (near a Floquet multiplier 1?)')
    X = np.concatenate(states(y.reshape(N, n)), axis=1)
    return PeriodicSolution(np.concatenate([X, X[:1]]), np.concatenate([F, F[:1]]), count,
                            float(r))


def gmres(apply: Callable[[np.ndarray], np.ndarray], b: np.ndarray, tol: float,
          max_iterations: int, restart: int = 60) -> tuple[np.ndarray, int]:
    """x with |apply(x) - b| <= tol |b| (2-norm) by restarted GMRES (Saad & Schultz 1986;
    Arnoldi by classical Gram-Schmidt, repeated when it cancels: Kahan's "twice is enough"),
    and the number of products taken."""
    x, total, target = np.zeros_like(b), 0, tol * np.linalg.norm(b)
    while True:
        r = b - apply(x) if total else b.copy()
        beta = np.linalg.norm(r)
        if beta <= target or total >= max_iterations:
            return x, total
        V = np.empty((restart + 1, b.size))
        H = np.zeros((restart + 1, restart))
        V[0] = r / beta
        for j in range(restart):
            w = apply(V[j])
            total += 1
            norm = np.linalg.norm(w)
            for _ in range(2):         # a second pass only if the first lost digits
                c = V[:j + 1] @ w
                w -= c @ V[:j + 1]
                H[:j + 1, j] += c
                H[j + 1, j], last = np.linalg.norm(w), norm
                norm = H[j + 1, j]
                if norm > 0.7 * last:
                    break
            e = np.zeros(j + 2)
            e[0] = beta
            y = np.linalg.lstsq(H[:j + 2, :j + 1], e, rcond=None)[0]
            done = np.linalg.norm(H[:j + 2, :j + 1] @ y - e) <= target
            if done or H[j + 1, j] == 0.0 or total >= max_iterations:
                break
            V[j + 1] = w / H[j + 1, j]
        x = x + y @ V[:j + 1]
        if done:            # (the true residual may sit a little above: rounding, not Arnoldi)
            return x, total


def _preconditioner(md: FlexibleFourBar, tr: Any, Mr: _Rows, Cr: _Rows, Kr: _Rows,
                    z: np.ndarray, Tu: np.ndarray, Tv: np.ndarray, Ta: np.ndarray,
                    Wr: np.ndarray, N: int, h: float) -> Callable[[np.ndarray], np.ndarray]:
    """y ~ A^-1 r for the cyclic operator A (module docstring: the averaged system in the pin
    block's constant-stiffness coordinates, modal-diagonal per harmonic)."""
    n, S = md.n, md.pin_block()[::-1]          # rocker side first: module docstring
    KS = Kr.dense(S)                                                   # (N, |S|, n)
    KSS = KS[:, :, S]
    KSS = 0.5 * (KSS + np.swapaxes(KSS, 1, 2))
    L, Lbar = np.linalg.cholesky(KSS), np.linalg.cholesky(KSS.mean(axis=0))
    T = _upper_solve(np.swapaxes(L, 1, 2), np.broadcast_to(Lbar.T, KSS.shape).copy())
    TT = np.swapaxes(T, 1, 2)
    R = np.setdiff1d(np.arange(n), S)

    def averaged(rows: _Rows) -> np.ndarray:
        """The time average of T^ A(t) T (T the identity off S), dense (n, n)."""
        A = _Rows.__new__(_Rows)
        A.W, A.n = rows.W.mean(axis=0, keepdims=True), n
        out = A.dense(np.arange(n))[0]
        AS = rows.dense(S)                                              # rows S, (N, |S|, n)
        AS[:, :, S] = AS[:, :, S] @ T
        out[S] = np.mean(TT @ AS, axis=0)
        near = R[(R >= S.min() - HALF_BAND) & (R <= S.max() + HALF_BAND)]
        out[np.ix_(near, S)] = np.mean(rows.dense(near)[:, :, S] @ T, axis=0)
        return out
    Mb, Cb, Kb = averaged(Mr), averaged(Cr), averaged(Kr)
    sym = lambda A: 0.5 * (A + A.T)
    lam, Phi = eigh(sym(Kb), sym(Mb))
    c = np.einsum('ji,jk,ki->i', Phi, sym(Cb), Phi)
    kz = np.broadcast_to(lam, (z.size, n)).astype(complex)
    vl = md.visco
    if vl.active:
        decay, gain = vl.factors(np.array([h]))
        Bv = tr.Bp[:, vl.elements]
        ke = np.mean(np.swapaxes(Bv, -1, -2) @ md.k[vl.elements] @ Bv, axis=0)  # (n_ve, 6, 6)
        Pg = np.concatenate([Phi, np.zeros((1, n))])[md.dof[vl.elements]]  # (n_ve, 6, n)
        de = np.einsum('eai,eab,ebi->ei', Pg, ke, Pg)
        kappa = (gain[0] / vl.E0[:, None]) * (z[:, None, None] - 1) / (z[:, None, None] - decay[0])
        kz = kz + np.einsum('jeb,ei->ji', kappa, de)
    dg = Wr[:, None] * Ta[:, None] + Tv[:, None] * c + Tu[:, None] * kz
    # an averaged mode at a harmonic (undamped links, Newmark): keep its inverse bounded, as if
    # damped 1 % -- the true system's resonances lie elsewhere, GMRES corrects the difference
    floor = 0.02 * (np.abs(Wr * Ta)[:, None] + np.abs(Tu[:, None] * kz))
    dg = np.where(np.abs(dg) < floor, floor * np.exp(1j * np.angle(dg)), dg)

    def solve(r: np.ndarray) -> np.ndarray:
        r = r.reshape(N, n).copy()
        r[:, S] = np.einsum('tji,tj->ti', T, r[:, S])
        y = np.fft.irfft(np.fft.rfft(r @ Phi, axis=0) / dg, N, axis=0) @ Phi.T
        y[:, S] = np.einsum('tij,tj->ti', T, y[:, S])
        return y.ravel()
    return solve
