"""Ingestion over real DDS: driver-style EventPacket and dvs EventArray publishers, bags, bad
input."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CameraInfo

from msg_adapters.bags import EventBagReader, iter_messages
from msg_adapters.event_packet import PacketReceiver
from msg_adapters.typestore import EVENT_PACKET, rclpy_type
from vibes_ros.core.events import EVENT_DTYPE, make_events
from vibes_ros.nodes import graph
from vibes_ros.nodes.common import DRIVER_QOS, LATCHED_QOS
from vibes_ros.nodes.ingest import IngestNode
from vibes_ros.nodes.player import PlayerNode

pytestmark = pytest.mark.ros

RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def _message_module(package):
    """Return rclpy's ``package.msg``, or skip with the command that builds it."""
    return pytest.importorskip(f'{package}.msg', reason=f'{package} is not installed: build it '
                               'with scripts/build_interfaces')


class _Listener:
    """The decoded EventPackets of one topic: events per message, payloads, seq numbers."""

    def __init__(self, node, topic):
        self.receiver = PacketReceiver()
        self.events, self.payloads, self.seqs = [], [], []
        node.create_subscription(rclpy_type(EVENT_PACKET), topic, self._on_packet, RELIABLE,
                                 raw=True)

    def _on_packet(self, data):
        received = self.receiver.receive(data)
        self.events.append(received.events)
        self.payloads.append(bytes(received.packet.events))
        self.seqs.append(int(received.packet.seq))

    def payload(self):
        return b''.join(self.payloads)


def _collect(ros):
    """Subscribe to /vibes/events and the sensor size: a _Listener and the CameraInfo list.

    The listener's ``events`` is the list of decoded messages the checks read.
    """
    _message_module('event_camera_msgs')
    listener = ros.plain_node('listener')
    infos = []
    events = _Listener(listener, graph.EVENTS)
    listener.create_subscription(CameraInfo, graph.CAMERA_INFO, infos.append, LATCHED_QOS)
    return events, infos


def _camera(ros, source, message_class, node_name):
    """Start ingestion of ``source`` and a driver-style publisher of ``message_class`` for it."""
    listener, infos = _collect(ros)
    ingest = ros.add(IngestNode, source=source)
    publisher = ros.plain_node(node_name).create_publisher(message_class, graph.DRIVER_EVENTS,
                                                           DRIVER_QOS)
    ros.wait_for(lambda: publisher.get_subscription_count() >= 1, 10, 'ingest subscribing')
    return ingest, publisher, listener, infos


def _in_evt3_clock(events):
    """Return ``events`` with times in whole microseconds, as EVT 3.0 carries them."""
    events = events.copy()
    events['t'] -= events['t'] % 1000
    return events


def _check_ingested(ros, ingest, listener, infos, sent, packets, size):
    """Wait until ``packets`` arrived and every sent event came out (times in whole us)."""
    clouds = listener.events
    ros.wait_for(lambda: ingest.counters['packets'] == packets, 10, f'{packets} packets ingested')
    ros.wait_for(lambda: sum(map(len, clouds)) == sum(map(len, sent)), 5, 'all events out')
    received, expected = _joined(clouds), _in_evt3_clock(_joined(sent))
    for field in ('x', 'y', 'p', 't'):
        assert np.array_equal(received[field], expected[field])
    ros.wait_for(lambda: infos, 5, 'the camera info')
    assert (infos[-1].width, infos[-1].height) == size
    return expected


def _raw_file(folder, events, width, height):
    """Write ``events`` as an EVT 3.0 .raw file; return its path."""
    from vibes_ros.core.codecs import get_encoder
    from vibes_ros.core.codecs.raw_file import write_raw_file
    path = folder / 'recording.raw'
    write_raw_file(path, get_encoder('evt3', width, height).encode(events), width, height)
    return path


def _joined(chunks):
    return np.concatenate(chunks, dtype=EVENT_DTYPE) if chunks else np.zeros(0, EVENT_DTYPE)


def test_driver_style_evt3_publisher_feeds_ingestion(ros):
    EventPacket = _message_module('event_camera_msgs').EventPacket
    from msg_adapters.event_packet import PacketWriter
    rng = np.random.default_rng(7)
    ingest, publisher, listener, infos = _camera(ros, 'driver', EventPacket, 'event_camera')
    writer = PacketWriter(1280, 720, 'evt3', 'event_camera')
    sent, payloads = [], []
    for index in range(60):
        size = int(rng.integers(1, 400))
        t = np.sort(rng.integers(index * 1000, (index + 1) * 1000, size)) * 1000
        events = make_events(rng.integers(0, 1280, size), rng.integers(0, 720, size),
                             rng.integers(0, 2, size), t)
        sent.append(events)
        packet = writer.pack(events, 10**18 + index * 10**6)
        payloads.append(bytes(packet.events))
        if index == 40:
            packet.seq += 2  # two packets "lost" by the driver
            writer.seq += 2
        publisher.publish(packet)
        time.sleep(0.002)  # ~1 ms packets as metavision_driver sends them
    _check_ingested(ros, ingest, listener, infos, sent, 60, (1280, 720))
    assert ingest.counters['sequence_gaps'] == 2
    assert ingest.counters['invalid_packets'] == 0
    # The driver's evt3 bytes go on as they came, in messages of the ingest's own seq.
    assert listener.payloads == payloads
    assert listener.seqs == list(range(60))

    # A malformed packet is counted and dropped; the stream goes on.
    bad = EventPacket(encoding='evt3', width=0, height=720, seq=writer.seq)
    publisher.publish(bad)
    ros.wait_for(lambda: ingest.counters['invalid_packets'] == 1, 5, 'the bad packet counted')
    assert ingest.counters['packets'] == 60


def test_dvs_style_event_array_publisher_feeds_ingestion(ros):
    EventArray = _message_module('dvs_msgs').EventArray
    from msg_adapters.dvs import events_to_dvs
    rng = np.random.default_rng(13)
    ingest, publisher, listener, infos = _camera(ros, 'dvs', EventArray, 'dvs_camera')
    # Nanosecond times of a real recording's epoch, so the sec / nanosec split is exercised.
    start_ns = 1_691_878_988_653_097_653
    sent = []
    for index in range(30):
        size = int(rng.integers(1, 200))
        t = start_ns + np.sort(rng.integers(index * 10**6, (index + 1) * 10**6, size))
        events = make_events(rng.integers(0, 346, size), rng.integers(0, 260, size),
                             rng.integers(0, 2, size), t)
        sent.append(events)
        publisher.publish(events_to_dvs(events, 346, 260, int(t[0]), 'dvs_camera'))
        time.sleep(0.002)
    expected = _check_ingested(ros, ingest, listener, infos, sent, 30, (346, 260))
    assert ingest.counters['invalid_packets'] == ingest.counters['decoder_drops'] == 0

    # Events outside the sensor are dropped and counted; the rest of the array goes through.
    last_t = int(expected['t'][-1])
    mixed = make_events([10, 346, 20], [10, 5, 260], [1, 0, 1], last_t + np.arange(1, 4))
    publisher.publish(events_to_dvs(mixed, 346, 260, last_t + 1, 'dvs_camera'))
    ros.wait_for(lambda: ingest.counters['decoder_drops'] == 2, 5, 'the mixed array ingested')
    assert ingest.counters['packets'] == 31
    clouds = listener.events
    ros.wait_for(lambda: sum(map(len, clouds)) == len(expected) + 1, 5, 'its valid event out')
    assert np.array_equal(clouds[-1], _in_evt3_clock(mixed[:1]))

    # An array without a sensor size is counted as invalid and dropped; the stream goes on.
    publisher.publish(EventArray(width=0, height=260, events=[]))
    ros.wait_for(lambda: ingest.counters['invalid_packets'] == 1, 5, 'the bad array counted')
    assert ingest.counters['packets'] == 31


def test_real_driver_recording_replayed_best_effort_into_ingestion(ros, evt3_trigger_bag):
    _message_module('event_camera_msgs')
    listener, _ = _collect(ros)
    clouds = listener.events
    ingest = ros.add(IngestNode, source='driver')
    player = ros.add(PlayerNode, bag=str(evt3_trigger_bag), reliability='best_effort',
                     wait_for_subscribers=1)
    ros.wait_for(player.finished.is_set, 20, 'the recording to be played')
    expected = _joined([chunk.result.events for chunk in EventBagReader(evt3_trigger_bag)])
    ros.wait_for(lambda: ingest.counters['packets'] == 105, 10, '105 packets ingested')
    ros.wait_for(lambda: sum(map(len, clouds)) == len(expected), 5, 'all events out')
    assert np.array_equal(_joined(clouds), expected)
    assert listener.payload() == _bag_payload(evt3_trigger_bag)


def _bag_payload(path):
    """Return the evt3 bytes of every EventPacket of the bag at ``path``, in order."""
    return b''.join(bytes(record.events) for _, _, _, record in iter_messages(path)
                    if getattr(record, 'encoding', None) == 'evt3')


def test_bag_source_replays_with_counters(ros, evt3_trigger_bag):
    listener, infos = _collect(ros)
    clouds = listener.events
    ingest = ros.add(IngestNode, source='bag', path=str(evt3_trigger_bag), topic='',
                     rate=4.0, wait_for_subscribers=1)
    ros.wait_for(ingest.finished.is_set, 20, 'the bag source to end')
    expected = _joined([chunk.result.events for chunk in EventBagReader(evt3_trigger_bag)])
    ros.wait_for(lambda: sum(map(len, clouds)) == len(expected), 5, 'all events out')
    assert np.array_equal(_joined(clouds), expected)
    assert ingest.counters['events'] == len(expected)
    assert (infos[-1].width, infos[-1].height) == (1280, 720)
    # Forwarded, not encoded again: the bag's own bytes, one message per bag message.
    assert listener.payload() == _bag_payload(evt3_trigger_bag)
    assert listener.seqs == list(range(len(listener.seqs)))


def test_file_source_without_path_is_rejected(ros):
    with pytest.raises(ValueError, match='source raw needs the parameter path'):
        ros.add(IngestNode, source='raw')


def test_raw_file_source_decodes_evt3_file(ros, tmp_path):
    rng = np.random.default_rng(11)
    t = np.sort(rng.integers(0, 50_000, 5000)) * 1000
    events = make_events(rng.integers(0, 640, 5000), rng.integers(0, 480, 5000),
                         rng.integers(0, 2, 5000), t)
    path = _raw_file(tmp_path, events, 640, 480)
    listener, infos = _collect(ros)
    clouds = listener.events
    ingest = ros.add(IngestNode, source='raw', path=str(path), rate=0.0, chunk_bytes=1024,
                     wait_for_subscribers=1)
    ros.wait_for(ingest.finished.is_set, 20, 'the file to be read')
    ros.wait_for(lambda: sum(map(len, clouds)) == 5000, 5, 'all events out')
    assert np.array_equal(_joined(clouds), events)
    assert (infos[-1].width, infos[-1].height) == (640, 480)
    from vibes_ros.core.codecs.raw_file import RawFile
    raw = RawFile(path)
    assert listener.payload() == path.read_bytes()[raw.data_offset:]


def test_a_looping_evt3_file_starts_a_new_stream_per_pass_with_times_going_on(ros, tmp_path):
    rng = np.random.default_rng(21)
    t = np.sort(rng.integers(0, 20_000, 2000)) * 1000
    events = make_events(rng.integers(0, 640, 2000), rng.integers(0, 480, 2000), 1, t)
    path = _raw_file(tmp_path, events, 640, 480)
    listener, _ = _collect(ros)
    ros.add(IngestNode, source='raw', path=str(path), rate=0.0, chunk_bytes=1024, loop=True,
            wait_for_subscribers=1)
    ros.wait_for(lambda: sum(map(len, listener.events)) >= 2 * len(events), 20, 'two passes')
    received = _joined(listener.events)[:2 * len(events)]
    # the same bytes again, a new stream (seq from 0), its times after the first pass's
    first_pass = listener.seqs.index(0, 1)
    assert listener.seqs[:first_pass] == list(range(first_pass))
    assert np.array_equal(received[:len(events)], events)
    later = events.copy()
    later['t'] += int(events['t'][-1]) + 1
    assert np.array_equal(received[len(events):], later)


def test_sampled_stream_carries_whole_messages_within_the_rate(ros, tmp_path):
    rng = np.random.default_rng(12)
    # 1 s of event time, 20 k events; the sampled copy may carry 5 k events/s of it
    events = make_events(rng.integers(0, 640, 20_000), rng.integers(0, 480, 20_000), 1,
                         np.sort(rng.integers(0, 1_000_000, 20_000)) * 1000)
    path = _raw_file(tmp_path, events, 640, 480)
    listener, _ = _collect(ros)
    clouds = listener.events
    sampled_listener = _Listener(ros.plain_node('sampled_listener'), graph.EVENTS_SAMPLED)
    sampled = sampled_listener.events
    # one subscriber on each topic: the replay waits for both
    ingest = ros.add(IngestNode, source='raw', path=str(path), rate=0.0, chunk_bytes=2048,
                     sampled_rate=5000.0, wait_for_subscribers=2)
    ros.wait_for(ingest.finished.is_set, 20, 'the file to be read')
    ros.wait_for(lambda: sum(map(len, clouds)) == len(events), 5, 'all events out')
    assert np.array_equal(_joined(clouds), events)
    assert len(clouds) > 50
    # every sampled message is one of the full stream's messages, unchanged
    full = {int(cloud['t'][0]): cloud for cloud in clouds}
    ros.wait_for(lambda: sum(map(len, sampled)) == ingest.counters['sampled_events'], 5,
                 'the sampled messages')
    assert sampled and all(np.array_equal(full[int(cloud['t'][0])], cloud) for cloud in sampled)
    # a stream of its own, every message counted
    assert sampled_listener.seqs == list(range(len(sampled)))
    largest = max(map(len, clouds))
    assert 4000 <= sum(map(len, sampled)) <= 5000 + largest


def test_replay_waits_for_a_subscriber_on_each_named_topic(ros, tmp_path):
    events = make_events(np.arange(100) % 64, 5, 1, np.arange(100) * 1000)
    path = _raw_file(tmp_path, events, 64, 48)
    ingest = ros.add(IngestNode, source='raw', path=str(path), rate=0.0,
                     wait_for_topics=[graph.COMPENSATED])
    time.sleep(1.0)
    assert not ingest.finished.is_set() and ingest.counters['events'] == 0
    ros.plain_node('recorder').create_subscription(
        _message_module('event_camera_msgs').EventPacket, graph.COMPENSATED, lambda msg: None,
        RELIABLE)
    ros.wait_for(ingest.finished.is_set, 10, 'the replay once /vibes/compensated is recorded')
    assert ingest.counters['events'] == 100


def test_raw_file_source_reads_the_real_evt2_file_at_a_given_resolution(ros, shared_data):
    path = shared_data / 'evt2_gen3_grass' / 'evt2.raw'
    listener, infos = _collect(ros)
    clouds = listener.events
    ingest = ros.add(IngestNode, source='raw', path=str(path), rate=0.0, chunk_bytes=1 << 20,
                     resolution='320x240', wait_for_subscribers=1)
    ros.wait_for(ingest.finished.is_set, 60, 'the file to be read')
    from vibes_ros.core.codecs.raw_file import RawFile
    expected = np.concatenate([r.events for r in RawFile(path, (320, 240)).iter_chunks()])
    ros.wait_for(lambda: sum(map(len, clouds)) == len(expected), 20, 'all events out')
    assert np.array_equal(_joined(clouds), expected)
    assert (infos[-1].width, infos[-1].height) == (320, 240)


def test_bad_resolution_parameter_is_rejected(ros, tmp_path):
    with pytest.raises(ValueError, match='WIDTHxHEIGHT'):
        ros.add(IngestNode, source='raw', path=str(tmp_path / 'x.raw'), resolution='big')


def test_raw_file_source_reads_the_real_aedat4_file_with_its_imu(ros, shared_data):
    from sensor_msgs.msg import Imu

    from vibes_ros.core.codecs.aedat_file import AedatFile
    from vibes_ros.nodes.common import STATE_QOS
    path = shared_data / 'aedat4_dvxplorer' / 'sample.aedat4'
    recording = AedatFile(path)
    expected = np.concatenate([r.events for r in recording.iter_chunks()])
    imu = recording.imu()
    listener, infos = _collect(ros)
    clouds = listener.events
    received_imu = []
    ros.plain_node('imu_listener').create_subscription(
        Imu, graph.IMU, received_imu.append,
        QoSProfile(depth=1000, reliability=STATE_QOS.reliability))
    ingest = ros.add(IngestNode, source='raw', path=str(path), rate=0.0, chunk_bytes=1 << 16,
                     wait_for_subscribers=1)
    ros.wait_for(ingest.finished.is_set, 30, 'the file to be read')
    ros.wait_for(lambda: sum(map(len, clouds)) == len(expected), 10, 'all events out')
    assert np.array_equal(_joined(clouds), expected)
    assert (infos[-1].width, infos[-1].height) == (320, 240)
    ros.wait_for(lambda: len(received_imu) == imu.size, 10, 'every IMU sample')
    assert ingest.counters['imu_samples'] == imu.size == 475
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in received_imu]
    assert stamps == imu['t'].tolist()
    assert received_imu[0].linear_acceleration.y == pytest.approx(imu['ay'][0])


@pytest.mark.parametrize('folder, messages', [('libcaer_cmp_davis346', 100),
                                              ('libcaer_rollover', 201)])
def test_real_libcaer_driver_recordings_replayed_into_ingestion(ros, shared_data, folder,
                                                                messages):
    _message_module('event_camera_msgs')
    bag = shared_data / folder
    listener, _ = _collect(ros)
    clouds = listener.events
    ingest = ros.add(IngestNode, source='driver')
    player = ros.add(PlayerNode, bag=str(bag), reliability='best_effort',
                     wait_for_subscribers=1)
    ros.wait_for(player.finished.is_set, 30, 'the recording to be played')
    expected = _joined([chunk.result.events for chunk in EventBagReader(bag)])
    ros.wait_for(lambda: ingest.counters['packets'] == messages, 10, 'every packet ingested')
    ros.wait_for(lambda: sum(map(len, clouds)) == len(expected), 10, 'all events out')
    # libcaer's nanosecond times go on in EVT 3.0's microseconds
    assert np.array_equal(_joined(clouds), _in_evt3_clock(expected))
    assert ingest.counters['invalid_packets'] == ingest.counters['decoder_drops'] == 0


def test_simulated_camera_waits_for_the_motor_and_vibrates_with_it(ros):
    from vibes_ros.core.simulation import SimulationConfig, Simulator
    from vibes_ros.nodes.motor_driver import MotorDriverNode
    size = {'sim_width': 346, 'sim_height': 260, 'sim_seconds': 0.1}
    # Without the motor's state the fallback voltage 0 would give a still camera (noise only).
    ingest = ros.add(IngestNode, source='sim', sim_follow_motor=True, sim_voltage=0.0, rate=0.0,
                     **size)
    time.sleep(1.0)
    assert ingest.counters['packets'] == 0, 'the simulation started before the motor state'
    ros.add(MotorDriverNode, voltage=2.5)
    ros.wait_for(ingest.finished.is_set, 120, 'the simulated segment')
    still = sum(len(chunk) for chunk in Simulator(SimulationConfig(
        scene='checkerboard', recording='sev', seconds=size['sim_seconds'],
        width=size['sim_width'], height=size['sim_height'])).chunks())
    assert ingest.counters['events'] > 10 * max(still, 1)


def test_ingest_process_stops_at_once_on_sigint_while_its_source_compiles(tmp_path):
    # An empty Numba cache: the replay thread spends seconds compiling the simulator, as on the
    # first launch of an install; one SIGINT must still end the process (launch's SIGTERM
    # follows 5 s after it).
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / 'numba'))
    log = tmp_path / 'ingest.log'
    with open(log, 'wb') as output:
        process = subprocess.Popen(
            [sys.executable, '-m', 'vibes_ros.nodes.ingest', '--ros-args', '-p',
             'sim_follow_motor:=false'], env=env, stdout=output, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 60
        while 'simulating' not in log.read_text():
            assert time.monotonic() < deadline and process.poll() is None, log.read_text()
            time.sleep(0.05)
        process.send_signal(signal.SIGINT)
        sent = time.monotonic()
        code = process.wait(timeout=30)
        stopped_s = time.monotonic() - sent
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    text = log.read_text()
    assert code == 0 and 'Traceback' not in text, text
    assert stopped_s < 3.0, f'the ingest took {stopped_s:.1f} s to stop:\n{text}'
