"""The one generalized-alpha step algebra, and each of its five callers, against a textbook step.

The reference (test/support/textbook_newmark.py) is written from Chung & Hulbert (1993),
independently of fourbar_rig.physics.step_algebra: each step solved monolithically from the
residual equation and the two update equations.  The matrices come from the model
(FlexibleFourBar.terms, the grid model's polynomials, the cantilever's matrices), the time
stepping from the reference.
"""

import numpy as np
import pytest
from scipy.linalg import eigh

from fourbar_rig.config import load_config
from fourbar_rig.lab.ringdown import cantilever_matrices, ringdown_test
from fourbar_rig.lab.testing_machine import Specimen
from fourbar_rig.materials.laws import exponential_update_factors, parse_material
from fourbar_rig.physics.banded import BandedRevolution
from fourbar_rig.physics.linkage_fe import FlexibleFourBar
from fourbar_rig.physics.newmark import Integrator, Scheme, axial_forces_for, propagate, step_maps
from fourbar_rig.physics.step_algebra import affine_maps, effective_matrix, history_operators
from fourbar_rig.realtime.crank_angle_grid import CrankAngleGrid, grid_maps, grid_steps
from support.textbook_newmark import chung_hulbert, reference_run

RPM = 342.0
W = RPM * 2 * np.pi / 60


def model_matrices(model, t, crank):
    st = model.rigid(*crank(t))
    terms = model.terms(st, axial_forces_for(model, st, 'quasistatic'))
    return (model.dense(terms.M), model.dense(terms.C), model.dense(terms.K),
            model.scatter(terms.f))


def constant_speed(t):
    t = np.asarray(t, float)
    return 0.3 + W * t, np.full_like(t, W), np.zeros_like(t)


def ramp(t):
    """A crank that speeds up: omega = W (1 + 20 t), so the matrices change along the way."""
    t = np.asarray(t, float)
    return 0.3 + W * (t + 10 * t * t), W * (1 + 20 * t), np.full_like(t, 20 * W)


def start_state(n, seed=3):
    """A state far from equilibrium (mm, mm/s, m/s^2), so every operator matters."""
    rng = np.random.default_rng(seed)
    return np.concatenate([1e-3 * rng.standard_normal(n), 1e-2 * rng.standard_normal(n),
                           rng.standard_normal(n)])


def close(X, R, tol=3e-9):
    """Each state component within tol of its largest magnitude.  The two solve the same stiff
    equations (pin stiffness ~1e9 N/m) in different orders of operations: their round-off
    differences measured 2e-10 to 1.3e-9; a wrong step is off by 1e-3 or more."""
    err = np.max(np.abs(X - R), axis=0) / np.max(np.abs(R), axis=0)
    assert np.max(err) < tol, np.max(err)


SCHEMES = [None, 0.8, 0.5]


@pytest.fixture(scope='module')
def model():
    return FlexibleFourBar(load_config('steel_342rpm'))


@pytest.mark.parametrize('rho', SCHEMES)
def test_coefficients_give_the_spectral_radius_at_infinite_frequency(rho):
    """Chung & Hulbert: the amplification matrix of an undamped oscillator has spectral radius
    rho_inf as omega h -> infinity (a triple root there: its perturbation goes as (omega h)^(-2/3)),
    and 1 for every h with Newmark's average acceleration."""
    sc = Scheme.newmark() if rho is None else Scheme.generalized_alpha(rho)
    assert (sc.alpha_m, sc.alpha_f, sc.beta, sc.gamma) == pytest.approx(chung_hulbert(rho))
    for wh, expected in ((1e9, 1.0 if rho is None else rho), (0.3, None)):
        h = np.array([wh])
        one, k = np.ones((1, 1, 1)), np.full((1, 1, 1), 1.0)
        S = effective_matrix(sc, h, one, 0 * one, k)
        R = np.concatenate(history_operators(sc, h, one, 0 * one, k, one, 0 * one, k), -1)
        A, _ = affine_maps(sc, h, R / S, np.zeros((1, 1)))
        radius = np.max(np.abs(np.linalg.eigvals(A[0])))
        if expected is not None:
            assert radius == pytest.approx(expected, abs=1e-4)
        elif rho is None:
            assert radius == pytest.approx(1.0, abs=1e-12)
        else:
            assert radius < 1.0


@pytest.mark.parametrize('rho', SCHEMES)
def test_step_maps_are_the_textbook_step(model, rho):
    sc = Scheme.newmark() if rho is None else Scheme.generalized_alpha(rho)
    t = np.linspace(0.0, 0.01, 13)
    A, b, _ = step_maps(model, t, ramp, sc)
    x0 = start_state(model.n)
    close(propagate(A, b, x0), reference_run(chung_hulbert(rho), t, model_matrices(model, t, ramp),
                                             x0))


@pytest.mark.parametrize('rho', SCHEMES)
def test_integrator_steps_are_the_textbook_step(model, rho):
    sc = Scheme.newmark() if rho is None else Scheme.generalized_alpha(rho)
    t = np.linspace(0.0, 0.01, 9)
    x0 = start_state(model.n)
    n = model.n
    it = Integrator(model, ramp, sc, 'quasistatic')
    s = it.initial(t[0], x0[:n], x0[n:2 * n], x0[2 * n:])
    X = [x0]
    for tk in t[1:]:
        s = it.step(s, tk)
        X.append(np.concatenate([s.u, s.v, s.a]))
    close(np.array(X), reference_run(chung_hulbert(rho), t, model_matrices(model, t, ramp), x0))


@pytest.mark.parametrize('rho', SCHEMES)
def test_banded_revolution_is_the_textbook_step(model, rho):
    sc = Scheme.newmark() if rho is None else Scheme.generalized_alpha(rho)
    t = np.linspace(0.0, 0.01, 13)
    x0 = start_state(model.n)
    X = BandedRevolution(model, t, constant_speed, sc).run(x0)
    close(X, reference_run(chung_hulbert(rho), t, model_matrices(model, t, constant_speed), x0))


@pytest.mark.parametrize('rho', SCHEMES)
def test_crank_angle_grid_steps_and_maps_are_the_textbook_step(model, rho):
    sc = Scheme.newmark() if rho is None else Scheme.generalized_alpha(rho)
    N = 360
    gm = CrankAngleGrid(model, np.arange(N) * 2 * np.pi / N, W, 20 * W)
    i = np.arange(40, 52)
    t = np.linspace(0.0, 0.006, i.size)
    w, a = W * (1 + 30 * t), np.full(i.size, 30 * W)      # a ramp through the grid points
    x0 = start_state(model.n)
    R = reference_run(chung_hulbert(rho), t, gm.matrices(i, w, a), x0)
    # the grid's speed polynomials are fitted from quasistatic solves at reference speeds, whose
    # rounding (1e-12 of the axial force) reaches ~1e-9 of the smallest state components
    close(grid_steps(gm, sc, i, w, a, t, x0), R, tol=3e-9)
    A, b = grid_maps(gm, sc, i, w, a, t)
    close(propagate(A, b, x0), R, tol=3e-9)


def reference_ringdown(spec, length, elements, steps_per_period, steps):
    """Newmark average acceleration of the clamped-free specimen with its Prony internal
    forces (ringdown's docstring: h_i^(n+1) = d_i h_i^n + (g_i/E0) k_e (q^(n+1) - q^n)), each
    step one linear system in (u1, v1, a1) of the full equation of motion at t1."""
    mat = spec.material
    M, K, ke, dof = cantilever_matrices(spec, length, elements)
    n = len(M)
    dt = 2 * np.pi / np.sqrt(eigh(K, M, eigvals_only=True, subset_by_index=[0, 0])[0]) \
        / steps_per_period
    d, g = exponential_update_factors(mat.E_i, mat.tau_i, dt)
    # element gather and the assembled K_i = sum_e G_e^T k_e G_e written out element by element
    Ge = np.zeros((elements, 4, n + 2))
    for e in range(elements):
        Ge[e, np.arange(4), dof[e]] = 1.0
    Ge = Ge[:, :, 2:]
    P = np.zeros(n)
    P[-2] = 3 * mat.E0 * spec.width * spec.depth ** 3 / 12 / length ** 3 * 1e-3
    u = np.linalg.solve(K, P)
    hist = [(Ei / mat.E0) * np.einsum('eij,ejk,k->ei', ke, Ge, u) for Ei in mat.E_i]
    r = mat.E_inf / mat.E0
    force = lambda hs: sum(np.einsum('eji,ej->i', Ge, hh) for hh in hs)
    v = np.zeros(n)
    a = np.linalg.solve(M, -(r * K @ u + force(hist)))
    tip = [u[-2]]
    gain_K = sum(gi / mat.E0 for gi in g) * K
    I, Z = np.eye(n), np.zeros((n, n))
    lhs = np.block([[r * K + gain_K, Z, M], [I, Z, -dt * dt / 4 * I], [Z, I, -dt / 2 * I]])
    for _ in range(steps):
        decayed = [di * hh for di, hh in zip(d, hist)]
        rhs = np.concatenate([gain_K @ u - force(decayed), u + dt * v + dt * dt / 4 * a,
                              v + dt / 2 * a])
        u1, v, a = np.split(np.linalg.solve(lhs, rhs), 3)
        hist = [hd + gi / mat.E0 * np.einsum('eij,ejk,k->ei', ke, Ge, u1 - u)
                for hd, gi in zip(decayed, g)]
        u = u1
        tip.append(u[-2])
    return np.array(tip)


@pytest.mark.parametrize('material', [{'kind': 'elastic', 'E': 20e9, 'density': 1600.0},
                                      {'kind': 'sls', 'E0': 20e9, 'E_inf': 16e9, 'tau': 2e-3,
                                       'density': 1600.0}], ids=['elastic', 'sls'])
def test_ringdown_loop_is_the_textbook_newmark_step(material):
    spec = Specimen(0.01905, 0.003, parse_material(material))
    run = ringdown_test(spec, 0.2286, elements=4, cycles=4, steps_per_period=16)
    ref = reference_ringdown(spec, 0.2286, 4, 16, 64)
    assert np.max(np.abs(run.tip_m - ref)) < 1e-10 * np.max(np.abs(ref))
