"""Estimation parameters: the shipped YAML, nested and flat keys, and rejected values."""

import pathlib

import pytest

from vibes_ros.core.params import (ParameterError, VibesParams, load_params, params_from_dict,
                                   params_to_dict)

CONFIG = pathlib.Path(__file__).resolve().parents[2] / 'config' / 'vibes.yaml'


def test_shipped_file_holds_every_default():
    assert load_params(CONFIG) == VibesParams()
    assert params_from_dict(params_to_dict(VibesParams())) == VibesParams()


def test_nested_and_flat_keys_and_types(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('vibes_tracker:\n  ros__parameters:\n    haste:\n      patch_size: 21\n'
                    '    init.omega_max: 400\n    seeding.seeds: [[10, 20], [30, 40]]\n'
                    'other_node:\n  ros__parameters:\n    anything: 1\n')
    params = load_params(path)
    assert params.haste.patch_size == 21
    assert params.init.omega_max == 400.0 and isinstance(params.init.omega_max, float)
    assert params.seeding.seeds == ((10, 20), (30, 40))
    assert load_params(None) == VibesParams()


@pytest.mark.parametrize('values,match', [
    ({'haste.patch_size': 30}, 'haste.patch_size'),
    ({'haste.pach_size': 31}, 'unknown parameters'),
    ({'speed': 1}, 'unknown parameters'),
    ({'init.omega_min': 1200.0}, 'omega_min'),
    ({'ekf.r': 0.0}, 'ekf.r'),
    ({'compensation.amplitude_mode': 'local'}, 'amplitude_mode'),
    ({'init.background': 'yes'}, 'true or false'),
])
def test_bad_values_are_rejected_by_name(values, match):
    with pytest.raises(ParameterError, match=match):
        params_from_dict(values)


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(ParameterError, match='does not exist'):
        load_params(tmp_path / 'missing.yaml')
