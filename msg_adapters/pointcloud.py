"""Events <-> ``sensor_msgs/PointCloud2``: the carrier of events on the package's live topics.

One point is one :data:`~vibes_ros.core.events.EVENT_DTYPE` record, byte for byte, so sending is
one buffer copy and receiving is a zero-copy ``np.frombuffer`` view. PointCloud2 has no 64-bit
field type, so the nanosecond time travels as two UINT32 halves of its two's-complement bits:

=====  ======  ======
field  type    offset
=====  ======  ======
x      UINT16  0
y      UINT16  2
p      INT8    4
t_lo   UINT32  8
t_hi   UINT32  12
=====  ======  ======

``t = t_hi << 32 | t_lo``; point_step 16, height 1, width = number of events, little-endian,
is_dense true. The sensor size is not in the cloud: it travels on a ``sensor_msgs/CameraInfo``
topic (see :func:`camera_info`).
"""

import array

import numpy as np

from msg_adapters.typestore import make_header, message_types
from vibes_ros.core.events import EVENT_DTYPE

# PointField datatype codes (sensor_msgs/PointField constants).
INT8 = 1
UINT16 = 4
UINT32 = 6

#: (name, offset, datatype) of every point field, in order.
POINT_FIELDS = (
    ('x', 0, UINT16),
    ('y', 2, UINT16),
    ('p', 4, INT8),
    ('t_lo', 8, UINT32),
    ('t_hi', 12, UINT32),
)

#: Bytes per point: one event record.
POINT_STEP = EVENT_DTYPE.itemsize


class PointCloudLayoutError(ValueError):
    """A PointCloud2 does not carry events in the package's layout."""


def _event_bytes(events):
    """Return the events' bytes as a contiguous uint8 view (a copy only if not contiguous)."""
    events = np.ascontiguousarray(events, dtype=EVENT_DTYPE)
    return events.view(np.uint8)


def _build_cloud(events, stamp_ns, frame_id, record):
    """Build a PointCloud2 (rclpy message or rosbags record) carrying ``events``."""
    types = message_types(['sensor_msgs/msg/PointField', 'sensor_msgs/msg/PointCloud2'], record)
    payload = _event_bytes(events)
    if record:
        data = payload
    else:
        # rclpy copies an array.array in one step; a numpy array is copied element by element.
        data = array.array('B')
        data.frombytes(payload)
    count = payload.size // POINT_STEP
    fields = [types['PointField'](name=name, offset=offset, datatype=datatype, count=1)
              for name, offset, datatype in POINT_FIELDS]
    return types['PointCloud2'](
        header=make_header(stamp_ns, frame_id, record), height=1, width=count, fields=fields,
        is_bigendian=False, point_step=POINT_STEP, row_step=POINT_STEP * count, data=data,
        is_dense=True)


def events_to_pointcloud(events, stamp_ns, frame_id='', *, record=False):
    """Pack ``events`` into a PointCloud2 stamped ``stamp_ns`` (ns) in frame ``frame_id``.

    Returns an rclpy ``sensor_msgs.msg.PointCloud2``, or a rosbags record with ``record=True``.
    """
    return _build_cloud(events, stamp_ns, frame_id, record)


def check_layout(cloud):
    """Raise :class:`PointCloudLayoutError` unless ``cloud`` carries events in our layout."""
    fields = tuple((field.name, field.offset, field.datatype, field.count)
                   for field in cloud.fields)
    expected = tuple((name, offset, datatype, 1) for name, offset, datatype in POINT_FIELDS)
    problems = []
    if fields != expected:
        problems.append(f'fields {fields} (expected {expected})')
    if cloud.point_step != POINT_STEP:
        problems.append(f'point_step {cloud.point_step} (expected {POINT_STEP})')
    if cloud.is_bigendian:
        problems.append('big-endian data')
    count = cloud.width * cloud.height
    if cloud.row_step * cloud.height != len(cloud.data) or len(cloud.data) != count * POINT_STEP:
        problems.append(f'{len(cloud.data)} data bytes for {cloud.width}x{cloud.height} points '
                        f'of {cloud.point_step} bytes with row_step {cloud.row_step}')
    if problems:
        message = 'PointCloud2 is not an event cloud: ' + '; '.join(problems)
        raise PointCloudLayoutError(message)


def pointcloud_to_events(cloud):
    """Return the events of ``cloud`` (rclpy message or rosbags record) as a zero-copy view.

    The view shares the message's buffer: copy it before the message is reused.
    """
    check_layout(cloud)
    return np.frombuffer(cloud.data, dtype=EVENT_DTYPE)


def camera_info(width, height, stamp_ns=0, frame_id='', *, intrinsics=None, distortion=(),
                distortion_model='plumb_bob', record=False):
    """Build a ``sensor_msgs/CameraInfo`` announcing the sensor size (and calibration if known).

    ``intrinsics`` is ``(fx, fy, cx, cy)`` or None (K, P all zero: uncalibrated).
    """
    types = message_types(['sensor_msgs/msg/CameraInfo', 'sensor_msgs/msg/RegionOfInterest'],
                          record)
    fx, fy, cx, cy = intrinsics if intrinsics is not None else (0.0, 0.0, 0.0, 0.0)
    k = np.array([fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0 if intrinsics else 0.0])
    p = np.array([fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0 if intrinsics else 0.0, 0.0])
    r = np.eye(3).ravel()
    # rosbags holds float64[] as numpy arrays; rclpy takes an array.array for unbounded arrays.
    d = np.asarray(distortion, dtype=np.float64) if record else array.array('d', distortion)
    roi = types['RegionOfInterest'](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
    return types['CameraInfo'](
        header=make_header(stamp_ns, frame_id, record), height=int(height), width=int(width),
        distortion_model=distortion_model, d=d, k=k,
        r=r, p=p, binning_x=0, binning_y=0, roi=roi)
