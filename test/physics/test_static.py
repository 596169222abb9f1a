"""The condensed static solve (physics/static.py) against a dense solve of K0(t) u = f(t)."""
import numpy as np
import pytest

from fourbar_rig.config import load_config
from fourbar_rig.physics.linkage_fe import FlexibleFourBar


@pytest.mark.parametrize('elements', [None, 8])
def test_quasistatic_axial_forces_equal_a_dense_solve_at_every_instant(elements):
    md = FlexibleFourBar(load_config('steel_342rpm'), elements)
    th = np.linspace(0.0, 2 * np.pi, 37)
    st = md.rigid(th, 35.8 + 0 * th, 3.0 + 0 * th)     # an angular acceleration too
    F = md.quasistatic_axial_forces(st)
    F_dense = dense_axial_forces(md, st)
    assert np.ptp(F_dense) > 1.0                          # the loads do stretch the links
    assert np.max(np.abs(F - F_dense)) <= 1e-9 * np.max(np.abs(F_dense))


def dense_axial_forces(md, st):
    """Independent route: the full dense static stiffness and load, one solve an instant."""
    t = md.terms(st, 0.0)
    K = md.dense(np.swapaxes(t.Bp, -1, -2) @ md.k @ t.Bp)
    f = md.scatter(t.f)
    F_dense = []
    for i in range(K.shape[0]):
        u = np.linalg.solve(K[i], f[i])
        q = np.concatenate([u, [0.0]])[md.dof]
        q = np.einsum('eij,ej->ei', t.Bp[i], q)
        F_dense.append(md.EA / md.L * (q[:, 3] - q[:, 0]))
    return np.array(F_dense)


def test_the_condensation_a_model_keeps_is_right_at_later_speeds_and_for_no_other_model():
    """The model keeps its StaticCondensation from the first solve (it depends on the element
    stiffnesses only): later speeds and crank accelerations still equal the dense solve, and
    models of other meshes, solved in between, get their own (3 speeds x 4 solves counted)."""
    cfg = load_config('steel_342rpm')
    th = np.linspace(0.0, 2 * np.pi, 13)
    md = FlexibleFourBar(cfg)
    solved = 0
    for model in (md, FlexibleFourBar(cfg, 8), FlexibleFourBar(cfg, 2), md):
        for w, a in ((35.8, 0.0), (90.0, 40.0), (10.0, -5.0)):
            st = model.rigid(th, w + 0 * th, a + 0 * th)
            F, F_dense = model.quasistatic_axial_forces(st), dense_axial_forces(model, st)
            assert F.shape == (len(th), model.n_el)
            assert np.max(np.abs(F - F_dense)) <= 1e-9 * np.max(np.abs(F_dense))
            solved += 1
    assert solved == 12


def test_pin_block_is_the_pin_elements_dofs_and_the_rest_does_not_change():
    md = FlexibleFourBar(load_config('steel_342rpm'))
    th = np.linspace(0.0, 2 * np.pi, 5)
    st = md.rigid(th, 35.8 + 0 * th, 0 * th)
    Bp = md.pin_maps(st)[0]
    K = md.dense(md.static_stiffness(Bp))
    S = md.pin_block()
    assert len(S) == 10
    R = np.setdiff1d(np.arange(md.n), S)
    assert np.ptp(K[:, S][:, :, S], axis=0).max() > 1e6      # the pin block turns
    assert np.ptp(K[:, R][:, :, R], axis=0).max() == 0.0     # the rest is constant
    assert np.ptp(K[:, R][:, :, S], axis=0).max() == 0.0
