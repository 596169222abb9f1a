"""The CSV reader's two ways to a column of numbers (csv_input._column): all cells through
``float`` at once, or cell by cell where a cell is empty, nan, infinite, out of range or not a
number. The reference is Python's ``float`` of each stripped cell, applied here cell by cell."""
import math

import numpy as np
import pytest

from fourbar_rig.comparison.csv_input import MAX_CSV_MAGNITUDE, read_csv
from fourbar_rig.errors import DataError

CELLS = [' 1.5e-3 ', '+2', '-0', '0.000001', '1E+5', '  -7.25', '3.', '.5', '1_000']


def write(path, coupler):
    rows = ['time_s,coupler,rocker,trigger'] + [
        f'{0.001 * k:.6f},{c},{0.5},{int(k in (2, 6))}' for k, c in enumerate(coupler)]
    path.write_text('\n'.join(rows) + '\n')
    return path


def test_every_accepted_cell_reads_as_float_of_the_stripped_text(tmp_path):
    rec = read_csv(write(tmp_path / 'a.csv', CELLS))
    assert rec.values.shape == (len(CELLS), 2)
    want = [float(c.strip()) for c in CELLS]
    assert rec.values[:, 0].tolist() == want            # exactly: the same parse
    assert math.copysign(1.0, rec.values[2, 0]) == -1.0   # '-0' keeps its sign, as float does


@pytest.mark.parametrize('missing', ['', 'nan', ' NaN '])
def test_a_missing_sample_is_nan_and_the_rest_as_float(tmp_path, missing):
    cells = CELLS[:4] + [missing] + CELLS[4:]
    rec = read_csv(write(tmp_path / 'm.csv', cells))
    got = rec.values[:, 0]
    assert np.isnan(got[4]) and np.isnan(got).sum() == 1
    assert np.delete(got, 4).tolist() == [float(c) for c in CELLS]


@pytest.mark.parametrize('bad, says', [('inf', 'not finite'), ('-1e300', 'not finite'),
                                       ('+nan', 'not finite'), ('0x10', 'is not a number'),
                                       ('1,5', 'cells')])
def test_a_bad_cell_is_named_with_its_line(tmp_path, bad, says):
    cells = CELLS[:5] + [bad] + CELLS[5:]
    path = tmp_path / 'b.csv'
    path.write_text('time_s,coupler,rocker,trigger\n' + ''.join(
        f'{0.001 * k:.6f},{c},0.5,0\n' for k, c in enumerate(cells)))
    with pytest.raises(DataError) as err:
        read_csv(path)
    text = str(err.value)
    assert says in text and ('line 7' in text) and str(path) in text
    assert MAX_CSV_MAGNITUDE < 1e300
