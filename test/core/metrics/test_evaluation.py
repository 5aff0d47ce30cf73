"""All metrics over a stream: chunking, window counts, the oracles, and S-EV < VibES."""

import numpy as np
import pytest
from naive import metrics as naive

from vibes_ros.core.events import make_events
from vibes_ros.core.metrics import (METRIC_NAMES, MetricsConfig, StreamEvaluator,
                                    evaluate_events)
from vibes_ros.core.simulation import SimulationConfig, simulate

MS = 1_000_000
#: Sensor of the synthetic stream: 2 x 2 NIQE blocks.
WIDTH, HEIGHT = 200, 196


def vibrating_bars(width=WIDTH, height=HEIGHT, seconds=0.12, amplitude_px=2.0, seed=0):
    """Events of vertical bar edges every 16 px shaking sinusoidally at 50 Hz, plus noise."""
    rng = np.random.default_rng(seed)
    parts = []
    for step in range(int(seconds * 1e4)):
        t_ns = step * 100_000
        shift = int(round(amplitude_px * np.sin(2 * np.pi * 50 * t_ns * 1e-9)))
        columns = np.arange(8, width - 8, 16) + shift
        rows = rng.integers(0, height, size=(columns.size, 4))
        x = np.repeat(columns, 4)
        parts.append(make_events(x, rows.ravel(), rng.integers(0, 2, x.size), t_ns))
    noise = 300
    parts.append(make_events(rng.integers(0, width, noise), rng.integers(0, height, noise), 1,
                             rng.integers(0, int(seconds * 1e9), noise)))
    events = np.concatenate(parts)
    return events[np.argsort(events['t'], kind='stable')]


def test_window_counts_and_frame_metrics_match_the_oracles():
    events = vibrating_bars()
    series = evaluate_events(events, WIDTH, HEIGHT)
    t0 = int(events['t'][0])
    frames = naive.count_frames(events, WIDTH, HEIGHT, 10 * MS, t0)
    assert series.values['entropy'].size == frames.shape[0] == 11
    np.testing.assert_allclose(series.values['entropy'],
                               [naive.binary_entropy(frame) for frame in frames], atol=1e-12)
    np.testing.assert_allclose(series.values['variance'],
                               [naive.count_variance(frame) for frame in frames], rtol=1e-12)
    np.testing.assert_allclose(series.values['gradient'],
                               [naive.mean_gradient_magnitude(frame) for frame in frames],
                               rtol=1e-9)
    assert series.values['components'].size == 3  # 33 ms windows in 120 ms
    assert series.values['niqe'].size == 11  # snapshots at 10, 20, ... 110 ms
    assert np.isfinite(series.values['niqe']).all()
    mean, std = series.summary()['variance']
    assert mean == pytest.approx(series.values['variance'].mean())
    assert std == pytest.approx(series.values['variance'].std())


def test_streaming_in_chunks_equals_one_pass():
    events = vibrating_bars(seconds=0.08)
    whole = evaluate_events(events, WIDTH, HEIGHT)
    evaluator = StreamEvaluator(WIDTH, HEIGHT)
    for chunk in np.array_split(events, 23):
        evaluator.add(chunk)
    chunked = evaluator.series()
    for name in METRIC_NAMES:
        np.testing.assert_array_equal(chunked.times_ns[name], whole.times_ns[name])
        np.testing.assert_allclose(chunked.values[name], whole.values[name], rtol=1e-12)
    assert evaluator.unsorted_chunks == 0


def test_unsorted_chunks_are_sorted_and_counted():
    events = vibrating_bars(seconds=0.03)
    evaluator = StreamEvaluator(WIDTH, HEIGHT, MetricsConfig(compute_niqe=False))
    evaluator.add(events[::-1].copy())
    assert evaluator.unsorted_chunks == 1
    reference = evaluate_events(events, WIDTH, HEIGHT, MetricsConfig(compute_niqe=False))
    np.testing.assert_allclose(evaluator.series().values['entropy'],
                               reference.values['entropy'])


def test_small_sensor_has_no_niqe_and_summary_is_nan():
    events = vibrating_bars(width=64, height=48, seconds=0.03)
    summary = evaluate_events(events, 64, 48).summary()
    assert np.isnan(summary['niqe']).all()
    assert np.isfinite(summary['entropy']).all()


@pytest.mark.slow
def test_static_scene_orders_sev_below_vibes():
    """Check that VibES (the vibrating recording, true motion removed) beats S-EV."""
    def summary(recording):
        config = SimulationConfig(scene='checkerboard', recording=recording, seconds=0.08,
                                  width=256, height=160, seed=1, scene_motion='static',
                                  amplitude_px=(3.0, 2.5), threads=1)
        return evaluate_events(simulate(config).events, 256, 160).summary()

    sev, vev, vibes = summary('sev'), summary('vev'), summary('oracle')
    assert vibes['entropy'][0] > sev['entropy'][0]
    assert vibes['contour_length'][0] > sev['contour_length'][0]
    assert vibes['niqe'][0] < sev['niqe'][0]
    for name in ('variance', 'gradient'):
        assert vibes[name][0] > vev[name][0] > sev[name][0]


def test_figure_samples_hold_a_frame_the_slice_column_and_reconstructions():
    events = vibrating_bars(seconds=0.12)
    evaluator = StreamEvaluator(WIDTH, HEIGHT, figure_frame_t_s=0.05, slice_column=24)
    evaluator.add(events)
    evaluator.series()
    samples = evaluator.samples
    assert samples.counts_t_ns == 50 * MS and samples.counts.shape == (HEIGHT, WIDTH)
    y, t_ns, p = samples.slice_events()
    column = events[events['x'] == 24]
    assert column.size > 100  # the bar edge at x = 24 passes this column
    np.testing.assert_array_equal(t_ns, column['t'])
    np.testing.assert_array_equal(y, column['y'])
    assert [t for t, _ in samples.reconstructions] == [100 * MS]
