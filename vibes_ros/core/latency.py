"""Latency percentiles of a stream in bounded memory: a histogram of fixed-width bins.

A node that runs for days cannot keep every latency; a 0.1 ms histogram up to ten seconds keeps
the p50 and p99 a robot cares about to within one bin, whatever the message count, and still
says how far behind a node that fell behind is.
"""

import numpy as np


class LatencyHistogram:
    """Count latencies (seconds) into ``bin_s`` bins up to ``limit_s`` (above: the last bin)."""

    def __init__(self, bin_s=1e-4, limit_s=10.0):
        """Start empty; the last bin also takes everything at or above ``limit_s``."""
        if not 0.0 < bin_s < limit_s:
            raise ValueError(f'need 0 < bin_s < limit_s, got {bin_s} and {limit_s}')
        self.bin_s = bin_s
        self.counts = np.zeros(int(round(limit_s / bin_s)) + 1, np.int64)

    @property
    def total(self):
        """Return how many latencies were counted."""
        return int(self.counts.sum())

    def add(self, seconds):
        """Count one latency (negative ones, from clocks apart, count as zero)."""
        index = min(max(int(seconds / self.bin_s), 0), self.counts.size - 1)
        self.counts[index] += 1

    def percentile(self, q):
        """Return the upper edge (s) of the bin holding the ``q``-th percentile; nan if empty."""
        total = self.total
        if total == 0:
            return float('nan')
        rank = max(int(np.ceil(q / 100.0 * total)), 1)
        index = int(np.searchsorted(np.cumsum(self.counts), rank))
        return (index + 1) * self.bin_s

    def reset(self):
        """Forget every count."""
        self.counts[:] = 0
