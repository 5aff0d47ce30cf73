"""EventPacket <-> events: real EVT 3.0 packets, encoded streams through bags, bad packets."""

import numpy as np
import pytest

from msg_adapters.bags import BagWriter, iter_event_packets, iter_messages
from msg_adapters.event_packet import (
    events_to_packet, packet_decoder, packet_to_events, PacketError, PacketStream, PacketWriter)
from msg_adapters.typestore import (
    EVENT_PACKET, get_typestore, MessagePackageMissingError, rclpy_type, time_to_ns)
from vibes_ros.core.codecs import UnknownEncodingError
from vibes_ros.core.events import make_events

# Known sums of the real recording (../shared/data/README.md), times in ns.
GOLDEN_EVENTS = 82_469
GOLDEN_SUM_T_NS = 1_222_326_831_810_000
GOLDEN_SUM_X = 42_078_718
GOLDEN_SUM_Y = 31_656_267
GOLDEN_SUM_P = 41_439
GOLDEN_TRIGGERS = 2
GOLDEN_TRIGGER_SUM_T_NS = 29_096_982_000


def stream_events(count, seed=0, width=1280, height=720, step_us=37):
    """Time-ordered events on whole microseconds (what EVT 3.0 carries)."""
    rng = np.random.default_rng(seed)
    t_us = np.cumsum(rng.integers(0, step_us, count))
    return make_events(rng.integers(0, width, count), rng.integers(0, height, count),
                       rng.integers(0, 2, count), t_us * 1000)


def packet_record(payload, encoding='evt3', width=1280, height=720, seq=0, time_base=0):
    return events_to_packet(np.asarray(payload, dtype=np.uint8), encoding=encoding, width=width,
                            height=height, stamp_ns=0, seq=seq, time_base_ns=time_base,
                            record=True)


def evt3(*words):
    """EVT 3.0 bytes of ``(type, value)`` words."""
    return np.array([(kind << 12) | value for kind, value in words], dtype='<u2').view(np.uint8)


def test_real_recording_decodes_to_the_known_sums(evt3_trigger_bag):
    events, triggers = [], []
    for t_ns, width, height, result in iter_event_packets(evt3_trigger_bag):
        assert (width, height) == (1280, 720)
        events.append(result.events)
        triggers.append(result.triggers)
    events, triggers = np.concatenate(events), np.concatenate(triggers)
    assert events.size == GOLDEN_EVENTS
    assert int(events['t'].sum()) == GOLDEN_SUM_T_NS
    assert int(events['x'].sum()) == GOLDEN_SUM_X
    assert int(events['y'].sum()) == GOLDEN_SUM_Y
    assert int(events['p'].sum()) == GOLDEN_SUM_P
    assert triggers.size == GOLDEN_TRIGGERS
    assert int(triggers['t'].sum()) == GOLDEN_TRIGGER_SUM_T_NS
    assert np.all(np.diff(events['t']) >= 0)


def test_functional_form_equals_the_stream(evt3_trigger_bag):
    packets = [record for _, _, _, record in iter_messages(evt3_trigger_bag)]
    decoder = packet_decoder(packets[0])
    direct = np.concatenate([packet_to_events(p, decoder).events for p in packets])
    stream = PacketStream()
    streamed = np.concatenate([stream.decode(p).events for p in packets])
    assert np.array_equal(direct, streamed)
    assert (stream.encoding, stream.width, stream.height, stream.messages) == (
        'evt3', 1280, 720, 105)


@pytest.mark.parametrize('encoding', ['evt3', 'evt2', 'mono', 'libcaer'])
def test_encoded_stream_round_trips_through_a_bag(tmp_path, encoding):
    events = stream_events(3000, seed=1)
    chunks = np.array_split(events, 7)
    bag = tmp_path / 'bag'
    writer = PacketWriter(1280, 720, encoding, frame_id='camera')
    with BagWriter(bag) as bag_writer:
        bag_writer.add_topic('/event_camera/events', EVENT_PACKET)
        for index, chunk in enumerate(chunks):
            stamp = 1_000_000 * (index + 1)
            bag_writer.write('/event_camera/events', stamp,
                             writer.pack(chunk, stamp, record=True))
    packets = [record for _, _, _, record in iter_messages(bag)]
    assert [p.seq for p in packets] == list(range(7))
    assert {(p.encoding, p.width, p.height, p.header.frame_id) for p in packets} == {
        (encoding, 1280, 720, 'camera')}
    assert [time_to_ns(p.header.stamp) for p in packets] == [
        1_000_000 * (i + 1) for i in range(7)]
    decoded = np.concatenate([r.events for _, _, _, r in iter_event_packets(bag)])
    assert np.array_equal(decoded, events)


def test_time_base_offsets_event_times():
    payload = evt3((0x8, 0), (0x6, 5), (0x0, 3), (0x2, (1 << 11) | 10))
    time_base = 1_691_878_988_653_097_653
    result = PacketStream().decode(packet_record(payload, time_base=time_base))
    assert result.events.tolist() == [(10, 3, 1, time_base + 5000)]


def test_evt3_writer_time_base_keeps_epoch_times_exact():
    events = stream_events(500, seed=2)
    events['t'] += 1_691_878_988_000_000_000
    writer = PacketWriter(1280, 720, 'evt3', time_base_ns=1_691_878_988_000_000_000)
    stream = PacketStream()
    decoded = [stream.decode(writer.pack(chunk, 0, record=True)).events
               for chunk in np.array_split(events, 3)]
    assert np.array_equal(np.concatenate(decoded), events)


@pytest.mark.parametrize('encoding', ['evt3', 'evt2', 'libcaer', 'mono'])
def test_writer_starts_the_clock_at_the_first_event_of_an_epoch_stream(encoding):
    events = stream_events(500, seed=3)
    events['t'] += 1_744_227_144_732_712_000  # a libcaer_driver recording's epoch
    writer = PacketWriter(1280, 720, encoding)
    stream = PacketStream()
    packets = [writer.pack(chunk, 0, record=True) for chunk in np.array_split(events, 3)]
    decoded = np.concatenate([stream.decode(packet).events for packet in packets])
    assert np.array_equal(decoded, events)
    # No walk of time words up from sensor time 0: a few bytes per event.
    assert max(len(packet.events) for packet in packets) < 10 * 500


def test_empty_packet_decodes_to_nothing():
    stream = PacketStream()
    result = stream.decode(packet_record([]))
    assert result.events.size == 0 and result.triggers.size == 0 and stream.messages == 1


@pytest.mark.parametrize('fields, match', [
    ({'encoding': ''}, 'empty encoding'),
    ({'width': 0}, 'non-zero'),
    ({'height': 0}, 'non-zero'),
    ({'time_base': 2**63}, 'time_base'),
    # Found by vibes fuzz: events of this time base overflowed into negative times.
    ({'time_base': 2**63 - 1}, 'where event times would overflow'),
    ({'time_base': 2**62 + 1}, 'year 2116'),
])
def test_bad_header_fields_are_clear_errors(fields, match):
    record = packet_record(evt3((0x8, 0)), **fields)
    with pytest.raises(PacketError, match=match):
        PacketStream().decode(record)


def test_big_endian_packet_is_a_clear_error():
    record = packet_record(evt3((0x8, 0)))
    record.is_bigendian = True
    with pytest.raises(PacketError, match='big-endian'):
        PacketStream().decode(record)


@pytest.mark.parametrize('encoding', ['evt21', 'EVT3', 'bogus'])
def test_unknown_encoding_names_the_supported_ones(encoding):
    with pytest.raises(UnknownEncodingError, match='evt3'):
        PacketStream().decode(packet_record(evt3((0x8, 0)), encoding=encoding))


def test_stream_refuses_a_layout_change():
    stream = PacketStream()
    stream.decode(packet_record(evt3((0x8, 0))))
    with pytest.raises(PacketError, match='changes the stream'):
        stream.decode(packet_record(evt3((0x8, 0)), width=640, seq=1))


def test_writer_refuses_zero_size_and_unknown_encoding():
    with pytest.raises(PacketError, match='non-zero'):
        PacketWriter(0, 720)
    with pytest.raises(UnknownEncodingError, match='mono'):
        PacketWriter(1280, 720, 'bogus')


def test_rclpy_packets_need_event_camera_msgs():
    try:
        rclpy_type(EVENT_PACKET)
    except MessagePackageMissingError:
        with pytest.raises(MessagePackageMissingError, match='event_camera_msgs'):
            PacketWriter(1280, 720).pack(stream_events(3), 0)
    else:
        events = stream_events(30)
        packet = PacketWriter(1280, 720).pack(events, 0)
        assert np.array_equal(PacketStream().decode(packet).events, events)


def test_record_serializes_with_the_registered_type():
    record = PacketWriter(1280, 720).pack(stream_events(100), 5, record=True)
    typestore = get_typestore()
    back = typestore.deserialize_cdr(typestore.serialize_cdr(record, EVENT_PACKET), EVENT_PACKET)
    assert np.array_equal(back.events, record.events)
