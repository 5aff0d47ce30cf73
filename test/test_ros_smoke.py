"""Smoke test of the live path: two rclpy nodes exchange events as PointCloud2 over Fast DDS."""

import time

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import PointCloud2

from msg_adapters.pointcloud import events_to_pointcloud, pointcloud_to_events
from msg_adapters.typestore import time_to_ns
from vibes_ros.core.events import make_events

pytestmark = pytest.mark.ros

#: Seconds the test waits for discovery and delivery before failing.
DEADLINE_S = 8.0


def chunk(index, count=5000):
    """Return the ``index``-th chunk of a reproducible event stream."""
    rng = np.random.default_rng(index)
    t = index * 1_000_000 + np.sort(rng.integers(0, 1_000_000, count))
    return make_events(rng.integers(0, 1280, count), rng.integers(0, 720, count),
                       rng.integers(0, 2, count), t)


def test_events_cross_fast_dds_unchanged():
    context = rclpy.Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    publisher_node = rclpy.create_node('smoke_publisher', context=context)
    subscriber_node = rclpy.create_node('smoke_subscriber', context=context)
    try:
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        received = []
        # Copy: the zero-copy view lives only as long as the message.
        subscriber_node.create_subscription(
            PointCloud2, 'smoke_events',
            lambda msg: received.append((time_to_ns(msg.header.stamp),
                                         pointcloud_to_events(msg).copy())),
            qos)
        publisher = publisher_node.create_publisher(PointCloud2, 'smoke_events', qos)
        executor.add_node(publisher_node)
        executor.add_node(subscriber_node)
        sent = [chunk(index) for index in range(3)]
        deadline = time.monotonic() + DEADLINE_S
        while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        for index, events in enumerate(sent):
            publisher.publish(events_to_pointcloud(events, 1_000 + index, 'camera'))
        while len(received) < len(sent) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert [stamp for stamp, _ in received] == [1_000, 1_001, 1_002]
        for (_, got), events in zip(received, sent):
            assert np.array_equal(got, events)
    finally:
        executor.shutdown()
        publisher_node.destroy_node()
        subscriber_node.destroy_node()
        rclpy.try_shutdown(context=context)
