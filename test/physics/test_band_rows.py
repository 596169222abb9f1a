"""Band rows of the cyclic steady state (physics/band_rows.py) against dense assembly.

Independent route: ElementAssembly.dense (one bincount into full n x n matrices), per instant,
of FlexibleFourBar.terms' element matrices (the element route the steppers use)."""
import copy

import numpy as np
import pytest

from fourbar_rig.config import load_config, parse_config
from fourbar_rig.physics.assembly import per_element
from fourbar_rig.physics.band_kernel import band_dot
from fourbar_rig.physics.band_rows import BandLayout, BandRows, band_terms, pair_dot
from fourbar_rig.physics.linkage_fe import FlexibleFourBar


def test_products_blocks_and_mean_equal_the_dense_matrices():
    """Also C v + K u at every instant of two of them (pair_dot)."""
    md = FlexibleFourBar(load_config('steel_342rpm'), elements=3)
    rng = np.random.default_rng(3)
    T = 4
    Ae = rng.standard_normal((T, md.n_el, 6, 6))
    lay = BandLayout(md, T)
    rows = BandRows(lay, lay.elements(Ae))
    D = md.dense(Ae)                                              # (T, n, n)
    x = rng.standard_normal((md.n, T))                            # DOF-major: x[:, t]
    r, c = np.array([0, 7, md.n - 1, 4]), np.array([2, 3, md.n - 2, 9, 0])
    assert np.allclose(rows.block(r, c), D[:, r][:, :, c], rtol=0, atol=1e-14)
    X = rng.standard_normal((md.n, 7))
    assert np.allclose(rows.mean_dot(X), D.mean(axis=0) @ X, rtol=0, atol=1e-13)
    assert np.allclose(rows.mean(), D.mean(axis=0), rtol=0, atol=1e-14)
    Ae2 = rng.standard_normal((T, md.n_el, 6, 6))
    other, D2 = BandRows(lay, lay.elements(Ae2)), md.dense(Ae2)
    u = rng.standard_normal((md.n, T))
    want = np.einsum('tij,jt->it', D, x) + np.einsum('tij,jt->it', D2, u)
    out = np.full((md.n, T), np.nan)                              # every entry written
    assert np.allclose(pair_dot(rows, x, other, u, out), want, rtol=0, atol=1e-12)


def test_band_kernel_refuses_what_it_cannot_multiply():
    D, x = np.zeros((3, 4, 2)), np.zeros((4, 2))
    for args, says in [((np.zeros((2, 4, 2)), x, np.zeros((4, 2))), 'nd odd'),
                       ((D, np.zeros((4, 3)), np.zeros((4, 3))), 'nd odd'),
                       ((D, x, np.zeros((4, 3))), 'one shape'),
                       ((D, x, x), 'share memory'),
                       ((D, x.astype(np.float32), np.zeros((4, 2))), 'float64'),
                       ((D, x, np.zeros((2, 4)).T), 'contiguous')]:
        with pytest.raises((ValueError, TypeError, BufferError), match=says):
            band_dot(*args, False)


def _variant(kind):
    cfg = load_config('steel_342rpm')
    raw = copy.deepcopy(cfg.raw)
    if kind == 'gravity, accelerating':
        raw['model']['gravity'] = [0.0, -9.81]
    if kind == 'sls':
        for name, m in raw['materials'].items():
            E = float(m['E'])
            raw['materials'][name] = {'kind': 'sls', 'E0': E, 'E_inf': 0.8 * E, 'tau': 0.01,
                                      'density': m['density']}
    return parse_config(raw)


@pytest.mark.parametrize('kind, elements', [('steel', None), ('steel', 1), ('sls', 3),
                                            ('gravity, accelerating', 2)])
def test_band_terms_equal_the_element_matrices_assembled(kind, elements):
    md = FlexibleFourBar(_variant(kind), elements)
    T = 24
    t = np.linspace(0.0, 0.2, T)
    w = 30.0 + (5.0 * t if kind.endswith('accelerating') else 0.0)
    st = md.rigid(2.0 + 30.0 * t, w, np.full(T, 5.0 if kind.endswith('accelerating') else 0.0))
    F = md.quasistatic_axial_forces(st)
    ks = md.visco.k_scales() if md.visco.active else None
    terms = md.terms(st, F, k_scale=ks)
    lay = BandLayout(md, T)
    every = np.arange(md.n)
    for rows, Ae in zip(band_terms(md, lay, st, F, md.pin_element_maps(st), ks),
                        (terms.M, terms.C, terms.K)):
        D = md.dense(Ae)
        assert np.allclose(rows.block(every, every), D, rtol=0, atol=1e-12 * np.abs(D).max())


def test_per_element_products_equal_one_einsum_over_the_instants():
    rng = np.random.default_rng(5)
    A, x = rng.standard_normal((7, 3, 6)), rng.standard_normal((11, 7, 6))
    want = np.einsum('eij,tej->tei', A, x)
    assert np.allclose(per_element(A, x), want, rtol=0, atol=1e-14 * np.abs(want).max())
