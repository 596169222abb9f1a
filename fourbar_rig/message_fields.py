"""Samples out of decoded messages by a field path (ROS-free; any object with attributes).

The comparison reads its inputs (gauge channels, trigger instants) from whatever message type a
rig publishes, so which field holds what is a parameter, written as a *field path*:

=====================  ==========================================================================
``data[1]``            element 1 of the array field ``data`` (one sample per message)
``data[:]``            every element of ``data`` (e.g. a Float64MultiArray of trigger times)
``data[:,1]``          column 1 of ``data`` read as the 2-D ``layout`` of a std_msgs MultiArray:
                       rows ``layout.dim[0].size``, columns ``layout.dim[1].size``, from
                       ``layout.data_offset`` (a block of samples a message)
``data[:,coupler]``    the column named ``coupler`` in ``layout.dim[1].label`` read as a
                       comma-separated list of column names (``"t,coupler,rocker"``)
``position[coupler]``  the element of ``position`` at the index of ``'coupler'`` in the sibling
                       ``name`` list (sensor_msgs/JointState)
``header.stamp``       a nested field; a builtin_interfaces/Time (``sec``, ``nanosec``) reads as
                       sec + 1e-9 nanosec [s]
``data``               a scalar field (std_msgs/Float64: a time [s] or a value)
``@log_time``          the message's log (receive) time [s], for messages that carry no time
=====================  ==========================================================================

:func:`extract` returns a 1-D float array (one entry per sample the message carries). Every
problem is a :class:`fourbar_rig.errors.DataError` naming the path and what the message has.
"""
import re
from dataclasses import dataclass

import numpy as np

from fourbar_rig.errors import DataError

__all__ = ['FieldPath', 'parse_field', 'extract', 'LOG_TIME']

LOG_TIME = '@log_time'
_PATH = re.compile(r'^([A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)*)'
                   r'(?:\[\s*(:|:\s*,\s*[A-Za-z0-9_]+|-?\d+|[A-Za-z_][A-Za-z0-9_]*)\s*\])?$')


@dataclass(frozen=True)
class FieldPath:
    """A parsed field path: attribute chain, selector kind and its argument.

    kind : 'scalar' | 'index' | 'all' | 'column' | 'name' | 'log_time'
    """

    text: str
    attrs: tuple
    kind: str
    arg: object = None


def parse_field(text):
    """Parse a field path (grammar in the module docstring); DataError if malformed."""
    if isinstance(text, FieldPath):
        return text
    s = str(text).strip()
    if s == LOG_TIME:
        return FieldPath(s, (), 'log_time')
    m = _PATH.match(s)
    if m is None:
        raise DataError(f'field path {text!r} is malformed; expected e.g. data[1], data[:,1], '
                        f'data[:,coupler], position[coupler], header.stamp or {LOG_TIME}')
    attrs, sel = tuple(m.group(1).split('.')), m.group(2)
    if sel is None:
        return FieldPath(s, attrs, 'scalar')
    sel = sel.replace(' ', '')
    if sel == ':':
        return FieldPath(s, attrs, 'all')
    if sel.startswith(':,'):
        col = sel[2:]
        return FieldPath(s, attrs, 'column', int(col) if col.lstrip('-').isdigit() else col)
    if sel.lstrip('-').isdigit():
        return FieldPath(s, attrs, 'index', int(sel))
    return FieldPath(s, attrs, 'name', sel)


def _as_seconds(value):
    if hasattr(value, 'sec') and hasattr(value, 'nanosec'):
        return float(value.sec) + 1e-9 * float(value.nanosec)
    return value


def _walk(msg, attrs, path):
    obj = msg
    for i, a in enumerate(attrs):
        try:
            obj = getattr(obj, a)
        except AttributeError:
            have = sorted(k for k in dir(obj) if not k.startswith('_'))[:12]
            raise DataError(f'field path {path.text!r}: {type(obj).__name__} has no field '
                            f'{".".join(attrs[:i + 1])!r} (fields: {", ".join(have)})') from None
    return obj


def _array(obj, path):
    try:
        arr = np.asarray([_as_seconds(v) for v in obj] if not isinstance(obj, np.ndarray)
                         else obj, dtype=float)
    except (TypeError, ValueError):
        raise DataError(f'field path {path.text!r}: {type(obj).__name__} is not a numeric '
                        f'array') from None
    return arr.ravel()


def _column(msg, path, arr):
    layout = getattr(msg, 'layout', None)
    dims = list(getattr(layout, 'dim', []) or [])
    if len(dims) != 2:
        raise DataError(f'field path {path.text!r} needs a 2-D MultiArray layout '
                        f'(dim = [samples, columns]); the message has {len(dims)} dims')
    rows, cols = int(dims[0].size), int(dims[1].size)
    offset = int(getattr(layout, 'data_offset', 0))
    if arr.size < offset + rows * cols:
        raise DataError(f'field path {path.text!r}: layout says {rows} x {cols} from offset '
                        f'{offset}, but data has {arr.size} elements')
    col = path.arg
    if isinstance(col, str):
        names = [c.strip() for c in str(dims[1].label).split(',')]
        if col not in names:
            raise DataError(f'field path {path.text!r}: no column {col!r} in the layout labels '
                            f'{names}')
        col = names.index(col)
    if not -cols <= col < cols:
        raise DataError(f'field path {path.text!r}: column {col} out of range for {cols} columns')
    return arr[offset:offset + rows * cols].reshape(rows, cols)[:, col]


def extract(msg, path, log_time_s=None):
    """Values [field unit] of ``path`` (str or FieldPath) in ``msg``, as a 1-D float array.

    log_time_s : float  the message's log/receive time [s], returned for ``@log_time``.
    """
    path = parse_field(path)
    if path.kind == 'log_time':
        if log_time_s is None:
            raise DataError(f'field path {LOG_TIME} needs the message log time')
        return np.array([float(log_time_s)])
    obj = _walk(msg, path.attrs, path)
    if path.kind == 'scalar':
        value = _as_seconds(obj)
        if isinstance(value, (list, tuple, np.ndarray)) or hasattr(value, '__array__'):
            return _array(value, path)
        try:
            return np.array([float(value)])
        except (TypeError, ValueError):
            raise DataError(f'field path {path.text!r}: {type(value).__name__} is not a '
                            f'number') from None
    arr = _array(obj, path)
    if path.kind == 'all':
        return arr
    if path.kind == 'column':
        return _column(msg, path, arr)
    if path.kind == 'name':
        names = list(_walk(msg, path.attrs[:-1] + ('name',), path)) if len(path.attrs) > 1 \
            else list(getattr(msg, 'name', None) or [])
        if path.arg not in names:
            raise DataError(f'field path {path.text!r}: {path.arg!r} is not in the message\'s '
                            f'name list {names}')
        idx = names.index(path.arg)
    else:
        idx = path.arg
    if not -arr.size <= idx < arr.size:
        raise DataError(f'field path {path.text!r}: index {idx} out of range for '
                        f'{arr.size} elements')
    return arr[idx:idx + 1] if idx >= 0 else arr[idx:][:1]
