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

On the graph's hot paths the cloud is never built as a message object: :func:`events_to_cdr`
writes the serialized CDR bytes directly (the events copied once, straight from their arrays)
and :func:`cdr_to_events` finds the data inside received CDR bytes and returns a zero-copy view.
The CDR layout (XCDR1, 4-byte encapsulation header, then offsets aligned from byte 4):
``header.stamp`` int32 sec + uint32 nanosec, ``header.frame_id`` (uint32 length with the NUL,
the bytes, padding to 4), height, width, the fields sequence (uint32 count; per field name,
uint32 offset, uint8 datatype, 3 padding bytes, uint32 count), is_bigendian (1 byte, padding to
4), point_step, row_step, data (uint32 length, the bytes), is_dense (1 byte).
"""

import array
import struct
from typing import NamedTuple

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


def _check_layout(fields, point_step, is_bigendian, width, height, row_step, data_size):
    """Raise :class:`PointCloudLayoutError` unless these cloud values describe our layout."""
    expected = tuple((name, offset, datatype, 1) for name, offset, datatype in POINT_FIELDS)
    problems = []
    if fields != expected:
        problems.append(f'fields {fields} (expected {expected})')
    if point_step != POINT_STEP:
        problems.append(f'point_step {point_step} (expected {POINT_STEP})')
    if is_bigendian:
        problems.append('big-endian data')
    if row_step * height != data_size or data_size != width * height * POINT_STEP:
        problems.append(f'{data_size} data bytes for {width}x{height} points '
                        f'of {point_step} bytes with row_step {row_step}')
    if problems:
        message = 'PointCloud2 is not an event cloud: ' + '; '.join(problems)
        raise PointCloudLayoutError(message)


def check_layout(cloud):
    """Raise :class:`PointCloudLayoutError` unless ``cloud`` carries events in our layout."""
    fields = tuple((field.name, field.offset, field.datatype, field.count)
                   for field in cloud.fields)
    _check_layout(fields, cloud.point_step, cloud.is_bigendian, cloud.width, cloud.height,
                  cloud.row_step, len(cloud.data))


def pointcloud_to_events(cloud):
    """Return the events of ``cloud`` (rclpy message or rosbags record) as a zero-copy view.

    The view shares the message's buffer: copy it before the message is reused.
    """
    check_layout(cloud)
    return np.frombuffer(cloud.data, dtype=EVENT_DTYPE)


class EventCloud(NamedTuple):
    """The events, stamp (ns) and frame of one serialized event cloud."""

    events: np.ndarray
    stamp_ns: int
    frame_id: str


#: CDR encapsulation header of little-endian plain CDR (what ROS 2 sends).
_CDR_LITTLE_ENDIAN = b'\x00\x01\x00\x00'
_STAMP = struct.Struct('<iI')
_SIZE = struct.Struct('<II')
_STEPS = struct.Struct('<III')
_IS_DENSE = b'\x01'


def _padded(count):
    """Return the zero bytes that align ``count`` bytes to the next multiple of 4."""
    return bytes(-count % 4)


def _cdr_string(text):
    """Return ``text`` as a CDR string (length with NUL, bytes, NUL) padded to 4 bytes."""
    encoded = text.encode() + b'\x00'
    return struct.pack('<I', len(encoded)) + encoded + _padded(len(encoded))


def _cdr_fields():
    """Return the CDR bytes of the fields sequence and is_bigendian (false), padded to 4."""
    parts = [struct.pack('<I', len(POINT_FIELDS))]
    for name, offset, datatype in POINT_FIELDS:
        parts += [_cdr_string(name), struct.pack('<IB3xI', offset, datatype, 1)]
    return b''.join(parts) + b'\x00' + _padded(1)


#: The constant middle of every event cloud: fields and is_bigendian (start and end 4-aligned).
_FIELDS_CDR = _cdr_fields()


def events_to_cdr(events, stamp_ns, frame_id=''):
    """Return the serialized CDR ``sensor_msgs/PointCloud2`` carrying ``events``.

    ``events`` is an EVENT_DTYPE array or a sequence of them (sent as one cloud, in order); the
    events are copied once, into the returned bytes, which ``Publisher.publish`` sends as is.
    """
    chunks = [events] if isinstance(events, np.ndarray) else list(events)
    payloads = [_event_bytes(chunk) for chunk in chunks]
    size = sum(payload.size for payload in payloads)
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return b''.join([
        _CDR_LITTLE_ENDIAN, _STAMP.pack(sec, nanosec), _cdr_string(frame_id),
        _SIZE.pack(1, size // POINT_STEP), _FIELDS_CDR, _STEPS.pack(POINT_STEP, size, size),
        *payloads, _IS_DENSE])


class _CdrReader:
    """Read CDR values in order from a buffer, aligning offsets from the encapsulation end."""

    def __init__(self, view):
        """Check the encapsulation header of ``view`` and start after it."""
        self.view = view
        if len(view) < 4 or view[0] != 0 or view[1] not in (0, 1):
            message = f'not a plain CDR message (header {bytes(view[:4]).hex()})'
            raise PointCloudLayoutError(message)
        self.order = '<' if view[1] == 1 else '>'
        self.position = 4

    def values(self, layout):
        """Return the values of struct ``layout`` (no byte order) at the aligned position."""
        self.position += -self.position % 4
        unpacker = struct.Struct(self.order + layout)
        values = unpacker.unpack_from(self.view, self.position)
        self.position += unpacker.size
        return values

    def string(self):
        """Return the next CDR string."""
        (length,) = self.values('I')
        end = self.position + length
        if length == 0 or end > len(self.view):
            raise PointCloudLayoutError(f'CDR string of {length} bytes at {self.position} '
                                        f'runs past the {len(self.view)}-byte message')
        text = bytes(self.view[self.position:end - 1]).decode()
        self.position = end
        return text


def cdr_to_events(data):
    """Return the :class:`EventCloud` of serialized CDR PointCloud2 ``data``, zero copy.

    ``data`` is bytes or any buffer (a raw subscription's message); the events are a view of it.
    Raises :class:`PointCloudLayoutError` for truncated CDR or clouds not in the event layout.
    """
    view = memoryview(data).cast('B')
    reader = _CdrReader(view)
    try:
        sec, nanosec = reader.values('iI')
        frame_id = reader.string()
        height, width, field_count = reader.values('III')
        if field_count > len(view) // 16:
            raise PointCloudLayoutError(f'{field_count} point fields in a '
                                        f'{len(view)}-byte message')
        fields = []
        for _ in range(field_count):
            name = reader.string()
            fields.append((name, *reader.values('IBxxxI')))
        (is_bigendian,) = reader.values('?')
        point_step, row_step, data_size = reader.values('III')
    except (struct.error, UnicodeDecodeError) as error:
        raise PointCloudLayoutError(f'truncated or corrupt PointCloud2 CDR: {error}') from error
    start = reader.position
    if start + data_size + 1 > len(view):
        raise PointCloudLayoutError(f'PointCloud2 CDR of {len(view)} bytes is truncated: its '
                                    f'{data_size} data bytes start at {start}')
    _check_layout(tuple(fields), point_step, is_bigendian, width, height, row_step, data_size)
    events = np.frombuffer(view, EVENT_DTYPE, data_size // POINT_STEP, start)
    return EventCloud(events, sec * 1_000_000_000 + nanosec, frame_id)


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
