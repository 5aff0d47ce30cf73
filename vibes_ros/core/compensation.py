"""Remove the estimated vibration from every event.

For an event at (x, y, t): theta = theta_ref + omega (t - t_ref), and the event moves to
round(x - (a_x sin theta + b_x cos theta)), round(y - (a_y sin theta + b_y cos theta)) (nearest
pixel). (a_x, b_x, a_y, b_y) come from an amplitude grid: one cell (one global plane, the
default) or cells of ``cell`` pixels filled from the tracks (nearest or inverse-distance
weighted) when depths differ. Events landing outside the sensor are dropped and counted. With an
undistortion table the event's undistorted position is compensated instead of its raw pixel.

Events sharing a timestamp share one displacement: it is computed once per distinct time (EVT
3.0 data has microsecond stamps, so many events do), which makes the kernel memory-bound.
"""

import numpy as np

from vibes_ros.core.estimation.depth import dominant_plane
from vibes_ros.core.events import EVENT_DTYPE
from vibes_ros.core.numba_config import kernel


@kernel(fast=True)
def _compensate_kernel(xs, ys, ps, ts, t_ref, theta_ref, omega, grid, cell, width, height,
                       lut, share_timestamps, out_x, out_y, out_p, out_t):
    n_out = 0
    last_t = np.int64(-1)
    s = 0.0
    c = 0.0
    dx = 0.0
    dy = 0.0
    one_cell = grid.shape[0] == 1 and grid.shape[1] == 1
    use_lut = lut.shape[0] > 0
    ax, bx, ay, by = grid[0, 0, 0], grid[0, 0, 1], grid[0, 0, 2], grid[0, 0, 3]
    for i in range(xs.shape[0]):
        t = ts[i]
        if t != last_t or not share_timestamps:
            theta = theta_ref + omega * ((t - t_ref) * 1e-9)
            s = np.sin(theta)
            c = np.cos(theta)
            dx = ax * s + bx * c
            dy = ay * s + by * c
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
            nx = fx - (grid[row, col, 0] * s + grid[row, col, 1] * c) + 0.5
            ny = fy - (grid[row, col, 2] * s + grid[row, col, 3] * c) + 0.5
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
def _shift_kernel(words, t_ref, theta_ref, omega, a_x, b_x, a_y, b_y, width, height, out):
    """Compensate one plane on raw pixels: one integer shift per distinct timestamp.

    ``words`` / ``out``: flat int64 views of EVENT_DTYPE arrays (two words per event). Every
    event is written and the output advances only over those kept: no branch per event (the
    LUT kernel keeps its branches: there a kept flag would wait on the table's cache misses).
    """
    n_out = 0
    last_t = np.int64(-1)
    shift_x = np.int64(0)
    shift_y = np.int64(0)
    # unsigned comparisons test 0 <= v < size at once
    u_width = np.uint64(width)
    u_height = np.uint64(height)
    for i in range(words.shape[0] // 2):
        word = words[2 * i]
        t = words[2 * i + 1]
        if t != last_t:
            theta = theta_ref + omega * ((t - t_ref) * 1e-9)
            s = np.sin(theta)
            c = np.cos(theta)
            # round(x - d) = x + floor(0.5 - d) for an integer pixel x
            shift_x = np.int64(np.floor(0.5 - (a_x * s + b_x * c)))
            shift_y = np.int64(np.floor(0.5 - (a_y * s + b_y * c)))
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


def global_grid(a_x, b_x, a_y, b_y):
    """Return the one-cell amplitude grid of a single plane."""
    return np.array([[[a_x, b_x, a_y, b_y]]], np.float64)


def amplitude_grid(track_xy, coefficients, width, height, cell, mode):
    """Return the (rows, cols, 4) grid of (a_x, b_x, a_y, b_y) from tracks.

    ``track_xy``: (N, 2) track positions; ``coefficients``: (N, 4) a_x, b_x, a_y, b_y.
    ``mode``: 'global' (median of the largest group of tracks moving alike, one cell),
    'nearest' or 'interpolated' (inverse squared-distance weights) evaluated at cell centres.
    """
    coefficients = np.asarray(coefficients, np.float64).reshape(-1, 4)
    if len(coefficients) == 0:
        return global_grid(0.0, 0.0, 0.0, 0.0)
    if mode == 'global' or len(coefficients) == 1:
        plane = coefficients[dominant_plane(coefficients)]
        return np.median(plane, axis=0).reshape(1, 1, 4)
    rows, cols = -(-height // cell), -(-width // cell)
    cy, cx = np.mgrid[0:rows, 0:cols]
    centres = np.stack([(cx + 0.5) * cell, (cy + 0.5) * cell], axis=-1).reshape(-1, 1, 2)
    distance2 = ((centres - np.asarray(track_xy, np.float64)[None]) ** 2).sum(axis=-1)
    if mode == 'nearest':
        values = coefficients[np.argmin(distance2, axis=1)]
    else:
        weights = 1.0 / np.maximum(distance2, 1.0)
        values = weights @ coefficients / weights.sum(axis=1, keepdims=True)
    return values.reshape(rows, cols, 4)


def interleaved_lut(undistort_lut):
    """Return (lut_x, lut_y) as one (N, 2) float32 array: one cache line per event, not two."""
    if isinstance(undistort_lut, np.ndarray) and undistort_lut.ndim == 2 \
            and undistort_lut.shape[1] == 2 and undistort_lut.dtype == np.float32:
        return np.ascontiguousarray(undistort_lut)
    return np.stack([np.asarray(table, np.float32).ravel() for table in undistort_lut], axis=1)


def compensate(events, t_ref_ns, theta_ref, omega, grid, width, height, cell=1,
               undistort_lut=None, share_timestamps=True, out=None):
    """Return (compensated events, dropped count) for time-ordered ``events``.

    ``grid``: (rows, cols, 4) amplitude grid (see amplitude_grid) with ``cell`` pixels per cell;
    ``undistort_lut``: optional (lut_x, lut_y) of width*height undistorted positions, or the
    (width*height, 2) array of interleaved_lut (built once, as the pipeline does).
    ``share_timestamps=False`` recomputes sin/cos for every event (the reference speed).
    Events already outside the sensor are dropped and counted like those compensated off it.
    ``out``: an EVENT_DTYPE buffer of at least ``len(events)`` to write into (a stream reuses
    one instead of faulting in fresh memory per call); the result is then a view of it.
    """
    grid = np.ascontiguousarray(grid, np.float64)
    if grid.ndim != 3 or grid.shape[2] != 4:
        raise ValueError(f'amplitude grid must have shape (rows, cols, 4), got {grid.shape}')
    if undistort_lut is None:
        lut = np.zeros((0, 2), np.float32)
    else:
        lut = interleaved_lut(undistort_lut)
        if lut.shape[0] != width * height:
            raise ValueError(f'undistortion table must hold {width}x{height} entries')
    if out is None or out.dtype != EVENT_DTYPE or len(out) < len(events):
        out = np.empty(len(events), EVENT_DTYPE)
    if grid.shape[:2] == (1, 1) and undistort_lut is None and share_timestamps:
        a_x, b_x, a_y, b_y = (float(value) for value in grid[0, 0])
        count = _shift_kernel(
            np.ascontiguousarray(events).view(np.int64), np.int64(t_ref_ns), float(theta_ref),
            float(omega), a_x, b_x, a_y, b_y, int(width), int(height), out.view(np.int64))
        return out[:count], len(events) - count
    count = _compensate_kernel(
        events['x'], events['y'], events['p'], events['t'], np.int64(t_ref_ns),
        float(theta_ref), float(omega), grid, int(cell), int(width), int(height), lut,
        bool(share_timestamps), out['x'], out['y'], out['p'], out['t'])
    return out[:count], len(events) - count


@kernel(fast=True)
def _warped_variance_kernel(xs, ys, ts, t_ref, theta_ref, omega, a_x, b_x, a_y, b_y, width,
                            height, image):
    image[:, :] = 0.0
    for i in range(xs.shape[0]):
        theta = theta_ref + omega * ((ts[i] - t_ref) * 1e-9)
        s = np.sin(theta)
        c = np.cos(theta)
        fx = xs[i] - (a_x * s + b_x * c)
        fy = ys[i] - (a_y * s + b_y * c)
        x0 = int(np.floor(fx))
        y0 = int(np.floor(fy))
        if x0 < 0 or y0 < 0 or x0 + 1 >= width or y0 + 1 >= height:
            continue
        wx = fx - x0
        wy = fy - y0
        # bilinear votes keep the sharpness a smooth function of the coefficients
        image[y0, x0] += (1.0 - wx) * (1.0 - wy)
        image[y0, x0 + 1] += wx * (1.0 - wy)
        image[y0 + 1, x0] += (1.0 - wx) * wy
        image[y0 + 1, x0 + 1] += wx * wy
    total = 0.0
    total2 = 0.0
    for row in range(height):
        for col in range(width):
            total += image[row, col]
            total2 += image[row, col] * image[row, col]
    n = width * height
    return total2 / n - (total / n) ** 2


def warped_variance(events, t_ref_ns, theta_ref, omega, coefficients, width, height,
                    image=None):
    """Return the variance of the bilinear image of ``events`` moved by the given plane motion.

    ``coefficients`` = (a_x, b_x, a_y, b_y); sharper (higher) when they match the events' motion.
    """
    if image is None or image.shape != (height, width):
        image = np.zeros((height, width), np.float64)
    a_x, b_x, a_y, b_y = (float(value) for value in coefficients)
    return float(_warped_variance_kernel(
        events['x'], events['y'], events['t'], np.int64(t_ref_ns), float(theta_ref),
        float(omega), a_x, b_x, a_y, b_y, int(width), int(height), image))
