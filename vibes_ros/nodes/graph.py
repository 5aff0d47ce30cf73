"""The node graph in one table, shared by ``launch/vibes.launch.py`` and ``vibes launch``.

Topic names (absolute, all nodes in the root namespace so the ROS parameter file's node
sections match their names):

==========================  ======================================  ==========================
topic                       type                                    publisher
==========================  ======================================  ==========================
/vibes/events               event_camera_msgs/EventPacket (evt3)    vibes_ingest
/vibes/events_sampled       the same, messages within sampled_rate  vibes_ingest (optional)
/vibes/camera_info          sensor_msgs/CameraInfo (latched)        vibes_ingest
/vibes/ingest/rate          std_msgs/Float32 (events/s, 10 Hz)      vibes_ingest
/vibes/imu                  sensor_msgs/Imu (a file's IMU samples)  vibes_ingest (AEDAT files)
/vibes/motion               geometry_msgs/TwistWithCovarianceStamped vibes_tracker
/vibes/harmonics            sensor_msgs/PointCloud2 (orders >= 2)   vibes_tracker
/vibes/tracks               sensor_msgs/PointCloud2 (track layout)  vibes_tracker
/vibes/depth                sensor_msgs/Image (32FC1, per tile)     vibes_tracker
/vibes/compensated          event_camera_msgs/EventPacket (evt3)    vibes_compensator
/vibes/compensated_cloud    sensor_msgs/PointCloud2 (event layout)  vibes_compensator (optional)
/vibes/preview/*            sensor_msgs/Image (mono8)               vibes_compensator
/vibes/motor/state          std_msgs/Float64MultiArray              vibes_motor
/vibes/motor/command        std_msgs/Float32 (volts)                vibes_motor (topic backend)
/diagnostics                diagnostic_msgs/DiagnosticArray         every node
==========================  ======================================  ==========================

On every event topic ``seq`` counts the publisher's messages from 0 (a new stream starts again
at 0); every consumer counts a gap as dropped messages in its /diagnostics.
"""

from dataclasses import dataclass

EVENTS = '/vibes/events'
EVENTS_SAMPLED = '/vibes/events_sampled'
CAMERA_INFO = '/vibes/camera_info'
INGEST_RATE = '/vibes/ingest/rate'
IMU = '/vibes/imu'
MOTION = '/vibes/motion'
HARMONICS = '/vibes/harmonics'
TRACKS = '/vibes/tracks'
DEPTH = '/vibes/depth'
COMPENSATED = '/vibes/compensated'
COMPENSATED_CLOUD = '/vibes/compensated_cloud'
PREVIEW_RAW = '/vibes/preview/raw'
PREVIEW_COMPENSATED = '/vibes/preview/compensated'
PREVIEW_YT = '/vibes/preview/yt'
MOTOR_STATE = '/vibes/motor/state'
MOTOR_COMMAND = '/vibes/motor/command'
DIAGNOSTICS = '/diagnostics'
#: glibc malloc settings for the node processes: freed message-sized buffers are kept for reuse
#: instead of being unmapped, so each megabyte message does not page-fault fresh memory in (the
#: recorder's bag writing is 4x faster). Set by ``vibes launch`` and the launch file.
MALLOC_TUNABLES = 'glibc.malloc.mmap_threshold=268435456:glibc.malloc.trim_threshold=536870912'
#: Environment of the node processes (set by ``vibes launch`` and the launch file with either
#: Fast DDS profile of the package): synchronous publishing, which hands large messages to shared
#: memory without a copy thread; the malloc settings; one OpenBLAS thread, as the nodes' matrices
#: are tiny and idle OpenBLAS threads spin on the cores the event streams need.
NODE_ENVIRONMENT = {'RMW_FASTRTPS_PUBLICATION_MODE': 'SYNCHRONOUS',
                    'GLIBC_TUNABLES': MALLOC_TUNABLES, 'OPENBLAS_NUM_THREADS': '1'}
#: Fast DDS profiles: config/fastdds_robot.xml (shared memory on the host, UDP to other hosts,
#: discovery as ROS_AUTOMATIC_DISCOVERY_RANGE and ROS_STATIC_PEERS say), config/fastdds_local.xml
#: (loopback only: tests, benchmarks), or the environment's settings as they are.
TRANSPORTS = ('robot', 'local', 'environment')
#: The profile of ``ros2 launch`` and ``vibes launch`` unless chosen otherwise.
DEFAULT_TRANSPORT = 'robot'
#: What metavision_driver publishes (``~/events`` of a node named event_camera).
DRIVER_EVENTS = '/event_camera/events'


@dataclass(frozen=True)
class GraphNode:
    """One process of the graph: its node name, console script and module."""

    name: str
    executable: str
    module: str


#: Every node, in start order (producers last so consumers are subscribed first).
NODES = (
    GraphNode('vibes_recorder', 'vibes_recorder', 'vibes_ros.nodes.recorder'),
    GraphNode('vibes_compensator', 'vibes_compensator', 'vibes_ros.nodes.compensator'),
    GraphNode('vibes_tracker', 'vibes_tracker', 'vibes_ros.nodes.tracker'),
    GraphNode('vibes_motor', 'vibes_motor_driver', 'vibes_ros.nodes.motor_driver'),
    GraphNode('vibes_ingest', 'vibes_ingest', 'vibes_ros.nodes.ingest'),
    GraphNode('vibes_player', 'vibes_player', 'vibes_ros.nodes.player'),
)

#: Nodes started unless chosen otherwise (the player only replays bags on request).
DEFAULT_NODES = ('vibes_recorder', 'vibes_compensator', 'vibes_tracker', 'vibes_motor',
                 'vibes_ingest')


def node_by_name(name):
    """Return the :class:`GraphNode` called ``name`` (KeyError lists the known names)."""
    for node in NODES:
        if node.name == name:
            return node
    raise KeyError(f'no node {name!r}; known: {[node.name for node in NODES]}')
