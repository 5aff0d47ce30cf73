"""Refine the motion by the sharpness of the compensated events (contrast maximisation).

``sharpen_plane`` searches every coefficient of the global plane's harmonic model at once: with
frequency and phase from the filter, the events moved back by the true motion form the
sharpest image (highest variance), so a quasi-Newton ascent of that variance, with its exact
gradient, from the filter's plane finds the motion the events themselves show, every order and
axis apart (first on an image of pixels twice as large, for a wide basin, then on the sensor's).

The trackers measure the vibration through template alignment, which can scale the amplitude
by a few percent. With frequency and phase from the filter, the events themselves say how far
they moved: the image of events moved back by s * d(theta + delta) (every harmonic of the
motion, estimation/harmonics.py) is sharpest (highest variance) for the true scale s and phase
offset delta. A grid search over (s, delta) and a parabola through the best neighbours on each
axis give the correction.

Tracks on other depths move by other amplitudes, so each track also gets its own correction from
the events around it (``refine_tracks``): one global scale would pull them all to one plane.
"""

import dataclasses
import math

import numpy as np

from vibes_ros.core.compensation import EventWarp
from vibes_ros.core.estimation import harmonics
from vibes_ros.core.events import EventsByBox

#: Image resolution over the sensor's at each stage of the ascent: wide basin first.
SHARPEN_SCALES = (0.25, 0.5, 1.0)
#: Evaluations of the variance and its gradient allowed per stage.
SHARPEN_EVALUATIONS = 20
#: The first search tries each axis's fundamental at these amplitudes (px) and phases before
#: the ascent: trackers that lost one axis leave it near zero, outside the ascent's basin.
START_AMPLITUDES_PX = (1.0, 2.0, 4.0, 8.0)
START_PHASES = 8


def sharpen_plane(events, t_ref_ns, theta_ref, omega, plane, width, height,
                  scales=SHARPEN_SCALES):
    """Return (the (K, 4) plane that makes ``events`` sharpest near ``plane``, gain).

    ``scales``: the image resolutions of the stages (a plane already near the motion needs
    the sensor's alone); ``gain`` is the sharp image's variance after over before, 1 when
    nothing sharper was found.
    """
    from scipy.optimize import minimize

    plane = np.asarray(plane, np.float64).reshape(-1, harmonics.PLANE_COLUMNS)
    if len(events) == 0:
        return plane, 1.0
    warp = EventWarp(events, t_ref_ns, theta_ref, omega, len(plane), width, height)

    def negative(values, scale):
        variance, gradient = warp.variance_and_gradient(values.reshape(plane.shape), scale)
        return -variance, -gradient.ravel()

    before = -negative(plane.ravel(), 1.0)[0]
    starts = [plane]
    if len(scales) > 1:
        starts.append(_grid_start(plane, lambda values: -negative(values, scales[0])[0]))
    after, best = -math.inf, None
    for start in starts:
        # a start of its own may ascend to a periodic texture's false match: the sharper wins
        values = start.ravel()
        for scale in scales:
            values = minimize(negative, values, args=(scale,), jac=True, method='L-BFGS-B',
                              options={'maxfun': SHARPEN_EVALUATIONS}).x
        variance = -negative(values, 1.0)[0]
        if variance > after:
            after, best = variance, values
    if not before > 0.0 or after <= before:
        return plane, 1.0
    return best.reshape(plane.shape), after / before


def _grid_start(plane, sharpness):
    """Return ``plane`` with each axis's fundamental set to the sharpest of a grid (or kept)."""
    best = plane.copy()
    angles = np.arange(START_PHASES) * (2.0 * math.pi / START_PHASES)
    for axis in range(2):
        columns = slice(2 * axis, 2 * axis + 2)
        top, chosen = sharpness(best.ravel()), best[0, columns].copy()
        for amplitude in START_AMPLITUDES_PX:
            for angle in angles:
                trial = best.copy()
                trial[0, columns] = amplitude * math.cos(angle), amplitude * math.sin(angle)
                value = sharpness(trial.ravel())
                if value > top:
                    top, chosen = value, trial[0, columns]
        best[0, columns] = chosen
    return best


@dataclasses.dataclass(frozen=True)
class PlaneCorrection:
    """Scale and phase offset (of theta) to apply to a plane's coefficients of both axes."""

    scale: float = 1.0
    phase: float = 0.0
    gain: float = 1.0        # sharpness after over before the correction
    inside: bool = True      # the optimum lies inside the searched range, not on its edge

    def apply(self, coefficients):
        """Return the (K, 4) coefficients corrected: scaled, order k rotated by k phase."""
        return harmonics.rotated(coefficients, self.scale, self.phase)


def parabola_vertex(values, grid):
    """Return the peak of ``values`` on the even ``grid``: a parabola through the best three."""
    best = int(np.argmax(values))
    if 0 < best < len(values) - 1:
        # the first best: left < centre >= right, so the parabola opens downwards
        left, centre, right = values[best - 1:best + 2]
        return grid[best] + 0.5 * (grid[1] - grid[0]) * (left - right) / (
            left - 2.0 * centre + right)
    return grid[best]


def refine_plane(events, t_ref_ns, theta_ref, omega, coefficients, width, height,
                 max_scale_error=0.15, max_phase_error=0.3, steps=9):
    """Return the PlaneCorrection that makes ``events`` sharpest (see the module docstring)."""
    if len(events) == 0 or not np.any(coefficients):
        return PlaneCorrection()
    warp = EventWarp(events, t_ref_ns, theta_ref, omega, len(coefficients), width, height)
    scales = 1.0 + np.linspace(-max_scale_error, max_scale_error, steps)
    phases = np.linspace(-max_phase_error, max_phase_error, steps)
    sharpness = np.array([[warp.variance(PlaneCorrection(s, d).apply(coefficients))
                           for d in phases] for s in scales])
    row, col = np.unravel_index(int(np.argmax(sharpness)), sharpness.shape)
    scale = float(parabola_vertex(sharpness[:, col], scales))
    phase = float(parabola_vertex(sharpness[row, :], phases))
    before = sharpness[steps // 2, steps // 2]
    after = warp.variance(PlaneCorrection(scale, phase).apply(coefficients))
    inside = 0 < row < steps - 1 and 0 < col < steps - 1
    return PlaneCorrection(scale, phase, after / before if before > 0 else 1.0, inside)


def refine_tracks(events, t_ref_ns, theta_ref, omega, tracks, radius, width, height):
    """Return ``{track id: PlaneCorrection}`` from the events around each track.

    ``tracks``: ``(id, x, y, (K, 4) coefficients)`` of each track; the events within ``radius``
    pixels (plus the track's amplitudes) of its rest position are refined in a local image.
    """
    corrections = {}
    boxes = EventsByBox(events)
    for k, x, y, coefficients in tracks:
        reach = radius + int(math.ceil(harmonics.amplitudes(coefficients).sum())) + 1
        x0, y0 = max(int(round(x)) - reach, 0), max(int(round(y)) - reach, 0)
        x1, y1 = min(int(round(x)) + reach + 1, width), min(int(round(y)) + reach + 1, height)
        local = boxes.inside(x0, y0, x1, y1)
        # a copy in the region's own coordinates: the local image is small
        local['x'] -= x0
        local['y'] -= y0
        corrections[k] = refine_plane(local, t_ref_ns, theta_ref, omega, coefficients,
                                      x1 - x0, y1 - y0)
    return corrections
