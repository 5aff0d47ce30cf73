"""Refine the global plane's amplitude and phase by the sharpness of the compensated events.

The trackers measure the vibration through template alignment, which can scale the amplitude
by a few percent. With frequency and phase from the filter, the events themselves say how far
they moved: the image of events moved back by s * (a sin(theta + d) + b cos(theta + d)) is
sharpest (highest variance) for the true scale s and phase offset d. A grid search over (s, d)
and a parabola through the best neighbours on each axis give the correction.

Tracks on other depths move by other amplitudes, so each track also gets its own correction from
the events around it (``refine_tracks``): one global scale would pull them all to one plane.
"""

import dataclasses
import math

import numpy as np

from vibes_ros.core.compensation import warped_variance


@dataclasses.dataclass(frozen=True)
class PlaneCorrection:
    """Scale and phase offset to apply to the global plane's (a, b) of both axes."""

    scale: float = 1.0
    phase: float = 0.0
    gain: float = 1.0        # sharpness after over before the correction
    inside: bool = True      # the optimum lies inside the searched range, not on its edge

    def apply(self, coefficients):
        """Return (a_x, b_x, a_y, b_y) corrected: s * (a, b) rotated by the phase offset."""
        a_x, b_x, a_y, b_y = coefficients
        c, s = math.cos(self.phase), math.sin(self.phase)
        return tuple(self.scale * value for value in (a_x * c - b_x * s, a_x * s + b_x * c,
                                                      a_y * c - b_y * s, a_y * s + b_y * c))


def _vertex(values, grid):
    best = int(np.argmax(values))
    if 0 < best < len(values) - 1:
        left, centre, right = values[best - 1:best + 2]
        denominator = left - 2.0 * centre + right
        if denominator < 0.0:
            return grid[best] + 0.5 * (grid[1] - grid[0]) * (left - right) / denominator
    return grid[best]


def refine_plane(events, t_ref_ns, theta_ref, omega, coefficients, width, height,
                 max_scale_error=0.15, max_phase_error=0.3, steps=9):
    """Return the PlaneCorrection that makes ``events`` sharpest (see the module docstring)."""
    if len(events) == 0 or not any(coefficients):
        return PlaneCorrection()
    image = np.zeros((height, width), np.float64)
    scales = 1.0 + np.linspace(-max_scale_error, max_scale_error, steps)
    phases = np.linspace(-max_phase_error, max_phase_error, steps)
    sharpness = np.array([[warped_variance(events, t_ref_ns, theta_ref, omega,
                                           PlaneCorrection(s, d).apply(coefficients), width,
                                           height, image) for d in phases] for s in scales])
    row, col = np.unravel_index(int(np.argmax(sharpness)), sharpness.shape)
    scale = float(_vertex(sharpness[:, col], scales))
    phase = float(_vertex(sharpness[row, :], phases))
    before = sharpness[steps // 2, steps // 2]
    after = warped_variance(events, t_ref_ns, theta_ref, omega,
                            PlaneCorrection(scale, phase).apply(coefficients), width, height,
                            image)
    inside = 0 < row < steps - 1 and 0 < col < steps - 1
    return PlaneCorrection(scale, phase, after / before if before > 0 else 1.0, inside)


def refine_tracks(events, t_ref_ns, theta_ref, omega, tracks, radius, width, height):
    """Return ``{track id: PlaneCorrection}`` from the events around each track.

    ``tracks``: ``(id, x, y, (a_x, b_x, a_y, b_y))`` of each track; the events within ``radius``
    pixels (plus the track's amplitude) of its rest position are refined in a local image.
    """
    corrections = {}
    for k, x, y, coefficients in tracks:
        reach = radius + int(math.ceil(math.hypot(*coefficients[:2]) + math.hypot(
            *coefficients[2:]))) + 1
        x0, y0 = max(int(round(x)) - reach, 0), max(int(round(y)) - reach, 0)
        x1, y1 = min(int(round(x)) + reach, width - 1), min(int(round(y)) + reach, height - 1)
        inside = ((events['x'] >= x0) & (events['x'] <= x1)
                  & (events['y'] >= y0) & (events['y'] <= y1))
        local = events[inside]
        # a copy in the region's own coordinates: the local image is small
        local['x'] -= x0
        local['y'] -= y0
        corrections[k] = refine_plane(local, t_ref_ns, theta_ref, omega, coefficients,
                                      x1 - x0 + 1, y1 - y0 + 1)
    return corrections
