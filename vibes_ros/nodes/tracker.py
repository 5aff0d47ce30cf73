"""Tracker node: seeding, HASTE tracking, NUFFT initialisation and the EKF on the event stream.

Consumes ``/vibes/events`` (EventPacket evt3; the sensor size from the latched
``/vibes/camera_info``), or the ingest's sampled copy ``/vibes/events_sampled`` (``events_topic``);
every packet is decoded (EVT 3.0 state runs through the stream) and a gap in ``seq`` (packets
its queue of 1000 lost while it fell behind) is counted as ``sequence_gaps`` and logged. It
publishes the motion estimate on ``/vibes/motion``, its harmonics on ``/vibes/harmonics``
and the tracks on ``/vibes/tracks`` (mapping in :mod:`vibes_ros.nodes.motion_messages`) after
every ``publish_period_s`` of events, plus ``/diagnostics`` (state, frequency, amplitude, EKF
health, latency). Every estimation parameter of config/vibes.yaml's ``vibes_tracker`` section is
declared; a live change is validated by the core's checks and restarts the estimator with the
new values (it re-initialises within a NUFFT window). The motor state (``/vibes/motor/state``)
is a hint: a voltage step that changes the motor's speed by more than ``init.jump_rad_s`` stops
the compensation at once and re-initialises on the samples that follow.

With ``depth.enable`` the node also publishes the dense relative-depth map
(estimation/depth_map.py) on ``/vibes/depth``: a ``sensor_msgs/Image`` 32FC1 of one pixel per
``depth.tile_px`` tile (width = sensor width // tile, height = sensor height // tile), each the
tile's amplitude over the dominant plane's (the inverse-depth ratio Z_plane / Z_tile), NaN
where not confident; the stamp is the latest event used. A map of the last ``depth.window_s``
of events is computed every ``depth.period_s`` in a worker process that the stream never waits
for: while it is busy no new map is started (counted as ``depth_skipped``); a worker that died
is replaced (``depth_worker_restarts``, logged).
"""

import array

import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistWithCovarianceStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import CameraInfo, Image, PointCloud2
from std_msgs.msg import Float64MultiArray

from msg_adapters.event_packet import PacketError, PacketReceiver
from msg_adapters.typestore import EVENT_PACKET, rclpy_type
from vibes_ros.core.budget import EventBudget
from vibes_ros.core.estimation import harmonics
from vibes_ros.core.estimation.depth_map import DepthMapper
from vibes_ros.core.events import join_events
from vibes_ros.core.motor_model import SpeedChangeWatch
from vibes_ros.core.params import (
    AMPLITUDE_MODES, LIMITS, params_from_dict, params_to_dict, VibesParams)
from vibes_ros.core.pipeline import ACTIVE, VibesPipeline
from vibes_ros.nodes import graph
from vibes_ros.nodes.common import (
    count_sequence, diagnostics, EVENT_QOS, LATCHED_QOS, STATE_QOS, spin_node)
from vibes_ros.nodes.motion_messages import (
    harmonics_to_message, motion_to_message, tracks_to_message)
from vibes_ros.nodes.parameters import ParameterSet, Spec

NODE_NAME = 'vibes_tracker'
#: How often a finished depth map is looked for between event messages (s).
DEPTH_POLL_S = 0.1

#: Parameters of the node itself (the estimation ones come from the core's dataclasses).
NODE_SPECS = (
    Spec('publish_period_s', 0.01, 'event time between two published estimates (s)',
         low=0.0005, high=10.0),
    Spec('frame_id', 'event_camera', 'frame of the published estimate'),
    Spec('max_event_rate', 0.0, 'events per second of event time the estimator takes (whole '
         'packets; 0: all); above it packets are skipped so tracking keeps up with the stream',
         low=0.0, high=1e10),
    Spec('batch_s', 0.005, 'event time of consecutive messages gathered into one estimator '
         'call (s; 0: one call per message); what is left is run after batch_s without news',
         low=0.0, high=1.0),
    Spec('events_topic', graph.EVENTS, f'event stream to track ({graph.EVENTS_SAMPLED}: the '
         f'packets vibes_ingest samples at its sampled_rate, so the tracker does not receive '
         f'the rest)', live=False),
)


def estimation_specs():
    """Return one Spec per estimation parameter, defaults from the core's dataclasses."""
    specs = []
    for name, value in params_to_dict(VibesParams()).items():
        if name in ('width', 'height'):
            continue
        if name == 'seeding.seeds':
            specs.append(Spec(name, [], 'explicit seeds as a flat list x0, y0, x1, y1, ... '
                              '(empty: choose automatically)',
                              empty_type=Parameter.Type.INTEGER_ARRAY))
            continue
        low, high = LIMITS.get(name, (None, None))
        choices = AMPLITUDE_MODES if name == 'compensation.amplitude_mode' else ()
        specs.append(Spec(name, value, f'estimation parameter {name} (see core/params.py)',
                          low=low, high=high, choices=choices))
    return tuple(specs)


def _build(values):
    """Return (node settings, VibesParams) after the core's validation."""
    estimation = {name: value for name, value in values.items()
                  if name not in {spec.name for spec in NODE_SPECS}}
    seeds = list(estimation.pop('seeding.seeds'))
    if len(seeds) % 2:
        raise ValueError(f'seeding.seeds needs x, y pairs, got {len(seeds)} numbers')
    estimation['seeding.seeds'] = [seeds[i:i + 2] for i in range(0, len(seeds), 2)]
    params = params_from_dict(estimation)
    return {spec.name: values[spec.name] for spec in NODE_SPECS}, params


class TrackerNode(Node):
    """Run the VibES estimator on the event stream and publish its estimate and tracks."""

    def __init__(self, **node_options):
        super().__init__(NODE_NAME, **node_options)
        self.params = ParameterSet(self, NODE_SPECS + estimation_specs(), _build,
                                   self._reconfigure)
        self.pipeline = None
        self.mapper = None
        self._size = None
        self._next_publish_ns = None
        #: Counters for the diagnostics.
        self.counters = {'events': 0, 'messages': 0, 'invalid_messages': 0, 'restarts': 0,
                         'skipped_events': 0, 'motor_hints': 0, 'depth_maps': 0,
                         'depth_worker_restarts': 0, 'sequence_gaps': 0, 'input_restarts': 0}
        self._budget = EventBudget()
        self._latency_s = 0.0
        #: Admitted packets not yet given to the estimator, and when the last one came.
        self._pending = []
        self._pending_since = time.monotonic()
        self._motion_pub = self.create_publisher(
            TwistWithCovarianceStamped, graph.MOTION, STATE_QOS)
        self._harmonics_pub = self.create_publisher(PointCloud2, graph.HARMONICS, STATE_QOS)
        self._tracks_pub = self.create_publisher(PointCloud2, graph.TRACKS, STATE_QOS)
        self._depth_pub = self.create_publisher(Image, graph.DEPTH, STATE_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, graph.DIAGNOSTICS, STATE_QOS)
        self.create_subscription(CameraInfo, graph.CAMERA_INFO, self._on_camera_info,
                                 LATCHED_QOS)
        self._receiver = PacketReceiver()
        self.create_subscription(rclpy_type(EVENT_PACKET), self.params.config[0]['events_topic'],
                                 self._on_events, EVENT_QOS, raw=True)
        self._speed_watch = SpeedChangeWatch()
        self.create_subscription(Float64MultiArray, graph.MOTOR_STATE, self._on_motor_state,
                                 STATE_QOS)
        self.create_timer(1.0, self._publish_diagnostics)
        self.create_timer(0.01, self._flush_if_idle)
        self.create_timer(DEPTH_POLL_S, self._publish_depth)

    def _on_camera_info(self, message):
        """Start (or restart) the estimator for the announced sensor size."""
        size = (int(message.width), int(message.height))
        if size != self._size:
            self._size = size
            self._restart()

    def _on_motor_state(self, message):
        """Take a voltage step that changes the motor's speed as a frequency-change hint."""
        if not message.data:
            return
        jump_rad_s = self.params.config[1].init.jump_rad_s
        if self._speed_watch.see(message.data[0], jump_rad_s) and self.pipeline is not None:
            self.counters['motor_hints'] += 1
            self.pipeline.frequency_changed()

    def _reconfigure(self, config):
        """Apply changed estimation parameters by restarting the estimator."""
        self.counters['restarts'] += 1
        self._restart()

    def _restart(self):
        """Create a fresh pipeline with the current parameters and sensor size."""
        if self._size is None:
            return
        self._close_estimator()
        self._pending = []
        _, params = self.params.config
        self.pipeline = VibesPipeline(params, *self._size)
        self.mapper = DepthMapper(params.depth, *self._size) if params.depth.enable else None
        self._restarts_seen = 0
        self._next_publish_ns = None

    def _close_estimator(self):
        """Stop the estimator's and the depth map's worker threads."""
        if self.pipeline is not None:
            self.pipeline.close()
        if self.mapper is not None:
            self.mapper.close()

    def _on_events(self, data):
        """Feed one serialized EventPacket to the estimator; publish once a period passed."""
        try:
            # Decoded before the estimator exists too: the evt3 stream's state carries on.
            received = self._receiver.receive(data)
        except (PacketError, ValueError) as error:
            self.counters['invalid_messages'] += 1
            self.get_logger().warning(f'dropped a message: {error}', throttle_duration_sec=2.0)
            return
        count_sequence(self, received, self.params.config[0]['events_topic'])
        events = received.events
        if self.pipeline is None:
            return
        if len(events) == 0:
            return
        if not self._budget.admit(events['t'][-1], len(events),
                                  self.params.config[0]['max_event_rate']):
            self.counters['skipped_events'] = self._budget.skipped
            return
        self.counters['events'] += len(events)
        self.counters['messages'] += 1
        # Small messages are gathered: the estimator's cost per call stays off each message.
        self._pending.append(events)
        self._pending_since = time.monotonic()
        batch_ns = self.params.config[0]['batch_s'] * 1e9
        if int(events['t'][-1]) - int(self._pending[0]['t'][0]) >= batch_ns:
            self._update()

    def _flush_if_idle(self):
        """Run the estimator on what waits once ``batch_s`` passed without a message."""
        if self._pending and self.pipeline is not None and (
                time.monotonic() - self._pending_since >= self.params.config[0]['batch_s']):
            self._update()

    def _update(self):
        """Give the gathered packets to the estimator; publish once a period passed."""
        pending, self._pending = self._pending, []
        events = pending[0] if len(pending) == 1 else join_events(pending)
        started = time.perf_counter()
        self.pipeline.update(events)
        self._latency_s = time.perf_counter() - started
        if self.mapper is not None:
            self._map_depth(events)
        t_last = int(events['t'][-1])
        if self._next_publish_ns is None or t_last >= self._next_publish_ns:
            period_ns = int(self.params.config[0]['publish_period_s'] * 1e9)
            self._next_publish_ns = t_last + period_ns
            self._publish_estimate(t_last)

    def _map_depth(self, events):
        """Keep ``events`` for the depth map; start one when due, publish a finished one."""
        self.mapper.add(events)
        if self.pipeline.compensating and self.mapper.due():
            self.mapper.request(self.pipeline.estimate)
        self._publish_depth()

    def _publish_depth(self):
        """Publish a finished depth map (also from a timer: the stream may have stopped)."""
        if self.mapper is None:
            return
        depth = self.mapper.collect()
        if self.mapper.restarts > self._restarts_seen:
            self.counters['depth_worker_restarts'] += self.mapper.restarts - self._restarts_seen
            self._restarts_seen = self.mapper.restarts
            self.get_logger().warning('the depth map worker died: restarted it')
        if depth is not None:
            self.counters['depth_maps'] += 1
            self._depth_pub.publish(depth_to_message(depth, self.params.config[0]['frame_id']))

    def motion_values(self):
        """Return (t_ns, values, variances) of the global estimate in MOTION_FIELDS order."""
        pipeline = self.pipeline
        estimate = pipeline.estimate
        ekf = pipeline.ekf
        if estimate is None or estimate.state != ACTIVE:
            omega = 0.0 if estimate is None else estimate.omega
            return ekf.t_ns, (0.0, 0.0, 0.0, 0.0, 0.0, omega), np.zeros(6)
        ids, variances = ekf.block_variances()
        fundamental = harmonics.split_blocks(variances, ekf.orders)[0][:, 0]
        # Variance of the mean over tracks of the fundamental's (a_x, b_x, a_y, b_y).
        coefficient_variance = fundamental.sum(axis=0) / max(len(ids), 1) ** 2
        values = (*estimate.coefficients, estimate.theta, estimate.omega)
        variances = (*coefficient_variance, ekf.P[0, 0], ekf.P[1, 1])
        return estimate.t_ns, values, variances

    def _publish_estimate(self, t_last):
        """Publish the harmonics, then the motion estimate with the same stamp, and the tracks."""
        frame_id = self.params.config[0]['frame_id']
        t_ns, values, variances = self.motion_values()
        estimate = self.pipeline.estimate
        plane = (estimate.plane if estimate is not None and estimate.state == ACTIVE
                 else np.zeros((self.pipeline.orders, harmonics.PLANE_COLUMNS)))
        self._harmonics_pub.publish(harmonics_to_message(t_ns, plane, values[4], frame_id))
        self._motion_pub.publish(motion_to_message(t_ns, values, variances, frame_id))
        self._tracks_pub.publish(tracks_to_message(self.pipeline.tracks, t_last, frame_id))

    def _publish_diagnostics(self):
        """Publish state, frequency, amplitude, EKF health and the per-packet latency."""
        values = dict(self.counters)
        warn = False
        if self.pipeline is None:
            message = 'waiting for /vibes/camera_info'
        else:
            estimate = self.pipeline.estimate
            message = self.pipeline.state
            totals = self.pipeline.totals
            values.update(latency_s=self._latency_s, nis=float(self.pipeline.ekf.last_nis),
                          rejected=int(self.pipeline.ekf.rejected),
                          tracks=len(self.pipeline.tracks), divergences=totals.divergences,
                          filter_restarts=totals.reinitialisations,
                          starts_from_event_rate=totals.rate_starts,
                          divergences_from_event_rate=totals.rate_divergences)
            if estimate is not None:
                values.update(frequency_hz=float(estimate.frequency_hz),
                              amplitude_x_px=float(estimate.amplitude_px[0]),
                              amplitude_y_px=float(estimate.amplitude_px[1]))
            if self.mapper is not None:
                values.update(depth_skipped=self.mapper.skipped)
            warn = self.counters['invalid_messages'] + self.counters['sequence_gaps'] > 0
        self._diag_pub.publish(diagnostics(self, values, message=message, warn=warn))

    def close(self):
        """Stop the estimator's worker thread; log the final counters."""
        self.get_logger().info(f'stopping: {self.counters}')
        self._close_estimator()


def depth_to_message(depth, frame_id):
    """Return the 32FC1 sensor_msgs/Image of a DepthMap: one pixel per tile, NaN: unknown."""
    shown = np.ascontiguousarray(depth.shown, '<f4')
    message = Image(height=shown.shape[0], width=shown.shape[1], encoding='32FC1',
                    is_bigendian=0, step=4 * shown.shape[1])
    seconds, nanoseconds = divmod(int(depth.t_ns), 1_000_000_000)
    message.header.stamp.sec, message.header.stamp.nanosec = seconds, nanoseconds
    message.header.frame_id = frame_id
    data = array.array('B')
    data.frombytes(shown.tobytes())
    message.data = data
    return message


def main(args=None):
    """Run the tracker until Ctrl-C."""
    spin_node(TrackerNode, args)


if __name__ == '__main__':
    main()
