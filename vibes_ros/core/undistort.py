"""Per-pixel undistortion lookup table for the radial-tangential (radtan, OpenCV) lens model.

``D = [k1, k2, p1, p2, k3]``; a distorted normalised point x_d relates to the undistorted x by
x_d = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + [2 p1 x y + p2 (r^2 + 2 x^2),
p1 (r^2 + 2 y^2) + 2 p2 x y].
The table inverts this by fixed-point iteration for every pixel once.
"""

import numpy as np

#: Fixed-point iterations; the radtan inverse converges to < 1e-6 px for IMX636-like lenses.
ITERATIONS = 20


def distort_points(x, y, distortion):
    """Return the distorted normalised coordinates of undistorted (x, y)."""
    k1, k2, p1, p2, k3 = distortion
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    return (x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y)


def undistortion_lut(width, height, fx, fy, cx, cy, distortion):
    """Return (lut_x, lut_y): float32 (height, width) undistorted pixel positions per pixel."""
    if len(distortion) != 5:
        raise ValueError(f'radtan needs 5 coefficients [k1, k2, p1, p2, k3], got {distortion}')
    v, u = np.mgrid[0:height, 0:width].astype(np.float64)
    xd, yd = (u - cx) / fx, (v - cy) / fy
    k1, k2, p1, p2, k3 = distortion
    x, y = xd.copy(), yd.copy()
    for _ in range(ITERATIONS):
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        tangential_x = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
        tangential_y = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
        x = (xd - tangential_x) / radial
        y = (yd - tangential_y) / radial
    return (x * fx + cx).astype(np.float32), (y * fy + cy).astype(np.float32)


def lut_from_params(compensation_params, width, height):
    """Return the undistortion table of CompensationParams, or None when it is switched off."""
    if not compensation_params.undistort:
        return None
    p = compensation_params
    return undistortion_lut(width, height, p.fx, p.fy, p.cx, p.cy, p.distortion)
