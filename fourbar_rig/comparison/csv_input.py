"""A CSV from an acquisition system as a measured record (ROS-free; no MCAP library loads for
it, so a CSV comparison stays within issue 11's memory budget).

CSV (``*.csv``), exactly:

* optional leading lines starting with ``#``; one of them may be ``# quantity: strain`` (or
  ``w_rel``, ``w``), which must agree with the quantity asked for;
* a header row naming the columns (comma-separated, case and surrounding blanks ignored):
  ``time_s`` sample time [s], finite and strictly increasing; ``coupler`` and ``rocker`` the
  two midspan gauge channels in the quantity's SI unit (strain as a plain ratio, 1e-4 = 100 µε;
  ``w_rel`` in m), an empty cell or ``nan`` for a missing sample; and exactly one trigger column:
  ``trigger``, a 0/1 pulse sampled with the channels (a sample is high when > 0.5; each
  low-to-high step is one trigger at that sample's time; a pulse already high on the first row
  is not counted), or ``trigger_time_s``, the trigger instants [s] in its first rows and empty
  cells below;
* one row per sample, as many cells as the header; other columns are ignored.

A malformed or truncated file is one :class:`fourbar_rig.errors.DataError` naming the file, the
line and what is wrong.
"""

__all__ = ['MAX_CSV_FIELD', 'MAX_CSV_MAGNITUDE', 'pulse_edges', 'read_csv']

import csv
import operator
import os

import numpy as np
from numpy.typing import ArrayLike

from fourbar_rig.comparison.measured import MeasuredRecord
from fourbar_rig.comparison.reference_trace import QUANTITIES
from fourbar_rig.comparison.state import MAX_SAMPLE_MAGNITUDE
from fourbar_rig.errors import DataError


def pulse_edges(t_s: ArrayLike, level: ArrayLike) -> np.ndarray:
    """Times [s] of the low-to-high steps of a 0/1 pulse column (high when > 0.5)."""
    high = np.asarray(level, dtype=float) > 0.5
    return np.asarray(t_s, dtype=float)[1:][high[1:] & ~high[:-1]]


MAX_CSV_MAGNITUDE = MAX_SAMPLE_MAGNITUDE    # largest magnitude a CSV cell may have
MAX_CSV_FIELD = csv.field_size_limit()   # characters a cell may have (131,072)


def _number(cell, path, line, column, allow_empty):
    s = cell.strip()
    if s == '' or s.lower() == 'nan':
        if allow_empty:
            return np.nan
        raise DataError(f'{path} line {line}: column {column} is empty; it needs a number')
    shown = s if len(s) <= 40 else s[:37] + '...'
    try:
        v = float(s)
    except ValueError:
        raise DataError(f'{path} line {line}: column {column} = {shown!r} is not a number') \
            from None
    if not abs(v) <= MAX_CSV_MAGNITUDE:
        raise DataError(f'{path} line {line}: column {column} = {shown} is not finite or beyond '
                        f'+-{MAX_CSV_MAGNITUDE:g} (SI units: strain as a ratio, w_rel in m, '
                        f'time in s)')
    return v


def _column(cells: tuple[str, ...], lines: list[int], path: str, name: str,
            allow_empty: bool) -> np.ndarray:
    """The numbers of one column: ``float`` of every cell at once (C speed) when all are finite
    and within range, else cell by cell with `_number`, which accepts the empty and 'nan' cells
    the column allows and names the first bad one (line and value). Both give the same
    numbers: `_number` strips the cell and calls ``float`` as well."""
    try:
        v = np.fromiter(map(float, cells), float, len(cells))
        if np.all(np.abs(v) <= MAX_CSV_MAGNITUDE):                   # False for nan and inf
            return v
    except ValueError:
        pass
    return np.array([_number(c, path, line, name, allow_empty) for c, line in zip(cells, lines)],
                    dtype=float)


def _rows(reader, path):
    """Rows of a csv.reader; a non-UTF-8 byte or an oversized field is one DataError."""
    while True:
        try:
            row = next(reader)
        except StopIteration:
            return
        except UnicodeDecodeError as exc:
            raise DataError(f'{path} line {reader.line_num + 1}: not UTF-8 text (byte '
                            f'0x{exc.object[exc.start]:02x}); save the CSV as UTF-8') from None
        except csv.Error as exc:
            raise DataError(f'{path} line {reader.line_num + 1}: {exc} (a cell may have at most '
                            f'{MAX_CSV_FIELD} characters)') from None
        yield row


def read_csv(path: str | os.PathLike[str], quantity: str | None = None) -> MeasuredRecord:
    """MeasuredRecord of a CSV laid out as the module docstring says."""
    path = str(path)
    try:
        fh = open(path, newline='', encoding='utf-8-sig')   # a spreadsheet's BOM is accepted
    except OSError as exc:
        raise DataError(f'cannot read {path}: {exc.strerror}') from None
    declared, line = None, 0
    with fh:
        reader = csv.reader(fh)
        rows_of = _rows(reader, path)
        header = None
        for row in rows_of:
            line = reader.line_num
            if row and row[0].lstrip().startswith('#'):
                text = ','.join(row).lstrip('# ').strip()
                if text.lower().startswith('quantity:'):
                    declared = text.split(':', 1)[1].strip()
                continue
            if row:
                header = [h.strip().lower() for h in row]
                break
        if header is None:
            raise DataError(f'{path} has no header row (need time_s, coupler, rocker and '
                            f'trigger or trigger_time_s)')
        missing = [c for c in ('time_s', 'coupler', 'rocker') if c not in header]
        trig = [c for c in ('trigger', 'trigger_time_s') if c in header]
        if missing or len(trig) != 1:
            raise DataError(f'{path} header {header}: needs columns time_s, coupler, rocker and '
                            f'exactly one of trigger, trigger_time_s'
                            + (f' (missing {missing})' if missing else ''))
        pick = operator.itemgetter(*(header.index(c)
                                     for c in ('time_s', 'coupler', 'rocker', trig[0])))
        picked, lines = [], []
        for row in rows_of:
            line = reader.line_num
            if not row or (len(row) == 1 and not row[0].strip()):
                continue
            if len(row) != len(header):
                raise DataError(f'{path} line {line}: {len(row)} cells, the header has '
                                f'{len(header)} (truncated or malformed row)')
            lines.append(line)
            picked.append(pick(row))
    cells = list(zip(*picked)) or [(), (), (), ()]
    data = np.column_stack([_column(c, lines, path, name, allow_empty) for c, name, allow_empty
                            in zip(cells, ('time_s', 'coupler', 'rocker', trig[0]),
                                   (False, True, True, trig[0] == 'trigger_time_s'))])
    if declared is not None and declared not in QUANTITIES:
        raise DataError(f'{path}: "# quantity: {declared}" must be one of {", ".join(QUANTITIES)}')
    if quantity is not None and declared is not None and quantity != declared:
        raise DataError(f'{path} declares quantity {declared!r}, but {quantity!r} was asked for')
    if data.shape[0] < 2:
        raise DataError(f'{path} has {data.shape[0]} data rows; a comparison needs at least two '
                        f'revolutions of samples')
    t = data[:, 0]
    bad = np.flatnonzero(~(np.diff(t) > 0))
    if not np.all(np.isfinite(t)) or bad.size:
        raise DataError(f'{path}: time_s must be finite and strictly increasing; it is not from '
                        f'data row {int(bad[0]) + 2 if bad.size else "?"}')
    if trig[0] == 'trigger':
        triggers = pulse_edges(t, data[:, 3])
    else:
        col = data[:, 3]
        n = int(np.argmax(~np.isfinite(col))) if not np.all(np.isfinite(col)) else col.size
        if np.any(np.isfinite(col[n:])):
            raise DataError(f'{path}: trigger_time_s must list the instants in its first rows, '
                            f'then leave the cells empty; a value follows an empty cell')
        triggers = col[:n]
    if triggers.size < 2:
        raise DataError(f'{path}: {triggers.size} trigger(s) found; a revolution needs two')
    return MeasuredRecord(t, data[:, 1:3], triggers, declared or quantity, os.path.abspath(path),
                          channels='CSV columns coupler, rocker')
