"""Periodic steady state: the cyclic system by GMRES (physics/cyclic.py) against today's method.

For each case (steel thesis mesh, the same with SLS viscoelastic links, 8, 16 and 32 elements a
span; 342 RPM, 1 deg steps) it prints, measured in the same process, the CPU time of one
steady-state solution cold (a fresh Simulation: the time-step validity check, kinematics,
every instant's matrices and quasistatic axial forces, the preconditioner, the solve and the
outputs) and warm (the same speed again) for
`Simulation.steady_state` and for the method it replaced in the same run: the fixed point of
the one-revolution map from the chain of step operators (periodic.revolution_map), refined on
the revolution actually stepped; for meshes whose maps do not fit in memory (32 elements a
span), GMRES on (I - Phi) with one banded revolution a product.  Also: the largest difference
of the gauge strains over their peak-to-peak, GMRES iterations, and the peak memory the new
solve allocates (tracemalloc, in a separate untimed run) per step and state number, which
stays flat if memory is linear in steps x N.  Best of --repeat; CPU time of this process (the
steadier figure on a shared machine; wall time is printed too).  `--quick`: the thesis mesh,
SLS and 8 elements, one run each (CI).  Run with OPENBLAS_NUM_THREADS=1 for one-core figures.

Measured 2026-12-16 on the 2-core machine shared with another engineer's benchmarks (load
0.6-1.6; CPU time, the steadier figure, moved up to 20 % between runs), cold new / today's:
thesis 33-40 / 94 ms (11 iterations), SLS 46-50 / 168 ms (12), 8 elements 49-55 / 330 ms (12),
16 elements 87-97 / 1400 ms (13), 32 elements 217-273 / 710 ms (15); strain diff <= 4.9e-10
of p-p; ~480 B a step and state number at every mesh.  Before the pin-block reordering and the
frequency-domain inertia: 57 / 79 / 116 / 243 / 860 ms cold, 13 / 13 / 16 / 24 / 42 iterations.
DIA band products and Givens GMRES (09:05-09:12, load 0.4-3.4, alternating runs of the previous
code and this one): GMRES CPU an iteration 0.91-1.08 / 1.42-1.67 / 6.7-7.8 ms against
1.02-1.15 / 1.59-1.81 / 8.0-8.8 ms (thesis / 8 / 32 elements), solve with set-up 26-29 /
37-43 / 155-178 against 27-28.7 / 39-44 / 183-196 ms; the whole cold steady state 38-40 / 48-53
/ 197-203 against 38-40 / 49-56 / 199-217 ms, within the noise at the thesis mesh.
"""
import argparse
import copy
import os
import sys
import time
import tracemalloc

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..'))

import numpy as np  # noqa: E402
from scipy.sparse.linalg import LinearOperator, gmres  # noqa: E402

from fourbar_rig.config import load_config, parse_config  # noqa: E402
from fourbar_rig.physics import cyclic, simulation  # noqa: E402
from fourbar_rig.physics.simulation import Simulation  # noqa: E402


def viscoelastic(cfg):
    raw = copy.deepcopy(cfg.raw)
    for name, m in raw['materials'].items():
        E = float(m['E'])
        raw['materials'][name] = {'kind': 'sls', 'E0': E, 'E_inf': 0.8 * E, 'tau': 0.01,
                                  'density': m['density']}
    return parse_config(raw)


def banded_revolutions(sim, rpm, tol=1e-9):
    """Yesterday's large-mesh method: GMRES on (I - Phi), one banded revolution a product."""
    br = sim._banded(rpm)[0]
    n = sim.model.n
    Xc = br.run(np.zeros(3 * n))
    c = Xc[-1]
    d = np.repeat([np.abs(Xc[:, k * n:(k + 1) * n]).max() + 1e-300 for k in range(3)], n)
    op = LinearOperator((len(c), len(c)), dtype=float,
                        matvec=lambda y: y - (br.run(d * y)[-1] - c) / d)
    y0, _ = gmres(op, c / d, rtol=tol, atol=0.0, restart=100, maxiter=5)
    return br.run(d * y0)


def todays_method(sim, rpm):
    """(states of the revolution, strains) of the method this replaced (module docstring)."""
    X = sim._linear_shooting(rpm) if sim._fits(rpm) else banded_revolutions(sim, rpm)
    _, period, N = sim._grid(rpm)
    res = sim._result(np.linspace(0.0, period, N + 1), X, rpm, N)
    return X, res


def best(fn, repeat):
    """(result, best wall time, best CPU time of this process) over ``repeat`` calls."""
    out, wall, cpu = None, [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return out, min(wall), min(cpu)


def measure(cfg, elements, repeat):
    rpm = cfg.rpm
    sims, iterations = [], []
    solve = cyclic.cyclic_steady_state

    def counted(*args, **kwargs):
        sol = solve(*args, **kwargs)
        iterations.append(sol.iterations)
        return sol

    def new_cold():
        sims.append(Simulation(cfg, elements=elements))
        return sims[-1].steady_state()
    simulation.cyclic_steady_state = counted
    try:
        ss, w_new, c_new = best(new_cold, repeat)
    finally:
        simulation.cyclic_steady_state = solve
    _, w_new_warm, c_new_warm = best(lambda: sims[-1].steady_state(), repeat)
    old = []

    def old_cold():
        old.append(Simulation(cfg, elements=elements))
        old[-1].check_validity(rpm)
        return todays_method(old[-1], rpm)
    (X, ref), w_old, c_old = best(old_cold, repeat)
    sim_old = old[-1]
    _, period, N = sim_old._grid(rpm)
    _, w_old_warm, c_old_warm = best(
        lambda: sim_old._result(np.linspace(0.0, period, N + 1), X, rpm, N), repeat)
    names = [m.name for m in sim_old.model.meshes]
    new = np.stack([ss.gauges[m]['strain'] for m in names], axis=1)
    want = np.stack([ref.gauges[m]['strain'] for m in names], axis=1)
    diff = float(np.max(np.abs(new - want) / np.ptp(want, axis=0)))
    sim = Simulation(cfg, elements=elements)
    w, period, N = sim._grid(rpm)
    tracemalloc.start()
    cyclic.cyclic_steady_state(sim.model, sim.scheme, period, N, sim.constant_speed(w))
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    m = sim.model.state_size
    return dict(m=m, c_new=c_new, c_old=c_old, w_new=w_new, w_old=w_old, c_new_warm=c_new_warm,
                c_old_warm=c_old_warm, diff=diff, it=iterations[-1], mb=peak / 1e6,
                per=peak / (N * m), fits=sim_old._fits(rpm))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--quick', action='store_true')
    p.add_argument('--repeat', type=int, default=3)
    a = p.parse_args(argv)
    steel = load_config('steel_342rpm')
    cases = [('thesis 4', steel, None), ('thesis, SLS', viscoelastic(steel), None),
             ('8', steel, 8)]
    if not a.quick:
        cases += [('16', steel, 16), ('32', steel, 32)]
    repeat = 1 if a.quick else max(1, a.repeat)
    print(f'(CPU times of this process, best of {repeat}; load average '
          f'{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores at the start)')
    print(f'{"span elements":>13} {"state":>5} {"cold ms":>8} {"today cold ms":>13} '
          f'{"speed-up":>8} {"wall ms":>8} {"today wall":>10} {"warm ms":>8} '
          f'{"today warm":>10} {"strain diff/p-p":>15} {"GMRES it":>8} {"peak MB":>8} '
          f'{"B/(step*N)":>10}  today')
    for label, cfg, el in cases:
        r = measure(cfg, el, repeat)
        today = 'one-revolution map' if r['fits'] else 'GMRES on I - Phi, banded revolutions'
        print(f'{label:>13} {r["m"]:>5} {r["c_new"] * 1e3:>8.1f} {r["c_old"] * 1e3:>13.1f} '
              f'{r["c_old"] / r["c_new"]:>8.2f} {r["w_new"] * 1e3:>8.1f} '
              f'{r["w_old"] * 1e3:>10.1f} {r["c_new_warm"] * 1e3:>8.2f} '
              f'{r["c_old_warm"] * 1e3:>10.2f} {r["diff"]:>15.1e} {r["it"]:>8} '
              f'{r["mb"]:>8.1f} {r["per"]:>10.0f}  {today}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
