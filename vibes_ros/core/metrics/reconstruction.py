"""Model-free intensity reconstruction: the high-pass filter of Scheerlinck et al. (ACCV 2018).

The paper scores E2VID reconstructions; E2VID needs trained network weights, which this package
cannot ship or download, so NIQE is computed on the pure-event high-pass filter of C. Scheerlinck,
N. Barnes and R. Mahony, "Continuous-time intensity estimation using event cameras", ACCV 2018.
Per pixel the log intensity ``L`` follows ``dL/dt = E(t) - alpha L``: each event adds
``+contrast`` (ON) or ``-contrast`` (OFF), and between events ``L`` decays as
``exp(-alpha dt)``, so the image shows recent brightness changes and fades where nothing moves.
The cut-off ``alpha = 2 pi cutoff_hz`` trades fading against drift from noise events. Scores of
these reconstructions are comparable between S-EV, V-EV and VibES, not with the paper's values.
"""

import math

import numpy as np

from vibes_ros.core.metrics.accumulation import checked_events
from vibes_ros.core.numba_config import kernel

#: Default log-intensity step per event (a typical contrast threshold).
DEFAULT_CONTRAST = 0.2

#: Default filter cut-off frequency in Hz.
DEFAULT_CUTOFF_HZ = 1.0

#: Default half range of log intensity mapped onto the grey levels 0..255.
DEFAULT_LOG_RANGE = 1.0


@kernel(fast=True)
def _high_pass_events_kernel(x, y, p, t, log_intensity, last_t, alpha_per_ns, contrast):
    for i in range(x.size):
        column, row = x[i], y[i]
        # a late event (jitter) must not amplify the pixel
        decay = math.exp(-alpha_per_ns * float(max(t[i] - last_t[row, column], 0)))
        step = contrast if p[i] > 0 else -contrast
        log_intensity[row, column] = decay * log_intensity[row, column] + step
        last_t[row, column] = t[i]


@kernel(fast=True)
def _decayed_image_kernel(log_intensity, last_t, t_ns, alpha_per_ns, out):
    height, width = log_intensity.shape
    for row in range(height):
        for column in range(width):
            elapsed = float(max(t_ns - last_t[row, column], 0))
            out[row, column] = log_intensity[row, column] * math.exp(-alpha_per_ns * elapsed)


@kernel(fast=True)
def _grey_image_kernel(log_intensity, last_t, t_ns, alpha_per_ns, grey_per_log, out):
    height, width = log_intensity.shape
    for row in range(height):
        for column in range(width):
            elapsed = float(max(t_ns - last_t[row, column], 0))
            value = log_intensity[row, column] * math.exp(-alpha_per_ns * elapsed)
            out[row, column] = min(max(round(127.5 + value * grey_per_log), 0.0), 255.0)


class HighPassReconstructor:
    """Per-pixel high-pass filter integration of events into log intensity (Scheerlinck 2018).

    Feed time-ordered events with :meth:`integrate`; :meth:`log_image` returns the estimate at
    any time not before the last event, :meth:`grey_image` the same as an 8-bit grey image.
    """

    def __init__(self, width, height, contrast=DEFAULT_CONTRAST, cutoff_hz=DEFAULT_CUTOFF_HZ):
        """Start from a flat (zero) log intensity on a ``width`` x ``height`` sensor."""
        if contrast <= 0 or cutoff_hz < 0:
            message = f'need contrast > 0 and cutoff >= 0, got {contrast} and {cutoff_hz} Hz'
            raise ValueError(message)
        self.width, self.height = int(width), int(height)
        self.contrast = float(contrast)
        self.alpha_per_ns = 2.0 * math.pi * float(cutoff_hz) * 1e-9
        self.log_intensity = np.zeros((self.height, self.width))
        self.last_t_ns = np.zeros((self.height, self.width), dtype=np.int64)
        self.t_ns = None

    def integrate(self, events):
        """Apply a time-ordered chunk of EVENT_DTYPE ``events``."""
        events = checked_events(events)
        if events.size == 0:
            return
        if (events['x'].max() >= self.width) or (events['y'].max() >= self.height):
            raise ValueError(f'events lie outside the {self.width}x{self.height} sensor')
        if self.t_ns is None:
            # a flat start: the decay before the first event does not matter
            self.last_t_ns[:] = events['t'][0]
        _high_pass_events_kernel(events['x'], events['y'], events['p'], events['t'],
                                 self.log_intensity, self.last_t_ns, self.alpha_per_ns,
                                 self.contrast)
        self.t_ns = int(events['t'][-1])

    def log_image(self, t_ns):
        """Return the log-intensity estimate at ``t_ns`` (each pixel decayed since its event)."""
        out = np.empty_like(self.log_intensity)
        _decayed_image_kernel(self.log_intensity, self.last_t_ns, int(t_ns), self.alpha_per_ns,
                              out)
        return out

    def grey_image(self, t_ns, log_range=DEFAULT_LOG_RANGE):
        """Return the estimate at ``t_ns`` as uint8, as :func:`log_to_grey` maps it."""
        out = np.empty(self.log_intensity.shape, dtype=np.uint8)
        _grey_image_kernel(self.log_intensity, self.last_t_ns, int(t_ns), self.alpha_per_ns,
                           127.5 / log_range, out)
        return out


def log_to_grey(log_image, log_range=DEFAULT_LOG_RANGE):
    """Map log intensity linearly to uint8 grey, 0 to 128 and +-``log_range`` to 255 / 0."""
    grey = 127.5 + np.asarray(log_image) * (127.5 / log_range)
    return np.clip(np.round(grey), 0, 255).astype(np.uint8)


def reconstruct(events, width, height, times_ns, contrast=DEFAULT_CONTRAST,
                cutoff_hz=DEFAULT_CUTOFF_HZ):
    """Return log-intensity images at ascending ``times_ns`` from time-ordered ``events``.

    The result has shape ``(len(times_ns), height, width)``; an image at ``t`` includes events
    with time ``< t``.
    """
    times_ns = np.asarray(times_ns, dtype=np.int64)
    if np.any(np.diff(times_ns) < 0):
        raise ValueError('reconstruction times must be ascending')
    reconstructor = HighPassReconstructor(width, height, contrast, cutoff_hz)
    images = np.empty((times_ns.size, height, width))
    splits = np.searchsorted(events['t'], times_ns, side='left')
    start = 0
    for index, (t_ns, stop) in enumerate(zip(times_ns, splits)):
        reconstructor.integrate(events[start:stop])
        images[index] = reconstructor.log_image(t_ns)
        start = stop
    return images
