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


def gauge_readings(model, q_local, hist=None):
    """Gauge quantities of each link from local element DOFs (T, n_el, 6).

    hist: (T, n_el, 6) viscoelastic internal nodal forces (zero for elastic elements); the
    moment of a viscoelastic gauge element is then (E_inf/E0) EI w'' plus the internal
    variables' end moments interpolated linearly to the gauge (-h[2] at node 1, h[5] at node 2).
    """
    out, offset = {}, 0
    scale = np.ones(model.n_el)
    if hist is not None and model.visco.active:
        scale[model.visco.elements] = model.visco.E_inf / model.visco.E0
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
                          'moment': mesh.EI[mesh.gauge_element] * kappa * scale[k]}
        if hist is not None and scale[k] != 1.0:
            xi = mesh.gauge_xi
            out[mesh.name]['moment'] = out[mesh.name]['moment'] + (
                -(1 - xi) * hist[:, k, 2] + xi * hist[:, k, 5])
        offset += mesh.n_elements
    return out


def compute_outputs(model, st, U, V, A, F, crank_inertia=0.0, H=None):
    """Gauge readings, axial forces (T, n_el) and crank torque (T,) of a solution history.

    U, V, A: (T, n) elastic displacements, velocities, accelerations; F: (T, n_el) the axial
    forces the geometric stiffness used; H: (T, n_h) viscoelastic internal variables.
    """
    Bp = model.pin_maps(st)[0]
    q = model.local_displacements(U, Bp)
    vl = model.visco
    hist, k_scale = None, None
    if vl.active and H is not None and H.shape[1]:
        hist = np.zeros(q.shape)
        hist[:, vl.elements] = vl.element_history(H)
        k_scale = vl.k_scales()
    gauges = gauge_readings(model, q, hist)
    axial = model.axial_forces(q)
    if hist is not None:
        axial = axial * k_scale + hist[..., 3]
    # the first coupler element's equation of motion, its A-translation rows: R_A
    t0 = model.terms(st, F, elements=[0], k_scale=k_scale)
    pad = lambda X: np.concatenate([X, np.zeros((X.shape[0], 1))], axis=1)[:, model.dof[0]]
    R = (np.einsum('tij,tj->ti', t0.M[:, 0], pad(A)) + np.einsum('tij,tj->ti', t0.C[:, 0], pad(V))
         + np.einsum('tij,tj->ti', t0.K[:, 0], pad(U)) - t0.f[:, 0])
    if hist is not None:
        R = R + hist[:, 0]
    c3, s3 = np.cos(st.theta3), np.sin(st.theta3)
    Rx, Ry = c3 * R[:, 0] - s3 * R[:, 1], s3 * R[:, 0] + c3 * R[:, 1]
    a = model.kin.crank
    rx, ry = a * np.cos(st.theta2), a * np.sin(st.theta2)
    torque = crank_inertia * np.asarray(st.alpha2) + rx * Ry - ry * Rx
    return gauges, axial, torque
