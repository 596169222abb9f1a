"""Inputs of the comparison (ROS-free): an MCAP recording, or by its suffix a CSV
(:mod:`fourbar_rig.comparison.csv_input`, where its layout is specified).

MCAP (a ``.mcap`` file or a rosbag2 directory, via :mod:`fourbar_rig.bag.reader`): the topics and
the fields that carry time, channels and triggers are an :class:`InputMap` of field paths
(:mod:`fourbar_rig.comparison.message_fields`); gauge and trigger times must share one time base.
The measured channels by default (``gauges_topic = 'auto'``): ``<prefix>/gauges_measured`` when
the recording has it (a preset with instrumentation), else ``<prefix>/gauges`` (the model's
exact gauges), ``<prefix>`` being the trigger topic's namespace; the record says which.
"""

__all__ = ['read_mcap', 'read_measured']

import os

import numpy as np

from fourbar_rig.bag.reader import MAGIC, bag_info, iter_bag_messages
from fourbar_rig.comparison.csv_input import read_csv
from fourbar_rig.comparison.input_map import InputMap
from fourbar_rig.comparison.measured import MeasuredRecord
from fourbar_rig.comparison.state import LINKS, MAX_SAMPLE_MAGNITUDE, out_of_range
from fourbar_rig.errors import BagError, DataError
from fourbar_rig.yaml_io import load_yaml_text


def _config_name(text):
    """Configuration name in a recorded rig_config: the sim node's run record (config_name,
    config.name) or a plain configuration (name); '' if there is none."""
    try:
        doc = load_yaml_text(str(text), 'rig_config', DataError) if text else None
    except DataError:
        return ''
    if not isinstance(doc, dict):
        return ''
    conf = doc.get('config') if isinstance(doc.get('config'), dict) else {}
    return str(doc.get('config_name') or conf.get('name') or doc.get('name') or '')


def read_mcap(path: str | os.PathLike[str], input_map: InputMap | None = None,
              with_reference: bool = False) -> MeasuredRecord:
    """MeasuredRecord of an MCAP recording (decoding the topics of ``input_map``)."""
    m = input_map or InputMap()
    info = bag_info(path)
    gauges = m.pick_gauges(info['topics'])
    wanted = [m.trigger_topic] + ([m.ideal_topic] if with_reference else [])
    absent = [t for t in wanted if t not in info['topics']]
    if gauges is None or absent:
        names = ([' or '.join(m.gauges_candidates())] if gauges is None else []) + absent
        raise BagError(f'{info["path"]} has no topic {", ".join(names)}; it has '
                       f'{sorted(info["topics"])} (set the topic names to match)')
    wanted.append(gauges)
    cols: dict[str, tuple[list[float], list[float], list[float]]] = {'m': ([], [], []),
                                                                       'r': ([], [], [])}
    trig = []
    for msg in iter_bag_messages(path, wanted, decode=True):
        log_s = msg.log_time_ns * 1e-9
        try:
            if msg.topic == m.trigger_topic:
                trig += m.triggers(msg.data, log_s)
            for key, topic, ideal in (('m', gauges, False), ('r', m.ideal_topic, True)):
                if msg.topic == topic and (with_reference or not ideal):
                    for acc, vals in zip(cols[key], m.sample_lists(msg.data, log_s, ideal)):
                        acc += vals
        except DataError as exc:
            raise DataError(f'{info["path"]}: {msg.topic} ({msg.type}): {exc}') from None
    if not cols['m'][0]:
        raise DataError(f'{info["path"]}: no message on {gauges}')
    rec_name = _config_name(info['rig_metadata'].get('rig_config', ''))
    t, c, r = cols['m']
    rec = MeasuredRecord(np.asarray(t, float), np.column_stack([c, r]).reshape(len(t), 2),
                         np.asarray(trig, float), None, info['path'], config_name=rec_name,
                         channels=gauges)
    _check_range(info['path'], gauges, rec.t_s, rec.values)
    if with_reference:
        t, c, r = cols['r']
        if not t:
            raise DataError(f'{info["path"]}: no message on {m.ideal_topic}')
        rec.ref_t_s, rec.ref_values = np.asarray(t, float), np.column_stack([c, r])
        _check_range(info['path'], m.ideal_topic, rec.ref_t_s, rec.ref_values)
    return rec


def _check_range(path: str, topic: str, t: np.ndarray, values: np.ndarray) -> None:
    """One DataError at the first sample that is infinite or beyond +-MAX_SAMPLE_MAGNITUDE,
    as a CSV cell would be refused (NaN is a missing sample, left out of the averages)."""
    bad = out_of_range(values)
    if np.any(bad):
        k, j = np.argwhere(bad)[0]
        raise DataError(f'{path}: {topic} sample {k} (t = {t[k]:.6f} s), {LINKS[j]} = '
                        f'{values[k, j]:g} is not finite or beyond +-{MAX_SAMPLE_MAGNITUDE:g} '
                        f'(SI units: strain as a ratio, w_rel in m); {np.count_nonzero(bad)} '
                        f'such value(s)')


def _is_mcap(path):
    if os.path.isdir(path):
        return True
    try:
        with open(path, 'rb') as fh:
            return fh.read(8) == MAGIC
    except OSError as exc:
        raise DataError(f'cannot read {path}: {exc.strerror}') from None


def read_measured(path: str | os.PathLike[str], quantity: str | None = None,
                  input_map: InputMap | None = None,
                  with_reference: bool = False) -> MeasuredRecord:
    """A CSV (by its .csv suffix) or an MCAP recording (by its magic or a bag directory)."""
    path = str(path)
    if not os.path.exists(path):
        raise DataError(f'{path} does not exist')
    if path.lower().endswith('.csv'):
        if with_reference:
            raise DataError(f'{path}: a CSV has no ideal channels; compare it against the model '
                            f'or another recording')
        return read_csv(path, quantity)
    if _is_mcap(path):
        return read_mcap(path, input_map, with_reference)
    raise DataError(f'{path} is neither a .csv file nor an MCAP recording (no MCAP magic)')
