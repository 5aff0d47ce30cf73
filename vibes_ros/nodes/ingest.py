"""Ingestion node: turn any event source into the package's canonical event stream.

Sources (parameter ``source``, fixed at start):

* ``driver``: ``event_camera_msgs/EventPacket`` (evt3 / mono) on ``topic`` as metavision_driver
  and libcaer_driver publish it (``/event_camera/events``, best effort, KeepLast(1000)); the
  packets are taken as CDR and decoded by rosbags (zero copy), so only the type support of
  event_camera_msgs is needed;
* ``dvs``: ``dvs_msgs/EventArray`` on ``topic``;
* ``raw``: a recording file (``path``): a Prophesee ``.raw`` (EVT 3.0 or 2.0) or an iniVation
  AEDAT 4.0 ``.aedat4`` (its IMU samples published on ``/vibes/imu`` as sensor_msgs/Imu);
* ``bag``: the event topics of a rosbag2 bag (``path``; ``topic`` selects one, empty: all);
* ``sim``: the built-in simulator (``sim_*`` parameters), its vibration set by the motor
  driver's voltage when ``sim_follow_motor`` is true: the replay then starts once the first
  ``/vibes/motor/state`` arrived (the nodes of a launch start in any order), and each segment
  takes the voltage of the latest state.

Files and the simulator are replayed by event time scaled by ``rate`` (0: as fast as
possible), optionally in a loop; their event times continue across loops.

Publishes ``/vibes/events`` (``event_camera_msgs/EventPacket`` evt3, as metavision_driver
sends it; reliable KeepLast(1000)), with ``sampled_rate`` > 0 the events of whole messages
within that many events/s as a stream of its own on ``/vibes/events_sampled`` (for a tracker
that cannot take the whole stream: the rest never crosses to it), ``/vibes/camera_info``
(latched sensor size), ``/vibes/ingest/rate`` (events/s, 10 Hz) and ``/diagnostics``
(counters: packets, events, invalid packets, sequence gaps, decoder drops, sensor clock wraps
and events whose time stepped back). Bad input is counted and logged, never fatal.

Where the source speaks evt3 already (a driver's evt3 packets, an EVT 3.0 ``.raw`` file, the one
evt3 topic of a bag) its bytes go out as they came, gathered into messages of ``batch_s``;
they are decoded only for the counters, the pacing and the sampled copy. Other sources are
encoded to evt3. Each message's ``seq`` counts the messages of the stream from 0; every pass of
a file or simulator source (and a restarted driver) starts a new stream at seq 0, whose times
continue the last pass's through ``time_base``.
"""

import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import CameraInfo
from std_msgs.msg import Float32, Float64MultiArray

from msg_adapters.bags import BagError, deserialize, EventBagReader
from msg_adapters.event_packet import (
    evt3_payload, joined_payloads, PacketError, packet_to_cdr, PacketStream,
    PacketWriter, SequenceGaps, stamp_ns_of)
from msg_adapters.pointcloud import camera_info
from msg_adapters.typestore import (
    DVS_EVENT_ARRAY, EVENT_PACKET, MessagePackageMissingError, rclpy_type)
from vibes_ros.core.budget import EventBudget
from vibes_ros.core.codecs.raw_file import parse_resolution
from vibes_ros.core.events import empty_events, join_events
from vibes_ros.core.simulation.names import SCENE_NAMES
from vibes_ros.nodes import graph
from vibes_ros.nodes.common import (
    diagnostics, DRIVER_QOS, EVENT_QOS, LATCHED_QOS, STATE_QOS, spin_node, warn_missing)
from vibes_ros.nodes.parameters import ParameterSet, Spec

NODE_NAME = 'vibes_ingest'

SOURCES = ('driver', 'dvs', 'raw', 'bag', 'sim')

SPECS = (
    Spec('source', 'sim', 'where events come from', choices=SOURCES, live=False),
    Spec('topic', graph.DRIVER_EVENTS, 'input topic (driver, dvs) or bag topic (bag; empty: '
         'every event topic)', live=False),
    Spec('path', '', 'recording file or bag (raw, bag)', live=False),
    Spec('resolution', '', 'sensor size WxH that overrides what the file or bag states (raw, '
         'bag; empty: as stated)', live=False),
    Spec('frame_id', 'event_camera', 'frame of the published events'),
    Spec('rate', 1.0, 'replay speed of files and the simulator (0: as fast as possible)',
         low=0.0, high=1000.0),
    Spec('loop', False, 'replay files and the simulator again at the end'),
    Spec('chunk_bytes', 65536, 'bytes per decoded chunk of a .raw file', low=64,
         high=1 << 28, live=False),
    Spec('sim_scene', 'checkerboard', 'simulated scene',
         choices=SCENE_NAMES, live=False),
    Spec('sim_seconds', 1.0, 'seconds simulated per segment (then the next, or the end)',
         low=0.05, high=3600.0, live=False),
    Spec('sim_width', 346, 'simulated sensor width', low=16, high=4096, live=False),
    Spec('sim_height', 260, 'simulated sensor height', low=16, high=4096, live=False),
    Spec('sim_voltage', 2.0, 'motor voltage of the simulation when not following the motor '
         '(0: static camera)', low=0.0, high=24.0),
    Spec('sim_follow_motor', True, 'take the voltage from /vibes/motor/state'),
    Spec('sim_frequency_hz', 0.0, 'vibration frequency override (0: from the motor model)',
         low=0.0, high=1000.0),
    Spec('sim_amplitude_px', 0.0, 'vibration amplitude override on both axes (0: from the '
         'motor and mount model)', low=0.0, high=100.0),
    Spec('sim_seed', 0, 'simulation seed', low=0, high=2**31 - 1, live=False),
    Spec('sim_scene_motion', 'static', 'motion of the simulated scene',
         choices=('static', 'robot', 'robot_fast'), live=False),
    Spec('exit_when_done', False, 'shut the node down when a file or simulation source ends',
         live=False),
    Spec('wait_for_subscribers', 0, 'file and simulator sources start once /vibes/events and '
         '/vibes/events_sampled have this many subscribers together', low=0, high=1000,
         live=False),
    Spec('wait_for_topics', [], 'and until each of these topics has a subscriber (a recorder of '
         'a downstream topic such as /vibes/compensated)', empty_type=Parameter.Type.STRING_ARRAY,
         live=False),
    Spec('start_delay_s', 0.0, 'then wait this long before replaying (the rest of the graph '
         'connects)', low=0.0, high=60.0, live=False),
    Spec('batch_s', 0.0, 'event time gathered into one published message (0: one message per '
         'input packet); larger messages cost less per event at high rates', low=0.0,
         high=1.0),
    Spec('sampled_rate', 0.0, 'events per second of event time also published, as whole '
         'messages, on /vibes/events_sampled for a tracker that cannot take the whole stream '
         '(0: off)', low=0.0, high=1e10),
)


#: Seconds an ending file or simulator source waits for subscribers to acknowledge its messages.
ACK_TIMEOUT_S = 10.0


def _build(values):
    """Check that file sources name their file."""
    if values['source'] in ('raw', 'bag') and not values['path']:
        raise ValueError(f'source {values["source"]} needs the parameter path')
    config = dict(values)
    config['resolution'] = parse_resolution(values['resolution']) if values['resolution'] else None
    return config


class IngestNode(Node):
    """Decode the configured source and publish canonical events, sensor size and counters."""

    def __init__(self, **node_options):
        super().__init__(NODE_NAME, **node_options)
        self.params = ParameterSet(self, SPECS, _build)
        config = self.params.config
        #: Counters published on /diagnostics.
        self.counters = {'packets': 0, 'events': 0, 'invalid_packets': 0, 'sequence_gaps': 0,
                         'decoder_drops': 0, 'unencodable_events': 0, 'sampled_events': 0,
                         'imu_samples': 0, 'clock_wraps': 0, 'time_backsteps': 0}
        #: The decoder stream whose clock counts were last taken, and those counts.
        self._clock_seen = (None, 0, 0)
        self._rate_events = 0
        self._rate_since = time.monotonic()
        self._size = None
        self._motor_voltage = None
        #: Set when the first motor state arrived.
        self._motor_known = threading.Event()
        self._stream = None
        self._gaps = SequenceGaps()
        self._batch = []
        #: Forwarded evt3 bytes gathered for the next message, and their time base.
        self._payloads = []
        self._time_base_ns = 0
        #: Messages published on /vibes/events in the current stream; the evt3 encoders.
        self._seq = 0
        self._writer = None
        self._sampled_writer = None
        packet_type = rclpy_type(EVENT_PACKET)
        self._events_pub = self.create_publisher(packet_type, graph.EVENTS, EVENT_QOS)
        self._sampled_pub = self.create_publisher(packet_type, graph.EVENTS_SAMPLED, EVENT_QOS)
        self._sampled = EventBudget()
        self._info_pub = self.create_publisher(CameraInfo, graph.CAMERA_INFO, LATCHED_QOS)
        # Made on the first IMU sample of a file that has them.
        self._imu_pub = None
        self._rate_pub = self.create_publisher(Float32, graph.INGEST_RATE, STATE_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, graph.DIAGNOSTICS, STATE_QOS)
        self.create_timer(0.1, self._publish_rate)
        self.create_timer(1.0, self._publish_diagnostics)
        self._stop = threading.Event()
        #: Event time (s) replayed so far by a file or simulation source.
        self.replayed_s = 0.0
        #: Set when a file or simulation source reached its end (not looping).
        self.finished = threading.Event()
        self._thread = None
        source = config['source']
        if source in ('driver', 'dvs'):
            self._subscribe(source, config['topic'])
        else:
            if source == 'sim':
                self.create_subscription(Float64MultiArray, graph.MOTOR_STATE,
                                         self._on_motor_state, STATE_QOS)
            self._thread = threading.Thread(target=self._replay, name='vibes_ingest',
                                            daemon=True)
            self._thread.start()

    # -- topic sources -----------------------------------------------------------------------

    def _subscribe(self, source, topic):
        """Subscribe (raw CDR) to a driver's EventPacket or dvs EventArray topic."""
        msgtype = EVENT_PACKET if source == 'driver' else DVS_EVENT_ARRAY
        try:
            message_class = rclpy_type(msgtype)
        except MessagePackageMissingError as error:
            raise RuntimeError(f'source {source} cannot subscribe: {error}') from error
        self._msgtype = msgtype
        self.create_subscription(message_class, topic, self._on_packet, DRIVER_QOS, raw=True)
        self.get_logger().info(f'ingesting {msgtype} from {topic}')

    def _on_packet(self, data):
        """Decode one serialized packet; a bad one is counted and logged, never fatal."""
        try:
            record = deserialize(data, self._msgtype)
            seq = getattr(record, 'seq', None)
            if seq is not None:
                missing, restarted = self._gaps.see(seq)
                if missing:
                    self.counters['sequence_gaps'] = self._gaps.missing
                    warn_missing(self, self.params.config['topic'], seq, missing,
                                 self._gaps.missing)
                if restarted:
                    # A restarted driver: its evt3 state starts over, and so does ours.
                    self._flush(stamp_ns_of(record))
                    self._stream = None
                    self._restart_output()
            if self._stream is None:
                self._stream = _make_stream(self._msgtype)
            result = self._stream.decode(record)
        except (BagError, PacketError, ValueError) as error:
            self.counters['invalid_packets'] += 1
            self.get_logger().warning(f'dropped an invalid packet: {error}',
                                      throttle_duration_sec=2.0)
            return
        self._emit(result.events, self._stream.width, self._stream.height,
                   stamp_ns=stamp_ns_of(record), payload=evt3_payload(record))

    # -- file and simulator sources ----------------------------------------------------------

    def _chunks(self):
        """Yield ``(events, width, height, imu, payload)`` from the file or simulator, once.

        ``imu`` holds the file's IMU samples up to the chunk's last event (None: none);
        ``payload`` is (evt3 bytes, time base ns) of a source that speaks evt3, else None.
        """
        config = self.params.config
        if config['source'] == 'raw':
            from vibes_ros.core.recordings import open_recording
            recording = open_recording(config['path'], config['resolution'])
            guessed = recording.size_source == 'largest coordinates'
            (self.get_logger().warning if guessed else self.get_logger().info)(
                f'reading {config["path"]} ({recording.kind}, {recording.encoding}): '
                f'{recording.width}x{recording.height} from {recording.size_source}')
            imu = recording.imu() if getattr(recording, 'has_imu', False) else None
            next_imu = 0
            if recording.encoding == 'evt3':
                # whole 16-bit words per message, as a driver sends them
                chunks = recording.iter_payload_chunks(config['chunk_bytes'] // 2 * 2)
            else:
                chunks = ((None, result)
                          for result in recording.iter_chunks(config['chunk_bytes']))
            for data, result in chunks:
                samples = None
                if imu is not None and result.events.size:
                    end = int(imu['t'].searchsorted(result.events['t'][-1], 'right'))
                    samples, next_imu = imu[next_imu:end], end
                payload = None if data is None else (data, 0)
                yield result.events, recording.width, recording.height, samples, payload
            if imu is not None and next_imu < imu.size:
                # Samples after the last event still go out.
                yield empty_events(), recording.width, recording.height, imu[next_imu:], None
        elif config['source'] == 'bag':
            topics = [config['topic']] if config['topic'] else None
            reader = EventBagReader(config['path'], topics, config['resolution'])
            for chunk in reader:
                # Bytes of one evt3 topic pass on; interleaved streams would mix their states.
                payload = evt3_payload(chunk.record) if len(reader.streams) == 1 else None
                yield chunk.result.events, chunk.width, chunk.height, None, payload
        else:
            for chunk, width, height in self._simulated_chunks():
                yield chunk, width, height, None, None

    def _simulated_chunks(self):
        """Yield one simulated segment, vibrating with the current motor voltage."""
        from vibes_ros.core.simulation import SimulationConfig, Simulator
        config = self.params.config
        voltage = config['sim_voltage']
        if config['sim_follow_motor'] and self._motor_voltage is not None:
            voltage = self._motor_voltage
        recording = 'vev' if voltage > 0.0 else 'sev'
        overrides = {}
        if config['sim_frequency_hz'] > 0.0:
            overrides['frequency_hz'] = config['sim_frequency_hz']
        if config['sim_amplitude_px'] > 0.0:
            overrides['amplitude_px'] = (config['sim_amplitude_px'],) * 2
        simulation = SimulationConfig(
            scene=config['sim_scene'], scene_motion=config['sim_scene_motion'],
            recording=recording, seconds=config['sim_seconds'],
            width=config['sim_width'], height=config['sim_height'], seed=config['sim_seed'],
            voltage_v=voltage if voltage > 0.0 else SimulationConfig.voltage_v, **overrides)
        self.get_logger().info(f'simulating {config["sim_seconds"]} s of {recording} at '
                               f'{voltage:.2f} V')
        for chunk in Simulator(simulation).chunks():
            yield chunk, config['sim_width'], config['sim_height']

    def _replay(self):
        """Publish the source's chunks paced by event time; loops shift times forward."""
        config = self.params.config
        while (self._events_pub.get_subscription_count()
               + self._sampled_pub.get_subscription_count() < config['wait_for_subscribers']
               or not all(self.count_subscribers(topic) for topic in config['wait_for_topics'])):
            if self._stop.wait(0.05):
                return
        if config['source'] == 'sim' and config['sim_follow_motor'] and not self._await_motor():
            return
        self.get_logger().info(f'replaying in {config["start_delay_s"]} s')
        if self._stop.wait(config['start_delay_s']):
            return
        offset_ns = 0
        started = cpu_started = None
        try:
            while not self._stop.is_set():
                last_t = None
                anchor = None
                for events, width, height, imu, payload in self._chunks():
                    if self._stop.is_set():
                        return
                    if payload is not None and offset_ns:
                        # A later pass: the same bytes, their times moved on by the time base.
                        payload = (payload[0], payload[1] + offset_ns)
                    if len(events) == 0:
                        if imu is not None:
                            self._publish_imu(imu, offset_ns)
                        if payload is not None:
                            # Time and row words without events still belong to the stream.
                            self._emit(events, width, height,
                                       self.get_clock().now().nanoseconds, payload)
                        continue
                    if offset_ns:
                        events = events.copy()
                        events['t'] += offset_ns
                    anchor = self._pace(events, anchor)
                    if started is None:
                        started, cpu_started = time.monotonic(), time.process_time()
                    if imu is not None:
                        self._publish_imu(imu, offset_ns)
                    self._emit(events, width, height, self.get_clock().now().nanoseconds,
                               payload)
                    last_t = int(events['t'][-1])
                    self.replayed_s = last_t * 1e-9
                self._flush(self.get_clock().now().nanoseconds)
                if last_t is None or not self.params.config['loop']:
                    break
                # The next pass is a new stream (its evt3 words start over).
                self._restart_output()
                offset_ns = last_t + 1
        except (BagError, PacketError, OSError, ValueError) as error:
            self.counters['invalid_packets'] += 1
            self.get_logger().error(f'source stopped: {error}')
        except Exception:
            # A publish can meet the context that a signal has just shut down: the node stops.
            if self.context.ok():
                raise
        finally:
            self.finished.set()
            # Replay time and CPU from the first chunk out (decoder start-up excluded).
            wall = max(time.monotonic() - (started or time.monotonic()), 1e-9)
            cpu = time.process_time() - (cpu_started or time.process_time())
            self.get_logger().info(
                f'source finished in {wall:.3f} s ({self.counters["events"] / wall / 1e6:.2f} '
                f'Mev/s, replay CPU {cpu:.2f} s of process CPU {time.process_time():.2f} s): '
                f'{self.counters}')
            if self.params.config['exit_when_done'] and not self._stop.is_set():
                # Reliable subscribers get the last messages before the publisher goes away.
                for publisher in (self._events_pub, self._sampled_pub):
                    publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))
                self.context.try_shutdown()

    def _await_motor(self):
        """Wait for the motor driver's first state; return False if the node stops first."""
        if not self._motor_known.is_set():
            self.get_logger().info(f'waiting for the motor state on {graph.MOTOR_STATE} '
                                   f'(sim_follow_motor)')
        while not self._motor_known.wait(0.05):
            if self._stop.is_set():
                return False
        return True

    def _pace(self, events, anchor):
        """Sleep until ``events``' first time is due at ``rate``; return the (re)anchor."""
        rate = self.params.config['rate']
        t_first = int(events['t'][0])
        if rate <= 0.0:
            return None
        if anchor is None or anchor[2] != rate:
            return (t_first, time.monotonic(), rate)
        delay = anchor[1] + (t_first - anchor[0]) * 1e-9 / rate - time.monotonic()
        if delay > 0:
            self._stop.wait(delay)
        return anchor

    # -- output ------------------------------------------------------------------------------

    def _publish_imu(self, samples, offset_ns):
        """Publish a file's IMU samples (times shifted like the events) as sensor_msgs/Imu."""
        from msg_adapters.imu import imu_message
        from sensor_msgs.msg import Imu
        if self._imu_pub is None:
            self._imu_pub = self.create_publisher(Imu, graph.IMU, STATE_QOS)
        frame_id = self.params.config['frame_id']
        for sample in samples:
            message = imu_message(sample, frame_id)
            if offset_ns:
                stamp_ns = int(sample['t']) + offset_ns
                message.header.stamp.sec, message.header.stamp.nanosec = divmod(stamp_ns, 10**9)
            self._imu_pub.publish(message)
        self.counters['imu_samples'] += len(samples)

    def _on_motor_state(self, message):
        """Follow the motor driver's applied voltage (the simulated camera's vibration)."""
        self._motor_voltage = float(message.data[0])
        self._motor_known.set()

    def _emit(self, events, width, height, stamp_ns, payload=None):
        """Gather events (and the evt3 ``payload`` they came in) for the next message.

        ``payload`` is (bytes, time base ns) to forward, None to encode ``events``. The sensor
        size goes out on /vibes/camera_info when it is new.
        """
        if self._size != (width, height):
            self._flush(stamp_ns)
            self._restart_output()
            self._size = (width, height)
            self._info_pub.publish(camera_info(width, height, stamp_ns,
                                               self.params.config['frame_id']))
        self.counters['packets'] += 1
        self.counters['events'] += int(len(events))
        self._rate_events += int(len(events))
        if self._stream is not None and self._stream.stats is not None:
            stats = self._stream.stats
            self.counters['decoder_drops'] = int(
                getattr(stats, 'out_of_range', 0) + getattr(stats, 'truncated_bytes', 0)
                + getattr(stats, 'unknown_words', 0) + getattr(stats, 'invalid', 0))
            self._count_clock(stats)
        if payload is not None:
            if self._payloads and payload[1] != self._time_base_ns:
                self._flush(stamp_ns)  # one message, one time base
            self._payloads.append(payload[0])
            self._time_base_ns = payload[1]
        if len(events):
            self._batch.append(events)
            span_ns = int(events['t'][-1]) - int(self._batch[0]['t'][0])
            if span_ns >= self.params.config['batch_s'] * 1e9:
                self._flush(stamp_ns)

    def _count_clock(self, stats):
        """Count and log the sensor clock's wraps and back-steps the decoder saw since last."""
        stream, wraps, backsteps = self._clock_seen
        if stream is not self._stream:
            wraps = backsteps = 0
        seen = getattr(stats, 'wraps', 0), getattr(stats, 'backsteps', 0)
        new_wraps, new_backsteps = seen[0] - wraps, seen[1] - backsteps
        self._clock_seen = (self._stream, *seen)
        if new_wraps:
            self.counters['clock_wraps'] += new_wraps
            # a wrap that was a jump back of the sensor clock reads as a jump ahead of 2^24 us
            self.get_logger().warning(
                f'the sensor clock wrapped {new_wraps} time(s) '
                f'({self.counters["clock_wraps"]} so far)', throttle_duration_sec=2.0)
        if new_backsteps:
            self.counters['time_backsteps'] += new_backsteps
            self.get_logger().info(
                f'{new_backsteps} events stepped back in time, held at the last time '
                f'({self.counters["time_backsteps"]} so far)', throttle_duration_sec=10.0)

    def _restart_output(self):
        """Start new output streams: seq from 0, evt3 encoders without state."""
        self._seq = 0
        self._writer = self._sampled_writer = None

    def _flush(self, stamp_ns):
        """Publish the gathered bytes (or the gathered events, encoded) as one EventPacket."""
        if not self._batch and not self._payloads:
            return
        batch, self._batch = self._batch, []
        payloads, self._payloads = self._payloads, []
        config = self.params.config
        width, height = self._size
        events = batch[0] if len(batch) == 1 else join_events(batch)
        if self._writer is None:
            self._writer = PacketWriter(width, height, 'evt3', config['frame_id'])
        self._writer.seq = self._seq        # one seq over passed-on bytes and encoded events
        if payloads:
            packet = self._writer.wrap(joined_payloads(payloads), stamp_ns, self._time_base_ns,
                                       record=True)
        else:
            packet = self._encoded(self._writer, events, stamp_ns)
            if packet is None:
                return
        self._seq += 1
        self._events_pub.publish(packet_to_cdr(packet))
        if config['sampled_rate'] > 0.0 and len(events) and self._sampled.admit(
                events['t'][-1], len(events), config['sampled_rate']):
            if self._sampled_writer is None:
                self._sampled_writer = PacketWriter(width, height, 'evt3', config['frame_id'])
            packet = self._encoded(self._sampled_writer, events, stamp_ns)
            if packet is not None:
                self._sampled_pub.publish(packet_to_cdr(packet))
                self.counters['sampled_events'] = self._sampled.admitted

    def _encoded(self, writer, events, stamp_ns):
        """Return ``events`` as ``writer``'s next EventPacket record; None (counted) if they
        cannot be encoded (EVT 3.0 cannot go back in time)."""
        try:
            return writer.pack(events, stamp_ns, record=True)
        except ValueError as error:
            self.counters['unencodable_events'] += len(events)
            self.get_logger().warning(f'dropped {len(events)} events: {error}',
                                      throttle_duration_sec=2.0)
            return None

    def _publish_rate(self):
        """Publish the event rate of the last period."""
        now = time.monotonic()
        rate = self._rate_events / max(now - self._rate_since, 1e-6)
        self._rate_events, self._rate_since = 0, now
        self._rate_pub.publish(Float32(data=float(rate)))

    def _publish_diagnostics(self):
        """Publish the counters (and log the replay position of file and simulator sources)."""
        if self._thread is not None and not self.finished.is_set():
            self.get_logger().info(f'replayed t={self.replayed_s:.3f} s, '
                                   f'{self.counters["events"]} events')
        dropped = (self.counters['invalid_packets'] + self.counters['sequence_gaps']
                   + self.counters['unencodable_events'])
        self._diag_pub.publish(diagnostics(
            self, {**self.counters, 'source': self.params.config['source']},
            message='dropping input' if dropped else 'ok', warn=bool(dropped)))

    def close(self):
        """Stop the replay thread (at once after a signal: the process is about to exit)."""
        self._stop.set()
        if self._thread is not None:
            # The thread sees the stop between chunks; inside one (a first Numba compile takes
            # seconds) it is a daemon that a signalled process need not wait for.
            self._thread.join(timeout=5.0 if self.context.ok() else 0.5)


def _make_stream(msgtype):
    """Return a fresh decoding stream for ``msgtype``."""
    if msgtype == EVENT_PACKET:
        return PacketStream()
    from msg_adapters.dvs import DvsStream
    return DvsStream()


def main(args=None):
    """Run the ingestion node until Ctrl-C."""
    spin_node(IngestNode, args)


if __name__ == '__main__':
    main()
