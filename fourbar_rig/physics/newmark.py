"""Time integration of the linkage's equations of motion: Newmark and generalized-alpha.

Newmark's average-acceleration rule (beta = 1/4, gamma = 1/2; Newmark 1959, the thesis' choice)
is the default; the generalized-alpha method of Chung & Hulbert (1993, J. Appl. Mech. 60:371)
with spectral radius rho_inf at infinite frequency adds controllable numerical dissipation
(rho_inf = 1 recovers average acceleration).  Both are second-order accurate.  Residual form
with time-varying matrices (M, C, K and f evaluated at each end of the step):

  (1-am) M1 a1 + am M0 a0 + (1-af)(C1 v1 + K1 u1 - f1) + af (C0 v0 + K0 u0 - f0) = 0
  u1 = u0 + dt v0 + dt^2 ((1/2 - beta) a0 + beta a1),  v1 = v0 + dt ((1 - gamma) a0 + gamma a1)

The step's algebra (scheme coefficients, effective matrix, right-hand side, update) is
`step_algebra`'s, shared with the banded, crank-angle-grid and ring-down steppers.
The crank motion is prescribed, so with a geometric stiffness that does not depend on the
elastic solution the equations are linear and each step is an affine map x1 = A x0 + b of the
state x = (u, v, a).  `step_maps` builds those maps for many steps at once (vectorised over
time); `propagate` applies them.  That is the fast path, used for every run whose axial force
is 'quasistatic' (the static response to the rigid-body inertia loads, the default) or 'none'.

`Integrator` steps one at a time and also handles the geometric stiffness that follows the
elastic solution: 'lagged' (the previous step's axial forces, as the thesis does) and
'iterated' (fixed-point iterated within the step to 1e-10 relative).
"""

__all__ = ['Scheme', 'StepOperators', 'step_operators', 'step_maps', 'propagate', 'Integrator',
           'StepState']

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Optional

import numpy as np

from fourbar_rig.errors import SolverError
from fourbar_rig.physics.step_algebra import (Scheme, affine_maps, correct, effective_matrix,
                                              history_operators, predict, residual_rhs,
                                              step_load)

if TYPE_CHECKING:      # the model's own modules import this one
    from fourbar_rig.physics.kinematics import LinkageState
    from fourbar_rig.physics.linkage_fe import FlexibleFourBar

CrankMotion = Callable[[Any], tuple[Any, Any, Any]]
"""t [s] -> (theta2 [rad], omega2 [rad/s], alpha2 [rad/s^2]) of the crank."""


def dense_terms(model: 'FlexibleFourBar', st: 'LinkageState', F: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, Any]:
    t = model.terms(st, F)
    return model.dense(t.M), model.dense(t.C), model.dense(t.K), model.scatter(t.f), t


def axial_forces_for(model: 'FlexibleFourBar', st: 'LinkageState', mode: str) -> np.ndarray:
    """Geometric-stiffness axial forces (T, n_el) for the linear modes."""
    if mode == 'none':
        return np.zeros((np.atleast_1d(st.theta2).shape[0], model.n_el))
    if mode == 'quasistatic':
        return model.quasistatic_axial_forces(st)
    raise SolverError(f"axial_force = {mode!r} makes the model nonlinear; step maps need "
                      f"'quasistatic' or 'none' (use Integrator)")


def _slice_state(st, sl):
    return type(st)(*(np.atleast_1d(getattr(st, f))[sl] for f in st.__dataclass_fields__))


@dataclass
class StepOperators:
    """The steps t[k] -> t[k+1] as a1 = G[k] x0 + g[k] (x0 = (u, v, a[, h]) at t[k], a1 the
    acceleration at t[k+1]) and, with viscoelastic links, the internal-variable update
    h1 = Dd[k] h0 + WQ1[k] u1 - WQ0[k] u0 (viscoelastic.py); with the update of (u, v, a)
    (step_algebra.update_coefficients) that is the whole step, without its dense N x N map."""
    h: np.ndarray                    # (K,) step lengths [s]
    G: np.ndarray                    # (K, n, N)
    g: np.ndarray                    # (K, n)
    mats: tuple                      # (M, C, K, f, F) at every instant (K+1, ...)
    WQ0: Optional[np.ndarray] = None     # (K, n_h, n)
    WQ1: Optional[np.ndarray] = None     # (K, n_h, n)
    Dd: Optional[np.ndarray] = None      # (K, n_h)


def step_operators(model: Any, t: np.ndarray, crank: Callable, scheme: Scheme,
                   axial_force: str = 'quasistatic') -> StepOperators:
    """StepOperators of the steps t[k] -> t[k+1] (K+1 instants) for a prescribed crank motion
    (crank: callable t -> (theta2, omega2, alpha2), vectorised)."""
    t = np.asarray(t, float)
    st = model.rigid(*crank(t))
    F = axial_forces_for(model, st, mode=axial_force)
    vl = model.visco
    dts = np.diff(t)
    if vl.active:
        decay, gain = vl.factors(dts)
        terms = model.terms(st, F, k_scale=vl.k_scales())
        M, C, K = model.dense(terms.M), model.dense(terms.C), model.dense(terms.K)
        f = model.scatter(terms.f)
        K1 = model.dense(model.terms(_slice_state(st, slice(1, None)), F[1:],
                                     k_scale=vl.k_scales(gain)).K)
        Q, H, W = vl.Q(terms.Bp), vl.H(terms.Bp), vl.W(gain)
        Dd = vl.decay_diag(decay)
    else:
        M, C, K, f, terms = dense_terms(model, st, F)
        K1 = K[1:]
    M0, C0, K0, f0 = M[:-1], C[:-1], K[:-1], f[:-1]
    M1, C1, f1 = M[1:], C[1:], f[1:]
    S = effective_matrix(scheme, dts, M1, C1, K1)
    Ru, Rv, Ra = history_operators(scheme, dts, M0, C0, K0, M1, C1, K1)
    rf = step_load(scheme, f0, f1)
    cols = [Ru, Rv, Ra]
    if vl.active:
        WQ0, WQ1 = W @ Q[:-1], W @ Q[1:]
        af = scheme.alpha_f
        Ru += (1 - af) * H[1:] @ WQ0
        cols = [Ru, Rv, Ra, -(af * H[:-1] + (1 - af) * H[1:] * Dd[:, None, :])]
    N = model.state_size
    sol = np.linalg.solve(S, np.concatenate(cols + [rf[..., None]], axis=-1))
    ops = StepOperators(dts, sol[..., :N], sol[..., N], (M, C, K, f, F))
    if vl.active:
        ops.WQ0, ops.WQ1, ops.Dd = WQ0, WQ1, Dd
    return ops


def step_maps(model: Any, t: np.ndarray, crank: Callable, scheme: Scheme,
              axial_force: str = 'quasistatic') -> tuple[np.ndarray, np.ndarray, tuple]:
    """Affine maps of the steps t[k] -> t[k+1] for a prescribed crank motion.

    t: (K+1,) instants [s]; crank: callable t -> (theta2, omega2, alpha2), vectorised.
    Returns A (K, N, N), b (K, N) with x[k+1] = A[k] x[k] + b[k], x = (u, v, a[, h]) of size
    N = model.state_size (h: viscoelastic internal variables, see viscoelastic.py), and the
    matrices at every instant (M, C, K, f, F) for initial conditions and outputs.
    """
    ops = step_operators(model, t, crank, scheme, axial_force)
    n = model.n
    Auva, buva = affine_maps(scheme, ops.h, ops.G, ops.g)
    rows, b = [Auva], [buva]
    if ops.WQ0 is not None and ops.WQ1 is not None and ops.Dd is not None:
        Hrow = ops.WQ1 @ Auva[:, :n]
        Hrow[..., :n] -= ops.WQ0
        Hrow[..., 3 * n:] += ops.Dd[:, :, None] * np.eye(model.visco.size)
        rows.append(Hrow)
        b.append(np.einsum('kij,kj->ki', ops.WQ1, buva[:, :n]))
    A = np.concatenate(rows, axis=-2)
    return A, np.concatenate(b, axis=-1), ops.mats


def consistent_acceleration(M: np.ndarray, C: np.ndarray, K: np.ndarray, f: np.ndarray,
                            u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """a with M a = f - C v - K u (dense matrices of one instant)."""
    return np.linalg.solve(M, f - C @ v - K @ u)


def propagate(A: np.ndarray, b: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """x[k+1] = A[k] x[k] + b[k] for k = 0..K-1; returns (K+1, 3n)."""
    X = np.empty((A.shape[0] + 1, x0.shape[0]))
    X[0] = x = x0
    for k in range(A.shape[0]):
        x = A[k] @ x + b[k]
        X[k + 1] = x
    return X


@dataclass
class StepState:
    t: float
    u: np.ndarray
    v: np.ndarray
    a: np.ndarray
    F: np.ndarray          # axial forces used at t
    Ma: np.ndarray         # M(t) a(t)
    r: np.ndarray          # C v + K u - f at t


class Integrator:
    """Step-by-step integration for any axial-force mode (also the nonlinear ones).

    crank: callable t [s] -> (theta2 [rad], omega2 [rad/s], alpha2 [rad/s^2]).
    """

    def __init__(self, model: 'FlexibleFourBar', crank: CrankMotion, scheme: Scheme | None = None,
                 axial_force: str | None = None) -> None:
        self.model, self.crank = model, crank
        self.scheme = scheme or Scheme.from_config(model.cfg.integration)
        self.axial = axial_force or model.cfg.model.axial_force
        self.iterations = 0
        if model.visco.active:
            raise SolverError('the step-by-step Integrator has no viscoelastic internal '
                              "variables; use axial_force 'quasistatic' or 'none' (step maps)")

    def _F(self, st, u, Bpin=None):
        """Axial forces [N] (n_el,) at one instant: the linear mode's, or those of the
        displacements u (Bpin: the instant's pin element maps, if the caller has them)."""
        md = self.model
        if self.axial in ('none', 'quasistatic'):
            return axial_forces_for(md, st, self.axial)[0]
        if Bpin is None:
            Bpin = md.pin_element_maps(st)[0]
        return md.axial_forces(md.local_displacements(u, Bpin))[0]

    def _matrices(self, t, u_for_F, F=None):
        st = self.model.rigid(*self.crank(t))
        F = self._F(st, u_for_F) if F is None else F
        M, C, K, f, _ = dense_terms(self.model, st, F)
        return st, F, M[0], C[0], K[0], f[0]

    def initial(self, t0: float, u0: np.ndarray | None = None, v0: np.ndarray | None = None,
                a0: np.ndarray | None = None) -> 'StepState':
        """State at t0; by default the start from rest (zero elastic displacement, velocity)
        with the acceleration that satisfies the equation of motion there."""
        n = self.model.n
        u = np.zeros(n) if u0 is None else np.array(u0, float)
        v = np.zeros(n) if v0 is None else np.array(v0, float)
        _, F, M, C, K, f = self._matrices(t0, u)
        a = consistent_acceleration(M, C, K, f, u, v) if a0 is None else np.array(a0, float)
        return StepState(t0, u, v, a, F, M @ a, C @ v + K @ u - f)

    def _geometric(self, Bpin: np.ndarray) -> np.ndarray:
        """Each element's stiffness per newton of axial force at one instant, (n_el, 6, 6) in
        gathered coordinates: kG, and B^T kG B for the pin elements (Bpin: their maps; the
        F kG term of linkage_fe.frame_matrices through pin_transform; K is linear in F)."""
        md = self.model
        kg = md.kg1.copy()
        B = Bpin[0]
        kg[md.pin_el] = np.swapaxes(B, -1, -2) @ md.kg1[md.pin_el] @ B
        return kg

    def step(self, s: 'StepState', t1: float) -> 'StepState':
        """One step from state s to time t1 [s]; returns the new StepState.  'iterated': the
        axial forces of the new displacements until they change by <= 1e-10 of the largest;
        each iteration's K is the first one's plus the geometric stiffness of the change in F
        (K is linear in F), not a new assembly of the instant (an iterated steady state at
        2 deg: 13.1 -> 3.0 s)."""
        sc, md = self.scheme, self.model
        dt = t1 - s.t
        u_p, v_p = predict(sc, dt, s.u, s.v, s.a)
        iterated = self.axial == 'iterated'
        st = md.rigid(*self.crank(t1))
        Bpin = md.pin_element_maps(st)[0] if self.axial in ('lagged', 'iterated') else None
        F = F0 = self._F(st, s.u, Bpin)
        M, C, K0, f = (x[0] for x in dense_terms(md, st, F)[:4])
        kg = self._geometric(Bpin) if iterated else None
        K = K0
        for i in range(50 if iterated else 1):
            if i:
                K = K0 + md.dense((F - F0)[..., None, None] * kg)
            S = effective_matrix(sc, dt, M, C, K)
            a = np.linalg.solve(S, residual_rhs(sc, s.Ma, s.r, C @ v_p + K @ u_p - f))
            u, v = correct(sc, dt, u_p, v_p, a)
            if not iterated:
                break
            F_new = self._F(st, u, Bpin)
            self.iterations += 1
            change = np.max(np.abs(F_new - F))
            F = F_new
            if change <= 1e-10 * max(1.0, np.max(np.abs(F))):
                break
        else:
            raise SolverError(f'axial force iteration did not converge at t = {t1:.6g} s '
                              f'(last change {change:.3g} N after 50 iterations)')
        return StepState(t1, u, v, a, F, M @ a, C @ v + K @ u - f)
