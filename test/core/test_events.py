"""The event model's helpers: the time-order check and the boxes against numpy, the buffer."""

import numpy as np
import pytest

from vibes_ros.core.events import (
    EVENT_DTYPE, event_buffer, EventsByBox, first_backwards, join_events, make_events)


def numpy_first_backwards(t):
    backwards = np.flatnonzero(np.diff(t) < 0)
    return int(backwards[0]) + 1 if backwards.size else -1


@pytest.mark.parametrize('seed', range(4))
def test_first_backwards_matches_numpy_on_a_strided_time_field(seed):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.integers(0, 10_000, 500))
    if seed:
        # one or more late events: the first one counts
        for index in rng.choice(np.arange(1, 500), seed, replace=False):
            t[index] = t[index - 1] - 1
    events = make_events(np.zeros(500), np.zeros(500), 1, t)
    assert first_backwards(events['t']) == numpy_first_backwards(events['t'])
    assert (first_backwards(events['t']) >= 0) == (seed > 0)


def test_first_backwards_of_short_and_tied_times():
    assert first_backwards(np.zeros(0, np.int64)) == -1
    assert first_backwards(np.array([7], np.int64)) == -1
    assert first_backwards(np.array([3, 3, 3], np.int64)) == -1
    assert first_backwards(np.array([3, 4, 2, 1], np.int64)) == 2


def test_event_buffer_is_kept_while_large_enough_and_grows_otherwise():
    buffer = event_buffer(10)
    assert buffer.dtype == EVENT_DTYPE and len(buffer) == 20
    assert event_buffer(20, buffer) is buffer
    grown = event_buffer(21, buffer)
    assert grown is not buffer and len(grown) == 42
    assert len(event_buffer(5, np.zeros(100, np.int64))) == 10


def test_join_events_equals_concatenation_with_padding_zeroed():
    rng = np.random.default_rng(4)
    chunks = []
    for size in (3, 0, 5):
        chunk = np.empty(size, EVENT_DTYPE)
        chunk.view(np.uint8)[:] = rng.integers(0, 256, chunk.nbytes)   # garbage padding too
        chunks.append(chunk)
    joined = join_events(chunks)
    assert joined.dtype == EVENT_DTYPE and joined.size == 8
    for name in EVENT_DTYPE.names:
        np.testing.assert_array_equal(joined[name], np.concatenate([c[name] for c in chunks]))
    assert not joined.view(np.uint8).reshape(8, 16)[:, 5:8].any()
    assert join_events([]).size == 0


def numpy_inside(events, x0, y0, x1, y1):
    return events[(events['x'] >= x0) & (events['x'] < x1)
                  & (events['y'] >= y0) & (events['y'] < y1)]


@pytest.mark.parametrize('box', [(10, 20, 50, 45), (0, 0, 64, 48), (-5, -5, 3, 2),
                                 (30, 30, 30, 40), (60, 40, 200, 200), (70, 0, 80, 48)])
def test_events_in_a_box_are_numpys_in_their_order(box):
    rng = np.random.default_rng(5)
    events = make_events(rng.integers(0, 64, 3000), rng.integers(0, 48, 3000),
                         rng.integers(0, 2, 3000), np.sort(rng.integers(0, 10**6, 3000)))
    boxes = EventsByBox(events)
    for _ in range(2):
        inside = boxes.inside(*box)
        np.testing.assert_array_equal(inside, numpy_inside(events, *box))
    # a copy: moving it into the box's coordinates leaves the events as they were
    inside['x'] -= 1
    np.testing.assert_array_equal(boxes.inside(*box), numpy_inside(events, *box))
    assert EventsByBox(events[:0]).inside(*box).size == 0
