"""NUFFT initialisation on irregular sinusoid samples with known truth."""

import dataclasses
import math
import re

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


def regular_samples(omega, tracks=2, seconds=0.3, rate=2000.0, noise=0.1, seed=0):
    """Samples on a regular grid spanning exactly ``seconds`` (the NUFFT grid step is then
    2 pi / (seconds modes_per_bin)) of x = 2 sin + cos + 100, y = 1.5 sin - 0.5 cos + 50."""
    rng = np.random.default_rng(seed)
    count = int(round(seconds * rate)) + 1
    parts = []
    for k in range(tracks):
        part = np.zeros(count, SAMPLE_DTYPE)
        part['id'] = k
        part['t'] = 5_000_000_000 + np.round(np.arange(count) / rate * 1e9).astype(np.int64)
        theta = omega * (part['t'] - 5_000_000_000) * 1e-9
        part['x'] = 2.0 * np.sin(theta) + np.cos(theta) + 100.0 + rng.normal(0, noise, count)
        part['y'] = 1.5 * np.sin(theta) - 0.5 * np.cos(theta) + 50.0 + rng.normal(0, noise, count)
        parts.append(part)
    samples = np.concatenate(parts)
    return samples[np.argsort(samples['t'], kind='stable')]


#: The grid step of regular_samples' 0.3 s (300 000 000 ns) with PARAMS' four modes per bin.
STEP = 2.0 * math.pi / (300_000_000 * 1e-9 * PARAMS.modes_per_bin)


def test_fit_track_is_the_least_squares_of_the_harmonics_and_a_line():
    samples = harmonic_samples(2 * math.pi * 47.0, [plane_of([(1.0, 0.5), (0.3, 0.2)])])
    t_ns, values = samples['t'], np.stack([samples['x'], samples['y']], axis=1)
    omega, theta_ref, t_ref = 2 * math.pi * 47.01, 0.4, int(t_ns[-1]) - 10_000_000
    theta = theta_ref + omega * (t_ns - t_ref) * 1e-9
    tau = (t_ns - t_ns[0]) / (t_ns[-1] - t_ns[0])
    for orders in (1, 2):
        columns = [f(k * theta) for k in range(1, orders + 1) for f in (np.sin, np.cos)]
        design = np.stack(columns + [np.ones_like(tau), tau], axis=1)
        solution, *_ = np.linalg.lstsq(design, values, rcond=None)
        # the rest position c is the drift line's value at t_ref
        rest = solution[-2] + solution[-1] * (t_ref - t_ns[0]) / (t_ns[-1] - t_ns[0])
        want = np.concatenate([solution[:-2, 0], [rest[0]], solution[:-2, 1], [rest[1]]])
        block, left = nufft_init.fit_track(samples, omega, theta_ref, t_ref, orders)
        np.testing.assert_allclose(block, want, atol=1e-9)
        np.testing.assert_allclose(left, values - design @ solution, atol=1e-9)
        if orders == 1:
            # one order unless told: the layout a_1, b_1, c per axis
            np.testing.assert_allclose(nufft_init.fit_track(samples, omega, theta_ref, t_ref)[0],
                                       want, atol=1e-9)
            np.testing.assert_allclose(
                nufft_init.fit_coefficients(samples, omega, theta_ref, t_ref), want, atol=1e-9)


def test_explained_share_is_one_less_the_residual_over_the_motion_beside_drift():
    # sub-pixel motion: its variance (0.125 px^2) is below one
    samples = samples_of(300.0, [(0.5, 0.0, 10.0, 0.0, 0.3, 20.0)], noise=0.02)
    t_s = (samples['t'] - samples['t'][0]) * 1e-9
    values = np.stack([samples['x'], samples['y']], axis=1)
    design = np.stack([np.ones_like(t_s), t_s], axis=1)
    solution, *_ = np.linalg.lstsq(design, values, rcond=None)
    beside_drift = values - design @ solution
    left = beside_drift * [0.5, 0.2]                # a quarter and 4 % of the variance left
    np.testing.assert_allclose(nufft_init.explained(samples, left), [0.75, 0.96], atol=1e-12)
    # a fit worse than the drift alone explains nothing, a perfect one everything
    np.testing.assert_allclose(nufft_init.explained(samples, 2.0 * beside_drift), [0.0, 0.0])
    np.testing.assert_allclose(nufft_init.explained(samples, 0.0 * beside_drift), [1.0, 1.0])


def test_peaks_are_local_maxima_of_at_least_the_ratio_ties_included():
    line = np.array([20.0, 15.0, 0.0, 10.0, 20.0, 15.0, 0.0, 10.0, 10.0, 0.0, 8.0, 0.0,
                     15.0, 20.0])
    everything = np.arange(len(line))
    # 0 and 13 at the ends, the plateau 7-8 both, 10 exactly at the ratio; not 1, 3, 5, 12
    np.testing.assert_array_equal(nufft_init._peaks(line, everything, 8.0),
                                  [0, 4, 7, 8, 10, 13])
    # only the given indices are candidates, their neighbours still count
    np.testing.assert_array_equal(nufft_init._peaks(line, np.array([1, 3, 5, 12]), 1.0), [])
    np.testing.assert_array_equal(nufft_init._peaks(line, np.array([8, 13]), 8.0), [8, 13])


def test_is_multiple_matches_orders_two_up_within_their_reach():
    # base 10, orders 2..4: within 2 of 20, 2 of 30 and 3 of 40 (series_scores' reach)
    want = set(range(18, 23)) | set(range(28, 33)) | set(range(37, 44))
    got = {i for i in range(0, 60) if nufft_init._is_multiple(i, 10, 4)}
    assert got == want
    assert not any(nufft_init._is_multiple(i, 10, 1) for i in range(0, 60))


def test_a_start_without_enough_samples_reports_nothing():
    result = nufft_init.initialise(samples_of(300.0, TRACKS)[:20], PARAMS, orders=2)
    assert not result.vibrating and result.reason == 'no track has 50 samples'
    assert (result.omega, result.t_ref_ns, result.peak_ratio) == (0.0, 0, 0.0)
    assert result.track_ids.shape == (0,) and result.orders == 2
    # no track blocks: 10 values per track of two orders (2 x (2 K + 1))
    assert result.coefficients.shape == (0, 10)


def test_a_start_is_referenced_to_the_windows_latest_sample():
    samples = samples_of(2 * math.pi * 47.0, TRACKS)
    result = nufft_init.initialise(samples, PARAMS)
    assert result.vibrating and result.t_ref_ns == int(samples['t'].max())
    # no reference frequency given, none measured
    assert result.reference_prominence == 0.0


def test_a_start_refused_by_the_ratio_reports_the_bands_strongest_line():
    samples = regular_samples(36 * STEP)
    accepted = nufft_init.initialise(samples, PARAMS)
    refused = nufft_init.initialise(samples, dataclasses.replace(PARAMS, peak_ratio=1e30))
    assert accepted.vibrating and not refused.vibrating
    assert refused.omega == pytest.approx(36 * STEP, rel=1e-12)
    # the same line, the same prominence
    assert refused.peak_ratio == accepted.peak_ratio
    assert refused.reason == f'no dominant peak (ratio {accepted.peak_ratio:.1f})'
    assert refused.coefficients.shape == (2, 6)


@pytest.mark.parametrize('edge', ['omega_min', 'omega_max'])
def test_the_band_includes_its_edges(edge):
    # a line exactly on the grid point that the band starts or ends at
    samples = regular_samples(36 * STEP)
    band = dataclasses.replace(PARAMS, peak_ratio=1e30, **{edge: 36 * STEP})
    assert nufft_init.initialise(samples, band).omega == pytest.approx(36 * STEP, rel=1e-12)


def test_the_band_starts_at_a_line_of_exactly_three_periods():
    # 0.3 s: three periods are grid point 12 (62.8 rad/s, above omega_min 30)
    samples = regular_samples(12 * STEP)
    refused = nufft_init.initialise(samples, dataclasses.replace(PARAMS, peak_ratio=1e30))
    assert refused.omega == pytest.approx(12 * STEP, rel=1e-12)


def test_a_window_too_short_for_the_band_has_no_line_to_report():
    # 0.05 s: three periods are 377 rad/s, above the band's top
    samples = regular_samples(300.0, seconds=0.05)
    result = nufft_init.initialise(samples, dataclasses.replace(PARAMS, omega_max=200.0,
                                                                min_samples=20))
    assert not result.vibrating
    assert (result.omega, result.peak_ratio) == (0.0, 0.0)
    assert result.reason == 'no dominant peak (ratio 0.0)'


def test_a_line_among_many_weak_ones_is_still_a_candidate():
    # a ratio of one lets every local maximum in (about 60, more than the 16 candidates)
    samples = regular_samples(2 * math.pi * 47.0, tracks=1, noise=0.3)
    result = nufft_init.initialise(samples, dataclasses.replace(PARAMS, peak_ratio=1.0))
    assert result.vibrating and abs(result.omega - 2 * math.pi * 47.0) < 0.5


def test_a_line_refined_out_of_the_band_is_refused():
    # the grid point nearest to the line is the band's top, the line lies above it
    samples = regular_samples(36.4 * STEP)
    result = nufft_init.initialise(samples, dataclasses.replace(PARAMS, omega_max=36 * STEP))
    assert not result.vibrating
    assert result.omega == pytest.approx(36.4 * STEP, abs=0.05)
    assert result.reason == f'the line refined out of the band to {result.omega:.1f} rad/s'
    assert result.coefficients.shape == (2, 6) and not result.coefficients.any()


def test_a_motion_of_exactly_the_minimum_amplitude_is_vibration():
    samples = samples_of(2 * math.pi * 47.0, TRACKS)
    result = nufft_init.initialise(samples, PARAMS)
    at_floor = dataclasses.replace(PARAMS, min_amplitude_px=result.motion_px)
    assert nufft_init.initialise(samples, at_floor).vibrating
    above = dataclasses.replace(PARAMS, min_amplitude_px=np.nextafter(result.motion_px, 1e9))
    assert not nufft_init.initialise(samples, above).vibrating


def test_a_harmonic_held_back_reports_its_young_fundamental():
    # as above: 2.5 periods of 50 Hz in 0.05 s, a stronger third harmonic at 150 Hz
    omega = 2 * math.pi * 50.0
    amplitudes = [(2.0, 1.6), (0.0, 0.0), (3.0, 2.4)]
    samples = harmonic_samples(omega, [plane_of(amplitudes), 0.7 * plane_of(amplitudes)],
                               seconds=0.05, rate=4000.0)
    result = nufft_init.initialise(samples, dataclasses.replace(PARAMS, min_samples=20),
                                   orders=3)
    step = 2 * math.pi / ((int(samples['t'].max()) - int(samples['t'].min())) * 1e-9 * 4)
    assert not result.vibrating and abs(result.omega - omega) <= step
    winner, young = (float(v) for v in re.findall(r'([\d.]+) rad/s', result.reason))
    assert abs(winner - 3 * omega) <= 2 * step and young == round(result.omega, 1)


def reference_oracle(samples, params, reference_omega, grid_omega):
    """Return max over x, y and both of the power at reference_omega over that at grid_omega
    (direct sums of the detrended samples)."""
    powers = []
    for omega in (reference_omega, grid_omega):
        power = np.zeros(2)
        for k in np.unique(samples['id']):
            part = samples[samples['id'] == k]
            values = naive.detrended(part['t'], part['x'], part['y'], params.omega_min)
            t_s = (part['t'] - part['t'][0]) * 1e-9
            power += [naive.direct_periodogram(t_s, row[None], [omega])[0] for row in values]
        powers.append(np.append(power, power.sum()))
    return float((powers[0] / powers[1]).max())


def test_reference_prominence_at_a_grid_line_is_that_lines_prominence():
    samples = regular_samples(36 * STEP)
    refused = nufft_init.initialise(samples, dataclasses.replace(PARAMS, peak_ratio=1e30),
                                    reference_omega=36 * STEP)
    assert refused.reference_prominence == pytest.approx(refused.peak_ratio, rel=1e-6)


def test_a_reference_above_the_grid_is_judged_by_the_grids_top():
    # a second line exactly at the grid's top: there the running median is the line's power
    params = dataclasses.replace(PARAMS, omega_max=300.0)
    base = regular_samples(36 * STEP)
    groups = nufft_init.group_samples(base, params.min_samples)
    top = nufft_init.periodogram(groups, params,
                                 omega_top=params.search_harmonics * params.omega_max)[0][-1]
    samples = base.copy()
    theta = top * (samples['t'] - samples['t'][0]) * 1e-9
    samples['x'] += 0.5 * np.sin(theta)
    samples['y'] += 0.3 * np.cos(theta)
    reference = 1.5 * top
    result = nufft_init.initialise(samples, params, reference_omega=reference)
    want = reference_oracle(samples, params, reference, top)
    assert result.reference_prominence == pytest.approx(want, rel=1e-4)


@pytest.mark.parametrize('edge, grid_points, start', [
    ('omega_min', 37.5, {'omega_min': 36.1 * STEP}), ('omega_max', 37.3, {})])
def test_a_line_refined_exactly_onto_a_band_edge_counts(edge, grid_points, start):
    # the edge moved onto the refined line until the start stops moving (the grid's top and
    # the detrending follow the band): the band is closed at both ends
    samples = regular_samples(grid_points * STEP)
    params = dataclasses.replace(PARAMS, **start)
    result = nufft_init.initialise(samples, params)
    for _ in range(4):
        params = dataclasses.replace(params, **{edge: result.omega})
        result = nufft_init.initialise(samples, params)
        if result.omega == getattr(params, edge):
            break
    assert result.omega == getattr(params, edge) and result.vibrating, result.reason


def least_squares_omega(samples, orders, omega_min, guess, width):
    """Return the omega near ``guess`` of least residual over tracks of harmonics ``orders`` of
    omega beside a slow drift (a line and cos, sin of pi j tau, pi j / T <= omega_min)."""
    from scipy.optimize import minimize_scalar

    def residual(omega):
        total = 0.0
        for k in np.unique(samples['id']):
            part = samples[samples['id'] == k]
            span = (part['t'][-1] - part['t'][0]) * 1e-9
            tau = (part['t'] - part['t'][0]) * 1e-9 / span
            j = np.arange(1, int(omega_min * span / math.pi) + 1)
            theta = omega * part['t'] * 1e-9
            design = np.hstack([np.ones((len(tau), 1)), tau[:, None],
                                np.cos(math.pi * np.outer(tau, j)),
                                np.sin(math.pi * np.outer(tau, j))]
                               + [np.stack([np.sin(n * theta), np.cos(n * theta)], axis=1)
                                  for n in orders])
            values = np.stack([part['x'], part['y']], axis=1)
            solution, *_ = np.linalg.lstsq(design, values, rcond=None)
            total += float(((values - design @ solution) ** 2).sum())
        return total

    found = minimize_scalar(residual, bounds=(guess - width, guess + width), method='bounded',
                            options={'xatol': 1e-9})
    return found.x


def test_the_start_is_the_least_squares_frequency_of_its_significant_orders():
    # a pure sine in noise: only order 1 is significant, noise orders do not move the fit
    samples = regular_samples(2 * math.pi * 47.0, noise=0.5, seed=4)
    result = nufft_init.initialise(samples, PARAMS)
    want = least_squares_omega(samples, [1], PARAMS.omega_min, result.omega, 0.5)
    assert result.vibrating and result.omega == pytest.approx(want, abs=5e-6)


def hidden_line_arrays(fundamental=20, line_value=5.0, power_value=3.0):
    """line and power from omega 0 up: a harmonic at 60, a weaker-looking line under it."""
    line, power = np.ones(100), np.full(100, 0.5)
    line[60], power[60] = 20.0, 2.0
    line[fundamental], power[fundamental] = line_value, power_value
    return line, power


@pytest.mark.parametrize('fundamental, line_value, power_value, first, orders, found', [
    (20, 5.0, 3.0, 12, 4, 20),          # 60 is its third harmonic
    (21, 5.0, 3.0, 12, 4, 21),          # within a grid step of 60 / 3
    (22, 5.0, 3.0, 12, 4, None),        # two steps off: no multiple
    (20, 3.9, 3.0, 12, 4, None),        # under half the peak ratio (8)
    (20, 5.0, 1.9, 12, 4, None),        # less power than the harmonic: the harmonic is real
    (20, 5.0, 3.0, 21, 4, None),        # under the band
    (20, 5.0, 3.0, 12, 2, None),        # order 3 not searched
    (30, 5.0, 3.0, 12, 2, 30),          # order 2
])
def test_a_hidden_fundamental_is_a_line_under_the_winner_with_more_power(
        fundamental, line_value, power_value, first, orders, found):
    line, power = hidden_line_arrays(fundamental, line_value, power_value)
    assert nufft_init._hidden_fundamental(60, line, power, first, orders, 8.0) == found


def test_the_lowest_hidden_fundamental_wins():
    # 15 and 20 both qualify under 60: 60 is the 4th harmonic of 15 (20 its 3rd)
    line, power = hidden_line_arrays()
    line[15], power[15] = 5.0, 3.0
    assert nufft_init._hidden_fundamental(60, line, power, 12, 4, 8.0) == 15


def drifting_samples(seed, walk_px, hz=20.0, third=0.8, seconds=0.25, tracks=6, rate=2000.0):
    """A fundamental with a strong third harmonic on trackers that random-walk (scene motion):
    the walk's power falls as 1 / f^2, so it hides the fundamental more than the harmonic."""
    rng = np.random.default_rng(seed)
    parts = []
    for k in range(tracks):
        count = int(seconds * rate)
        t_ns = 10**9 + np.sort(rng.uniform(0, seconds, count) * 1e9).astype(np.int64)
        t_s = (t_ns - 10**9) * 1e-9
        theta = 2 * math.pi * hz * t_s
        part = np.zeros(count, SAMPLE_DTYPE)
        part['id'], part['t'] = k, t_ns
        steps = np.sqrt(np.diff(t_s, prepend=0.0))
        for a, name in enumerate('xy'):
            walk = np.cumsum(rng.normal(0, walk_px, count) * steps)
            part[name] = (50 * k + np.sin(theta + a) + third * np.sin(3 * theta + 0.5) + walk
                          + rng.normal(0, 0.02, count))
        parts.append(part)
    samples = np.concatenate(parts)
    return samples[np.argsort(samples['t'], kind='stable')]


@pytest.mark.parametrize('seed', range(4))
@pytest.mark.parametrize('walk_px', [12.0, 16.0])
def test_slow_motion_that_hides_the_fundamental_never_gives_its_harmonic(seed, walk_px):
    # the fundamental's prominence falls under the peak ratio, its third harmonic's does not:
    # the start finds the fundamental or waits for a longer window
    result = nufft_init.initialise(drifting_samples(seed, walk_px), InitParams(min_samples=50),
                                   orders=3)
    if result.vibrating:
        assert result.omega / (2 * math.pi) == pytest.approx(20.0, abs=0.1)
    else:
        assert 'may be a harmonic' in result.reason


def test_a_fundamental_hidden_by_slow_motion_is_found():
    for seed, walk_px in ((1, 12.0), (3, 12.0), (1, 16.0)):
        result = nufft_init.initialise(drifting_samples(seed, walk_px),
                                       InitParams(min_samples=50), orders=3)
        assert result.vibrating
        assert result.omega / (2 * math.pi) == pytest.approx(20.0, abs=0.1)


@pytest.mark.parametrize('move, found', [
    (lambda line, power: line.__setitem__(20, 4.0), 20),         # exactly half the peak ratio
    (lambda line, power: power.__setitem__(20, 2.0), None),      # only as much power
    (lambda line, power: (line.__setitem__(20, 1.0), line.__setitem__(18, 5.0),
                          power.__setitem__(18, 3.0)), None),     # two steps under 60 / 3
])
def test_a_hidden_fundamental_at_the_edges_of_its_rule(move, found):
    line, power = hidden_line_arrays()
    move(line, power)
    assert nufft_init._hidden_fundamental(60, line, power, 12, 4, 8.0) == found


def test_orders_whose_subharmonic_lies_under_the_band_are_skipped():
    # 60 / 4 and 60 / 3 lie under the band's first index 25: order 2 is still tried
    line, power = hidden_line_arrays(fundamental=30)
    assert nufft_init._hidden_fundamental(60, line, power, 25, 4, 8.0) == 30
