"""Relative depth from amplitude ratios, and scene-frequency estimation with a static camera."""

import dataclasses
import warnings

import numpy as np
import pytest

from vibes_ros.core.estimation.depth import (cluster_depth_ratio, depth_ratio, dominant_plane,
                                             relative_depths, relative_to_plane)
from vibes_ros.core.estimation.frequency import scene_frequency
from vibes_ros.core.params import HasteParams, InitParams, SeedingParams, VibesParams


def test_depth_ratio_is_the_inverse_amplitude_ratio():
    assert depth_ratio(3.0, 1.5) == pytest.approx(0.5)
    rows = [(3.0, 0.0, 0.0, 0.0), (0.0, 1.5, 0.0, 0.0), (0.6, 0.0, 0.0, 0.8)]
    np.testing.assert_allclose(relative_depths(rows), [1.0, 2.0, 3.0])
    np.testing.assert_allclose(relative_depths(rows, reference=1), [0.5, 1.0, 1.5])
    assert cluster_depth_ratio(rows + [(2.9, 0.0, 0.0, 0.0)]) == pytest.approx(
        np.mean([1.5, 1.0]) / np.mean([3.0, 2.9]))
    with pytest.raises(ValueError, match='positive'):
        depth_ratio(0.0, 1.0)
    with pytest.raises(ValueError, match='two tracks'):
        cluster_depth_ratio(rows[:1])
    near = [(3.0, 0.1, 1.0, 0.0), (2.9, 0.0, 1.1, 0.0), (3.1, 0.0, 0.9, 0.1)]
    assert dominant_plane(near + [(0.6, 0.0, 0.2, 0.0)] * 2).tolist() == [0, 1, 2]
    assert dominant_plane([]).tolist() == []


def test_relative_to_plane_is_the_amplitude_ratio_with_its_propagated_spread():
    reference = np.array([2.0, -1.0, 0.5, 1.5])
    tracks = np.array([reference, 0.5 * reference, 2.0 * reference])
    variances = np.array([[1e-3] * 4, [4e-4] * 4, [2e-3, 1e-3, 1e-3, 5e-4]])
    reference_variance = np.full(4, 2e-4)
    ratio, std = relative_to_plane(tracks, variances, reference, reference_variance)
    np.testing.assert_allclose(ratio, [1.0, 0.5, 2.0])
    # the spread of the ratio of noisy draws, to first order
    rng = np.random.default_rng(0)
    draws = 200000
    for k in range(3):
        noisy = tracks[k] + rng.standard_normal((draws, 4)) * np.sqrt(variances[k])
        noisy_reference = reference + rng.standard_normal((draws, 4)) * np.sqrt(
            reference_variance)
        sampled = (noisy * noisy_reference).sum(axis=1) / (noisy_reference ** 2).sum(axis=1)
        assert std[k] == pytest.approx(sampled.std(), rel=0.05)
    ratio, std = relative_to_plane(tracks, variances, np.zeros(4), reference_variance)
    assert np.isnan(ratio).all() and np.isnan(std).all()


def test_depth_edges_small_amplitudes_one_track_and_two_planes_of_one_track_each():
    # amplitudes under one pixel are amplitudes
    assert depth_ratio(0.5, 1.0) == pytest.approx(2.0)
    np.testing.assert_array_equal(relative_depths([(3.0, 0.0, 0.0, 0.0)]), [1.0])
    with pytest.raises(ValueError, match='positive'):
        relative_depths([(3.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0)])
    assert cluster_depth_ratio([(3.0, 0.0, 0.0, 0.0), (1.5, 0.0, 0.0, 0.0)]) == pytest.approx(0.5)


def test_dominant_plane_measures_the_distance_between_whole_planes():
    # equal amplitudes in other directions are other planes; differences of opposite signs
    # must not cancel
    assert dominant_plane([(1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0),
                           (0.0, 1.0, 0.0, 0.0)]).tolist() == [1, 2]
    # a track exactly at the tolerance (0.2 of the larger amplitude) moves alike
    assert dominant_plane([(1.0, 0.0, 0.0, 0.0), (1.25, 0.0, 0.0, 0.0)]).tolist() == [0, 1]


def test_relative_to_a_sub_pixel_plane_and_to_a_still_one_without_warnings():
    reference = np.array([0.3, 0.0, 0.0, 0.4])
    ratio, _ = relative_to_plane([2.0 * reference], np.zeros((1, 4)), reference, np.zeros(4))
    np.testing.assert_allclose(ratio, [2.0])
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        ratio, std = relative_to_plane([reference], np.zeros((1, 4)), np.zeros(4), np.zeros(4))
    assert np.isnan(ratio).all() and np.isnan(std).all()


def test_depth_ratio_of_two_simulated_planes():
    from vibes_ros.core.simulation import SimulationConfig, simulate
    recording = simulate(SimulationConfig(
        scene='stagger', recording='vev', seconds=0.3, width=160, height=120, seed=3,
        depth_ratio=0.5, frequency_hz=45.0, amplitude_px=(3.0, 2.0)))
    params = VibesParams(haste=HasteParams(rotation_deg=0.0),
                         seeding=SeedingParams(num_trackers=6, seed_events=40000,
                                               min_separation=28, border=16),
                         init=InitParams(min_samples=50))
    found = scene_frequency(recording.events, 160, 120, params)
    assert found.frequency_hz == pytest.approx(45.0, abs=0.05)
    rows = found.init.coefficients[:, [0, 1, 3, 4]]
    planes = recording.ground_truth.planes
    assert planes[0].depth_m / planes[1].depth_m == pytest.approx(0.5)
    assert cluster_depth_ratio(rows) == pytest.approx(0.5, abs=0.05)


@pytest.mark.parametrize('frequency_hz', [12.6, 20.0])
def test_scene_frequency_of_an_object_circling_before_a_static_camera(frequency_hz):
    from vibes_ros.core.simulation import SimulationConfig, simulate
    recording = simulate(SimulationConfig(scene='circle', recording='sev', seconds=0.5,
                                          width=160, height=120, seed=2,
                                          scene_frequency_hz=frequency_hz))
    params = VibesParams(haste=HasteParams(rotation_deg=0.0),
                         seeding=SeedingParams(num_trackers=2, seed_events=20000,
                                               min_separation=20, border=16),
                         init=InitParams(min_samples=50, omega_min=20.0, window_s=0.5))
    found = scene_frequency(recording.events, 160, 120, params)
    assert found.frequency_hz == pytest.approx(frequency_hz, abs=0.02)
    with pytest.raises(dataclasses.FrozenInstanceError):
        found.omega = 0.0       # a result, not a state to edit
    with pytest.raises(ValueError, match='textured'):
        scene_frequency(recording.events[:0], 160, 120, dataclasses.replace(
            params, seeding=dataclasses.replace(params.seeding, seed_events=100)))
