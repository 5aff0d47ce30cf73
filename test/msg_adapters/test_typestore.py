"""The typestore registers the shipped event types with the hashes real recordings carry."""

import pytest

from msg_adapters.typestore import (
    DVS_EVENT, DVS_EVENT_ARRAY, EVENT_PACKET, get_typestore, make_header,
    MessagePackageMissingError, rclpy_type, record_type, shipped_definitions, time_fields,
    time_to_ns)


def test_event_packet_hash_matches_a_real_jazzy_recording():
    # The type_description_hash of event_camera_msgs/msg/EventPacket in a Jazzy bag's metadata.
    expected = 'RIHS01_d6fa176260b1f37e5a40845305315e150a0f18191241eb64f407442aa29844aa'
    assert get_typestore().hash_rihs01(EVENT_PACKET) == expected


def test_every_shipped_definition_is_registered_with_its_fields():
    definitions = shipped_definitions()
    assert set(definitions) == {EVENT_PACKET, DVS_EVENT, DVS_EVENT_ARRAY}
    fields = {name: list(record_type(name).__dataclass_fields__) for name in definitions}
    assert fields[EVENT_PACKET][:-1] == ['header', 'height', 'width', 'seq', 'time_base',
                                         'encoding', 'is_bigendian', 'events']
    assert fields[DVS_EVENT][:-1] == ['x', 'y', 'ts', 'polarity']
    assert fields[DVS_EVENT_ARRAY][:-1] == ['header', 'height', 'width', 'events']


def test_typestore_is_shared_and_keeps_jazzy_types():
    assert get_typestore() is get_typestore()
    assert 'sensor_msgs/msg/PointCloud2' in get_typestore().types


@pytest.mark.parametrize('time_ns', [0, 1, 999_999_999, 1_000_000_000, 1_691_878_988_653_097_653])
def test_time_fields_round_trip(time_ns):
    header = make_header(time_ns, 'camera', record=True)
    assert time_to_ns(header.stamp) == time_ns
    assert 0 <= time_fields(time_ns)['nanosec'] < 1_000_000_000
    assert time_to_ns(make_header(time_ns, 'camera', record=False).stamp) == time_ns


def test_missing_rclpy_package_is_a_clear_error(hide_package):
    hide_package('event_camera_msgs')
    with pytest.raises(MessagePackageMissingError,
                       match="'event_camera_msgs'.*install it.*ros-jazzy-event-camera-msgs"):
        rclpy_type(EVENT_PACKET)
    # bag records need no interface package
    assert record_type(EVENT_PACKET).__name__ == 'event_camera_msgs__msg__EventPacket'


def test_installed_rclpy_package_gives_its_message_class():
    pytest.importorskip('event_camera_msgs.msg', reason='event_camera_msgs is not built; run '
                        'scripts/build_interfaces')
    assert rclpy_type(EVENT_PACKET).__name__ == 'EventPacket'
