"""Entropy, variance and gradient of count frames: hand-computed values and the numpy oracle."""

import math

import numpy as np
import pytest
from naive import metrics as naive

from vibes_ros.core.metrics import (binary_entropy, count_variance, frame_statistics,
                                    mean_gradient_magnitude)


def test_entropy_of_a_quarter_occupied_binary_frame():
    counts = np.zeros((4, 4), dtype=np.int32)
    counts[0, :] = [1, 3, 1, 7]  # counts, not just ones: the binary frame is what counts
    # p = 1/4: H = -(1/4 log2 1/4 + 3/4 log2 3/4) = 2 - 3/4 log2 3
    assert binary_entropy(counts) == pytest.approx(2 - 0.75 * math.log2(3), abs=1e-12)


def test_entropy_is_one_bit_at_half_occupancy_and_zero_when_uniform():
    half = np.tile(np.array([[0, 5]]), (3, 4))
    assert binary_entropy(half) == pytest.approx(1.0, abs=1e-12)
    assert binary_entropy(np.zeros((5, 7), dtype=np.int32)) == 0.0
    assert binary_entropy(np.ones((5, 7), dtype=np.int32)) == 0.0


def test_variance_of_a_known_count_frame():
    # mean 3, squared deviations 9 + 1 + 1 + 9 = 20 over 4 pixels
    assert count_variance(np.array([[0, 2], [4, 6]])) == pytest.approx(5.0, abs=1e-12)


def test_gradient_of_a_known_count_frame():
    counts = np.array([[0, 1, 3],
                       [0, 0, 0],
                       [2, 2, 2]])
    # forward differences on the 2x2 pixels that have both: |(1,0)|, |(2,-1)|, |(0,2)|, |(0,2)|
    expected = (1 + math.sqrt(5) + 2 + 2) / 4
    assert mean_gradient_magnitude(counts) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize('shape', [(1, 1), (1, 9), (7, 1), (2, 2), (72, 128)])
def test_statistics_match_the_oracle_on_random_frames(shape):
    rng = np.random.default_rng(sum(shape))
    counts = rng.poisson(0.7, size=shape).astype(np.int32)
    stats = frame_statistics(counts)
    assert stats.entropy == pytest.approx(naive.binary_entropy(counts), abs=1e-12)
    assert stats.variance == pytest.approx(naive.count_variance(counts), rel=1e-12, abs=1e-12)
    if min(shape) > 1:
        assert stats.gradient == pytest.approx(naive.mean_gradient_magnitude(counts), rel=1e-9)
    else:
        assert stats.gradient == 0.0


def test_sharper_frame_has_higher_variance_and_gradient():
    sharp = np.zeros((20, 20), dtype=np.int32)
    sharp[:, 10] = 8
    blurred = np.zeros((20, 20), dtype=np.int32)
    blurred[:, 8:12] = 2  # the same 160 events spread over four columns
    assert count_variance(sharp) > count_variance(blurred)
    assert mean_gradient_magnitude(sharp) > mean_gradient_magnitude(blurred)


@pytest.mark.parametrize('bad', [np.zeros((0, 4)), np.zeros(5), np.zeros((2, 2, 2))])
def test_bad_frames_are_rejected(bad):
    with pytest.raises(ValueError, match='count frame'):
        frame_statistics(bad)
