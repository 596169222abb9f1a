"""Fuzz: acquisition CSVs.  Any bytes, any mutation of a good file: a MeasuredRecord with finite
times and bounded values, or one DataError line naming the file; never a numpy warning."""
import warnings

import numpy as np
import pytest
from hypothesis import given, strategies as st

from fourbar_rig.comparison.csv_input import MAX_CSV_MAGNITUDE, read_csv
from fourbar_rig.errors import DataError
from support.fuzzing import one_line


def good_csv(n=200, revolutions=3):
    t = np.arange(n) / n * revolutions * 0.175
    trig = (np.arange(n) % (n // revolutions) == 0).astype(int)
    lines = ['# quantity: strain', 'time_s,coupler,rocker,trigger']
    lines += [f'{a:.9f},{1e-4 * np.sin(a * 36):.6e},{-5e-5 * np.sin(a * 36):.6e},{b}'
              for a, b in zip(t, trig)]
    return ('\n'.join(lines) + '\n').encode()


GOOD = good_csv()
CELLS = st.one_of(st.sampled_from(['1e300', '-1e300', 'inf', '-inf', 'nan', '', ' ', 'x', '1,2',
                                   '"', '\ufeff', '0x10', '1e-300', 'x' * 140_000]),
                  st.floats(allow_nan=True, allow_infinity=True).map(repr), st.text(max_size=6))


def _check(path):
    with warnings.catch_warnings():
        warnings.simplefilter('error')        # a numpy warning is a failure
        try:
            rec = read_csv(path)
        except DataError as exc:
            assert str(path) in one_line(exc)
            return None
    assert np.all(np.isfinite(rec.t_s)) and np.all(np.diff(rec.t_s) > 0)
    v = rec.values[np.isfinite(rec.values)]
    assert np.all(np.abs(v) <= MAX_CSV_MAGNITUDE)
    assert rec.triggers_s.size >= 2
    return rec


@given(st.integers(0, len(GOOD) - 1), st.binary(min_size=1, max_size=8),
       st.sampled_from(['insert', 'overwrite', 'truncate']))
def test_mutated_bytes_are_read_or_one_error(tried, tmp_path, at, junk, how):
    tried()
    data = {'insert': GOOD[:at] + junk + GOOD[at:],
            'overwrite': GOOD[:at] + junk + GOOD[at + len(junk):],
            'truncate': GOOD[:at]}[how]
    path = tmp_path / 'f.csv'
    path.write_bytes(data)
    _check(path)


@given(st.integers(3, 150), st.integers(0, 3), CELLS, st.booleans())
def test_a_bad_cell_is_read_or_one_error(tried, tmp_path, row, column, cell, bom):
    tried()
    lines = GOOD.decode().splitlines()
    cells = lines[row].split(',')
    cells[column] = cell
    lines[row] = ','.join(cells)
    path = tmp_path / 'c.csv'
    path.write_bytes((b'\xef\xbb\xbf' if bom else b'') + '\n'.join(lines).encode())
    _check(path)


@pytest.mark.parametrize('data,match', [
    (GOOD.replace(b'time_s', b'time_\xe9', 1), 'not UTF-8'),
    (GOOD.replace(b'# quantity', b'#' + b'x' * 140_000 + b'"\n#', 1), 'line'),
    (GOOD.replace(b',1\n', b',1e300\n', 2), 'beyond'),
])
def test_the_reported_cases_are_one_line(tmp_path, data, match):
    path = tmp_path / 'r.csv'
    path.write_bytes(data)
    with pytest.raises(DataError, match=match) as err:
        read_csv(path)
    one_line(err.value)


def test_a_utf8_bom_is_accepted(tmp_path):
    path = tmp_path / 'bom.csv'
    path.write_bytes(b'\xef\xbb\xbf' + GOOD)
    rec = read_csv(path)
    assert rec.t_s.size == 200 and rec.quantity == 'strain'
