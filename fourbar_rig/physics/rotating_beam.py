"""A uniform beam clamped to a hub of prescribed angle: the spin-up benchmark's model.

The beam of Kane, Ryan & Banerjee (1987, J. Guid. Control Dyn. 10:139) and Simo & Vu-Quoc
(1986, J. Appl. Mech. 53:855, "On the dynamics of flexible beams under large overall
motions -- the plane case, Part II"), a cantilever of length L clamped at the hub's axis,
spun up by the hub angle

    theta(t) = (w_s / T_s) (t^2 / 2 + (T_s / 2 pi)^2 (cos(2 pi t / T_s) - 1))   t < T_s
    theta(t) = w_s (t - T_s / 2)                                                t >= T_s

(`spin_up`).  It is modelled exactly as a link of the four-bar (linkage_fe): elastic
displacements in the hub's rotating frame, the Hermite elements of beam.py, the
rotating-frame terms and the geometric stiffness of linkage_fe.frame_matrices, the rigid-body
nodal accelerations (-w^2 x, a x, a) as loads, and the quasi-static axial force (the static
response to those loads, K0 u = f) in the geometric stiffness.  `RotatingBeam` offers the
interface newmark.step_maps integrates (rigid, terms, dense, scatter, ...), so the benchmark
also runs through the linkage's time integration.  Unknowns: the 3 n DOFs of nodes 1..n
(node 0 is clamped).
"""

__all__ = ['HubState', 'RotatingBeam', 'spin_up']

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from fourbar_rig.physics import beam
from fourbar_rig.physics.assembly import ElementAssembly
from fourbar_rig.physics.linkage_fe import Terms, frame_matrices


def spin_up(omega_s: float, T_s: float) -> Callable:
    """The smooth spin-up to omega_s [rad/s] over T_s [s]: callable t [s] -> (theta [rad],
    omega [rad/s], alpha [rad/s^2]), vectorised."""
    def hub(t):
        t = np.asarray(t, float)
        c = 2.0 * math.pi / T_s
        up = t < T_s
        th = np.where(up, omega_s / T_s * (t ** 2 / 2 + (np.cos(c * t) - 1) / c ** 2),
                      omega_s * (t - T_s / 2))
        w = np.where(up, omega_s / T_s * (t - np.sin(c * t) / c), omega_s)
        a = np.where(up, omega_s / T_s * (1 - np.cos(c * t)), 0.0)
        return th, w, a
    return hub


@dataclass(frozen=True)
class HubState:
    """Hub angle [rad], speed [rad/s], acceleration [rad/s^2], arrays of shape (T,)."""
    theta2: np.ndarray
    omega2: np.ndarray
    alpha2: np.ndarray


class _NoInternalVariables:
    active = False
    size = 0


class RotatingBeam(ElementAssembly):
    """n equal elements of a uniform beam (EA [N], EI [N m^2], rhoA [kg/m], length [m])
    clamped at x = 0 to the hub; damping C = a_m M (a_m [1/s]).
    geometric_stiffness=False drops F kG (the linear model that misses the stiffening)."""

    def __init__(self, length: float, EA: float, EI: float, rhoA: float, elements: int,
                 damping: float = 0.0, geometric_stiffness: bool = True) -> None:
        ne = int(elements)
        self.n_el, self.n = ne, 3 * ne
        self.L = np.full(ne, length / ne)
        self.x0 = np.arange(ne) * (length / ne)
        self.EA = np.full(ne, float(EA))
        self.EI = np.full(ne, float(EI))
        self.m = beam.mass_matrix(np.full(ne, float(rhoA)), self.L)
        self.k = beam.stiffness_matrix(self.EA, np.full(ne, float(EI)), self.L)
        self.kg1 = beam.geometric_stiffness_matrix(self.L) * float(geometric_stiffness)
        self.c = damping * self.m
        self.G = beam.gyroscopic_matrix(np.full(ne, float(rhoA)), self.L)
        self.cD = np.zeros_like(self.m)
        self.visco = _NoInternalVariables()
        self.state_size = 3 * self.n
        node = [[self.n] * 3] + [[3 * i - 3, 3 * i - 2, 3 * i - 1] for i in range(1, ne + 1)]
        self.dof = np.array([node[e] + node[e + 1] for e in range(ne)])  # node 0 clamped
        self.tip = self.n - 2                          # transverse DOF of the last node

    def rigid(self, theta: np.ndarray, omega: np.ndarray, alpha: np.ndarray) -> HubState:
        """The hub state at instants (arrays [rad], [rad/s], [rad/s^2])."""
        return HubState(*(np.atleast_1d(np.asarray(x, float)) for x in (theta, omega, alpha)))

    def rigid_nodal_accelerations(self, st: HubState) -> np.ndarray:
        """(T, n_el, 6): (-w^2 x, a x, a) at both nodes of every element, hub frame."""
        w, a = st.omega2[:, None], st.alpha2[:, None]
        x1, x2 = self.x0, self.x0 + self.L
        return np.stack([-w ** 2 * x1, a * x1, a + 0 * x1, -w ** 2 * x2, a * x2, a + 0 * x2],
                        -1)

    def terms(self, st: HubState, F: np.ndarray, elements: object = None,
              k_scale: object = None) -> Terms:
        """M, C, K (T, n_el, 6, 6) and loads (T, n_el, 6) as FlexibleFourBar.terms; k_scale
        (n_el,): factor on each element's material stiffness (``elements`` exists for its
        interface and is not used)."""
        T = st.omega2.shape[0]
        w4, a4 = st.omega2[:, None, None, None], st.alpha2[:, None, None, None]
        F = np.broadcast_to(np.asarray(F, float), (T, self.n_el))[..., None, None]
        k = self.k if k_scale is None else self.k * np.asarray(k_scale, float)[:, None, None]
        C, K = frame_matrices(self.c, k, self.kg1, self.G, self.m, self.cD, w4, a4, F)
        f = -np.einsum('eij,tej->tei', self.m, self.rigid_nodal_accelerations(st))
        M = np.broadcast_to(self.m, C.shape).copy()
        return Terms(M, C, K, f, np.zeros((T, 0, 6, 6)), np.zeros(0, int), st)

    def quasistatic_axial_forces(self, st: HubState) -> np.ndarray:
        """Axial forces [N] (T, n_el) of the static response K0 u = f to the rigid-body loads."""
        t = self.terms(st, 0.0)
        K0 = self.dense(np.broadcast_to(self.k, t.M.shape))
        u = np.linalg.solve(K0, self.scatter(t.f)[..., None])[..., 0]
        q = self.gather(u.T).transpose(2, 0, 1)
        return self.EA / self.L * (q[..., 3] - q[..., 0])
