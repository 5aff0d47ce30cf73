"""IMU samples (``IMU_DTYPE``: ns, m/s^2, rad/s) -> ``sensor_msgs/Imu``, rclpy or bag records."""

import numpy as np

from msg_adapters.typestore import make_header, message_types

IMU = 'sensor_msgs/msg/Imu'

#: Covariance of a field that is not measured (sensor_msgs/Imu: element 0 is -1).
_UNKNOWN = np.array([-1.0] + [0.0] * 8)


def imu_message(sample, frame_id, *, record=False):
    """Return the sensor_msgs/Imu of one IMU_DTYPE ``sample`` (no orientation; its time)."""
    types = message_types(['geometry_msgs/msg/Quaternion', 'geometry_msgs/msg/Vector3', IMU],
                          record)
    vector = types['Vector3']
    return types['Imu'](
        header=make_header(int(sample['t']), frame_id, record),
        orientation=types['Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0),
        orientation_covariance=_UNKNOWN.copy(),
        angular_velocity=vector(x=float(sample['gx']), y=float(sample['gy']),
                                z=float(sample['gz'])),
        angular_velocity_covariance=np.zeros(9),
        linear_acceleration=vector(x=float(sample['ax']), y=float(sample['ay']),
                                   z=float(sample['az'])),
        linear_acceleration_covariance=np.zeros(9))
