"""Bags written with BagWriter and read back (rosbags and the mcap package's reader); the real
sqlite3 recording; broken bags."""

import collections
import shutil

from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rosbags.interfaces import (
    Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime)
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin
import yaml

from msg_adapters.bags import (
    BagError, BagWriter, EventBagReader, iter_messages, open_reader, topic_types)
from msg_adapters.dvs import events_to_dvs
from msg_adapters.mcap_storage import CHUNK_SIZE, McapRosbag2Writer
from msg_adapters.pointcloud import camera_info, events_to_pointcloud, pointcloud_to_events
from msg_adapters.typestore import (
    CAMERA_INFO, DVS_EVENT_ARRAY, EVENT_PACKET, get_typestore, POINTCLOUD2)
from vibes_ros.core.events import make_events


def events_chunk(index, count=100):
    rng = np.random.default_rng(index)
    t = index * 10_000_000 + np.sort(rng.integers(0, 10_000_000, count))
    return make_events(rng.integers(0, 640, count), rng.integers(0, 480, count),
                       rng.integers(0, 2, count), t)


def write_cloud_bag(path, chunks):
    with BagWriter(path) as writer:
        writer.add_topic('/events', POINTCLOUD2)
        writer.add_topic('/camera_info', CAMERA_INFO)
        writer.write('/camera_info', 0, camera_info(640, 480, 0, 'camera', record=True))
        for index, events in enumerate(chunks):
            writer.write('/events', 10 + index, events_to_pointcloud(events, index, record=True))


def test_written_bag_is_mcap_version_9_with_type_hashes(tmp_path):
    bag = tmp_path / 'bag'
    write_cloud_bag(bag, [events_chunk(0)])
    metadata = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert metadata['version'] == 9
    assert metadata['storage_identifier'] == 'mcap'
    assert [path.suffix for path in bag.iterdir() if path.name != 'metadata.yaml'] == ['.mcap']
    hashes = {entry['topic_metadata']['name']: entry['topic_metadata']['type_description_hash']
              for entry in metadata['topics_with_message_count']}
    typestore = get_typestore()
    assert hashes == {'/events': typestore.hash_rihs01(POINTCLOUD2),
                      '/camera_info': typestore.hash_rihs01(CAMERA_INFO)}


def test_records_read_back_in_order_from_folder_and_bare_mcap(tmp_path):
    bag = tmp_path / 'bag'
    chunks = [events_chunk(index) for index in range(4)]
    write_cloud_bag(bag, chunks)
    for path in (bag, next(bag.glob('*.mcap'))):
        assert topic_types(path) == {'/events': POINTCLOUD2, '/camera_info': CAMERA_INFO}
        clouds = [(t_ns, pointcloud_to_events(record))
                  for _, _, t_ns, record in iter_messages(path, ['/events'])]
        assert [t_ns for t_ns, _ in clouds] == [10, 11, 12, 13]
        for (_, got), events in zip(clouds, chunks):
            assert np.array_equal(got, events)
        (_, msgtype, _, info), = iter_messages(path, ['/camera_info'])
        assert (msgtype, info.width, info.height) == (CAMERA_INFO, 640, 480)


def test_folder_with_empty_storage_identifier_opens_its_mcap(tmp_path):
    bag = tmp_path / 'bag'
    write_cloud_bag(bag, [events_chunk(0)])
    metadata_path = bag / 'metadata.yaml'
    metadata = yaml.safe_load(metadata_path.read_text())
    metadata['rosbag2_bagfile_information']['storage_identifier'] = ''
    metadata_path.write_text(yaml.safe_dump(metadata))
    assert len(list(iter_messages(bag, ['/events']))) == 1


def test_real_sqlite3_recording_reads_as_event_packets(evt3_trigger_bag):
    assert topic_types(evt3_trigger_bag) == {'/event_camera/events': EVENT_PACKET}
    packets = [record for _, _, _, record in iter_messages(evt3_trigger_bag)]
    assert len(packets) == 105
    assert {(p.encoding, p.width, p.height, p.time_base) for p in packets} == {
        ('evt3', 1280, 720, 0)}
    assert [p.seq for p in packets] == sorted(p.seq for p in packets)
    # EVT 3.0 payloads are whole 16-bit words.
    assert all(p.events.dtype == np.uint8 and p.events.size % 2 == 0 for p in packets)


def test_dvs_event_arrays_round_trip_through_a_bag(tmp_path):
    bag = tmp_path / 'bag'
    chunks = [events_chunk(index, count=30) for index in range(3)]
    with BagWriter(bag) as writer:
        writer.add_topic('/dvs/events', DVS_EVENT_ARRAY)
        for index, events in enumerate(chunks):
            writer.write('/dvs/events', index, events_to_dvs(events, 640, 480, index,
                                                             record=True))
    reader = EventBagReader(bag)
    decoded = list(reader)
    assert [(c.topic, c.t_ns, c.width, c.height) for c in decoded] == [
        ('/dvs/events', index, 640, 480) for index in range(3)]
    assert np.array_equal(np.concatenate([c.result.events for c in decoded]),
                          np.concatenate(chunks))
    stream = reader.streams['/dvs/events']
    assert (stream.messages, stream.stats.events, stream.stats.out_of_range) == (3, 90, 0)


def test_reading_again_starts_fresh_streams(tmp_path):
    bag = tmp_path / 'bag'
    with BagWriter(bag) as writer:
        writer.add_topic('/dvs/events', DVS_EVENT_ARRAY)
        writer.write('/dvs/events', 0, events_to_dvs(events_chunk(0, 20), 640, 480, 0,
                                                     record=True))
    reader = EventBagReader(bag)
    first = [chunk.result.events for chunk in reader]
    second = [chunk.result.events for chunk in reader]
    assert np.array_equal(first[0], second[0])
    assert reader.streams['/dvs/events'].messages == 1


def test_writer_closes_the_bag_on_an_exception(tmp_path):
    bag = tmp_path / 'bag'
    with pytest.raises(RuntimeError, match='stop'):
        with BagWriter(bag) as writer:
            writer.add_topic('/events', POINTCLOUD2)
            writer.write('/events', 1, events_to_pointcloud(events_chunk(0), 0, record=True))
            raise RuntimeError('stop')
    assert len(list(iter_messages(bag))) == 1


def test_writer_refuses_an_existing_path(tmp_path):
    with pytest.raises(BagError, match='exists already'):
        BagWriter(tmp_path)


def test_writer_refuses_unknown_topics_and_types(tmp_path):
    with BagWriter(tmp_path / 'bag') as writer:
        with pytest.raises(BagError, match='not known'):
            writer.add_topic('/x', 'nope_msgs/msg/Nope')
        with pytest.raises(BagError, match='call add_topic'):
            writer.write('/events', 0, events_to_pointcloud(events_chunk(0), 0, record=True))
        writer.add_topic('/events', POINTCLOUD2)
        with pytest.raises(BagError, match='already added'):
            writer.add_topic('/events', POINTCLOUD2)


def test_missing_bag_is_a_bag_error(tmp_path):
    with pytest.raises(BagError, match='does not exist'):
        list(iter_messages(tmp_path / 'nothing'))


def test_folder_without_a_bag_is_a_bag_error(tmp_path):
    (tmp_path / 'notes.txt').write_text('not a bag')
    with pytest.raises(BagError, match='not a rosbag2 folder'):
        topic_types(tmp_path)


@pytest.mark.parametrize('keep', [0.3, 0.9])
def test_truncated_mcap_is_a_bag_error(tmp_path, keep):
    bag = tmp_path / 'bag'
    write_cloud_bag(bag, [events_chunk(index, count=2000) for index in range(5)])
    mcap = next(bag.glob('*.mcap'))
    data = mcap.read_bytes()
    mcap.write_bytes(data[:int(len(data) * keep)])
    with pytest.raises(BagError):
        list(iter_messages(bag))


def test_garbage_sqlite_file_is_a_bag_error(tmp_path, evt3_trigger_bag):
    bag = tmp_path / 'bag'
    shutil.copytree(evt3_trigger_bag, bag)
    database = next(bag.glob('*.db3'))
    database.write_bytes(b'this is not an sqlite database' * 100)
    with pytest.raises(BagError, match='cannot open bag|cannot read bag'):
        list(iter_messages(bag))


# Not UTF-8: found by vibes fuzz (a flipped bit raised UnicodeDecodeError through the reader).
@pytest.mark.parametrize('garbage', [b'rosbag2_bagfile_information: [unclosed',
                                     b'\xf2rosbag2_bagfile_information: {}'])
def test_garbage_metadata_is_a_bag_error(tmp_path, evt3_trigger_bag, garbage):
    bag = tmp_path / 'bag'
    shutil.copytree(evt3_trigger_bag, bag)
    (bag / 'metadata.yaml').write_bytes(garbage)
    with pytest.raises(BagError, match='metadata'):
        topic_types(bag)


def test_truncated_message_is_a_bag_error(tmp_path):
    bag = tmp_path / 'bag'
    raw = get_typestore().serialize_cdr(events_to_pointcloud(events_chunk(0), 0, record=True),
                                        POINTCLOUD2)
    with BagWriter(bag) as writer:
        writer.add_topic('/events', POINTCLOUD2)
        writer.write_raw('/events', 0, bytes(raw[:len(raw) // 2]))
    with pytest.raises(BagError, match='cannot deserialize'):
        list(iter_messages(bag))


def test_non_event_topic_requested_as_events_is_a_bag_error(tmp_path):
    bag = tmp_path / 'bag'
    write_cloud_bag(bag, [events_chunk(0)])
    with pytest.raises(BagError, match='not event topics: /camera_info'):
        list(EventBagReader(bag, ['/camera_info']))
    with open_reader(bag) as reader:
        assert reader.message_count == 2


RELIABLE_KEEP_ALL = Qos(QosHistory.KEEP_ALL, 0, QosReliability.RELIABLE, QosDurability.VOLATILE,
                        QosTime(0, 0), QosTime(0, 0), QosLiveliness.AUTOMATIC, QosTime(0, 0),
                        False)


def cdr(record, msgtype):
    return bytes(get_typestore().serialize_cdr(record, msgtype))


def write_bag_with_late_topics(path):
    """Write /events, add three topics after its first chunks; return (topic, t_ns, raw) list."""
    written = []
    with BagWriter(path) as writer:
        def write(topic, raw):
            writer.write_raw(topic, 100 + len(written), raw)
            written.append((topic, 100 + len(written), raw))

        writer.add_topic('/events', POINTCLOUD2, [RELIABLE_KEEP_ALL])
        # 320 kB clouds: the first topic alone fills more than one chunk.
        for index in range(4):
            write('/events', cdr(events_to_pointcloud(events_chunk(index, 20_000), index,
                                                      record=True), POINTCLOUD2))
        writer.add_topic('/camera_info', CAMERA_INFO)
        writer.add_topic('/compensated', POINTCLOUD2, [RELIABLE_KEEP_ALL])
        writer.add_topic('/dvs/events', DVS_EVENT_ARRAY)
        write('/camera_info', cdr(camera_info(640, 480, 0, 'camera', record=True), CAMERA_INFO))
        for index in range(4, 7):
            cloud = cdr(events_to_pointcloud(events_chunk(index, 20_000), index, record=True),
                        POINTCLOUD2)
            write('/events', cloud)
            write('/compensated', cloud)
            write('/dvs/events', cdr(events_to_dvs(events_chunk(index, 30), 640, 480, index,
                                                   record=True), DVS_EVENT_ARRAY))
    return written


def bag_information(bag):
    return yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']


def assert_mcap_reader_sees_the_bag(bag, written, msgtypes):
    """Check the bag's .mcap with the mcap package alone against metadata.yaml and ``written``."""
    information = bag_information(bag)
    topic_metadata = {entry['topic_metadata']['name']: entry['topic_metadata']
                      for entry in information['topics_with_message_count']}
    typestore = get_typestore()
    with (bag / f'{bag.name}.mcap').open('rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        # One schema per type, holding the definition rosbags generates.
        assert sorted((schema.name, schema.encoding, schema.data.decode())
                      for schema in summary.schemas.values()) == sorted(
            (msgtype, 'ros2msg', typestore.generate_msgdef(msgtype, ros_version=2)[0])
            for msgtype in set(msgtypes.values()))
        channels = {channel.topic: channel for channel in summary.channels.values()}
        assert {topic: (summary.schemas[channel.schema_id].name, channel.message_encoding)
                for topic, channel in channels.items()} == {
            topic: (msgtype, 'cdr') for topic, msgtype in msgtypes.items()}
        for topic, channel in channels.items():
            assert (yaml.safe_load(channel.metadata['offered_qos_profiles'])
                    == topic_metadata[topic]['offered_qos_profiles'])
        counts = collections.Counter(topic for topic, _, _ in written)
        assert summary.statistics.message_count == len(written)
        assert {channel.topic: summary.statistics.channel_message_counts.get(channel_id, 0)
                for channel_id, channel in summary.channels.items()} == {
            topic: counts[topic] for topic in msgtypes}
        # Every chunk is uncompressed and indexed per channel, so readers can seek.
        assert all(index.compression == '' and index.message_index_offsets
                   for index in summary.chunk_indexes)
        assert [(channel.topic, message.log_time, message.data)
                for _, channel, message in reader.iter_messages()] == written
        (metadata,) = reader.iter_metadata()
        assert metadata.name == 'rosbag2'
        assert yaml.safe_load(metadata.metadata['serialized_metadata']) == information
        return reader, summary


def test_topics_added_mid_way_read_back_identically_through_rosbags_and_mcap(tmp_path):
    bag = tmp_path / 'bag'
    written = write_bag_with_late_topics(bag)
    msgtypes = {'/events': POINTCLOUD2, '/camera_info': CAMERA_INFO,
                '/compensated': POINTCLOUD2, '/dvs/events': DVS_EVENT_ARRAY}
    for path in (bag, bag / 'bag.mcap'):
        assert topic_types(path) == msgtypes
        with open_reader(path) as reader:
            assert [(connection.topic, t_ns, bytes(raw))
                    for connection, t_ns, raw in reader.messages()] == written
            assert {connection.topic: connection.ext.offered_qos_profiles
                    for connection in reader.connections} == {
                '/events': [RELIABLE_KEEP_ALL], '/camera_info': [],
                '/compensated': [RELIABLE_KEEP_ALL], '/dvs/events': []}
        clouds = [pointcloud_to_events(record)
                  for _, _, _, record in iter_messages(path, ['/compensated'])]
        assert np.array_equal(np.concatenate(clouds),
                              np.concatenate([events_chunk(index, 20_000)
                                              for index in range(4, 7)]))
        dvs = [chunk.result.events for chunk in EventBagReader(path)]
        assert np.array_equal(np.concatenate(dvs),
                              np.concatenate([events_chunk(index, 30) for index in range(4, 7)]))
    _, summary = assert_mcap_reader_sees_the_bag(bag, written, msgtypes)
    assert len(summary.chunk_indexes) > 2


def test_mcap_schemas_decode_with_the_ros2_decoder(tmp_path):
    bag = tmp_path / 'bag'
    write_bag_with_late_topics(bag)
    with (bag / 'bag.mcap').open('rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        decoded = {item.channel.topic: item.decoded_message
                   for item in reader.iter_decoded_messages(topics=['/camera_info', '/events'])}
    assert (decoded['/camera_info'].width, decoded['/camera_info'].height) == (640, 480)
    assert decoded['/events'].point_step == 16


def test_bag_without_messages_keeps_its_topics(tmp_path):
    bag = tmp_path / 'bag'
    with BagWriter(bag) as writer:
        writer.add_topic('/events', POINTCLOUD2, [RELIABLE_KEEP_ALL])
        writer.add_topic('/camera_info', CAMERA_INFO)
    msgtypes = {'/events': POINTCLOUD2, '/camera_info': CAMERA_INFO}
    for path in (bag, bag / 'bag.mcap'):
        assert topic_types(path) == msgtypes
        assert list(iter_messages(path)) == []
        with open_reader(path) as reader:
            assert reader.message_count == 0
    _, summary = assert_mcap_reader_sees_the_bag(bag, [], msgtypes)
    assert summary.chunk_indexes == []


def test_storage_compression_writes_zstd_chunks(tmp_path):
    bag = tmp_path / 'bag'
    raw = cdr(events_to_pointcloud(events_chunk(0, 1000), 0, record=True), POINTCLOUD2)
    writer = McapRosbag2Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    with writer:
        connection = writer.add_connection('/events', POINTCLOUD2, typestore=get_typestore())
        writer.write(connection, 7, raw)
    with open_reader(bag) as reader:
        assert [(t_ns, bytes(data)) for _, t_ns, data in reader.messages()] == [(7, raw)]
    with (bag / 'bag.mcap').open('rb') as stream:
        reader = make_reader(stream)
        assert [index.compression for index in reader.get_summary().chunk_indexes] == ['zstd']
        assert [message.data for _, _, message in reader.iter_messages()] == [raw]


def test_idl_definitions_become_ros2idl_schemas(tmp_path):
    bag = tmp_path / 'bag'
    idl = '=' * 80 + '\nIDL: demo_msgs/msg/Value\nmodule demo_msgs { module msg {\n' \
        '  struct Value { long value; };\n}; };\n'
    with McapRosbag2Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        writer.add_connection('/value', 'demo_msgs/msg/Value', msgdef=idl, rihs01='RIHS01_00')
    with (bag / 'bag.mcap').open('rb') as stream:
        (schema,) = make_reader(stream).get_summary().schemas.values()
    assert (schema.name, schema.encoding, schema.data.decode()) == (
        'demo_msgs/msg/Value', 'ros2idl', idl)


def test_aborted_bag_keeps_its_complete_chunks(tmp_path):
    bag = tmp_path / 'bag'
    # Each cloud is larger than a chunk, so writing it completes one; the last stays pending.
    count = CHUNK_SIZE // 16 + 1
    raws = [cdr(events_to_pointcloud(events_chunk(index, count), index, record=True),
                POINTCLOUD2) for index in range(3)]
    writer = McapRosbag2Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    connection = writer.add_connection('/events', POINTCLOUD2, typestore=get_typestore())
    for t_ns, raw in enumerate(raws):
        writer.write(connection, t_ns, raw)
    writer.write(connection, 3, cdr(events_to_pointcloud(events_chunk(3), 3, record=True),
                                    POINTCLOUD2))
    writer.abort()
    assert not (bag / 'metadata.yaml').exists()
    recovered = []
    with (bag / 'bag.mcap').open('rb') as stream, pytest.raises(EndOfFile):
        for record in StreamReader(stream).records:
            if isinstance(record, Message):
                recovered.append((record.log_time, record.data))
    assert recovered == list(enumerate(raws))
