"""Player and recorder over real DDS: replay reproduces a bag; a recording reads back."""

import time

import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from msg_adapters.bags import BagWriter, iter_event_packets, iter_messages
from msg_adapters.pointcloud import events_to_pointcloud, pointcloud_to_events
from msg_adapters.typestore import rclpy_type
from nodes.ros_harness import EventPacketTalker
from vibes_ros.core.events import make_events
from vibes_ros.nodes.player import PlayerNode
from vibes_ros.nodes.recorder import RecorderNode

pytestmark = pytest.mark.ros

CLOUD = 'sensor_msgs/msg/PointCloud2'
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def _clouds(count, seed=3):
    """Return ``count`` small random event clouds (rosbags records) with their event arrays."""
    rng = np.random.default_rng(seed)
    chunks = []
    for index in range(count):
        size = int(rng.integers(0, 50))
        t = np.sort(rng.integers(0, 10**6, size)) + index * 10**6
        events = make_events(rng.integers(0, 640, size), rng.integers(0, 480, size),
                             rng.integers(0, 2, size), t)
        chunks.append(events)
    return chunks


def _write_cloud_bag(path, chunks, spacing_ns=2_000_000):
    """Write one cloud per chunk on /a, and every third also on /b, ``spacing_ns`` apart."""
    with BagWriter(path) as writer:
        writer.add_topic('/a', CLOUD)
        writer.add_topic('/b', CLOUD)
        for index, events in enumerate(chunks):
            t_ns = 10**18 + index * spacing_ns
            writer.write('/a', t_ns, events_to_pointcloud(events, t_ns, 'cam', record=True))
            if index % 3 == 0:
                writer.write('/b', t_ns, events_to_pointcloud(events, t_ns, 'cam', record=True))


def test_player_reproduces_count_and_order_of_mcap_bag(ros, tmp_path):
    chunks = _clouds(60)
    bag = tmp_path / 'clouds'
    _write_cloud_bag(bag, chunks, spacing_ns=5_000_000)
    listener = ros.plain_node('listener')
    received = []
    cloud_class = rclpy_type(CLOUD)
    arrivals = []

    def on_cloud(msg, topic):
        arrivals.append(time.monotonic())
        received.append((topic, msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec,
                         pointcloud_to_events(msg).copy()))
    for topic in ('/a', '/b'):
        listener.create_subscription(
            cloud_class, topic, lambda msg, topic=topic: on_cloud(msg, topic), RELIABLE)
    player = ros.add(PlayerNode, bag=str(bag), rate=2.0, wait_for_subscribers=1)
    ros.wait_for(player.finished.is_set, 20, 'playback to end')
    ros.wait_for(lambda: len(received) == 80, 5, '80 messages')
    # DDS orders each topic, not the interleaving of two topics' subscriptions.
    for topic in ('/a', '/b'):
        bag_stamps = [t_ns for bag_topic, _, t_ns, _ in iter_messages(bag) if bag_topic == topic]
        assert [stamp for got, stamp, _ in received if got == topic] == bag_stamps
    a_events = [events for topic, _, events in received if topic == '/a']
    assert all(np.array_equal(got, want) for got, want in zip(a_events, chunks))
    # 59 gaps of 5 ms at rate 2 take 147.5 ms from the first message to the last: the original
    # timing, not as fast as possible (tens of ms); DDS may deliver the first one late
    assert arrivals[-1] - arrivals[0] >= 0.1475 - 0.01


def test_player_replays_real_sqlite3_driver_recording(ros, evt3_trigger_bag):
    pytest.importorskip('event_camera_msgs.msg', reason='event_camera_msgs is not built; run '
                        'scripts/build_interfaces')
    from event_camera_msgs.msg import EventPacket
    listener = ros.plain_node('listener')
    sequence = []
    listener.create_subscription(EventPacket, '/event_camera/events',
                                 lambda msg: sequence.append(msg.seq), RELIABLE)
    player = ros.add(PlayerNode, bag=str(evt3_trigger_bag), rate=4.0, wait_for_subscribers=1)
    ros.wait_for(player.finished.is_set, 20, 'playback to end')
    ros.wait_for(lambda: len(sequence) == 105, 5, '105 packets')
    recorded = [record.seq for _, _, _, record in iter_messages(evt3_trigger_bag)]
    assert sequence == recorded


def test_player_start_offset_skips_the_beginning(ros, tmp_path):
    chunks = _clouds(50)
    bag = tmp_path / 'clouds'
    _write_cloud_bag(bag, chunks, spacing_ns=10_000_000)
    listener = ros.plain_node('listener')
    stamps = []
    listener.create_subscription(
        rclpy_type(CLOUD), '/a', lambda msg: stamps.append(msg.header.stamp.nanosec), RELIABLE)
    player = ros.add(PlayerNode, bag=str(bag), topics=['/a'], rate=10.0, start_offset=0.2,
                     wait_for_subscribers=1)
    ros.wait_for(player.finished.is_set, 20, 'playback to end')
    ros.wait_for(lambda: len(stamps) == 30, 5, 'the last 30 messages')
    assert stamps[0] == 20 * 10_000_000


def test_recorder_output_reads_back_with_rosbags(ros, tmp_path):
    out = tmp_path / 'recording'
    recorder = ros.add(RecorderNode, output=str(out), topics=['/vibes/events'],
                       discovery_period=0.05)
    talker = EventPacketTalker(ros.plain_node('talker'), '/vibes/events', 640, 480, RELIABLE)
    ros.wait_for(lambda: talker.get_subscription_count() >= 1, 10, 'the recorder subscribing')
    chunks = _clouds(200, seed=5)
    for index, events in enumerate(chunks):
        if index == 150:
            talker.writer.seq += 3  # three messages lost on the way
        talker.publish(events, 1000 + index)
    ros.wait_for(lambda: recorder.counts.get('/vibes/events', 0) == 200, 10, '200 written')
    # the recorder counts what seq says it never received
    assert recorder.sequence_gaps == {'/vibes/events': 3}
    ros.remove(recorder)
    records = [record for _, _, _, record in iter_messages(out, ['/vibes/events'])]
    assert [r.header.stamp.nanosec for r in records] == [1000 + i for i in range(200)]
    decoded = [result.events for _, _, _, result in iter_event_packets(out, '/vibes/events')]
    # EVT 3.0 carries whole microseconds
    assert all(np.array_equal(got['t'], want['t'] - want['t'] % 1000)
               and np.array_equal(got[['x', 'y', 'p']], want[['x', 'y', 'p']])
               for got, want in zip(decoded, chunks))


def test_a_processed_bag_plays_into_the_compensator_as_the_ingest_feeds_it(ros, tmp_path):
    from nodes.ros_harness import collect_event_packets
    from vibes_ros.cli.main import main
    from vibes_ros.nodes import graph
    from vibes_ros.nodes.common import EVENT_QOS
    from vibes_ros.nodes.compensator import CompensatorNode
    simulated, processed = tmp_path / 'sim', tmp_path / 'processed'
    assert main(['simulate', '--scene', 'checkerboard', '--recording', 'vev', '--seconds', '0.2',
                 '--resolution', '160x120', '--seed', '4', simulated.as_posix()]) == 0
    assert main(['process', simulated.as_posix(), processed.as_posix()]) == 0
    compensator = ros.add(CompensatorNode, preview_rate_hz=0.0)
    outputs = []
    collect_event_packets(ros.plain_node('listener'), graph.COMPENSATED, outputs, EVENT_QOS)
    # the processed bag's input stream and its sensor size (latched, as the ingest sends it)
    player = ros.add(PlayerNode, bag=str(processed), topics=[graph.CAMERA_INFO, graph.EVENTS],
                     rate=4.0, wait_for_subscribers=1)
    ros.wait_for(player.finished.is_set, 20, 'playback to end')
    total = sum(len(result.events) for _, _, _, result in iter_event_packets(processed,
                                                                             graph.EVENTS))
    ros.wait_for(lambda: sum(map(len, outputs)) == total > 0, 10, 'every event compensated')
    assert compensator._size == (160, 120)
    assert compensator.counters['sequence_gaps'] == compensator.counters['invalid_messages'] == 0
