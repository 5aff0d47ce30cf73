"""Plain twins of vibes_ros.core.compensation: compensating events, the amplitude grid."""

import numpy as np

from vibes_ros.core.events import EVENT_DTYPE


def compensate(events, t_ref_ns, theta_ref, omega, grid, width, height, cell=1, lut=None):
    """Return (compensated events, dropped) computing sin/cos for every event, vectorised.

    ``grid``: (rows, cols, K, 4) harmonic coefficients per cell, or (rows, cols, 4) of one sine.
    """
    theta = theta_ref + omega * (events['t'] - t_ref_ns) * 1e-9
    x = events['x'].astype(np.int64)
    y = events['y'].astype(np.int64)
    grid = np.asarray(grid, float)
    grid = grid.reshape(grid.shape[0], grid.shape[1], -1, 4)
    rows = np.minimum(y // cell, grid.shape[0] - 1) if grid.shape[0] > 1 else np.zeros_like(y)
    cols = np.minimum(x // cell, grid.shape[1] - 1) if grid.shape[1] > 1 else np.zeros_like(x)
    coefficients = grid[rows, cols]                     # (N, K, 4)
    pixel = np.where((x < width) & (y < height), y * width + x, 0)
    fx = x.astype(np.float64) if lut is None else lut[0].ravel()[pixel].astype(np.float64)
    fy = y.astype(np.float64) if lut is None else lut[1].ravel()[pixel].astype(np.float64)
    dx, dy = np.zeros(len(events)), np.zeros(len(events))
    for k in range(1, coefficients.shape[1] + 1):
        sine, cosine = np.sin(k * theta), np.cos(k * theta)
        dx += coefficients[:, k - 1, 0] * sine + coefficients[:, k - 1, 1] * cosine
        dy += coefficients[:, k - 1, 2] * sine + coefficients[:, k - 1, 3] * cosine
    nx = np.floor(fx - dx + 0.5)
    ny = np.floor(fy - dy + 0.5)
    keep = (nx >= 0) & (ny >= 0) & (nx < width) & (ny < height) & (x < width) & (y < height)
    out = np.zeros(int(keep.sum()), EVENT_DTYPE)
    out['x'], out['y'] = nx[keep], ny[keep]
    out['p'], out['t'] = events['p'][keep], events['t'][keep]
    return out, int((~keep).sum())


def amplitude_grid(track_xy, coefficients, width, height, cell, mode):
    """Return the (rows, cols, 4) grid, one cell centre and one track at a time.

    ``nearest``: the coefficients of the closest track (the first of equals);
    ``interpolated``: their mean weighted by 1 / d^2, d counted as at least 1 pixel.
    """
    rows, cols = (height + cell - 1) // cell, (width + cell - 1) // cell
    grid = np.zeros((rows, cols, 4))
    for row in range(rows):
        for col in range(cols):
            centre_x, centre_y = (col + 0.5) * cell, (row + 0.5) * cell
            squared = [(x - centre_x) ** 2 + (y - centre_y) ** 2 for x, y in track_xy]
            if mode == 'nearest':
                grid[row, col] = coefficients[squared.index(min(squared))]
                continue
            weights = [1.0 / max(d2, 1.0) for d2 in squared]
            total = sum(weights)
            grid[row, col] = [sum(w * c[i] for w, c in zip(weights, coefficients)) / total
                              for i in range(4)]
    return grid
