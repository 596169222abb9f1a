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
SLS and 8 elements, one run each (CI).  `--phases`: also where a cold steady state's CPU goes,
phase by phase (each phase's own time, the best run).  Run with OPENBLAS_NUM_THREADS=1 for
one-core figures.

Measured 2026-12-16 14:07-14:10 UTC (the 2-core machine shared with other sessions' work, load
0.6-2.6: the same code's cold figure moved by up to 40 % between runs), alternating main and
this code, two runs each, cold ms main / this: thesis 96.4-100.4 / 73.3-93.2, SLS 97.8-121.0 /
88.0-127.8, 8 elements 99.0-143.2 / 84.6-117.5, 16 elements 152.5-156.1 / 138.9-141.7,
32 elements 318.8-336.6 / 283.7-316.7 (11 / 12 / 12 / 13 / 15 iterations, unchanged); strain
diff <= 4.9e-10 of p-p as before (the solutions moved by <= 1.7e-11 of the p-p against
main's); 202-250 B a step and state number (262-334 before).  The steadier figure, one process
alternating the two (main imported as a renamed package, 15 rounds of cold steady states, load
0.8 / 2.5), CPU ms min / median: thesis 62.1 / 72.6 -> 57.8 / 66.7 and 59.4 / 73.1 -> 55.0 /
64.2, 8 elements 86.5 / 92.3 -> 81.5 / 97.5 and 81.1 / 98.6 -> 76.5 / 92.7, 32 elements
306.7 / 323.2 -> 274.6 / 292.8 and 282.0 / 326.3 -> 263.5 / 297.9 (paired median ratio 0.93
/ 0.94 / 0.89-0.91).  What changed: GMRES on the scaled spectrum (3 FFTs of the sequence a
product, not 5), the sequences and band matrices DOF-major (FFTs along contiguous rows), the
pin block's a and dM a joined to the big FFTs, its 10 x 10 products on instants-last matrices,
the frame bands as one GEMM, the solve's big arrays kept for the Simulation's other speeds.
Measured and not kept: numba kernels (C v + K u in one pass, the weighted mean-mass product,
the axial band terms, a page-fault-free workspace kept between Simulations): paired ratio to
main 0.84 / 0.79 / 0.78, but numba would load with the linear steady state (a fresh process:
import +0.3 s, first steady state +0.45 s from numba's cache, max RSS 74 -> 176-200 MiB),
which test_architecture keeps to the nonlinear models, and "cold" is a fresh Simulation.

Earlier, 2026-12-16 10:30-11:15 UTC (the 2-core machine shared with other sessions' work, load
0.6-2.2, and slower than at 09:00: today's method took 185-210 ms on the thesis mesh against
94 ms then), cold this code / the previous commit's cyclic solve (main at 927ae8b and 1edb863,
its bench run just before, load 0.4-0.8) / today's method, ms: thesis 58-65 / 67-71 / 185-211
(11 iterations), SLS 82-97 / 106-107 / 310-335 (12), 8 elements 77-84 / 89-97 / 433-471 (12),
16 elements 133-141 / 155-166 / 1686-1862 (13), 32 elements 268-299 / 324-331 / 1267-1547
(15); strain diff <= 4.9e-10 of p-p (the same as before: the solutions moved by <= 4e-11 of
the p-p); 305-334 B a step and state number (437-457 before).  In runs alternating main and this code
(a fresh process each, 12 cold steady states, min): thesis 81-88 / 58-60 ms, 8 elements
128-137 / 88-90, 32 elements 363-369 / 304-318.  Where the thesis mesh's ~55 ms go
(`--phases`, best of 7, load 0.6): GMRES 21.3 (12 products of ~1.6 ms: five FFTs of the
sequence, two DIA band products, the pin block's transform, the modal projection; Arnoldi
~1.5), preconditioner set-up 6.4, every instant's matrices 5.6, outputs 4.9, axial forces 4.7,
the true-residual check, transfer functions and states 4.4 ('other'), pin maps and loads 3.4,
model build 1.9, kinematics 1.4, validity check 0.7.  What this code changed: the matrices straight into
band diagonals (no (T, n_el, 6, 6) element arrays: no page faults left, ~3800 a run before at
~4.5 us each on this VM), per-element einsums for the loads and the viscoelastic history, the
preconditioner's averages as GEMMs, one BLAS-thread controller a process (threadpool_limits:
1.45 ms a call), Gram-Schmidt's second pass only when the first leaves < 5 % of the norm.
A direct method (the revolution map's chain of step operators, then its fixed point) was
measured for the small mesh and not taken: the step operators 131 ms and the chain 55 ms alone
at the thesis mesh (18 n^3 flops a step, ~300 Mflop), against 55-60 ms for the whole cyclic
steady state.
Earlier (09:00, a quieter machine): thesis 33-40 / 94 ms (11 iterations), SLS 46-50 / 168 ms,
8 elements 49-55 / 330 ms, 16 elements 87-97 / 1400 ms, 32 elements 217-273 / 710 ms (new /
today's).  Before the pin-block reordering and the frequency-domain inertia: 57 / 79 / 116 /
243 / 860 ms cold, 13 / 13 / 16 / 24 / 42 iterations.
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


PHASES = [('model build', 'simulation', 'Simulation.__init__'),
          ('validity check', 'simulation', 'Simulation.check_validity'),
          ('kinematics', 'linkage_fe', 'FlexibleFourBar.rigid'),
          ('pin maps, loads', 'linkage_fe', 'FlexibleFourBar.pin_element_maps'),
          ('pin maps, loads', 'linkage_fe', 'FlexibleFourBar.element_loads'),
          ('axial forces', 'linkage_fe', 'FlexibleFourBar.quasistatic_axial_forces'),
          ('instant matrices', 'cyclic', 'band_terms'),
          ('instant matrices', 'cyclic', 'BandLayout'),
          ('preconditioner set-up', 'cyclic', 'averaged_preconditioner'),
          ('GMRES', 'cyclic', 'gmres'),
          ('outputs', 'simulation', 'Simulation._result')]


def phases(cfg, elements, repeat):
    """{phase: best CPU [s]} of a cold steady state, each phase's own time (a phase called
    inside another, e.g. the kinematics of the validity check, counts as its own), 'other' the
    rest (transfer functions, the true-residual check, the states, the set-up in between)."""
    from fourbar_rig.physics import linkage_fe
    mods = {'simulation': simulation, 'linkage_fe': linkage_fe, 'cyclic': cyclic}
    spent, stack, saved = {}, [], []

    def timed(label, fn):
        def run(*args, **kwargs):
            stack.append(0.0)
            c0 = time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                took = time.process_time() - c0
                inner = stack.pop()
                spent[label] = spent.get(label, 0.0) + took - inner
                if stack:
                    stack[-1] += took
        return run
    for label, mod, name in PHASES:
        owner = mods[mod]
        if '.' in name:
            owner, name = getattr(owner, name.split('.')[0]), name.split('.')[1]
        saved.append((owner, name, owner.__dict__.get(name)))
        setattr(owner, name, timed(label, getattr(owner, name)))
    best_run: dict = {}
    try:
        for _ in range(repeat + 2):
            spent.clear()
            c0 = time.process_time()
            Simulation(cfg, elements=elements).steady_state()
            spent['total'] = time.process_time() - c0
            if not best_run or spent['total'] < best_run['total']:
                best_run = dict(spent)
    finally:
        for owner, name, fn in reversed(saved):
            if fn is None:
                delattr(owner, name)                  # it was inherited
            else:
                setattr(owner, name, fn)
    best_run['other'] = best_run['total'] - sum(v for k, v in best_run.items() if k != 'total')
    return best_run


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--quick', action='store_true')
    p.add_argument('--repeat', type=int, default=3)
    p.add_argument('--phases', action='store_true',
                   help='also where a cold steady state\'s CPU goes, per phase (best run)')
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
    if a.phases:
        print(f'\nWhere a cold steady state goes (CPU ms, the best of {repeat + 2} runs):')
        rows = {label: phases(cfg, el, repeat) for label, cfg, el in cases}
        names = list(dict.fromkeys([p[0] for p in PHASES] + ['other', 'total']))
        print(f'{"phase":>22} ' + ' '.join(f'{label:>12}' for label in rows))
        for name in names:
            print(f'{name:>22} ' + ' '.join(f'{r.get(name, 0.0) * 1e3:>12.1f}'
                                            for r in rows.values()))
    return 0


if __name__ == '__main__':
    sys.exit(main())
