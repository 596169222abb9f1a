"""Running the flexible four-bar: start-from-rest transients, periodic steady state, outputs.

At constant crank speed the linear model (axial force 'quasistatic' or 'none') is periodic in
the crank angle, so the step maps of one revolution (newmark.step_maps) are built once and
reused by a transient, revolution after revolution.  Its periodic steady state is the
solution of the revolution's time-discrete equations as one cyclic system (cyclic.py: GMRES,
FFT-preconditioned, O(steps x N)); periodicity_residual is then that system's residual over
the load.  Where GMRES stalls, the fixed point x0 = Phi x0 + c of the one-revolution map
(periodic.py's chain of step operators, refined on the revolution actually stepped;
periodicity residual |x(T) - x(0)| / |x|) takes over for meshes whose maps fit.  The nonlinear
axial-force modes ('lagged', 'iterated') step with newmark.Integrator; their steady state is
found by quasi-Newton shooting with the linear model's (I - Phi) as the Jacobian.
``model.kinematics: nonlinear`` (co-rotational links, physics/nonlinear.py) steps with
compiled Newton steps on one revolution's matrices, and its steady state is Newton shooting
with the map's exact Jacobian.
"""

__all__ = ['Simulation', 'SimulationResult']

import copy
import math
import numbers
import os
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from fourbar_rig.config import RigConfig
from fourbar_rig.errors import ConfigError, SolverError
from fourbar_rig.physics.cyclic import Workspace, cyclic_steady_state
from fourbar_rig.physics.result import SimulationResult
from fourbar_rig.physics.linkage_fe import FlexibleFourBar
from fourbar_rig.physics.modes import natural_frequencies
from fourbar_rig.physics.nonlinear import (CorotationalLinks, InstantMatrices, correct_gauge_strain,
                                           periodic_steady_state)
from fourbar_rig.physics.newmark import (CrankMotion, Integrator, Scheme, StepOperators,
                                         axial_forces_for, consistent_acceleration, dense_terms,
                                         propagate, step_maps, step_operators)
from fourbar_rig.physics.outputs import compute_outputs, output_names, output_operator
from fourbar_rig.physics.periodic import fixed_point, propagate_operators, revolution_map
from fourbar_rig.physics.validity import (check_deflection, check_resources,
                                          check_time_resolution, check_toggle, estimate)


class Simulation:
    """A rig configuration made runnable.  elements: override the free span's element count."""

    def __init__(self, cfg: RigConfig, elements: int | None = None, scheme: Scheme | None = None,
                 progress: Callable[[int, int], None] | None = None) -> None:
        self.cfg = cfg
        self.elements = elements
        check_toggle(cfg.linkage)
        check_resources(estimate(cfg, elements, 1), 'one revolution', warn_long=False)
        self.model = FlexibleFourBar(cfg, elements)
        self.scheme = scheme or Scheme.from_config(cfg.integration)
        self.progress = progress
        self._maps: dict[Any, Any] = {}      # speed (and kind) -> cached maps
        self._resolved: set[float] = set()
        self._cyclic = Workspace()           # the cyclic solve's arrays, for this model's speeds

    def check_validity(self, rpm: float) -> None:
        """Refuse (ValidityError) or warn a time step too coarse for the lowest mode at
        ``rpm`` (README, "Range of validity"); once per speed."""
        key = round(float(rpm), 1)
        if key in self._resolved:
            return
        _, period, steps = self._grid(rpm)
        with np.errstate(all='ignore'):
            f1 = float(natural_frequencies(self.model, [0.0], rpm, count=1)[0][0])
        where = (os.path.basename(self.cfg.source) + ': ' if self.cfg.source else '') + 'integration'
        check_time_resolution(f1, period / steps, where, rpm)
        self._resolved.add(key)

    # ------------------------------------------------------------------ time grid
    def _grid(self, rpm):
        if rpm <= 0 or not math.isfinite(rpm):
            raise ConfigError(f'rpm = {rpm!r} must be positive')
        w = rpm * 2.0 * math.pi / 60.0
        period = 2.0 * math.pi / w
        integ = self.cfg.integration
        if integ.step_s > 0:
            steps = max(1, int(round(period / integ.step_s)))
        else:
            steps = 360.0 / integ.step_deg
            if abs(steps - round(steps)) > 1e-9:
                raise ConfigError(f'integration.step_deg = {integ.step_deg!r} must divide 360')
            steps = int(round(steps))
        return w, period, steps

    @staticmethod
    def constant_speed(w: float, theta0: float = 0.0) -> CrankMotion:
        def crank(t):
            t = np.asarray(t, float)
            return theta0 + w * t, np.full_like(t, w), np.zeros_like(t)
        return crank

    MAP_MEMORY_LIMIT = 600e6   # bytes of step maps kept for a revolution; larger meshes stream

    def revolution_maps(self, rpm: float) -> tuple[np.ndarray, np.ndarray, Any, np.ndarray]:
        """(A, b, matrices, t) of one revolution from crank angle 0, cached per speed."""
        key = float(rpm)
        if key not in self._maps:
            w, period, steps = self._grid(rpm)
            t = np.linspace(0.0, period, steps + 1)
            A, b, mats = step_maps(self.model, t, self.constant_speed(w), self.scheme,
                                   self._linear_axial())
            self._maps = {k: v for k, v in self._maps.items() if k == ('F', key)}
            self._maps[key] = (A, b, mats, t)
        return self._maps[key]

    def revolution_axial_forces(self, rpm: float) -> np.ndarray:
        """Geometric-stiffness axial forces [N] of the linear model over one revolution,
        (steps + 1, n_el), cached per speed."""
        key = ('F', float(rpm))
        if key not in self._maps:
            if ('ops', float(rpm)) in self._maps:
                F = self._maps[('ops', float(rpm))].mats[4]
            elif self._fits(rpm):
                F = self.revolution_maps(rpm)[2][4]
            else:
                w, period, steps = self._grid(rpm)
                t = np.linspace(0.0, period, steps + 1)
                F = axial_forces_for(self.model, self.model.rigid(*self.constant_speed(w)(t)),
                                     self._linear_axial())
            self._maps[key] = F
        return self._maps[key]

    def revolution_output_maps(self, rpm: float
                               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Outputs over one revolution as affine functions of the state x0 at its start.

        Returns (O (steps+1, n_out, N), o (steps+1, n_out), Phi (N, N), c (N,)): outputs
        Y[k] = O[k] x0 + o[k] (rows as outputs.output_names) and the end state Phi x0 + c.
        Built once per speed from the step maps; then a revolution costs one product.
        """
        key = ('O', float(rpm))
        if key not in self._maps:
            A, b, _, t = self.revolution_maps(rpm)
            w = rpm * 2 * math.pi / 60
            st = self.model.rigid(*self.constant_speed(w)(t))
            H, h = output_operator(self.model, st, self.cfg.crank_inertia)
            N = A.shape[1]
            Phi, c = np.eye(N), np.zeros(N)
            O, o = np.empty(H.shape), np.empty(h.shape)
            O[0], o[0] = H[0], h[0]
            for k in range(A.shape[0]):
                Phi = A[k] @ Phi
                c = A[k] @ c + b[k]
                O[k + 1] = H[k + 1] @ Phi
                o[k + 1] = H[k + 1] @ c + h[k + 1]
            self._maps[key] = (O, o, Phi, c)
        return self._maps[key]

    def _operators(self, rpm):
        """newmark.StepOperators of one revolution from crank angle 0, cached for one speed."""
        key = ('ops', float(rpm))
        if key not in self._maps:
            if float(rpm) in self._maps and not self.model.visco.active:
                A, b, mats, t = self._maps[float(rpm)]     # the dense maps' a rows are G, g
                n = self.model.n
                ops = StepOperators(np.diff(t), A[:, 2 * n:3 * n], b[:, 2 * n:3 * n], mats)
            else:
                w, period, steps = self._grid(rpm)
                ops = step_operators(self.model, np.linspace(0.0, period, steps + 1),
                                     self.constant_speed(w), self.scheme, self._linear_axial())
            self._maps = {k: v for k, v in self._maps.items()
                          if not (isinstance(k, tuple) and k[0] in ('ops', 'Phi', 'X'))}
            self._maps[key] = ops
        return self._maps[key]

    def _revolution_map(self, rpm):
        """(Phi, c) of one revolution: the output maps' if built (a transient ran), else the
        step operators' chain (periodic.revolution_map, no dense step maps)."""
        if ('O', float(rpm)) in self._maps:
            return self._maps[('O', float(rpm))][2:]
        key = ('Phi', float(rpm))
        if key not in self._maps:
            Phi = revolution_map(self._operators(rpm), self.scheme, self.model.n)
            self._maps[key] = Phi
        return self._maps[key]

    def _fits(self, rpm):
        steps = self._grid(rpm)[2]
        return steps * self.model.state_size ** 2 * 8 <= self.MAP_MEMORY_LIMIT

    def map_blocks(self, rpm: float, block: int | None = None
                   ) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """Yield (A, b) step maps of one revolution in blocks (all at once if they fit)."""
        if self._fits(rpm):
            A, b, _, _ = self.revolution_maps(rpm)
            yield A, b
            return
        w, period, steps = self._grid(rpm)
        t = np.linspace(0.0, period, steps + 1)
        block = block or max(1, int(self.MAP_MEMORY_LIMIT / 4 / (self.model.state_size ** 2 * 8)))
        for k in range(0, steps, block):
            A, b, _ = step_maps(self.model, t[k:k + block + 1], self.constant_speed(w),
                                self.scheme, self._linear_axial())
            yield A, b

    def _banded(self, rpm):
        """(BandedRevolution, block-diagonal sparse output operator, offsets) for meshes whose
        dense maps do not fit (elastic links), cached per speed."""
        key = ('banded', float(rpm))
        if key not in self._maps:
            # SciPy (LAPACK's band LU, sparse outputs) only here: the periodic steady state
            # needs none, and its import is ~0.3 s of a fresh process (physics/cholesky.py)
            from scipy.sparse import block_diag, csr_matrix

            from fourbar_rig.physics import banded
            w, period, steps = self._grid(rpm)
            t = np.linspace(0.0, period, steps + 1)
            br = banded.BandedRevolution(self.model, t, self.constant_speed(w), self.scheme,
                                         self._linear_axial())
            blocks, offsets = [], []
            for k in range(0, steps + 1, 32):
                sl = slice(k, min(k + 32, steps + 1))
                st = self.model.rigid(*self.constant_speed(w)(t[sl]))
                H, h = output_operator(self.model, st, self.cfg.crank_inertia)
                blocks += [csr_matrix(Hk) for Hk in H]
                offsets.append(h)
            self._maps[key] = (br, block_diag(blocks, format='csr'), np.concatenate(offsets))
        return self._maps[key]

    def _banded_outputs(self, rpm, X):
        _, Hs, h = self._banded(rpm)
        return (Hs @ X.ravel()).reshape(h.shape) + h

    def _initial_state(self, rpm):
        w = rpm * 2 * math.pi / 60
        st = self.model.rigid(*self.constant_speed(w)(np.zeros(1)))
        M, C, K, f, _ = dense_terms(self.model, st, axial_forces_for(
            self.model, st, self._linear_axial()))
        n = self.model.n
        x = np.zeros(self.model.state_size)
        x[2 * n:3 * n] = consistent_acceleration(M[0], C[0], K[0], f[0], x[:n], x[n:2 * n])
        return x

    def _linear_axial(self):
        mode = self.cfg.model.axial_force
        return mode if mode in ('quasistatic', 'none') else 'quasistatic'

    # ------------------------------------------------------------------ runs
    def transient(self, revolutions: int | None = None, rpm: float | None = None
                  ) -> SimulationResult:
        """Start from rest (zero elastic displacement and velocity) at crank angle 0."""
        rpm = rpm or self.cfg.rpm
        revs = revolutions or self.cfg.integration.revolutions
        if isinstance(revs, bool) or not isinstance(revs, numbers.Integral) or revs < 1:
            raise ConfigError(f'revolutions = {revs!r} must be an integer >= 1')
        revs = int(revs)
        check_resources(estimate(self.cfg, self.elements, revs, rpm), f'{revs} revolution(s)')
        self.check_validity(rpm)
        if self.cfg.model.kinematics == 'nonlinear':
            return self._transient_corotational(revs, rpm)
        if self.cfg.model.axial_force in ('lagged', 'iterated'):
            return self._transient_stepping(revs, rpm)
        _, period, steps = self._grid(rpm)
        if self._fits(rpm):
            O, o, Phi, c = self.revolution_output_maps(rpm)
            x = self._initial_state(rpm)
            Y = [(O[0] @ x + o[0])[None]]
            for r in range(revs):
                Y.append((O[1:].reshape(-1, O.shape[2]) @ x).reshape(o[1:].shape) + o[1:])
                x = Phi @ x + c
                if self.progress:
                    self.progress(r + 1, revs)
            t = np.arange(revs * steps + 1) * (period / steps)
            return self._result_from_outputs(t, np.concatenate(Y), rpm, steps, x)
        if not self.model.visco.active:             # large elastic mesh: banded steps
            br = self._banded(rpm)[0]
            x = self._initial_state(rpm)
            Y = []
            for r in range(revs):
                X = br.run(x)
                Yr = self._banded_outputs(rpm, X)
                Y.append(Yr if r == 0 else Yr[1:])
                x = X[-1]
                if self.progress:
                    self.progress(r + 1, revs)
            t = np.arange(revs * steps + 1) * (period / steps)
            return self._result_from_outputs(t, np.concatenate(Y), rpm, steps, x)
        X = [self._initial_state(rpm)[None]]
        for r in range(revs):
            for A, b in self.map_blocks(rpm):
                X.append(propagate(A, b, X[-1][-1])[1:])
            if self.progress:
                self.progress(r + 1, revs)
        X = np.concatenate(X)
        t = np.arange(len(X)) * (period / steps)
        return self._result(t, X, rpm, steps)

    def _transient_stepping(self, revs, rpm, x0=None):
        w, period, steps = self._grid(rpm)
        it = Integrator(self.model, self.constant_speed(w), self.scheme)
        n = self.model.n
        s = it.initial(0.0) if x0 is None else it.initial(0.0, x0[:n], x0[n:2 * n], x0[2 * n:])
        X = [np.concatenate([s.u, s.v, s.a])]
        dt = period / steps
        for k in range(1, revs * steps + 1):
            s = it.step(s, k * dt)
            X.append(np.concatenate([s.u, s.v, s.a]))
            if self.progress and k % steps == 0:
                self.progress(k // steps, revs)
        t = np.arange(len(X)) * dt
        return self._result(t, np.array(X), rpm, steps)

    def steady_state(self, rpm: float | None = None, nonlinear_tol: float = 1e-7,
                     max_iter: int = 15) -> SimulationResult:
        """The periodic response of one revolution: the cyclic system of the linear model
        (cyclic.py), or shooting on the one-revolution map for the nonlinear axial forces."""
        rpm = rpm or self.cfg.rpm
        self.check_validity(rpm)
        w, period, N = self._grid(rpm)
        t_rev = np.linspace(0.0, period, N + 1)
        if self.cfg.model.kinematics == 'nonlinear':
            return self._steady_state_corotational(rpm, t_rev, N)
        if self.cfg.model.axial_force not in ('lagged', 'iterated'):
            key = ('steady', float(rpm))
            if key not in self._maps:            # warm: this speed's result, as computed
                try:
                    sol = cyclic_steady_state(self.model, self.scheme, period, N,
                                              self.constant_speed(w), self._linear_axial(),
                                              workspace=self._cyclic)
                except SolverError:
                    if not self._fits(rpm):
                        raise
                    X = self._linear_shooting(rpm)    # (Newmark's undamped high modes)
                    out = self._finish_steady(self._result(t_rev, X, rpm, N), X)
                else:
                    self._maps.setdefault(('F', float(rpm)), sol.F)
                    out = self._result(t_rev, sol.states, rpm, N)
                    out = self._finish_steady(out, sol.states)
                    out.periodicity_residual = sol.residual
                self._maps[key] = out
            return copy.copy(self._maps[key])
        if self._fits(rpm):
            Phi, c = self._revolution_map(rpm)
        else:
            Phi = np.eye(self.model.state_size)
            c = np.zeros(self.model.state_size)
            for A, b in self.map_blocks(rpm):
                for k in range(A.shape[0]):
                    Phi = A[k] @ Phi
                    c = A[k] @ c + b[k]
        J = np.eye(len(c)) - Phi
        x0 = fixed_point(Phi, c)
        scale = np.abs(self._propagate_revolution(rpm, x0)).max(axis=0) + 1e-300
        uv = slice(0, 2 * self.model.n)   # converge on displacement and velocity
        for _ in range(max_iter):      # quasi-Newton shooting on the nonlinear map
            X = self._transient_stepping(1, rpm, x0).states
            if np.max(np.abs(X[-1] - x0)[uv] / scale[uv]) <= nonlinear_tol:
                break
            x0 = x0 + np.linalg.solve(J, X[-1] - x0)
        else:
            raise SolverError(f'shooting with axial_force = '
                              f'{self.cfg.model.axial_force!r} did not converge in '
                              f'{max_iter} iterations')
        return self._finish_steady(self._result(t_rev, X, rpm, N), X)

    # ------------------------------------------------------------ kinematics: nonlinear
    def _corotational(self, rpm: float) -> tuple[CorotationalLinks, InstantMatrices, np.ndarray]:
        """(links, matrices of one revolution's instants, step lengths) for model.kinematics
        'nonlinear' (physics/nonlinear.py), cached per speed."""
        key = ('corotational', float(rpm))
        if key not in self._maps:
            w, period, steps = self._grid(rpm)
            t = np.linspace(0.0, period, steps + 1)
            links = CorotationalLinks(self.model, self.scheme)
            mats = links.instants(self.model.rigid(*self.constant_speed(w)(t)))
            self._maps[key] = (links, mats, np.diff(t))
        return self._maps[key]

    def _transient_corotational(self, revs, rpm):
        links, mats, h = self._corotational(rpm)
        steps = len(h)
        idx = np.arange(steps + 1) % steps
        x = links.initial_state(mats)
        X, F = [x[None]], [links.internal_force(x[:self.model.n], mats.Bp[0])[1][None]]
        for r in range(revs):
            run = links.run(mats, x, h, idx)
            X.append(run.X[1:])
            F.append(run.axial[1:])
            x = run.X[-1]
            if self.progress:
                self.progress(r + 1, revs)
        t = np.arange(revs * steps + 1) * (60.0 / rpm / steps)
        return self._result_corotational(t, np.concatenate(X), rpm, steps)

    def _result_corotational(self, t, X, rpm, steps):
        """Outputs of the co-rotational states X at t = k T / steps from crank angle 0: the
        one-revolution output operator (outputs.output_operator, the same quantities as
        compute_outputs) and pin maps are built once per speed, as the linear maps are (the
        outputs cost as much as the Newton steps when rebuilt every call), then the gauge
        strain is the co-rotational element's (nonlinear.correct_gauge_strain)."""
        key = ('corotational outputs', float(rpm))
        if key not in self._maps:
            th2, w2, a2 = self.constant_speed(rpm * 2 * math.pi / 60)(
                np.arange(steps) * (60.0 / rpm / steps))
            st = self.model.rigid(th2, w2, a2)
            H, h = output_operator(self.model, st, self.cfg.crank_inertia)
            self._maps[key] = (H, h, self.model.pin_element_maps(st)[0])
        H, h, Bpin = self._maps[key]
        n = self.model.n
        k = np.arange(len(t)) % steps
        Y = np.empty((len(t), H.shape[1]))
        for a in range(0, len(t), steps):               # a revolution at a time: bounded memory
            kk = k[a:a + steps]
            Y[a:a + steps] = np.einsum('tij,tj->ti', H[kk], X[a:a + steps]) + h[kk]
        names = output_names(self.model)
        gauges = {m.name: {'strain': Y[:, names.index(f'{m.name}.strain')].copy()}
                  for m in self.model.meshes}
        correct_gauge_strain(self.model, self.model.local_displacements(X[:, :n], Bpin[k]),
                             gauges)
        for m in self.model.meshes:
            Y[:, names.index(f'{m.name}.strain')] = gauges[m.name]['strain']
        res = self._result_from_outputs(t, Y, rpm, steps, X[-1])
        res.u, res.states = X[:, :n], X
        return res

    def _steady_state_corotational(self, rpm, t_rev, N):
        """Newton shooting on the nonlinear one-revolution map (nonlinear.periodic_steady_state)
        from a start from rest stepped until a revolution repeats to 2 % (at most 40
        revolutions): near a resonance the map's Newton basin is narrow."""
        links, mats, h = self._corotational(rpm)
        x0 = links.initial_state(mats)
        n2 = 2 * self.model.n
        for _ in range(40):
            X = links.run(mats, x0, h, np.arange(N + 1) % N).X
            x0 = X[-1]
            scale = np.abs(X[:, :n2]).max(axis=0) + 1e-300
            if np.max(np.abs(X[-1, :n2] - X[0, :n2]) / scale) < 0.02:
                break
        run, _, _ = periodic_steady_state(links, mats, h, x0)
        return self._finish_steady(self._result_corotational(t_rev, run.X, rpm, N), run.X)

    def _linear_shooting(self, rpm):
        """States of the fixed point x0 = Phi x0 + c of the linear one-revolution map (the step
        operators' chain, periodic.py), refined on the revolution actually stepped: where GMRES
        on the cyclic system stalls (Newmark's undamped, unresolved high modes)."""
        Phi, c = self._revolution_map(rpm)
        J = np.eye(len(c)) - Phi
        x0 = fixed_point(Phi, c)
        X = self._propagate_revolution(rpm, x0)
        for _ in range(3):
            dx = np.linalg.solve(J, X[-1] - x0)
            X1 = self._propagate_revolution(rpm, x0 + dx)
            if not np.max(np.abs(X1[-1] - X1[0])) < np.max(np.abs(X[-1] - X[0])):
                break
            x0, X = x0 + dx, X1
        return X

    def _finish_steady(self, out, X):
        """Periodicity residual max |x(T) - x(0)| / max |x| over displacements, velocities."""
        n2 = 2 * self.model.n
        scale = np.abs(X[:, :n2]).max(axis=0) + 1e-300
        out.periodicity_residual = float(np.max(np.abs(X[-1, :n2] - X[0, :n2]) / scale))
        out.steady = True
        return out

    def _propagate_revolution(self, rpm, x0):
        if self._fits(rpm):
            return propagate_operators(self._operators(rpm), self.scheme, self.model.n, x0)
        if not self.model.visco.active:
            return self._banded(rpm)[0].run(x0)
        X = [x0[None]]
        for A, b in self.map_blocks(rpm):
            X.append(propagate(A, b, X[-1][-1])[1:])
        return np.concatenate(X)

    def _result_from_outputs(self, t, Y, rpm, steps, x_end=None):
        w = rpm * 2 * math.pi / 60
        th2, w2, a2 = self.constant_speed(w)(t)
        st = self.model.rigid(th2, w2, a2)
        names = output_names(self.model)
        col = {nm: Y[:, i] for i, nm in enumerate(names)}
        gauges = {m.name: {q: col[f'{m.name}.{q}'] for q in ('w', 'w_rel', 'strain', 'moment')}
                  for m in self.model.meshes}
        axial = Y[:, names.index('axial_force.0'):]
        res = SimulationResult(t, th2, w2, st.theta3, st.omega3, st.theta4, st.omega4, gauges,
                               axial, col['crank_torque'], None, rpm, steps)
        res.final_state = x_end
        self._check_deflection(gauges)
        return res

    def _check_deflection(self, gauges):
        """Refuse or warn a deflection large against the link (README, "Range of validity")."""
        lengths = {m.name: m.length for m in self.model.meshes}
        with np.errstate(invalid='ignore'):
            peak = {k: float(np.max(np.abs(g['w_rel']))) if np.all(np.isfinite(g['w_rel']))
                    else float('inf') for k, g in gauges.items() if k in lengths}
        nonlinear = getattr(self.cfg.model, 'kinematics', 'linear') == 'nonlinear'
        check_deflection(peak, {k: lengths[k] for k in peak}, nonlinear)

    def _result(self, t, X, rpm, steps):
        """Outputs of the linear model's states X at instants t (the co-rotational links':
        _result_corotational)."""
        n = self.model.n
        w = rpm * 2 * math.pi / 60
        crank = self.constant_speed(w)
        th2, w2, a2 = crank(t)
        U, V, Acc, Hv = X[:, :n], X[:, n:2 * n], X[:, 2 * n:3 * n], X[:, 3 * n:]
        st = self.model.rigid(th2, w2, a2)
        gauges, axial, torque = compute_outputs(self.model, st, U, V, Acc,
                                                self.cfg.crank_inertia, Hv)
        res = SimulationResult(t, th2, w2, st.theta3, st.omega3, st.theta4, st.omega4, gauges,
                               axial, torque, U, rpm, steps)
        res.states = X
        self._check_deflection(gauges)
        return res
