"""NUFFT initialisation on irregular sinusoid samples with known truth."""

import dataclasses
import math

import numpy as np
import pytest
from naive import estimation as naive

from vibes_ros.core.estimation import nufft_init
from vibes_ros.core.params import InitParams
from vibes_ros.core.tracking.haste import SAMPLE_DTYPE

PARAMS = InitParams(min_samples=50)


def samples_of(omega, tracks, seconds=0.3, rate=2000.0, noise=0.1, seed=0, t0_ns=5_000_000_000):
    """Irregular samples of x = a sin(w t) + b cos(w t) + c per track (+ noise)."""
    rng = np.random.default_rng(seed)
    parts = []
    for k, (a_x, b_x, c_x, a_y, b_y, c_y) in enumerate(tracks):
        count = int(seconds * rate)
        t_ns = t0_ns + np.sort(rng.uniform(0, seconds, count) * 1e9).astype(np.int64)
        theta = omega * (t_ns - t0_ns) * 1e-9
        part = np.zeros(count, SAMPLE_DTYPE)
        part['id'], part['t'] = k, t_ns
        part['x'] = a_x * np.sin(theta) + b_x * np.cos(theta) + c_x + rng.normal(0, noise, count)
        part['y'] = a_y * np.sin(theta) + b_y * np.cos(theta) + c_y + rng.normal(0, noise, count)
        parts.append(part)
    samples = np.concatenate(parts)
    return samples[np.argsort(samples['t'], kind='stable')]


TRACKS = [(2.0, 1.0, 100.0, -0.5, 1.5, 50.0), (1.0, 0.5, 300.0, -0.25, 0.75, 200.0)]


@pytest.mark.parametrize('omega', [2 * math.pi * 20.3, 2 * math.pi * 49.87, 2 * math.pi * 79.1])
def test_frequency_is_found_far_below_the_bin_width(omega):
    result = nufft_init.initialise(samples_of(omega, TRACKS), PARAMS)
    bin_width = 2 * math.pi / 0.3
    assert result.vibrating
    assert abs(result.omega - omega) < 0.01 * bin_width
    assert abs(result.omega - omega) / (2 * math.pi) < 0.02


def test_least_squares_recovers_the_motion_of_every_track():
    omega = 2 * math.pi * 47.0
    samples = samples_of(omega, TRACKS)
    result = nufft_init.initialise(samples, PARAMS)
    t_ns = np.linspace(samples['t'][0], samples['t'][-1], 500).astype(np.int64)
    true_theta = omega * (t_ns - 5_000_000_000) * 1e-9
    fit_theta = result.omega * (t_ns - result.t_ref_ns) * 1e-9
    for k, row in zip(result.track_ids, result.coefficients):
        truth, fit = np.reshape(TRACKS[k], (2, 3)), np.reshape(row, (2, 3))
        for (a, b, c), (fa, fb, fc) in zip(truth, fit):
            want = a * np.sin(true_theta) + b * np.cos(true_theta) + c
            got = fa * np.sin(fit_theta) + fb * np.cos(fit_theta) + fc
            assert np.sqrt(np.mean((got - want) ** 2)) < 0.03
    np.testing.assert_allclose(result.amplitude_px, [np.hypot(1.5, 0.75), np.hypot(0.375, 1.125)],
                               atol=0.02)


def test_drifting_rest_position_does_not_bias_the_fit():
    omega = 2 * math.pi * 33.0
    samples = samples_of(omega, TRACKS[:1], noise=0.05)
    samples['x'] += 40.0 * (samples['t'] - samples['t'][0]) * 1e-9     # 40 px/s scene motion
    result = nufft_init.initialise(samples, PARAMS)
    assert abs(result.omega - omega) / (2 * math.pi) < 0.02
    assert result.amplitude_px[0] == pytest.approx(math.hypot(2.0, 1.0), abs=0.03)


def test_slow_scene_motion_does_not_win_over_a_weaker_vibration():
    omega = 2 * math.pi * 47.0
    samples = samples_of(omega, [(1.0, 0.5, 100.0, 0.5, 1.0, 50.0)], noise=0.05)
    t_s = (samples['t'] - samples['t'][0]) * 1e-9
    samples['y'] += 6.0 * np.tanh((t_s - 0.15) / 0.04)      # a 12 px robot move, ~5 Hz content
    result = nufft_init.initialise(samples, PARAMS)
    # the line is chosen (the move's leakage shifts it by a fraction of the 3.3 Hz bin)
    assert abs(result.omega - omega) / (2 * math.pi) < 0.05


def test_reference_prominence_says_whether_a_line_is_at_the_reference():
    omega = 2 * math.pi * 47.0
    samples = samples_of(omega, TRACKS)
    at_line = nufft_init.initialise(samples, PARAMS, reference_omega=omega + 0.5)
    elsewhere = nufft_init.initialise(samples, PARAMS, reference_omega=2 * math.pi * 60.0)
    assert at_line.reference_prominence > PARAMS.peak_ratio > elsewhere.reference_prominence


def test_still_camera_and_tiny_motion_are_not_vibration():
    noise_only = samples_of(300.0, [(0, 0, 10, 0, 0, 10)], noise=0.3)
    result = nufft_init.initialise(noise_only, PARAMS)
    assert not result.vibrating and 'peak' in result.reason
    tiny = samples_of(300.0, [(0.05, 0.0, 10, 0.05, 0.0, 10)], noise=0.001)
    result = nufft_init.initialise(tiny, PARAMS)
    assert not result.vibrating and 'amplitude' in result.reason
    few = nufft_init.initialise(samples_of(300.0, TRACKS)[:20], PARAMS)
    assert not few.vibrating and 'samples' in few.reason


def test_band_limits_the_peak_search():
    samples = samples_of(2 * math.pi * 60.0, TRACKS)
    low_band = dataclasses.replace(PARAMS, omega_min=30.0, omega_max=200.0)
    assert abs(nufft_init.initialise(samples, low_band).omega - 2 * math.pi * 60) > 10


def test_periodogram_matches_direct_summation():
    samples = samples_of(250.0, TRACKS, seconds=0.1, rate=500)
    groups = nufft_init.group_samples(samples, 10)
    omegas, power = nufft_init.periodogram(groups, PARAMS)
    chosen = (omegas > 0) & (omegas < 600)
    want = np.zeros(chosen.sum())
    for part in groups.values():
        t0 = int(min(int(p['t'][0]) for p in groups.values()))
        want += naive.direct_periodogram((part['t'] - t0) * 1e-9, nufft_init.detrended(part),
                                         omegas[chosen])
    np.testing.assert_allclose(power[chosen], want, rtol=1e-6, atol=1e-9 * want.max())
    exact = nufft_init.band_power(groups, omegas[chosen], int(samples['t'][0]))
    np.testing.assert_allclose(exact, want, rtol=1e-6, atol=1e-9 * want.max())


def test_a_line_on_one_axis_stands_out_of_the_other_axis_noise():
    omega = 2 * math.pi * 40.0
    samples = samples_of(omega, [(0.0, 0.0, 100.0, 0.4, 0.3, 50.0)] * 2, noise=0.05)
    # the x centroids jump between pixels at random (a tracker sliding along an edge)
    rng = np.random.default_rng(3)
    samples['x'] += rng.integers(-4, 5, len(samples))
    result = nufft_init.initialise(samples, PARAMS)
    assert result.vibrating
    assert abs(result.omega - omega) < 0.5
    assert result.amplitude_px[1] == pytest.approx(0.5, abs=0.05)
    # the total amplitude over both axes is what a still camera is judged by
    still = dataclasses.replace(PARAMS, min_amplitude_px=0.55)
    assert nufft_init.initialise(samples, still).vibrating == (
        math.hypot(*result.amplitude_px) >= 0.55)
