"""Where the comparison finds its inputs in ROS messages (ROS-free): topics and field paths
(:mod:`fourbar_rig.comparison.message_fields`) of the gauge, trigger and ideal streams, shared by
the MCAP reader (:mod:`fourbar_rig.comparison.inputs`) and the live compare node.

The measured channels by default (``gauges_topic = 'auto'``): ``<prefix>/gauges_measured`` when
the recording or graph has it (a preset with instrumentation), else ``<prefix>/gauges`` (the
model's exact gauges), ``<prefix>`` being the trigger topic's namespace.
"""

__all__ = ['AUTO', 'InputMap']

from dataclasses import dataclass
from typing import Iterable

import numpy as np

from fourbar_rig.comparison.message_fields import compile_field
from fourbar_rig.errors import DataError

AUTO = 'auto'      # gauges_topic: <prefix>/gauges_measured when present, else <prefix>/gauges


@dataclass(frozen=True)
class InputMap:
    """Where the comparison finds its inputs in messages (field paths: `message_fields`).

    Defaults are what ``fourbar_rig.nodes.sim_node`` publishes: gauges_topic ``'auto'`` (see
    :meth:`gauges_candidates`: ``/fourbar/gauges_measured`` if present, else ``/fourbar/gauges``)
    sensor_msgs/JointState, one a sample, stamp = sample time, position named
    ``coupler_strain``/``rocker_strain`` [1] (beside ``*_volts``); ``/fourbar/trigger``
    sensor_msgs/TimeReference, header.stamp = the pulse as the pickup reports it; and the ideal
    model on ``/fourbar/ideal`` (JointState, ``coupler_strain`` ... ``rocker_w_rel``). For
    ``w_rel`` set the ideal fields to ``position[coupler_w_rel]``, ``position[rocker_w_rel]``;
    for the ideal strain on ``/fourbar/gauges`` use ``position[coupler]``.
    """

    gauges_topic: str = 'auto'    # or a topic name
    time_field: str = 'header.stamp'
    coupler_field: str = 'position[coupler_strain]'
    rocker_field: str = 'position[rocker_strain]'
    trigger_topic: str = '/fourbar/trigger'
    trigger_field: str = 'header.stamp'
    ideal_topic: str = '/fourbar/ideal'
    ideal_time_field: str = 'header.stamp'
    ideal_coupler_field: str = 'position[coupler_strain]'
    ideal_rocker_field: str = 'position[rocker_strain]'
    scale: float = 1.0            # measured value [quantity unit] = scale * field value

    def __post_init__(self):
        readers = {}
        for name in ('time_field', 'coupler_field', 'rocker_field', 'trigger_field',
                     'ideal_time_field', 'ideal_coupler_field', 'ideal_rocker_field'):
            try:
                readers[name] = compile_field(getattr(self, name))
            except DataError as exc:
                raise DataError(f'{name}: {exc}') from None
        object.__setattr__(self, '_readers', readers)
        for name in ('gauges_topic', 'trigger_topic', 'ideal_topic'):
            if name == 'gauges_topic' and self.gauges_topic == AUTO:
                continue
            if not str(getattr(self, name)).startswith('/'):
                raise DataError(f'{name} = {getattr(self, name)!r} must be an absolute topic '
                                f'name, e.g. /fourbar/trigger')
        if not (np.isfinite(self.scale) and self.scale != 0):
            raise DataError(f'scale = {self.scale!r} must be a finite, non-zero factor')

    def gauges_candidates(self) -> tuple[str, ...]:
        """The measured-channel topics in order of preference: with gauges_topic 'auto',
        ``<prefix>/gauges_measured`` then ``<prefix>/gauges`` (``<prefix>`` = the trigger
        topic's namespace, '/fourbar' by default); else gauges_topic alone."""
        if self.gauges_topic != AUTO:
            return (self.gauges_topic,)
        prefix = self.trigger_topic.rsplit('/', 1)[0]
        return (f'{prefix}/gauges_measured', f'{prefix}/gauges')

    def pick_gauges(self, available: Iterable[str]) -> str | None:
        """The first of :meth:`gauges_candidates` among ``available`` topics, or None."""
        have = set(available)
        return next((t for t in self.gauges_candidates() if t in have), None)

    def sample_lists(self, msg: object, log_time_s: float, ideal: bool = False
                     ) -> tuple[list[float], list[float], list[float]]:
        """(times [s], coupler, rocker) of one gauge message as equal-length lists of floats
        (values times ``scale`` for the measured channels)."""
        rd = self._readers  # type: ignore[attr-defined]   # set in __post_init__ (frozen)
        p = ('ideal_time_field', 'ideal_coupler_field', 'ideal_rocker_field') if ideal else \
            ('time_field', 'coupler_field', 'rocker_field')
        t, c, r = rd[p[0]](msg, log_time_s), rd[p[1]](msg, log_time_s), rd[p[2]](msg, log_time_s)
        if not len(t) == len(c) == len(r):
            raise DataError(f'{p[0]}, {p[1]}, {p[2]} give {len(t)}, {len(c)}, {len(r)} values '
                            f'in one message; they must match')
        if not ideal and self.scale != 1.0:
            c, r = [x * self.scale for x in c], [x * self.scale for x in r]
        return t, c, r

    def samples(self, msg: object, log_time_s: float,
                ideal: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """(t (k,) [s], values (k, 2)) of one gauge message."""
        t, c, r = self.sample_lists(msg, log_time_s, ideal)
        return np.asarray(t, dtype=float), np.column_stack([c, r]).reshape(len(t), 2)

    def triggers(self, msg: object, log_time_s: float) -> list[float]:
        """Trigger instants [s] in one trigger message, as a list of floats."""
        return self._readers['trigger_field'](msg, log_time_s)  # type: ignore[attr-defined]
