"""The event rate: a view of the vibration that does not run through the trackers.

A vibrating camera's events come at a rate that follows the motion's speed, and the speed's
magnitude repeats twice a period: the count of events in short bins has a line at twice the
vibration's frequency (and, where harmonics or the two axes break the symmetry, one at the
frequency itself). Trackers in the raw frame can miss a fast swing entirely (a 3.4 px swing at
134 Hz moves 2.9 px per ms); the rate shows it as long as the scene fires events.

``EventRate`` keeps the counts of the last ``span_s`` in BIN_NS bins, at the cost of a binary
search per bin edge of each time-ordered packet; ``line`` finds the strongest line of their
spectrum in a band.
"""

import dataclasses
import math

import numpy as np

#: Bin width (ns): its Nyquist frequency, 2.5 kHz, lies far above twice the band's top.
BIN_NS = 200_000
#: Zero padding of the spectrum before its peak is zoomed on with a direct transform.
PADDING = 8
ZOOM_POINTS = 41
#: A line's prominence is its power over the median power from this far from it (Hz, or
#: BACKGROUND_BINS frequency bins of the counts' span where more: past the Hann window's main
#: lobe) over BACKGROUND_HZ[1] more: neither the line's skirt nor the rate's slow changes.
BACKGROUND_HZ = (5.0, 25.0)
BACKGROUND_BINS = 3.0
#: A line must span this many of its periods, as a tracker line must (estimation/nufft_init.py).
MIN_PERIODS = 3


@dataclasses.dataclass(frozen=True)
class RateLine:
    """The strongest line of the event rate's spectrum in a band."""

    omega: float          # rad/s of the rate's line (twice the vibration's, or the same)
    prominence: float     # its power over the median power BACKGROUND_HZ away


class EventRate:
    """Counts of events per BIN_NS over the last ``span_s`` of sensor time."""

    def __init__(self, span_s):
        """Keep ``span_s`` seconds of counts."""
        self._counts = np.zeros(max(int(span_s * 1e9) // BIN_NS, 2), np.int64)
        self._last_bin = None

    def add(self, t_ns):
        """Count a packet's time-ordered event times (int64 ns, after the previous packet's)."""
        if len(t_ns) == 0:
            return
        size = len(self._counts)
        first, last = int(t_ns[0]) // BIN_NS, int(t_ns[-1]) // BIN_NS
        if self._last_bin is not None and first < self._last_bin:
            first = self._last_bin     # a packet that starts inside the last bin continues it
        if self._last_bin is None or last - self._last_bin >= size:
            self._counts[:] = 0
        elif last > self._last_bin:
            fresh = np.arange(self._last_bin + 1, last + 1) % size
            self._counts[fresh] = 0
        first = max(first, last - size + 1)
        edges = np.arange(first, last + 2, dtype=np.int64) * BIN_NS
        counts = np.diff(np.searchsorted(t_ns, edges))
        self._counts[np.arange(first, last + 1) % size] += counts
        self._last_bin = last if self._last_bin is None else max(self._last_bin, last)

    def counts(self, since_ns):
        """Return the counts of the whole bins from ``since_ns`` on, oldest first."""
        if self._last_bin is None:
            return np.zeros(0, np.int64)
        # the newest bin may still fill
        first = max(-(-int(since_ns) // BIN_NS), self._last_bin - len(self._counts) + 1)
        bins = np.arange(first, self._last_bin)
        return self._counts[bins % len(self._counts)]

    def line(self, since_ns, omega_min, omega_max):
        """Return the RateLine of the counts since ``since_ns`` in [omega_min, omega_max] rad/s.

        None where no event came or the line spans under MIN_PERIODS of its periods.
        """
        counts = self.counts(since_ns)
        if len(counts) < 2 or counts.sum() == 0:
            return None
        line = strongest_line(counts, omega_min, omega_max)
        span_s = len(counts) * BIN_NS * 1e-9
        if line is None or line.omega * span_s < 2.0 * math.pi * MIN_PERIODS:
            return None
        return line


def strongest_line(counts, omega_min, omega_max):
    """Return the RateLine of ``counts`` (consecutive BIN_NS bins) in the band (rad/s).

    A Hann-windowed spectrum padded PADDING times, its peak zoomed on by a direct transform
    over one padded bin either side.
    """
    weighted = (counts - counts.mean()) * np.hanning(len(counts))
    power = np.abs(np.fft.rfft(weighted, PADDING * len(counts))) ** 2
    hz = np.fft.rfftfreq(PADDING * len(counts), BIN_NS * 1e-9)
    low, high = omega_min / (2.0 * math.pi), omega_max / (2.0 * math.pi)
    band = np.flatnonzero((hz >= low) & (hz <= high))
    if not len(band):
        return None
    peak = int(band[np.argmax(power[band])])
    distance = np.abs(hz - hz[peak])
    near = max(BACKGROUND_HZ[0], BACKGROUND_BINS * PADDING * hz[1])
    background = power[(distance >= near) & (distance <= near + BACKGROUND_HZ[1])]
    t_s = (np.arange(len(counts)) + 0.5) * BIN_NS * 1e-9
    zoom = np.linspace(hz[peak] - hz[1], hz[peak] + hz[1], ZOOM_POINTS)
    # the transform at each zoomed frequency: one complex exponential per bin and step
    term = weighted * np.exp(-2j * math.pi * zoom[0] * t_s)
    step = np.exp(-2j * math.pi * (zoom[1] - zoom[0]) * t_s)
    zoomed = np.empty(ZOOM_POINTS)
    for k in range(ZOOM_POINTS):
        zoomed[k] = abs(term.sum()) ** 2
        term *= step
    best = int(np.argmax(zoomed))
    prominence = float(zoomed[best] / max(np.median(background), 1e-300)) if len(
        background) else 0.0
    return RateLine(2.0 * math.pi * float(zoom[best]), prominence)
