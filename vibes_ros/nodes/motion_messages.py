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

Harmonics: ``sensor_msgs/PointCloud2`` on ``/vibes/harmonics``, published just before each
motion estimate with the same stamp, one point per harmonic order k = 2..K (none for K = 1)
with FLOAT64 fields:

=================  ===========================================================================
field              meaning
=================  ===========================================================================
order              k
a_x, b_x           coefficients of sin(k theta(t)), cos(k theta(t)) on the x axis (px)
a_y, b_y           the same on the y axis
amplitude_x, _y    hypot(a, b) per axis (px)
phase_x, phase_y   phi_k at the stamp: the order's term is A_k sin(k omega (t - stamp) + phi_k)
=================  ===========================================================================

so the whole displacement is d(t) = sum over the motion's fundamental (k = 1) and these orders
of a_k sin(k theta(t)) + b_k cos(k theta(t)). A compensator takes the harmonics whose stamp
equals the motion estimate's.

Tracks: ``sensor_msgs/PointCloud2`` on ``/vibes/tracks``, one point per filtered track with
FLOAT32 fields id, x, y (rest position, px), amplitude_x, amplitude_y (px), phase_x, phase_y
(rad at the stamp), quality_x, quality_y (share of the track's motion its fit explains),
relative_depth (the track's amplitude over the dominant plane's: the inverse-depth ratio
Z_plane / Z_track, 1 on the dominant plane, 2 at half its depth) and relative_depth_std (its
standard deviation); point_step 44 bytes.
"""

import array

import numpy as np
from geometry_msgs.msg import TwistWithCovarianceStamped
from sensor_msgs.msg import PointCloud2, PointField

from vibes_ros.core.estimation.layouts import (
    harmonic_points, HARMONIC_DTYPE, plane_of_points, track_points)
from vibes_ros.nodes.common import ns_to_stamp, stamp_to_ns

#: Order of the six values in the twist and its covariance.
MOTION_FIELDS = ('a_x', 'b_x', 'a_y', 'b_y', 'theta', 'omega')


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


def _cloud(points, t_ns, frame_id, datatype):
    """Return a PointCloud2 of the structured array ``points`` (fields of one ``datatype``)."""
    dtype = points.dtype
    message = PointCloud2(height=1, width=len(points), is_bigendian=False,
                          point_step=dtype.itemsize, row_step=dtype.itemsize * len(points),
                          is_dense=True)
    ns_to_stamp(t_ns, message.header.stamp)
    message.header.frame_id = frame_id
    message.fields = [PointField(name=name, offset=dtype.fields[name][1], datatype=datatype,
                                 count=1) for name in dtype.names]
    data = array.array('B')
    data.frombytes(points.tobytes())
    message.data = data
    return message


def tracks_to_message(tracks, t_ns, frame_id):
    """Return the tracks cloud for pipeline ``Track`` objects."""
    return _cloud(track_points(tracks), t_ns, frame_id, PointField.FLOAT32)


def harmonics_to_message(t_ns, plane, theta, frame_id):
    """Return the harmonics cloud of plane coefficients (K, 4) at phase ``theta``."""
    return _cloud(harmonic_points(plane, theta), t_ns, frame_id, PointField.FLOAT64)


def message_to_harmonics(message):
    """Return ``(t_ref_ns, (K - 1, 4) coefficients of the orders 2..K)`` of a harmonics cloud."""
    points = np.frombuffer(bytes(message.data), HARMONIC_DTYPE, count=message.width)
    return stamp_to_ns(message.header.stamp), plane_of_points(points)
