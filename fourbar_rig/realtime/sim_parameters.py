"""The sim node's parameters without ROS: defaults, units, validation, topic names, run record.

``fourbar_rig.nodes.sim_node`` declares :data:`SIM_DEFAULTS` as ROS parameters and hands the
values to :func:`validate_sim_params`; every bad value is one ConfigError naming it.
"""

__all__ = ['SimParameters', 'SIM_DEFAULTS', 'SIM_UNITS', 'RUNTIME_PARAMETERS', 'validate_sim_params', 'topic_names',
           'joint_state_decimation', 'run_record', 'validate_rpm']

import math
import re
from dataclasses import dataclass
from typing import Any, Literal, Mapping, get_args

import yaml

from fourbar_rig import __version__
from fourbar_rig.config import RigConfig
from fourbar_rig.errors import ConfigError
from fourbar_rig.live.settings import LIVE_UNITS, LiveParameters
from fourbar_rig.parameters import as_parameters, defaults_of

Start = Literal['steady', 'rest']


@dataclass(frozen=True)
class SimParameters(LiveParameters):
    """The sim node's ROS parameters (names, types, defaults as declared; units SIM_UNITS); the
    foxglove_* ones of the live view are inherited from live.settings.LiveParameters."""
    rig_config: str = 'steel_342rpm'   # preset name or YAML path
    rpm: float = 0.0                   # motor set-point [rpm]; 0 = the configuration's; runtime
    motor_accel_rpm_s: float = 100.0   # set-point ramp rate [rpm/s]
    sample_rate_hz: float = 2751.2     # acquisition rate [Hz] (Wang 1984: 0.000363467 s a datum)
    real_time_factor: float = 1.0      # simulated s per wall s; 0 = as fast as possible
    joint_state_rate_hz: float = 100.0  # [Hz], rounded to sample_rate / integer
    duration_s: float = 0.0            # simulated seconds, then exit 0; 0 = until stopped
    publish_clock: bool = False        # publish /clock (rosgraph_msgs/Clock) for use_sim_time
    topic_prefix: str = '/fourbar'
    block_period_s: float = 0.05       # timer period [s]: one block of samples a tick
    start: Start = 'steady'            # steady (periodic steady state) | rest
    publish_ideal: bool = True         # publish <prefix>/ideal (one more message a sample)
    wait_for_subscribers: int = 0      # start streaming once every per-sample topic has this many
    publish_group: int = 5             # samples a publish at real time (paced); 0 = a block at once


SIM_DEFAULTS = defaults_of(SimParameters)     # the declared ROS parameters
SIM_UNITS = {'rig_config': '', 'rpm': 'rpm', 'motor_accel_rpm_s': 'rpm/s', 'sample_rate_hz': 'Hz',
             'real_time_factor': '1', 'joint_state_rate_hz': 'Hz', 'duration_s': 's',
             'publish_clock': '', 'topic_prefix': '', 'block_period_s': 's', 'start': '',
             'publish_ideal': '', 'wait_for_subscribers': '', 'publish_group': 'samples',
             **LIVE_UNITS}
RUNTIME_PARAMETERS = ('rpm',)
MAX_SAMPLE_RATE_HZ = 100_000.0
_TOPIC = re.compile(r'/([A-Za-z][A-Za-z0-9_]*(/[A-Za-z][A-Za-z0-9_]*)*)?')


def _number(p, key, lo, hi=math.inf, lo_open=False):
    v = p[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ConfigError(f'parameter {key} = {v!r} must be a number [{SIM_UNITS[key]}]')
    if v < lo or (lo_open and v == lo) or v > hi:
        rng = f'{"(" if lo_open else "["}{lo:g}, {hi:g}]'
        raise ConfigError(f'parameter {key} = {v!r} is out of range {rng} {SIM_UNITS[key]}')
    return float(v)


def validate_rpm(value: object) -> float:
    """A runtime/start ``rpm`` value [rpm]: a number >= 0 (0 = the configuration's)."""
    return _number({'rpm': value}, 'rpm', 0.0)


def validate_sim_params(params: Mapping[str, object]) -> SimParameters:
    """Check every parameter; returns them normalised (floats as float)."""
    unknown = sorted(set(params) - set(SIM_DEFAULTS))
    if unknown:
        raise ConfigError(f'unknown sim_node parameter(s) {unknown}; known: {sorted(SIM_DEFAULTS)}')
    p: dict[str, Any] = dict(SIM_DEFAULTS, **params)
    for key in ('rig_config', 'topic_prefix', 'start'):
        if not isinstance(p[key], str):
            raise ConfigError(f'parameter {key} = {p[key]!r} must be a string')
    for key in ('publish_clock', 'publish_ideal'):
        if not isinstance(p[key], bool):
            raise ConfigError(f'parameter {key} = {p[key]!r} must be true or false')
    for key in ('wait_for_subscribers', 'publish_group'):
        w = p[key]
        if isinstance(w, bool) or not isinstance(w, int) or w < 0:
            raise ConfigError(f'parameter {key} = {w!r} must be an integer >= 0')
    p['rpm'] = validate_rpm(p['rpm'])
    p['motor_accel_rpm_s'] = _number(p, 'motor_accel_rpm_s', 0.0, lo_open=True)
    p['sample_rate_hz'] = _number(p, 'sample_rate_hz', 0.0, MAX_SAMPLE_RATE_HZ, lo_open=True)
    p['real_time_factor'] = _number(p, 'real_time_factor', 0.0, 1000.0)
    p['joint_state_rate_hz'] = _number(p, 'joint_state_rate_hz', 0.0, p['sample_rate_hz'],
                                       lo_open=True)
    p['duration_s'] = _number(p, 'duration_s', 0.0)
    p['block_period_s'] = _number(p, 'block_period_s', 0.0, 1.0, lo_open=True)
    if p['start'] not in get_args(Start):
        raise ConfigError(f"parameter start = {p['start']!r} must be 'steady' or 'rest'")
    if not p['rig_config']:
        raise ConfigError('parameter rig_config is empty: give a preset name or a YAML path')
    prefix = p['topic_prefix'].rstrip('/') or '/'
    if not _TOPIC.fullmatch(prefix):
        raise ConfigError(f'parameter topic_prefix = {p["topic_prefix"]!r} must be an absolute '
                          f'ROS name such as /fourbar')
    p['topic_prefix'] = prefix
    return SimParameters(**p)


def topic_names(prefix: str) -> dict[str, str]:
    """Topic of each output under ``prefix`` (/clock is global)."""
    base = prefix.rstrip('/')
    names = ('gauges', 'gauges_measured', 'ideal', 'joint_states', 'trigger', 'rig_config',
             'status')
    return dict({n: f'{base}/{n}' for n in names}, clock='/clock')


def joint_state_decimation(sample_rate_hz: float, joint_state_rate_hz: float) -> int:
    """Joint states go out every D-th sample, D = max(1, round(rate / joint rate))."""
    return max(1, int(round(sample_rate_hz / joint_state_rate_hz)))


def run_record(cfg: RigConfig, params: SimParameters, extra: Mapping[str, Any]) -> str:
    """The YAML published on <prefix>/rig_config: software version, the configuration (as
    loaded, parseable by ``config.parse_config``), its source file and the run's parameters."""
    doc = {'fourbar_rig_version': __version__, 'config_name': cfg.name,
           'config_source': cfg.source, 'config': cfg.raw, 'run': dict(as_parameters(params), **extra)}
    return yaml.safe_dump(doc, sort_keys=False)
