"""Point layouts of the tracks and harmonics clouds that the tracker node and ``vibes process``
publish (sensor_msgs/PointCloud2; message mapping in vibes_ros/nodes/motion_messages.py)."""

import numpy as np

from vibes_ros.core.estimation import harmonics

#: One point per filtered track (FLOAT32).
TRACK_DTYPE = np.dtype([(name, '<f4') for name in (
    'id', 'x', 'y', 'amplitude_x', 'amplitude_y', 'phase_x', 'phase_y', 'quality_x',
    'quality_y', 'relative_depth', 'relative_depth_std')])
#: One point per harmonic order k >= 2 (FLOAT64).
HARMONIC_DTYPE = np.dtype([(name, '<f8') for name in (
    'order', 'a_x', 'b_x', 'a_y', 'b_y', 'amplitude_x', 'amplitude_y', 'phase_x', 'phase_y')])


def track_points(tracks):
    """Return the TRACK_DTYPE points of pipeline ``Track`` objects."""
    points = np.zeros(len(tracks), TRACK_DTYPE)
    for index, track in enumerate(tracks):
        points[index] = (track.id, track.x, track.y, *track.amplitude_px, *track.phase_rad,
                         *track.quality, track.relative_depth, track.relative_depth_std)
    return points


def harmonic_points(plane, theta):
    """Return the HARMONIC_DTYPE points of orders k >= 2 of plane coefficients (K, 4)."""
    plane = np.asarray(plane, np.float64).reshape(-1, harmonics.PLANE_COLUMNS)
    points = np.zeros(max(len(plane) - 1, 0), HARMONIC_DTYPE)
    amplitudes = harmonics.amplitudes(plane)
    phases = harmonics.phases(plane, theta)
    for k in range(1, len(plane)):
        points[k - 1] = (k + 1, *plane[k], *amplitudes[k], *phases[k])
    return points


def plane_of_points(points):
    """Return the (K - 1, 4) coefficients of the orders 2..K held by harmonics points."""
    points = points[np.argsort(points['order'])]
    return np.stack([points[name] for name in ('a_x', 'b_x', 'a_y', 'b_y')], axis=1)
