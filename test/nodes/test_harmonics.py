"""The harmonics of the estimate over real DDS: the compensator removes every order, the
tracker takes a motor voltage step as a frequency-change hint."""

import math

import numpy as np
import pytest
from geometry_msgs.msg import TwistWithCovarianceStamped
from sensor_msgs.msg import CameraInfo, PointCloud2
from std_msgs.msg import Float64MultiArray

from msg_adapters.pointcloud import camera_info
from nodes.ros_harness import collect_event_packets, EventPacketTalker
from vibes_ros.core.events import make_events
from vibes_ros.nodes import graph
from vibes_ros.nodes.common import EVENT_QOS, LATCHED_QOS, STATE_QOS
from vibes_ros.nodes.compensator import CompensatorNode
from vibes_ros.nodes.motion_messages import (
    harmonics_to_message, message_to_harmonics, motion_to_message)
from vibes_ros.nodes.tracker import TrackerNode

pytestmark = pytest.mark.ros

OMEGA = 2 * math.pi * 40.0
PLANE = np.array([[2.0, 0.0, 0.0, 1.0], [0.8, -0.4, 0.3, 0.0], [0.0, 0.5, -0.6, 0.2]])


def test_harmonics_message_round_trip():
    message = harmonics_to_message(987_654_321, PLANE, 0.4, 'cam')
    assert message.width == 2 and [f.name for f in message.fields][:5] == [
        'order', 'a_x', 'b_x', 'a_y', 'b_y']
    t_ns, plane = message_to_harmonics(message)
    assert t_ns == 987_654_321
    np.testing.assert_array_equal(plane, PLANE[1:])
    assert harmonics_to_message(0, PLANE[:1], 0.0, 'cam').width == 0


def test_the_compensator_removes_every_order_whose_stamp_matches(ros):
    compensator = ros.add(CompensatorNode, preview_rate_hz=0.0)
    talker = ros.plain_node('talker')
    info_pub = talker.create_publisher(CameraInfo, graph.CAMERA_INFO, LATCHED_QOS)
    motion_pub = talker.create_publisher(TwistWithCovarianceStamped, graph.MOTION, STATE_QOS)
    harmonics_pub = talker.create_publisher(PointCloud2, graph.HARMONICS, STATE_QOS)
    events_pub = EventPacketTalker(talker, graph.EVENTS, 320, 240, EVENT_QOS)
    outputs = []
    collect_event_packets(talker, graph.COMPENSATED, outputs, EVENT_QOS)
    info_pub.publish(camera_info(320, 240))
    ros.wait_for(lambda: harmonics_pub.get_subscription_count() >= 1, 10, 'the subscription')
    # the tracker's order: the harmonics, then the motion estimate with the same stamp
    harmonics_pub.publish(harmonics_to_message(0, PLANE, 0.0, ''))
    motion_pub.publish(motion_to_message(0, (*PLANE[0], 0.0, OMEGA), np.zeros(6), ''))
    ros.wait_for(lambda: compensator.motion is not None and compensator.harmonics is not None
                 and compensator._size == (320, 240), 10, 'the estimate and its harmonics')
    rng = np.random.default_rng(5)
    t = np.sort(rng.integers(0, 30_000, 800)) * 1000   # microseconds, as EVT 3.0 carries them
    events = make_events(rng.integers(10, 300, 800), rng.integers(10, 220, 800), 1, t)
    ros.wait_for(lambda: events_pub.get_subscription_count() >= 1, 10, 'the event subscription')
    events_pub.publish(events)
    ros.wait_for(lambda: len(outputs) == 1, 10, 'the compensated packet')
    theta = OMEGA * t * 1e-9
    d_x = sum(a * np.sin(k * theta) + b * np.cos(k * theta)
              for k, (a, b, _, _) in enumerate(PLANE, start=1))
    d_y = sum(a * np.sin(k * theta) + b * np.cos(k * theta)
              for k, (_, _, a, b) in enumerate(PLANE, start=1))
    np.testing.assert_array_equal(outputs[0]['x'], np.floor(events['x'] - d_x + 0.5))
    np.testing.assert_array_equal(outputs[0]['y'], np.floor(events['y'] - d_y + 0.5))
    # harmonics of another estimate (another stamp) are not mixed into this one
    motion_pub.publish(motion_to_message(5_000_000, (*PLANE[0], 0.0, OMEGA), np.zeros(6), ''))
    ros.wait_for(lambda: compensator.motion[0] == 5_000_000, 10, 'the newer estimate')
    events_pub.restart()
    events_pub.publish(events)
    ros.wait_for(lambda: len(outputs) == 2, 10, 'the second packet')
    # the same times again in a new input stream: the evt3 output starts over with it
    assert compensator.counters['input_restarts'] == 1
    theta = OMEGA * (t - 5_000_000) * 1e-9
    np.testing.assert_array_equal(outputs[1]['x'], np.floor(
        events['x'] - 2.0 * np.sin(theta) + 0.5))


def test_a_voltage_step_is_a_frequency_change_hint(ros):
    tracker = ros.add(TrackerNode)
    talker = ros.plain_node('talker')
    talker.create_publisher(CameraInfo, graph.CAMERA_INFO, LATCHED_QOS).publish(
        camera_info(320, 240))
    motor = talker.create_publisher(Float64MultiArray, graph.MOTOR_STATE, STATE_QOS)
    ros.wait_for(lambda: motor.get_subscription_count() >= 1 and tracker.pipeline is not None,
                 10, 'the tracker')
    # a slow drift of a millivolt per state does not change the speed by init.jump_rad_s; a
    # step from 2.0 to 2.4 V does (about 100 rad/s on the motor model)
    for voltage in (2.0, 2.001, 2.002, 2.003, 2.4, 2.4):
        motor.publish(Float64MultiArray(data=[voltage, 0.0, 0.0, 0.0, 1.0]))
    ros.wait_for(lambda: tracker._speed_watch.voltage_v == 2.4, 10, 'the motor states')
    assert tracker.counters['motor_hints'] == 1
