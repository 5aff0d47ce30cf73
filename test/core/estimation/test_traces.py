"""Reading trace files and fitting them (estimation/traces.py), against values written out."""

import dataclasses
import math

import numpy as np
import pytest

from vibes_ros.core.estimation import nufft_init, traces
from vibes_ros.core.params import default_config_path, load_params
from vibes_ros.core.tracking.haste import SAMPLE_DTYPE

INIT = load_params(default_config_path()).init


def write(path, text):
    path.write_text(text)
    return path


def test_blank_and_comment_lines_are_skipped_and_times_are_exact_nanoseconds(tmp_path):
    csv = write(tmp_path / 't.csv', '# a tracker\'s output\nt,x,y\n\n2.5,10,20\n\n'
                '# more\n3.000000001,11,21\n')
    samples = traces.load_traces([csv])
    assert samples['t'].tolist() == [2_500_000_000, 3_000_000_001]
    assert samples['x'].tolist() == [10.0, 11.0] and samples['y'].tolist() == [20.0, 21.0]
    # no id column: one track, id 0
    assert samples['id'].tolist() == [0, 0]
    x = write(tmp_path / 'x.txt', '5.0,1.25\n6.0,1.5\n')
    y = write(tmp_path / 'y.txt', '7.0,1.25\n8.0,1.5\n')
    pair = traces.load_traces([x, y])
    assert pair['t'].tolist() == [1_250_000_000, 1_500_000_000]
    assert pair['x'].tolist() == [5.0, 6.0] and pair['y'].tolist() == [7.0, 8.0]


def test_a_header_of_exactly_t_x_y_in_any_order_names_the_columns(tmp_path):
    csv = write(tmp_path / 't.csv', 'Y,T,X\n20,1.0,10\n')
    samples = traces.load_traces([csv])
    assert (samples['t'][0], samples['x'][0], samples['y'][0]) == (1_000_000_000, 10.0, 20.0)


@pytest.mark.parametrize('text, message', [
    ('t,x,y\n', 'holds no samples'),
    ('# only a comment\n\n', 'holds no samples'),
    ('0.1,2,3\n0.2,4\n', 'the same number of values'),
    ('a,b,c\n0.1,2,3\n', 'columns must be t, x, y'),
    ('t,x\n0.1,2\n', 'columns must be t, x, y'),
    ('t,x,y,id,z\n0.1,2,3,0,1\n', 'columns must be t, x, y'),
    ('t,x,y,y\n0.1,2,3,4\n', 'columns must be t, x, y'),
    ('t,x,y\n0.1,nan,3\n', 'not finite'),
])
def test_bad_csv_files_are_clear_errors_naming_the_file(tmp_path, text, message):
    csv = write(tmp_path / 'bad.csv', text)
    with pytest.raises(traces.TraceError, match=message) as caught:
        traces.load_traces([csv])
    assert str(csv) in str(caught.value)


def test_bad_trace_pairs_are_clear_errors_naming_both_files(tmp_path):
    x = write(tmp_path / 'x.txt', '1.0,0.001\n2.0,0.002\n')
    wide = write(tmp_path / 'wide.txt', '1.0,0.001,5\n2.0,0.002,5\n')
    for pair in ([x, wide], [wide, x]):
        with pytest.raises(traces.TraceError, match='"position,time_s" lines'):
            traces.load_traces(pair)
    late = write(tmp_path / 'late.txt', '1.0,0.001\n2.0,0.002002\n')
    with pytest.raises(traces.TraceError, match='share their times') as caught:
        traces.load_traces([x, late])
    assert str(caught.value).startswith(f'{x} and {late}')
    close = write(tmp_path / 'close.txt', '1.0,0.001\n2.0,0.0020005\n')
    assert len(traces.load_traces([x, close])) == 2
    with pytest.raises(traces.TraceError, match='not 3 files'):
        traces.load_traces([x, x, x])


def harmonic_samples(hz, orders, tracks=((0, 800, 0.0),), seed=0, rate=1000.0):
    """Return samples of tracks (id, count, t0_s) moving with x = sum a_k sin(k theta)."""
    rng = np.random.default_rng(seed)
    parts = []
    for track, count, t0 in tracks:
        part = np.zeros(count, SAMPLE_DTYPE)
        t = t0 + (np.arange(count) + rng.uniform(0.0, 0.3, count)) / rate
        theta = 2 * math.pi * hz * t
        part['id'], part['t'] = track, np.round(t * 1e9)
        part['x'] = 50.0 + sum(a * np.sin((k + 1) * theta) for k, a in enumerate(orders))
        part['y'] = 60.0 + 2.0 * np.cos(theta) + 0.5 * track
        part['x'] += rng.normal(0.0, 0.02, count)
        part['y'] += rng.normal(0.0, 0.02, count)
        parts.append(part)
    samples = np.concatenate(parts)
    return samples[np.argsort(samples['t'], kind='stable')]


def test_the_chosen_orders_stop_at_max_orders_and_reach_its_last():
    omega = 2 * math.pi * 21.0
    strong_high = harmonic_samples(21.0, [3.0, 0, 0, 0, 0, 0, 0, 1.0, 1.0])
    groups = {0: strong_high}
    assert traces.MAX_ORDERS == 8
    assert traces.choose_orders(groups, omega, 0, INIT.omega_min) == 8
    assert traces.choose_orders(groups, omega, 0, INIT.omega_min, max_orders=9) == 9
    # a pure sine: no order beyond the first takes 5 % off
    pure = harmonic_samples(21.0, [3.0])
    assert traces.choose_orders({0: pure}, omega, 0, INIT.omega_min) == 1


def test_a_fit_reports_phases_at_its_first_sample_and_pools_residuals_by_samples():
    # three tracks: 600, 200 and exactly 16 samples (the fewest a track may have)
    tracks = ((0, 600, 0.0), (1, 200, 0.1), (2, 16, 0.2))
    samples = harmonic_samples(37.0, [1.5, 0.4], tracks=tracks)
    samples['x'][samples['id'] == 1] += np.random.default_rng(5).normal(0.0, 0.3, 200)
    fit = traces.fit_traces(samples, INIT)
    assert fit.vibrating and [track.id for track in fit.tracks] == [0, 1, 2]
    assert fit.t_ref_ns == samples['t'][0]
    summary = traces.summary(fit)
    assert summary['t_ref_s'] == pytest.approx(samples['t'][0] * 1e-9, abs=1e-12)
    # x = 1.5 sin(theta): phase omega t_ref; y = 2 cos(theta): a quarter turn more
    at_ref = 2 * math.pi * 37.0 * samples['t'][0] * 1e-9
    wrapped = [math.remainder(at_ref + turn, 2 * math.pi) for turn in (0.0, math.pi / 2)]
    np.testing.assert_allclose(summary['phase_rad'], wrapped, atol=0.05)
    np.testing.assert_allclose(summary['amplitude_px'], [1.5, 2.0], atol=0.03)
    counts = np.array([600, 200, 16])[:, None]
    for pooled, per_track in (('residual_px', 'residual_px'),
                              ('sine_residual_px', 'sine_residual_px')):
        squares = np.array([getattr(track, per_track) for track in fit.tracks]) ** 2
        np.testing.assert_allclose(getattr(fit, pooled),
                                   np.sqrt((squares * counts).sum(axis=0) / counts.sum()),
                                   rtol=1e-12)
    # the noisy track leaves more than the others on x
    assert fit.tracks[1].residual_px[0] > 5 * fit.tracks[0].residual_px[0]
    assert summary['omega_rad_s'] == fit.omega == pytest.approx(2 * math.pi * 37.0, rel=1e-4)
    assert summary['frequency_hz'] == pytest.approx(fit.omega / (2 * math.pi), rel=1e-15)
    # orders from 2: x's second harmonic 0.4 sin(2 theta), at phase 2 omega t_ref
    assert [h['order'] for h in summary['harmonics']] == list(range(2, summary['orders'] + 1))
    np.testing.assert_allclose(summary['harmonics'][0]['amplitude_px'], [0.4, 0.0], atol=0.03)
    assert summary['harmonics'][0]['phase_rad'][0] == pytest.approx(
        math.remainder(2 * at_ref, 2 * math.pi), abs=0.1)
    # the strongest line here is the fundamental; one sine there leaves what the tracks'
    # one-sine fits leave, pooled by samples
    assert fit.strongest_omega == pytest.approx(fit.omega, rel=1e-4)
    left = [np.square(nufft_init.fit_track(samples[samples['id'] == k], fit.strongest_omega,
                                           0.0, fit.t_ref_ns, 1, INIT.omega_min)[1]).sum(axis=0)
            for k in range(3)]
    np.testing.assert_allclose(fit.strongest_residual_px, np.sqrt(np.sum(left, axis=0) / 816),
                               rtol=1e-9)
    assert summary['strongest_sine']['residual_px'] == list(fit.strongest_residual_px)


def test_a_fit_of_nothing_or_of_no_motion_reports_one_order_and_no_line():
    empty = traces.fit_traces(np.zeros(0, SAMPLE_DTYPE), INIT)
    assert not empty.vibrating and empty.reason
    assert (empty.t_ref_ns, empty.strongest_omega, empty.samples) == (0, 0.0, 0)
    assert empty.plane.shape == (1, 4) and empty.tracks == ()
    still = harmonic_samples(37.0, [0.0])
    still['y'] = 60.0 + np.random.default_rng(1).normal(0.0, 0.02, len(still))
    flat = traces.fit_traces(still, INIT)
    assert not flat.vibrating and flat.plane.shape == (1, 4)
    summary = traces.summary(flat)
    assert summary['orders'] == 1 and summary['reason'] == flat.reason
    assert [summary[key] for key in ('frequency_hz', 'omega_rad_s', 'amplitude_px',
                                     'phase_rad')] == [None] * 4
    assert summary['harmonics'] == [] and summary['tracks'] == []


def test_fits_are_frozen_values():
    fit = traces.fit_traces(harmonic_samples(37.0, [1.5]), INIT)
    with pytest.raises(dataclasses.FrozenInstanceError):
        fit.omega = 0.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        fit.tracks[0].id = 5
