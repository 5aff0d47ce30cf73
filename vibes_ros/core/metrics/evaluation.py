"""All of the paper's metrics over one event stream, fed chunk by chunk.

:class:`StreamEvaluator` keeps one open window per metric family and evaluates each window as
it closes, so memory does not grow with the recording: entropy, variance and gradient on
``frame_window_ns`` count frames (10 ms), edge statistics on ``edge_window_ns`` count frames
(33 ms), NIQE on high-pass reconstructions sampled at ``reconstruction_rate_hz`` (100 Hz).
All windows start at the first event. It also keeps the few samples the figures need.
"""

import dataclasses
import math

import numpy as np

from vibes_ros.core.events import time_ordered
from vibes_ros.core.metrics.accumulation import WindowAccumulator, checked_events
from vibes_ros.core.metrics.edges import (EDGE_BLUR_SIGMA, EDGE_THRESHOLD,
                                          count_frame_edge_statistics)
from vibes_ros.core.metrics.frame_metrics import frame_statistics
from vibes_ros.core.metrics.niqe import BLOCK_SIZE, niqe
from vibes_ros.core.metrics.reconstruction import (DEFAULT_CONTRAST, DEFAULT_CUTOFF_HZ,
                                                   DEFAULT_LOG_RANGE, HighPassReconstructor)

#: Metric names in the paper's table order (also the JSON keys of ``vibes eval``).
METRIC_NAMES = ('entropy', 'variance', 'gradient', 'components', 'contour_length', 'junctions',
                'niqe')

#: Table header (the paper's, with the better direction) and decimals per metric, table order.
METRIC_COLUMNS = {
    'entropy': ('Entropy ↑', 2),
    'niqe': ('NIQE ↓', 1),
    'variance': ('Variance ↑', 2),
    'gradient': ('Grad. Mag. ↑', 2),
    'components': ('Avg. Num. Components ↓', 1),
    'contour_length': ('Avg. Contour Length ↑', 1),
    'junctions': ('Avg. Junction Count', 1),
}

#: Reconstruction times (seconds after the first event) kept for the figures.
SAMPLE_RECONSTRUCTION_TIMES_S = (0.1, 0.5, 1.0)

#: Seconds of the y-t slice kept for the figures (bounds memory on long recordings).
SLICE_SECONDS = 1.0


@dataclasses.dataclass(frozen=True)
class MetricsConfig:
    """Windows and parameters of the metrics; the defaults are the paper's."""

    frame_window_ns: int = 10_000_000
    edge_window_ns: int = 33_000_000
    edge_blur_sigma: float = EDGE_BLUR_SIGMA
    edge_threshold: float = EDGE_THRESHOLD
    reconstruction_rate_hz: float = 100.0
    contrast: float = DEFAULT_CONTRAST
    cutoff_hz: float = DEFAULT_CUTOFF_HZ
    log_range: float = DEFAULT_LOG_RANGE
    compute_niqe: bool = True

    def __post_init__(self):
        """Reject windows and rates that cannot work."""
        if self.frame_window_ns <= 0 or self.edge_window_ns <= 0:
            raise ValueError('metric windows must be positive')
        if not self.reconstruction_rate_hz > 0:
            raise ValueError('the reconstruction rate must be positive')


@dataclasses.dataclass
class MetricSeries:
    """Per-window values of every metric: ``times_ns[name]`` and ``values[name]`` arrays."""

    times_ns: dict
    values: dict

    def summary(self):
        """Return ``{name: (mean, std)}`` over the finite values (NaN where there are none)."""
        result = {}
        for name in METRIC_NAMES:
            finite = self.values[name][np.isfinite(self.values[name])]
            result[name] = ((float(finite.mean()), float(finite.std())) if finite.size
                            else (math.nan, math.nan))
        return result


@dataclasses.dataclass
class FigureSamples:
    """What the figures show of one stream: a frame, a y-t slice and some reconstructions."""

    counts: np.ndarray = None
    counts_t_ns: int = None
    slice_column: int = None
    slice_y: list = dataclasses.field(default_factory=list)
    slice_t_ns: list = dataclasses.field(default_factory=list)
    slice_p: list = dataclasses.field(default_factory=list)
    reconstructions: list = dataclasses.field(default_factory=list)

    def slice_events(self):
        """Return ``(y, t_ns, p)`` arrays of the events in the slice column."""
        def joined(parts, dtype):
            return np.concatenate(parts) if parts else np.zeros(0, dtype)
        return (joined(self.slice_y, np.uint16), joined(self.slice_t_ns, np.int64),
                joined(self.slice_p, np.int8))


class StreamEvaluator:
    """Evaluate the paper's metrics on a stream of time-ordered event chunks.

    ``add(events)`` for each chunk (chunks that are not sorted are sorted and counted in
    :attr:`unsorted_chunks`), then :meth:`series`. ``figure_frame_t_s`` picks the count frame
    kept for the figures (the first window starting at or after that many seconds),
    ``slice_column`` the column of the y-t slice (default: the middle one).
    """

    def __init__(self, width, height, config=MetricsConfig(), figure_frame_t_s=0.5,
                 slice_column=None):
        """Prepare an evaluator for a ``width`` x ``height`` sensor."""
        self.width, self.height, self.config = int(width), int(height), config
        self.unsorted_chunks = 0
        self._frames = WindowAccumulator(width, height, config.frame_window_ns)
        self._edges = WindowAccumulator(width, height, config.edge_window_ns)
        self._reconstructor = HighPassReconstructor(width, height, config.contrast,
                                                    config.cutoff_hz)
        self._period_ns = int(round(1e9 / config.reconstruction_rate_hz))
        self._niqe_possible = width >= BLOCK_SIZE and height >= BLOCK_SIZE and config.compute_niqe
        self._t0_ns = None
        self._next_snapshot_ns = None
        self._figure_frame_t_s = figure_frame_t_s
        self._times = {name: [] for name in METRIC_NAMES}
        self._values = {name: [] for name in METRIC_NAMES}
        self.samples = FigureSamples(
            slice_column=self.width // 2 if slice_column is None else int(slice_column))
        self._last_counts = None

    def add(self, events):
        """Evaluate every window this chunk of events completes."""
        events = checked_events(events)
        if events.size == 0:
            return
        ordered = time_ordered(events)
        if ordered is not events:
            self.unsorted_chunks += 1
            events = ordered
        if self._t0_ns is None:
            self._t0_ns = int(events['t'][0])
            self._next_snapshot_ns = self._t0_ns + self._period_ns
        for t_ns, counts in self._frames.add(events):
            self._record_frame(t_ns, counts)
        for t_ns, counts in self._edges.add(events):
            stats = count_frame_edge_statistics(counts, self.config.edge_blur_sigma,
                                                self.config.edge_threshold)
            for name in ('components', 'contour_length', 'junctions'):
                self._append(name, t_ns, getattr(stats, name))
        self._reconstruct(events)
        if events['t'][0] - self._t0_ns < SLICE_SECONDS * 1e9:
            self._keep_slice(events)

    def _keep_slice(self, events):
        """Keep the events of the slice column in the first SLICE_SECONDS."""
        in_slice = ((events['x'] == self.samples.slice_column)
                    & (events['t'] - self._t0_ns < SLICE_SECONDS * 1e9))
        self.samples.slice_y.append(events['y'][in_slice])
        self.samples.slice_t_ns.append(events['t'][in_slice])
        self.samples.slice_p.append(events['p'][in_slice])

    def _append(self, name, t_ns, value):
        self._times[name].append(t_ns)
        self._values[name].append(float(value))

    def _record_frame(self, t_ns, counts):
        stats = frame_statistics(counts)
        for name in ('entropy', 'variance', 'gradient'):
            self._append(name, t_ns, getattr(stats, name))
        if self.samples.counts is None and (t_ns - self._t0_ns) >= self._figure_frame_t_s * 1e9:
            self.samples.counts, self.samples.counts_t_ns = counts, t_ns
        self._last_counts = (t_ns, counts)

    def _reconstruct(self, events):
        times = events['t']
        start = 0
        while True:
            stop = int(np.searchsorted(times, self._next_snapshot_ns, side='left'))
            self._reconstructor.integrate(events[start:stop])
            if stop == events.size:
                return
            self._snapshot(self._next_snapshot_ns)
            self._next_snapshot_ns += self._period_ns
            start = stop

    def _snapshot(self, t_ns):
        grey = self._reconstructor.grey_image(t_ns, self.config.log_range)
        if self._niqe_possible:
            self._append('niqe', t_ns, niqe(grey))
        elapsed_s = (t_ns - self._t0_ns) * 1e-9
        kept = len(self.samples.reconstructions)
        if (kept < len(SAMPLE_RECONSTRUCTION_TIMES_S)
                and elapsed_s >= SAMPLE_RECONSTRUCTION_TIMES_S[kept]):
            self.samples.reconstructions.append((t_ns, grey))

    def series(self):
        """Return the :class:`MetricSeries` of every window closed so far."""
        if self.samples.counts is None and self._times['entropy']:
            # a stream shorter than figure_frame_t_s shows its last complete frame
            self.samples.counts_t_ns, self.samples.counts = self._last_counts
        return MetricSeries(
            {name: np.array(self._times[name], dtype=np.int64) for name in METRIC_NAMES},
            {name: np.array(self._values[name], dtype=np.float64) for name in METRIC_NAMES})


def evaluate_events(events, width, height, config=MetricsConfig()):
    """Return the :class:`MetricSeries` of one time-ordered EVENT_DTYPE array."""
    evaluator = StreamEvaluator(width, height, config)
    evaluator.add(events)
    return evaluator.series()
