"""Physics core speed: steps/s and real-time factor against a 1984-style dense baseline.

Prints, for the thesis mesh and for 8, 16, 32, 64 elements on each free span at 342 RPM and
1 deg steps: the production path (step maps built once a revolution, vectorised over time,
then one matrix-vector product a step) and, in the same process, a baseline that re-assembles
dense matrices and calls a dense solver every step, as the 1984 code did (newmark.Integrator).
Also the wall time of one periodic steady-state solution.  `--quick` runs two meshes briefly.
Run with OPENBLAS_NUM_THREADS=1 for the one-core figures (the Makefile sets it).
"""
import argparse
import os
import sys
import time

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..'))

import numpy as np  # noqa: E402

from fourbar_rig.config import load_config  # noqa: E402
from fourbar_rig.newmark import Integrator  # noqa: E402
from fourbar_rig.simulation import Simulation  # noqa: E402


def measure(cfg, elements, revs, baseline_steps):
    sim = Simulation(cfg, elements=elements)
    w, period, steps = sim._grid(cfg.rpm)
    t0 = time.perf_counter()
    list(sim.map_blocks(cfg.rpm)) if sim._fits(cfg.rpm) else None
    build = time.perf_counter() - t0
    t0 = time.perf_counter()
    sim.transient(revs)
    run = time.perf_counter() - t0
    t0 = time.perf_counter()
    ss = sim.steady_state()
    steady = time.perf_counter() - t0
    it = Integrator(sim.model, sim.constant_speed(w), sim.scheme)
    s = it.initial(0.0)
    dt = period / steps
    t0 = time.perf_counter()
    for k in range(1, baseline_steps + 1):
        s = it.step(s, k * dt)
    base = (time.perf_counter() - t0) / baseline_steps
    per_step = run / (revs * steps)
    return dict(dofs=sim.model.n, per_step_us=per_step * 1e6, rtf=dt / per_step,
                base_us=base * 1e6, base_rtf=dt / base, speedup=base / per_step,
                build_s=build, steady_ms=steady * 1e3, residual=ss.periodicity_residual)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--quick', action='store_true')
    a = p.parse_args(argv)
    cfg = load_config('steel_342rpm')
    meshes = [None, 8] if a.quick else [None, 8, 16, 32, 64]
    revs = 1 if a.quick else 5
    print(f'{"span elements":>13} {"DOFs":>5} {"us/step":>9} {"x real time":>11} '
          f'{"baseline us/step":>16} {"baseline x RT":>13} {"speed-up":>8} '
          f'{"maps build s":>12} {"steady ms":>9} {"residual":>9}')
    for m in meshes:
        r = measure(cfg, m, revs, 30 if a.quick else 200)
        print(f'{(m or "thesis 4"):>13} {r["dofs"]:>5} {r["per_step_us"]:>9.1f} {r["rtf"]:>11.1f} '
              f'{r["base_us"]:>16.1f} {r["base_rtf"]:>13.2f} {r["speedup"]:>8.1f} '
              f'{r["build_s"]:>12.3f} {r["steady_ms"]:>9.1f} {r["residual"]:>9.1e}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
