"""The event rate's counts and spectral line."""

import math

import numpy as np
import pytest

from vibes_ros.core.estimation.event_rate import BIN_NS, EventRate, strongest_line


def modulated_times(frequency_hz, seconds, rate_hz=400_000.0, depth=0.8, seed=1):
    """Return sorted event times (ns) of a Poisson stream whose rate follows |sin| of a swing."""
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0.0, seconds, rng.poisson(rate_hz * seconds)))
    # thinning: a vibration's speed, |cos|, repeats twice a period
    keep = rng.uniform(size=len(t)) < 1.0 - depth + depth * np.abs(
        np.cos(2 * math.pi * frequency_hz * t))
    return (t[keep] * 1e9).astype(np.int64)


def feed(rate, t_ns, step_ns):
    edges = np.searchsorted(t_ns, np.arange(0, int(t_ns[-1]) + step_ns, step_ns))
    for a, b in zip(edges[:-1], edges[1:]):
        rate.add(t_ns[a:b])


@pytest.mark.parametrize('step_ns', [130_000, 1_000_000, 7_300_000])
def test_counts_match_a_histogram_however_the_packets_split_the_bins(step_ns):
    t_ns = modulated_times(50.0, 0.6)
    rate = EventRate(0.25)
    feed(rate, t_ns, step_ns)
    since = 400_000_000
    last = int(t_ns[-1]) // BIN_NS          # the newest bin may still fill: not counted
    expected = np.histogram(t_ns, np.arange(since, last * BIN_NS + 1, BIN_NS))[0]
    np.testing.assert_array_equal(rate.counts(since), expected)
    # only the span is kept
    assert len(rate.counts(0)) == 0.25e9 // BIN_NS - 1


def test_a_gap_longer_than_the_span_forgets_the_counts_before_it():
    rate = EventRate(0.01)
    rate.add(np.arange(0, 5_000_000, 1000, dtype=np.int64))
    rate.add(np.arange(100_000_000, 100_000_000 + 3 * BIN_NS, 1000, dtype=np.int64))
    # the span before the new packet's bins held no events: zeros, not the old counts
    counts = rate.counts(0)
    assert len(counts) == 0.01e9 // BIN_NS - 1
    np.testing.assert_array_equal(counts[-2:], [BIN_NS // 1000] * 2)
    assert not counts[:-2].any()


@pytest.mark.parametrize('frequency_hz', [23.0, 71.3, 134.0])
def test_the_line_lies_at_twice_the_vibrations_frequency(frequency_hz):
    t_ns = modulated_times(frequency_hz, 0.3)
    rate = EventRate(0.3)
    feed(rate, t_ns, 1_000_000)
    line = rate.line(0, 2 * math.pi * 10.0, 2 * math.pi * 400.0)
    assert line.omega / (2 * math.pi) == pytest.approx(2 * frequency_hz, abs=0.1)
    assert line.prominence > 1000.0


def test_a_steady_rate_shows_no_prominent_line():
    rng = np.random.default_rng(3)
    t_ns = np.sort(rng.integers(0, 300_000_000, 120_000))
    line = strongest_line(np.histogram(t_ns, np.arange(0, 300_000_001, BIN_NS))[0].astype(
        np.int64), 2 * math.pi * 10.0, 2 * math.pi * 400.0)
    assert line.prominence < 20.0


def test_a_line_needs_three_of_its_periods_and_some_events():
    rate = EventRate(0.3)
    assert rate.line(0, 1.0, 100.0) is None
    t_ns = modulated_times(20.0, 0.12)
    feed(rate, t_ns[t_ns < 60_000_000], 1_000_000)
    # 0.06 s holds 2.4 periods of the 40 Hz line, 0.12 s 4.8
    assert rate.line(0, 2 * math.pi * 30.0, 2 * math.pi * 50.0) is None
    feed(rate, t_ns[t_ns >= 60_000_000], 1_000_000)
    line = rate.line(0, 2 * math.pi * 30.0, 2 * math.pi * 50.0)
    assert line.omega / (2 * math.pi) == pytest.approx(40.0, abs=0.5)
