"""Tracker over real DDS: the event topic it follows and its event-rate budget."""

import numpy as np
import pytest
from sensor_msgs.msg import CameraInfo

from msg_adapters.pointcloud import camera_info
from nodes.ros_harness import EventPacketTalker
from vibes_ros.core.events import make_events
from vibes_ros.nodes import graph
from vibes_ros.nodes.common import EVENT_QOS, LATCHED_QOS
from vibes_ros.nodes.tracker import TrackerNode

pytestmark = pytest.mark.ros


def _packet(index, count=1000):
    """Return a 1 ms packet of ``count`` events starting at ``index`` ms."""
    rng = np.random.default_rng(index)
    t = index * 1_000_000 + np.sort(rng.integers(0, 1_000_000, count))
    return make_events(rng.integers(0, 320, count), rng.integers(0, 240, count), 1, t)


def test_tracker_follows_the_sampled_topic_within_its_budget(ros):
    # 1000 events per ms offered (1 Mev/s), 250 k events/s taken: about every fourth packet
    tracker = ros.add(TrackerNode, events_topic=graph.EVENTS_SAMPLED, max_event_rate=2.5e5)
    talker = ros.plain_node('talker')
    talker.create_publisher(CameraInfo, graph.CAMERA_INFO, LATCHED_QOS).publish(
        camera_info(320, 240))
    full = EventPacketTalker(talker, graph.EVENTS, 320, 240, EVENT_QOS)
    sampled = EventPacketTalker(talker, graph.EVENTS_SAMPLED, 320, 240, EVENT_QOS)
    ros.wait_for(lambda: sampled.get_subscription_count() == 1 and tracker.pipeline is not None,
                 10, 'the tracker on the sampled topic')
    assert full.get_subscription_count() == 0
    for index in range(200):
        sampled.publish(_packet(index))
    ros.wait_for(lambda: tracker.counters['events'] + tracker.counters['skipped_events']
                 == 200_000, 30, 'every packet taken or skipped')
    assert tracker.counters['events'] == pytest.approx(0.25 * 200_000, abs=2000)


def test_tracker_gathers_small_messages_into_batches_and_runs_the_rest_when_idle(ros):
    tracker = ros.add(TrackerNode, batch_s=0.005)
    talker = ros.plain_node('talker')
    talker.create_publisher(CameraInfo, graph.CAMERA_INFO, LATCHED_QOS).publish(
        camera_info(320, 240))
    events = EventPacketTalker(talker, graph.EVENTS, 320, 240, EVENT_QOS)
    ros.wait_for(lambda: events.get_subscription_count() == 1 and tracker.pipeline is not None,
                 10, 'the tracker')
    for index in range(9):
        events.publish(_packet(index))
    # every packet reaches the estimator: a batch of 6 ms, then the last 3 ms after the idle wait
    ros.wait_for(lambda: tracker.pipeline.totals.events_in == 9000, 10, 'all events estimated')
    assert tracker.counters['messages'] == 9


def test_tracker_publishes_the_relative_depth_map_of_two_planes(ros):
    from sensor_msgs.msg import Image

    from vibes_ros.core.simulation import SimulationConfig, simulate
    from vibes_ros.nodes.common import STATE_QOS
    recording = simulate(SimulationConfig(
        scene='side_by_side', recording='vev', width=320, height=240, seconds=0.6, threads=2,
        frequency_hz=44.0, amplitude_px=(4.0, 3.0), seed=1))
    tracker = ros.add(TrackerNode, **{'depth.period_s': 0.1, 'seeding.num_trackers': 12,
                                      'init.background': False})
    talker = ros.plain_node('talker')
    maps = []
    talker.create_subscription(Image, graph.DEPTH, maps.append, STATE_QOS)
    talker.create_publisher(CameraInfo, graph.CAMERA_INFO, LATCHED_QOS).publish(
        camera_info(320, 240))
    events = EventPacketTalker(talker, graph.EVENTS, 320, 240, EVENT_QOS)
    ros.wait_for(lambda: events.get_subscription_count() == 1 and tracker.pipeline is not None,
                 10, 'the tracker')
    ms = recording.events['t'] // 1_000_000
    edges = np.flatnonzero(np.diff(ms)) + 1
    for packet in np.split(recording.events, edges):
        events.publish(packet)
    ros.wait_for(lambda: tracker.counters['events'] == len(recording.events), 30,
                 'every event tracked')

    def scale_of(message):
        return np.frombuffer(bytes(message.data), '<f4').reshape(10, 13)

    def sees_both_planes(message):
        scale = scale_of(message)
        return np.isfinite(scale[:, :6]).sum() >= 5 and np.isfinite(scale[:, 7:]).sum() >= 5

    # the worker runs at the lowest priority: on a busy machine a map can take a while; a map
    # of the first window under a young estimate may be confident on the near plane only
    ros.wait_for(lambda: any(map(sees_both_planes, maps)), 60, 'a depth map of both planes')
    message = next(m for m in reversed(maps) if sees_both_planes(m))
    assert (message.encoding, message.width, message.height, message.step) == ('32FC1', 13, 10,
                                                                               52)
    scale = scale_of(message)
    assert np.isfinite(scale).sum() > 20
    # the left half of the view is twice as near as the right half
    assert np.nanmedian(scale[:, 7:]) / np.nanmedian(scale[:, :6]) == pytest.approx(0.5, abs=0.05)
    stamp_ns = message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec
    assert 0 < stamp_ns <= int(recording.events['t'][-1])
