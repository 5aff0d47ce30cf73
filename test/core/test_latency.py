"""Latency histogram: percentiles within one bin of numpy's over the same samples."""

import numpy as np
import pytest

from vibes_ros.core.latency import LatencyHistogram


def test_percentiles_lie_within_one_bin_of_the_exact_ones():
    rng = np.random.default_rng(3)
    samples = rng.gamma(2.0, 0.002, 5000)
    histogram = LatencyHistogram()
    for value in samples:
        histogram.add(value)
    assert histogram.total == 5000
    for q in (50, 99):
        exact = np.percentile(samples, q, method='inverted_cdf')
        assert exact <= histogram.percentile(q) <= exact + histogram.bin_s + 1e-12


def test_outliers_land_in_the_last_bin_and_reset_empties():
    histogram = LatencyHistogram(bin_s=0.01, limit_s=0.1)
    histogram.add(-1.0)
    histogram.add(5.0)
    assert histogram.percentile(50) == pytest.approx(0.01)
    assert histogram.percentile(100) == pytest.approx(0.11)
    histogram.reset()
    assert histogram.total == 0 and np.isnan(histogram.percentile(50))
    with pytest.raises(ValueError, match='bin_s'):
        LatencyHistogram(bin_s=1.0, limit_s=0.5)
