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
torque to first order in the elastic displacements, the crank angle's Lagrange equation
(crank_power.first_order_torque; crank_power.motor_torque gives it to second order, which the
energy balance over a revolution needs).  It replaced the pin reaction of the first coupler
element's equation, which counted the mass-proportional damping as a drag the frames work against.
"""

__all__ = ['compute_outputs', 'gauge_readings']

from functools import lru_cache

import numpy as np

from fourbar_rig.physics.beam import shape_functions
from fourbar_rig.physics.crank_power import first_order_torque, first_order_torque_rows
from fourbar_rig.physics.kinematics import LinkageState
from fourbar_rig.physics.linkage_fe import FlexibleFourBar

Gauges = dict[str, dict[str, np.ndarray]]
"""Gauge quantities by link, then by name ('w', 'w_rel', 'strain', 'moment'): arrays (T,)."""


@lru_cache(maxsize=64)
def _gauge_rows(xi: float, L: float) -> tuple[np.ndarray, np.ndarray]:
    """Rows (6,) of Nw and d2Nw/dx2 at xi of an element of length L [m]: a gauge's fixed
    interpolation, computed once (the real-time rig reads its gauges ~20 times a second; the
    shape functions were ~17 % of a tick's fixed cost).  Read-only arrays."""
    _, Nw, _, ddNw = shape_functions(np.array([xi]), L)
    rows = (Nw[0, 0] if Nw.ndim == 3 else Nw[0]).copy(), \
        (ddNw[0, 0] if ddNw.ndim == 3 else ddNw[0]).copy()
    for r in rows:
        r.setflags(write=False)
    return rows


def gauge_readings(model: FlexibleFourBar, q_local: np.ndarray,
                   hist: np.ndarray | None = None) -> Gauges:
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
        Nw, ddNw = _gauge_rows(float(mesh.gauge_xi), float(mesh.L[mesh.gauge_element]))
        qk = q_local[:, k]
        w = qk @ Nw
        kappa = qk @ ddNw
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


def compute_outputs(model: FlexibleFourBar, st: LinkageState, U: np.ndarray, V: np.ndarray,
                    A: np.ndarray, crank_inertia: float = 0.0, H: np.ndarray | None = None
                    ) -> tuple[Gauges, np.ndarray, np.ndarray]:
    """Gauge readings, axial forces (T, n_el) and crank torque (T,) of a solution history.

    U, V, A: (T, n) elastic displacements, velocities, accelerations; H: (T, n_h) viscoelastic
    internal variables.  No output depends on the geometric stiffness' axial forces (the
    first-order torque is inertial), so none are asked for.
    """
    B = model.pin_element_maps(st)
    q = model.local_displacements(U, B[0])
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
    rows, ht = first_order_torque_rows(model, st, crank_inertia, B)
    uva = np.stack([U, V, A])                                           # (3, T, n)
    uva = np.concatenate([uva, np.zeros(uva.shape[:2] + (1,))], axis=2)[:, :, model.dof]
    torque = np.einsum('ktei,ktei->t', rows, uva) + ht
    return gauges, axial, torque


def output_names(model: FlexibleFourBar) -> list[str]:
    """Names of the rows of output_operator, in order."""
    names = [f'{m.name}.{q}' for m in model.meshes for q in ('w', 'w_rel', 'strain', 'moment')]
    return names + ['crank_torque'] + [f'axial_force.{e}' for e in range(model.n_el)]


def output_operator(model: FlexibleFourBar, st: LinkageState,
                    crank_inertia: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Every output as an affine function of the state: y[t] = H[t] x[t] + h[t].

    x = (u, v, a[, h_visco]) of size model.state_size; rows as output_names(model).  Same
    quantities as compute_outputs (tested equal), built once so that whole revolutions of
    outputs are one product with the one-revolution maps.  Returns H (T, n_out, N), h (T, n_out).
    """
    n, N, ne = model.n, model.state_size, model.n_el
    T = np.atleast_1d(st.theta2).shape[0]
    Bp = model.pin_maps(st)[0]
    onehot = np.zeros((ne, 6, n + 1))
    onehot[np.arange(ne)[:, None], np.arange(6)[None, :], model.dof] = 1.0
    onehot = onehot[..., :n]

    def local_rows(e):                     # (T, 6, n): u -> local DOFs of element e
        return np.einsum('tij,jn->tin', Bp[:, e], onehot[e])

    vl = model.visco
    scale = np.ones(ne)
    if vl.active:
        scale[vl.elements] = vl.E_inf / vl.E0
    hcol = {e: vl.history_selector(j)        # element -> (6, n_h) its summed history forces
            for j, e in enumerate(vl.elements if vl.active else [])}
    H = np.zeros((T, len(output_names(model)), N))
    h0 = np.zeros((T, H.shape[1]))
    row, offset = 0, 0
    for mesh in model.meshes:
        k = offset + mesh.gauge_element
        Nw, ddNw = _gauge_rows(float(mesh.gauge_xi), float(mesh.L[mesh.gauge_element]))
        Lk = local_rows(k)
        LB = local_rows(offset + mesh.n_elements - 1)
        w = np.einsum('i,tin->tn', Nw, Lk)
        kappa = np.einsum('i,tin->tn', ddNw, Lk)
        h = mesh.depth[mesh.gauge_element]
        eps = (Lk[:, 3] - Lk[:, 0]) / mesh.L[mesh.gauge_element]
        H[:, row, :n] = w
        H[:, row + 1, :n] = w - mesh.gauge_x / mesh.length * LB[:, 4]
        H[:, row + 2, :n] = eps - 0.5 * h * kappa
        H[:, row + 3, :n] = mesh.EI[mesh.gauge_element] * scale[k] * kappa
        if k in hcol:
            xi = mesh.gauge_xi
            H[:, row + 3, 3 * n:] = -(1 - xi) * hcol[k][2] + xi * hcol[k][5]
        row += 4
        offset += mesh.n_elements
    # crank torque: the motor torque to first order (crank_power), affine in (u, v, a)
    H[:, row, :3 * n], h0[:, row] = first_order_torque(model, st, crank_inertia)
    row += 1
    # axial forces of every element
    ea_l = model.EA / model.L * scale
    const = ea_l[:, None] * (onehot[:, 3] - onehot[:, 0])         # (n_el, n)
    H[:, row:row + ne, :n] = const
    for e in model.pin_el:
        Le = local_rows(e)
        H[:, row + e, :n] = ea_l[e] * (Le[:, 3] - Le[:, 0])
    for e, sel_h in hcol.items():
        H[:, row + e, 3 * n:] = sel_h[3]
    return H, h0
