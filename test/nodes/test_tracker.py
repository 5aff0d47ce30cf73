"""Tracker over real DDS: the event topic it follows and its event-rate budget."""

import numpy as np
import pytest
from sensor_msgs.msg import CameraInfo, PointCloud2

from msg_adapters.pointcloud import camera_info, events_to_pointcloud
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
    full = talker.create_publisher(PointCloud2, graph.EVENTS, EVENT_QOS)
    sampled = talker.create_publisher(PointCloud2, graph.EVENTS_SAMPLED, EVENT_QOS)
    ros.wait_for(lambda: sampled.get_subscription_count() == 1 and tracker.pipeline is not None,
                 10, 'the tracker on the sampled topic')
    assert full.get_subscription_count() == 0
    for index in range(200):
        sampled.publish(events_to_pointcloud(_packet(index), 0, 'cam'))
    ros.wait_for(lambda: tracker.counters['events'] + tracker.counters['skipped_events']
                 == 200_000, 10, 'every packet taken or skipped')
    assert tracker.counters['events'] == pytest.approx(0.25 * 200_000, abs=2000)


def test_tracker_gathers_small_messages_into_batches_and_runs_the_rest_when_idle(ros):
    tracker = ros.add(TrackerNode, batch_s=0.005)
    talker = ros.plain_node('talker')
    talker.create_publisher(CameraInfo, graph.CAMERA_INFO, LATCHED_QOS).publish(
        camera_info(320, 240))
    events = talker.create_publisher(PointCloud2, graph.EVENTS, EVENT_QOS)
    ros.wait_for(lambda: events.get_subscription_count() == 1 and tracker.pipeline is not None,
                 10, 'the tracker')
    for index in range(9):
        events.publish(events_to_pointcloud(_packet(index), 0, 'cam'))
    # every packet reaches the estimator: a batch of 6 ms, then the last 3 ms after the idle wait
    ros.wait_for(lambda: tracker.pipeline.totals.events_in == 9000, 10, 'all events estimated')
    assert tracker.counters['messages'] == 9
