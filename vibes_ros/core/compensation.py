"""Remove the estimated vibration from every event.

For an event at (x, y, t): theta = theta_ref + omega (t - t_ref), and the event moves to
round(x - d_x(theta)), round(y - d_y(theta)) (nearest pixel), d = sum over the harmonics k of
a_k sin(k theta) + b_k cos(k theta) per axis (estimation/harmonics.py). The (K, 4) coefficients
come from an amplitude grid: one cell (one global plane, the default) or cells of ``cell``
pixels filled from the tracks (nearest or inverse-distance weighted) when depths differ. Events
landing outside the sensor are dropped and counted. With an undistortion table the event's
undistorted position is compensated instead of its raw pixel.

Events sharing a timestamp share one displacement: it is computed once per distinct time (EVT
3.0 data has microsecond stamps, so many events do), harmonics and all, so the cost per event
does not grow with K and the kernel stays memory-bound.
"""

import numpy as np

from vibes_ros.core.estimation.depth import dominant_plane
from vibes_ros.core.estimation.harmonics import (
    _basis_kernel, _displacement_kernel, PLANE_COLUMNS)
from vibes_ros.core.events import EVENT_DTYPE
from vibes_ros.core.numba_config import kernel


@kernel(fast=True)
def _compensate_kernel(xs, ys, ps, ts, t_ref, theta_ref, omega, grid, cell, width, height,
                       lut, share_timestamps, out_x, out_y, out_p, out_t):
    n_out = 0
    # unlike any first time (also -1): the first event always computes its displacement
    last_t = ts[0] - 1 if ts.shape[0] else np.int64(0)
    dx = 0.0
    dy = 0.0
    orders = grid.shape[2]
    basis = np.zeros(2 * orders)
    one_cell = grid.shape[0] == 1 and grid.shape[1] == 1
    use_lut = lut.shape[0] > 0
    for i in range(xs.shape[0]):
        t = ts[i]
        if t != last_t or not share_timestamps:
            theta = theta_ref + omega * ((t - t_ref) * 1e-9)
            if one_cell:
                dx, dy = _displacement_kernel(grid[0, 0], np.sin(theta), np.cos(theta))
            else:
                _basis_kernel(theta, basis)
            last_t = t
        x = np.int64(xs[i])
        y = np.int64(ys[i])
        if x >= width or y >= height:
            continue
        if use_lut:
            fx = np.float64(lut[y * width + x, 0])
            fy = np.float64(lut[y * width + x, 1])
        else:
            fx = np.float64(x)
            fy = np.float64(y)
        if one_cell:
            nx = fx - dx + 0.5
            ny = fy - dy + 0.5
        else:
            row = min(y // cell, grid.shape[0] - 1)
            col = min(x // cell, grid.shape[1] - 1)
            nx = fx + 0.5
            ny = fy + 0.5
            for k in range(orders):
                nx -= grid[row, col, k, 0] * basis[2 * k] + grid[row, col, k, 1] * basis[2 * k + 1]
                ny -= grid[row, col, k, 2] * basis[2 * k] + grid[row, col, k, 3] * basis[2 * k + 1]
        # int() truncates: it rounds to nearest once negatives (off the sensor) are dropped
        if nx < 0.0 or ny < 0.0:
            continue
        ix = np.int64(nx)
        iy = np.int64(ny)
        if ix >= width or iy >= height:
            continue
        out_x[n_out] = ix
        out_y[n_out] = iy
        out_p[n_out] = ps[i]
        out_t[n_out] = t
        n_out += 1
    return n_out


# Bit layout of an event's first int64 word (x | y << 16 | p << 32) and its time word.
_X_MASK = 0xFFFF
_Y_SHIFT = 8 * EVENT_DTYPE.fields['y'][1]


@kernel(fast=True)
def pixel_shift(t, t_ref, theta_ref, omega, coefficients):
    """Return the integer (x, y) shift that compensates one plane (K, 4) at time ``t`` (ns).

    round(x - d) = x + floor(0.5 - d) for an integer pixel x.
    """
    theta = theta_ref + omega * ((t - t_ref) * 1e-9)
    dx, dy = _displacement_kernel(coefficients, np.sin(theta), np.cos(theta))
    return np.int64(np.floor(0.5 - dx)), np.int64(np.floor(0.5 - dy))


@kernel(fast=True)
def _shift_kernel(words, t_ref, theta_ref, omega, coefficients, width, height, out):
    """Compensate one plane (K, 4) on raw pixels: one integer shift per distinct timestamp.

    ``words`` / ``out``: flat int64 views of EVENT_DTYPE arrays (two words per event). Every
    event is written and the output advances only over those kept: no branch per event (the
    LUT kernel keeps its branches: there a kept flag would wait on the table's cache misses).
    """
    n_out = 0
    # unlike any first time (also -1): the first event always computes its shift
    last_t = words[1] - 1 if words.shape[0] else np.int64(0)
    shift_x = np.int64(0)
    shift_y = np.int64(0)
    # unsigned comparisons test 0 <= v < size at once
    u_width = np.uint64(width)
    u_height = np.uint64(height)
    for i in range(words.shape[0] // 2):
        word = words[2 * i]
        t = words[2 * i + 1]
        if t != last_t:
            shift_x, shift_y = pixel_shift(t, t_ref, theta_ref, omega, coefficients)
            last_t = t
        x = word & _X_MASK
        y = (word >> _Y_SHIFT) & _X_MASK
        kept = ((np.uint64(x) < u_width) & (np.uint64(y) < u_height)
                & (np.uint64(x + shift_x) < u_width) & (np.uint64(y + shift_y) < u_height))
        # a kept event's shifts cannot carry into a neighbouring field
        out[2 * n_out] = word + shift_x + (shift_y << _Y_SHIFT)
        out[2 * n_out + 1] = t
        n_out += np.int64(kept)
    return n_out


def global_grid(*coefficients):
    """Return the one-cell amplitude grid (1, 1, K, 4) of a single plane.

    One argument: the plane's (K, 4) coefficients; four: a_x, b_x, a_y, b_y of one sine.
    """
    values = coefficients[0] if len(coefficients) == 1 else coefficients
    return np.asarray(values, np.float64).reshape(1, 1, -1, PLANE_COLUMNS)


def amplitude_grid(track_xy, coefficients, width, height, cell, mode):
    """Return the (rows, cols, K, 4) grid of harmonic coefficients from tracks.

    ``track_xy``: (N, 2) track positions; ``coefficients``: (N, K, 4) rows a_x, b_x, a_y, b_y
    per order ((N, 4) for one sine). ``mode``: 'global' (median of the largest group of tracks
    moving alike, one cell), 'nearest' or 'interpolated' (inverse squared-distance weights)
    evaluated at cell centres.
    """
    coefficients = np.asarray(coefficients, np.float64)
    if len(coefficients) == 0:
        orders = coefficients.shape[1] if coefficients.ndim == 3 else 1
        return global_grid(np.zeros((orders, PLANE_COLUMNS)))
    coefficients = coefficients.reshape(len(coefficients), -1, PLANE_COLUMNS)
    orders = coefficients.shape[1]
    if mode == 'global' or len(coefficients) == 1:
        plane = coefficients[dominant_plane(coefficients[:, 0])]
        return global_grid(np.median(plane, axis=0))
    rows, cols = -(-height // cell), -(-width // cell)
    cy, cx = np.mgrid[0:rows, 0:cols]
    centres = np.stack([(cx + 0.5) * cell, (cy + 0.5) * cell], axis=-1).reshape(-1, 1, 2)
    distance2 = ((centres - np.asarray(track_xy, np.float64)[None]) ** 2).sum(axis=-1)
    flat = coefficients.reshape(len(coefficients), -1)
    if mode == 'nearest':
        values = flat[np.argmin(distance2, axis=1)]
    else:
        weights = 1.0 / np.maximum(distance2, 1.0)
        values = weights @ flat / weights.sum(axis=1, keepdims=True)
    return values.reshape(rows, cols, orders, PLANE_COLUMNS)


def interleaved_lut(undistort_lut):
    """Return (lut_x, lut_y) as one (N, 2) float32 array: one cache line per event, not two.

    An (N, 2) array is taken as already interleaved (as float32, not copied if it is).
    """
    if isinstance(undistort_lut, np.ndarray) and undistort_lut.ndim == 2 \
            and undistort_lut.shape[1] == 2:
        return np.ascontiguousarray(undistort_lut, np.float32)
    return np.stack([np.asarray(table, np.float32).ravel() for table in undistort_lut], axis=1)


def compensate(events, t_ref_ns, theta_ref, omega, grid, width, height, cell=1,
               undistort_lut=None, share_timestamps=True, out=None):
    """Return (compensated events, dropped count) for time-ordered ``events``.

    ``grid``: (rows, cols, K, 4) amplitude grid (see amplitude_grid; (rows, cols, 4) is one
    sine) with ``cell`` pixels per cell;
    ``undistort_lut``: optional (lut_x, lut_y) of width*height undistorted positions, or the
    (width*height, 2) array of interleaved_lut (built once, as the pipeline does).
    ``share_timestamps=False`` recomputes sin/cos for every event (the reference speed).
    Events already outside the sensor are dropped and counted like those compensated off it.
    ``out``: an EVENT_DTYPE buffer of at least ``len(events)`` to write into (a stream reuses
    one instead of faulting in fresh memory per call); the result is then a view of it.
    """
    grid = np.ascontiguousarray(grid, np.float64)
    if grid.ndim == 3:
        grid = grid[:, :, None, :]
    if grid.ndim != 4 or grid.shape[3] != PLANE_COLUMNS or grid.shape[2] < 1:
        raise ValueError(f'amplitude grid must have shape (rows, cols, K, 4), got {grid.shape}')
    if undistort_lut is None:
        lut = np.zeros((0, 2), np.float32)
    else:
        lut = interleaved_lut(undistort_lut)
        if lut.shape[0] != width * height:
            raise ValueError(f'undistortion table must hold {width}x{height} entries')
    if out is None or out.dtype != EVENT_DTYPE or len(out) < len(events):
        out = np.empty(len(events), EVENT_DTYPE)
    if grid.shape[:2] == (1, 1) and undistort_lut is None and share_timestamps:
        count = _shift_kernel(
            np.ascontiguousarray(events).view(np.int64), np.int64(t_ref_ns), float(theta_ref),
            float(omega), grid[0, 0], int(width), int(height), out.view(np.int64))
        return out[:count], len(events) - count
    count = _compensate_kernel(
        events['x'], events['y'], events['p'], events['t'], np.int64(t_ref_ns),
        float(theta_ref), float(omega), grid, int(cell), int(width), int(height), lut,
        bool(share_timestamps), out['x'], out['y'], out['p'], out['t'])
    return out[:count], len(events) - count


@kernel
def _event_basis_kernel(ts, t_ref, theta_ref, omega, basis):
    """Fill row i of ``basis`` (N, 2K) with sin(k theta), cos(k theta) at event i's time."""
    last_t = ts[0] - 1 if ts.shape[0] else np.int64(0)   # unlike any first time
    for i in range(ts.shape[0]):
        if ts[i] != last_t:
            _basis_kernel(theta_ref + omega * ((ts[i] - t_ref) * 1e-9), basis[i])
            last_t = ts[i]
        else:
            basis[i] = basis[i - 1]


@kernel(fast=True)
def _vote_kernel(xs, ys, basis, coefficients, scale, image, positions):
    """Vote the events moved back by the (K, 4) plane into ``image`` (bilinear, x ``scale``).

    ``basis`` (N, 2K): sin(k theta), cos(k theta) at each event's time (_event_basis_kernel).

    ``positions`` (N, 2) receives where each event lands in the image (-1 when it left it: a
    flag fastmath keeps, where it may drop NaN tests). Returns the votes that landed (each
    event's four weights sum to 1).
    """
    height, width = image.shape
    landed = 0.0
    for i in range(xs.shape[0]):
        dx = 0.0
        dy = 0.0
        for k in range(coefficients.shape[0]):
            dx += coefficients[k, 0] * basis[i, 2 * k] + coefficients[k, 1] * basis[i, 2 * k + 1]
            dy += coefficients[k, 2] * basis[i, 2 * k] + coefficients[k, 3] * basis[i, 2 * k + 1]
        fx = (xs[i] - dx) * scale
        fy = (ys[i] - dy) * scale
        x0 = int(np.floor(fx))
        y0 = int(np.floor(fy))
        if x0 < 0 or y0 < 0 or x0 + 1 >= width or y0 + 1 >= height:
            positions[i, 0] = -1.0
            continue
        positions[i, 0] = fx
        positions[i, 1] = fy
        wx = fx - x0
        wy = fy - y0
        # bilinear votes keep the sharpness a smooth function of the coefficients
        image[y0, x0] += (1.0 - wx) * (1.0 - wy)
        image[y0, x0 + 1] += wx * (1.0 - wy)
        image[y0 + 1, x0] += (1.0 - wx) * wy
        image[y0 + 1, x0 + 1] += wx * wy
        landed += 1.0
    return landed


@kernel(fast=True)
def _clear_kernel(positions, image):
    """Return the sum of squares of ``image`` and leave it zero, visiting voted pixels only."""
    total2 = 0.0
    for i in range(positions.shape[0]):
        fx = positions[i, 0]
        if fx < 0.0:
            continue
        x0 = int(np.floor(fx))
        y0 = int(np.floor(positions[i, 1]))
        for row in range(y0, y0 + 2):
            for col in range(x0, x0 + 2):
                value = image[row, col]
                total2 += value * value
                image[row, col] = 0.0
    return total2


@kernel(fast=True)
def _vote_gradient_kernel(positions, basis, scale, image, gradient):
    """Accumulate d(sum_pixels image * votes) / d(coefficients) into ``gradient`` (K, 4).

    An event moved by -d lands at (fx, fy) = scale (x - d); its bilinear votes change with fx
    and fy, and d fx / d a_kx = -scale sin(k theta), d fx / d b_kx = -scale cos(k theta). A
    constant added to the image changes nothing (each event's votes sum to 1), so the image
    stands for its deviation from the mean.
    """
    gradient[:, :] = 0.0
    for i in range(positions.shape[0]):
        fx = positions[i, 0]
        if fx < 0.0:
            continue
        fy = positions[i, 1]
        x0 = int(np.floor(fx))
        y0 = int(np.floor(fy))
        wx = fx - x0
        wy = fy - y0
        r00 = image[y0, x0]
        r01 = image[y0, x0 + 1]
        r10 = image[y0 + 1, x0]
        r11 = image[y0 + 1, x0 + 1]
        # derivatives of sum image * votes by the landing position
        gx = scale * ((1.0 - wy) * (r01 - r00) + wy * (r11 - r10))
        gy = scale * ((1.0 - wx) * (r10 - r00) + wx * (r11 - r01))
        for k in range(gradient.shape[0]):
            gradient[k, 0] -= gx * basis[i, 2 * k]
            gradient[k, 1] -= gx * basis[i, 2 * k + 1]
            gradient[k, 2] -= gy * basis[i, 2 * k]
            gradient[k, 3] -= gy * basis[i, 2 * k + 1]


class EventWarp:
    """Events moved back by trial planes, for searches that try many planes on one window.

    With phase and frequency fixed, sin(k theta) and cos(k theta) at every event's time are
    computed once (``basis``); a trial plane then costs one small product and one bilinear vote
    per event, and the image is cleared where events voted instead of over every pixel, so an
    evaluation costs the events', not the sensor's, size.
    """

    def __init__(self, events, t_ref_ns, theta_ref, omega, orders, width, height):
        """Hold ``events`` under the phase theta_ref + omega (t - t_ref) for K = ``orders``."""
        self.xs, self.ys = events['x'], events['y']
        self.width, self.height = int(width), int(height)
        self.basis = np.empty((len(events), 2 * orders))
        _event_basis_kernel(events['t'], np.int64(t_ref_ns), float(theta_ref), float(omega),
                            self.basis)
        self._positions = np.empty((len(events), 2))
        self._images = {}

    def _plane(self, plane):
        plane = np.ascontiguousarray(plane, np.float64).reshape(-1, PLANE_COLUMNS)
        if 2 * len(plane) != self.basis.shape[1]:
            raise ValueError(f'the warp holds {self.basis.shape[1] // 2} orders, the plane '
                             f'{len(plane)}')
        return plane

    def _zero_image(self, scale):
        if scale not in self._images:
            self._images[scale] = np.zeros((max(int(self.height * scale), 2),
                                            max(int(self.width * scale), 2)))
        return self._images[scale]

    def variance(self, plane, scale=1.0):
        """Return the variance of the bilinear image of the events moved back by ``plane``."""
        return self.variance_and_gradient(plane, scale, gradient=False)[0]

    def variance_and_gradient(self, plane, scale=1.0, gradient=True):
        """Return (variance of the image of the moved events, its (K, 4) gradient by the plane).

        The image has ``scale`` times the sensor's resolution (0.5: pixels twice as large, a
        wider basin for a search); ``gradient=False`` leaves the gradient out (None).
        """
        image = self._zero_image(scale)
        landed = _vote_kernel(self.xs, self.ys, self.basis, self._plane(plane), float(scale),
                              image, self._positions)
        derivative = None
        if gradient:
            derivative = np.empty((self.basis.shape[1] // 2, PLANE_COLUMNS))
            _vote_gradient_kernel(self._positions, self.basis, float(scale), image, derivative)
            # d var / d image = 2 (image - mean) / pixels
            derivative *= 2.0 / image.size
        mean = landed / image.size
        return _clear_kernel(self._positions, image) / image.size - mean * mean, derivative

    def image(self, plane):
        """Return a new image of the events moved back by ``plane`` (bilinear, sensor size)."""
        image = np.zeros((self.height, self.width))
        _vote_kernel(self.xs, self.ys, self.basis, self._plane(plane), 1.0, image,
                     self._positions)
        return image


def warped_variance(events, t_ref_ns, theta_ref, omega, coefficients, width, height):
    """Return the variance of the bilinear image of ``events`` moved by the given plane motion.

    ``coefficients``: (K, 4) rows a_x, b_x, a_y, b_y per order ((a_x, b_x, a_y, b_y) of one
    sine); sharper (higher) when they match the events' motion. A search over many planes
    keeps one EventWarp instead.
    """
    coefficients = np.asarray(coefficients, np.float64).reshape(-1, PLANE_COLUMNS)
    return EventWarp(events, t_ref_ns, theta_ref, omega, len(coefficients), width,
                     height).variance(coefficients)
