"""Output quantities of the elastic solution: gauge readings, axial forces, crank torque.

At each link's gauge point (element k, xi = x/L inside it):
  w       = Nw(xi) q                  transverse elastic displacement in the link frame (the
                                      quantity the thesis plots, Figs. 5-2, 5-4)
  w_rel   = w - (x_g / l) w_B         bending deflection from the chord through the link's two
                                      pins (A or O4 has no elastic translation), what a gauge
                                      calibrated on a simply supported link reports
  strain  = u' - (h/2) w''            surface strain on the gauge face, the face at +h/2 on
                                      the link frame's +y side
  moment  = EI w''                    bending moment [N m]
Axial force of every element F = EA (u2 - u1) / L (tension positive).  Crank torque: the motor
torque T = I_c alpha2 + (r_A x R_A)_z, R_A the force of the crank pin on the coupler, read off
the first coupler element's equation of motion (Wang 1984 loads it as a constraint).
"""

__all__ = ['compute_outputs', 'gauge_readings']

import numpy as np

from .beam import shape_functions


def gauge_readings(model, q_local):
    """Gauge quantities of each link from local element DOFs (T, n_el, 6)."""
    out, offset = {}, 0
    for mesh in model.meshes:
        k = offset + mesh.gauge_element
        _, Nw, _, ddNw = shape_functions(np.array([mesh.gauge_xi]), mesh.L[mesh.gauge_element])
        qk = q_local[:, k]
        w = qk @ Nw[0, 0] if Nw.ndim == 3 else qk @ Nw[0]
        kappa = qk @ (ddNw[0, 0] if ddNw.ndim == 3 else ddNw[0])
        eps_axial = (qk[:, 3] - qk[:, 0]) / mesh.L[mesh.gauge_element]
        h = mesh.depth[mesh.gauge_element]
        w_B = q_local[:, offset + mesh.n_elements - 1, 4]
        out[mesh.name] = {'w': w, 'w_rel': w - mesh.gauge_x / mesh.length * w_B,
                          'strain': eps_axial - 0.5 * h * kappa,
                          'moment': mesh.EI[mesh.gauge_element] * kappa}
        offset += mesh.n_elements
    return out


def compute_outputs(model, st, U, V, A, crank_inertia=0.0):
    """Gauge readings, axial forces (T, n_el) and crank torque (T,) of a solution history."""
    F0 = np.zeros(model.n_el)
    terms = model.terms(st, F0)
    q = model.local_displacements(U, terms.Bp)
    gauges = gauge_readings(model, q)
    axial = model.axial_forces(q)
    # first coupler element: gathered = local (it is not a pin element)
    up = lambda X: np.concatenate([X, np.zeros((X.shape[0], 1))], axis=1)[:, model.dof[0]]
    ue, ve, ae = up(U), up(V), up(A)
    # use the same geometric stiffness the dynamics used for the reaction
    from .newmark import axial_forces_for
    mode = model.cfg.model.axial_force
    Fg = axial if mode in ('lagged', 'iterated') else axial_forces_for(model, st, mode)
    Kg = terms.K[:, 0] + Fg[:, 0, None, None] * model.kg1[0]
    R = (np.einsum('tij,tj->ti', terms.M[:, 0], ae) + np.einsum('tij,tj->ti', terms.C[:, 0], ve)
         + np.einsum('tij,tj->ti', Kg, ue) - terms.f[:, 0])
    c3, s3 = np.cos(st.theta3), np.sin(st.theta3)
    Rx, Ry = c3 * R[:, 0] - s3 * R[:, 1], s3 * R[:, 0] + c3 * R[:, 1]
    a = model.kin.crank
    rx, ry = a * np.cos(st.theta2), a * np.sin(st.theta2)
    torque = crank_inertia * np.asarray(st.alpha2) + rx * Ry - ry * Rx
    return gauges, axial, torque
