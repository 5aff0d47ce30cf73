"""Recorder node: write chosen topics to a rosbag2 MCAP bag that Foxglove and ``ros2 bag`` read.

Messages are taken as serialized CDR (``raw=True`` subscriptions) and written unchanged, so no
message is deserialized on the way to disk. A topic is subscribed as soon as a publisher
appears, with the publisher's reliability (a reliable subscription would not match a
best-effort camera driver) and a queue deep enough for bursts.

On EventPacket topics the ``seq`` of each message is read (nothing else is deserialized): a gap
is counted in ``sequence_gaps`` per topic, logged and published on ``/diagnostics`` with the
message counts every second.

On SIGINT / SIGTERM / shutdown the bag is closed properly: the MCAP summary and footer and
rosbag2's metadata.yaml are written. After a SIGKILL the MCAP file holds every chunk flushed so
far but neither summary nor metadata.yaml: the package's bag reader (``vibes info``, ``vibes
process``, the player) reads the complete chunks and warns; the chunk being filled (at most
``CHUNK_SIZE`` of messages) is lost.
"""

import pathlib
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from msg_adapters.bags import BagWriter
from msg_adapters.event_packet import cdr_to_packet, PacketError, SequenceGaps
from msg_adapters.typestore import (
    EVENT_PACKET, get_typestore, MessagePackageMissingError, rclpy_type)
from vibes_ros.nodes import graph
from vibes_ros.nodes.common import (
    diagnostics, spin_node, STATE_QOS, uninterrupted, warn_missing)
from vibes_ros.nodes.parameters import ParameterSet, Spec

NODE_NAME = 'vibes_recorder'

SPECS = (
    Spec('output', 'vibes_out/recording', 'bag folder to create (a timestamp is appended if it '
         'exists)', live=False),
    Spec('topics', ['/vibes/events', '/vibes/compensated', '/vibes/camera_info',
                    '/vibes/motion', '/vibes/harmonics', '/vibes/tracks', '/vibes/depth',
                    '/vibes/motor/state', '/diagnostics'],
         'topics to record (absolute names)', live=False),
    Spec('queue_depth', 1000, 'messages queued per topic while the disk lags (then the oldest '
         'go, counted by seq on EventPacket topics)',
         low=1, high=100000, live=False),
    Spec('discovery_period', 0.2, 'seconds between looks for new publishers', low=0.01,
         high=10.0, live=False),
)


def _build(values):
    """Return the recorder settings (nothing to combine; all are read at start)."""
    topics = tuple(values['topics'])
    relative = [topic for topic in topics if not topic.startswith('/')]
    if relative:
        raise ValueError(f'recorder topics must be absolute names, got {relative}')
    return values


def _bag_path(output):
    """Return a bag folder path that does not exist yet (rosbags refuses to overwrite)."""
    path = pathlib.Path(output)
    if not path.exists():
        return path
    return path.with_name(f'{path.name}_{time.strftime("%Y%m%d_%H%M%S")}')


class RecorderNode(Node):
    """Subscribe to the configured topics and write every message to an MCAP bag."""

    def __init__(self, **node_options):
        super().__init__(NODE_NAME, **node_options)
        self.params = ParameterSet(self, SPECS, _build)
        config = self.params.config
        self._typestore = get_typestore()
        self.path = _bag_path(config['output'])
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._writer = BagWriter(self.path).__enter__()
        self._wanted = set(config['topics'])
        #: Topic -> True once subscribed, False when it cannot be recorded.
        self._recording = {}
        self._inputs = []
        #: Messages written per topic; the seq of each EventPacket topic.
        self.counts = {}
        self._gaps = {}
        self._depth = config['queue_depth']
        self._diag_pub = self.create_publisher(DiagnosticArray, graph.DIAGNOSTICS, STATE_QOS)
        self.create_timer(config['discovery_period'], self._discover)
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(f'recording {sorted(self._wanted)} to {self.path}')

    def _discover(self):
        """Subscribe to wanted topics that now have a publisher with a known type."""
        for topic, msgtypes in self.get_topic_names_and_types():
            if topic not in self._wanted or topic in self._recording:
                continue
            self._subscribe(topic, msgtypes[0])

    def _subscribe(self, topic, msgtype):
        """Open the bag connection and a raw subscription for one topic."""
        if msgtype not in self._typestore.types:
            self.get_logger().error(f'cannot record {topic}: unknown type {msgtype}')
            self._recording[topic] = False
            return
        try:
            message_class = rclpy_type(msgtype)
        except (MessagePackageMissingError, AttributeError) as error:
            self.get_logger().error(f'cannot record {topic} ({msgtype}): {error}')
            self._recording[topic] = False
            return
        publishers = self.get_publishers_info_by_topic(topic)
        best_effort = any(info.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
                          for info in publishers)
        # A queue of queue_depth messages: a keep-all reader acknowledges what it queues, so a
        # lagging disk would grow it without bound.
        qos = QoSProfile(
            depth=self._depth, durability=_durability(publishers), history=HistoryPolicy.KEEP_LAST,
            reliability=(ReliabilityPolicy.BEST_EFFORT if best_effort
                         else ReliabilityPolicy.RELIABLE))
        self._writer.add_topic(topic, msgtype)
        self._recording[topic] = True
        self.counts[topic] = 0
        if msgtype == EVENT_PACKET:
            self._gaps[topic] = SequenceGaps()
        self._inputs.append(self.create_subscription(
            message_class, topic, lambda data, topic=topic: self._write(topic, data), qos,
            raw=True))
        self.get_logger().info(f'recording {topic} ({msgtype}, '
                               f'{"best effort" if best_effort else "reliable"})')

    def _write(self, topic, data):
        """Write one serialized message stamped with its reception time."""
        if self._writer is None:
            return
        stamp = self.get_clock().now().nanoseconds
        # a KeyboardInterrupt inside the MCAP writer left a record of size 0 in the bag
        with uninterrupted():
            self._writer.write_raw(topic, stamp, data)
            self.counts[topic] += 1
        gaps = self._gaps.get(topic)
        if gaps is not None:
            self._count_gap(topic, gaps, data)

    def _count_gap(self, topic, gaps, data):
        """Count the messages missing before the EventPacket ``data`` of ``topic``."""
        try:
            seq = cdr_to_packet(data).seq
        except PacketError as error:
            self.get_logger().warning(f'{topic}: {error}', throttle_duration_sec=2.0)
            return
        missing, _ = gaps.see(seq)
        if missing:
            warn_missing(self, topic, seq, missing, gaps.missing)

    @property
    def sequence_gaps(self):
        """Return the messages missing (by seq) per EventPacket topic."""
        return {topic: gaps.missing for topic, gaps in self._gaps.items()}

    def _publish_diagnostics(self):
        """Publish the messages written and the sequence gaps per topic."""
        values = {f'messages {topic}': count for topic, count in self.counts.items()}
        gaps = self.sequence_gaps
        values.update({f'sequence_gaps {topic}': missing for topic, missing in gaps.items()})
        missing = sum(gaps.values())
        self._diag_pub.publish(diagnostics(self, values, 'missing messages' if missing else 'ok',
                                           warn=bool(missing)))

    def close(self):
        """Close the bag: write the MCAP summary and metadata.yaml."""
        if self._writer is None:
            return
        for subscription in self._inputs:
            self.destroy_subscription(subscription)
        writer, self._writer = self._writer, None
        writer.__exit__(None, None, None)
        total = sum(self.counts.values())
        self.get_logger().info(f'closed {self.path}: {total} messages {self.counts}')


def _durability(publishers):
    """Return transient-local if every publisher offers it (late joiners get the latched)."""
    if publishers and all(info.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                          for info in publishers):
        return DurabilityPolicy.TRANSIENT_LOCAL
    return DurabilityPolicy.VOLATILE


def main(args=None):
    """Run the recorder until Ctrl-C or SIGTERM, then close the bag."""
    spin_node(RecorderNode, args)


if __name__ == '__main__':
    main()
