"""Configuration schema: every preset loads; bad input gets one error naming the key."""
import copy

import pytest

from fourbar_rig.config import load_config, parse_config, preset_names
from fourbar_rig.errors import ConfigError, FourbarError, LinkageError, MaterialError

BASE = load_config('steel_342rpm').raw


def broken(mutate):
    raw = copy.deepcopy(BASE)
    mutate(raw)
    return raw


def test_every_shipped_preset_loads():
    names = preset_names()
    assert 'steel_342rpm' in names
    for name in names:
        if name.endswith('_params'):
            continue
        cfg = load_config(name)
        assert cfg.rpm > 0 and cfg.linkage.grashof_class == 'crank-rocker'


@pytest.mark.parametrize('mutate, key', [
    (lambda r: r.update(colour='red'), 'config.colour'),
    (lambda r: r['linkage'].update(cranck=0.1), 'linkage.cranck'),
    (lambda r: r['linkage'].pop('rocker'), 'linkage.rocker'),
    (lambda r: r['speed'].update(rpm=0), 'speed.rpm'),
    (lambda r: r['speed'].update(rpm=-5), 'speed.rpm'),
    (lambda r: r['materials']['steel'].update(E=-2e11), 'materials.steel.E'),
    (lambda r: r['links']['coupler']['segments'][1].update(depth=0), 'links.coupler.segments[1].depth'),
    (lambda r: r['links']['rocker']['segments'][0].update(elements=0), 'links.rocker.segments[0].elements'),
    (lambda r: r['links']['rocker']['segments'][0].update(material='unobtainium'), 'links.rocker.segments[0].material'),
    (lambda r: r['damping'].update(kind='coulomb'), 'damping.kind'),
    (lambda r: r['model'].update(coupling='some'), 'model.coupling'),
    (lambda r: r['integration'].update(rho_inf=1.5), 'integration.rho_inf'),
])
def test_bad_input_names_the_key(mutate, key):
    with pytest.raises((ConfigError, MaterialError)) as exc:
        parse_config(broken(mutate))
    assert key in str(exc.value)
    assert '\n' not in str(exc.value)


def test_unassemblable_linkage_in_a_config_is_a_linkage_error():
    with pytest.raises(LinkageError, match='crank angle'):
        parse_config(broken(lambda r: r['linkage'].update(crank=0.3)))


def test_rayleigh_damping_meets_both_pairs():
    cfg = parse_config(broken(lambda r: r.update(damping={
        'kind': 'rayleigh', 'pairs': [{'zeta': 0.01, 'frequency_hz': 30.0},
                                      {'zeta': 0.03, 'frequency_hz': 300.0}]})))
    a, b = cfg.damping.coefficients()
    import numpy as np
    for z, f in ((0.01, 30.0), (0.03, 300.0)):
        w = 2 * np.pi * f
        assert np.isclose(a / (2 * w) + b * w / 2, z)


def test_unknown_preset_lists_the_presets():
    with pytest.raises(FourbarError, match='steel_342rpm'):
        load_config('no_such_rig')
