"""dvs_msgs/EventArray <-> events: conversion, in-range and time-order repair, bad sizes."""

import numpy as np
import pytest

from msg_adapters.dvs import dvs_to_events, DvsStream, events_to_dvs
from msg_adapters.event_packet import PacketError
from msg_adapters.typestore import (
    DVS_EVENT_ARRAY, get_typestore, MessagePackageMissingError)
from vibes_ros.core.events import make_events


def cdr_round_trip(record):
    typestore = get_typestore()
    return typestore.deserialize_cdr(typestore.serialize_cdr(record, DVS_EVENT_ARRAY),
                                     DVS_EVENT_ARRAY)


def test_record_round_trip_keeps_every_field():
    events = make_events([0, 345, 7], [259, 0, 100], [1, 0, 1],
                         [5, 1_000_000_001, 1_691_878_988_653_097_653])
    record = cdr_round_trip(events_to_dvs(events, 346, 260, 99, 'camera', record=True))
    assert (record.width, record.height, record.header.frame_id) == (346, 260, 'camera')
    assert np.array_equal(dvs_to_events(record), events)


def test_stream_drops_out_of_range_events_and_counts_them():
    events = make_events([10, 346, 20, 5], [10, 0, 260, 6], [1, 1, 0, 0], [1, 2, 3, 4])
    stream = DvsStream()
    result = stream.decode(events_to_dvs(events, 346, 260, 0, record=True))
    assert np.array_equal(result.events, events[[0, 3]])
    assert (stream.stats.out_of_range, stream.stats.events) == (2, 2)
    assert result.triggers.size == 0


def test_stream_holds_times_that_step_back_across_messages():
    stream = DvsStream()
    first = make_events([1, 2], [1, 2], [1, 0], [100, 200])
    second = make_events([3, 4, 5], [3, 4, 5], [0, 1, 1], [150, 250, 240])
    stream.decode(events_to_dvs(first, 10, 10, 0, record=True))
    result = stream.decode(events_to_dvs(second, 10, 10, 1, record=True))
    assert result.events['t'].tolist() == [200, 250, 250]
    assert stream.stats.backsteps == 2


def test_empty_message_decodes_to_nothing():
    stream = DvsStream()
    result = stream.decode(events_to_dvs(make_events([], [], [], []), 10, 10, 0, record=True))
    assert result.events.size == 0 and stream.messages == 1


@pytest.mark.parametrize('width, height', [(0, 260), (346, 0)])
def test_zero_sensor_size_is_a_clear_error(width, height):
    record = events_to_dvs(make_events([1], [1], [1], [1]), width, height, 0, record=True)
    with pytest.raises(PacketError, match='non-zero'):
        DvsStream().decode(record)


def test_size_change_within_a_stream_is_a_clear_error():
    stream = DvsStream()
    stream.decode(events_to_dvs(make_events([1], [1], [1], [1]), 10, 10, 0, record=True))
    with pytest.raises(PacketError, match='changes the sensor size'):
        stream.decode(events_to_dvs(make_events([1], [1], [1], [2]), 20, 10, 0, record=True))


def test_rclpy_messages_need_the_dvs_msgs_package(hide_package):
    hide_package('dvs_msgs')
    with pytest.raises(MessagePackageMissingError, match="'dvs_msgs'"):
        events_to_dvs(make_events([1], [2], [1], [3]), 10, 10, 0)


def test_rclpy_messages_round_trip_where_dvs_msgs_is_installed():
    pytest.importorskip('dvs_msgs.msg', reason='dvs_msgs is not built; run '
                        'scripts/build_interfaces')
    events = make_events([1], [2], [1], [3])
    assert np.array_equal(dvs_to_events(events_to_dvs(events, 10, 10, 0)), events)
