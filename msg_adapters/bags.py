"""Reading and writing rosbag2 bags through rosbags, with the event-camera types registered.

Reading accepts a rosbag2 folder (sqlite3 or MCAP storage) or a bare ``.mcap`` / ``.db3`` file;
writing produces a rosbag2 folder with MCAP storage (written by the ``mcap`` package, see
:mod:`msg_adapters.mcap_storage`), format version 9, rihs01 type hashes set.
Every failure to open, read or deserialize a bag raises :class:`BagError`. An MCAP file left
unfinished (its writer killed: no summary, no footer, no metadata.yaml) is read from a
recovered copy of its complete chunks, with a warning that says so.
"""

import contextlib
import logging
import pathlib
import tempfile
from typing import NamedTuple

import yaml
from rosbags.rosbag2 import Reader, StoragePlugin

from msg_adapters.dvs import DvsStream
from msg_adapters.event_packet import PacketStream
from msg_adapters.mcap_storage import is_unfinished_mcap, McapRosbag2Writer, recover_mcap
from msg_adapters.typestore import DVS_EVENT_ARRAY, EVENT_PACKET, get_typestore
from vibes_ros.core.codecs import DecodeResult


#: Storage files a rosbag2 folder without usable metadata may hold (opened directly).
_STORAGE_SUFFIXES = ('.mcap', '.db3')


class BagError(Exception):
    """A bag is missing, corrupt, or holds something this package cannot read or write."""


def _storage_path(path):
    """Return what rosbags should open for ``path``: the folder, or its single storage file."""
    path = pathlib.Path(path)
    if not path.exists():
        raise BagError(f'bag {str(path)!r} does not exist')
    if path.is_file():
        return path
    metadata = path / 'metadata.yaml'
    storage_files = sorted(p for p in path.iterdir() if p.suffix in _STORAGE_SUFFIXES)
    if metadata.is_file():
        try:
            info = yaml.safe_load(metadata.read_text()) or {}
            storage_id = info['rosbag2_bagfile_information']['storage_identifier']
        except (OSError, UnicodeDecodeError, yaml.YAMLError, KeyError, TypeError) as error:
            raise BagError(f'bag {str(path)!r} has unreadable metadata.yaml: {error}') from error
        # rosbags rejects an empty storage identifier; the storage file itself is readable.
        if storage_id or len(storage_files) != 1:
            return path
    if len(storage_files) == 1:
        return storage_files[0]
    raise BagError(f'{str(path)!r} is not a rosbag2 folder (no metadata.yaml and '
                   f'{len(storage_files)} storage files)')


_log = logging.getLogger(__name__)


@contextlib.contextmanager
def open_reader(path):
    """Open the bag at ``path`` and yield an open ``rosbags.rosbag2.Reader``."""
    storage = _storage_path(path)
    with contextlib.ExitStack() as stack:
        if storage.suffix == '.mcap' and is_unfinished_mcap(storage):
            storage = _recovered(stack, storage, path)
        try:
            reader = Reader(storage)
            reader.open()
        except Exception as error:  # rosbags and sqlite report corrupt files with many types
            raise BagError(f'cannot open bag {str(path)!r}: {error}') from error
        try:
            yield reader
        finally:
            reader.close()


def _recovered(stack, storage, path):
    """Return a recovered copy of the unfinished MCAP ``storage``, removed when ``stack`` ends."""
    folder = pathlib.Path(stack.enter_context(tempfile.TemporaryDirectory(prefix='vibes_bag_')))
    copy = folder / storage.name
    try:
        messages = recover_mcap(storage, copy)
    except Exception as error:  # the header itself or a schema may be damaged
        raise BagError(f'cannot recover the unfinished bag {str(path)!r}: {error}') from error
    _log.warning('bag %r was not closed (its writer was killed?): reading the %d messages of '
                 'its complete chunks; the chunk being written when it stopped is lost',
                 str(path), messages)
    return copy


def _raw_messages(reader, connections, path):
    """Yield ``(connection, t_ns, raw)`` from ``reader``; read failures become BagError."""
    messages = reader.messages(connections=connections)
    while True:
        try:
            item = next(messages)
        except StopIteration:
            return
        except Exception as error:  # a truncated or damaged storage file fails mid-read
            raise BagError(f'cannot read bag {str(path)!r}: {error}') from error
        yield item


def deserialize(raw, msgtype, topic='?'):
    """Deserialize CDR ``raw`` into a rosbags record of ``msgtype`` (uint8[] as numpy views)."""
    typestore = get_typestore()
    if msgtype not in typestore.types:
        raise BagError(f'topic {topic}: message type {msgtype} is not known to the typestore')
    try:
        return typestore.deserialize_cdr(memoryview(raw), msgtype)
    except Exception as error:  # malformed CDR fails anywhere inside the generated code
        message = f'topic {topic}: cannot deserialize a {msgtype} message: {error}'
        raise BagError(message) from error


def topic_types(path):
    """Return ``{topic: msgtype}`` of the bag at ``path``."""
    with open_reader(path) as reader:
        return {connection.topic: connection.msgtype for connection in reader.connections}


def iter_messages(path, topics=None):
    """Yield ``(topic, msgtype, t_ns, record)`` for the messages on ``topics`` (all if None)."""
    with open_reader(path) as reader:
        connections = [connection for connection in reader.connections
                       if topics is None or connection.topic in topics]
        if not connections:
            return
        for connection, t_ns, raw in _raw_messages(reader, connections, path):
            record = deserialize(raw, connection.msgtype, connection.topic)
            yield connection.topic, connection.msgtype, t_ns, record


class EventChunk(NamedTuple):
    """The events decoded from one bag message, and the message (its record)."""

    topic: str
    t_ns: int
    width: int
    height: int
    result: DecodeResult
    record: object


#: Per-topic decoding stream of each event message type.
_STREAMS = {EVENT_PACKET: PacketStream, DVS_EVENT_ARRAY: DvsStream}

#: Message types :class:`EventBagReader` decodes into events.
EVENT_MSGTYPES = tuple(_STREAMS)


class EventBagReader:
    """Decode the event topics of a bag in order, one stateful stream per topic.

    Iterating yields :class:`EventChunk` per message; afterwards :attr:`streams` maps each topic to
    its stream (``.width``, ``.height``, ``.encoding``, ``.messages`` and drop counters
    ``.stats``). ``topics`` selects topics (default: every EventPacket / dvs EventArray topic);
    ``resolution`` (width, height) overrides the sensor size the messages state.
    """

    def __init__(self, path, topics=None, resolution=None):
        """Prepare to read ``path``; nothing is opened until iteration."""
        self.path = path
        self.topics = None if topics is None else set(topics)
        self.resolution = resolution
        self.streams = {}

    def _event_connections(self, reader):
        """Return the reader's connections to decode, checking requested topics exist."""
        types = {connection.topic: connection.msgtype for connection in reader.connections}
        if self.topics is None:
            return [c for c in reader.connections if c.msgtype in EVENT_MSGTYPES]
        problems = [f'{topic} ({types.get(topic, "not in the bag")})'
                    for topic in sorted(self.topics) if types.get(topic) not in EVENT_MSGTYPES]
        if problems:
            raise BagError(f'bag {str(self.path)!r}: not event topics: {", ".join(problems)}; '
                           f'event types are {", ".join(EVENT_MSGTYPES)}')
        return [c for c in reader.connections if c.topic in self.topics]

    def __iter__(self):
        """Yield one :class:`EventChunk` per event message, in bag order."""
        with open_reader(self.path) as reader:
            connections = self._event_connections(reader)
            self.streams = {connection.topic: _STREAMS[connection.msgtype](self.resolution)
                            for connection in connections}
            if not connections:
                return
            for connection, t_ns, raw in _raw_messages(reader, connections, self.path):
                record = deserialize(raw, connection.msgtype, connection.topic)
                stream = self.streams[connection.topic]
                try:
                    result = stream.decode(record)
                except ValueError as error:  # PacketError, UnknownEncodingError, sensor size
                    message = (f'bag {str(self.path)!r}, topic {connection.topic}, message at '
                               f'{t_ns} ns: {error}')
                    raise BagError(message) from error
                yield EventChunk(connection.topic, t_ns, stream.width, stream.height, result,
                                 record)


def iter_event_packets(path, topic=None):
    """Yield ``(t_ns, width, height, DecodeResult)`` per event message of ``topic``.

    With ``topic=None`` every event topic of the bag is decoded (each by its own decoder).
    """
    for chunk in EventBagReader(path, None if topic is None else [topic]):
        yield chunk.t_ns, chunk.width, chunk.height, chunk.result


class BagWriter:
    """Write a rosbag2 folder (MCAP storage, version 9) of rosbags records; a context manager.

    The bag is closed (metadata written) when the ``with`` block ends, also on an exception, so
    what was written before the failure stays readable.
    """

    def __init__(self, path):
        """Prepare to create the bag folder ``path``, which must not exist yet."""
        self.path = pathlib.Path(path)
        if self.path.exists():
            raise BagError(f'cannot write bag {str(self.path)!r}: it exists already')
        self._writer = McapRosbag2Writer(self.path, version=9,
                                         storage_plugin=StoragePlugin.MCAP)
        self._connections = {}

    def __enter__(self):
        """Create the bag folder."""
        try:
            self._writer.open()
        except Exception as error:  # a missing parent or read-only folder surfaces here
            raise BagError(f'cannot create bag {str(self.path)!r}: {error}') from error
        return self

    def __exit__(self, exc_type, exc_value, traceback):
        """Close the bag, keeping what was written; abort only if closing itself fails."""
        try:
            self._writer.close()
        except Exception as error:
            with contextlib.suppress(Exception):
                self._writer.abort()
            if exc_type is None:
                raise BagError(f'cannot finish bag {str(self.path)!r}: {error}') from error
        return False

    def add_topic(self, topic, msgtype, offered_qos_profiles=()):
        """Declare ``topic`` carrying ``msgtype`` (its definition and rihs01 hash recorded)."""
        typestore = get_typestore()
        if msgtype not in typestore.types:
            raise BagError(f'cannot add topic {topic}: message type {msgtype} is not known')
        if topic in self._connections:
            raise BagError(f'topic {topic} was already added to {str(self.path)!r}')
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=typestore, offered_qos_profiles=list(offered_qos_profiles))

    def _connection(self, topic):
        """Return the connection of ``topic``, which must have been added."""
        connection = self._connections.get(topic)
        if connection is None:
            raise BagError(f'topic {topic} was not added to {str(self.path)!r}; call add_topic')
        return connection

    def write(self, topic, t_ns, record):
        """Serialize ``record`` and write it on ``topic`` at bag time ``t_ns`` (ns)."""
        connection = self._connection(topic)
        data = get_typestore().serialize_cdr(record, connection.msgtype)
        self._writer.write(connection, int(t_ns), data)

    def write_raw(self, topic, t_ns, data):
        """Write already serialized CDR ``data`` on ``topic`` at bag time ``t_ns`` (ns)."""
        self._writer.write(self._connection(topic), int(t_ns), data)
