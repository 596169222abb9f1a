"""`fourbar-rig compare` as a user runs it, its own process: the scores computed with the model
(NumPy and the package's C kernels, no SciPy), report.json written, the summary printed,
overlay.png drawn with Pillow and no matplotlib loaded (issue 11's time and memory budget:
matplotlib's import alone was two thirds of the 1.5 s, SciPy's a fifth; the figures are in
bench/bench_metrics.py). The imports are read from the
process's ``-X importtime`` profile."""
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = str(Path(__file__).resolve().parents[2])
HEADER = 'import time: self [us] | cumulative | imported package'


@pytest.fixture(scope='module')
def rig_csv(tmp_path_factory):
    """Six revolutions of the steel preset's model strain at 342 rpm, 5 % high, 4 kHz, with a
    trigger pulse column (what an acquisition system exports)."""
    from fourbar_rig.comparison.reference_trace import ModelReference
    from fourbar_rig.config import load_config
    rpm = 342.0
    trace = ModelReference(load_config('steel_342rpm')).at(rpm).values
    t = np.arange(int(6.2 * 60 / rpm * 4000)) / 4000.0
    ang = (t * rpm * 6.0) % 360.0
    v = 1.05 * np.column_stack([np.interp(ang, np.arange(360.0), trace[:, k], period=360.0)
                                for k in range(2)])
    level = np.zeros(t.size, int)
    level[np.searchsorted(t, np.arange(1, 7) * 60.0 / rpm)] = 1
    path = tmp_path_factory.mktemp('csv') / 'rig.csv'
    np.savetxt(path, np.column_stack([t, v, level]), delimiter=',',
               fmt=['%.9f', '%.6e', '%.6e', '%d'], header='time_s,coupler,rocker,trigger',
               comments='')
    return path


def run_cli(*argv):
    """fourbar-rig ARGV as its own process's command line, with its import profile."""
    code = (f'import sys; sys.path.insert(0, {REPO!r}); '
            'from fourbar_rig.cli.main import main; sys.exit(main())')
    env = dict(os.environ, PYTHONPROFILEIMPORTTIME='1', MPLBACKEND='Agg')
    env.pop('PYTHONPATH', None)
    return subprocess.run([sys.executable, '-c', code, *map(str, argv)], capture_output=True,
                          text=True, timeout=180, env=env, cwd='/')


def images(stderr):
    """Per interpreter image (a process that exec'd would show two), in order: the top-level
    packages it imported and every fourbar_rig module."""
    out = []
    for part in stderr.split(HEADER)[1:]:
        names = re.findall(r'^import time:\s+\d+ \|\s+\d+ \| *(\S+)$', part, re.M)
        out.append({n.split('.')[0] for n in names}
                   | {n for n in names if n.startswith('fourbar_rig.')})
    return out


def test_compare_scores_with_the_model_and_draws_without_matplotlib(rig_csv, tmp_path):
    out = tmp_path / 'rep'
    r = run_cli('compare', rig_csv, '--config', 'steel_342rpm', '--report', out)
    assert r.returncode == 0, r.stderr[-3000:]
    (only,) = images(r.stderr)                # one image: nothing exec'd
    assert {'PIL', 'fourbar_rig.physics.simulation', 'fourbar_rig.physics.band_kernel',
            'fourbar_rig.comparison.plots'} <= only
    assert not {'matplotlib', 'scipy'} & only
    lines = r.stdout.splitlines()
    assert lines[0].startswith(f'measured {rig_csv} against model steel_342rpm')
    assert lines[-2:] == [f'report: {out / "report.json"}', f'overlay: {out / "overlay.png"}']
    report = json.loads((out / 'report.json').read_text())
    for link in ('coupler', 'rocker'):        # the CSV is 5 % above the model
        assert report['average'][link]['sprague_geers_m'] == pytest.approx(0.05, abs=3e-3)
        assert any(line.startswith(f'{link:<8} ISO ') for line in lines)
    assert (out / 'overlay.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_an_overlay_that_cannot_be_written_keeps_the_report_and_exits_2(rig_csv, tmp_path):
    out = tmp_path / 'rep'
    (out / 'overlay.png').mkdir(parents=True)         # a directory where the PNG goes
    r = run_cli('compare', rig_csv, '--config', 'steel_342rpm', '--report', out)
    assert r.returncode == 2
    errors = [ln for ln in r.stderr.splitlines() if not ln.startswith('import time:')]
    assert len(errors) == 1 and errors[0].startswith(
        f'fourbar-rig: error: cannot write the overlay {out / "overlay.png"}'), errors
    assert json.loads((out / 'report.json').read_text())['per_revolution']   # nothing lost
    assert r.stdout.startswith('measured ') and 'overlay:' not in r.stdout
