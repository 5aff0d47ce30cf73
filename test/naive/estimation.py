"""Plain-numpy / pure-Python twins of the estimation kernels, written for clarity, not speed."""

import math

import numpy as np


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


def warped_image(events, t_ref_ns, theta_ref, omega, coefficients, width, height, scale=1.0):
    """Return the bilinear image of events moved back by the plane motion.

    ``scale``: the image's pixels per sensor pixel (at least 2 x 2 pixels).
    """
    theta = theta_ref + omega * (events['t'] - t_ref_ns) * 1e-9
    dx, dy = plane_displacement(coefficients, theta)
    fx = (events['x'] - dx) * scale
    fy = (events['y'] - dy) * scale
    width, height = max(int(width * scale), 2), max(int(height * scale), 2)
    x0, y0 = np.floor(fx).astype(np.int64), np.floor(fy).astype(np.int64)
    keep = (x0 >= 0) & (y0 >= 0) & (x0 + 1 < width) & (y0 + 1 < height)
    x0, y0 = x0[keep], y0[keep]
    wx, wy = fx[keep] - x0, fy[keep] - y0
    image = np.zeros((height, width))
    for dy, dx, weight in ((0, 0, (1 - wx) * (1 - wy)), (0, 1, wx * (1 - wy)),
                           (1, 0, (1 - wx) * wy), (1, 1, wx * wy)):
        np.add.at(image, (y0 + dy, x0 + dx), weight)
    return image


def warped_variance(events, t_ref_ns, theta_ref, omega, coefficients, width, height):
    """Return the variance of the bilinear image of events moved back by the plane motion."""
    return float(warped_image(events, t_ref_ns, theta_ref, omega, coefficients, width,
                              height).var())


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
