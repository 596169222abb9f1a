"""States of the model on the crank-angle grid, for any motion of the crank drive.

Grid point j sits at mean crank angle psi_j = j 2 pi / N (``crank_drive``: the crank angle itself
without ripple).  A step whose both ends lie where the mean speed is constant (no ramp, no
drift) is the same map at every revolution, so the one-revolution step maps are kept per speed:
the start speed's are ``Simulation.revolution_maps``; another speed's are filled the first time
each step of its revolution comes round (one revolution of map building after a set-point ramp),
then x[j+1] = A[j mod N] x[j] + b[j mod N] costs one product.  All other steps (inside a ramp,
or with drift) are stepped once.

The cached maps keep only the rows of A from 2n on (the new acceleration a1 = G x + g and the
viscoelastic internal variables) and Newmark's update coefficients: the (u, v) rows of every
map are u1 = c00 u + c01 v + c02 a + c03 a1 and v1 the same with c10..c13
(step_algebra.affine_maps), so a third of the memory for an elastic state: 11 MB a speed on
the thesis mesh instead of 33 MB, which stays in this machine's 36 MB L3 cache.  The
recursion over a run of cached steps is one call of a compiled loop (``step_kernel.c``
beside this module): stepping the full maps from numpy cost 19 us a step cycling through a
revolution's maps against 8 us repeating one (memory-bound, measured), plus the call
overhead of a Python loop.

Maps and steps come from ``grid_model`` (``grid_maps`` / ``grid_steps``: elastic links, ~40 us a
step) when a CrankAngleGrid is given, else from ``newmark.step_maps`` + ``propagate`` (every model,
also the viscoelastic links' internal variables; ~0.7 ms a step, so such a rig keeps real time
at constant speed but not through a ramp or with drive drift).
"""

__all__ = ['CrankAngleIntegrator']

import numpy as np

from fourbar_rig.physics.linkage_fe import FlexibleFourBar
from fourbar_rig.physics.newmark import propagate, step_maps
from fourbar_rig.physics.step_algebra import Scheme, update_coefficients
from fourbar_rig.realtime.crank_angle_grid import CrankAngleGrid, grid_maps, grid_steps
from fourbar_rig.realtime.crank_drive import CrankDrive
from fourbar_rig.realtime.step_kernel import affine_steps

CACHED_SPEEDS = 3        # one-revolution step maps kept (11 MB each on the thesis mesh)


class CrankAngleIntegrator:
    """drive : CrankDrive;  model : FlexibleFourBar;  scheme : newmark.Scheme;  N : grid points a
    revolution;  axial : 'quasistatic' | 'none';  grid : CrankAngleGrid at the N grid angles (elastic
    links) or None;  start_maps : (rpm, A, b, t) of Simulation.revolution_maps, or None."""

    def __init__(self, drive: CrankDrive, model: FlexibleFourBar, scheme: Scheme, N: int,
                 axial: str = 'quasistatic', grid: CrankAngleGrid | None = None,
                 start_maps: tuple[float, np.ndarray, np.ndarray, np.ndarray] | None = None
                 ) -> None:
        self.drive, self.model, self.scheme, self.N = drive, model, scheme, int(N)
        self.axial, self.grid = axial, grid
        self.dpsi = 2.0 * np.pi / self.N
        self._cache: dict[float, tuple[np.ndarray, ...]] = {}
        self._keep: float | None = None
        if start_maps is not None:
            rpm, A, b, t = start_maps
            R, r, c = self.map_rows(A, b, np.diff(t))
            self._cache[rpm] = (R, r, c, np.ones(self.N, bool))
            self._keep = rpm

    def map_rows(self, A: np.ndarray, b: np.ndarray, h: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What the recursion keeps of step maps A (K, m, m), b (K, m) of steps h (K,) [s]:
        their rows from 2n on, transposed (K, m, m - 2n), and the (u, v) rows' update
        coefficients (K, 2, 4) (module docstring)."""
        n2 = 2 * self.model.n
        return (np.ascontiguousarray(A[:, n2:].transpose(0, 2, 1)),
                np.ascontiguousarray(b[:, n2:]),
                np.ascontiguousarray(update_coefficients(self.scheme, h)[:, :2]))

    def maps_for(self, rpm: float) -> tuple[np.ndarray, ...]:
        """(R, r, c, have): the kept rows of the one-revolution step maps at mean speed ``rpm``
        [rpm] (`map_rows`), filled as met (``have``)."""
        if rpm in self._cache:
            self._cache[rpm] = self._cache.pop(rpm)        # most recently used last
            return self._cache[rpm]
        old = [k for k in self._cache if k != self._keep]
        while old and len(self._cache) >= CACHED_SPEEDS:
            del self._cache[old.pop(0)]
        m, n2 = self.model.state_size, 2 * self.model.n
        self._cache[rpm] = (np.empty((self.N, m, m - n2)), np.empty((self.N, m - n2)),
                            np.empty((self.N, 2, 4)), np.zeros(self.N, bool))
        return self._cache[rpm]

    def _maps(self, jj, tj):
        if self.grid is None:
            return step_maps(self.model, tj, self.drive.crank, self.scheme, self.axial)[:2]
        _, w, a = self.drive.crank_from_psi(jj * self.dpsi, tj)
        return grid_maps(self.grid, self.scheme, jj % self.N, w, a, tj)

    def _steps(self, jj, tj, x0):
        if self.grid is None:
            return propagate(*self._maps(jj, tj), x0)
        _, w, a = self.drive.crank_from_psi(jj * self.dpsi, tj)
        return grid_steps(self.grid, self.scheme, jj % self.N, w, a, tj, x0)

    def states(self, jj: np.ndarray, tj: np.ndarray, x0: np.ndarray) -> np.ndarray:
        """States (len(jj), state_size) at consecutive grid points jj, instants tj [s]."""
        i = jj % self.N
        rpm = self.drive.constant_speed_steps(tj)
        cached = np.zeros(i.size - 1, bool)
        for r in np.unique(rpm[np.isfinite(rpm)]).tolist():
            R, rr, c, have = self.maps_for(r)
            need = (rpm == r) & ~have[i[:-1]]
            for s, e in _runs(need):
                A, b = self._maps(jj[s:e + 1], tj[s:e + 1])
                R[i[s:e]], rr[i[s:e]], c[i[s:e]] = self.map_rows(A, b, np.diff(tj[s:e + 1]))
                have[i[s:e]] = True
            cached |= rpm == r
        X = np.empty((jj.size, self.model.state_size))
        X[0] = x0
        kind = np.where(cached, rpm, -1.0)          # the cached speed, or -1: step directly
        for s, e in _equal_runs(kind):
            if kind[s] >= 0:
                R, rr, c, _ = self._cache[float(kind[s])]
                affine_steps(R, rr, c, np.ascontiguousarray(i[s:e], np.int64), X[s:e + 1])
            else:
                X[s:e + 1] = self._steps(jj[s:e + 1], tj[s:e + 1], X[s])
        return X


def _equal_runs(values):
    """(start, end) of each run of equal values (end exclusive)."""
    v = np.asarray(values)
    if v.size == 0:
        return []
    edges = np.concatenate([[0], np.flatnonzero(v[1:] != v[:-1]) + 1, [v.size]])
    return list(zip(edges[:-1].tolist(), edges[1:].tolist()))


def _runs(mask):
    """(start, end) of each run of True in a boolean array (end exclusive)."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    edges = np.flatnonzero(m[1:] != m[:-1])
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))
