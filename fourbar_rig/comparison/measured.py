"""A measured record (ROS-free): the samples, triggers and labels one CSV or MCAP recording
gives the comparison (:mod:`fourbar_rig.comparison.csv_input`, :mod:`fourbar_rig.comparison.inputs`),
and :func:`feed`, which hands a whole record to a :class:`~fourbar_rig.comparison.engine.Comparison`
as a live run would."""

__all__ = ['MeasuredRecord', 'feed']

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from fourbar_rig.comparison.state import RevolutionScore

if TYPE_CHECKING:      # the engine is fed, not imported: inputs stay light
    from fourbar_rig.comparison.engine import Comparison


@dataclass
class MeasuredRecord:
    """A record: t_s (n,) [s], values (n, 2) coupler/rocker [quantity unit], triggers_s (m,) [s],
    quantity (str or None if the file does not say), label, and optionally a reference stream
    (ref_t_s, ref_values) and the recording's rig configuration name."""

    t_s: np.ndarray
    values: np.ndarray
    triggers_s: np.ndarray
    quantity: str | None = None
    label: str = ''
    ref_t_s: np.ndarray | None = None
    ref_values: np.ndarray | None = None
    config_name: str = ''
    notes: list = field(default_factory=list)
    channels: str = ''            # where the measured channels came from (topic or CSV columns)


def feed(comparison: 'Comparison', record: MeasuredRecord) -> list[RevolutionScore]:
    """Give a whole record to a Comparison and finish it; returns every score (in order).

    Everything is added before the first decision, so no stream looks stopped while the other
    is still being read; the scores are those a live run of the same data gives.
    """
    comparison.add_triggers(record.triggers_s)
    comparison.add_samples(record.t_s, record.values)
    if record.ref_t_s is not None:
        comparison.add_samples(record.ref_t_s, record.ref_values, stream='reference')
    return comparison.finish()
