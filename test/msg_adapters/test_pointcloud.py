"""Events <-> PointCloud2: the wire layout, zero-copy receive, rclpy and bag records alike."""

import array

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import PointCloud2, PointField

from msg_adapters.pointcloud import (
    camera_info, cdr_to_events, events_to_cdr, events_to_pointcloud, POINT_STEP,
    pointcloud_to_events, PointCloudLayoutError)
from msg_adapters.typestore import CAMERA_INFO, get_typestore, POINTCLOUD2, time_to_ns
from vibes_ros.core.events import EVENT_DTYPE, make_events


def random_events(count, seed=0):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.integers(-2**40, 2**62, count))
    return make_events(rng.integers(0, 1280, count), rng.integers(0, 720, count),
                       rng.integers(0, 2, count), t)


def test_fields_describe_the_documented_layout():
    cloud = events_to_pointcloud(random_events(3), 5, 'camera')
    layout = [(f.name, f.offset, f.datatype, f.count) for f in cloud.fields]
    assert layout == [('x', 0, PointField.UINT16, 1), ('y', 2, PointField.UINT16, 1),
                      ('p', 4, PointField.INT8, 1), ('t_lo', 8, PointField.UINT32, 1),
                      ('t_hi', 12, PointField.UINT32, 1)]
    assert (cloud.point_step, cloud.height, cloud.width, cloud.row_step) == (16, 1, 3, 48)
    assert cloud.is_dense and not cloud.is_bigendian
    assert isinstance(cloud.data, array.array)


def test_time_halves_recombine_to_the_nanosecond_time():
    events = random_events(50, seed=1)
    cloud = events_to_pointcloud(events, 0)
    words = np.frombuffer(cloud.data, dtype='<u4').reshape(-1, 4)
    t_lo, t_hi = words[:, 2].astype(np.uint64), words[:, 3].astype(np.uint64)
    assert np.array_equal(((t_hi << np.uint64(32)) | t_lo).view(np.int64), events['t'])


@pytest.mark.parametrize('count', [0, 1, 1000])
def test_rclpy_round_trip_through_cdr(count):
    events = random_events(count, seed=count)
    cloud = events_to_pointcloud(events, 1_691_878_988_653_097_653, 'camera')
    received = deserialize_message(serialize_message(cloud), PointCloud2)
    assert time_to_ns(received.header.stamp) == 1_691_878_988_653_097_653
    assert received.header.frame_id == 'camera'
    decoded = pointcloud_to_events(received)
    assert decoded.dtype == EVENT_DTYPE
    assert np.array_equal(decoded, events)


def test_receive_is_a_view_of_the_message_buffer():
    cloud = events_to_pointcloud(random_events(10), 0)
    events = pointcloud_to_events(cloud)
    cloud.data[0:2] = array.array('B', [77, 0])  # x of the first event
    assert events['x'][0] == 77


def test_record_round_trip_and_rclpy_interoperate():
    events = random_events(200, seed=3)
    typestore = get_typestore()
    record = events_to_pointcloud(events, 42, 'camera', record=True)
    raw = typestore.serialize_cdr(record, POINTCLOUD2)
    assert np.array_equal(pointcloud_to_events(typestore.deserialize_cdr(raw, POINTCLOUD2)),
                          events)
    # rclpy reads the record's CDR bytes as the same cloud.
    received = deserialize_message(bytes(raw), PointCloud2)
    assert np.array_equal(pointcloud_to_events(received), events)


def test_non_contiguous_events_are_packed():
    events = random_events(20, seed=4)[::2]
    assert np.array_equal(pointcloud_to_events(events_to_pointcloud(events, 0)), events)


def foreign_cloud():
    """Return a lidar-style xyz float cloud."""
    fields = [PointField(name=name, offset=4 * i, datatype=PointField.FLOAT32, count=1)
              for i, name in enumerate('xyz')]
    data = array.array('B', bytes(12 * 4))
    return PointCloud2(height=1, width=4, fields=fields, point_step=12, row_step=48, data=data)


def test_cloud_with_other_fields_is_a_clear_error():
    with pytest.raises(PointCloudLayoutError, match='not an event cloud: fields'):
        pointcloud_to_events(foreign_cloud())


def test_truncated_data_is_a_clear_error():
    cloud = events_to_pointcloud(random_events(4), 0)
    cloud.data = cloud.data[:-3]
    with pytest.raises(PointCloudLayoutError, match='61 data bytes'):
        pointcloud_to_events(cloud)


def test_big_endian_cloud_is_a_clear_error():
    cloud = events_to_pointcloud(random_events(4), 0)
    cloud.is_bigendian = True
    with pytest.raises(PointCloudLayoutError, match='big-endian'):
        pointcloud_to_events(cloud)


def test_point_step_equals_the_event_record():
    assert POINT_STEP == EVENT_DTYPE.itemsize == 16


def test_camera_info_carries_size_and_calibration():
    info = camera_info(1280, 720, 7, 'camera', intrinsics=(1047.56, 1047.56, 641.74, 366.11),
                       distortion=(-0.4353, 0.1981, 0.00103, -0.00042, 0.0))
    assert (info.width, info.height) == (1280, 720)
    assert info.k[0] == 1047.56 and info.k[2] == 641.74 and info.k[8] == 1.0
    assert list(info.d)[:2] == [-0.4353, 0.1981]
    record = camera_info(1280, 720, 7, 'camera', record=True)
    typestore = get_typestore()
    back = typestore.deserialize_cdr(typestore.serialize_cdr(record, CAMERA_INFO), CAMERA_INFO)
    assert (back.width, back.height) == (1280, 720)


# -- the CDR fast path: serialized clouds built and read without message objects --------------

FRAME_IDS = ['', 'a', 'ab', 'abc', 'camera', 'event_camera']


@pytest.mark.parametrize('frame_id', FRAME_IDS)
@pytest.mark.parametrize('count', [0, 1, 7])
def test_cdr_bytes_equal_the_rosbags_serialization(frame_id, count):
    events = random_events(count, seed=count)
    record = events_to_pointcloud(events, -1_500_000_001, frame_id, record=True)
    # rosbags writes zero padding, so the bytes must match exactly.
    assert events_to_cdr(events, -1_500_000_001, frame_id) == bytes(
        get_typestore().serialize_cdr(record, POINTCLOUD2))


@pytest.mark.parametrize('frame_id', FRAME_IDS)
def test_rclpy_deserializes_cdr_bytes(frame_id):
    events = random_events(33, seed=5)
    cloud = deserialize_message(events_to_cdr(events, 1_691_878_988_653_097_653, frame_id),
                                PointCloud2)
    assert time_to_ns(cloud.header.stamp) == 1_691_878_988_653_097_653
    assert cloud.header.frame_id == frame_id
    assert np.array_equal(pointcloud_to_events(cloud), events)


@pytest.mark.parametrize('frame_id', FRAME_IDS)
def test_cdr_reader_takes_rclpy_and_rosbags_serializations(frame_id):
    events = random_events(21, seed=6)
    typestore = get_typestore()
    serialized = [
        serialize_message(events_to_pointcloud(events, 77, frame_id)),
        bytes(typestore.serialize_cdr(events_to_pointcloud(events, 77, frame_id, record=True),
                                      POINTCLOUD2))]
    for data in serialized:
        cloud = cdr_to_events(data)
        assert (cloud.stamp_ns, cloud.frame_id) == (77, frame_id)
        assert cloud.events.dtype == EVENT_DTYPE
        assert np.array_equal(cloud.events, events)
        # rosbags reads what rclpy wrote, and the reverse holds through the fast path.
        assert np.array_equal(pointcloud_to_events(typestore.deserialize_cdr(data, POINTCLOUD2)),
                              events)


def test_cdr_of_chunks_is_one_cloud_of_their_concatenation():
    chunks = [random_events(5, seed=7), random_events(0), random_events(9, seed=8)[::2]]
    data = events_to_cdr(chunks, 3, 'camera')
    assert len(data) == len(events_to_cdr(np.concatenate(chunks), 3, 'camera'))
    assert np.array_equal(cdr_to_events(data).events, np.concatenate(chunks))


def test_cdr_read_is_a_view_of_the_received_buffer():
    data = bytearray(events_to_cdr(random_events(4, seed=9), 0, 'abc'))
    events = cdr_to_events(data).events
    data[-1 - 4 * POINT_STEP] = 201  # x (low byte) of the first event
    assert events['x'][0] & 0xFF == 201


def test_cdr_of_a_foreign_cloud_is_a_clear_error():
    with pytest.raises(PointCloudLayoutError, match='not an event cloud: fields'):
        cdr_to_events(serialize_message(foreign_cloud()))


@pytest.mark.parametrize('cut', [1, 3, 10, 60, 150])
def test_truncated_cdr_is_a_clear_error(cut):
    data = events_to_cdr(random_events(4, seed=10), 0, 'camera')
    with pytest.raises(PointCloudLayoutError):
        cdr_to_events(data[:-cut])


def test_non_cdr_bytes_are_a_clear_error():
    with pytest.raises(PointCloudLayoutError, match='not a plain CDR message'):
        cdr_to_events(b'\x07\x07\x00\x00' + bytes(40))
