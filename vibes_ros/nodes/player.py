"""Player node: replay a rosbag2 bag (sqlite3 or MCAP) onto its topics with the original timing.

Messages are published as the serialized CDR stored in the bag (no deserialization), at their
recorded spacing divided by ``rate``, starting ``start_offset`` seconds into the bag, once or in
a loop. Header stamps stay as recorded (as ``ros2 bag play`` does). ``sensor_msgs/CameraInfo``
topics are latched, as the ingest publishes ``/vibes/camera_info``, so the tracker and the
compensator take a recorded or processed bag's sensor size as they take the ingest's. A topic
whose rclpy message package is not installed (for example event_camera_msgs) is skipped with an
error in the log.
"""

import threading
import time

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from msg_adapters.bags import open_reader
from msg_adapters.typestore import CAMERA_INFO, MessagePackageMissingError, rclpy_type
from vibes_ros.nodes.common import EVENT_QOS, LATCHED_QOS, spin_node
from vibes_ros.nodes.parameters import ParameterSet, Spec

NODE_NAME = 'vibes_player'

SPECS = (
    Spec('bag', '', 'rosbag2 folder or .mcap / .db3 file to play', live=False),
    Spec('topics', [], 'topics to play (empty: all)', live=False,
         empty_type=Parameter.Type.STRING_ARRAY),
    Spec('rate', 1.0, 'playback speed factor (2.0 plays twice as fast)', low=0.01, high=100.0),
    Spec('loop', False, 'start again at the end'),
    Spec('start_offset', 0.0, 'seconds into the bag where playback starts', low=0.0, high=1e6,
         live=False),
    Spec('reliability', 'reliable', 'publisher reliability',
         choices=('reliable', 'best_effort'), live=False),
    Spec('queue_depth', 1000, 'publisher queue depth with best_effort (reliable keeps all)',
         low=1, high=100000, live=False),
    Spec('wait_for_subscribers', 0, 'start only when every played topic has this many '
         'subscribers', low=0, high=1000, live=False),
)


def _build(values):
    """Check the bag is named; everything else is range-checked by the descriptors."""
    if not values['bag']:
        raise ValueError('parameter bag must name a rosbag2 folder or storage file')
    return dict(values)


class PlayerNode(Node):
    """Publish a bag's messages on their topics from a playback thread."""

    def __init__(self, **node_options):
        super().__init__(NODE_NAME, **node_options)
        self.params = ParameterSet(self, SPECS, _build)
        config = self.params.config
        wanted = set(config['topics'])
        self._outputs = {}
        reliable = config['reliability'] == 'reliable'
        qos = QoSProfile(
            depth=config['queue_depth'], durability=EVENT_QOS.durability,
            history=HistoryPolicy.KEEP_ALL if reliable else HistoryPolicy.KEEP_LAST,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT)
        with open_reader(config['bag']) as reader:
            for connection in reader.connections:
                if wanted and connection.topic not in wanted:
                    continue
                if connection.topic in self._outputs:
                    continue
                try:
                    message_class = rclpy_type(connection.msgtype)
                except MessagePackageMissingError as error:
                    self.get_logger().error(f'skipping {connection.topic}: {error}')
                    continue
                self._outputs[connection.topic] = self.create_publisher(
                    message_class, connection.topic,
                    LATCHED_QOS if connection.msgtype == CAMERA_INFO else qos)
        #: Messages published per topic (over all loops).
        self.counts = {topic: 0 for topic in self._outputs}
        #: Set when playback ended (not looping) or was stopped.
        self.finished = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._play, name='vibes_player', daemon=True)
        self._thread.start()

    def _ready(self):
        """Return whether every publisher has the required subscriber count."""
        need = self.params.config['wait_for_subscribers']
        return all(publisher.get_subscription_count() >= need
                   for publisher in self._outputs.values())

    def _play(self):
        """Publish the bag (repeatedly when looping) until done or stopped."""
        config = self.params.config
        while not self._ready():
            if self._stop.wait(0.05):
                return
        self.get_logger().info(f'playing {config["bag"]} ({sorted(self._outputs)})')
        try:
            while not self._stop.is_set():
                self._play_once()
                if not self.params.config['loop']:
                    break
        finally:
            self.finished.set()
            self.get_logger().info(f'playback finished: {self.counts}')

    def _play_once(self):
        """Publish one pass over the bag with the original spacing scaled by ``rate``."""
        config = self.params.config
        with open_reader(config['bag']) as reader:
            connections = [c for c in reader.connections if c.topic in self._outputs]
            start_ns = reader.start_time + int(config['start_offset'] * 1e9)
            anchor_bag_ns = anchor_wall = anchor_rate = None
            for connection, t_ns, raw in reader.messages(connections=connections, start=start_ns):
                rate = self.params.config['rate']
                if rate != anchor_rate:
                    # A rate change re-anchors at the current message so playback never jumps.
                    anchor_bag_ns, anchor_wall, anchor_rate = t_ns, time.monotonic(), rate
                delay = anchor_wall + (t_ns - anchor_bag_ns) / 1e9 / rate - time.monotonic()
                if delay > 0 and self._stop.wait(delay):
                    return
                if self._stop.is_set():
                    return
                self._outputs[connection.topic].publish(bytes(raw))
                self.counts[connection.topic] += 1

    def close(self):
        """Stop the playback thread."""
        self._stop.set()
        self._thread.join(timeout=5.0)


def main(args=None):
    """Play the bag given by the ``bag`` parameter until done (or Ctrl-C)."""
    spin_node(PlayerNode, args)


if __name__ == '__main__':
    main()
