"""Band triangular solves and the generalized eigenproblem (physics/cholesky.py) against LAPACK.

Independent references: SciPy's LAPACK wrappers (solve_triangular, eigh with the generalized
driver), on random banded symmetric positive definite matrices, and the natural frequencies
of the model against scipy.linalg.eigh of its dense matrices."""
import numpy as np
import pytest
from scipy.linalg import eigh, solve_triangular

from fourbar_rig.config import load_config
from fourbar_rig.physics import cholesky
from fourbar_rig.physics.cholesky import (cholesky_solve, generalized_eigh,
                                          generalized_eigvalsh, half_bandwidth,
                                          triangular_solve)
from fourbar_rig.physics.linkage_fe import FlexibleFourBar
from fourbar_rig.physics.modes import natural_frequencies


def banded_spd(rng, n, band, batch=()):
    A = np.zeros(batch + (n, n))
    for d in range(1, band + 1):
        v = rng.standard_normal(batch + (n - d,))
        A[..., np.arange(n - d), np.arange(d, n)] = v
        A[..., np.arange(d, n), np.arange(n - d)] = v
    return A + (np.abs(A).sum(axis=-1) + rng.uniform(0.1, 2.0, batch + (n,)))[..., None] \
        * np.eye(n)


@pytest.mark.parametrize('n, band, m', [(1, 0, 3), (7, 2, 1), (40, 5, 9), (57, 12, 4),
                                        (33, 32, 5), (100, 3, 17)])
def test_triangular_solves_equal_lapack(n, band, m):
    """Sizes around the block length (cholesky.BLOCK = 16) and bands from diagonal to full."""
    rng = np.random.default_rng(n)
    L = np.linalg.cholesky(banded_spd(rng, n, band))
    assert half_bandwidth(L) <= band
    B = rng.standard_normal((n, m))
    for T, lower in ((L, True), (L.T, False)):
        want = solve_triangular(T, B, lower=lower)
        for b in (band, None):
            got = triangular_solve(T, B, lower, b)
            assert got.flags.c_contiguous
            assert np.max(np.abs(got - want)) <= 1e-13 * np.max(np.abs(want))
    A = L @ L.T
    X = cholesky_solve(L, B, band)
    assert np.max(np.abs(A @ X - B)) <= 1e-12 * np.max(np.abs(B)) * np.linalg.cond(A)


def test_triangular_solve_broadcasts_over_leading_axes():
    rng = np.random.default_rng(2)
    L = np.linalg.cholesky(banded_spd(rng, 10, 9, (6,)))
    B = rng.standard_normal((10, 10))               # one right-hand side for all six
    got = triangular_solve(np.swapaxes(L, 1, 2), B, False)
    for t in range(6):
        assert np.allclose(got[t], solve_triangular(L[t].T, B, lower=False), rtol=1e-13,
                           atol=0)


@pytest.mark.parametrize('n, band', [(5, 1), (36, 5), (60, 12)])
def test_generalized_eigenproblem_equals_lapack(n, band):
    rng = np.random.default_rng(n + band)
    M = banded_spd(rng, n, band)
    K = banded_spd(rng, n, band) * 1e6
    lam_ref = eigh(K, M, eigvals_only=True)
    lam, phi = generalized_eigh(K, M, band)
    assert np.allclose(lam, lam_ref, rtol=1e-12, atol=0)
    assert np.allclose(generalized_eigvalsh(K, M, band), lam_ref, rtol=1e-12, atol=0)
    assert np.allclose(phi.T @ M @ phi, np.eye(n), rtol=0, atol=1e-12)
    assert np.allclose(K @ phi, M @ phi * lam, rtol=0, atol=1e-9 * lam.max())


def test_a_mass_that_is_not_positive_definite_is_refused():
    M = np.diag([1.0, -1.0, 2.0])
    with pytest.raises(np.linalg.LinAlgError):
        generalized_eigh(np.eye(3), M, 0)


def test_block_length_does_not_change_the_solution(monkeypatch):
    rng = np.random.default_rng(9)
    L = np.linalg.cholesky(banded_spd(rng, 50, 4))
    B = rng.standard_normal((50, 3))
    want = solve_triangular(L, B, lower=True)
    for block in (1, 4, 7, 50):
        monkeypatch.setattr(cholesky, 'BLOCK', block)
        assert np.allclose(triangular_solve(L, B, True, 4), want, rtol=1e-13, atol=0)


def test_natural_frequencies_equal_lapack_on_the_dense_matrices():
    """The model's frozen-structure K and M at three crank angles, 8 elements a span: the lowest
    frequencies and the mass-normalised shapes against scipy.linalg.eigh (generalized driver).
    Any dense solver's lowest eigenvalue is good to ~eps lam_max / lam_min ~ 1e-16 (1e5 Hz / 30
    Hz)^2 ~ 1e-9 relative (measured differences: 1e-10 to 6e-9), hence rtol 2e-8."""
    md = FlexibleFourBar(load_config('steel_342rpm'), 8)
    th = np.array([0.0, 1.3, 4.0])
    freqs, shapes = natural_frequencies(md, th, 342.0, count=4, shapes=True)
    assert np.allclose(natural_frequencies(md, th, 342.0, count=4), freqs, rtol=2e-8, atol=0)
    w = 342.0 * np.pi / 30.0
    st = md.rigid(th, np.full(3, w), np.zeros(3))
    B = md.pin_element_maps(st)[0]
    F = md.quasistatic_axial_forces(st, B)
    p, BT = md.pin_el, np.swapaxes(B, -1, -2)
    Ks = md.k + F[..., None, None] * md.kg1
    Ks[:, p] = BT @ (md.k[p] + F[:, p, None, None] * md.kg1[p]) @ B
    Ms = np.broadcast_to(md.m, Ks.shape).copy()
    Ms[:, p] = BT @ md.m[p] @ B
    K, M = md.dense(Ks), md.dense(Ms)
    for i in range(3):
        Ki, Mi = 0.5 * (K[i] + K[i].T), 0.5 * (M[i] + M[i].T)
        lam, phi = eigh(Ki, Mi, subset_by_index=[0, 3])
        assert np.allclose(freqs[i], np.sqrt(lam) / (2 * np.pi), rtol=2e-8, atol=0)
        # shapes: the same up to sign, and M-orthonormal
        sign = np.sign(np.sum(phi * shapes[i], axis=0))
        assert np.allclose(shapes[i] * sign, phi, rtol=0, atol=1e-7 * np.abs(phi).max())
        assert np.allclose(shapes[i].T @ Mi @ shapes[i], np.eye(4), rtol=0, atol=1e-10)
