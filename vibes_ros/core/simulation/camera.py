"""Pinhole camera with optional radial-tangential (radtan) distortion, as simulated."""

import dataclasses
import math

import numpy as np

#: IMX636 with the paper's 5 mm lens (VibES calibration): 1280x720, fx = fy, principal point.
IMX636_WIDTH, IMX636_HEIGHT = 1280, 720
IMX636_FOCAL_PX = 1047.56
IMX636_PRINCIPAL_PX = (641.74, 366.11)
#: radtan coefficients (k1, k2, p1, p2, k3) of the same calibration.
IMX636_DISTORTION = (-0.4353, 0.1981, 0.00103, -0.00042, 0.0)


class CameraModelError(ValueError):
    """Camera parameters out of range."""


@dataclasses.dataclass(frozen=True)
class CameraModel:
    """Intrinsics (pixels) and radtan distortion ``(k1, k2, p1, p2, k3)`` or ``None``."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: tuple = None

    def __post_init__(self):
        """Reject empty sensors and non-positive focal lengths."""
        if self.width <= 0 or self.height <= 0 or self.width > 2048 or self.height > 2048:
            message = f'sensor size {self.width}x{self.height} must be within 1..2048 per side'
            raise CameraModelError(message)
        if not (self.fx > 0 and self.fy > 0):
            message = f'focal lengths must be positive, got fx={self.fx}, fy={self.fy}'
            raise CameraModelError(message)
        if self.distortion is not None and len(self.distortion) != 5:
            message = f'radtan distortion needs 5 coefficients, got {len(self.distortion)}'
            raise CameraModelError(message)

    @classmethod
    def for_resolution(cls, width, height, distortion=False):
        """Return the IMX636 + 5 mm lens camera, rescaled to ``width`` x ``height``.

        The focal length scales with the height (same vertical field of view); the calibrated
        principal point is kept at 1280x720, elsewhere it is the image centre.
        """
        scale = height / IMX636_HEIGHT
        if (width, height) == (IMX636_WIDTH, IMX636_HEIGHT):
            cx, cy = IMX636_PRINCIPAL_PX
        else:
            cx, cy = (width - 1) / 2, (height - 1) / 2
        return cls(width=int(width), height=int(height), fx=IMX636_FOCAL_PX * scale,
                   fy=IMX636_FOCAL_PX * scale, cx=cx, cy=cy,
                   distortion=IMX636_DISTORTION if distortion else None)

    @property
    def vertical_fov_deg(self):
        """Return the vertical field of view of the pinhole model in degrees."""
        return math.degrees(2 * math.atan(self.height / 2 / self.fy))

    def distort(self, x_ideal, y_ideal):
        """Map ideal pinhole pixel coordinates to distorted sensor pixel coordinates."""
        x_ideal = np.asarray(x_ideal, dtype=float)
        y_ideal = np.asarray(y_ideal, dtype=float)
        if self.distortion is None:
            return x_ideal, y_ideal
        k1, k2, p1, p2, k3 = self.distortion
        xn = (x_ideal - self.cx) / self.fx
        yn = (y_ideal - self.cy) / self.fy
        r2 = xn * xn + yn * yn
        radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = xn * radial + 2 * p1 * xn * yn + p2 * (r2 + 2 * xn * xn)
        yd = yn * radial + p1 * (r2 + 2 * yn * yn) + 2 * p2 * xn * yn
        return xd * self.fx + self.cx, yd * self.fy + self.cy

    def undistort(self, x_sensor, y_sensor, iterations=20):
        """Map distorted sensor pixel coordinates to ideal pinhole coordinates (fixed point)."""
        x_sensor = np.asarray(x_sensor, dtype=float)
        y_sensor = np.asarray(y_sensor, dtype=float)
        if self.distortion is None:
            return x_sensor, y_sensor
        x_ideal, y_ideal = x_sensor.copy(), y_sensor.copy()
        for _ in range(iterations):
            x_dist, y_dist = self.distort(x_ideal, y_ideal)
            x_ideal += x_sensor - x_dist
            y_ideal += y_sensor - y_dist
        return x_ideal, y_ideal

    def ideal_pixel_map(self):
        """Return float64 arrays (height*width,) of the ideal coordinates of each pixel centre."""
        y_grid, x_grid = np.mgrid[0:self.height, 0:self.width]
        x_ideal, y_ideal = self.undistort(x_grid.ravel().astype(float),
                                          y_grid.ravel().astype(float))
        return x_ideal, y_ideal

    def to_dict(self):
        """Return the camera as a JSON-ready dict."""
        return {'width': self.width, 'height': self.height, 'fx': self.fx, 'fy': self.fy,
                'cx': self.cx, 'cy': self.cy,
                'distortion': list(self.distortion) if self.distortion is not None else None}
