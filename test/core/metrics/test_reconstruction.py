"""High-pass filter reconstruction: a hand-computed pixel, the Python oracle, grey mapping."""

import math

import numpy as np
import pytest
from naive import metrics as naive

from vibes_ros.core.events import make_events
from vibes_ros.core.metrics import HighPassReconstructor, reconstruct
from vibes_ros.core.metrics.reconstruction import log_to_grey

SECOND = 1_000_000_000


def test_one_pixel_decays_between_events():
    # cut-off 1 / (2 pi) Hz: alpha = 1 per second
    cutoff = 1 / (2 * math.pi)
    events = make_events([1, 1, 0], [0, 0, 0], [1, 1, 0], [0, SECOND, SECOND])
    images = reconstruct(events, 2, 1, [SECOND + 1, 2 * SECOND], contrast=0.5, cutoff_hz=cutoff)
    first = 0.5 * math.exp(-1) + 0.5
    assert images[0, 0, 1] == pytest.approx(first, rel=1e-6)
    assert images[0, 0, 0] == pytest.approx(-0.5, rel=1e-6)
    assert images[1, 0, 1] == pytest.approx(first * math.exp(-1), rel=1e-9)


def test_reconstruction_matches_the_python_oracle():
    rng = np.random.default_rng(3)
    count = 3000
    events = make_events(rng.integers(0, 12, count), rng.integers(0, 9, count),
                         rng.integers(0, 2, count), np.sort(rng.integers(0, SECOND // 5, count)))
    times = np.linspace(SECOND // 50, SECOND // 5, 7).astype(np.int64)
    ours = reconstruct(events, 12, 9, times, contrast=0.15, cutoff_hz=5.0)
    oracle = naive.high_pass_images(events, 12, 9, times, contrast=0.15, cutoff_hz=5.0)
    np.testing.assert_allclose(ours, oracle, rtol=1e-9, atol=1e-12)


def test_streaming_equals_one_pass():
    events = make_events([0, 1, 0, 1], 0, [1, 0, 0, 1], [0, 10, 20, 30])
    whole = HighPassReconstructor(2, 1, cutoff_hz=2.0)
    whole.integrate(events)
    parts = HighPassReconstructor(2, 1, cutoff_hz=2.0)
    parts.integrate(events[:1])
    parts.integrate(events[1:])
    np.testing.assert_array_equal(whole.log_image(40), parts.log_image(40))


def test_grey_mapping_and_bad_input():
    np.testing.assert_array_equal(log_to_grey(np.array([-2.0, -1.0, 0.0, 1.0, 2.0])),
                                  [0, 0, 128, 255, 255])
    reconstructor = HighPassReconstructor(4, 4)
    with pytest.raises(ValueError, match='outside the 4x4 sensor'):
        reconstructor.integrate(make_events(4, 0, 1, 0))
    with pytest.raises(ValueError, match='contrast > 0'):
        HighPassReconstructor(4, 4, contrast=0)
    with pytest.raises(ValueError, match='ascending'):
        reconstruct(make_events(0, 0, 1, 0), 4, 4, [5, 1])


def test_grey_image_equals_the_mapped_log_image():
    rng = np.random.default_rng(8)
    count = 4000
    events = make_events(rng.integers(0, 30, count), rng.integers(0, 20, count),
                         rng.integers(0, 2, count), np.sort(rng.integers(0, SECOND, count)))
    reconstructor = HighPassReconstructor(30, 20, contrast=0.3, cutoff_hz=0.5)
    reconstructor.integrate(events)
    for log_range in (0.5, 1.0, 3.0):
        expected = log_to_grey(reconstructor.log_image(SECOND + 7), log_range)
        grey = reconstructor.grey_image(SECOND + 7, log_range)
        assert grey.dtype == np.uint8
        # fastmath may round a value on a half-grey boundary the other way
        assert np.abs(grey.astype(int) - expected).max() <= 1
        assert (grey == expected).mean() > 0.99
