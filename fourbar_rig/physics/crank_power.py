"""The motor's torque on the crank of the kineto-elastodynamic model, to first and second order.

For ``coupling: full`` the model (linkage_fe) is exactly Lagrange's equations, in the elastic
coordinates q, of the discretised links' kinetic energy T = 1/2 int rho A |v|^2 (v the absolute
velocity of a material point, its field interpolated by the elements' shape functions N), the
strain energy V = 1/2 sum q_e^T (k + F kG) q_e and the Rayleigh dissipation R = 1/2 sum v_e^T c
v_e of the elastic velocities relative to the link frames (q_e = Bp q, v_e = Bp q' + Bd q with
linkage_fe.pin_maps; at the pin B the local translations are R^T U).  The frames follow the
crank angle theta2, the one coordinate the motor drives; its Lagrange equation is the motor
torque, to all orders in q (T and V are quadratic in q) and without the elastic equations:

    tau = int rho A a . r_theta dx + dV/dtheta2 + dR/dtheta2' + I_c alpha2

a the absolute acceleration of the material, r_theta = dr/dtheta2 at fixed q (the material's
velocity when the frames move at unit crank rate).  Per element, in its link frame (w, al the
link's angular velocity and acceleration, w', v_r', B' = Bd the same at unit crank rate; a_r,
v_r the rigid-body nodal accelerations and velocities; a_e = Bp q'' + 2 Bd q' + Bdd q; J the
+90 deg turn of the displacement field):

    a       = N (a_r + a_e - w^2 q_e) + J N (2 w v_e + al q_e)
    r_theta = N (v_r' + B' q)         + J N (w' q_e)

and, with int rho A N^T N = m, int rho A N^T J N = G (beam.gyroscopic_matrix, skew):

    tau_kinetic = nA^T m nT + w' nA^T G q_e - jA^T G nT + w' jA^T m q_e
                  nA = a_r + a_e - w^2 q_e,  jA = 2 w v_e + al q_e,  nT = v_r' + B' q
    tau_strain  = (B' q)^T (k + F kG) q_e + 1/2 dF/dtheta2 q_e^T kG q_e
    tau_damping = (B' q)^T c v_e,   tau_gravity = -(g^T m nT + w' g^T G q_e)

Damping on the elastic velocities relative to the link frames is the physical choice (a link
turning rigidly with a frozen deflection has no strain rate and dissipates nothing; on the
absolute elastic velocities q' + w J q it would), so the frames do no work on it: the FE pin
reaction this module replaces counted -c q' as a drag force on the material that the motor
pushes against (2.0 mJ a revolution on steel_342rpm, 27 times the dissipation).  The geometric
stiffness' force F is the quasi-static axial response to the rigid-body loads, at constant
crank speed a function of the crank angle; 1/2 dF/dt q^T kG q is the power the axial field,
driven by the pins, feeds into the bending through the foreshortening (the cubic strain energy
1/2 int EA u' w'^2 with u' = F / EA), hence the term 1/2 dF/dtheta2 q^T kG q of the torque.
The energy theorem dE/dt = tau theta2' - D (E = T + V, D = 2 R = sum v_e^T c v_e) then makes
the motor's work over a steady revolution equal the dissipation (test/physics/
test_validation.py, which derives the elastic equations' own balance).

To first order in q (``first_order_torque``, the ``crank_torque`` output, affine in the state)
the torque is purely inertial: tau_0 (the rigid linkage's) plus the terms of tau_kinetic and
tau_gravity linear in q.  Its work over a steady revolution is that of the rigid-body inertia
loads f = -m a_r on the elastic velocities, int q'^T f dt (tau_1 theta2' = dT_1/dt + q'^T f,
T_1 the part of T linear in q, whose Lagrange expression in q is -f): 0.096 mJ on
steel_342rpm (Newmark, 1 deg) against 0.075 mJ dissipated; the second-order terms carry the
rest of the balance.
"""

__all__ = ['TorqueTerms', 'motor_torque', 'first_order_torque', 'first_order_torque_rows',
           'axial_force_slope']

from dataclasses import dataclass

import numpy as np

from fourbar_rig.errors import SolverError
from fourbar_rig.physics import beam
from fourbar_rig.physics.kinematics import LinkageState
from fourbar_rig.physics.linkage_fe import FlexibleFourBar
from fourbar_rig.physics.newmark import axial_forces_for


@dataclass(frozen=True)
class TorqueTerms:
    """The motor's torque [N m] at each instant (T,), by origin (module docstring)."""
    kinetic: np.ndarray
    strain: np.ndarray
    damping: np.ndarray
    gravity: np.ndarray
    crank: np.ndarray

    @property
    def total(self) -> np.ndarray:
        return self.kinetic + self.strain + self.damping + self.gravity + self.crank


def _unit_rate(model: FlexibleFourBar, st: LinkageState, pins_only: bool = False) -> tuple:
    """(w' (T, n_el, 1), v_r' (T, n_el, 6), B' (T, n_el, 6, 6)): link rates, rigid nodal
    velocities and pin-map derivative per unit crank rate (d/dtheta2); with ``pins_only``,
    B' of the pin elements only (T, 2, 6, 6) (pin_element_maps)."""
    s1 = model.rigid(st.theta2, np.ones_like(np.asarray(st.theta2, float)), 0.0)
    B1 = model.pin_element_maps(s1)[1] if pins_only else model.pin_maps(s1)[1]
    return model.link_rates(s1)[1][..., None], model.rigid_nodal_velocities(s1), B1


def _gyroscopic(model: FlexibleFourBar) -> np.ndarray:
    """int rho A N^T J N dx of every element (the kinetic energy's, whatever ``coupling``)."""
    return model.G if model.cfg.model.coupling == 'full' else \
        beam.gyroscopic_matrix(model.rhoA, model.L)


def _apply(model: FlexibleFourBar, X: np.ndarray, B: np.ndarray) -> np.ndarray:
    """B_e of every element on the gathered X: (T, n), (T, n_el, 6, 6) -> (T, n_el, 6) (also
    for Bd, Bdd, B', which vanish off the pin elements: local_displacements takes Bp only)."""
    return np.einsum('teij,ejt->tei', B, model.gather(np.atleast_2d(X).T))


def _dot(x: np.ndarray, M: np.ndarray, y: np.ndarray) -> np.ndarray:
    """sum_e x_e^T M_e y_e: (T, n_el, 6), (n_el, 6, 6), (T, n_el, 6) -> (T,)."""
    return np.einsum('tei,eij,tej->t', x, M, y)


def _gravity(model: FlexibleFourBar, st: LinkageState, like: np.ndarray) -> np.ndarray:
    return model.gravity_nodal(st) if any(model.cfg.model.gravity) else np.zeros_like(like)


def motor_torque(model: FlexibleFourBar, st: LinkageState, U: np.ndarray, V: np.ndarray,
                 A: np.ndarray, F: np.ndarray, F_theta: np.ndarray,
                 crank_inertia: float = 0.0) -> TorqueTerms:
    """The motor's torque [N m] to all orders in the elastic coordinates (module docstring).

    U, V, A: (T, n) elastic displacements, velocities, accelerations at the rigid states
    ``st``; F, F_theta: (T, n_el) the geometric stiffness' axial forces [N] and their
    derivative with respect to the crank angle [N/rad] (``axial_force_slope``)."""
    if model.visco.active:
        raise SolverError('the second-order motor torque is derived for elastic links; this '
                          'model has viscoelastic internal variables')
    if model.cfg.model.coupling != 'full':
        raise SolverError("the motor torque is the Lagrange equation of coupling 'full'")
    _, w, al = (x[..., None] for x in model.link_rates(st))
    w1, vr1, B1 = _unit_rate(model, st)
    Bp, Bd, Bdd = model.pin_maps(st)
    loc = lambda X, B: _apply(model, X, B)
    q, B1q = loc(U, Bp), loc(U, B1)
    v = loc(V, Bp) + loc(U, Bd)
    a = loc(A, Bp) + 2.0 * loc(V, Bd) + loc(U, Bdd)
    m, G = model.m, _gyroscopic(model)
    nA = model.rigid_nodal_accelerations(st) + a - w ** 2 * q
    jA = 2.0 * w * v + al * q
    nT = vr1 + B1q
    kinetic = _dot(nA, m, nT) + _dot(w1 * nA, G, q) - _dot(jA, G, nT) + _dot(w1 * jA, m, q)
    F, F_theta = np.asarray(F, float), np.asarray(F_theta, float)
    strain = (_dot(B1q, model.k, q) + np.einsum('tei,te,eij,tej->t', B1q, F, model.kg1, q)
              + 0.5 * np.einsum('te,tei,eij,tej->t', F_theta, q, model.kg1, q))
    g = _gravity(model, st, q)
    gravity = -(_dot(g, m, nT) + _dot(g, G, w1 * q))
    crank = crank_inertia * np.broadcast_to(np.asarray(st.alpha2, float), kinetic.shape)
    return TorqueTerms(kinetic, strain, _dot(B1q, model.c, v), gravity, crank)


def first_order_torque(model: FlexibleFourBar, st: LinkageState,
                       crank_inertia: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The motor torque to first order in q as an affine function of (u, v, a):
    tau = H @ (u, v, a) + h, H (T, 3n), h (T,) [N m] (module docstring).  Inertial only, so
    it holds for viscoelastic links too."""
    rows, h = first_order_torque_rows(model, st, crank_inertia)
    return np.moveaxis(model.scatter(rows), 0, 1).reshape(rows.shape[1], -1), h


def first_order_torque_rows(model: FlexibleFourBar, st: LinkageState,
                            crank_inertia: float = 0.0,
                            B: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
                            ) -> tuple[np.ndarray, np.ndarray]:
    """first_order_torque element by element: rows (3, T, n_el, 6) on the gathered u, v, a
    (model.gather) and h (T,), so tau = sum over elements of rows . (u_e, v_e, a_e) + h --
    for a history of states, without the assembled (T, 3n) H.  B: the pin elements' maps at
    ``st`` (pin_element_maps), if the caller has them."""
    _, w, al = (x[..., None] for x in model.link_rates(st))
    w1, vr1, B1 = _unit_rate(model, st, pins_only=True)
    Bp, Bd, Bdd = B if B is not None else model.pin_element_maps(st)   # (T, 2, 6, 6)
    ar = model.rigid_nodal_accelerations(st)
    gravity = any(model.cfg.model.gravity)
    # M_e x_e for every element as one BLAS product per element over the instants
    mv = lambda M, x: np.matmul(np.swapaxes(x, 0, 1), np.swapaxes(M, 1, 2)).swapaxes(0, 1)
    m, G = model.m, _gyroscopic(model)
    c_a = mv(m, vr1)                                          # on a_e
    Gv = mv(G, vr1)
    c_q = -w ** 2 * c_a - w1 * mv(G, ar) - al * Gv            # on q_e
    if gravity:
        g = model.gravity_nodal(st)
        c_q += w1 * mv(G, g)
        ar = ar - g                                           # (a_r - g below)
    c_B = mv(m, ar)                                           # on B' q
    c_v = -2.0 * w * Gv                                       # on v_e
    # on (u, v, a): B^T of each; the pin maps are the identity (Bd = Bdd = 0) off the pin
    rows = np.stack([c_q, c_v, c_a])
    p = model.pin_el
    T_ = lambda B, c: (np.swapaxes(B, -1, -2) @ c[:, p, :, None])[..., 0]  # B^T c at the pin
    rows[0][:, p] = T_(Bp, c_q) + T_(B1, c_B) + T_(Bd, c_v) + T_(Bdd, c_a)
    rows[1][:, p] = T_(Bp, c_v) + 2.0 * T_(Bd, c_a)
    rows[2][:, p] = T_(Bp, c_a)
    h = (np.einsum('tei,tei->t', ar, c_a)
         + crank_inertia * np.broadcast_to(np.asarray(st.alpha2, float), c_a.shape[:1]))
    return rows, h


def axial_force_slope(model: FlexibleFourBar, st: LinkageState, mode: str,
                      dtheta: float = 1e-5) -> np.ndarray:
    """dF/dtheta2 [N/rad], (T, n_el), of the linear model's geometric-stiffness force
    ('quasistatic' or 'none') at the crank states ``st`` (speed and acceleration held), by
    central differences over +-dtheta [rad]: F is smooth in the crank angle, the truncation
    error is ~dtheta^2 / 6 of its second derivative, 1e-11 relative here."""
    th = np.atleast_1d(np.asarray(st.theta2, float))
    Fp, Fm = (axial_forces_for(model, model.rigid(th + s, st.omega2, st.alpha2), mode)
              for s in (dtheta, -dtheta))
    return (Fp - Fm) / (2.0 * dtheta)
