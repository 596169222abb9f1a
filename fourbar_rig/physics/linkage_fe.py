"""Kineto-elastodynamic finite element model of the four-bar with flexible coupler and rocker.

Unknowns are the elastic nodal displacements, each link's in its own rigid-body frame (the
frame that follows the rigid coupler or rocker), except at the coupler-rocker pin B where the
two translations are shared in the global frame U = (Ux, Uy) and each link keeps its own
rotation (Wang 1984 §3-5, Fig. 3-6.1).  The crank pin A follows the rigid crank (coupler
translations there are zero) and the rocker pivot O4 is fixed; 3 (Nc + Nr) unknowns remain
(36 for the thesis' 6 + 6 elements).  DOF order runs A -> B -> O4, so the matrices are banded
with half-bandwidth 5.

Equation of motion of an element in its link's frame (link angular velocity w, acceleration a):

    m q'' + (c + 2 w G) q' + (k + F kG + a G - w^2 N + w c D) q = -m a_r + m g

with a_r the rigid-body nodal accelerations (Smith & Maunder 1967; eq. 3-1.8's u_r), F the
axial force, and the rotating-frame terms of eq. 3-1.8 in consistent form:
  coupling='full':   G = int rho A N^T J N dx, N = m, D = 0  (Coriolis, tangential, normal)
  coupling='thesis': G = m J_nodes, N = m P_transl, D = J_nodes -- exactly the 1984 model,
                     which assembles rotated element matrices in global coordinates and
                     treats global elastic accelerations as inertial.
At B the local translations are R^T U, whose time derivatives bring the rotation rates of the
link frames into the pin element (B', B'': link_frames.py).  Damping C = a m + b k per element.
"""

__all__ = ['FlexibleFourBar', 'Terms', 'frame_basis', 'frame_coefficients', 'frame_matrices',
           'pin_transform']

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike

from fourbar_rig.physics import beam
from fourbar_rig.physics.assembly import ElementAssembly, per_element
from fourbar_rig.physics.kinematics import FourBar
from fourbar_rig.physics.link_frames import LinkFrames
from fourbar_rig.physics.mesh import build_link_mesh
from fourbar_rig.physics.static import StaticCondensation
from fourbar_rig.physics.viscoelastic import ViscoLayout
from fourbar_rig.config import RigConfig
from fourbar_rig.physics.kinematics import LinkageState

_JN6 = np.kron(np.eye(2), beam.J_NODE)
HALF_BAND = 5


@dataclass
class Terms:
    """Element contributions at T instants, in gathered reduced coordinates (T, n_e, 6, 6)."""
    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    f: np.ndarray          # (T, n_e, 6) loads
    Bpin: np.ndarray       # (T, len(pins), 6, 6) pin maps of the pin elements ...
    pins: np.ndarray       # ... at these element indices; the others' are the identity
    state: object          # LinkageState

    @cached_property
    def Bp(self) -> np.ndarray:
        """(T, n_e, 6, 6) gathered -> true local element DOFs, built on first use (an elastic
        steady state never needs the full array)."""
        Bp = np.broadcast_to(np.eye(6), self.C.shape).copy()
        Bp[:, self.pins] = self.Bpin
        return Bp


def frame_coefficients(w: ArrayLike, a: ArrayLike, F: ArrayLike) -> np.ndarray:
    """(..., 5): the coefficients (F, a, -w^2, w, 2 w) of `frame_basis`' matrices for a frame
    turning at w [rad/s], a [rad/s^2], axial force F [N] (arrays broadcast together)."""
    w = np.asarray(w, float)
    return np.stack(np.broadcast_arrays(np.asarray(F, float), np.asarray(a, float), -w * w, w,
                                        2.0 * w), -1)


def frame_basis(kg1: np.ndarray, G: np.ndarray, N: np.ndarray, cD: np.ndarray) -> np.ndarray:
    """(n_e, 5, 2, 36): for each coefficient of `frame_coefficients` its matrix's entries in
    K (index 0) and in C (1), so that (the module docstring's equation of motion)

        K - k = F kG + a G - w^2 N + w c D,   C - c = 2 w G."""
    ne = max(x.shape[0] if x.ndim == 3 else 1 for x in (kg1, G, N, cD))
    out = np.zeros((ne, 5, 2, 36))
    for i, x in enumerate((kg1, G, N, cD)):
        out[:, i, 0] = np.broadcast_to(x, (ne, 6, 6)).reshape(ne, 36)
    out[:, 4, 1] = np.broadcast_to(G, (ne, 6, 6)).reshape(ne, 36)
    return out


def frame_matrices(c: np.ndarray, k: np.ndarray, kg1: np.ndarray, G: np.ndarray,
                   N: np.ndarray, cD: np.ndarray, w: np.ndarray, a: np.ndarray,
                   F: np.ndarray) -> tuple:
    """Damping and stiffness of elements in a frame turning at w [rad/s], a [rad/s^2]:

        C = c + 2 w G,   K = k + F kG + a G - w^2 N + w c D

    (the equation of motion in the module docstring); F [N] the axial force (tension
    positive), kg1 the geometric stiffness per newton.  Arguments broadcast: element
    matrices (..., 6, 6), w, a, F of shape (..., 1, 1).  Shared by the linkage and
    fourbar_rig.physics.rotating_beam (the spin-up benchmark), so both run the same terms;
    the terms are `frame_coefficients` times `frame_basis`' matrices, in that order.
    """
    args = (c, k, kg1, G, N, cD, w, a, F)
    shape = np.broadcast_shapes(*(np.shape(x) for x in args))
    C, K = np.empty(shape), np.empty(shape)
    T = shape[0] if len(shape) > 3 else 1
    block = max(1, 32768 // max(1, int(np.prod(shape[1:]))))     # ~256 kB: in cache
    for s in range(0, T, block):       # in place, a block of instants at a time; same sums
        c_, k_, kg_, G_, N_, cD_, w_, a_, F_ = (
            x[s:s + block] if np.ndim(x) == len(shape) and np.shape(x)[0] == T > 1 else x
            for x in args)
        cF, ca, cw2, cw, c2w = np.moveaxis(frame_coefficients(w_, a_, F_), -1, 0)
        Kb, Cb = K[s:s + block], C[s:s + block]
        np.multiply(cF, kg_, out=Kb)
        Kb += k_
        Kb += ca * G_
        Kb += cw2 * N_
        Kb += cw * cD_
        np.multiply(c2w, G_, out=Cb)
        Cb += c_
    return C, K


def pin_transform(B: tuple[np.ndarray, np.ndarray, np.ndarray], m: np.ndarray, C: np.ndarray,
                  K: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """M, C, K of pin elements in gathered coordinates, (T, p, 6, 6), from their local m
    (p, 6, 6), C, K (T, p, 6, 6) and pin maps B = (B, B', B'') (pin_element_maps): the
    local DOFs are B q, so the element's m (B q)'' + C (B q)' + K B q, premultiplied by B^T,
    gives  B^T m B,  B^T (2 m B' + C B),  B^T (m B'' + C B' + K B)."""
    Bp, Bd, Bdd = B
    BT = np.swapaxes(Bp, -1, -2)
    return (BT @ m @ Bp, BT @ (2.0 * m @ Bd + C @ Bp),
            BT @ (m @ Bdd + C @ Bd + K @ Bp))


class FlexibleFourBar(ElementAssembly, LinkFrames):
    """The flexible four-bar of a RigConfig, ready to give matrices at any crank state."""

    def __init__(self, cfg: RigConfig, elements: int | None = None) -> None:
        self.cfg = cfg
        self.kin: FourBar = cfg.linkage
        lengths = {'coupler': self.kin.coupler, 'rocker': self.kin.rocker}
        self.meshes = [build_link_mesh(name, lengths[name], spec['segments'],
                                       spec['gauge_segment'], spec['gauge_position'], elements)
                       for name, spec in ((n, cfg.links[n]) for n in ('coupler', 'rocker'))]
        mc, mr = self.meshes
        ne_c, ne_r = mc.n_elements, mr.n_elements
        self.n_el = ne_c + ne_r
        self.link = np.r_[np.zeros(ne_c, int), np.ones(ne_r, int)]
        cat = lambda a: np.concatenate([getattr(mc, a), getattr(mr, a)])
        self.L, self.rhoA, self.EA, self.EI = cat('L'), cat('rhoA'), cat('EA'), cat('EI')
        self.depth = cat('depth')
        self.x0 = np.concatenate([mc.x_nodes[:-1], mr.x_nodes[:-1]])  # element start positions
        self.m = beam.mass_matrix(self.rhoA, self.L)
        self.k = beam.stiffness_matrix(self.EA, self.EI, self.L)
        self.kg1 = beam.geometric_stiffness_matrix(self.L)
        a, b = cfg.damping.coefficients()
        self.c = a * self.m + b * self.k
        if cfg.model.coupling == 'full':
            self.G = beam.gyroscopic_matrix(self.rhoA, self.L)
            self.N = self.m
            self.D = np.zeros((6, 6))
        else:
            self.G = self.m @ _JN6
            self.N = self.m @ beam.rotation_dof_projector()
            self.D = _JN6
        self.cD = self.c @ self.D
        self.element_material = [m.segments[i].material for m in self.meshes for i in m.segment]
        self._number_dofs(ne_c, ne_r)
        self._band_index()
        self.visco = ViscoLayout(self, cfg.model.viscoelastic_update)
        self.state_size = 3 * self.n + self.visco.size
        self._static: StaticCondensation | None = None     # built on first use

    # ----------------------------------------------------------------- numbering
    def _number_dofs(self, ne_c: int, ne_r: int) -> None:
        """Reduced DOF of every element's 6 local DOFs; n (sentinel) where constrained."""
        n = 3 * (ne_c + ne_r)
        self.n = n
        pin = 3 * ne_c - 2                 # coupler rotation at B; U = pin+1, pin+2
        dof = np.full((self.n_el, 6), n, dtype=int)
        # coupler nodes 0 (A) .. ne_c (B): A keeps only its rotation
        node_c = [[n, n, 0]] + [[3 * i - 2, 3 * i - 1, 3 * i] for i in range(1, ne_c)] \
            + [[pin + 1, pin + 2, pin]]
        # rocker nodes 0 (O4) .. ne_r (B), numbered in reverse after the pin so the band is 5
        node_r = [[n, n, n - 1]] + [[n - 1 - 3 * i, n - 3 * i, n + 1 - 3 * i]
                                    for i in range(1, ne_r)] + [[pin + 1, pin + 2, pin + 3]]
        for e in range(ne_c):
            dof[e] = node_c[e] + node_c[e + 1]
        for e in range(ne_r):
            dof[ne_c + e] = node_r[e] + node_r[e + 1]
        self.dof = dof
        self.pin_el = np.array([ne_c - 1, ne_c + ne_r - 1])
        self.pin_dofs = (pin + 1, pin + 2)

    def _band_index(self) -> None:
        n, u = self.n, HALF_BAND
        i = self.dof[:, :, None] + 0 * self.dof[:, None, :]
        j = self.dof[:, None, :] + 0 * self.dof[:, :, None]
        valid = (i < n) & (j < n)
        if np.any(np.abs(i - j)[valid] > u):
            raise AssertionError('DOF numbering exceeds the half-bandwidth')
        flat = np.where(valid, (u + i - j) * n + j, (2 * u + 1) * n)
        self._band_flat = flat.ravel()

    # ------------------------------------------ assembly (gather, scatter, dense: ElementAssembly)
    def band(self, Ae: np.ndarray) -> np.ndarray:
        """(n_el, 6, 6) element matrices -> LAPACK band storage (11, n) for solve_banded."""
        nb = 2 * HALF_BAND + 1
        return np.bincount(self._band_flat, Ae.ravel(), nb * self.n + 1)[:-1].reshape(nb, self.n)

    @staticmethod
    def matvec(Ae: np.ndarray, xe: np.ndarray) -> np.ndarray:
        """Element matrices times element vectors: (n_el,6,6) x (n_el,6,...) -> (n_el,6,...)."""
        return np.einsum('eij,ej...->ei...', Ae, xe)

    # ----------------------------------------------------------------- physics
    # Every function below (and LinkFrames': link rates, pin maps, rigid nodal motion) takes a
    # LinkageState whose arrays have shape (T,) (T instants) or are scalars, and returns arrays
    # with a leading time axis T (T = 1 for scalars).
    def rigid(self, theta2: ArrayLike, omega2: ArrayLike, alpha2: ArrayLike) -> LinkageState:
        return self.kin.solve(theta2, omega2, alpha2)

    def terms(self, st: LinkageState, F: ArrayLike, elements: list[int] | None = None,
              k_scale: np.ndarray | None = None) -> Terms:
        """Element M, C, K (T, n_e, 6, 6) and loads (T, n_e, 6) at rigid state(s) ``st``, with
        axial forces F (T, n_el) or (n_el,), in gathered reduced coordinates.

        elements: indices of the elements wanted (default all); k_scale (n_el,): factor on
        each element's material stiffness k (viscoelastic algorithmic or relaxed modulus / E0).
        """
        idx = np.arange(self.n_el) if elements is None else np.asarray(elements)
        th, w, a = (x[:, idx] for x in self.link_rates(st))
        w4, a4 = w[..., None, None], a[..., None, None]
        F = np.broadcast_to(np.asarray(F, float), (w.shape[0], self.n_el))[:, idx]
        m, k, G = self.m[idx], self.k[idx], self.G[idx]
        if k_scale is not None:
            k = k * np.asarray(k_scale)[..., idx, None, None]
        Cl, Kl = frame_matrices(self.c[idx], k, self.kg1[idx], G, self.N[idx], self.cD[idx],
                                w4, a4, F[..., None, None])
        p = np.flatnonzero(np.isin(idx, self.pin_el))       # pin elements among idx
        B = tuple(x[:, np.searchsorted(self.pin_el, idx[p])] for x in self.pin_element_maps(st))
        fl = self._loads(st, idx, B[0], p)
        M = np.broadcast_to(m, Cl.shape).copy()
        if len(p):
            M[:, p], Cl[:, p], Kl[:, p] = pin_transform(B, m[p], Cl[:, p], Kl[:, p])
        return Terms(M, Cl, Kl, fl, B[0], p, st)

    def element_loads(self, st: LinkageState, Bpin: np.ndarray) -> np.ndarray:
        """Loads -m a_r (+ m g) of every element, (T, n_el, 6), in gathered coordinates (Bpin:
        the pin elements' maps, pin_element_maps)."""
        return self._loads(st, np.arange(self.n_el), Bpin, self.pin_el)

    def _loads(self, st: LinkageState, idx: np.ndarray, Bpin: np.ndarray,
               p: np.ndarray) -> np.ndarray:
        """Element loads -m a_r (+ m g), (T, n_e, 6), of elements idx in gathered coordinates
        (Bpin (T, len(p), 6, 6): the pin maps of the pin elements idx[p], B^T on their loads)."""
        m = self.m[idx]
        fl = -per_element(m, self.rigid_nodal_accelerations(st)[:, idx])
        if any(self.cfg.model.gravity):
            fl = fl + per_element(m, self.gravity_nodal(st)[:, idx])
        fl[:, p] = np.einsum('teji,tej->tei', Bpin, fl[:, p])
        return fl

    def local_displacements(self, u: np.ndarray, Bpin: np.ndarray) -> np.ndarray:
        """True local element DOFs of reduced displacements: u (T, n) with the pin elements'
        maps Bpin (T, 2, 6, 6) of pin_element_maps (every other element's is the identity)
        -> (T, n_el, 6)."""
        u = np.atleast_2d(u)
        up = np.concatenate([u, np.zeros((u.shape[0], 1))], axis=1)
        q = up[:, self.dof]
        p = self.pin_el
        q[:, p] = np.einsum('teij,tej->tei', Bpin, q[:, p])
        return q

    def axial_forces(self, q_local: np.ndarray) -> np.ndarray:
        """Axial force of every element [N] (tension positive): (..., n_el, 6) -> (..., n_el)."""
        return self.EA / self.L * (q_local[..., 3] - q_local[..., 0])

    def static_stiffness(self, Bp: np.ndarray) -> np.ndarray:
        """Material stiffness in gathered reduced coordinates, (T, n_el, 6, 6)."""
        return np.swapaxes(Bp, -1, -2) @ self.k @ Bp

    def quasistatic_axial_forces(self, st: LinkageState, Bpin: np.ndarray | None = None,
                                 f: np.ndarray | None = None) -> np.ndarray:
        """Axial forces [N], (T, n_el), of the static elastic response to the rigid-body
        inertia (and gravity) loads: K0 u = f, the linear model's geometric-stiffness force.
        Bpin (pin_element_maps) and f (T, n) (the assembled element_loads), if the caller
        has them already."""
        if Bpin is None:
            Bpin = self.pin_element_maps(st)[0]
        if f is None:
            f = self.scatter(self.element_loads(st, Bpin))
        if self._static is None:       # depends on the element stiffnesses k only
            self._static = StaticCondensation(self)
        u = self._static.solve(Bpin, f)
        return self.axial_forces(self.local_displacements(u, Bpin))

    def pin_block(self) -> np.ndarray:
        """The DOFs of the two pin elements (sorted): the only rows and columns of the static
        stiffness B^T k B that change with the crank angle (every other element's B is I)."""
        s = np.unique(self.dof[self.pin_el])
        return s[s < self.n]

