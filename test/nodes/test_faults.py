"""Injected faults with real nodes over real DDS: what survives, what is counted, what is lost."""

import logging
import os
import pathlib
import signal
import time

import numpy as np
import pytest
import yaml

from msg_adapters.bags import iter_messages
from msg_adapters.mcap_storage import CHUNK_SIZE
from nodes.ros_harness import EventPacketTalker, node_process
from vibes_ros.core.events import make_events
from vibes_ros.nodes import graph
from vibes_ros.nodes.common import EVENT_QOS, watch_diagnostics

pytestmark = pytest.mark.ros

WIDTH, HEIGHT = 640, 480
#: Events per packet: about 10 kB of evt3, so a recording fills several MCAP chunks.
PACKET_EVENTS = 4000


def _packet_events(index, rng):
    """Return the events of packet ``index``: 1 ms of random pixels, time-sorted."""
    t = np.sort(rng.integers(0, 1_000_000, PACKET_EVENTS)) + index * 1_000_000
    return make_events(rng.integers(0, WIDTH, PACKET_EVENTS), rng.integers(0, HEIGHT,
                       PACKET_EVENTS), rng.integers(0, 2, PACKET_EVENTS), t)


def _written(diagnostics, topic):
    """Return the messages the recorder reported written on ``topic`` (0 before its first)."""
    return int(diagnostics.get('vibes_recorder', {}).get(f'messages {topic}', 0))


@pytest.mark.parametrize('stop_signals', [(signal.SIGINT,), (signal.SIGINT, signal.SIGINT),
                                          (signal.SIGTERM,), (signal.SIGKILL,)],
                         ids=['SIGINT', 'SIGINT twice', 'SIGTERM', 'SIGKILL'])
def test_recorder_process_stopped_mid_stream_leaves_a_readable_bag(ros, tmp_path, stop_signals,
                                                                   caplog):
    out = tmp_path / 'bag'
    node = ros.plain_node('talker')
    diagnostics = watch_diagnostics(node)
    talker = EventPacketTalker(node, graph.EVENTS, WIDTH, HEIGHT, EVENT_QOS)
    rng = np.random.default_rng(7)
    with node_process('recorder', tmp_path / 'recorder.log', output=out,
                      topics=[graph.EVENTS], discovery_period=0.05) as recorder:
        ros.wait_for(lambda: talker.get_subscription_count() >= 1, 30, 'the recorder')
        # a first part that the recorder reports written, then the signal mid-stream
        before = 300
        for index in range(before):
            talker.publish(_packet_events(index, rng), index)
        ros.wait_for(lambda: _written(diagnostics, graph.EVENTS) == before, 30,
                     'the recorder to write the first part')
        for index in range(before, before + 100):
            talker.publish(_packet_events(index, rng), index)
            if index == before + 50:
                for stop_signal in stop_signals:
                    # a user pressing Ctrl-C twice: the second may land in the bag's close
                    recorder.send_signal(stop_signal)
                    time.sleep(0.01)
        code = recorder.wait(timeout=20)
    log = (tmp_path / 'recorder.log').read_text()
    with caplog.at_level(logging.WARNING, logger='msg_adapters.bags'):
        records = [record for _, _, _, record in iter_messages(out, [graph.EVENTS])]
    seqs = [record.seq for record in records]
    # what the bag holds is the stream from its start, nothing missing in between
    assert seqs == list(range(len(seqs))), log
    if signal.SIGKILL in stop_signals:
        assert code == -signal.SIGKILL and not (out / 'metadata.yaml').exists()
        # the complete chunks are read; the one being filled is lost
        assert 'was not closed' in caplog.text
        packet_bytes = min(len(record.events) for record in records)
        assert before - CHUNK_SIZE // packet_bytes - 1 <= len(seqs) <= before + 51, log
        return
    assert code == 0 and 'Traceback' not in log, log
    assert len(seqs) >= before and 'was not closed' not in caplog.text
    metadata = yaml.safe_load((out / 'metadata.yaml').read_text())
    assert metadata['rosbag2_bagfile_information']['message_count'] == len(seqs)


FREQUENCY_HZ = 40.0
SIM_WIDTH, SIM_HEIGHT = 240, 180


def _looped(recording, laps, start_ns=0, frequency_hz=FREQUENCY_HZ, scene='checkerboard'):
    """Return ``laps`` x 0.5 s of a simulated checkerboard as 10 ms chunks from ``start_ns``.

    0.5 s are simulated (whole periods) and repeated, so a vibration runs on seamlessly.
    """
    from vibes_ros.core.simulation import SensorConfig, SimulationConfig, Simulator
    lap_ns = 500_000_000
    simulator = Simulator(SimulationConfig(
        scene=scene, scene_motion='static', recording=recording, seconds=lap_ns / 1e9,
        width=SIM_WIDTH, height=SIM_HEIGHT, frequency_hz=frequency_hz, amplitude_px=(2.0, 1.5),
        seed=1, sensor=SensorConfig(contrast_on=0.5, contrast_off=0.5)))
    lap = np.concatenate(list(simulator.chunks()))
    chunks = []
    for index in range(laps):
        events = lap.copy()
        events['t'] += start_ns + index * lap_ns
        chunks += np.array_split(events, np.searchsorted(
            events['t'], np.arange(1, 50) * 10_000_000 + start_ns + index * lap_ns))
    return chunks, simulator.ground_truth


@pytest.fixture(scope='module')
def vibrating_stream():
    """Return 3 s of a camera vibrating over a checkerboard as 10 ms chunks, and the truth."""
    return _looped('vev', 6)


#: Hz the estimate may be off 1.8 s after the stream came back (the filter is still settling;
#: the scene-change test read 0.01-0.03 Hz alone, 0.10 once in a full run on the loaded machine,
#: where messages reach the tracker in other batches).
SETTLING_HZ = 0.15


def _tracking_after(tracker, t_ns):
    """Return True once the tracker's estimate is ``tracking`` at sensor time past ``t_ns``."""
    estimate = tracker.pipeline.estimate if tracker.pipeline is not None else None
    return estimate is not None and estimate.state == 'tracking' and estimate.t_ns > t_ns


def _assert_estimate_back(tracker, t_ns, truth):
    """Assert the tracker's estimate is ``tracking`` past ``t_ns`` at the true frequency."""
    assert _tracking_after(tracker, t_ns), tracker.pipeline.estimate
    assert tracker.pipeline.estimate.frequency_hz == pytest.approx(truth.frequency_hz,
                                                                   abs=SETTLING_HZ)


def _drive(driver, chunks, indices):
    """Publish ``chunks[i]`` for ``i`` in ``indices`` as the driver's packets, paced loosely."""
    for index in indices:
        events = chunks[index]
        driver.publish(events, int(events['t'][-1]))
        time.sleep(0.01)


def test_camera_topic_stops_and_resumes(ros, vibrating_stream):
    from vibes_ros.nodes.common import DRIVER_QOS
    from vibes_ros.nodes.compensator import CompensatorNode
    from vibes_ros.nodes.ingest import IngestNode
    from vibes_ros.nodes.tracker import TrackerNode
    chunks, truth = vibrating_stream
    ingest = ros.add(IngestNode, source='driver')
    tracker = ros.add(TrackerNode)
    compensator = ros.add(CompensatorNode, preview_rate_hz=0.0)
    driver = EventPacketTalker(ros.plain_node('driver'), graph.DRIVER_EVENTS, SIM_WIDTH,
                               SIM_HEIGHT, DRIVER_QOS)
    ros.wait_for(lambda: driver.get_subscription_count() >= 1, 10, 'the ingest')
    ros.wait_for(lambda: ingest._events_pub.get_subscription_count() >= 2, 10, 'the graph')
    # 0.9 s of stream, 0.3 s whose packets the driver counted but never delivered, 1.8 s more
    paused = range(90, 120)
    _drive(driver, chunks, range(paused.start))
    ros.wait_for(lambda: _tracking_after(tracker, 0), 60, 'tracking before the pause')
    time.sleep(1.0)  # no packet for a second
    driver.writer.seq += len(paused)
    _drive(driver, chunks, range(paused.stop, len(chunks)))
    resumed_ns = int(chunks[paused.stop]['t'][0])
    sent = sum(len(events) for index, events in enumerate(chunks) if index not in paused)
    ros.wait_for(lambda: ingest.counters['events'] == sent, 30, 'every delivered event ingested')
    # the lost packets are counted where they went missing, and nothing downstream
    assert ingest.counters['sequence_gaps'] == len(paused)
    ros.wait_for(lambda: compensator.counters['events_in'] == sent, 60, 'compensation of all')
    ros.wait_for(lambda: tracker.counters['events'] == sent, 60, 'tracking of all')
    assert compensator.counters['sequence_gaps'] == tracker.counters['sequence_gaps'] == 0
    # the estimate came back after the pause, at the true frequency
    _assert_estimate_back(tracker, resumed_ns, truth)


def test_ingest_killed_and_restarted_the_graph_runs_on(ros, vibrating_stream, tmp_path):
    from vibes_ros.nodes.common import DRIVER_QOS
    from vibes_ros.nodes.compensator import CompensatorNode
    from vibes_ros.nodes.tracker import TrackerNode
    chunks, truth = vibrating_stream
    tracker = ros.add(TrackerNode)
    compensator = ros.add(CompensatorNode, preview_rate_hz=0.0)
    node = ros.plain_node('driver')
    diagnostics = watch_diagnostics(node)
    driver = EventPacketTalker(node, graph.DRIVER_EVENTS, SIM_WIDTH, SIM_HEIGHT, DRIVER_QOS)

    def ingest_up():
        diagnostics.pop('vibes_ingest', None)
        ros.wait_for(lambda: driver.get_subscription_count() >= 1, 30, 'the ingest')
        ros.wait_for(lambda: node.count_publishers(graph.EVENTS) >= 1
                     and 'vibes_ingest' in diagnostics, 30, 'the ingest publishing')

    def ingested(key='events'):
        return int(diagnostics.get('vibes_ingest', {}).get(key, -1))

    killed = range(90, 120)
    with node_process('ingest', tmp_path / 'ingest.log', source='driver') as ingest:
        ingest_up()
        _drive(driver, chunks, range(killed.start))
        ros.wait_for(lambda: _tracking_after(tracker, 0), 60, 'tracking before the kill')
        # every packet of the first part taken, so the count compared below no longer grows
        ros.wait_for(lambda: ingested('packets') + ingested('sequence_gaps') >= killed.start,
                     30, 'the first part ingested')
        ros.wait_for(lambda: compensator.counters['events_in'] == ingested() > 0, 30,
                     'the first part compensated')
        first = ingested()
        ingest.send_signal(signal.SIGKILL)
        ingest.wait(timeout=10)
        # the driver runs on while no ingest takes its packets
        _drive(driver, chunks, killed)
    with node_process('ingest', tmp_path / 'ingest_restarted.log', source='driver'):
        ingest_up()
        # best effort, as drivers publish: packets sent before the driver has matched the new
        # reader (it may still see the killed one's) go unheard, so one at a time until one is
        # taken; from then on what the link drops is counted by seq
        sent, deadline = killed.stop, time.monotonic() + 30.0
        while ingested('packets') < 1:
            assert time.monotonic() < deadline, 'the restarted ingest took no packet'
            _drive(driver, chunks, [sent])
            sent += 1
            time.sleep(0.3)
        _drive(driver, chunks, range(sent, len(chunks)))
        ros.wait_for(lambda: ingested('packets') + ingested('sequence_gaps')
                     >= len(chunks) - sent + 1, 30, 'the restarted ingest to take the rest')
        ros.wait_for(lambda: compensator.counters['events_in'] == first + ingested()
                     and tracker.counters['events'] == first + ingested(), 60,
                     'the restarted ingest\'s events compensated and tracked')
        log = (tmp_path / 'ingest_restarted.log').read_text()
    resumed_ns = int(chunks[killed.stop]['t'][0])
    # the consumers saw a new stream from the restarted ingest, nothing lost within either
    assert tracker.counters['input_restarts'] == 1, log
    assert compensator.counters['sequence_gaps'] == tracker.counters['sequence_gaps'] == 0
    _assert_estimate_back(tracker, resumed_ns, truth)


PROFILES = pathlib.Path(__file__).resolve().parents[2] / 'config'


def _large_packets(path, count=3, events_per_packet=700_000):
    """Write ``count`` EventPackets of 2-4 MB of evt3 on /vibes/events; return their payloads."""
    from msg_adapters.bags import BagWriter
    from msg_adapters.event_packet import PacketWriter
    from msg_adapters.typestore import EVENT_PACKET
    rng = np.random.default_rng(11)
    writer = PacketWriter(1280, 720)
    payloads = []
    with BagWriter(path) as bag:
        bag.add_topic(graph.EVENTS, EVENT_PACKET)
        for index in range(count):
            t = np.sort(rng.integers(0, 100_000_000, events_per_packet)) + index * 100_000_000
            events = make_events(rng.integers(0, 1280, events_per_packet),
                                 rng.integers(0, 720, events_per_packet),
                                 rng.integers(0, 2, events_per_packet), t)
            packet = writer.pack(events, index, record=True)
            payloads.append(bytes(packet.events))
            bag.write(graph.EVENTS, 10**9 * (index + 1), packet)
    return payloads


@pytest.mark.parametrize('profile', ['fastdds_local.xml', 'fastdds_robot.xml', None],
                         ids=['local', 'robot', 'default'])
def test_packets_larger_than_the_default_shared_memory_segment_cross_processes(ros, tmp_path,
                                                                               profile):
    # best effort, as a camera driver publishes: a lost fragment loses the whole packet
    payloads = _large_packets(tmp_path / 'large')
    assert all(2 << 20 <= len(payload) <= 4 << 20 for payload in payloads)
    env = dict(os.environ)
    env.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
    if profile is not None:
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(PROFILES / profile)
    out = tmp_path / 'recorded'
    diagnostics = watch_diagnostics(ros.plain_node('watcher'))
    with node_process('recorder', tmp_path / 'recorder.log', env=env, output=out,
                      topics=[graph.EVENTS], discovery_period=0.05) as recorder, \
            node_process('player', tmp_path / 'player.log', env=env, bag=tmp_path / 'large',
                         topics=[graph.EVENTS], rate=10.0, wait_for_subscribers=1,
                         reliability='best_effort') as player:
        deadline = time.monotonic() + 60
        while 'playback finished' not in (tmp_path / 'player.log').read_text():
            assert time.monotonic() < deadline and player.poll() is None, 'no playback'
            time.sleep(0.1)
        if profile is None:
            time.sleep(1.0)  # what may still arrive
        else:
            ros.wait_for(lambda: _written(diagnostics, graph.EVENTS) == len(payloads), 30,
                         'the recorder to write every packet')
        recorder.send_signal(signal.SIGINT)
        recorder.wait(timeout=20)
    log = (tmp_path / 'recorder.log').read_text() + (tmp_path / 'player.log').read_text()
    received = [bytes(record.events) for _, _, _, record in iter_messages(out, [graph.EVENTS])]
    if profile is None:
        # Fast DDS's own 512 KiB segments split each packet; best effort loses some (1-2 of the
        # 3 in three runs): what arrives is intact and in order
        assert all(payload in payloads for payload in received), log
        assert received == sorted(received, key=payloads.index), log
        return
    assert received == payloads, log


def test_a_subscriber_far_slower_than_the_publisher_drops_the_oldest_counted(ros):
    from msg_adapters.event_packet import PacketReceiver
    from msg_adapters.typestore import EVENT_PACKET, rclpy_type
    receiver = PacketReceiver()
    received = []

    def slow(data):
        received.append(receiver.receive(data).packet.seq)
        time.sleep(0.01)
    # the graph's event QoS on both sides, as between the ingest and a lagging consumer
    subscription = ros.plain_node('slow').create_subscription(
        rclpy_type(EVENT_PACKET), '/fault/events', slow, EVENT_QOS, raw=True)
    talker = EventPacketTalker(ros.plain_node('fast'), '/fault/events', WIDTH, HEIGHT,
                               EVENT_QOS)
    ros.wait_for(lambda: talker.get_subscription_count() >= 1
                 and subscription.get_publisher_count() >= 1, 10, 'the slow subscriber')
    rng = np.random.default_rng(3)
    events = _packet_events(0, rng)[:200]
    published = 4 * EVENT_QOS.depth

    def publish(index):
        shifted = events.copy()
        shifted['t'] += index * 1_000_000
        talker.publish(shifted, index)
    # the first message taken before the burst: drops before a reader's first message are
    # not gaps it can see (its history may overwrite them before the executor takes one)
    publish(0)
    ros.wait_for(lambda: received == [0], 10, 'the first message')
    for index in range(1, published):
        publish(index)
    taken_while_publishing = len(received)
    ros.wait_for(lambda: received and received[-1] == published - 1, 60, 'the last message')
    # what waited was bounded by the queues (writer and reader), never the whole backlog
    assert len(received) - taken_while_publishing <= 2 * EVENT_QOS.depth
    # every message is received or counted missing by seq
    assert len(received) + receiver.gaps.missing == published
    assert receiver.gaps.missing > 0 and received == sorted(received)


#: A disk that takes this long for every bag write (s): 200 messages a second.
SLOW_WRITE_S = 0.005


def test_a_disk_slower_than_the_stream_costs_counted_messages_only(ros, tmp_path):
    from vibes_ros.nodes.recorder import RecorderNode
    recorder = ros.add(RecorderNode, output=str(tmp_path / 'bag'), topics=[graph.EVENTS],
                       discovery_period=0.05, queue_depth=200)
    talker = EventPacketTalker(ros.plain_node('talker'), graph.EVENTS, WIDTH, HEIGHT, EVENT_QOS)
    ros.wait_for(lambda: talker.get_subscription_count() >= 1, 10, 'the recorder')
    write = recorder._writer.write_raw

    def slow_write(*args):
        time.sleep(SLOW_WRITE_S)   # the bag's disk, not the recorder, is slow
        write(*args)
    recorder._writer.write_raw = slow_write
    rng = np.random.default_rng(5)
    events = _packet_events(0, rng)[:200]
    published = 3000
    for index in range(published):
        shifted = events.copy()
        shifted['t'] += index * 1_000_000
        talker.publish(shifted, index)
    written_while_publishing = recorder.counts[graph.EVENTS]
    gaps = recorder._gaps[graph.EVENTS]
    ros.wait_for(lambda: gaps.last == published - 1, 60, 'the last message written')
    written = recorder.counts[graph.EVENTS]
    # what waited for the disk was bounded by the queues, never the whole backlog
    assert written - written_while_publishing <= 2 * 200
    missing = recorder.sequence_gaps[graph.EVENTS]
    recorder.close()
    seqs = [record.seq for _, _, _, record in iter_messages(tmp_path / 'bag', [graph.EVENTS])]
    # every message is in the bag or counted missing, and the bag's stream runs in order
    assert missing > 0 and len(seqs) == written and len(seqs) + missing + seqs[0] == published
    assert seqs == sorted(set(seqs)) and seqs[-1] == published - 1


def test_sensor_clock_wraps_and_jumps_back_the_stream_goes_on(ros):
    from vibes_ros.nodes.common import DRIVER_QOS
    from vibes_ros.nodes.compensator import CompensatorNode
    from vibes_ros.nodes.ingest import IngestNode
    from vibes_ros.nodes.tracker import TrackerNode
    ingest = ros.add(IngestNode, source='driver')
    tracker = ros.add(TrackerNode)
    compensator = ros.add(CompensatorNode, preview_rate_hz=0.0)
    driver = EventPacketTalker(ros.plain_node('driver'), graph.DRIVER_EVENTS, WIDTH, HEIGHT,
                               DRIVER_QOS)
    ros.wait_for(lambda: driver.get_subscription_count() >= 1, 10, 'the ingest')
    ros.wait_for(lambda: ingest._events_pub.get_subscription_count() >= 2, 10, 'the graph')
    rng = np.random.default_rng(5)

    def publish(start_ns, count):
        for index in range(count):
            events = _packet_events(0, rng)[::4]
            events['t'] = start_ns + index * 10_000_000 + events['t'] * 10
            driver.publish(events, index)
            time.sleep(0.01)
    # sensor time as the camera counts it: 16.70-16.90 s crosses EVT 3.0's 24-bit wrap
    driver.writer.time_base_ns = 0
    publish(16_700_000_000, 20)
    # then the sensor clock jumps back 0.1 s (seq runs on): decoders read it as one more wrap
    seq = driver.writer.seq
    driver.restart()
    driver.writer.seq, driver.writer.time_base_ns = seq, 0
    publish(16_800_000_000, 20)
    sent = 40 * len(_packet_events(0, rng)[::4])
    ros.wait_for(lambda: ingest.counters['events'] == sent, 30, 'every event ingested')
    assert ingest.counters['clock_wraps'] == 2 and ingest.counters['sequence_gaps'] == 0
    ros.wait_for(lambda: compensator.counters['events_in'] == sent
                 and tracker.counters['events'] == sent, 30, 'the stream through both')
    assert compensator.counters['invalid_messages'] == tracker.counters['invalid_messages'] == 0


def _track_segments(ros, segments):
    """Feed the tracker ``segments`` of chunks in turn; return it and its state after each.

    A segment may be a function of the tracker node that returns the chunks, called once the
    segments before it were taken.
    """
    from sensor_msgs.msg import CameraInfo

    from msg_adapters.pointcloud import camera_info
    from vibes_ros.nodes.common import LATCHED_QOS
    from vibes_ros.nodes.tracker import TrackerNode
    tracker = ros.add(TrackerNode)
    node = ros.plain_node('camera')
    node.create_publisher(CameraInfo, graph.CAMERA_INFO, LATCHED_QOS).publish(
        camera_info(SIM_WIDTH, SIM_HEIGHT, 0, 'cam'))
    talker = EventPacketTalker(node, graph.EVENTS, SIM_WIDTH, SIM_HEIGHT, EVENT_QOS)
    ros.wait_for(lambda: tracker.pipeline is not None
                 and talker.get_subscription_count() >= 1, 10, 'the tracker subscribing')
    states = []
    sent = 0
    for chunks in segments:
        chunks = chunks(tracker) if callable(chunks) else chunks
        for events in chunks:
            talker.publish(events, int(events['t'][-1]))
            time.sleep(0.005)
        sent += sum(len(events) for events in chunks)
        ros.wait_for(lambda: tracker.counters['events'] == sent, 60, 'the tracker to take all')
        states.append(tracker.pipeline.estimate.state)
    return tracker, states


def test_motor_stops_and_restarts_at_another_voltage(ros, vibrating_stream):
    # 1 s at 40 Hz, 0.5 s of the camera at rest, 1.5 s at 50 Hz
    tracker, states = _track_segments(ros, [
        vibrating_stream[0][:100], _looped('sev', 1, 1_000_000_000)[0],
        _looped('vev', 3, 1_500_000_000, frequency_hz=50.0)[0]])
    # tracking, then no vibration (this run: recovering), then tracking the new frequency
    assert states[0] == 'tracking' and states[1] != 'tracking' and states[2] == 'tracking', states
    assert tracker.pipeline.estimate.frequency_hz == pytest.approx(50.0, abs=SETTLING_HZ)


def test_scene_replaced_by_another_the_estimate_goes_on(ros, vibrating_stream):
    # 1 s of the checkerboard, then another scene (the logo) at the same vibration
    logo, truth = _looped('vev', 3, 1_000_000_000, scene='logo')
    tracker, states = _track_segments(ros, [vibrating_stream[0][:100], logo])
    assert states == ['tracking', 'tracking'], states
    assert tracker.pipeline.estimate.t_ns > 2_000_000_000
    assert tracker.pipeline.estimate.frequency_hz == pytest.approx(truth.frequency_hz,
                                                                   abs=SETTLING_HZ)


def test_every_tracker_lost_to_a_new_scene_the_estimate_goes_on(ros, vibrating_stream):
    """1 s of the checkerboard, then the logo with no event near any tracker: each tracker
    falls silent, is released and seeded anew on the new scene's texture."""
    from vibes_ros.core.tracking.haste import FREE
    logo, truth = _looped('vev', 3, 1_000_000_000, scene='logo')
    before = {}

    def dark_where_tracked(tracker):
        trackers = tracker.pipeline.trackers
        started = np.flatnonzero(trackers.status != FREE)
        before.update({int(k): (int(trackers.cx[k]), int(trackers.cy[k])) for k in started})
        assert len(before) >= 4
        chunks = []
        for events in logo:
            near = np.zeros(len(events), bool)
            for x, y in before.values():
                near |= ((np.abs(events['x'].astype(np.int64) - x) <= 24)
                         & (np.abs(events['y'].astype(np.int64) - y) <= 24))
            chunks.append(events[~near])
        return chunks

    tracker, states = _track_segments(ros, [vibrating_stream[0][:100], dark_where_tracked])
    trackers = tracker.pipeline.trackers
    # every tracker of the first scene was released: none tracks where it did (a tracker left
    # there stays within its vibration of the spot; a new one seeded on the dark square's edge,
    # 24 px off, can move a few pixels into it: one read 22 px off)
    for k, (x, y) in before.items():
        assert trackers.status[k] == FREE or max(abs(int(trackers.cx[k]) - x),
                                                 abs(int(trackers.cy[k]) - y)) > 12, k
    assert np.count_nonzero(trackers.status != FREE) >= 4
    assert states == ['tracking', 'tracking'], states
    assert tracker.pipeline.estimate.t_ns > 2_000_000_000
    assert tracker.pipeline.estimate.frequency_hz == pytest.approx(truth.frequency_hz,
                                                                   abs=SETTLING_HZ)
