"""Benchmark: the ISO/TS 18571 rating with the standard's DTW band, time and memory.

Run as a script (not collected by pytest):  python bench/bench_metrics.py [--quick]

1. Warm process: `iso_rating` of two traces of n samples (n = 1k, 10k, and 100k without
   --quick), band ceil(0.1 n') - 1: best-of-R wall time (time.perf_counter), peak traced memory
   (tracemalloc, which sees NumPy's buffers) and the rise of the peak RSS.
2. Baselines in the same run: the same rating with a full-matrix DTW (n x n accumulated cost
   filled cell by cell in the band, then dtwalign's backtrack, as the reference
   implementation does), at n = 1k (and 2k): time and memory ratios, and that the results
   agree; and the DTW alone as a NumPy anti-diagonal sweep (the same recursion vectorised
   along each anti-diagonal, the means a compiled kernel was chosen over) at 360 points and
   1k (10k): time ratio, and that its sums equal the kernel's to the bit; the kernel also on
   white noise (its time does not depend on the data).
3. Whole processes (cold start counted; the kernel is a C extension, so nothing compiles at
   run time): a fresh interpreter that imports the package and rates one pair of 10k traces;
   and ``fourbar-rig compare`` of a 10,000-sample CSV (342 rpm steel preset, 5 kHz, 11
   revolutions) against the model, writing report.json and overlay.png (drawn with Pillow):
   the median of R runs (wall time, CPU time user + sys, peak RSS of that process, by
   os.wait4), beside the baselines ``python -c "import numpy"`` and ``python -c "import
   matplotlib.figure"`` (what drawing the overlay with matplotlib would cost before drawing
   anything) in the same run, with the load average before and after. The compare runs use
   the installed package (byte-compiled by pip; `make bench` installs first), not the source
   tree. Budget (issue 11): 1.5 s and 100 MB.
--quick: one repetition (R = 2), no 100k, baselines at 1k (what CI runs so the script cannot
rot). Figures depend on the load of the machine: compare the ratios.
"""

import argparse
import math
import os
import pathlib
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fourbar_rig.comparison import iso18571  # noqa: E402
from fourbar_rig.comparison.dtw import DtwResult, banded_dtw, standard_radius  # noqa: E402
from fourbar_rig.comparison.iso18571 import iso_rating  # noqa: E402


def traces(n, seed=0):
    """A simulated-like reference and a measured-like trace (scaled, 3 deg late, smooth noise)
    on an n-point revolution grid."""
    theta = np.arange(n) * (2 * np.pi / n)

    def shape(x):
        return np.sin(x) + 0.5 * np.sin(3 * x + 1.0) + 0.2 * np.cos(7 * x)

    rng = np.random.default_rng(seed)
    noise = np.fft.irfft(np.fft.rfft(rng.standard_normal(n))[: n // 2 + 1]
                         * (np.arange(n // 2 + 1) < 40), n)       # harmonics < 40 only
    noise *= 0.03 / noise.std()
    return 1.05 * shape(theta - np.deg2rad(3.0)) + noise, shape(theta)


def full_matrix_dtw(comparison, reference, radius):
    """Baseline: the whole (n, n) accumulated-cost matrix, band cells filled one by one, then
    the backtrack from (n-1, n-1) to the first least of (i-1, j), (i, j-1), (i-1, j-1)."""
    c, t = np.asarray(comparison, float).tolist(), np.asarray(reference, float).tolist()
    n = len(c)
    acc = np.full((n, n), np.inf)
    for i in range(n):
        row, up = acc[i], acc[i - 1] if i else None
        ci = c[i]
        for j in range(max(0, i - radius), min(n, i + radius + 1)):
            x = (ci - t[j]) * (ci - t[j])
            if i == 0:
                row[j] = x if j == 0 else row[j - 1] + x
            elif j == 0:
                row[j] = up[j] + x
            else:
                row[j] = min(up[j], row[j - 1], up[j - 1]) + x
    i = j = n - 1
    err, ref = abs(c[i] - t[j]), abs(t[j])
    while i or j:
        cand = [acc[i - 1, j] if i else np.inf, acc[i, j - 1] if j else np.inf,
                acc[i - 1, j - 1] if i and j else np.inf]
        k = cand.index(min(cand))
        i, j = (i - 1, j) if k == 0 else (i, j - 1) if k == 1 else (i - 1, j - 1)
        err += abs(c[i] - t[j])
        ref += abs(t[j])
    return DtwResult(float(acc[-1, -1]), err, ref, radius)


def numpy_sweep_dtw(comparison, reference, radius):
    """Baseline: the banded recursion of fourbar_rig.comparison.dtw vectorised along each
    anti-diagonal i + j = k (its cells depend only on diagonals k - 1 and k - 2): the same
    operations on the same values, so the same sums to the bit, in 2n - 1 NumPy steps."""
    c, t = np.asarray(comparison, float), np.asarray(reference, float)
    n = c.size
    r = min(int(radius), n - 1)
    tr = t[::-1].copy()
    atr = np.abs(tr)
    # (D, E, R) of diagonals k - 2, k - 1, k, indexed by i + 1 (slot 0: a virtual i = -1)
    p2, p1, cur = (np.vstack([np.full(n + 2, np.inf), np.zeros((2, n + 2))]) for _ in range(3))
    buf = np.empty((3, n + 1))
    for k in range(2 * n - 1):
        lo, hi = max(0, k - (n - 1), (k - r + 1) // 2), min(n - 1, k, (k + r) // 2)
        b = buf[:, :hi - lo + 1]
        np.subtract(c[lo:hi + 1], tr[n - 1 - k + lo:n - k + hi], out=b[1])
        np.multiply(b[1], b[1], out=b[0])
        np.abs(b[1], out=b[1])
        b[2] = atr[n - 1 - k + lo:n - k + hi]
        if k == 0:
            cur[:, 1] = b[:, 0]
        else:
            up, left, diag = p1[:, lo:hi + 1], p1[:, lo + 1:hi + 2], p2[:, lo:hi + 1]
            best = np.where(left[0] < up[0], left, up)          # vertical, then horizontal
            best = np.where(diag[0] < best[0], diag, best)      # then diagonal
            np.add(best, b, out=cur[:, lo + 1:hi + 2])
        cur[0, lo] = cur[0, hi + 2] = np.inf                    # off the band
        p2, p1, cur = p1, cur, p2
    return DtwResult(float(p1[0, n]), float(p1[1, n]), float(p1[2, n]), r)


def baseline_rating(comparison, reference):
    """`iso_rating` with the full-matrix DTW in place of the compiled one."""
    original = iso18571.banded_dtw
    iso18571.banded_dtw = full_matrix_dtw
    try:
        return iso_rating(comparison, reference)
    finally:
        iso18571.banded_dtw = original


def measure(fn, args, repeats):
    """Best wall time [s] of `repeats` calls, peak traced memory [B] and peak-RSS rise [B];
    the CPU time of the fastest call is in measure.cpu [s] (on a shared machine the wall time
    also counts the waits for a core)."""
    best = math.inf
    for _ in range(repeats):
        start, cpu0 = time.perf_counter(), time.process_time()
        result = fn(*args)
        wall = time.perf_counter() - start
        if wall < best:
            best, measure.cpu = wall, time.process_time() - cpu0
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    tracemalloc.start()
    fn(*args)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    rss = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss0) * 1024
    return best, peak, rss, result


# Runs argv[2:] as a child forked from this small interpreter (python -S, ~9 MiB) and writes its
# exit code, wall time, CPU time and peak RSS to argv[1]. A child started straight from the
# benchmark (subprocess uses vfork) would report the benchmark's own RSS as its peak: Linux
# keeps the high-water mark of the address space it was started from.
_PROBE = """import os, sys, time
t0 = time.perf_counter()
pid = os.fork()
if pid == 0:
    os.execv(sys.argv[2], sys.argv[2:])
_, status, ru = os.wait4(pid, 0)
with open(sys.argv[1], 'w') as fh:
    fh.write('%d %r %r %d' % (os.waitstatus_to_exitcode(status), time.perf_counter() - t0,
                              ru.ru_utime + ru.ru_stime, ru.ru_maxrss))
"""


def whole_process(cmd, env=None, cwd=None):
    """Wall time [s], CPU time user + sys [s] and peak RSS [MiB] of one child process alone
    (os.wait4 in a small forking probe, see _PROBE)."""
    with tempfile.NamedTemporaryFile('r', suffix='.txt') as res:
        out = subprocess.run([sys.executable, '-S', '-c', _PROBE, res.name] + list(cmd),
                             capture_output=True, text=True, env=env, cwd=cwd)
        fields = res.read().split()
    if out.returncode != 0 or len(fields) != 4 or fields[0] != '0':
        raise SystemExit(f'{cmd[0]} failed ({fields[:1] or out.returncode}): '
                         f'{out.stderr.strip()[-300:]}')
    return float(fields[1]), float(fields[2]), int(fields[3]) / 1024


def medians(got):
    """Median wall [s], CPU [s] and peak RSS [MiB] of whole_process results."""
    return tuple(statistics.median(g[i] for g in got) for i in range(3))


def median_process(cmd, env, runs):
    """Median wall [s], CPU [s] and peak RSS [MiB] of `runs` runs of cmd, and every wall time."""
    got = [whole_process(cmd, env) for _ in range(runs)]
    return medians(got) + ([g[0] for g in got],)


def write_csv(path, n, fs=5000.0, rpm=342.0):
    """n samples of the model's strain at rpm, 5 % high, with a trigger pulse column."""
    from fourbar_rig.comparison.reference_trace import ModelReference
    from fourbar_rig.config import load_config
    cfg = load_config('steel_342rpm')
    trace = ModelReference(cfg).at(rpm).values
    t = np.arange(n) / fs
    ang = (t * rpm / 60.0 * 360.0) % 360.0
    grid = np.arange(360.0)
    v = np.column_stack([np.interp(ang, grid, trace[:, k], period=360.0) for k in range(2)])
    level = np.zeros(n)
    level[np.searchsorted(t, np.arange(1, 12) * 60.0 / rpm)] = 1.0
    with open(path, 'w') as fh:
        fh.write('# quantity: strain\ntime_s,coupler,rocker,trigger\n')
        for row in zip(t, 1.05 * v[:, 0], 1.05 * v[:, 1], level):
            fh.write('%.9f,%.6e,%.6e,%d\n' % row)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='one pass, no 100k, baseline 1k')
    args = parser.parse_args(argv)
    repeats = 1 if args.quick else 5
    sizes = (1000, 10000) if args.quick else (1000, 10000, 100000)
    print(f'1. ISO/TS 18571 rating, warm, best of {repeats}; DTW band ceil(0.1 n\') - 1')
    print(f'{"n":>7} {"radius":>7} {"wall ms":>9} {"CPU ms":>9} {"traced MiB":>11} '
          f'{"RSS+ MiB":>9}  R grade')
    for n in sizes:
        c, t = traces(n)
        sec, peak, rss, res = measure(iso_rating, (c, t), 1 if n > 10000 else repeats)
        print(f'{n:>7} {res.dtw_radius:>7} {sec * 1e3:9.1f} {measure.cpu * 1e3:9.1f} '
              f'{peak / 2**20:11.2f} {rss / 2**20:9.1f}  {res.overall:.4f} {res.grade}')
    print('\n2. baselines in this run: the same rating with a full-matrix DTW')
    print(f'{"n":>7} {"ms ours":>9} {"ms full":>9} {"x faster":>9} {"MiB ours":>9} '
          f'{"MiB full":>9} {"x memory":>9}  same R')
    for n in (1000,) if args.quick else (1000, 2000):
        c, t = traces(n)
        ours_s, ours_b, _, ours = measure(iso_rating, (c, t), repeats)
        base_s, base_b, _, base = measure(baseline_rating, (c, t), 1)
        same = math.isclose(ours.overall, base.overall, rel_tol=1e-12)
        print(f'{n:>7} {ours_s * 1e3:9.2f} {base_s * 1e3:9.1f} {base_s / ours_s:9.0f} '
              f'{ours_b / 2**20:9.2f} {base_b / 2**20:9.1f} {base_b / ours_b:9.0f}  {same}')
    print('   and the DTW alone as a NumPy anti-diagonal sweep, standard band; the kernel also on')
    print('   white noise (every tie-rule comparison a coin toss: a branching loop mispredicts)')
    print(f'{"n":>7} {"ms kernel":>10} {"ms noise":>9} {"ms numpy":>9} {"x slower":>9}  same sums')
    for n in (360, 1000) if args.quick else (360, 1000, 10000):
        c, t = traces(n)
        r = standard_radius(n)
        k_s, _, _, k_res = measure(banded_dtw, (c, t, r), repeats)
        noise = np.random.default_rng(n).standard_normal((2, n))
        w_s = measure(banded_dtw, (noise[0], noise[1], r), repeats)[0]
        np_s, _, _, np_res = measure(numpy_sweep_dtw, (c, t, r), 1)
        print(f'{n:>7} {k_s * 1e3:10.2f} {w_s * 1e3:9.2f} {np_s * 1e3:9.1f} {np_s / k_s:9.0f}  '
              f'{k_res == np_res}')
    runs = 2 if args.quick else 7
    load0 = os.getloadavg()
    print(f'\n3. whole processes (cold start counted), median of {runs} runs; load average '
          f'{load0[0]:.1f} on {os.cpu_count()} CPUs')
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND='Agg')
    base_wall, base_cpu, base_rss, _ = median_process([sys.executable, '-c', 'import numpy'],
                                                      env, runs)
    print(f'python -c "import numpy" (baseline):  {base_wall:.2f} s wall, {base_cpu:.2f} s CPU, '
          f'peak RSS {base_rss:.0f} MiB')
    code = ('import numpy as np\nfrom fourbar_rig.comparison.iso18571 import iso_rating\n'
            'x = np.arange(10000) * (2 * np.pi / 10000)\n'
            'print(iso_rating(1.05 * np.sin(x - 0.05), np.sin(x)).overall)\n')
    sec, cpu, rss, _ = median_process([sys.executable, '-c', code], env, runs)
    print(f'python -c "import; rate two 10k traces": {sec:.2f} s wall, {cpu:.2f} s CPU, '
          f'peak RSS {rss:.0f} MiB')
    mpl_wall, mpl_cpu, mpl_rss, _ = median_process(
        [sys.executable, '-c', 'import matplotlib.figure'], env, runs)
    print(f'python -c "import matplotlib.figure" (baseline): {mpl_wall:.2f} s wall, '
          f'{mpl_cpu:.2f} s CPU, peak RSS {mpl_rss:.0f} MiB')
    cli = pathlib.Path(sys.executable).parent / 'fourbar-rig'
    if cli.exists():
        with tempfile.TemporaryDirectory() as tmp:
            csv = os.path.join(tmp, 'rig.csv')
            write_csv(csv, 10000)
            args = ['compare', csv, '--config', 'steel_342rpm', '--report', os.path.join(tmp, 'r')]
            # the installed package, as a user runs the command: its modules byte-compiled at
            # installation (the source tree is not when PYTHONDONTWRITEBYTECODE is set, as it
            # is here: +0.1-0.3 s a run); `make bench` installs first
            user_env = {k: v for k, v in env.items() if k != 'PYTHONPATH'}
            sec, cpu, rss, walls = median_process([sys.executable, str(cli)] + args, user_env,
                                                  runs)
        print(f'fourbar-rig compare of a 10,000-sample CSV: {sec:.2f} s wall '
              f'({", ".join(f"{w:.2f}" for w in walls)}), {cpu:.2f} s CPU, peak RSS '
              f'{rss:.0f} MiB = {rss * 2**20 / 1e6:.0f} MB; {sec / base_wall:.1f}x the numpy '
              f'import')
        print(f'   budget 1.5 s: {"met" if sec < 1.5 else "NOT met"} (wall); 100 MB: '
              f'{"met" if rss * 2**20 < 100e6 else "NOT met"}; load average after '
              f'{os.getloadavg()[0]:.1f}')
    print(f'\nstandard radius at n = 10,000: {standard_radius(10000)} samples')


if __name__ == '__main__':
    main()
