"""Information and sharpness of accumulated event frames, as defined in the paper's supplement.

* Shannon entropy of the binary frame (pixel with at least one event or not), its pixels
  treated as draws of one Bernoulli variable: ``H = -p log2 p - (1 - p) log2 (1 - p)`` with
  ``p`` the fraction of pixels with events; 0 for an empty or a full frame. Higher is richer.
* Variance of the per-pixel event counts, ``1/N sum (h_ij - mean)^2`` (population variance);
  high for events aligned on sharp edges (Gallego et al., CVPR 2018).
* Mean gradient magnitude with forward differences ``G_x = [-1 1] * X``,
  ``G_y = [1 -1]^T * X``, ``M = sqrt(G_x^2 + G_y^2)``, averaged over the ``(H-1) x (W-1)``
  pixels where both differences exist.

The three come from one pass over the frame (:func:`frame_statistics`).
"""

import math
from typing import NamedTuple

import numpy as np

from vibes_ros.core.numba_config import kernel


class FrameStatistics(NamedTuple):
    """Entropy (bits) of the binary frame, count variance and mean gradient magnitude."""

    entropy: float
    variance: float
    gradient: float


@kernel(fast=True)
def _frame_sums_kernel(counts):
    height, width = counts.shape
    occupied = 0
    total = 0.0
    total_square = 0.0
    gradient_sum = 0.0
    for row in range(height):
        for column in range(width):
            value = float(counts[row, column])
            occupied += value > 0
            total += value
            total_square += value * value
            if row + 1 < height and column + 1 < width:
                dx = float(counts[row, column + 1]) - value
                dy = float(counts[row + 1, column]) - value
                gradient_sum += math.sqrt(dx * dx + dy * dy)
    return occupied, total, total_square, gradient_sum


def binary_entropy_bits(fraction):
    """Return the entropy in bits of a Bernoulli variable with probability ``fraction``."""
    if fraction <= 0.0 or fraction >= 1.0:
        return 0.0
    return -(fraction * math.log2(fraction) + (1.0 - fraction) * math.log2(1.0 - fraction))


def frame_statistics(counts):
    """Return the :class:`FrameStatistics` of a 2-D per-pixel event-count frame."""
    counts = np.asarray(counts)
    if counts.ndim != 2 or counts.size == 0:
        raise ValueError(f'a count frame must be a non-empty 2-D array, got shape {counts.shape}')
    occupied, total, total_square, gradient_sum = _frame_sums_kernel(np.ascontiguousarray(counts))
    pixels = counts.size
    mean = total / pixels
    variance = max(total_square / pixels - mean * mean, 0.0)
    gradient_pixels = (counts.shape[0] - 1) * (counts.shape[1] - 1)
    gradient = gradient_sum / gradient_pixels if gradient_pixels else 0.0
    return FrameStatistics(binary_entropy_bits(occupied / pixels), variance, gradient)


def binary_entropy(counts):
    """Return the Shannon entropy (bits) of the binary frame of ``counts``."""
    return frame_statistics(counts).entropy


def count_variance(counts):
    """Return the variance of the per-pixel counts of ``counts``."""
    return frame_statistics(counts).variance


def mean_gradient_magnitude(counts):
    """Return the mean forward-difference gradient magnitude of ``counts``."""
    return frame_statistics(counts).gradient
