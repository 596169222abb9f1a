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

GMRES solves it, right-preconditioned by the revolution-averaged system in coordinates where
the pin block's stiffness is constant (cyclic_preconditioner.py).  The operator's products:
C v + K u at every instant by one pass over each band (band_rows.pair_dot); the inertia term in
the frequency domain, where the mass matrix is its average Mbar (banded, n x n) plus, on the
pin block S only, M_SS(t) - Mbar_SS (the pin elements' B^T m B is the only mass that turns):
W_m/W_f F(M a) = W_m/W_f (Mbar Ta Y + F(dM_SS a_S)), no band product for M over the instants.
GMRES itself runs on the spectrum (the DFT over the instants, scaled to an orthogonal map, so
the iterates are those on the sequences), where the preconditioner is diagonal: a product
takes three FFTs of the sequence (u and v of the unknown's spectrum, then the spectrum of
C v + K u), not the five of the same iteration on the sequences (the preconditioner's two
besides), plus FFTs of the pin block's few rows.  Sequences are stored DOF-major (n, N), so
the FFTs run along contiguous rows.  Memory: O(N n).
"""

__all__ = ['PeriodicSolution', 'Workspace', 'cyclic_steady_state', 'gmres']

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from threadpoolctl import ThreadpoolController  # type: ignore[import-untyped]

from fourbar_rig.errors import SolverError
from fourbar_rig.physics.assembly import per_element
from fourbar_rig.physics.band_rows import BandLayout, band_terms, pair_dot
from fourbar_rig.physics.cyclic_preconditioner import (averaged_preconditioner,
                                                        instant_products, transfer)
from fourbar_rig.physics.linkage_fe import FlexibleFourBar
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


# rows of the Krylov basis allocated up front (grown when GMRES needs more): every steady state
# measured took 9-35 iterations, so a 61-row basis of fresh pages (36 MB at 32 elements a span,
# above malloc's reuse limit: page faults) is mostly never touched
BASIS_ROWS = 25


class Workspace:
    """The largest arrays of a steady state, for the next one of the same model (a
    Simulation's other speeds): the band matrices of the revolution (3 (2 HALF_BAND + 2) n N
    floats) and the GMRES basis (BASIS_ROWS vectors of n (N + 2)), 36 MB at 32 elements a
    span.  Fresh arrays of that size are new pages every solve (glibc maps and zeroes them:
    1000-5000 page faults a steady state, measured); a step count of another size replaces
    them."""

    def __init__(self) -> None:
        self.arrays: dict[str, np.ndarray] = {}

    def get(self, name: str, shape: tuple[int, ...]) -> np.ndarray:
        """An uninitialised float array of ``shape``, the one kept under ``name`` if it fits."""
        a = self.arrays.get(name)
        if a is None or a.shape != shape:
            self.arrays[name] = a = np.empty(shape)
        return a


def cyclic_steady_state(md: FlexibleFourBar, sc: Scheme, period: float, N: int,
                          crank: Callable[[Any], tuple[Any, Any, Any]],
                          axial_force: str = 'quasistatic', tol: float = 1e-10,
                          max_iterations: int = 150,
                          workspace: Workspace | None = None) -> PeriodicSolution:
    """The periodic response of N steps over one ``period`` [s] of the crank motion ``crank``
    (t -> (theta2, omega2, alpha2), periodic), as in the module docstring.  On one BLAS thread:
    the products are small (threads only cost here) and the result is then the same to the
    bit whatever the process's thread count (a recorded run and its offline bag compare equal).
    workspace: arrays kept from a previous steady state of the same model (`Workspace`), or
    None for fresh ones."""
    with _one_blas_thread():
        return _solve(md, sc, period, N, crank, axial_force, tol, max_iterations,
                      workspace or Workspace())


_blas: ThreadpoolController | None = None


def _one_blas_thread() -> Any:
    """A context limiting the BLAS libraries loaded now (numpy's and scipy's OpenBLAS: this
    module imports both) to one thread: the controller is found once per process, since
    threadpool_limits finds the libraries again on every call (1.45 ms a call, measured, of
    a 0.02 ms limit)."""
    global _blas
    if _blas is None:
        _blas = ThreadpoolController()
    return _blas.limit(limits=1)


def _solve(md: FlexibleFourBar, sc: Scheme, period: float, N: int,
           crank: Callable[[Any], tuple[Any, Any, Any]], axial_force: str, tol: float,
           max_iterations: int, work: Workspace) -> PeriodicSolution:
    h = period / N
    t = np.arange(N) * h
    st = md.rigid(*crank(t))
    B = md.pin_element_maps(st)                  # shared by the loads, F and the matrices
    f = md.scatter(md.element_loads(st, B[0]))
    F = md.quasistatic_axial_forces(st, B[0], f) if axial_force == 'quasistatic' else \
        axial_forces_for(md, st, axial_force)
    vl = md.visco
    n, S = md.n, md.pin_block()
    tf = transfer(sc, N, h)
    lay = BandLayout(md, N)
    Mr, Cr, Kr = band_terms(md, lay, st, F, B, vl.k_scales() if vl.active else None,
                            work.get('bands', (3, lay.nd + 1, n, N)))
    dM = np.ascontiguousarray((Mr.block(S, S) - Mr.mean()[np.ix_(S, S)]).transpose(1, 2, 0))
    rfft, irfft = np.fft.rfft, np.fft.irfft
    if vl.active:
        decay, gain = vl.factors(np.array([h]))
        VTk = np.swapaxes(vl.V, 1, 2) @ md.k[vl.elements]                  # (n_ve, 3, 6)
        Wb = ((gain[0] / vl.E0[:, None])[:, :, None, None] * VTk[:, None]).reshape(
            vl.n_ve, -1, 6)                                               # (n_ve, nb 3, 6)
        Th = ((tf.z[:, None, None] - 1) / (tf.z[:, None, None] - decay[0]))[..., None]
        pin_ve = vl.elements[np.isin(vl.elements, md.pin_el)]           # viscoelastic pins
        B_ve = B[0][:, np.searchsorted(md.pin_el, pin_ve)]              # their pin maps
    J = N // 2 + 1
    # GMRES runs on the scaled DFT over the instants: s_j X_j with |s X| = |x| (Parseval; the
    # mean and, N even, the Nyquist harmonic once, the others twice), an orthogonal change of
    # variables, so the same iterates as on the sequences; their DC and Nyquist imaginary
    # parts stay zero (a real sequence's)
    s = np.full(J, np.sqrt(2.0 / N))
    s[0] = np.sqrt(1.0 / N)
    real = [0, J - 1] if N % 2 == 0 else [0]
    if N % 2 == 0:
        s[-1] = s[0]
    TuTv = np.stack([tf.Tu, tf.Tv])[:, None]                              # (2, 1, J)
    sWTa, sWr = s * tf.Wr * tf.Ta, s * tf.Wr

    def history(u: np.ndarray) -> np.ndarray:
        """Viscoelastic internal variables (N, n_h) of the displacements u (N, n)."""
        ql = md.local_displacements(u, B[0])[:, vl.elements]             # (N, n_ve, 6)
        w = per_element(Wb, ql).reshape(N, -1, vl.n_branch, 3)          # (N, n_ve, nb, 3)
        return irfft(Th * rfft(w, axis=0), N, axis=0).reshape(N, -1)

    def states(Y: np.ndarray) -> tuple[np.ndarray, ...]:
        u, v, a = irfft(np.stack([tf.Tu, tf.Tv, tf.Ta])[:, None] * Y, N, axis=2).transpose(
            0, 2, 1)
        return u, v, a, (history(u) if vl.active else np.zeros((N, 0)))

    def residual(Y: np.ndarray) -> np.ndarray:
        """s times the spectrum (n, J) of the equations' left-hand side at the unknown Y: u, v
        and the pin block's a by one inverse FFT, C v + K u and dM_SS a_S by one FFT."""
        uva = np.empty((2 * n + len(S), J), complex)
        np.multiply(TuTv, Y, out=uva[:2 * n].reshape(2, n, J))
        np.multiply(tf.Ta, Y[S], out=uva[2 * n:])
        x = irfft(uva, N, axis=1)
        u, v, aS = x[:n], x[n:2 * n], x[2 * n:]
        q = np.empty((n + len(S), N))
        pair_dot(Cr, v, Kr, u, out=q[:n])
        if vl.active:
            fe = np.zeros((N, md.n_el, 6))
            fe[:, vl.elements] = vl.element_history(history(u.T))
            fe[:, pin_ve] = np.einsum('teji,tej->tei', B_ve, fe[:, pin_ve])
            q[:n] += md.scatter(fe).T
        q[n:] = instant_products(dM, aS)
        Q = rfft(q, axis=1)
        R = Q[:n]
        R *= s
        R += Mr.mean_dot((sWTa * Y).view(float)).view(complex)       # Mbar Ta Y
        R[S] += sWr * Q[n:]
        R[:, real] = R[:, real].real
        return R

    precondition = averaged_preconditioner(md, B[0], Mr, Cr, Kr, tf, N, h)
    fs = rfft(np.ascontiguousarray(f.T), axis=1) * s
    fs[:, real] = fs[:, real].real
    unscale = 1.0 / s
    spectrum = lambda x: x.view(complex).reshape(n, J) * unscale
    w, count = gmres(lambda x: residual(precondition(spectrum(x))).view(float).ravel(),
                     fs.view(float).ravel(), tol, max_iterations,
                     basis=work.get('basis', (BASIS_ROWS, 2 * n * J)))
    Y = precondition(spectrum(w))
    r = np.max(np.abs(irfft(residual(Y) / s, N, axis=1) - f.T)) / np.max(np.abs(f))
    if not r < 1e2 * tol:
        raise SolverError(f'periodic steady state: GMRES reached a residual of {r:.2g} of the '
                          f'load in {count} iterations (near a Floquet multiplier 1?)')
    X = np.concatenate(states(Y), axis=1)
    return PeriodicSolution(np.concatenate([X, X[:1]]), np.concatenate([F, F[:1]]), count,
                            float(r))


def gmres(apply: Callable[[np.ndarray], np.ndarray], b: np.ndarray, tol: float,
          max_iterations: int, restart: int = 60,
          basis: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """x with |apply(x) - b| <= tol |b| (2-norm) by restarted GMRES (Saad & Schultz 1986;
    Arnoldi by classical Gram-Schmidt, repeated when it cancels (Kahan's "twice is enough"):
    when the projection leaves less than 5 % of the vector's norm -- its rounding, ~eps of the
    norm before, is then over 20 eps of the new basis vector; the usual 1/sqrt(2) threshold
    (orthogonality to eps) ran the second pass at every product here, the first pass leaving
    6-25 % of the norm (thesis to 32 elements a span), for no change in the iterations;
    the Hessenberg least-squares problem by Givens rotations updated a column at a time, its
    residual the last entry of the rotated right-hand side: Saad 2003, sec. 6.5.3), and the
    number of products taken.  basis: an array (rows, b.size) for the Krylov basis (grown
    when more rows are needed), overwritten."""
    x, total, target = np.zeros_like(b), 0, tol * np.linalg.norm(b)
    while True:
        r = b - apply(x) if total else b.copy()
        beta = np.linalg.norm(r)
        if beta <= target or total >= max_iterations:
            return x, total
        V = basis if basis is not None and basis.shape[1] == b.size else \
            np.empty((min(restart + 1, BASIS_ROWS), b.size))      # grown when needed
        R = np.zeros((restart, restart))           # the rotated Hessenberg matrix
        cs, sn, g = np.zeros(restart), np.zeros(restart), np.zeros(restart + 1)
        g[0] = beta
        V[0] = r / beta
        for j in range(restart):
            w = apply(V[j])
            total += 1
            norm = np.linalg.norm(w)
            hc = np.zeros(j + 2)
            for _ in range(2):         # a second pass only if the first cancelled > 95 %
                c = V[:j + 1] @ w
                w -= c @ V[:j + 1]
                hc[:j + 1] += c
                hc[j + 1], last = np.linalg.norm(w), norm
                norm = hc[j + 1]
                if norm > 0.05 * last:
                    break
            for i in range(j):                      # the previous rotations on the column
                hc[i], hc[i + 1] = cs[i] * hc[i] + sn[i] * hc[i + 1], \
                    -sn[i] * hc[i] + cs[i] * hc[i + 1]
            rho = np.hypot(hc[j], hc[j + 1])
            cs[j], sn[j] = (hc[j] / rho, hc[j + 1] / rho) if rho > 0 else (1.0, 0.0)
            R[:j + 1, j] = hc[:j + 1]
            R[j, j] = rho
            g[j + 1], g[j] = -sn[j] * g[j], cs[j] * g[j]
            done = abs(g[j + 1]) <= target
            if done or norm == 0.0 or total >= max_iterations:
                break
            if j + 1 == len(V):
                V = np.concatenate([V, np.empty((min(len(V), restart + 1 - len(V)), b.size))])
            V[j + 1] = w / norm
        y = np.linalg.solve(R[:j + 1, :j + 1], g[:j + 1]) if R[j, j] != 0 else \
            np.linalg.lstsq(R[:j + 1, :j + 1], g[:j + 1], rcond=None)[0]
        x = x + y @ V[:j + 1]
        if done:            # (the true residual may sit a little above: rounding, not Arnoldi)
            return x, total
