"""The inputs a user has: the measured channels a recording holds, the DTW band on the command
line and in the report, and the report's file names as the README gives them."""
import json
import os
import re

import pytest

from fourbar_rig.bag.reader import iter_bag_messages
from fourbar_rig.bag.writer import BagWriter
from fourbar_rig.cli.main import main as compare_main
from fourbar_rig.comparison.input_map import InputMap
from fourbar_rig.comparison.inputs import read_mcap
from fourbar_rig.comparison.report import REPORT_JSON, REPORT_PNG
from fourbar_rig.errors import BagError

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
GOLDEN = os.path.join(REPO, 'test', 'data', 'golden_steel.mcap')


def copy_renamed(dst, rename, drop=()):
    """The golden recording with topics renamed ({old: new}) and some left out."""
    types = {}
    with BagWriter(str(dst)) as w:
        for m in iter_bag_messages(GOLDEN):
            if m.topic in drop:
                continue
            topic = rename.get(m.topic, m.topic)
            if topic not in types:
                types[topic] = m.type
                w.add_topic(topic, m.type)
            w.write(topic, m.data, m.log_time_ns, m.publish_time_ns)
    return dst


def test_auto_picks_gauges_measured_when_the_recording_has_it():
    assert InputMap().gauges_candidates() == ('/fourbar/gauges_measured', '/fourbar/gauges')
    assert InputMap(trigger_topic='/rig2/trigger').gauges_candidates() == \
        ('/rig2/gauges_measured', '/rig2/gauges')
    assert InputMap(gauges_topic='/x/g').gauges_candidates() == ('/x/g',)
    rec = read_mcap(GOLDEN)
    assert rec.channels == '/fourbar/gauges_measured'


def test_a_recording_without_instrumentation_is_scored_on_its_gauges(tmp_path, capsys):
    """The default preset publishes /fourbar/gauges only: no 'has no topic' stop any more."""
    bag = copy_renamed(tmp_path / 'plain', {'/fourbar/gauges_measured': '/fourbar/gauges'},
                       drop=('/fourbar/ideal',))
    rc = compare_main(['compare', str(bag), '--config', 'steel_342rpm', '--report',
                       str(tmp_path / 'r'), '--dtw-band', '20%'])
    out = capsys.readouterr().out
    assert rc == 0
    assert 'measured channels: /fourbar/gauges\n' in out
    assert 'ISO/TS 18571 DTW band: 20 % of the length, radius ' in out
    text = (tmp_path / 'r' / REPORT_JSON).read_text()
    assert 'NaN' not in text and 'Infinity' not in text
    report = json.loads(text)
    assert report['measured_channels'] == '/fourbar/gauges'
    assert report['iso18571']['dtw_band_fraction'] == 0.2
    for link in ('coupler', 'rocker'):
        m = report['average'][link]
        # 360 grid points less the phase shift, 20 %: ceil(0.2 n') - 1
        n = m['iso_n_overlap']
        assert m['iso_dtw_radius'] == -(-n // 5) - 1 and 288 <= n <= 360
    assert (tmp_path / 'r' / REPORT_PNG).read_bytes()[:4] == b'\x89PNG'


def test_neither_gauge_topic_is_one_error_naming_both(tmp_path, capsys):
    bag = copy_renamed(tmp_path / 'odd', {'/fourbar/gauges_measured': '/other/gauges'})
    with pytest.raises(BagError, match='no topic /fourbar/gauges_measured or /fourbar/gauges'):
        read_mcap(str(bag))
    rc = compare_main(['compare', str(bag), '--config', 'steel_342rpm', '--report',
                       str(tmp_path / 'r')])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and '/fourbar/gauges_measured or /fourbar/gauges' in err[0]


@pytest.mark.parametrize('band', ['wide', '-3', '1.5'])
def test_a_bad_dtw_band_is_one_error_line(tmp_path, capsys, band):
    rc = compare_main(['compare', GOLDEN, '--config', 'steel_342rpm', '--report',
                       str(tmp_path / 'r'), f'--dtw-band={band}'])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and 'DTW band' in err[0] and 'Traceback' not in err[0]
    assert not (tmp_path / 'r').exists()


def test_the_readme_names_the_report_files_the_code_writes():
    text = open(os.path.join(REPO, 'README.md'), encoding='utf-8').read()
    named = set(re.findall(r'`([a-z_]+\.(?:json|png))`', text))
    assert REPORT_JSON in named and REPORT_PNG in named
    assert 'comparison.json' not in text


def test_the_node_parameters_take_a_dtw_band_and_auto():
    from fourbar_rig.comparison.parameters import COMPARE_DEFAULTS, validate_compare_params
    from fourbar_rig.errors import ConfigError
    assert COMPARE_DEFAULTS['dtw_band'] == 'standard'
    assert COMPARE_DEFAULTS['gauges_topic'] == 'auto'
    p = validate_compare_params(dict(COMPARE_DEFAULTS, dtw_band='36'))
    assert p.dtw_band == '36'
    with pytest.raises(ConfigError, match='dtw_band'):
        validate_compare_params(dict(COMPARE_DEFAULTS, dtw_band='wide'))
    with pytest.raises(ConfigError, match="absolute topic name or 'auto'"):
        validate_compare_params(dict(COMPARE_DEFAULTS, gauges_topic='gauges'))


@pytest.mark.parametrize('value', [1e300, float('inf')], ids=['1e300', 'inf'])
def test_a_recording_with_an_absurd_sample_is_one_error_naming_it(tmp_path, capsys, value):
    """A broken acquisition's 1e300 once scored "fair" with S-G n/a and exit 0; a bag is now held
    to the CSV reader's bound (a cell beyond +-1e12 is refused)."""
    serialization = pytest.importorskip('rclpy.serialization')
    from sensor_msgs.msg import JointState
    bag, n = tmp_path / 'glitch', 0
    with BagWriter(str(bag)) as w:
        seen = set()
        for m in iter_bag_messages(GOLDEN):
            if m.topic not in seen:
                seen.add(m.topic)
                w.add_topic(m.topic, m.type)
            data = m.data
            if m.topic == '/fourbar/gauges_measured':
                n += 1
                if n == 1000:
                    msg = serialization.deserialize_message(data, JointState)
                    msg.position[msg.name.index('rocker_strain')] = value
                    data = serialization.serialize_message(msg)
            w.write(m.topic, data, m.log_time_ns, m.publish_time_ns)
    rc = compare_main(['compare', str(bag), '--config', 'steel_342rpm', '--report',
                       str(tmp_path / 'r')])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert '/fourbar/gauges_measured sample 999' in err[0] and 'rocker = ' in err[0]
    assert f'{value:g}' in err[0] and not (tmp_path / 'r' / REPORT_JSON).exists()
