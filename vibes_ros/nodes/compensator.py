"""Compensator node: remove the estimated vibration from every event and publish the result.

Consumes ``/vibes/events`` (EventPacket; a gap in its ``seq`` is counted as
``sequence_gaps`` and logged), the latest ``/vibes/motion`` estimate and its ``/vibes/harmonics``
(the harmonics apply when their stamp equals the estimate's; the model is valid before and after
its stamp, so packets are compensated on arrival, never held back) and publishes

* ``/vibes/compensated``: ``event_camera_msgs/EventPacket`` evt3, as a driver publishes it, so
  event_camera_renderer and other driver tools work (events moved off the sensor are dropped
  and counted; packets before the CameraInfo, which gives the sensor size, are dropped and
  counted too);
* ``/vibes/compensated_cloud``: PointCloud2 in the event layout for point-cloud viewers, only
  with ``publish_cloud`` (16 bytes per event where evt3 takes 2-4);
* ``/vibes/preview/raw``, ``/vibes/preview/compensated`` (``sensor_msgs/Image`` mono8 event
  counts over the last ``preview_window_s``) and ``/vibes/preview/yt`` (y-t slice at column
  ``preview_column``: raw on top, compensated below) at ``preview_rate_hz`` (0: off);
* ``/diagnostics``: event rates in and out, drops, estimate age, the processing time of the
  last packet and the latency p50/p99 since the last report: from a packet's stamp (its host
  time at the source) to its compensated publish.

An evt3 input is compensated where the bytes are (core/compensation_evt3.py, one global plane:
the node applies no undistortion table): each packet's words are rewritten with the current
estimate's integer shift per microsecond, its time words and time base kept, so the output
clock is the input's; without an estimate (or with ``enable`` off) the same rewrite runs with
no shift. Other encodings are decoded, compensated as 16-byte events and encoded to evt3. The
compensated preview compensates the raw preview window at publish time with the current
estimate. Messages are received and sent as serialized CDR: the event payload is copied once
into the outgoing message and never converted element by element. The EventPacket type comes
from the event_camera_msgs package (scripts/build_interfaces builds it where the
distribution's package is absent); without it the node stops at start with that advice.
"""

import array
import collections
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistWithCovarianceStamped
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image, PointCloud2

from msg_adapters.event_packet import (
    events_to_packet, PacketError, packet_to_cdr, PacketReceiver, PacketStream, PacketWriter)
from msg_adapters.pointcloud import events_to_cdr
from msg_adapters.typestore import EVENT_PACKET, rclpy_type
from vibes_ros.core.compensation import compensate, global_grid
from vibes_ros.core.compensation_evt3 import Evt3Shifter, unshifted
from vibes_ros.core.events import EVENT_DTYPE, empty_events, event_buffer, join_events
from vibes_ros.core.latency import LatencyHistogram
from vibes_ros.core.metrics.accumulation import EventsOutsideSensorError, accumulate_counts
from vibes_ros.nodes import graph
from vibes_ros.nodes.common import (
    count_sequence, diagnostics, EVENT_QOS, LATCHED_QOS, PREVIEW_QOS, STATE_QOS, spin_node)
from vibes_ros.nodes.motion_messages import message_to_harmonics, message_to_motion
from vibes_ros.nodes.parameters import ParameterSet, Spec

NODE_NAME = 'vibes_compensator'

SPECS = (
    Spec('enable', True, 'compensate (false: pass events through unchanged)'),
    Spec('publish_cloud', False, 'also publish the compensated events as PointCloud2 on '
         '/vibes/compensated_cloud (for point-cloud viewers)', live=False),
    Spec('preview_rate_hz', 10.0, 'preview images per second (0: none)', low=0.0, high=100.0),
    Spec('preview_window_s', 0.02, 'event time accumulated in a preview frame (s)',
         low=0.001, high=1.0),
    Spec('preview_column', -1, 'column of the y-t slice (-1: the sensor centre)', low=-1,
         high=65535),
    Spec('preview_gain', 64, 'grey levels per event in a preview pixel', low=1, high=255),
)


def _build(values):
    """All checks are in the descriptors."""
    return dict(values)


class CompensatorNode(Node):
    """Compensate each incoming event packet with the latest motion estimate."""

    def __init__(self, **node_options):
        super().__init__(NODE_NAME, **node_options)
        self.params = ParameterSet(self, SPECS, _build, self._reconfigure)
        config = self.params.config
        self._size = None
        self._frame_id = ''
        #: Latest (t_ref_ns, omega, theta, coefficients) from the tracker.
        self.motion = None
        #: Latest (t_ref_ns, (K - 1, 4) coefficients of the orders 2..K).
        self.harmonics = None
        self._motion_received = None
        #: Counters for the diagnostics.
        self.counters = {'messages': 0, 'events_in': 0, 'events_out': 0, 'dropped_off_sensor': 0,
                         'invalid_messages': 0, 'before_camera_info': 0, 'sequence_gaps': 0,
                         'input_restarts': 0, 'stream_restarts': 0}
        self._latency_s = 0.0
        #: Stamp-to-publish latencies since the last diagnostics, and over the whole run.
        self._latency = LatencyHistogram()
        self._latency_run = LatencyHistogram()
        self._recent = collections.deque()
        #: Output buffer reused for every packet (event_buffer).
        self._out = None
        self._rates = [0, 0, time.monotonic()]
        packet_type = rclpy_type(EVENT_PACKET)
        self._packet_pub = self.create_publisher(packet_type, graph.COMPENSATED, EVENT_QOS)
        self._receiver = PacketReceiver()
        self._packet_writer = None
        #: The evt3 word rewriter of the input stream, and the decoder drops it has matched.
        self._shifter = None
        self._decoder_drops = 0
        #: Messages published on /vibes/compensated in the current output stream.
        self._seq = 0
        #: Decodes the output for /vibes/compensated_cloud (only with publish_cloud).
        self._cloud_stream = None
        self._cloud_pub = (self.create_publisher(PointCloud2, graph.COMPENSATED_CLOUD, EVENT_QOS)
                           if config['publish_cloud'] else None)
        self._preview_pubs = {name: self.create_publisher(Image, topic, PREVIEW_QOS) for name,
                              topic in (('raw', graph.PREVIEW_RAW),
                                        ('compensated', graph.PREVIEW_COMPENSATED),
                                        ('yt', graph.PREVIEW_YT))}
        self._diag_pub = self.create_publisher(DiagnosticArray, graph.DIAGNOSTICS, STATE_QOS)
        self.create_subscription(CameraInfo, graph.CAMERA_INFO, self._on_camera_info,
                                 LATCHED_QOS)
        self.create_subscription(TwistWithCovarianceStamped, graph.MOTION, self._on_motion,
                                 STATE_QOS)
        self.create_subscription(PointCloud2, graph.HARMONICS, self._on_harmonics, STATE_QOS)
        # compiled before the events subscription appears, which a waiting source counts
        _load_kernels()
        self.create_subscription(packet_type, graph.EVENTS, self._on_events, EVENT_QOS,
                                 raw=True)
        self.create_timer(1.0, self._publish_diagnostics)
        self._preview_timer = None
        self._reconfigure(config)

    def _reconfigure(self, config):
        """(Re)start the preview timer at the configured rate."""
        if self._preview_timer is not None:
            self.destroy_timer(self._preview_timer)
            self._preview_timer = None
        if config['preview_rate_hz'] > 0.0:
            self._preview_timer = self.create_timer(1.0 / config['preview_rate_hz'],
                                                    self._publish_previews)
        else:
            self._recent.clear()

    def _on_camera_info(self, message):
        """Take the sensor size (and frame) from the latched CameraInfo."""
        size = (int(message.width), int(message.height))
        if size != self._size:
            self._size = size
            self._frame_id = message.header.frame_id
            # the 16-byte path encodes for the new size (evt3 input states its own)
            self._packet_writer = None

    def _restart_output(self):
        """Start a new output stream (seq 0) with a new input stream."""
        self._seq = 0
        self._packet_writer = None
        self._cloud_stream = None

    def _on_harmonics(self, message):
        """Keep the newest harmonics (they come just before the estimate they belong to)."""
        try:
            self.harmonics = message_to_harmonics(message)
        except ValueError as error:
            self.counters['invalid_messages'] += 1
            self.get_logger().warning(f'dropped harmonics: {error}', throttle_duration_sec=2.0)

    def _on_motion(self, message):
        """Keep the newest estimate."""
        self.motion = message_to_motion(message)
        self._motion_received = time.monotonic()

    def _on_events(self, data):
        """Compensate one serialized EventPacket and publish the results."""
        started = time.perf_counter()
        try:
            received = self._receiver.receive(data)
        except (PacketError, ValueError) as error:
            self.counters['invalid_messages'] += 1
            self.get_logger().warning(f'dropped a message: {error}', throttle_duration_sec=2.0)
            return
        count_sequence(self, received, graph.EVENTS)
        events = received.events
        packet = received.packet
        if received.restarted:
            self._restart_output()
        stamp_ns = received.stamp_ns
        if packet.encoding == 'evt3':
            try:
                shifted = self._shift(packet, received.restarted)
            except ValueError as error:  # a payload of a half word
                self.counters['invalid_messages'] += 1
                self.get_logger().warning(f'dropped a message: {error}',
                                          throttle_duration_sec=2.0)
                return
            sent = self._publish_shifted(received, *shifted)
        elif self._size is None:
            # Without the sensor size these events cannot be encoded: a counted drop.
            self.counters['before_camera_info'] += 1
            self.get_logger().warning('dropped a packet that came before the CameraInfo',
                                      throttle_duration_sec=2.0)
            return
        else:
            out, dropped = self.compensate(events)
            self.counters['dropped_off_sensor'] += dropped
            sent = len(out)
            if sent:
                self._publish_packet(out, stamp_ns)
            if self._cloud_pub is not None:
                self._cloud_pub.publish(events_to_cdr(out, stamp_ns, self._frame_id))
        if self.params.config['preview_rate_hz'] > 0.0:
            self._remember(events)
        self.counters['messages'] += 1
        self.counters['events_in'] += len(events)
        self.counters['events_out'] += sent
        self._rates[0] += len(events)
        self._rates[1] += sent
        self._latency_s = time.perf_counter() - started
        latency_s = (self.get_clock().now().nanoseconds - stamp_ns) * 1e-9
        self._latency.add(latency_s)
        self._latency_run.add(latency_s)

    def _shift(self, packet, restarted):
        """Return an evt3 packet's words rewritten with the current estimate, and how many of
        its events were moved off the sensor."""
        if restarted or self._shifter is None:
            # The rewriter follows the input stream from its first packet, as its decoder does.
            self._shifter = Evt3Shifter(packet.width, packet.height)
            self._decoder_drops = 0
        t_ref_ns, theta, omega, plane = self._plane()
        dropped = self._shifter.dropped
        payload = self._shifter.shift(packet.events, int(packet.time_base), t_ref_ns, theta,
                                      omega, plane)
        # The rewriter drops what the decoder drops, and the events moved off the sensor.
        stats = self._receiver.stream.stats
        decoder_drops = stats.out_of_range + stats.skipped_before_time
        off_sensor = (self._shifter.dropped - dropped) - (decoder_drops - self._decoder_drops)
        self._decoder_drops = decoder_drops
        return payload, off_sensor

    def _publish_shifted(self, received, payload, off_sensor):
        """Publish rewritten evt3 words as the next packet; return the events it carries."""
        packet = received.packet
        self.counters['dropped_off_sensor'] += off_sensor
        if len(payload):
            output = events_to_packet(
                payload, encoding='evt3', width=packet.width, height=packet.height,
                stamp_ns=received.stamp_ns, seq=self._seq, time_base_ns=int(packet.time_base),
                frame_id=packet.header.frame_id, record=True)
            self._seq += 1
            self._packet_pub.publish(packet_to_cdr(output))
            if self._cloud_pub is not None:
                # decoded in order, from the output stream's first packet
                self._cloud_stream = self._cloud_stream or PacketStream()
                out = self._cloud_stream.decode(output).events
                self._cloud_pub.publish(events_to_cdr(out, received.stamp_ns, self._frame_id))
        return len(received.events) - off_sensor

    def _plane(self):
        """Return (t_ref_ns, theta, omega, (K, 4) plane) to compensate with (zero: none)."""
        if not self.params.config['enable'] or self.motion is None:
            return unshifted()
        t_ref_ns, omega, theta, coefficients = self.motion
        plane = [coefficients]
        if self.harmonics is not None and self.harmonics[0] == t_ref_ns:
            plane = np.vstack([plane, self.harmonics[1]])
        return t_ref_ns, theta, omega, np.asarray(plane, np.float64)

    def _publish_packet(self, out, stamp_ns):
        """Encode ``out`` into the next EventPacket and publish it.

        A packet earlier than the last one (a replay that started over) restarts the encoder's
        stream, counted and logged: EVT 3.0 cannot step back in time.
        """
        try:
            packet = self._next_packet(out, stamp_ns)
        except ValueError as error:
            self.counters['stream_restarts'] += 1
            self.get_logger().warning(f'restarting the evt3 stream: {error}',
                                      throttle_duration_sec=2.0)
            self._restart_output()
            packet = self._next_packet(out, stamp_ns)
        self._seq += 1
        self._packet_pub.publish(packet_to_cdr(packet))

    def _next_packet(self, out, stamp_ns):
        """Return ``out`` encoded as the output stream's next packet (16-byte path)."""
        if self._packet_writer is None:
            self._packet_writer = PacketWriter(*self._size, 'evt3', self._frame_id)
        self._packet_writer.seq = self._seq
        return self._packet_writer.pack(out, stamp_ns, record=True)

    def compensate(self, events):
        """Return ``events`` with the current estimate's displacement removed, and how many
        were dropped (beyond or moved off the sensor); the result may lie in a reused buffer."""
        if (not self.params.config['enable'] or self.motion is None or self._size is None
                or len(events) == 0):
            return events, 0
        t_ref_ns, theta, omega, plane = self._plane()
        width, height = self._size
        self._out = event_buffer(len(events), self._out)
        out, dropped = compensate(events, t_ref_ns, theta, omega, global_grid(plane),
                                  width, height, out=self._out)
        return out, int(dropped)

    # -- previews ----------------------------------------------------------------------------

    def _remember(self, events):
        """Keep the decoded input packets of the last preview window."""
        self._recent.append(events)
        window_ns = int(self.params.config['preview_window_s'] * 1e9)
        newest = int(events['t'][-1]) if len(events) else 0
        while self._recent and len(self._recent[0]) and (
                int(self._recent[0]['t'][-1]) < newest - window_ns):
            self._recent.popleft()

    def _publish_previews(self):
        """Publish the raw and compensated frames and the y-t slice of the last window."""
        if not self._recent or self._size is None:
            return
        width, height = self._size
        gain = self.params.config['preview_gain']
        column = self.params.config['preview_column']
        column = width // 2 if column < 0 else min(column, width - 1)
        stamp = self.get_clock().now().to_msg()
        slices = []
        raw = list(self._recent)
        # compensated now, with the current estimate (a copy each: the buffer is reused)
        compensated = [join_events([self.compensate(chunk)[0]]) for chunk in raw]
        for name, chunks in (('raw', raw), ('compensated', compensated)):
            # packet by packet: concatenating the window first would copy every event once more
            self._preview_pubs[name].publish(_mono8(_frame(chunks, width, height, gain), stamp,
                                                    self._frame_id))
            at_column = np.concatenate([chunk[chunk['x'] == column] for chunk in chunks],
                                       dtype=EVENT_DTYPE)
            slices.append(_yt_slice(at_column, height, gain))
        self._preview_pubs['yt'].publish(_mono8(np.vstack(slices), stamp, self._frame_id))

    def _publish_diagnostics(self):
        """Publish rates, drops, estimate age and latency."""
        now = time.monotonic()
        span = max(now - self._rates[2], 1e-6)
        values = dict(self.counters)
        values.update(rate_in_ev_s=self._rates[0] / span, rate_out_ev_s=self._rates[1] / span,
                      latency_s=self._latency_s,
                      latency_p50_s=self._latency.percentile(50),
                      latency_p99_s=self._latency.percentile(99),
                      estimate_age_s=(now - self._motion_received
                                      if self._motion_received is not None else -1.0))
        self._rates = [0, 0, now]
        self._latency.reset()
        message = 'compensating' if self.motion is not None else 'no estimate yet'
        if not self.params.config['enable']:
            message = 'disabled (passing through)'
        self._diag_pub.publish(diagnostics(
            self, values, message,
            warn=self.counters['invalid_messages'] + self.counters['sequence_gaps'] > 0))

    def close(self):
        """Log the final counters and the run's stamp-to-publish latency percentiles."""
        latency = {f'latency_p{q}_ms': 1e3 * self._latency_run.percentile(q) for q in (50, 99)}
        self.get_logger().info(f'stopping: {self.counters} {latency}')


def _load_kernels():
    """Load the kernels of every path (decode, compensate, rewrite, encode) now, not at the
    first packet."""
    events = empty_events(1)
    compensate(events, 0, 0.0, 0.0, global_grid(0.0, 0.0, 0.0, 0.0), 1, 1)
    packet = PacketWriter(1, 1, 'evt3').pack(events, 0, record=True)
    PacketReceiver().receive(packet_to_cdr(packet))
    # received payloads are read-only buffers, a type of their own to the compiled kernel
    Evt3Shifter(1, 1).shift(bytes(packet.events), 0, *unshifted())


#: Time bins of the y-t slice.
YT_BINS = 256


def _frame(chunks, width, height, gain):
    """Return a (height, width) uint8 image of the event counts of ``chunks`` times ``gain``."""
    counts = np.zeros((height, width), np.int32)
    for events in chunks:
        try:
            accumulate_counts(events, width, height, counts)
        except EventsOutsideSensorError:
            pass  # a raw packet may hold events beyond the sensor: the preview shows the rest
    # In place: each full-frame temporary would be megabytes of fresh memory per frame.
    np.multiply(counts, gain, out=counts)
    np.minimum(counts, 255, out=counts)
    return counts.astype(np.uint8)


def _yt_slice(chosen, height, gain):
    """Return a (height, YT_BINS) uint8 image: rows are y, columns time, of one column's events."""
    image = np.zeros((height, YT_BINS), np.int64)
    if len(chosen):
        t = chosen['t']
        span = max(int(t[-1] - t[0]), 1)
        bins = np.minimum((t - t[0]) * YT_BINS // span, YT_BINS - 1)
        np.add.at(image, (chosen['y'].astype(np.int64), bins), 1)
    return np.minimum(image * gain, 255).astype(np.uint8)


def _mono8(image, stamp, frame_id):
    """Return a mono8 sensor_msgs/Image of ``image``."""
    message = Image(height=image.shape[0], width=image.shape[1], encoding='mono8',
                    is_bigendian=0, step=image.shape[1])
    message.header.stamp = stamp
    message.header.frame_id = frame_id
    data = array.array('B')
    data.frombytes(np.ascontiguousarray(image).tobytes())
    message.data = data
    return message


def main(args=None):
    """Run the compensator until Ctrl-C."""
    spin_node(CompensatorNode, args)


if __name__ == '__main__':
    main()
