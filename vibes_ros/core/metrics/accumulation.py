"""Per-pixel event-count frames over fixed time windows, in one pass or streamed chunk by chunk.

A count frame holds, per pixel, the number of events of both polarities inside a half-open
window ``[t_start, t_start + window)``; its binary frame marks pixels with at least one event.
Windows tile time from a start instant without gaps, so a window without events is an all-zero
frame (a static camera in a static scene), not a skipped one.
"""

import numpy as np

from vibes_ros.core.events import as_events
from vibes_ros.core.numba_config import kernel


class EventsOutsideSensorError(ValueError):
    """Events lie outside the stated sensor size."""


@kernel
def _accumulate_counts_kernel(x, y, counts):
    height, width = counts.shape
    outside = 0
    for i in range(x.size):
        column, row = x[i], y[i]
        if column < width and row < height:
            counts[row, column] += 1
        else:
            outside += 1
    return outside


def checked_events(events):
    """Return ``events`` as an EVENT_DTYPE array (converted if it only has the fields)."""
    if not isinstance(events, np.ndarray) or events.dtype.names is None:
        dtype = getattr(events, 'dtype', type(events).__name__)
        raise TypeError(f'events must be an EVENT_DTYPE array, got {dtype}')
    return as_events(events)


def accumulate_counts(events, width, height, counts=None):
    """Add one per event to ``counts`` (default: a new ``(height, width)`` int32 frame).

    Return the frame. Raise :class:`EventsOutsideSensorError` if an event lies outside the
    sensor (the in-range events are counted all the same).
    """
    events = checked_events(events)
    if counts is None:
        counts = np.zeros((height, width), dtype=np.int32)
    elif counts.shape != (height, width):
        raise ValueError(f'counts has shape {counts.shape}, expected {(height, width)}')
    outside = _accumulate_counts_kernel(events['x'], events['y'], counts)
    if outside:
        message = f'{outside} events lie outside the {width}x{height} sensor'
        raise EventsOutsideSensorError(message)
    return counts


class WindowAccumulator:
    """Stream time-ordered event chunks into consecutive count frames of ``window_ns``.

    Windows start at ``t_start_ns`` (default: the first event's time; earlier events are
    ignored). :meth:`add` returns the
    frames completed by a chunk as ``(t_start_ns, counts)`` pairs, including all-zero frames of
    event-free windows; the window still open when the stream ends is never returned, so every
    frame covers a full window.
    """

    def __init__(self, width, height, window_ns, t_start_ns=None):
        """Prepare an empty stream of ``window_ns`` windows on a ``width`` x ``height`` sensor."""
        if window_ns <= 0:
            raise ValueError(f'window must be positive, got {window_ns} ns')
        self.width, self.height, self.window_ns = int(width), int(height), int(window_ns)
        self.window_start_ns = None if t_start_ns is None else int(t_start_ns)
        self._counts = np.zeros((self.height, self.width), dtype=np.int32)
        self._started = False
        #: Events that arrived after their window had closed (counted into the open one).
        self.late_events = 0

    def add(self, events):
        """Accumulate a time-ordered chunk; return the list of completed ``(t_ns, counts)``.

        Events older than the open window (a chunk that overlaps the previous one) are counted
        into the open window and tallied in :attr:`late_events`.
        """
        events = checked_events(events)
        if events.size == 0:
            return []
        times = events['t']
        if self.window_start_ns is None:
            self.window_start_ns = int(times[0])
        first = int(np.searchsorted(times, self.window_start_ns, side='left'))
        if self._started:
            self.late_events += first
            first = 0
        self._started = True
        completed = []
        while True:
            window_end = self.window_start_ns + self.window_ns
            last = int(np.searchsorted(times, window_end, side='left'))
            accumulate_counts(events[first:last], self.width, self.height, self._counts)
            if last == events.size:
                return completed
            completed.append((self.window_start_ns, self._counts.copy()))
            self._counts[:] = 0
            self.window_start_ns = window_end
            first = last

    def current(self):
        """Return ``(t_start_ns, counts)`` of the open, partial window (a copy)."""
        return self.window_start_ns, self._counts.copy()


def count_frames(events, width, height, window_ns, t_start_ns=None):
    """Return ``(t_starts_ns, frames)`` of every complete window of time-ordered ``events``.

    ``frames`` has shape ``(n, height, width)``; see :class:`WindowAccumulator` for the windows.
    """
    accumulator = WindowAccumulator(width, height, window_ns, t_start_ns)
    completed = accumulator.add(events)
    frames = np.zeros((len(completed), height, width), dtype=np.int32)
    for index, (_, counts) in enumerate(completed):
        frames[index] = counts
    return np.array([start for start, _ in completed], dtype=np.int64), frames


#: A running frame's pixel (int32) holds its generation from this bit on and its count below it.
_GENERATION_SHIFT = 20
#: A pixel's count stops there until the next take (a sensor's pixel fires far less often).
COUNT_LIMIT = (1 << _GENERATION_SHIFT) - 1
#: Generations before the stamps would leave int32: the frame is cleared and they start again.
_GENERATIONS = 1 << (31 - _GENERATION_SHIFT)


@kernel
def _running_counts_kernel(x, y, width, height, generation, cells, totals):
    """Add events to counts of the current generation; keep (events, sum of squared counts).

    A pixel last touched in an older generation holds less than this one's stamp and starts
    from zero, so the frame is cleared only once in ``_GENERATIONS`` takes; one 4-byte word per
    pixel is one memory access per event, and half the cache of 8-byte words.
    """
    stamp = np.int64(generation) << _GENERATION_SHIFT
    # Totals in locals: stores to the frame cannot force their reloads.
    events = 0
    squares = 0
    for i in range(x.size):
        column, row = np.int64(x[i]), np.int64(y[i])
        if column >= width or row >= height:
            continue
        pixel = row * width + column
        count = max(np.int64(cells[pixel]) - stamp, 0)
        if count == COUNT_LIMIT:
            continue
        squares += 2 * count + 1          # (c + 1)^2 - c^2
        cells[pixel] = stamp + count + 1
        events += 1
    totals[0] += events
    totals[1] += squares


class RunningCountVariance:
    """The variance of one count frame built event by event, read and restarted in O(1).

    ``add(events)`` counts events inside the sensor; ``take()`` returns the variance of the
    counts since the last ``take()`` over all ``width`` x ``height`` pixels and starts anew.
    The cost is one pass over the events: the frame is not scanned, and cleared once in
    ``_GENERATIONS`` takes. A pixel counts at most ``COUNT_LIMIT`` events between takes.
    """

    def __init__(self, width, height):
        """Prepare a frame of ``width`` x ``height`` pixels."""
        self.width, self.height = int(width), int(height)
        self._cells = np.zeros(self.width * self.height, np.int32)
        self._totals = np.zeros(2, np.int64)
        self._generation = 1

    def add(self, events):
        """Count ``events`` (EVENT_DTYPE) into the frame."""
        _running_counts_kernel(events['x'], events['y'], self.width, self.height,
                               self._generation, self._cells, self._totals)

    def take(self):
        """Return the frame's count variance and start an empty frame."""
        pixels = self.width * self.height
        events, squares = (float(value) for value in self._totals)
        self._totals[:] = 0
        self._generation += 1
        if self._generation == _GENERATIONS:
            self._cells[:] = 0
            self._generation = 1
        return squares / pixels - (events / pixels) ** 2
