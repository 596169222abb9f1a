"""compare_node's logic without ROS: parameters, the engine they build, and message payloads.

``fourbar_rig.nodes.compare_node`` declares :data:`COMPARE_DEFAULTS` as ROS parameters, hands
the values to :func:`validate_compare_params` and :func:`build_engine`, and publishes what
:func:`score_payload`, :func:`score_vector` and :func:`status_payload` return.

The per-revolution score goes out twice, both std_msgs:

* ``~/revolution_scores`` std_msgs/String, JSON: ``index``, ``start_s``, ``period_s``, ``rpm``,
  ``mean_rpm``, ``reference_rpm``, ``used``/``n_average`` per link, and ``revolution`` and
  ``average`` per link with *every* metric of `compare_traces` (NaN as null): complete and
  self-describing, for logs and programs;
* ``~/scores`` std_msgs/Float64MultiArray: the :data:`SCORE_FIELDS` in that order, one
  dimension whose ``label`` is their comma-separated names (NaN where undefined): a fixed index
  per quantity is what rqt_plot (``/compare_node/scores/data[8]``) and PlotJuggler graph, which
  a JSON string is not. No std_msgs type has named numeric fields, and custom messages would
  need a second (ament_cmake) package.
"""
import json
import math
import os
from dataclasses import dataclass
from typing import Any, Literal, Mapping, get_args

from fourbar_rig.comparison.engine import Comparison
from fourbar_rig.comparison.input_map import AUTO, InputMap
from fourbar_rig.comparison.iso18571 import DtwBand
from fourbar_rig.comparison.report import json_safe
from fourbar_rig.comparison.state import LINKS, RevolutionScore
from fourbar_rig.config import RigConfig, load_config
from fourbar_rig.parameters import check_against_defaults, defaults_of
from fourbar_rig.errors import ConfigError, DataError, MetricsError
from fourbar_rig.comparison.message_fields import parse_field
from fourbar_rig.comparison.reference_trace import QUANTITIES, ModelReference, StreamReference

__all__ = ['CompareParameters', 'COMPARE_DEFAULTS', 'SCORE_FIELDS', 'SCORE_METRICS', 'validate_compare_params',
           'build_engine', 'score_payload', 'score_vector', 'status_payload']

_IM = InputMap()
Reference = Literal['model', 'ideal_topic']
Quantity = Literal['strain', 'w_rel', 'w']


@dataclass(frozen=True)
class CompareParameters:
    """compare_node's ROS parameters (names, types, defaults and units as declared)."""
    rig_config: str = 'steel_342rpm'    # preset name or YAML path: the model and nominal speed
    reference: Reference = 'model'
    quantity: Quantity = 'strain'       # strain [1] | w_rel [m] | w [m]
    gauges_topic: str = _IM.gauges_topic   # 'auto': <prefix>/gauges_measured if published, else <prefix>/gauges
    gauges_type: str = 'sensor_msgs/msg/JointState'
    time_field: str = _IM.time_field    # field paths, see fourbar_rig.comparison.message_fields
    coupler_field: str = _IM.coupler_field
    rocker_field: str = _IM.rocker_field
    scale: float = 1.0                  # [quantity unit per field unit], e.g. 1 / volts_per_strain
    trigger_topic: str = _IM.trigger_topic
    trigger_type: str = 'sensor_msgs/msg/TimeReference'
    trigger_field: str = _IM.trigger_field
    ideal_topic: str = _IM.ideal_topic
    ideal_type: str = 'sensor_msgs/msg/JointState'
    ideal_time_field: str = _IM.ideal_time_field
    ideal_coupler_field: str = _IM.ideal_coupler_field
    ideal_rocker_field: str = _IM.ideal_rocker_field
    n_grid: int = 360                   # grid points a revolution
    speed_tolerance: float = 0.01       # [-] allowed |measured / configured speed - 1|
    speed_resolution_rpm: float = 0.1   # [rpm] speed rounding of the model cache
    stall_revolutions: float = 3.0      # [revolutions] one stream ahead of the other -> warning
    no_data_timeout_s: float = 2.0      # [s] wall clock without any message -> status 'no data'
    process_period_s: float = 0.05      # [s] timer: take queued inputs, score revolutions
    status_period_s: float = 1.0        # [s] ~/status publication and summary check
    summary_period_s: float = 10.0      # [s] summary log line, 0 = only at exit
    qos_depth: int = 5000               # [messages] subscription history
    report_dir: str = 'fourbar_compare_report'   # where report.json / overlay.png go
    report_on_exit: bool = True
    max_scores: int = 10000             # per-revolution scores kept for the report
    dtw_band: str = 'standard'          # ISO/TS 18571 DTW band: standard | 0.1 | 10% | 36 (samples)


COMPARE_DEFAULTS = defaults_of(CompareParameters)     # the declared ROS parameters
assert set(get_args(Quantity)) == set(QUANTITIES)
# integer parameters and what bounds them: a revolution is resampled on n_grid points for
# every link and kept per revolution; the middleware holds qos_depth messages a topic
_RANGES = {'n_grid': (16, 100_000, 'grid points a revolution, each kept for every scored '
                      'revolution (the rig samples ~480 a revolution)'),
           'qos_depth': (1, 1_000_000, 'the subscription history is kept in memory'),
           'max_scores': (1, 1_000_000, 'every kept score stays in memory for the report')}
_FIELDS = ('time_field', 'coupler_field', 'rocker_field', 'trigger_field', 'ideal_time_field',
           'ideal_coupler_field', 'ideal_rocker_field')
SCORE_METRICS = ('iso_rating', 'sprague_geers_m', 'sprague_geers_p', 'sprague_geers_c',
                 'nrmse_rms', 'pearson_r', 'phase_lag_deg', 'peak_to_peak_error_rel')
SCORE_FIELDS = (('index', 'start_s', 'period_s', 'rpm', 'mean_rpm', 'reference_rpm')
                + tuple(f'{link}_n_average' for link in LINKS)
                + tuple(f'{link}_{which}_{m}' for link in LINKS for which in ('rev', 'avg')
                        for m in SCORE_METRICS))


def validate_compare_params(params: Mapping[str, object]) -> CompareParameters:
    """Check and normalise node parameters; ConfigError naming the first bad one."""
    p: dict[str, Any] = check_against_defaults(params, CompareParameters, 'compare_node')
    for key, (lo, hi, why) in _RANGES.items():
        if not lo <= p[key] <= hi:
            raise ConfigError(f'parameter {key}={p[key]} must be in [{lo}, {hi}]: {why}')
    for key in ('speed_resolution_rpm', 'no_data_timeout_s', 'process_period_s',
                'status_period_s'):
        if p[key] <= 0:
            raise ConfigError(f'parameter {key}={p[key]} must be > 0')
    if p['summary_period_s'] < 0:
        raise ConfigError(f'parameter summary_period_s={p["summary_period_s"]} must be >= 0 s')
    if not 0 < p['speed_tolerance'] < 1:
        raise ConfigError(f'parameter speed_tolerance={p["speed_tolerance"]} must be in (0, 1)')
    if p['stall_revolutions'] <= 1:
        raise ConfigError(f'parameter stall_revolutions={p["stall_revolutions"]} must be > 1')
    for key in _FIELDS:
        try:
            parse_field(p[key])
        except DataError as exc:
            raise ConfigError(f'parameter {key}={p[key]!r}: {exc}') from None
    for key in ('gauges_topic', 'trigger_topic', 'ideal_topic'):
        if not p[key].startswith('/') and not (key == 'gauges_topic' and p[key] == AUTO):
            raise ConfigError(f'parameter {key}={p[key]!r} must be an absolute topic name'
                              + (f" or '{AUTO}'" if key == 'gauges_topic' else ''))
    try:
        DtwBand.parse(p['dtw_band'])
    except MetricsError as exc:
        raise ConfigError(f'parameter dtw_band: {exc}') from None
    return CompareParameters(**p)


def build_engine(p: CompareParameters) -> tuple[Comparison, InputMap, RigConfig]:
    """(Comparison, InputMap, RigConfig) from validated parameters. The model cache is warmed
    at the configured speed and one resolution step either side (the speeds the first
    revolutions' mean lands on), so the node does not stall ~0.35 s a speed while data pour in."""
    cfg = load_config(p.rig_config)
    try:
        imap = InputMap(**{k: getattr(p, k) for k in InputMap.__dataclass_fields__})
    except DataError as exc:
        raise ConfigError(f'parameter {exc}') from None
    ref: ModelReference | StreamReference
    if p.reference == 'model':
        ref = ModelReference(cfg, p.quantity, p.n_grid, p.speed_resolution_rpm)
        for step in (0, -1, 1):
            ref.prefetch(cfg.rpm + step * p.speed_resolution_rpm)
    else:
        ref = StreamReference(f'ideal channels on {p.ideal_topic}')
    comp = Comparison(ref, quantity=p.quantity, n_grid=p.n_grid, nominal_rpm=cfg.rpm,
                      speed_tolerance=p.speed_tolerance,
                      stall_revolutions=p.stall_revolutions, max_scores=p.max_scores,
                      dtw_band=DtwBand.parse(p.dtw_band))
    return comp, imap, cfg


def score_payload(score: RevolutionScore) -> str:
    """JSON text of one RevolutionScore (every metric; NaN as null)."""
    d = {k: getattr(score, k) for k in ('index', 'start_s', 'period_s', 'rpm', 'mean_rpm',
                                         'reference_rpm', 'used', 'n_average', 'revolution',
                                         'average')}
    return json.dumps(json_safe(d), allow_nan=False)


def score_vector(score: RevolutionScore) -> list[float]:
    """The SCORE_FIELDS of one RevolutionScore as floats (NaN where undefined)."""
    out = [float(score.index), score.start_s, score.period_s, score.rpm, score.mean_rpm,
           score.reference_rpm] + [float(score.n_average[link]) for link in LINKS]
    for link in LINKS:
        for which in (score.revolution, score.average):
            m = which.get(link) or {}
            out += [float(m.get(k, math.nan)) for k in SCORE_METRICS]
    return out


def status_payload(comp: Comparison, state: str, extra: Mapping[str, Any] | None = None) -> str:
    """JSON text of the node status: state, speed, counts, warning counts and the last ones."""
    d = {'state': state, 'revolutions': comp.n_revolutions, 'scored': comp.n_scored,
         'missing_triggers': comp.missing_triggers, 'mean_rpm': comp.mean_rpm,
         'nominal_rpm': comp.nominal_rpm, 'speed_ok': comp.speed_ok,
         'warning_counts': comp.warning_counts,
         'last_warnings': [w.__dict__ for w in list(comp.warnings)[-5:]]}
    if comp.last_score is not None:
        d['average'] = {link: {k: (comp.last_score.average.get(link) or {}).get(k)
                               for k in SCORE_METRICS + ('iso_grade',)} for link in LINKS}
    d.update(extra or {})
    return json.dumps(json_safe(d), allow_nan=False)


def report_dir(p: CompareParameters) -> str:
    return os.path.abspath(p.report_dir)
