"""Rigid-body kinematics of a planar four-bar linkage.

Ground pivot of the crank O2 at the origin, rocker pivot O4 at (d, 0) (or wherever the rig's
misalignment puts it).  Crank a = O2A at angle theta2, coupler b = AB at theta3, rocker
c = O4B at theta4, all angles from the +x axis, counter-clockwise positive [rad].

Loop closure  a e^{i th2} + b e^{i th3} - c e^{i th4} - (O4 - O2) = 0, differentiated once and
twice for the angular velocities and accelerations (e.g. Norton, *Design of Machinery*, §4.5,
§6.7, §7.3).  Every function is vectorised over arrays of crank angle, speed and acceleration.
"""

__all__ = ['FourBar', 'LinkageState', 'grashof']

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from fourbar_rig.errors import LinkageError

_J = np.array([[0.0, -1.0], [1.0, 0.0]])


def grashof(ground: float, crank: float, coupler: float, rocker: float) -> str:
    """Grashof classification of a four-bar with the given link lengths [m].

    Returns one of 'crank-rocker', 'double-crank', 'double-rocker', 'change-point',
    'triple-rocker' (non-Grashof).  s + l < p + q is Grashof (Norton §2.12).
    """
    lengths = np.array([ground, crank, coupler, rocker], dtype=float)
    s, p, q, l = np.sort(lengths)
    lhs, rhs = s + l, p + q
    tol = 1e-12 * l
    if abs(lhs - rhs) <= tol:
        return 'change-point'
    if lhs > rhs:
        return 'triple-rocker'
    shortest = int(np.argmin(lengths))
    return ('double-crank', 'crank-rocker', 'double-rocker', 'rocker-crank')[shortest]


@dataclass(frozen=True)
class LinkageState:
    """Rigid-body state of the linkage at one or more instants (arrays of equal shape).

    Angles [rad], angular velocities [rad/s], angular accelerations [rad/s^2].
    Index 2: crank, 3: coupler, 4: rocker.
    """
    theta2: np.ndarray
    omega2: np.ndarray
    alpha2: np.ndarray
    theta3: np.ndarray
    omega3: np.ndarray
    alpha3: np.ndarray
    theta4: np.ndarray
    omega4: np.ndarray
    alpha4: np.ndarray


@dataclass(frozen=True)
class FourBar:
    """A four-bar linkage: link lengths [m], assembly branch and the rocker pivot position.

    branch: 'open' puts B to the left of the directed line A -> O4 (above the ground for the
    usual crank-rocker drawn with O4 to the right), 'crossed' the mirror assembly.
    pivot_offset: (dx, dy) [m] displacement of O4 from its nominal (ground, 0) position, for
    a rig whose rocker pivot is misaligned.
    """
    ground: float
    crank: float
    coupler: float
    rocker: float
    branch: str = 'open'
    pivot_offset: tuple = (0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ('ground', 'crank', 'coupler', 'rocker'):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0.0:
                raise LinkageError(f'link length {name} = {value!r} m must be positive')
        if self.branch not in ('open', 'crossed'):
            raise LinkageError(f"branch = {self.branch!r} must be 'open' or 'crossed'")

    @property
    def o4(self) -> np.ndarray:
        """Rocker ground pivot position [m], shape (2,)."""
        return np.array([self.ground + self.pivot_offset[0], self.pivot_offset[1]])

    @property
    def grashof_class(self) -> str:
        return grashof(np.hypot(*self.o4), self.crank, self.coupler, self.rocker)

    def _describe(self) -> str:
        return (f'ground {self.ground:g} m, crank {self.crank:g} m, coupler {self.coupler:g} m, '
                f'rocker {self.rocker:g} m')

    def check_full_rotation(self, margin: float = 1e-9) -> None:
        """Raise LinkageError unless the crank can turn a full revolution without toggling.

        The coupler-rocker dyad closes iff |b - c| < |O4 - A| < b + c; |O4 - A| sweeps
        [d - a, d + a] as the crank turns, so both bounds are checked in closed form and the
        first crank angle where one is violated is named.
        """
        d = float(np.hypot(*self.o4))
        phi0 = float(np.arctan2(self.o4[1], self.o4[0]))
        a, b, c = self.crank, self.coupler, self.rocker
        lo, hi = abs(b - c), b + c
        e_min, e_max = abs(d - a), d + a
        for bound, violated, kind in ((hi, e_max >= hi * (1 - margin), 'stretched'),
                                      (lo, e_min <= lo * (1 + margin) + margin * d, 'folded')):
            if violated:
                cos_t = np.clip((a * a + d * d - bound * bound) / (2 * a * d), -1.0, 1.0)
                angle = np.degrees(np.arccos(cos_t) + phi0) % 360.0
                raise LinkageError(
                    f'linkage cannot turn a full crank revolution ({self._describe()}): coupler '
                    f'and rocker reach a toggle ({kind}, |O4 - A| = {bound:g} m) at crank angle '
                    f'{angle:.3f} deg; a crank-rocker needs |b - c| < d - a and d + a < b + c')

    def solve(self, theta2: ArrayLike, omega2: ArrayLike = 0.0,
              alpha2: ArrayLike = 0.0) -> LinkageState:
        """Rigid kinematics at crank angle(s) theta2 [rad], speed omega2, acceleration alpha2.

        Returns a LinkageState; raises LinkageError naming the lengths and the crank angle if
        the linkage cannot be assembled there or is at a toggle (transmission angle 0 or pi).
        """
        th2, w2, a2 = np.broadcast_arrays(*(np.asarray(x, dtype=float)
                                            for x in (theta2, omega2, alpha2)))
        a, b, c = self.crank, self.coupler, self.rocker
        c2, s2 = np.cos(th2), np.sin(th2)            # each sine and cosine once (the stream
        ax, ay = a * c2, a * s2                      # calls this every block: ~5 us a call)
        dx, dy = self.o4[0] - ax, self.o4[1] - ay
        e = np.hypot(dx, dy)
        cos_g = (b * b + e * e - c * c) / (2.0 * b * e)
        bad = ~(np.abs(cos_g) < 1.0 - 1e-12)
        if bad.any():
            angle = np.degrees(np.ravel(th2)[np.argmax(np.ravel(bad))])
            raise LinkageError(f'linkage cannot be assembled ({self._describe()}) at crank '
                               f'angle {angle:.3f} deg: |O4 - A| = {np.ravel(e)[np.argmax(np.ravel(bad))]:g} m '
                               f'is outside ({abs(b - c):g}, {b + c:g}) m')
        sign = 1.0 if self.branch == 'open' else -1.0
        th3 = np.arctan2(dy, dx) + sign * np.arccos(cos_g)
        c3, s3 = np.cos(th3), np.sin(th3)
        bx, by = ax + b * c3, ay + b * s3
        th4 = np.arctan2(by - self.o4[1], bx - self.o4[0])
        c4, s4 = np.cos(th4), np.sin(th4)
        # velocity: b w3 J e3 - c w4 J e4 = -a w2 J e2  ->  2x2 linear system per instant
        s34 = np.sin(th4 - th3)
        w3 = a * w2 * np.sin(th4 - th2) / (b * s34) * -1.0
        w4 = a * w2 * np.sin(th3 - th2) / (c * s34) * -1.0
        # acceleration: b a3 J e3 - c a4 J e4 = rhs, rhs = -(a a2 J e2 - a w2^2 e2 - b w3^2 e3
        #                                                 + c w4^2 e4)
        rx = -(-a * a2 * s2 - a * w2 ** 2 * c2 - b * w3 ** 2 * c3 + c * w4 ** 2 * c4)
        ry = -(a * a2 * c2 - a * w2 ** 2 * s2 - b * w3 ** 2 * s3 + c * w4 ** 2 * s4)
        # columns: b J e3 = b(-sin3, cos3), -c J e4 = c(sin4, -cos4)
        m11, m21 = -b * s3, b * c3
        m12, m22 = c * s4, -c * c4
        det = m11 * m22 - m12 * m21
        a3 = (rx * m22 - m12 * ry) / det
        a4 = (m11 * ry - m21 * rx) / det
        return LinkageState(th2, w2, a2, th3, w3, a3, th4, w4, a4)

    def joints(self, state: LinkageState) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Positions [m] of O2, A, B, O4, each of shape state.theta2.shape + (2,)."""
        th2, th3 = state.theta2, state.theta3
        A = self.crank * np.stack([np.cos(th2), np.sin(th2)], axis=-1)
        B = A + self.coupler * np.stack([np.cos(th3), np.sin(th3)], axis=-1)
        O2 = np.zeros_like(A)
        O4 = np.broadcast_to(self.o4, A.shape).copy()
        return O2, A, B, O4

    def point(self, state: LinkageState, link: str, x: float,
              y: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity, acceleration [m, m/s, m/s^2] of a point fixed on a link.

        link: 'crank' (origin O2), 'coupler' (origin A), 'rocker' (origin O4); (x, y) are the
        point's coordinates [m] in that link's frame (x along the link).  Returns three arrays
        of shape state.theta2.shape + (2,).
        """
        O2, A, _, O4 = self.joints(state)
        zero = np.zeros_like(state.theta2)
        if link == 'crank':
            p0, v0, a0 = O2, np.zeros_like(O2), np.zeros_like(O2)
            th, w, al = state.theta2, state.omega2, state.alpha2
        elif link == 'coupler':
            p0 = A
            v0, a0 = self._crank_tip_motion(state)
            th, w, al = state.theta3, state.omega3, state.alpha3
        elif link == 'rocker':
            p0, v0, a0 = O4, np.zeros_like(O4), np.zeros_like(O4)
            th, w, al = state.theta4, state.omega4, state.alpha4
        else:
            raise LinkageError(f"link = {link!r} must be 'crank', 'coupler' or 'rocker'")
        c, s = np.cos(th), np.sin(th)
        r = np.stack([x * c - y * s, x * s + y * c], axis=-1)
        jr = r @ _J.T
        w_, al_ = (w + zero)[..., None], (al + zero)[..., None]
        return p0 + r, v0 + w_ * jr, a0 + al_ * jr - w_ ** 2 * r

    def _crank_tip_motion(self, state: LinkageState) -> tuple[np.ndarray, np.ndarray]:
        th, w, al = state.theta2, state.omega2[..., None], state.alpha2[..., None]
        r = self.crank * np.stack([np.cos(th), np.sin(th)], axis=-1)
        jr = r @ _J.T
        return w * jr, al * jr - w ** 2 * r
