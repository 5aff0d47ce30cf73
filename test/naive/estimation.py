"""Plain-numpy / pure-Python twins of the estimation kernels, written for clarity, not speed."""

import math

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


class HasteOracle:
    """One HASTE tracker recomputing every hypothesis score from scratch for every event."""

    def __init__(self, x, y, lut, hypotheses, patch_size, window_size, angle, template_update,
                 hysteresis, sample_interval_ns, t0=0):
        """Start the tracker at (x, y) with the kernel's table and settings."""
        self.cx, self.cy = int(x), int(y)
        self.lut, self.hypotheses = lut, hypotheses
        self.patch_size, self.window_size = patch_size, window_size
        self.radius = patch_size // 2 - 1
        self.gate = patch_size // 2 - 3
        self.angle, self.update, self.hysteresis = angle, template_update, hysteresis
        self.interval = sample_interval_ns
        self.window = []
        self.template = None
        self.last_sample = t0
        self.samples = []

    def _image(self, h):
        image = np.zeros(self.patch_size ** 2)
        for x, y, _ in self.window:
            lx, ly = x - self.cx + self.radius, y - self.cy + self.radius
            if 0 <= lx <= 2 * self.radius and 0 <= ly <= 2 * self.radius:
                q = self.lut[h, ly, lx]
                if q >= 0:
                    image[q] += 1.0
        return image

    def _scores(self):
        return np.array([((self.template - self._image(h) / self.window_size) ** 2).sum()
                         for h in range(len(self.hypotheses))])

    def _rotate(self, angle):
        size, half = self.patch_size, self.patch_size // 2
        old = self.template.reshape(size, size)
        new = np.zeros((size, size))
        cos_a, sin_a = math.cos(-angle), math.sin(-angle)
        for ty in range(size):
            for tx in range(size):
                sx = cos_a * (tx - half) - sin_a * (ty - half) + half
                sy = sin_a * (tx - half) + cos_a * (ty - half) + half
                x0, y0 = math.floor(sx), math.floor(sy)
                for yy, wy in ((y0, 1 - (sy - y0)), (y0 + 1, sy - y0)):
                    for xx, wx in ((x0, 1 - (sx - x0)), (x0 + 1, sx - x0)):
                        if 0 <= xx < size and 0 <= yy < size:
                            new[ty, tx] += wx * wy * old[yy, xx]
        self.template = new.ravel()

    def feed(self, x, y, t):
        """Process one event."""
        x, y = int(x), int(y)
        if abs(x - self.cx) > self.gate or abs(y - self.cy) > self.gate:
            return
        self.window.append((x, y, int(t)))
        if self.template is None:
            if len(self.window) == self.window_size:
                self.template = self._image(0) / self.window_size
                self.last_sample = int(t)
            return
        if len(self.window) > self.window_size:
            self.window.pop(0)
        scores = self._scores()
        best = int(np.argmin(scores))
        if best != 0 and scores[best] < (1.0 - self.hysteresis) * scores[0]:
            dx, dy, spin = self.hypotheses[best]
            if spin:
                self._rotate(spin * self.angle)
            else:
                self.cx, self.cy = self.cx + int(dx), self.cy + int(dy)
            self.template = ((1.0 - self.update) * self.template
                             + self.update * self._image(0) / self.window_size)
            scores = self._scores()
        if int(t) - self.last_sample >= self.interval:
            self.last_sample = int(t)
            t_mean = sum(event[2] for event in self.window) // self.window_size
            self.samples.append((t_mean, self.cx + _parabola(scores[2], scores[0], scores[1]),
                                 self.cy + _parabola(scores[4], scores[0], scores[3])))


def _parabola(minus, centre, plus):
    rise = max(minus, plus) - centre
    if rise <= 1e-12:
        return 0.0
    return min(1.0, max(-1.0, 0.5 * (minus - plus) / rise))


def harmonic_prediction(x, start, orders):
    """Return sum_k x[a_k] sin(k theta) + x[b_k] cos(k theta) + x[c] of one axis block."""
    value = x[start + 2 * orders]
    for k in range(1, orders + 1):
        value += (x[start + 2 * k - 2] * math.sin(k * x[0])
                  + x[start + 2 * k - 1] * math.cos(k * x[0]))
    return value


def ekf_filter(x, P, t_ns, samples, slots, ekf_params, orders):
    """Run a dense EKF of the harmonic model over samples; return (x, P, t_ns, rejected).

    Written apart from the module: its own state layout arithmetic, process noise, a numerical
    Jacobian (central differences) and the plain covariance update P = P - K S K'.
    """
    x, P = np.array(x, float), np.array(P, float)
    n = len(x)
    per_axis = 2 * orders + 1
    rates = np.array([ekf_params.q_theta, ekf_params.q_omega]
                     + ([ekf_params.q_ab] * (2 * orders) + [ekf_params.q_c]) * 2
                     * ((n - 2) // (2 * per_axis)))
    rejected = 0
    for sample in np.sort(samples, order='t', kind='stable'):
        slot = slots.get(int(sample['id']), -1)
        if slot < 0:
            continue
        dt = (int(sample['t']) - t_ns) * 1e-9
        F = np.eye(n)
        F[0, 1] = dt
        x = F @ x
        P = F @ P @ F.T + np.diag(rates * abs(dt))
        t_ns = int(sample['t'])
        for axis, z in ((0, sample['x']), (1, sample['y'])):
            start = 2 + 2 * per_axis * slot + per_axis * axis
            h = harmonic_prediction(x, start, orders)
            H = np.zeros(n)
            for i in [0] + list(range(start, start + per_axis)):
                step = np.zeros(n)
                step[i] = 1e-6
                H[i] = (harmonic_prediction(x + step, start, orders)
                        - harmonic_prediction(x - step, start, orders)) / 2e-6
            S = H @ P @ H + ekf_params.r
            if (z - h) ** 2 > ekf_params.gate ** 2 * S:
                rejected += 1
                continue
            K = P @ H / S
            x = x + K * (z - h)
            P = P - S * np.outer(K, K)
    return x, P, t_ns, rejected


def direct_periodogram(t_s, values, omegas):
    """Return sum over rows of |sum_j v_j exp(-i omega t_j)|^2 / M^2 by direct summation."""
    phase = np.exp(-1j * np.outer(omegas, t_s))
    return (np.abs(phase @ values.T) ** 2).sum(axis=1) / len(t_s) ** 2


def plane_displacement(coefficients, theta):
    """Return (d_x, d_y) of (K, 4) rows a_x, b_x, a_y, b_y per order at phases ``theta``."""
    rows = np.reshape(coefficients, (-1, 4))
    theta = np.asarray(theta, float)
    dx, dy = np.zeros(theta.shape), np.zeros(theta.shape)
    for k, (a_x, b_x, a_y, b_y) in enumerate(rows, start=1):
        dx = dx + a_x * np.sin(k * theta) + b_x * np.cos(k * theta)
        dy = dy + a_y * np.sin(k * theta) + b_y * np.cos(k * theta)
    return dx, dy


def warped_variance(events, t_ref_ns, theta_ref, omega, coefficients, width, height):
    """Return the variance of the bilinear image of events moved back by the plane motion."""
    theta = theta_ref + omega * (events['t'] - t_ref_ns) * 1e-9
    dx, dy = plane_displacement(coefficients, theta)
    fx = events['x'] - dx
    fy = events['y'] - dy
    x0, y0 = np.floor(fx).astype(np.int64), np.floor(fy).astype(np.int64)
    keep = (x0 >= 0) & (y0 >= 0) & (x0 + 1 < width) & (y0 + 1 < height)
    x0, y0 = x0[keep], y0[keep]
    wx, wy = fx[keep] - x0, fy[keep] - y0
    image = np.zeros((height, width))
    for dy, dx, weight in ((0, 0, (1 - wx) * (1 - wy)), (0, 1, wx * (1 - wy)),
                           (1, 0, (1 - wx) * wy), (1, 1, wx * wy)):
        np.add.at(image, (y0 + dy, x0 + dx), weight)
    return float(image.var())


def detrended(t_ns, x, y, omega_min=None):
    """Return (2, M) x and y minus a least-squares line and, with ``omega_min``, minus the mean
    of the samples within half a period pi / omega_min either side, sample by sample."""
    t_s = (np.asarray(t_ns) - t_ns[0]) * 1e-9
    out = []
    for values in (np.asarray(x, float), np.asarray(y, float)):
        slope, intercept = np.polyfit(t_s, values, 1)
        values = values - (slope * t_s + intercept)
        if omega_min is not None:
            half = math.pi / omega_min
            values = np.array([value - values[np.abs(t_s - t) <= half].mean()
                               for t, value in zip(t_s, values)])
        out.append(values)
    return np.array(out)
