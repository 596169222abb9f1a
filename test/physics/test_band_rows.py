"""Band rows of the cyclic steady state (physics/band_rows.py) against dense assembly.

Independent route: ElementAssembly.dense (one bincount into full n x n matrices), per instant."""
import numpy as np

from fourbar_rig.config import load_config
from fourbar_rig.physics.band_rows import BandLayout, BandRows
from fourbar_rig.physics.linkage_fe import FlexibleFourBar


def test_products_blocks_and_mean_equal_the_dense_matrices():
    md = FlexibleFourBar(load_config('steel_342rpm'), elements=3)
    rng = np.random.default_rng(3)
    T = 4
    Ae = rng.standard_normal((T, md.n_el, 6, 6))
    rows = BandRows(BandLayout(md, T), Ae)
    D = md.dense(Ae)                                              # (T, n, n)
    x = rng.standard_normal((T, md.n))
    assert np.allclose(rows.dot(x), np.einsum('tij,tj->ti', D, x), rtol=0, atol=1e-12)
    r, c = np.array([0, 7, md.n - 1, 4]), np.array([2, 3, md.n - 2, 9, 0])
    assert np.allclose(rows.block(r, c), D[:, r][:, :, c], rtol=0, atol=1e-14)
    assert np.allclose(rows.mean_csr().toarray(), D.mean(axis=0), rtol=0, atol=1e-14)
