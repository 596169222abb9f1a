"""Viscoelastic links in the linkage model: per-element internal variables of a Prony series.

A viscoelastic element (material with relaxation modulus E(t) = E_inf + sum_i E_i e^(-t/tau_i),
E0 = E(0); the SLS is one branch) has the internal force, in its local frame,

    f_int(t) = (E_inf / E0) k q(t) + sum_i h_i(t),   h_i = (E_i / E0) k int e^(-(t-s)/tau_i) q'(s) ds

since the element stiffness k (at E0) scales with the modulus in both EA and EI.  Over a step,
with q linear in time (Taylor, Pister & Goudreau 1970; Simo & Hughes 1998, Ch. 10):

    h_i^(n+1) = d_i h_i^n + (g_i / E0) k (q^(n+1) - q^n),   d_i = e^(-dt/tau_i),
    g_i = E_i (tau_i/dt)(1 - d_i)   ('exact', material.exponential_update_factors),

or the thesis' trapezoidal rule (eqs. 2-2.19..2-2.23, material.trapezoidal_update_factors) in
the same form.  So at t_(n+1) the element looks elastic with the algorithmic modulus
E_alg = E_inf + sum_i g_i, plus a history load from h^n and q^n.  Every h_i lies in the range
of k (the element's three deformation modes: stretch and two bending modes), so it is stored
as h_i = V eta_i with V (6 x 3) an orthonormal basis of that range: 3 internal variables per
element and branch, flattened, extend the integrator's state x = (u, v, a, eta).

This module builds the operators newmark.step_maps needs, vectorised over time:
  Q (T, 6 n_ve, n)   reduced displacements -> local DOFs of the viscoelastic elements
  H (T, n, n_h)      internal variables -> reduced nodal forces (B_e^T V, summed over branches)
  W (n_h, 6 n_ve)    per branch (g_i / E0) V^T k_e: strain-increment gain (needs dt)
"""

__all__ = ['ViscoLayout']

from typing import TYPE_CHECKING

import numpy as np

from fourbar_rig.materials.laws import exponential_update_factors, trapezoidal_update_factors
from fourbar_rig.physics.assembly import per_element

if TYPE_CHECKING:      # the model owns a ViscoLayout: a type-only import, not a cycle
    from fourbar_rig.physics.linkage_fe import FlexibleFourBar


class ViscoLayout:
    """Which elements are viscoelastic, their Prony constants, and the state layout of h."""

    def __init__(self, model: 'FlexibleFourBar', scheme: str = 'exact') -> None:
        self.model = model
        self.scheme = scheme
        mats = [model.element_material[e] for e in range(model.n_el)]
        self.elements = np.array([e for e, m in enumerate(mats) if len(m.E_i)], int)
        self.n_ve = len(self.elements)
        self.n_branch = max([len(mats[e].E_i) for e in self.elements], default=0)
        nb = self.n_branch
        self.E0 = np.array([mats[e].E0 for e in self.elements])
        self.E_inf = np.array([mats[e].E_inf for e in self.elements])
        self.E_i = np.zeros((self.n_ve, nb))
        self.tau_i = np.ones((self.n_ve, nb))
        for j, e in enumerate(self.elements):
            m = mats[e]
            self.E_i[j, :len(m.E_i)] = m.E_i
            self.tau_i[j, :len(m.E_i)] = m.tau_i
        # orthonormal basis of each element's deformation modes (range of k), (n_ve, 6, 3)
        k = model.k[self.elements]
        if self.n_ve:
            _, vecs = np.linalg.eigh(k)
            self.V = vecs[:, :, 3:]
        else:
            self.V = np.zeros((0, 6, 3))
        self.size = 3 * self.n_ve * nb

    @property
    def active(self) -> bool:
        return self.n_ve > 0

    def factors(self, dt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(decay (K, n_ve, nb), gain [Pa] (K, n_ve, nb)) for steps dt (K,)."""
        f = exponential_update_factors if self.scheme == 'exact' else trapezoidal_update_factors
        return f(self.E_i[None], self.tau_i[None], np.asarray(dt, float)[:, None, None])

    def k_scales(self, gain: np.ndarray | None = None) -> np.ndarray:
        """Factor on each element's k: E_inf/E0 (gain None) or E_alg/E0 -> (n_el,) or (K, n_el)."""
        md = self.model
        if gain is None:
            s = np.ones(md.n_el)
            s[self.elements] = self.E_inf / self.E0
            return s
        s = np.ones((gain.shape[0], md.n_el))
        s[:, self.elements] = (self.E_inf + gain.sum(-1)) / self.E0
        return s

    def Q(self, Bp: np.ndarray) -> np.ndarray:
        """(T, 6 n_ve, n): u -> local DOFs of the viscoelastic elements, q_e = Bp_e gather(u)."""
        md, T = self.model, Bp.shape[0]
        out = np.zeros((T, self.n_ve, 6, md.n + 1))
        for j, e in enumerate(self.elements):
            out[:, j][:, :, md.dof[e]] += Bp[:, e]
        return out[..., :-1].reshape(T, 6 * self.n_ve, md.n)

    def H(self, Bp: np.ndarray) -> np.ndarray:
        """(T, n, n_h): internal variables -> reduced forces, sum_i B_e^T h_(e,i)."""
        md, T, nb = self.model, Bp.shape[0], self.n_branch
        out = np.zeros((T, md.n + 1, self.n_ve, nb, 3))
        for j, e in enumerate(self.elements):
            BTV = np.swapaxes(Bp[:, e], -1, -2) @ self.V[j]     # (T, 6 gathered, 3)
            for i in range(nb):
                out[:, md.dof[e], j, i, :] += BTV
        return out[:, :-1].reshape(T, md.n, self.size)

    def W(self, gain: np.ndarray) -> np.ndarray:
        """(K, n_h, 6 n_ve): per step, branch gains (g_i / E0) k_e on local increments."""
        K, nb = gain.shape[0], self.n_branch
        VTk = np.swapaxes(self.V, 1, 2) @ self.model.k[self.elements]     # (n_ve, 3, 6)
        out = np.zeros((K, self.n_ve, nb, 3, self.n_ve, 6))
        for j in range(self.n_ve):
            out[:, j, :, :, j, :] = (gain[:, j, :] / self.E0[j])[..., None, None] * VTk[j]
        return out.reshape(K, self.size, 6 * self.n_ve)

    def decay_diag(self, decay: np.ndarray) -> np.ndarray:
        """(K, n_h) diagonal of the decay operator D."""
        return np.repeat(decay.reshape(decay.shape[0], -1), 3, axis=1)

    def element_history(self, h: np.ndarray) -> np.ndarray:
        """(T, n_h) -> (T, n_ve, 6): internal nodal forces summed over branches."""
        eta = h.reshape(h.shape[0], self.n_ve, self.n_branch, 3).sum(axis=2)
        return per_element(self.V, eta)

    def history_selector(self, j: int) -> np.ndarray:
        """(6, n_h): internal variables -> summed internal nodal forces of element j (local)."""
        sel = np.zeros((6, self.n_ve, self.n_branch, 3))
        sel[:, j, :, :] = self.V[j][:, None, :]
        return sel.reshape(6, self.size)
