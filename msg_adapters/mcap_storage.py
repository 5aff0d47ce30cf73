"""A rosbags storage plugin that writes MCAP through the ``mcap`` package's writer.

rosbags' own MCAP storage copies every message three times in memory before the file write
(message record, chunk, chunk record); ``mcap.writer.Writer`` twice (chunk, chunk record). The
file is what rosbags writes: profile ``ros2``, one ``ros2msg`` / ``ros2idl`` schema per type,
channels carrying ``offered_qos_profiles``, chunks with message indexes (so ``ros2 bag`` and
Foxglove seek), the summary, and the ``rosbag2`` metadata record holding
``serialized_metadata``.

A file whose writer was killed (SIGKILL, power loss) ends without summary and footer, which
rosbags refuses; :func:`recover_mcap` copies its complete chunks into a finished file.
"""

from mcap.exceptions import McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer as McapFileWriter
from rosbags.interfaces import MessageDefinitionFormat
from rosbags.rosbag2 import CompressionMode, StoragePlugin, Writer

#: Chunk size that wrote 16 kB to 1.6 MB messages fastest (the MCAP C++ library's default too).
CHUNK_SIZE = 768 * 1024

#: MCAP schema encoding of each rosbags message definition format.
_SCHEMA_ENCODINGS = {MessageDefinitionFormat.MSG: 'ros2msg',
                     MessageDefinitionFormat.IDL: 'ros2idl'}


class McapStorage:
    """rosbags ``StorageWriter`` of ``<bag>/<bag name>.mcap``, backed by ``mcap.writer.Writer``."""

    def __init__(self, path, compression):
        """Create the MCAP file in the bag folder ``path``; zstd chunks for storage compression."""
        self.path = path / f'{path.name}.mcap'
        self._file = self.path.open('xb')
        # File and message compression are applied by rosbags itself around the storage.
        chunk_compression = (CompressionType.ZSTD if compression == CompressionMode.STORAGE
                             else CompressionType.NONE)
        # CRCs off as in rosbags' storage: the CRC pass added 30-70 % to the writing time.
        self._mcap = McapFileWriter(self._file, chunk_size=CHUNK_SIZE,
                                    compression=chunk_compression, enable_crcs=False)
        self._mcap.start(profile='ros2')
        self._schema_ids = {}
        self._channel_ids = {}

    def add_msgtype(self, connection):
        """Register the schema of ``connection.msgtype`` (rosbags calls this once per type)."""
        msgdef = connection.msgdef
        self._schema_ids[connection.msgtype] = self._mcap.register_schema(
            connection.msgtype, _SCHEMA_ENCODINGS[msgdef.format], msgdef.data.encode())

    def add_connection(self, connection, offered_qos_profiles):
        """Register the channel of ``connection`` with its serialized QoS profiles."""
        self._channel_ids[connection.id] = self._mcap.register_channel(
            connection.topic, connection.ext.serialization_format,
            self._schema_ids[connection.msgtype], {'offered_qos_profiles': offered_qos_profiles})

    def write(self, connection, timestamp, data):
        """Write one serialized message, logged and published at ``timestamp`` (ns)."""
        self._mcap.add_message(self._channel_ids[connection.id], timestamp, data, timestamp)

    def close(self, version, metadata):
        """Write the rosbag2 metadata record, the last chunk and the summary; close the file."""
        self._mcap.add_metadata('rosbag2', {'serialized_metadata': metadata})
        self._mcap.finish()
        self._file.close()

    def abort(self):
        """Close the file without the pending chunk and the summary."""
        self._file.close()


class McapRosbag2Writer(Writer):
    """``rosbags.rosbag2.Writer`` whose MCAP storage is :class:`McapStorage`."""

    STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: McapStorage}


#: The magic bytes an MCAP file starts and, once finished, ends with.
MCAP_MAGIC = b'\x89MCAP0\r\n'


def is_unfinished_mcap(path):
    """Return True if the MCAP file ``path`` starts as one but lacks its closing magic."""
    with open(path, 'rb') as file:
        head = file.read(len(MCAP_MAGIC))
        file.seek(max(file.seek(0, 2) - len(MCAP_MAGIC), len(MCAP_MAGIC)))
        return head == MCAP_MAGIC and file.read() != MCAP_MAGIC


def recover_mcap(source, target):
    """Copy the schemas, channels and messages of ``source``'s complete chunks into ``target``.

    Records are read in order until the first one that is cut off (the chunk being filled when
    the writer died); ``target`` is a finished MCAP file. Returns the messages recovered.
    """
    schema_ids, channel_ids = {}, {}
    recovered = 0
    with open(source, 'rb') as file, open(target, 'xb') as out:
        writer = McapFileWriter(out, chunk_size=CHUNK_SIZE, compression=CompressionType.NONE,
                                enable_crcs=False)
        writer.start(profile='ros2')
        records = StreamReader(file).records
        while True:
            try:
                record = next(records)
            except (StopIteration, McapError):
                # the end of the file, or the cut-off record after the last complete chunk
                break
            if isinstance(record, Schema):
                schema_ids[record.id] = writer.register_schema(record.name, record.encoding,
                                                               record.data)
            elif isinstance(record, Channel):
                channel_ids[record.id] = writer.register_channel(
                    record.topic, record.message_encoding, schema_ids.get(record.schema_id, 0),
                    record.metadata)
            elif isinstance(record, Message) and record.channel_id in channel_ids:
                writer.add_message(channel_ids[record.channel_id], record.log_time,
                                   record.data, record.publish_time, record.sequence)
                recovered += 1
        writer.finish()
    return recovered
