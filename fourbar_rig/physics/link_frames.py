"""The rigid-body motion of the four-bar's element frames: link rates, pin maps, nodal motion.

Each element of the flexible coupler and rocker (linkage_fe) has its DOFs in its link's
rigid-body frame, which turns with the rigid link (kinematics.FourBar).  This mixin gives,
for rigid states of T instants, what that motion brings into the element equations (Wang 1984
§3-1, §3-5): the link angle, angular velocity and acceleration per element; the pin maps Bp
(gathered -> true local DOFs: at the coupler-rocker pin B the local translations are R^T U of
the shared global U, so Bp, B' and B'' differ from I, 0, 0 on the two pin elements only); the
rigid-body velocities and accelerations of the element nodes and gravity, in the link frames.
Cosines and sines are taken once a link, not once an element.
"""

__all__ = ['LinkFrames']

import numpy as np

from fourbar_rig.config import RigConfig
from fourbar_rig.physics.kinematics import FourBar, LinkageState



def _pair(x3: np.ndarray, x4: np.ndarray) -> np.ndarray:
    """(..., 2) of a coupler and a rocker quantity (broadcast, at least 1-D)."""
    x3, x4 = np.asarray(x3, float), np.asarray(x4, float)
    if x3.shape != x4.shape or x3.ndim == 0:
        x3, x4 = np.broadcast_arrays(*np.atleast_1d(x3, x4))
    out = np.empty(x3.shape + (2,))
    out[..., 0], out[..., 1] = x3, x4
    return out


class LinkFrames:
    """Frame motion of a model with elements on the coupler (link 0) and the rocker (link 1):
    needs ``link`` (n_el,), ``pin_el`` (the coupler's and the rocker's element at B), ``x0``
    and ``L`` (n_el,) element start positions and lengths [m], ``kin`` and ``cfg``."""

    link: np.ndarray
    pin_el: np.ndarray
    n_el: int
    x0: np.ndarray
    L: np.ndarray
    kin: FourBar
    cfg: RigConfig

    def link_rates(self, st: LinkageState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per-element link angle, angular velocity and acceleration, each (T, n_el)."""
        return tuple(x[:, self.link] for x in self._coupler_rocker(st))

    @staticmethod
    def _coupler_rocker(st: LinkageState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Angle, angular velocity and acceleration of the coupler and the rocker, (T, 2)."""
        return tuple(_pair(x3, x4) for x3, x4 in ((st.theta3, st.theta4), (st.omega3, st.omega4),
                                                  (st.alpha3, st.alpha4)))

    def pin_maps(self, st: LinkageState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Bp and its first two time derivatives, (T, n_el, 6, 6): gathered -> true local DOFs.

        Identity except at the pin elements, whose translations at B are R^T U (pin_element_maps).
        """
        pins = np.stack(self.pin_element_maps(st))          # (3, T, 2, 6, 6)
        full = np.zeros(pins.shape[:2] + (self.n_el, 6, 6))
        full[0] = np.eye(6)
        full[:, :, self.pin_el] = pins
        return full[0], full[1], full[2]

    def pin_element_maps(self, st: LinkageState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """pin_maps of the pin elements (pin_el: the coupler's and the rocker's last) only, each
        (T, 2, 6, 6): the other elements' are the identity and zeros, so products skip them."""
        th, w, a = self._coupler_rocker(st)
        T = th.shape[0]
        c, s = np.cos(th), np.sin(th)
        # R^T = [[c, s], [-s, c]] and J R^T = [[s, -c], [c, s]] (J = [[0, -1], [1, 0]]), entry
        # by entry into the blocks: the same numbers as the 2 x 2 products, fewer array calls
        RT, JRT = ((c, s, -s, c), (s, -c, c, s))
        B = np.zeros((3, T, 2, 6, 6))
        B[0, :, :, [0, 1, 2, 5], [0, 1, 2, 5]] = 1.0
        w2 = w * w
        for e, (i, j) in enumerate(((3, 3), (3, 4), (4, 3), (4, 4))):
            B[0, :, :, i, j] = RT[e]
            B[1, :, :, i, j] = -w * JRT[e]
            B[2, :, :, i, j] = -a * JRT[e] - w2 * RT[e]
        return B[0], B[1], B[2]

    def _frame_components(self, st: LinkageState, vec: np.ndarray) -> tuple[np.ndarray, ...]:
        """A vector of the crank tip (coupler) or zero (rocker), vec (T, 2) in the global frame,
        in each element's link frame (x, y), each (T, n_el); cos and sin once a link."""
        th = self._coupler_rocker(st)[0]
        c, s = np.cos(th), np.sin(th)
        v = np.stack([vec, np.zeros_like(vec)], 1)                      # (T, 2 links, 2)
        vx, vy = c * v[..., 0] + s * v[..., 1], -s * v[..., 0] + c * v[..., 1]
        return vx[:, self.link], vy[:, self.link]

    def rigid_nodal_accelerations(self, st: LinkageState) -> np.ndarray:
        """Rigid-body accelerations of every element's nodes in its link frame, (T, n_el, 6)."""
        _, w, a = self.link_rates(st)
        aOx, aOy = self._frame_components(st, np.atleast_2d(self.kin._crank_tip_motion(st)[1]))
        x1, x2 = self.x0, self.x0 + self.L
        return np.stack([aOx - w**2 * x1, aOy + a * x1, a, aOx - w**2 * x2, aOy + a * x2, a], -1)

    def rigid_nodal_velocities(self, st: LinkageState) -> np.ndarray:
        """Rigid-body velocities of every element's nodes in its link frame, (T, n_el, 6):
        (v_Ox, v_Oy + w x, w) at both nodes (the crank pin's velocity on the coupler)."""
        _, w, _ = self.link_rates(st)
        vOx, vOy = self._frame_components(st, np.atleast_2d(self.kin._crank_tip_motion(st)[0]))
        x1, x2 = self.x0, self.x0 + self.L
        return np.stack([vOx, vOy + w * x1, w, vOx, vOy + w * x2, w], -1)

    def gravity_nodal(self, st: LinkageState) -> np.ndarray:
        """Gravity as nodal accelerations in each link frame, (T, n_el, 6)."""
        g = np.asarray(self.cfg.model.gravity, float)
        th, _, _ = self.link_rates(st)
        c, s = np.cos(th), np.sin(th)
        gx, gy = c * g[0] + s * g[1], -s * g[0] + c * g[1]
        z = np.zeros_like(gx)
        return np.stack([gx, gy, z, gx, gy, z], -1)
