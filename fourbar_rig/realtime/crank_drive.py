"""The crank's prescribed motion: a motor set-point that ramps at a fixed acceleration, plus the
drive impairments of the instrumentation (set-point error, flywheel ripple, drift).

With the set-point n_set(t) [rpm] piecewise linear (constant, or ramping at +-accel towards the
latest set-point), set-point error e [rpm], drift d [rpm/s], ripple fraction r and phase phi:

    mean speed   n(t)    = n_set(t) + e + d t                              [rpm]
    mean angle   psi(t)  = c int_0^t n dt,  c = 2 pi / 60                  [rad]
    crank angle  theta   = psi + r (cos phi - cos(psi + phi))              [rad]
    crank speed  omega   = c n (1 + r sin(psi + phi))                      [rad/s]
    crank acc.   alpha   = c n' (1 + r sin(psi + phi)) + r cos(psi + phi) (c n)^2   [rad/s^2]

For a constant set-point these are exactly ``sensors.DriveModel.speed/angle`` (one ripple cycle a
revolution; theta is the exact integral of omega); a ramp only makes n(t) piecewise linear, so
psi(t) stays piecewise quadratic and its inverse t(psi) has a closed form.  theta = psi wherever
psi is a multiple of 2 pi, so the crank's zero-index instants are t(2 pi m) exactly.
"""

__all__ = ['CrankDrive']

import math

import numpy as np
from numpy.typing import ArrayLike

from fourbar_rig.errors import ConfigError, SolverError
from fourbar_rig.instrumentation.settings import DriveConfig

_C = 2.0 * math.pi / 60.0   # rad/s per rpm


class CrankDrive:
    """Crank motion from t = 0 (psi = 0) of a motor starting at set-point ``rpm``.

    rpm : float                initial set-point [rpm] (> 0)
    accel_rpm_s : float        motor acceleration towards a new set-point [rpm/s] (> 0)
    drive : DriveConfig|None   instrumentation.drive (None: an ideal drive)
    Breakpoints (t_k, n_k, s_k, psi_k): on [t_k, t_k+1) the mean speed is n_k + s_k (t - t_k).
    """

    def __init__(self, rpm: float, accel_rpm_s: float, drive: DriveConfig | None = None) -> None:
        rpm = _positive(rpm, 'rpm')
        self.accel = _positive(accel_rpm_s, 'motor_accel_rpm_s')
        self.error = float(getattr(drive, 'setpoint_error_rpm', 0.0))
        self.drift = float(getattr(drive, 'drift_rpm_per_s', 0.0))
        self.ripple = float(getattr(drive, 'ripple_fraction', 0.0))
        self.phase = math.radians(float(getattr(drive, 'ripple_phase_deg', 0.0)))
        if rpm + self.error <= 0:
            raise ConfigError(f'rpm = {rpm!r} with instrumentation.drive.setpoint_error_rpm = '
                              f'{self.error!r} gives a mean speed <= 0')
        self.setpoint = rpm
        # set-point breakpoints: time [s], set-point there [rpm], its slope [rpm/s], psi [rad]
        self._t, self._nset, self._slope, self._psi = [0.0], [rpm], [0.0], [0.0]

    # ------------------------------------------------------------------ profile
    @property
    def constant_speed(self) -> bool:
        """True when the crank may turn at a constant speed (no ripple, no drift)."""
        return self.ripple == 0.0 and self.drift == 0.0

    def set_rpm(self, t: float, rpm: float) -> None:
        """From time ``t`` [s] ramp the set-point towards ``rpm`` [rpm] at ``accel_rpm_s``."""
        rpm = _positive(rpm, 'rpm')
        if rpm + self.error <= 0:
            raise ConfigError(f'rpm = {rpm!r}: the mean speed rpm + setpoint_error_rpm must be '
                              '> 0')
        t = float(t)
        if t < self._t[0]:
            raise SolverError(f'set_rpm at t = {t!r} s is before the drive history '
                              f'({self._t[0]} s)')
        k = int(np.searchsorted(self._t, t, side='right')) - 1
        n0 = self._nset[k] + self._slope[k] * (t - self._t[k])
        psi0 = self._psi_at(k, t)
        del self._t[k + 1:], self._nset[k + 1:], self._slope[k + 1:], self._psi[k + 1:]
        self._append(t, n0, 0.0, psi0)
        if rpm != n0:
            slope = math.copysign(self.accel, rpm - n0)
            self._slope[-1] = slope
            t1 = t + abs(rpm - n0) / self.accel
            self._append(t1, rpm, 0.0, self._psi_at(len(self._t) - 1, t1))
        self.setpoint = rpm
        self._check_positive()

    def ramp_end(self) -> float:
        """Time [s] the latest set-point is reached (the last breakpoint)."""
        return self._t[-1]

    def forget_before(self, t: float) -> None:
        """Drop breakpoints no longer needed for times >= ``t`` [s]."""
        k = int(np.searchsorted(self._t, t, side='right')) - 1
        if k > 0:
            for lst in (self._t, self._nset, self._slope, self._psi):
                del lst[:k]

    def _append(self, t: float, nset: float, slope: float, psi: float) -> None:
        if self._t and t == self._t[-1]:
            self._t.pop(), self._nset.pop(), self._slope.pop(), self._psi.pop()
        self._t.append(t)
        self._nset.append(nset)
        self._slope.append(slope)
        self._psi.append(psi)

    def _mean(self, k: ArrayLike,
              t: np.ndarray) -> tuple[float, float, float] | tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Mean speed [rpm] and its slope [rpm/s] on breakpoint interval k at times t."""
        tk = np.asarray(self._t)[k]
        n = np.asarray(self._nset)[k] + self.error + self.drift * tk
        s = np.asarray(self._slope)[k] + self.drift
        return n + s * (t - tk), s, n

    def _psi_at(self, k: int, t: float) -> float:
        tk = self._t[k]
        n_k = self._nset[k] + self.error + self.drift * tk
        tau = t - tk
        return self._psi[k] + _C * (n_k * tau + 0.5 * (self._slope[k] + self.drift) * tau * tau)

    def _check_positive(self) -> None:
        if self.drift < 0:
            n_end = self._nset[-1] + self.error + self.drift * self._t[-1]
            if n_end <= 0:
                raise ConfigError('instrumentation.drive.drift_rpm_per_s = '
                                  f'{self.drift!r} brings the mean speed to zero by '
                                  f'{self._t[-1]:.6g} s')

    # ------------------------------------------------------------------ evaluation
    def mean_speed(self, t: np.ndarray) -> np.ndarray:
        """Mean speed n(t) [rpm] at times t [s] (any shape)."""
        t = np.asarray(t, float)
        k = np.maximum(np.searchsorted(self._t, t, side='right') - 1, 0)
        return self._mean(k, t)[0]

    def psi(self, t: ArrayLike) -> ArrayLike:
        """Mean crank angle psi(t) [rad] (unwrapped) at times t [s]."""
        t = np.asarray(t, float)
        k = np.maximum(np.searchsorted(self._t, t, side='right') - 1, 0)
        tau = t - np.asarray(self._t)[k]
        n, s, n_k = self._mean(k, t)
        return np.asarray(self._psi)[k] + _C * (n_k * tau + 0.5 * s * tau * tau)

    def time_of_psi(self, psi: np.ndarray) -> np.ndarray:
        """Instants t [s] at which the mean angle reaches ``psi`` [rad] (inverse of psi(t))."""
        psi = np.asarray(psi, float)
        k = np.maximum(np.searchsorted(self._psi, psi, side='right') - 1, 0)
        tk = np.asarray(self._t)[k]
        _, s, n_k = self._mean(k, tk)
        delta = (psi - np.asarray(self._psi)[k]) / _C          # rpm s
        disc = n_k * n_k + 2.0 * s * delta
        if (np.asarray(disc) < 0).any() or (np.asarray(n_k) <= 0).any():
            raise SolverError('the mean crank speed reaches zero: the drive drift or set-point '
                              'leaves no positive speed')
        return tk + 2.0 * delta / (n_k + np.sqrt(disc))

    def crank_from_psi(self, psi: np.ndarray,
                       t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(theta, omega, alpha) [rad, rad/s, rad/s^2] at mean angle psi [rad] and times t [s]."""
        t = np.asarray(t, float)
        k = np.maximum(np.searchsorted(self._t, t, side='right') - 1, 0)
        n, s, _ = self._mean(k, t)
        r, phi = self.ripple, self.phase
        w = _C * n
        if r == 0.0:
            return np.asarray(psi, float), w, _C * s
        sn, cs = np.sin(psi + phi), np.cos(psi + phi)
        theta = psi + r * (math.cos(phi) - cs)
        return theta, w * (1.0 + r * sn), _C * s * (1.0 + r * sn) + r * cs * w * w

    def crank(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(theta, omega, alpha) at times t [s]: the crank(t) callable newmark.step_maps takes."""
        t = np.asarray(t, float)
        return self.crank_from_psi(self.psi(t), t)

    def ripple_angle(self, psi: np.ndarray) -> np.ndarray:
        """Crank angle theta [rad] at mean angle psi [rad] (the ripple's angle offset added)."""
        psi = np.asarray(psi, float)
        if self.ripple == 0.0:
            return psi
        return psi + self.ripple * (math.cos(self.phase) - np.cos(psi + self.phase))

    def constant_speed_steps(self, t: np.ndarray) -> np.ndarray:
        """Per interval [t_k, t_k+1] of the increasing instants t [s]: the mean speed [rpm] if it
        is one constant over the whole interval (no ramp, no drift; ripple allowed, as it
        repeats every revolution), else NaN.  Shape (len(t) - 1,)."""
        t = np.asarray(t, float)
        if self.drift != 0.0:
            return np.full(max(t.size - 1, 0), np.nan)
        seg = np.maximum(np.searchsorted(self._t, t, side='right') - 1, 0)
        mean = np.where(np.asarray(self._slope) == 0.0, np.asarray(self._nset) + self.error,
                        np.nan)
        m0, m1 = mean[seg[:-1]], mean[seg[1:]]
        return np.where((m0 == m1) & (seg[1:] - seg[:-1] <= 1), m0, np.nan)

def _positive(value: float, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) \
            or not math.isfinite(value) or value <= 0:
        raise ConfigError(f'{name} = {value!r} must be a positive number')
    return float(value)
