"""The motion estimate and the tracks on standard message types that plot tools understand.

Motion estimate: ``geometry_msgs/TwistWithCovarianceStamped`` on ``/vibes/motion``. The
displacement of the global image plane at any time t is

    theta(t) = theta + omega (t - stamp)
    d_x(t) = a_x sin(theta(t)) + b_x cos(theta(t))
    d_y(t) = a_y sin(theta(t)) + b_y cos(theta(t))      (pixels)

=================  ===========  ===========================================================
field              symbol       meaning
=================  ===========  ===========================================================
header.stamp       t_ref        time the phase refers to (event time, ns)
twist.linear.x     a_x          sine coefficient, x axis (px)
twist.linear.y     b_x          cosine coefficient, x axis (px)
twist.linear.z     a_y          sine coefficient, y axis (px)
twist.angular.x    b_y          cosine coefficient, y axis (px)
twist.angular.y    theta        phase at the stamp (rad)
twist.angular.z    omega        angular frequency (rad/s); frequency = omega / 2 pi
covariance         P            6x6 row-major in the order above; the EKF's variances on the
                                diagonal (coefficients: of the mean over tracks)
=================  ===========  ===========================================================

While the estimator is not tracking (no vibration found yet, or the camera is still) the
coefficients are published as zero, so a compensator leaves events unchanged.
Amplitude per axis is hypot(a, b); the diagnostics carry it and the frequency in Hz.

Tracks: ``sensor_msgs/PointCloud2`` on ``/vibes/tracks``, one point per filtered track with
FLOAT32 fields id, x, y (rest position, px), amplitude_x, amplitude_y (px), phase_x, phase_y
(rad at the stamp).
"""

import array

import numpy as np
from geometry_msgs.msg import TwistWithCovarianceStamped
from sensor_msgs.msg import PointCloud2, PointField

from vibes_ros.nodes.common import ns_to_stamp, stamp_to_ns

#: Order of the six values in the twist and its covariance.
MOTION_FIELDS = ('a_x', 'b_x', 'a_y', 'b_y', 'theta', 'omega')

#: Point layout of the tracks cloud.
TRACK_DTYPE = np.dtype([(name, '<f4') for name in (
    'id', 'x', 'y', 'amplitude_x', 'amplitude_y', 'phase_x', 'phase_y')])


def motion_to_message(t_ns, values, variances, frame_id):
    """Return the TwistWithCovarianceStamped for ``values`` in :data:`MOTION_FIELDS` order."""
    message = TwistWithCovarianceStamped()
    ns_to_stamp(t_ns, message.header.stamp)
    message.header.frame_id = frame_id
    a_x, b_x, a_y, b_y, theta, omega = (float(value) for value in values)
    twist = message.twist.twist
    twist.linear.x, twist.linear.y, twist.linear.z = a_x, b_x, a_y
    twist.angular.x, twist.angular.y, twist.angular.z = b_y, theta, omega
    covariance = np.zeros((6, 6))
    covariance[np.diag_indices(6)] = variances
    message.twist.covariance = covariance.ravel().tolist()
    return message


def message_to_motion(message):
    """Return ``(t_ref_ns, omega, theta, (a_x, b_x, a_y, b_y))`` from a motion message."""
    twist = message.twist.twist
    coefficients = (twist.linear.x, twist.linear.y, twist.linear.z, twist.angular.x)
    return stamp_to_ns(message.header.stamp), twist.angular.z, twist.angular.y, coefficients


def tracks_to_message(tracks, t_ns, frame_id):
    """Return the tracks cloud for pipeline ``Track`` objects."""
    points = np.zeros(len(tracks), TRACK_DTYPE)
    for index, track in enumerate(tracks):
        points[index] = (track.id, track.x, track.y, *track.amplitude_px, *track.phase_rad)
    message = PointCloud2(height=1, width=len(tracks), is_bigendian=False,
                          point_step=TRACK_DTYPE.itemsize,
                          row_step=TRACK_DTYPE.itemsize * len(tracks), is_dense=True)
    ns_to_stamp(t_ns, message.header.stamp)
    message.header.frame_id = frame_id
    message.fields = [PointField(name=name, offset=TRACK_DTYPE.fields[name][1],
                                 datatype=PointField.FLOAT32, count=1)
                      for name in TRACK_DTYPE.names]
    data = array.array('B')
    data.frombytes(points.tobytes())
    message.data = data
    return message
