"""The rosbags typestore (ROS 2 Jazzy) with the event-camera message types registered.

The event types are registered from the ``.msg`` text shipped in ``msg_adapters/msg/``, so bags
can be read and written without compiling any interface package. A file named
``<package>.<Name>.msg`` defines ``<package>/msg/<Name>``; ``scripts/build_interfaces`` builds the
rclpy packages from the same files.
"""

import functools
import importlib
import pathlib

from rosbags.typesys import get_types_from_msg, get_typestore as rosbags_typestore, Stores

#: Folder of the shipped message definitions.
MSG_DIR = pathlib.Path(__file__).parent / 'msg'

EVENT_PACKET = 'event_camera_msgs/msg/EventPacket'
DVS_EVENT = 'dvs_msgs/msg/Event'
DVS_EVENT_ARRAY = 'dvs_msgs/msg/EventArray'
POINTCLOUD2 = 'sensor_msgs/msg/PointCloud2'
CAMERA_INFO = 'sensor_msgs/msg/CameraInfo'


class MessagePackageMissingError(ImportError):
    """An rclpy message package (for example event_camera_msgs) is not installed."""


def shipped_definitions():
    """Return ``{msgtype: msg text}`` for every definition in :data:`MSG_DIR`."""
    definitions = {}
    for path in sorted(MSG_DIR.glob('*.msg')):
        package, name = path.name[:-len('.msg')].split('.')
        definitions[f'{package}/msg/{name}'] = path.read_text()
    return definitions


@functools.lru_cache(maxsize=None)
def get_typestore():
    """Return the shared Jazzy typestore with the shipped event types registered."""
    typestore = rosbags_typestore(Stores.ROS2_JAZZY)
    types = {}
    for msgtype, text in shipped_definitions().items():
        types.update(get_types_from_msg(text, msgtype))
    typestore.register(types)
    return typestore


def record_type(msgtype):
    """Return the rosbags record class of ``msgtype`` (for example ``'std_msgs/msg/Header'``)."""
    return get_typestore().types[msgtype]


def rclpy_type(msgtype):
    """Return the rclpy message class of ``msgtype``, imported on first use.

    Raises :class:`MessagePackageMissingError` when the interface package is not installed (on a
    robot it comes from the ROS distribution; bags work without it through rosbags records).
    """
    package, _, name = msgtype.split('/')
    try:
        module = importlib.import_module(f'{package}.msg')
    except ImportError as error:
        message = (f'rclpy messages of type {msgtype} need the ROS package {package!r}, which is '
                   f'not importable here ({error}); install it (for example '
                   f'ros-jazzy-{package.replace("_", "-")}) or use bag records instead')
        raise MessagePackageMissingError(message) from error
    return getattr(module, name)


def message_types(msgtypes, record):
    """Return ``{short name: class}`` for ``msgtypes``: rosbags records or rclpy messages."""
    lookup = record_type if record else rclpy_type
    return {msgtype.rsplit('/', 1)[1]: lookup(msgtype) for msgtype in msgtypes}


def time_fields(time_ns):
    """Split a time in nanoseconds into ``builtin_interfaces/Time`` keyword arguments."""
    sec, nanosec = divmod(int(time_ns), 1_000_000_000)
    return {'sec': sec, 'nanosec': nanosec}


def time_to_ns(time):
    """Return a ``builtin_interfaces/Time`` (record or rclpy message) in nanoseconds."""
    return time.sec * 1_000_000_000 + time.nanosec


def make_header(stamp, frame_id, record):
    """Build a ``std_msgs/Header`` with ``stamp`` in nanoseconds (record or rclpy message)."""
    types = message_types(['builtin_interfaces/msg/Time', 'std_msgs/msg/Header'], record)
    return types['Header'](stamp=types['Time'](**time_fields(stamp)), frame_id=frame_id)
