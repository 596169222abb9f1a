"""A synthetic recording, offline: the rig engine (``realtime.stream.RigStream``) through its
instrumentation chain, written as the comparison's CSV (``comparison.csv_input``: ``time_s`` [s],
``coupler``, ``rocker`` measured strain [1], ``trigger_time_s`` as the pickup reports them).

It is what the sim node would publish on ``/fourbar/gauges_measured`` and ``/fourbar/trigger``
for the same configuration, without a middleware: for testing calibration against known
injected errors (a calibration gain error, an off-nominal modulus...).
"""

__all__ = ['synthetic_recording']

from pathlib import Path

import numpy as np

from fourbar_rig.config import RigConfig
from fourbar_rig.errors import ConfigError
from fourbar_rig.realtime.stream import RigStream


def synthetic_recording(cfg: RigConfig, path: str, duration_s: float,
                        sample_rate_hz: float = 2751.2) -> Path:
    """Write ``duration_s`` [s] of the running rig (steady state at the start) to ``path``."""
    if cfg.instrumentation is None:
        raise ConfigError(f'{cfg.name}: a synthetic recording needs an instrumentation section '
                          f'(its measured channels)')
    stream = RigStream(cfg, sample_rate_hz, start='steady')
    block = stream.advance(float(duration_s))
    n = len(block)
    trig = np.full(n, np.nan)
    trig[:block.trigger_t.size] = block.trigger_t
    data = np.column_stack([block.t, block.measured_strain, trig])
    out = Path(path)
    np.savetxt(out, data, delimiter=',', fmt='%.12g',
               header=f'quantity: strain\nsynthetic recording of {cfg.name}\n'
                      'time_s,coupler,rocker,trigger_time_s', comments='# ')
    text = out.read_text().replace('# time_s,coupler', 'time_s,coupler').replace(',nan\n', ',\n')
    out.write_text(text)
    return out
