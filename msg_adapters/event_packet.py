"""``event_camera_msgs/EventPacket`` (every registered encoding) <-> events, for rclpy messages
and bag records.

Real drivers (metavision_driver, libcaer_driver) publish EventPacket. Decoding is stateful across
the packets of one stream (EVT 3.0 carries time and row state between packets), so a stream is
decoded with one :class:`PacketStream`. rclpy messages need the ``event_camera_msgs`` package;
rosbags records need nothing beyond this package.
"""

import array
from typing import NamedTuple

import numpy as np

from msg_adapters.typestore import EVENT_PACKET, get_typestore, make_header, message_types
from vibes_ros.core.codecs.base import MAX_TIME_BASE_NS
from vibes_ros.core.events import NS_PER_US


class PacketError(ValueError):
    """An event message cannot be decoded: bad size, encoding, byte order or time base."""


def check_packet(packet):
    """Raise :class:`PacketError` unless ``packet``'s header fields allow decoding."""
    problems = []
    if not packet.encoding:
        problems.append('empty encoding')
    if packet.width == 0 or packet.height == 0:
        problems.append(f'sensor size {packet.width}x{packet.height} (must be non-zero)')
    if packet.is_bigendian:
        problems.append('big-endian payload (only little-endian is defined)')
    if packet.time_base > MAX_TIME_BASE_NS:
        problems.append(f'time_base {packet.time_base} ns beyond {MAX_TIME_BASE_NS} ns (year '
                        '2116), where event times would overflow signed 64-bit nanoseconds')
    if problems:
        message = f'cannot decode EventPacket seq {packet.seq}: ' + '; '.join(problems)
        raise PacketError(message)


def packet_decoder(packet, resolution=None):
    """Return a fresh stateful codec decoder for ``packet``'s encoding and sensor size.

    ``resolution`` (width, height) replaces the size the packet states.
    """
    from vibes_ros.core.codecs import get_decoder
    check_packet(packet)
    width, height = resolution or (packet.width, packet.height)
    return get_decoder(packet.encoding, width, height)


def packet_to_events(packet, decoder):
    """Decode ``packet`` (rclpy message or rosbags record) with ``decoder``: a DecodeResult.

    ``decoder`` comes from :func:`packet_decoder` and is reused for the following packets of the
    same stream; event times are ``time_base`` + decoded time, in nanoseconds.
    """
    check_packet(packet)
    return decoder.decode(packet.events, time_base_ns=int(packet.time_base))


class PacketStream:
    """Decode the EventPacket messages of one stream in order with one stateful decoder.

    The first packet fixes encoding and sensor size; a later packet that changes them raises
    :class:`PacketError`. ``stats`` holds the decoder's drop counters. ``resolution`` (width,
    height) overrides the size the packets state: ``width`` and ``height`` report it.
    """

    def __init__(self, resolution=None):
        """Start a stream that has seen no packet."""
        self.resolution = None if resolution is None else tuple(resolution)
        self.decoder = None
        self.encoding = None
        self.width = None
        self.height = None
        self.messages = 0

    @property
    def stats(self):
        """Return the decoder's counters (None before the first packet)."""
        return None if self.decoder is None else self.decoder.stats

    def decode(self, packet):
        """Decode the next ``packet`` of the stream into a DecodeResult."""
        check_packet(packet)
        layout = (packet.encoding, packet.width, packet.height)
        if self.decoder is None:
            self.decoder = packet_decoder(packet, self.resolution)
            self.encoding, self.width, self.height = layout
            self._layout = layout
            if self.resolution is not None:
                self.width, self.height = self.resolution
        elif layout != self._layout:
            message = (f'EventPacket seq {packet.seq} changes the stream from '
                       f'{self.encoding} {self.width}x{self.height} to '
                       f'{packet.encoding} {packet.width}x{packet.height}')
            raise PacketError(message)
        self.messages += 1
        return packet_to_events(packet, self.decoder)


def events_to_packet(payload, *, encoding, width, height, stamp_ns, seq=0, time_base_ns=0,
                     frame_id='', record=False):
    """Wrap an encoded ``payload`` (uint8 array) in an EventPacket.

    Returns an rclpy ``event_camera_msgs.msg.EventPacket`` (needs that package), or a rosbags
    record with ``record=True``.
    """
    types = message_types([EVENT_PACKET], record)
    if record:
        events = payload
    else:
        # rclpy copies an array.array in one step; a numpy array is copied element by element.
        events = array.array('B')
        events.frombytes(payload)
    return types['EventPacket'](
        header=make_header(stamp_ns, frame_id, record), height=int(height), width=int(width),
        seq=int(seq), time_base=int(time_base_ns), encoding=encoding, is_bigendian=False,
        events=events)


def evt3_payload(record):
    """Return (payload, time base ns) of an evt3 EventPacket record to pass on, else None."""
    if getattr(record, 'encoding', None) != 'evt3':
        return None
    return record.events, int(record.time_base)


def joined_payloads(payloads):
    """Return the byte payloads ``payloads`` (one stream's, in order) as one uint8 array."""
    if len(payloads) == 1:
        return np.frombuffer(payloads[0], np.uint8)
    return np.concatenate([np.frombuffer(data, np.uint8) for data in payloads])


def packet_to_cdr(packet):
    """Return the serialized CDR bytes of the EventPacket record ``packet`` (one copy)."""
    return bytes(get_typestore().serialize_cdr(packet, EVENT_PACKET))


def cdr_to_packet(data):
    """Return the EventPacket record of serialized CDR ``data`` (its events a zero-copy view)."""
    try:
        return get_typestore().deserialize_cdr(memoryview(data), EVENT_PACKET)
    except Exception as error:  # malformed CDR fails anywhere inside the generated code
        raise PacketError(f'cannot deserialize an EventPacket: {error}') from error


def stamp_ns_of(packet):
    """Return the header stamp of ``packet`` in nanoseconds."""
    return packet.header.stamp.sec * 1_000_000_000 + packet.header.stamp.nanosec


class SequenceGaps:
    """Count the messages a stream's ``seq`` says are missing, as the event_camera tools do.

    ``seq`` counts a publisher's messages from 0; one that is not above the last starts a new
    stream (a restarted driver, a replay that began again): a restart, not a gap.
    """

    def __init__(self):
        """Start before the first message."""
        self.last = None
        #: Messages missing so far, and new streams seen after the first.
        self.missing = 0
        self.restarts = 0

    def see(self, seq):
        """Take the next message's ``seq``; return (messages missing before it, restarted)."""
        seq = int(seq)
        last, self.last = self.last, seq
        if last is None:
            return 0, False
        if seq <= last:
            self.restarts += 1
            return 0, True
        self.missing += seq - last - 1
        return seq - last - 1, False


class ReceivedPacket(NamedTuple):
    """One EventPacket taken from a topic: the record, its decoded events, what came before."""

    packet: object
    events: np.ndarray
    stamp_ns: int
    missing: int
    restarted: bool


class PacketReceiver:
    """Decode the serialized EventPackets of one topic in order, counting ``seq`` gaps.

    A packet whose seq starts a new stream (see :class:`SequenceGaps`) gets a fresh decoder:
    the EVT 3.0 state of the old stream does not hold for the new one's words.
    """

    def __init__(self):
        """Start before the first packet."""
        self.gaps = SequenceGaps()
        self.stream = PacketStream()

    def receive(self, data):
        """Decode serialized ``data``: a :class:`ReceivedPacket`; bad input raises PacketError.

        A packet that changes encoding or sensor size within a stream raises PacketError;
        unknown encodings raise the codecs' ValueError.
        """
        packet = cdr_to_packet(data)
        missing, restarted = self.gaps.see(packet.seq)
        if restarted:
            self.stream = PacketStream()
        result = self.stream.decode(packet)
        return ReceivedPacket(packet, result.events, stamp_ns_of(packet), missing, restarted)


class PacketWriter:
    """Encode consecutive event chunks of one stream into EventPacket messages.

    The encoder is stateful (EVT 3.0 emits time and row words only when they change) and the
    sequence number counts up from 0, as a driver's does. ``time_base_ns`` is the ROS time of
    sensor time 0: events are encoded relative to it and every packet carries it, so epoch-based
    times stay exact in EVT 3.0's microsecond clock (mono and libcaer packets add their own
    per-packet base). None (the default) takes the first packed event's whole microsecond: an
    epoch-stamped stream would otherwise start EVT 3.0's clock at 0 and walk TIME_HIGH words up
    to today (hundreds of MB in the first packet).
    """

    def __init__(self, width, height, encoding='evt3', frame_id='', time_base_ns=None):
        """Start a stream of ``encoding`` packets for a ``width`` x ``height`` sensor."""
        from vibes_ros.core.codecs import get_encoder
        if width <= 0 or height <= 0:
            raise PacketError(f'sensor size {width}x{height} must be non-zero')
        self.encoder = get_encoder(encoding, width, height)
        self.encoding = encoding
        self.width = width
        self.height = height
        self.frame_id = frame_id
        self.time_base_ns = None if time_base_ns is None else int(time_base_ns)
        self.seq = 0

    def pack(self, events, stamp_ns, *, record=False):
        """Encode ``events`` (time-ordered EVENT_DTYPE) into the stream's next EventPacket."""
        if self.time_base_ns is None and len(events):
            self.time_base_ns = int(events['t'][0]) // NS_PER_US * NS_PER_US
        if self.time_base_ns:
            events = events.copy()
            events['t'] -= self.time_base_ns
        payload = self.encoder.encode(events)
        # Encoders of per-packet bases (mono, libcaer) state the packet's own.
        time_base_ns = (self.time_base_ns or 0) + getattr(self.encoder, 'time_base_ns', 0)
        return self.wrap(payload, stamp_ns, time_base_ns, record=record)

    def wrap(self, payload, stamp_ns, time_base_ns, *, record=False):
        """Return already encoded ``payload`` bytes as the stream's next EventPacket."""
        packet = events_to_packet(
            payload, encoding=self.encoding, width=self.width, height=self.height,
            stamp_ns=stamp_ns, seq=self.seq, time_base_ns=time_base_ns, frame_id=self.frame_id,
            record=record)
        self.seq += 1
        return packet
