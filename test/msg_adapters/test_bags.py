"""Bags written with BagWriter and read back; the real sqlite3 recording; broken bags."""

import shutil

import numpy as np
import pytest
import yaml

from msg_adapters.bags import (
    BagError, BagWriter, EventBagReader, iter_messages, open_reader, topic_types)
from msg_adapters.dvs import events_to_dvs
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


def test_garbage_metadata_is_a_bag_error(tmp_path, evt3_trigger_bag):
    bag = tmp_path / 'bag'
    shutil.copytree(evt3_trigger_bag, bag)
    (bag / 'metadata.yaml').write_text('rosbag2_bagfile_information: [unclosed')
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
