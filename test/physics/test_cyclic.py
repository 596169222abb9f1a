"""The cyclic-system steady state (physics/cyclic.py) against the dense step maps, and its GMRES.

Independent route: one revolution of the dense step maps x[k+1] = A[k] x[k] + b[k]
(newmark.step_maps: every step's own effective-matrix solve, the viscoelastic internal variables
stepped as the transient steps them) started from the steady state's x(0) must come back to x(0)
and give the same gauge strains and deflections, to 1e-9 of their peak-to-peak.  Elastic and
SLS links, generalized-alpha and Newmark (whose Nyquist harmonic carries accelerations only).
The textbook-step check of the elastic steady state is test_periodic.py.
"""
import copy

import numpy as np
import pytest

import fourbar_rig.physics.simulation as simulation
from fourbar_rig.config import load_config, parse_config
from fourbar_rig.errors import SolverError
from fourbar_rig.physics.cyclic import cyclic_steady_state, gmres
from fourbar_rig.physics.newmark import propagate, step_maps
from fourbar_rig.physics.simulation import Simulation


def config(step_deg, scheme='generalized_alpha', sls=False):
    raw = copy.deepcopy(load_config('steel_342rpm').raw)
    raw['integration'].update(step_deg=step_deg, scheme=scheme)
    if sls:
        for name, m in raw['materials'].items():
            E = float(m['E'])
            raw['materials'][name] = {'kind': 'sls', 'E0': E, 'E_inf': 0.8 * E, 'tau': 0.01,
                                      'density': m['density']}
    return parse_config(raw)


@pytest.mark.parametrize('cfg, elements', [
    (config(2.0, sls=True), None),
    (config(4.0), 8),
    (config(3.0, scheme='newmark'), None),
], ids=['SLS thesis mesh', '8 elements a span', 'Newmark'])
def test_steady_state_is_the_periodic_solution_of_the_dense_step_maps(cfg, elements):
    sim = Simulation(cfg, elements=elements)
    ss = sim.steady_state()
    rpm = cfg.rpm
    w, period, N = sim._grid(rpm)
    t = np.linspace(0.0, period, N + 1)
    A, b, _ = step_maps(sim.model, t, sim.constant_speed(w), sim.scheme)
    X = propagate(A, b, ss.states[0])
    ref = sim._result(t, X, rpm, N)
    for link in ss.gauges:
        for q in ('strain', 'w'):
            want = ref.gauges[link][q]
            assert np.max(np.abs(ss.gauges[link][q] - want)) < 1e-9 * np.ptp(want)
            assert abs(want[-1] - want[0]) < 1e-9 * np.ptp(want)     # periodic
    assert ss.periodicity_residual < 1e-8


def test_gmres_solves_a_nonsymmetric_system_in_at_most_n_products():
    rng = np.random.default_rng(7)
    n = 40
    A = np.eye(n) * 4 + rng.standard_normal((n, n)) / np.sqrt(n)
    b = rng.standard_normal(n)
    x, products = gmres(lambda v: A @ v, b, 1e-12, 200, restart=15)
    assert np.linalg.norm(A @ x - b) <= 1e-11 * np.linalg.norm(b)
    assert np.allclose(x, np.linalg.solve(A, b), rtol=0, atol=1e-10 * np.abs(x).max())
    x1, products1 = gmres(lambda v: A @ v, b, 1e-12, 200, restart=n)
    assert products1 <= n and products <= 200


def test_gmres_takes_the_minimal_residual_of_each_krylov_space():
    """Independent reference: the least-squares minimum of |A x - b| over the explicit Krylov
    space span(b, Ab, ..., A^(j-1) b) (orthonormalised by QR); and I + (rank k) needs k + 1."""
    rng = np.random.default_rng(11)
    n = 30
    A = np.eye(n) * 3 + rng.standard_normal((n, n)) / np.sqrt(n)
    b = rng.standard_normal(n)
    for j in (1, 3, 6):
        x, products = gmres(lambda v: A @ v, b, 1e-14, j)
        Kr = np.linalg.qr(np.stack([np.linalg.matrix_power(A, i) @ b for i in range(j)], 1))[0]
        c = np.linalg.lstsq(A @ Kr, b, rcond=None)[0]
        assert products == j
        assert np.isclose(np.linalg.norm(A @ x - b), np.linalg.norm(A @ Kr @ c - b), rtol=1e-8)
    k = 4
    B = np.eye(n) + rng.standard_normal((n, k)) @ rng.standard_normal((k, n)) / n
    x, products = gmres(lambda v: B @ v, b, 1e-10, 50)
    assert products <= k + 1 and np.linalg.norm(B @ x - b) <= 1e-9 * np.linalg.norm(b)


def test_where_gmres_stalls_the_one_revolution_map_gives_the_same_steady_state(monkeypatch):
    cfg = config(3.0)
    good = Simulation(cfg).steady_state()

    def stalls(*args, **kwargs):
        raise SolverError('stalled')
    monkeypatch.setattr(simulation, 'cyclic_steady_state', stalls)
    fallback = Simulation(cfg).steady_state()
    want = good.gauges['coupler']['strain']
    assert np.max(np.abs(fallback.gauges['coupler']['strain'] - want)) < 1e-9 * np.ptp(want)


def test_gmres_iterations_do_not_grow_with_the_mesh():
    """The pin block's constant-stiffness transform, ordered from the rocker side, keeps the
    iterations flat in the mesh (in the natural order: 13 on the thesis mesh, 42 at 32)."""
    its = {}
    for elements in (None, 32):
        sim = Simulation(load_config('steel_342rpm'), elements=elements)
        w, period, N = sim._grid(sim.cfg.rpm)
        its[elements] = cyclic_steady_state(sim.model, sim.scheme, period, N,
                                            sim.constant_speed(w)).iterations
    assert its[32] <= its[None] + 6 and its[32] <= 20, its
