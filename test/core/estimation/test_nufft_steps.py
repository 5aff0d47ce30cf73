"""The steps of the NUFFT start one by one, each against an oracle of its own."""

import dataclasses
import math

import numpy as np
import pytest
from naive import estimation as naive

from vibes_ros.core.estimation import nufft_init
from vibes_ros.core.params import InitParams
from vibes_ros.core.tracking.haste import SAMPLE_DTYPE

#: A ROS clock stamp (2025): times this large lose precision once they are added in floats.
EPOCH_NS = 1_750_000_000_000_000_000


def sine_track(omega, count=300, seconds=0.3, ident=0, t0_ns=5_000_000_000, seed=0,
               amplitude=(1.0, 0.5), second=(0.0, 0.0)):
    """Noise-free irregular samples of one track: a sine on x and y (and a second harmonic)."""
    rng = np.random.default_rng(seed)
    t_ns = t0_ns + np.sort(rng.uniform(0, seconds, count) * 1e9).astype(np.int64)
    theta = omega * (t_ns - t0_ns) * 1e-9
    track = np.zeros(count, SAMPLE_DTYPE)
    track['id'], track['t'] = ident, t_ns
    track['x'] = 10.0 + amplitude[0] * np.sin(theta + 0.3) + second[0] * np.sin(2 * theta)
    track['y'] = 20.0 + amplitude[1] * np.cos(theta - 0.2) + second[1] * np.cos(2 * theta)
    return track


def groups_of(*tracks):
    """Return the {id: samples} groups of tracks, as group_samples hands them on."""
    return {int(track['id'][0]): track for track in tracks}


def direct_power(groups, omegas, axis=None):
    """Return the summed |sum_j d_j exp(-i omega t_j)|^2 / M^2 of detrended x and y (direct)."""
    power = np.zeros((2, len(omegas)))
    for chosen in groups.values():
        values = naive.detrended(chosen['t'], chosen['x'], chosen['y'])
        t_s = (chosen['t'] - chosen['t'][0]) * 1e-9
        power += np.abs(np.exp(-1j * np.outer(omegas, t_s)) @ values.T).T ** 2 / len(t_s) ** 2
    return power.sum(axis=0) if axis is None else power[axis]


def vertex(omegas, values):
    """Return the abscissa of the parabola through three points (numpy's polynomial fit)."""
    a, b, _ = np.polyfit(omegas - omegas[1], values, 2)
    return omegas[1] - b / (2.0 * a)


def zoomed(groups, omega, step, multiples=(1,), axis=None):
    """Twin of the documented zoom: 3 passes of 9 points over +-1 step, each pass narrowing to
    one grid step, the parabola through the best point and its neighbours when inside."""
    for _ in range(3):
        grid = np.linspace(omega - step, omega + step, 9)
        power = sum(direct_power(groups, k * grid, axis) for k in multiples)
        best = int(np.argmax(power))
        omega, step = grid[best], grid[1] - grid[0]
        if 0 < best < 8:
            omega = vertex(grid[best - 1:best + 2], power[best - 1:best + 2])
    return omega


BIN = 2 * math.pi / 0.3             # the 2 pi / T grid step of a 0.3 s window


@pytest.mark.parametrize('offset', [0.3, 0.75, -0.75, 1.2, -1.2])
def test_the_zoom_is_three_passes_of_nine_points_and_a_parabola(offset):
    # no orders given: the fundamental alone; offsets of 0.75 steps put the first pass's best
    # point next to an end of the grid, of 1.2 steps outside it (no parabola at an end)
    omega = 2 * math.pi * 47.3
    groups = groups_of(sine_track(omega), sine_track(omega, ident=1, seed=1, amplitude=(0.4, 2)))
    t_mid = int(groups[0]['t'][150])
    start = omega + offset * BIN
    got = nufft_init.refine_peak(groups, start, BIN, t_mid)
    assert got == pytest.approx(zoomed(groups, start, BIN), abs=1e-7)


def test_the_zoom_finds_the_power_maximum_far_below_the_bin_width():
    omega = 2 * math.pi * 47.3
    groups = groups_of(sine_track(omega))
    top = nufft_init.refine_peak(groups, omega + 0.4 * BIN, BIN, int(groups[0]['t'][150]))
    # the power at the result is the maximum: a little off either side it is lower
    around = direct_power(groups, top + np.array([-1e-3, 0.0, 1e-3]))
    assert around[1] > max(around[0], around[2])


def test_the_zoom_of_a_harmonic_series_and_of_one_axis():
    omega = 2 * math.pi * 31.0
    # x carries the fundamental, y only the second harmonic
    groups = groups_of(sine_track(omega, amplitude=(1.0, 0.0), second=(0.0, 3.0)))
    t_mid = int(groups[0]['t'][150])
    for multiples, axis in [((1, 2), None), ((2,), 1), ((1,), 0)]:
        got = nufft_init.refine_peak(groups, omega + 0.3 * BIN, BIN, t_mid, multiples, axis)
        want = zoomed(groups, omega + 0.3 * BIN, BIN, multiples, axis)
        assert got == pytest.approx(want, abs=1e-7)


def drift_columns(t_ns, omega_min, at_ns=None):
    """Return 1, tau and cos, sin of pi j tau for j = 1..floor(omega_min T / pi), tau = 0..1."""
    t_ns = np.asarray(t_ns, np.int64)
    span_s = (int(t_ns[-1]) - int(t_ns[0])) * 1e-9
    at = t_ns if at_ns is None else np.array([at_ns], np.int64)
    tau = (at - int(t_ns[0])) * 1e-9 / span_s
    count = 0 if omega_min is None else math.floor(omega_min * span_s / math.pi)
    cosines = [np.cos(math.pi * j * tau) for j in range(1, count + 1)]
    sines = [np.sin(math.pi * j * tau) for j in range(1, count + 1)]
    return np.column_stack([np.ones(len(tau)), tau] + cosines + sines)


def least_squares_residual(groups, omega, orders, t_mid_ns, axis=None, omega_min=None):
    """Return the summed squares np.linalg.lstsq leaves of each track's harmonics and drift."""
    total = 0.0
    for chosen in groups.values():
        theta = omega * (chosen['t'] - t_mid_ns) * 1e-9
        harmonic = [f(k * theta) for k in orders for f in (np.sin, np.cos)]
        design = np.column_stack([drift_columns(chosen['t'], omega_min)] + harmonic)
        values = np.stack([chosen['x'], chosen['y']], axis=1)
        values = values if axis is None else values[:, [axis]]
        solution, *_ = np.linalg.lstsq(design, values, rcond=None)
        total += float(((values - design @ solution) ** 2).sum())
    return total


@pytest.mark.parametrize('omega_min', [None, 35.0])
def test_slow_motion_is_a_line_and_the_cosines_and_sines_slower_than_the_band(omega_min):
    # 0.3 s and 35 rad/s: cosines and sines of pi tau, 2 pi tau and 3 pi tau
    t_ns = sine_track(100.0, count=50)['t']
    np.testing.assert_allclose(nufft_init.slow_motion(t_ns, omega_min),
                               drift_columns(t_ns, omega_min), rtol=0, atol=1e-12)
    at_ns = int(t_ns[-1]) + 7_000_000        # a time past the samples (the fit's t_ref)
    np.testing.assert_allclose(nufft_init.slow_motion(t_ns, omega_min, at_ns),
                               drift_columns(t_ns, omega_min, at_ns), rtol=0, atol=1e-12)


@pytest.mark.parametrize('orders, axis, omega_min, t0_ns', [
    ((1,), None, None, 5_000_000_000),       # the sine alone: nothing left but rounding
    ((1,), 0, 35.0, 5_000_000_000),          # x alone, the second harmonic left over
    ((1,), 1, None, 5_000_000_000),
    ((2,), None, 35.0, 5_000_000_000),       # the second harmonic alone: the sine is left
    ((1, 2), None, None, EPOCH_NS),          # both orders at ROS clock stamps
])
def test_residual_is_what_least_squares_leaves(orders, axis, omega_min, t0_ns):
    omega = 2 * math.pi * 47.3
    second = (0.0, 0.0) if orders == (1,) and axis != 0 else (0.7, 0.5)
    groups = groups_of(sine_track(omega, t0_ns=t0_ns, second=second),
                       sine_track(omega, ident=1, seed=1, t0_ns=t0_ns, second=second))
    t_mid = int(groups[0]['t'][150])
    want = least_squares_residual(groups, omega, orders, t_mid, axis, omega_min)
    got = nufft_init.residual(groups, omega, orders, t_mid, axis, omega_min)
    assert got == pytest.approx(want, rel=1e-9, abs=1e-12)


def descended(groups, omega, step, t_mid_ns, orders, axis=None, omega_min=None):
    """Twin of the documented search: 6 passes of a parabola through the least-squares residual
    at omega and one step either side (moving at most a step, then a quarter of the step), or,
    where the residual does not curve upwards, a whole step downhill (down on a tie)."""
    for _ in range(6):
        points = omega + np.array([-step, 0.0, step])
        low, mid, high = [least_squares_residual(groups, w, orders, t_mid_ns, axis, omega_min)
                          for w in points]
        if low + high - 2.0 * mid <= 0.0:
            omega += step if high < low else -step
            continue
        omega = float(np.clip(vertex(points, [low, mid, high]), omega - step, omega + step))
        step /= 4.0
    return omega


@pytest.mark.parametrize('offset, step', [
    (0.05, 1.0),        # as the start calls it: from the zoom's result, a whole bin wide
    (0.13, 0.1),        # further than the steps add up to: each pass moves at most its step
    (1.0, 0.25),        # on the ridge a bin away: walks downhill into the line's dip
    (-1.0, 0.25),
])
def test_the_least_squares_search_is_six_passes_of_parabolas(offset, step):
    omega = 2 * math.pi * 47.3
    groups = groups_of(sine_track(omega), sine_track(omega, ident=1, seed=1, amplitude=(0.4, 2)))
    t_mid = int(groups[0]['t'][150])
    start = omega + offset * BIN
    got = nufft_init.refine_fit(groups, start, step * BIN, t_mid, (1,))
    assert got == pytest.approx(descended(groups, start, step * BIN, t_mid, (1,)), abs=1e-7)


def test_the_least_squares_search_ends_at_a_noise_free_line():
    omega = 2 * math.pi * 47.3
    # a small motion: a residual of order 1e-2 px^2 still curves upwards at the finest steps
    groups = groups_of(sine_track(omega, amplitude=(0.05, 0.02)))
    t_mid = int(groups[0]['t'][150])
    for axis in (None, 0):
        got = nufft_init.refine_fit(groups, omega + 0.05 * BIN, BIN, t_mid, (1,), axis)
        assert abs(got - omega) < 1e-6


def test_a_motionless_track_walks_without_curvature_and_stays_finite():
    # every residual is exactly zero: no parabola, one step down per pass
    track = sine_track(300.0, amplitude=(0.0, 0.0))
    track['x'], track['y'] = 0.0, 0.0
    groups = groups_of(track)
    t_mid = int(track['t'][150])
    got = nufft_init.refine_fit(groups, 300.0, 2.0, t_mid, (1,))
    assert math.isfinite(got)
    assert got == pytest.approx(descended(groups, 300.0, 2.0, t_mid, (1,)), abs=1e-9)


def test_a_series_scores_the_weighted_log_excess_of_each_order_above_the_peak_ratio():
    line = np.ones(100)
    # candidate 10: order 1 e^1, order 2 e^0.5 and order 3 (one step off 30) e^2 over the
    # ratio 2; order 4 exactly at the ratio counts nothing
    line[[10, 20, 31, 40]] = 2.0 * np.exp([1.0, 0.5, 2.0, 0.0])
    scores, significant = nufft_init.series_scores(line, np.array([10]), 4, 2.0)
    assert scores[0] == pytest.approx(1.0 + 0.84 * 0.5 + 0.84 ** 2 * 2.0, rel=1e-12)
    assert significant[0].tolist() == [True, True, True, False]


def test_a_series_scores_prominences_below_one_when_the_peak_ratio_is_below_one():
    line = np.full(100, 0.5)
    line[10] = 0.8
    scores, significant = nufft_init.series_scores(line, np.array([10]), 1, 0.6)
    assert scores[0] == pytest.approx(math.log(0.8 / 0.6), rel=1e-12)
    assert significant[0].tolist() == [True]


@pytest.mark.parametrize('order, reach', [(1, 1), (2, 2), (3, 2), (4, 3)])
def test_order_k_counts_the_strongest_line_within_half_k_plus_two_grid_steps(order, reach):
    # k times a grid estimate is off by up to k / 2 steps (and one more for the line's width)
    for offset in range(-reach - 2, reach + 3):
        line = np.ones(100)
        line[10 * order + offset] = 2.0 * math.e
        scores, significant = nufft_init.series_scores(line, np.array([10]), 4, 2.0)
        want = [k == order and abs(offset) <= reach for k in range(1, 5)]
        assert significant[0].tolist() == want, offset
        assert scores[0] == pytest.approx(0.84 ** (order - 1) if abs(offset) <= reach else 0.0)


def test_a_series_window_is_clipped_at_the_ends_of_the_spectrum():
    line = np.ones(100)
    line[[0, 99]] = 2.0 * math.e
    # candidate 1's fundamental window 0..2 holds the line at 0; 99's window 98..100 the line
    # at 99; order 3 of 33 (97..101) the line at 99; order 3 of 34 (100..104) lies beyond it
    _, significant = nufft_init.series_scores(line, np.array([1, 99, 33, 34]), 4, 2.0)
    assert significant[:, 0].tolist() == [True, True, False, False]
    assert significant[:, 2].tolist() == [False, False, True, False]


def drifting_groups(t0_ns):
    """Two tracks of a 47.3 Hz sine on a 40 px/s drift, over 0.3 s from ``t0_ns``."""
    tracks = [sine_track(2 * math.pi * 47.3, t0_ns=t0_ns),
              sine_track(2 * math.pi * 47.3, ident=1, seed=1, t0_ns=t0_ns + 1_000_000)]
    for track in tracks:
        track['x'] += 40.0 * (track['t'] - t0_ns) * 1e-9
    return groups_of(*tracks)


def direct_spectrum(groups, omegas, omega_min):
    """Return the summed |sum_j d_j exp(-i omega t_j)|^2 / M^2 of naive.detrended x and y."""
    want = np.zeros(len(omegas))
    for chosen in groups.values():
        values = naive.detrended(chosen['t'], chosen['x'], chosen['y'], omega_min)
        want += naive.direct_periodogram((chosen['t'] - chosen['t'][0]) * 1e-9, values, omegas)
    return want


@pytest.mark.parametrize('t0_ns', [5_000_000_000, EPOCH_NS])
@pytest.mark.parametrize('omega_top', [None, 450.0])
def test_the_periodogram_grid_runs_two_steps_past_the_top(t0_ns, omega_top):
    params = InitParams(omega_max=300.0, modes_per_bin=4)
    groups = drifting_groups(t0_ns)
    omegas, power = nufft_init.periodogram(groups, params, omega_top=omega_top)
    span_s = max(int(c['t'][-1]) for c in groups.values()) - min(
        int(c['t'][0]) for c in groups.values())
    step = 2 * math.pi / (span_s * 1e-9 * 4)
    # modes -(K + 1)..K of the 2 pi / (4 T) step, K two past the top
    top = math.ceil((omega_top or params.omega_max) / step) + 2
    np.testing.assert_allclose(omegas, step * np.arange(-top - 1, top + 1), rtol=1e-12)
    want = direct_spectrum(groups, omegas, params.omega_min)
    np.testing.assert_allclose(power, want, rtol=1e-6, atol=1e-9 * want.max())


@pytest.mark.parametrize('t0_ns', [5_000_000_000, EPOCH_NS])
def test_band_power_at_any_frequency_matches_direct_summation(t0_ns):
    groups = drifting_groups(t0_ns)
    omegas = np.array([40.0, 297.0, 297.19, 301.5, 900.0])
    t_mid = int(groups[0]['t'][150])
    for omega_min in (None, 30.0):
        want = direct_spectrum(groups, omegas, omega_min)
        got = nufft_init.band_power(groups, omegas, t_mid, omega_min=omega_min)
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12 * want.max())


@pytest.mark.parametrize('omega_min', [None, 30.0])
def test_detrending_at_ros_clock_stamps_keeps_full_precision(omega_min):
    track = drifting_groups(EPOCH_NS)[0]
    got = nufft_init.detrended(track, omega_min).real
    want = naive.detrended(track['t'], track['x'], track['y'], omega_min)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


def test_a_track_with_exactly_min_samples_is_kept_and_time_ordered():
    tracks = [sine_track(100.0, count=count, ident=ident, seed=ident)
              for ident, count in [(3, 20), (5, 19), (7, 40)]]
    samples = np.concatenate(tracks)[::-1]                 # newest first
    groups = nufft_init.group_samples(samples, 20)
    assert sorted(groups) == [3, 7]
    for track in tracks[::2]:
        np.testing.assert_array_equal(groups[int(track['id'][0])], track)


def test_prominence_is_over_the_running_median_eight_bins_either_side():
    rng = np.random.default_rng(4)
    spectra = rng.exponential(1.0, (3, 120))
    for modes_per_bin in (1, 2):
        half = 8 * modes_per_bin
        padded = np.pad(spectra, ((0, 0), (half, half)), mode='edge')
        windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1, axis=1)
        median = np.median(windows, axis=-1)
        prominent, background = nufft_init.prominence(spectra, modes_per_bin)
        np.testing.assert_allclose(background, median, rtol=1e-12)
        np.testing.assert_allclose(prominent, spectra / median, rtol=1e-12)


def test_a_result_is_frozen():
    result = nufft_init.InitResult(False, 0.0, 0, 0.0, np.zeros(0, np.int64), np.zeros((0, 6)))
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.omega = 1.0


def test_a_result_of_the_one_harmonic_model_needs_no_orders():
    block = np.array([[3.0, 4.0, 100.0, -1.0, 2.0, 50.0]])     # a_x b_x c_x a_y b_y c_y
    result = nufft_init.InitResult(True, 300.0, 0, 20.0, np.array([7]), block)
    assert result.orders == 1 and result.reason == '' and result.shares is None
    coefficients, rest = result.plane()
    np.testing.assert_array_equal(coefficients, [[[3.0, 4.0, -1.0, 2.0]]])
    np.testing.assert_array_equal(rest, [[100.0, 50.0]])
    np.testing.assert_allclose(result.amplitude_px, [5.0, math.sqrt(5.0)], rtol=1e-12)


@pytest.mark.parametrize('blocks', [
    [[-3.0, 4.0, -1.0, 2.0, 10.0, -1.0, -2.0, 0.5, 0.5, 20.0]],
    [[-3.0, 4.0, -1.0, 2.0, 10.0, -1.0, -2.0, 0.5, 0.5, 20.0],
     [0.0, -1.0, 0.0, 0.0, 12.0, 0.0, 0.0, 0.0, 0.0, 22.0]],
])
def test_the_motion_size_is_the_mean_over_tracks_of_all_orders_and_both_axes(blocks):
    blocks = np.array(blocks)
    result = nufft_init.InitResult(True, 300.0, 0, 20.0, np.arange(len(blocks)), blocks,
                                   orders=2)
    # every a_k, b_k of x (columns 0-3) and y (5-8); the rest positions (4, 9) are no motion
    sizes = np.sqrt((blocks[:, [0, 1, 2, 3, 5, 6, 7, 8]] ** 2).sum(axis=1))
    assert result.motion_px == pytest.approx(sizes.mean(), rel=1e-12)


def test_a_window_without_a_usable_track_reports_no_motion_and_no_scores():
    few = sine_track(300.0, count=30)
    result = nufft_init.initialise(few, InitParams(min_samples=50), reference_omega=300.0)
    assert not result.vibrating and 'samples' in result.reason
    assert result.reference_prominence == 0.0 and result.harmonic_score == 0.0
    assert result.motion_px == 0.0
    np.testing.assert_array_equal(result.amplitude_px, [0.0, 0.0])


def crowded_samples(unrelated_hz, seconds=2.0, rate=1000.0, seed=0):
    """A 20 Hz line of 0.6 px with harmonics 2-4 and unrelated lines of 2 px, on x (jittered).

    Lines 9 Hz (18 bins) apart: each one's running median is the noise, so every 2 px line
    stands out about twice as far as the fundamental.
    """
    rng = np.random.default_rng(seed)
    count = int(seconds * rate)
    t_s = (np.arange(count) + rng.uniform(0, 0.4, count)) / rate
    x = 0.6 * np.sin(2 * math.pi * 20.0 * t_s)
    for k in (2, 3, 4):
        x += 2.0 * np.sin(2 * math.pi * 20.0 * k * t_s + k)
    for j, hz in enumerate(unrelated_hz):
        x += 2.0 * np.sin(2 * math.pi * hz * t_s + 0.7 * j)
    samples = np.zeros(count, SAMPLE_DTYPE)
    samples['t'] = 1_000_000_000 + (t_s * 1e9).astype(np.int64)
    samples['x'] = 100.0 + x + rng.normal(0, 0.3, count)
    samples['y'] = 50.0 + rng.normal(0, 0.3, count)
    return samples


@pytest.mark.parametrize('unrelated, hz', [(12, 20.0), (13, 40.0)])
def test_only_the_sixteen_most_prominent_lines_are_candidate_fundamentals(unrelated, hz):
    # 3 harmonics and 12 unrelated lines stand out further than the fundamental: it is the
    # 16th line and wins; with a 13th it is the 17th, never scored, and its second harmonic wins
    lines_hz = [27.3, 34.9, 47.1, 52.9, 66.1, 73.1, 88.7, 97.3, 106.9, 115.2, 125.6, 135.9,
                148.3][:unrelated]
    result = nufft_init.initialise(crowded_samples(lines_hz), InitParams(omega_min=5.0))
    assert result.vibrating
    assert result.omega / (2 * math.pi) == pytest.approx(hz, abs=0.01)
