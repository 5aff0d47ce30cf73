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
            # the rest position at the window's end is the least certain value (0.1 px floor)
            assert np.sqrt(np.mean((got - want) ** 2)) < 0.04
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
    # one track's spectrum fluctuates: a chance line may stand out, but it moves nothing
    assert not result.vibrating and ('peak' in result.reason or 'amplitude' in result.reason)
    tiny = samples_of(300.0, [(0.05, 0.0, 10, 0.05, 0.0, 10)], noise=0.001)
    result = nufft_init.initialise(tiny, PARAMS)
    assert not result.vibrating and 'amplitude' in result.reason
    few = nufft_init.initialise(samples_of(300.0, TRACKS)[:20], PARAMS)
    assert not few.vibrating and 'samples' in few.reason


def test_band_limits_the_peak_search():
    samples = samples_of(2 * math.pi * 60.0, TRACKS)
    low_band = dataclasses.replace(PARAMS, omega_min=30.0, omega_max=200.0)
    assert abs(nufft_init.initialise(samples, low_band).omega - 2 * math.pi * 60) > 10


@pytest.mark.parametrize('seconds, vibrating', [(0.25, False), (0.4, True)])
def test_a_line_must_span_three_periods_of_the_window(seconds, vibrating):
    # 10 Hz: 2.5 periods in 0.25 s (too few to tell from drift), 4 in 0.4 s; the band's
    # lowest is 4.8 Hz
    result = nufft_init.initialise(samples_of(2 * math.pi * 10.0, TRACKS, seconds=seconds),
                                   PARAMS)
    assert PARAMS.omega_min < 2 * math.pi * 10.0 and result.vibrating == vibrating
    if vibrating:
        assert result.omega / (2 * math.pi) == pytest.approx(10.0, abs=0.02)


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


def harmonic_samples(omega, planes, seconds=0.3, rate=2000.0, noise=0.1, seed=0):
    """Samples of sum_k a_k sin(k w t) + b_k cos(k w t) + c per track ((K, 4) planes).

    A tracker samples at most once per interval, at the first event after it: a jittered
    regular grid.
    """
    rng = np.random.default_rng(seed)
    parts = []
    for k, plane in enumerate(planes):
        count = int(seconds * rate)
        part = np.zeros(count, SAMPLE_DTYPE)
        part['id'] = k
        part['t'] = ((np.arange(count) + rng.uniform(0, 0.4, count)) / rate * 1e9).astype(
            np.int64)
        d_x, d_y = naive.plane_displacement(plane, omega * part['t'] * 1e-9)
        part['x'] = 100.0 + 40 * k + d_x + rng.normal(0, noise, count)
        part['y'] = 80.0 + d_y + rng.normal(0, noise, count)
        parts.append(part)
    samples = np.concatenate(parts)
    return samples[np.argsort(samples['t'], kind='stable')]


def plane_of(amplitudes, phases=(0.3, 1.1, -0.7, 2.0)):
    """Return (K, 4) coefficients of per-order (A_x, A_y) amplitudes."""
    rows = []
    for k, (a_x, a_y) in enumerate(amplitudes):
        phase = phases[k % len(phases)]
        rows.append((a_x * math.cos(phase), a_x * math.sin(phase),
                     a_y * math.cos(phase + 1.0), a_y * math.sin(phase + 1.0)))
    return np.array(rows)


@pytest.mark.parametrize('hz,amplitudes', [
    (64.9, [(2.39, 1.89), (11.58, 26.66), (2.46, 2.73), (6.19, 1.41)]),   # a real rig's lines
    (23.0, [(3.4, 2.0), (0.5, 0.4), (2.0, 1.2)]),       # a strong third harmonic
    (41.0, [(1.0, 0.8), (4.8, 3.0)]),                   # second harmonic 4.8 times the first
    (130.0, [(3.0, 2.0), (1.5, 1.0)]),                  # near the band's top
])
def test_the_fundamental_is_found_never_one_of_its_harmonics(hz, amplitudes):
    omega = 2 * math.pi * hz
    planes = [plane_of(amplitudes), 0.7 * plane_of(amplitudes)]
    result = nufft_init.initialise(harmonic_samples(omega, planes), PARAMS,
                                   orders=len(amplitudes))
    assert result.vibrating
    assert abs(result.omega - omega) / (2 * math.pi) < 0.02
    coefficients, _ = result.plane()
    from vibes_ros.core.estimation import harmonics
    np.testing.assert_allclose(harmonics.amplitudes(coefficients[0]), amplitudes, atol=0.05)


@pytest.mark.parametrize('seconds', [0.05, 0.08])
def test_a_harmonic_does_not_win_while_its_fundamental_is_too_young_to_count(seconds):
    # 50 Hz and a stronger third harmonic: 2.5 (4) periods of the fundamental
    omega = 2 * math.pi * 50.0
    amplitudes = [(2.0, 1.6), (0.0, 0.0), (3.0, 2.4)]
    samples = harmonic_samples(omega, [plane_of(amplitudes), 0.7 * plane_of(amplitudes)],
                               seconds=seconds, rate=4000.0)
    result = nufft_init.initialise(samples, dataclasses.replace(PARAMS, min_samples=20),
                                   orders=3)
    if seconds * 50.0 < nufft_init.MIN_PERIODS:
        assert not result.vibrating and 'may be a harmonic' in result.reason, result.reason
    else:
        assert result.vibrating and abs(result.omega - omega) / (2 * math.pi) < 0.1


def test_a_pure_sine_is_not_taken_for_the_harmonic_of_a_subharmonic():
    # many chances for a noise line at half the frequency: one track, strong line
    for seed in range(6):
        omega = 2 * math.pi * 60.0
        samples = harmonic_samples(omega, [plane_of([(2.0, 1.5)])], noise=0.3, seed=seed)
        result = nufft_init.initialise(samples, PARAMS)
        assert abs(result.omega - omega) / (2 * math.pi) < 0.05


def test_subharmonic_summation_scores_series_not_single_lines():
    line = np.ones(400)
    line[[40, 80, 120]] = [50.0, 400.0, 60.0]       # fundamental 40 with a strong second
    scores, significant = nufft_init.series_scores(line, np.array([40, 80]), 4, 8.0)
    assert scores[0] > scores[1]
    assert significant[0].tolist() == [True, True, True, False]
    assert significant[1].tolist() == [True, False, False, False]
    # a weak chance line below a strong one does not make it a harmonic
    line = np.ones(400)
    line[[40, 80]] = [9.0, 5000.0]
    scores, _ = nufft_init.series_scores(line, np.array([40, 80]), 4, 8.0)
    assert scores[1] > scores[0]


def test_detrending_matches_its_twin_with_slow_motion_in_the_window():
    samples = harmonic_samples(2 * math.pi * 47.0, [plane_of([(1.0, 0.5)])], noise=0.05)
    t_s = (samples['t'] - samples['t'][0]) * 1e-9
    samples['x'] += 30.0 * np.sin(2 * math.pi * 2.0 * t_s)       # a slow scene move
    for omega_min in (None, 30.0):
        got = nufft_init.detrended(samples, omega_min).real
        want = naive.detrended(samples['t'], samples['x'], samples['y'], omega_min)
        np.testing.assert_allclose(got, want, atol=1e-9)


@pytest.mark.parametrize('scene_hz', [1.5, 1.8])
def test_slow_periodic_scene_motion_does_not_win_over_a_weaker_vibration(scene_hz):
    # a scene swaying below the band with 20 times the vibration's amplitude and a harmonic
    # of its own: the running mean over the band's longest period keeps it out of the fit
    omega = 2 * math.pi * 47.0
    samples = harmonic_samples(omega, [plane_of([(0.6, 0.5)])] * 3, seconds=0.5, noise=0.05)
    t_s = (samples['t'] - samples['t'][0]) * 1e-9
    sway = (np.sin(2 * math.pi * scene_hz * t_s)
            + 0.3 * np.sin(2 * math.pi * 2 * scene_hz * t_s + 1.0))
    samples['x'] += 12.0 * sway
    samples['y'] += 8.0 * sway
    params = dataclasses.replace(PARAMS, omega_min=2 * math.pi * 4.0)
    result = nufft_init.initialise(samples, params)
    assert abs(result.omega - omega) / (2 * math.pi) < 0.05


def test_the_real_rigs_trace_pair_gives_its_fundamental(shared_data):
    folder = shared_data / 'vibes_centroids'
    x = np.loadtxt(folder / 'centroids_x_pattern.txt', delimiter=',')
    y = np.loadtxt(folder / 'centroids_y_pattern.txt', delimiter=',')
    samples = np.zeros(len(x), SAMPLE_DTYPE)
    samples['t'] = np.round(x[:, 1] * 1e9).astype(np.int64)
    samples['x'], samples['y'] = x[:, 0], y[:, 0]
    result = nufft_init.initialise(samples, InitParams(), orders=4)
    # the README's two analyses: 64.90 Hz; the strongest line, 129.79 Hz, is its second
    assert result.omega / (2 * math.pi) == pytest.approx(64.90, abs=0.02)
