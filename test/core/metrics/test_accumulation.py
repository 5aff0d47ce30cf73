"""Count frames over windows: hand-made streams, chunked streaming and the np.add.at oracle."""

import numpy as np
import pytest
from naive import metrics as naive

from vibes_ros.core.events import empty_events, make_events
from vibes_ros.core.metrics import (EventsOutsideSensorError, WindowAccumulator,
                                    accumulate_counts, count_frames)

MS = 1_000_000


def random_events(count, width, height, seconds, seed):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.integers(0, int(seconds * 1e9), count))
    return make_events(rng.integers(0, width, count), rng.integers(0, height, count),
                       rng.integers(0, 2, count), t)


def test_counts_of_a_known_stream():
    events = make_events([0, 1, 1, 3], [0, 2, 2, 1], [1, 0, 1, 1], [0, 1, 2, 3])
    counts = accumulate_counts(events, 4, 3)
    expected = np.zeros((3, 4), dtype=np.int32)
    expected[0, 0], expected[2, 1], expected[1, 3] = 1, 2, 1
    np.testing.assert_array_equal(counts, expected)


def test_windows_split_at_boundaries_and_keep_empty_windows():
    t = np.array([0, 5, 10, 15, 45, 52]) * MS
    events = make_events(np.arange(6), 0, 1, t)
    starts, frames = count_frames(events, 8, 1, 10 * MS)
    np.testing.assert_array_equal(starts, np.array([0, 10, 20, 30, 40]) * MS)
    np.testing.assert_array_equal(frames.sum(axis=(1, 2)), [2, 2, 0, 0, 1])
    np.testing.assert_array_equal(frames[4, 0], [0, 0, 0, 0, 1, 0, 0, 0])


def test_streaming_in_chunks_equals_one_pass_and_the_oracle():
    events = random_events(20000, 64, 48, 0.25, seed=1)
    starts, frames = count_frames(events, 64, 48, 10 * MS, t_start_ns=0)
    np.testing.assert_array_equal(frames, naive.count_frames(events, 64, 48, 10 * MS, 0))
    accumulator = WindowAccumulator(64, 48, 10 * MS, t_start_ns=0)
    streamed = []
    for chunk in np.array_split(events, 37):
        streamed.extend(accumulator.add(chunk))
    assert [start for start, _ in streamed] == list(starts)
    np.testing.assert_array_equal(np.array([counts for _, counts in streamed]), frames)
    assert accumulator.late_events == 0


def test_overlapping_chunks_are_counted_late_not_lost():
    accumulator = WindowAccumulator(4, 1, 10 * MS)
    accumulator.add(make_events([0, 1], 0, 1, [0, 12 * MS]))
    completed = accumulator.add(make_events([2, 3], 0, 1, [9 * MS, 25 * MS]))
    assert accumulator.late_events == 1
    assert [counts.sum() for _, counts in completed] == [2]  # the window [10, 20) ms


def test_empty_and_single_event_inputs():
    assert count_frames(empty_events(), 4, 4, MS)[1].shape == (0, 4, 4)
    starts, frames = count_frames(make_events(1, 1, 1, 7), 4, 4, MS)
    assert frames.shape == (0, 4, 4)  # its window never closes


def test_events_outside_the_sensor_are_an_error():
    events = make_events([1, 9], [0, 0], 1, [0, 1])
    with pytest.raises(EventsOutsideSensorError, match='1 events lie outside the 4x4 sensor'):
        accumulate_counts(events, 4, 4)
    with pytest.raises(TypeError, match='EVENT_DTYPE'):
        accumulate_counts(np.zeros(3), 4, 4)
    with pytest.raises(ValueError, match='window must be positive'):
        WindowAccumulator(4, 4, 0)


def test_running_count_variance_is_the_variance_of_each_frame():
    from vibes_ros.core.metrics.accumulation import RunningCountVariance
    rng = np.random.default_rng(4)
    running = RunningCountVariance(40, 30)
    for count in (0, 1, 500, 5000):
        events = make_events(rng.integers(0, 44, count), rng.integers(0, 33, count),
                             np.zeros(count), np.zeros(count))
        running.add(events[:count // 2])
        running.add(events[count // 2:])
        inside = events[(events['x'] < 40) & (events['y'] < 30)]
        frame = np.zeros((30, 40))
        np.add.at(frame, (inside['y'].astype(int), inside['x'].astype(int)), 1)
        assert running.take() == pytest.approx(frame.var(), abs=1e-12)


def test_running_count_variance_survives_its_generations_and_caps_a_pixels_count():
    from vibes_ros.core.metrics.accumulation import (
        _GENERATIONS, COUNT_LIMIT, RunningCountVariance)
    rng = np.random.default_rng(5)
    running = RunningCountVariance(8, 6)
    events = make_events(rng.integers(0, 8, 200), rng.integers(0, 6, 200), np.zeros(200),
                         np.zeros(200))
    frame = np.zeros((6, 8))
    np.add.at(frame, (events['y'].astype(int), events['x'].astype(int)), 1)
    # the frame is cleared as its stamps run out: every generation reads only its own events
    for _ in range(_GENERATIONS + 3):
        running.add(events)
        assert running.take() == pytest.approx(frame.var(), abs=1e-12)
    assert running.take() == 0.0
    # more events than a pixel counts: it holds COUNT_LIMIT until the next take
    flood = make_events(np.zeros(COUNT_LIMIT + 10), np.zeros(COUNT_LIMIT + 10),
                        np.zeros(COUNT_LIMIT + 10), np.zeros(COUNT_LIMIT + 10))
    running.add(flood)
    capped = np.zeros(48)
    capped[0] = COUNT_LIMIT
    assert running.take() == pytest.approx(capped.var(), rel=1e-12)
