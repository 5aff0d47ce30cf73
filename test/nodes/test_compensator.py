"""Compensator over real DDS: the estimate's displacement is removed, live on/off, previews."""

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistWithCovarianceStamped
from rclpy.parameter import Parameter
from sensor_msgs.msg import CameraInfo, Image, PointCloud2

from msg_adapters.pointcloud import camera_info, pointcloud_to_events
from nodes.ros_harness import collect_event_packets, EventPacketTalker
from vibes_ros.core.events import make_events
from vibes_ros.nodes import graph
from vibes_ros.nodes.common import EVENT_QOS, LATCHED_QOS, PREVIEW_QOS, STATE_QOS
from vibes_ros.nodes.compensator import CompensatorNode
from vibes_ros.nodes.motion_messages import message_to_motion, motion_to_message

pytestmark = pytest.mark.ros

OMEGA = 2 * math.pi * 50.0


def test_motion_message_round_trip():
    values = (1.5, -0.5, 0.25, 2.0, 0.3, OMEGA)
    message = motion_to_message(123_456_789, values, np.arange(1.0, 7.0), 'cam')
    t_ns, omega, theta, coefficients = message_to_motion(message)
    assert (t_ns, omega, theta, coefficients) == (123_456_789, OMEGA, 0.3, values[:4])
    assert np.diag(np.reshape(message.twist.covariance, (6, 6))).tolist() == [1, 2, 3, 4, 5, 6]


def test_compensator_removes_displacement_and_switches_off_live(ros):
    compensator = ros.add(CompensatorNode, preview_rate_hz=20.0)
    talker = ros.plain_node('talker')
    info_pub = talker.create_publisher(CameraInfo, graph.CAMERA_INFO, LATCHED_QOS)
    motion_pub = talker.create_publisher(TwistWithCovarianceStamped, graph.MOTION, STATE_QOS)
    events_pub = EventPacketTalker(talker, graph.EVENTS, 320, 240, EVENT_QOS)
    outputs, previews = [], []
    collect_event_packets(talker, graph.COMPENSATED, outputs, EVENT_QOS)
    talker.create_subscription(Image, graph.PREVIEW_COMPENSATED, previews.append, PREVIEW_QOS)
    info_pub.publish(camera_info(320, 240))
    # d_x = 2 sin(theta + omega (t - t_ref)) px, d_y = 1 cos(...) px, theta = 0 at t_ref = 0.
    motion_pub.publish(motion_to_message(0, (2.0, 0.0, 0.0, 1.0, 0.0, OMEGA), np.zeros(6), ''))
    ros.wait_for(lambda: compensator.motion is not None and compensator._size == (320, 240),
                 10, 'the estimate and the sensor size')
    rng = np.random.default_rng(2)
    # microsecond stamps, as EVT 3.0 carries them
    t = np.sort(rng.integers(0, 20_000, 500)) * 1000
    events = make_events(rng.integers(10, 300, 500), rng.integers(10, 220, 500), 1, t)
    ros.wait_for(lambda: events_pub.get_subscription_count() >= 1, 10, 'the subscription')
    events_pub.publish(events)
    ros.wait_for(lambda: len(outputs) == 1, 10, 'the compensated packet')
    phase = OMEGA * t * 1e-9
    assert np.array_equal(outputs[0]['x'], np.floor(events['x'] - 2.0 * np.sin(phase) + 0.5))
    assert np.array_equal(outputs[0]['y'], np.floor(events['y'] - np.cos(phase) + 0.5))
    assert np.array_equal(outputs[0]['t'], events['t'])
    assert compensator.counters['events_out'] == len(outputs[0])
    # the preview of the compensated stream counts that packet, 64 grey levels per event
    seen = len(previews)
    ros.wait_for(lambda: len(previews) > seen, 5, 'a preview of the compensated packet')
    expected = np.zeros((240, 320), np.int64)
    np.add.at(expected, (outputs[0]['y'].astype(np.int64), outputs[0]['x'].astype(np.int64)), 64)
    image = np.frombuffer(bytes(previews[-1].data), np.uint8).reshape(240, 320)
    assert np.array_equal(image, np.minimum(expected, 255))

    result = compensator.set_parameters([Parameter('enable', value=False)])[0]
    assert result.successful
    later = events.copy()
    later['t'] += 20_000_000
    events_pub.publish(later)
    ros.wait_for(lambda: len(outputs) == 2, 10, 'the passed-through packet')
    assert np.array_equal(outputs[1], later)
    ros.wait_for(lambda: previews, 5, 'a preview image')
    assert (previews[-1].width, previews[-1].height, previews[-1].encoding) == (320, 240, 'mono8')
    rejected = compensator.set_parameters([Parameter('preview_rate_hz', value=500.0)])[0]
    assert not rejected.successful and compensator.params.config['preview_rate_hz'] == 20.0


@pytest.mark.parametrize('encoding', ['evt3', 'mono'])
def test_packets_before_the_camera_info_and_the_optional_cloud(ros, encoding):
    # evt3 packets state their sensor size and go on at once; other encodings are dropped
    # (counted) until the CameraInfo gives the size their events are encoded for
    compensator = ros.add(CompensatorNode, preview_rate_hz=0.0, publish_cloud=True)
    talker = ros.plain_node('talker')
    info_pub = talker.create_publisher(CameraInfo, graph.CAMERA_INFO, LATCHED_QOS)
    events_pub = EventPacketTalker(talker, graph.EVENTS, 64, 48, EVENT_QOS, encoding)
    packets, clouds, reports = [], [], []
    collect_event_packets(talker, graph.COMPENSATED, packets, EVENT_QOS)
    talker.create_subscription(
        DiagnosticArray, graph.DIAGNOSTICS,
        lambda message: reports.append({item.key: item.value
                                        for item in message.status[0].values}), STATE_QOS)
    talker.create_subscription(PointCloud2, graph.COMPENSATED_CLOUD,
                               lambda msg: clouds.append(pointcloud_to_events(msg).copy()),
                               EVENT_QOS)
    events = make_events(np.arange(50) % 64, 7, 1, np.arange(50) * 1000)
    ros.wait_for(lambda: events_pub.get_subscription_count() >= 1, 10, 'the subscription')
    events_pub.publish(events)
    ros.wait_for(lambda: compensator.counters['messages']
                 + compensator.counters['before_camera_info'] == 1, 10, 'the first packet')
    first = [events] if encoding == 'evt3' else []
    assert compensator.counters['before_camera_info'] == 1 - len(first)
    info_pub.publish(camera_info(64, 48))
    ros.wait_for(lambda: compensator._size == (64, 48), 10, 'the sensor size')
    events = events.copy()
    events['t'] += 1_000_000  # the stream goes on
    events_pub.publish(events)
    sent = first + [events]
    ros.wait_for(lambda: len(packets) == len(clouds) == len(sent), 10, 'both outputs')
    # no estimate yet: both carry the events unchanged
    assert all(np.array_equal(packet, want) and np.array_equal(cloud, want)
               for packet, cloud, want in zip(packets, clouds, sent))
    assert compensator.counters['messages'] == len(sent)
    # /diagnostics reports the stamp-to-publish latency of that packet (stamped at 0: the epoch)
    ros.wait_for(lambda: [values for values in reports if values['latency_p50_s'] != 'nan'], 5,
                 'a report with the latency')
    timed = [values for values in reports if values['latency_p50_s'] != 'nan'][0]
    assert float(timed['latency_p50_s']) == float(timed['latency_p99_s'])
    assert float(timed['latency_p50_s']) == pytest.approx(10.0001)   # beyond 10 s: the last bin


def test_a_gap_in_the_input_seq_is_counted_as_dropped_messages(ros):
    compensator = ros.add(CompensatorNode, preview_rate_hz=0.0)
    talker = ros.plain_node('talker')
    talker.create_publisher(CameraInfo, graph.CAMERA_INFO, LATCHED_QOS).publish(
        camera_info(64, 48))
    events_pub = EventPacketTalker(talker, graph.EVENTS, 64, 48, EVENT_QOS)
    reports = []
    talker.create_subscription(
        DiagnosticArray, graph.DIAGNOSTICS,
        lambda message: reports.append({item.key: item.value
                                        for item in message.status[0].values}), STATE_QOS)
    ros.wait_for(lambda: events_pub.get_subscription_count() >= 1 and compensator._size, 10,
                 'the subscription and the sensor size')
    for index in range(6):
        if index == 3:
            events_pub.writer.seq += 2  # two messages lost on the way
        events_pub.publish(make_events([index], [index], 1, [index * 1000]))
    ros.wait_for(lambda: compensator.counters['messages'] == 6, 10, 'every packet taken')
    assert compensator.counters['sequence_gaps'] == 2
    ros.wait_for(lambda: any(values.get('sequence_gaps') == '2' for values in reports), 5,
                 'the gap in /diagnostics')
    # half a word cannot be rewritten: a counted, logged drop, and the node goes on
    from msg_adapters.event_packet import events_to_packet
    events_pub.publisher.publish(events_to_packet(
        np.zeros(3, np.uint8), encoding='evt3', width=64, height=48, stamp_ns=0,
        seq=events_pub.writer.seq))
    ros.wait_for(lambda: compensator.counters['invalid_messages'] == 1, 10, 'the counted drop')


@pytest.mark.parametrize('encoding', ['evt3', 'mono'])
def test_events_moved_off_the_sensor_are_counted_in_either_path(ros, encoding):
    # evt3 packets are rewritten in their words; others decoded, compensated and encoded
    compensator = ros.add(CompensatorNode, preview_rate_hz=0.0)
    talker = ros.plain_node('talker')
    talker.create_publisher(CameraInfo, graph.CAMERA_INFO, LATCHED_QOS).publish(
        camera_info(64, 48))
    motion_pub = talker.create_publisher(TwistWithCovarianceStamped, graph.MOTION, STATE_QOS)
    events_pub = EventPacketTalker(talker, graph.EVENTS, 64, 48, EVENT_QOS, encoding)
    outputs = []
    collect_event_packets(talker, graph.COMPENSATED, outputs, EVENT_QOS)
    motion_pub.publish(motion_to_message(0, (2.0, 0.0, 0.0, 0.0, 0.0, OMEGA), np.zeros(6), ''))
    ros.wait_for(lambda: compensator.motion is not None and compensator._size == (64, 48)
                 and events_pub.get_subscription_count() >= 1, 10, 'the estimate and sensor')
    # column 0 over one period: where 2 sin(phase) > 0.5 px the events leave the sensor
    t = np.arange(0, 20_000, 50) * 1000
    events = make_events(np.zeros(len(t)), 7, 1, t)
    events_pub.publish(events)
    ros.wait_for(lambda: compensator.counters['messages'] == 1, 10, 'the packet')
    ros.wait_for(lambda: outputs, 10, 'the compensated packet')
    kept = np.floor(-2.0 * np.sin(OMEGA * t * 1e-9) + 0.5) >= 0
    assert 0 < kept.sum() < len(t)
    assert np.array_equal(outputs[0]['t'], t[kept])
    assert compensator.counters['events_out'] == kept.sum()
    assert compensator.counters['dropped_off_sensor'] == len(t) - kept.sum()
