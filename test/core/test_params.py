"""Estimation parameters: the shipped YAML, nested and flat keys, and rejected values."""

import dataclasses
import pathlib

import pytest

from vibes_ros.core.params import (GROUPS, LIMITS, ParameterError, VibesParams, load_params,
                                   params_from_dict, params_to_dict)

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
    # Found by vibes fuzz: converted or let through where they should have been refused.
    ({'haste.patch_size': 31.5}, 'haste.patch_size must be an integer'),
    ({'seeding.num_trackers': True}, 'seeding.num_trackers must be a number'),
    ({'init.omega_max': '400'}, 'init.omega_max must be a number'),
    ({'init.omega_max': None}, 'init.omega_max must be a number'),
    ({'compensation.amplitude_mode': 3}, 'amplitude_mode must be a string'),
    ({'compensation.distortion': 5}, 'distortion must be a list'),
    ({'compensation.distortion': ['a', 0, 0, 0, 0]}, 'list of numbers'),
    ({'seeding.seeds': [[1, None]]}, 'list of numbers'),
    ({'width': 12.5}, 'width must be an integer'),
    ({'haste.rotation_deg': float('nan')}, 'haste.rotation_deg must be finite'),
    ({'ekf.q_c': float('inf')}, 'ekf.q_c must be finite'),
    ({'compensation.fx': float('nan')}, 'compensation.fx must be finite'),
    ({'compensation.distortion': [float('nan'), 0, 0, 0, 0]}, 'distortion must be finite'),
    ({'haste.rotation_deg': -1.0}, 'haste.rotation_deg'),
    ({'init.eps': 0.0}, 'init.eps'),
    ({'init.peak_ratio': -2.0}, 'init.peak_ratio'),
    ({'init.recheck_s': 0.0}, 'init.recheck_s'),
    ({'seeding.lost_after_us': 0}, 'seeding.lost_after_us'),
    ({'seeding.border': -1}, 'seeding.border'),
    ({'compensation.fy': 0.0}, 'compensation.fy'),
])
def test_bad_values_are_rejected_by_name(values, match):
    with pytest.raises(ParameterError, match=match):
        params_from_dict(values)


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(ParameterError, match='does not exist'):
        load_params(tmp_path / 'missing.yaml')


@pytest.mark.parametrize('text, match', [
    ('vibes_tracker: [unclosed', 'cannot be read'),
    ('- a list\n', 'parameter file .* must be a mapping'),
    ('just text\n', 'parameter file .* must be a mapping'),
    ('vibes_tracker: [1, 2]\n', 'section vibes_tracker of .* must be a mapping'),
    ('vibes_tracker:\n  ros__parameters: [1]\n', 'ros__parameters of .* must be a mapping'),
])
def test_malformed_files_are_parameter_errors(tmp_path, text, match):
    # Found by vibes fuzz: these raised YAML, attribute and type errors instead.
    path = tmp_path / 'p.yaml'
    path.write_text(text)
    with pytest.raises(ParameterError, match=match):
        load_params(path)


def test_a_file_that_is_not_utf8_is_a_parameter_error(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_bytes(b'vibes_tracker:\n  \xf2: 1\n')
    with pytest.raises(ParameterError, match='cannot be read'):
        load_params(path)


def test_every_number_has_limits_of_its_type_around_its_default():
    defaults = VibesParams()
    numbers = {f'{group}.{field.name}': getattr(getattr(defaults, group), field.name)
               for group in GROUPS for field in dataclasses.fields(getattr(defaults, group))
               if type(getattr(getattr(defaults, group), field.name)) in (int, float)}
    assert set(numbers) == set(LIMITS)
    for name, value in numbers.items():
        low, high = LIMITS[name]
        assert type(low) is type(high) is type(value) and low <= value <= high, name


@pytest.mark.parametrize('name', sorted(LIMITS))
def test_values_beyond_the_limits_are_rejected_by_name(name):
    low, high = LIMITS[name]
    beyond = high + 1 if isinstance(high, int) else high * 2 + 1.0
    with pytest.raises(ParameterError, match=f'parameter {name} must be'):
        params_from_dict({name: beyond})
