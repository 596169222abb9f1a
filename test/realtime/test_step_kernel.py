"""The compiled step recursion (realtime/step_kernel.c) against the full step maps in numpy.

Independent route: x[k+1] = A[k] x[k] + b[k] with the whole maps A (m x m), as
newmark.propagate steps them; the kernel keeps only their rows from 2n on and rebuilds the
(u, v) rows by Newmark's update (step_algebra.affine_maps)."""
import numpy as np
import pytest

from fourbar_rig.physics.newmark import propagate
from fourbar_rig.physics.step_algebra import Scheme, affine_maps, update_coefficients
from fourbar_rig.realtime.step_kernel import affine_steps

SCHEME = Scheme(alpha_m=-0.2, alpha_f=0.1, beta=0.3025, gamma=0.6)     # HHT-like, not trivial


def _maps(n, n_h, N, seed):
    """Step maps of a state (u, v, a, h): the (u, v, a) rows by affine_maps from a random
    acceleration map, the internal variables' rows random too; steps of unequal length."""
    rng = np.random.default_rng(seed)
    m = 3 * n + n_h
    h = rng.uniform(0.5e-3, 2e-3, N)
    G, g = 0.3 * rng.standard_normal((N, n, m)) / np.sqrt(m), rng.standard_normal((N, n))
    A3, b3 = affine_maps(SCHEME, h, G, g)
    A = np.concatenate([A3, 0.3 * rng.standard_normal((N, n_h, m)) / np.sqrt(m)], axis=1)
    b = np.concatenate([b3, rng.standard_normal((N, n_h))], axis=1)
    return A, b, h, rng.standard_normal(m)


@pytest.mark.parametrize('n, n_h', [(36, 0), (7, 5), (1, 0)])
def test_steps_equal_the_full_maps(n, n_h):
    """A revolution's maps visited out of order and repeated (a cache indexed by grid point)."""
    N = 40
    A, b, h, x0 = _maps(n, n_h, N, n + n_h)
    idx = np.concatenate([np.arange(17, N), np.arange(N), [3, 3, 0]]).astype(np.int64)
    want = propagate(A[idx], b[idx], x0)
    R = np.ascontiguousarray(A[:, 2 * n:].transpose(0, 2, 1))
    c = np.ascontiguousarray(update_coefficients(SCHEME, h)[:, :2])
    X = np.full((idx.size + 1, x0.size), np.nan)
    X[0] = x0
    affine_steps(R, np.ascontiguousarray(b[:, 2 * n:]), c, idx, X)
    assert np.max(np.abs(X - want)) <= 1e-13 * np.max(np.abs(want))


def test_kernel_refuses_what_it_cannot_step():
    N, m, p = 3, 9, 3
    R, r, c = np.zeros((N, m, p)), np.zeros((N, p)), np.zeros((N, 2, 4))
    idx, X = np.zeros(2, np.int64), np.zeros((3, m))
    for args, says in [((R, r, c, np.array([0, 3]), X), r'in \[0, N\)'),
                       ((R, r, c, np.array([-1, 0]), X), r'in \[0, N\)'),
                       ((R, r, c, idx, np.zeros((2, m))), r'\(K \+ 1, m\)'),
                       ((np.zeros((N, m, 4)), np.zeros((N, 4)), c, idx, X), 'even'),
                       ((R, np.zeros((N, p + 1)), c, idx, X), r'r must be \(N, p\)'),
                       ((R, r, np.zeros((N, 3, 4)), idx, X), r'c must be \(N, 2, 4\)'),
                       ((R, r, c, idx.astype(np.int32), X), 'int64'),
                       ((R, r, c, idx, X.astype(np.float32)), 'float64'),
                       ((R, r, c, idx, np.zeros((m, 3)).T), 'contiguous')]:
        with pytest.raises((ValueError, TypeError, BufferError), match=says):
            affine_steps(*args)
    big = np.zeros(N * m * p + 3 * m)                  # X over R's last row: refused
    Rb, Xb = big[:N * m * p].reshape(N, m, p), big[N * m * p - m:].reshape(4, m)[:3]
    with pytest.raises(ValueError, match='share memory'):
        affine_steps(Rb, r, c, idx, Xb)
