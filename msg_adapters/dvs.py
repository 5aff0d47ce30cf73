"""``dvs_msgs/EventArray`` <-> events, for rclpy messages and bag records.

dvs_msgs (the rpg_dvs_ros / ROS 2 port layout) carries one message object per event, so it is far
slower than EventPacket; it is supported for reading and writing older recordings. rclpy messages
need the ``dvs_msgs`` package; rosbags records need nothing beyond this package.
"""

import numpy as np

from msg_adapters.event_packet import PacketError
from msg_adapters.typestore import (
    DVS_EVENT, DVS_EVENT_ARRAY, make_header, message_types, time_fields, time_to_ns)
from vibes_ros.core.codecs import DecodeResult, DecoderStats
from vibes_ros.core.codecs.base import EventGate
from vibes_ros.core.events import empty_triggers, make_events


def dvs_to_events(array_msg):
    """Return the events of ``array_msg`` as an EVENT_DTYPE array, as sent (no checks)."""
    events = array_msg.events
    count = len(events)
    x = np.fromiter((event.x for event in events), dtype=np.uint16, count=count)
    y = np.fromiter((event.y for event in events), dtype=np.uint16, count=count)
    p = np.fromiter((event.polarity for event in events), dtype=np.int8, count=count)
    t = np.fromiter((time_to_ns(event.ts) for event in events), dtype=np.int64, count=count)
    return make_events(x, y, p, t)


class DvsStream:
    """Turn the EventArray messages of one stream into time-ordered, in-range events.

    Like the codec decoders it drops events outside the sensor (``stats.out_of_range``) and holds
    a time that steps back at the last delivered time (``stats.backsteps``). ``resolution``
    (width, height) overrides the size the messages state.
    """

    encoding = 'dvs'

    def __init__(self, resolution=None):
        """Start a stream that has seen no message."""
        self.resolution = None if resolution is None else tuple(resolution)
        self.width, self.height = self.resolution or (None, None)
        self._stated = None
        self.messages = 0
        self.stats = DecoderStats()
        self._gate = None

    def decode(self, array_msg):
        """Return the next message's events as a DecodeResult (no triggers)."""
        if array_msg.width == 0 or array_msg.height == 0:
            message = f'dvs EventArray with sensor size {array_msg.width}x{array_msg.height}'
            raise PacketError(message + ' cannot be decoded (must be non-zero)')
        stated = (array_msg.width, array_msg.height)
        if self._stated is None:
            self._stated = stated
            self.width, self.height = self.resolution or stated
            self._gate = EventGate(self.width, self.height, self.stats)
        elif stated != self._stated:
            message = (f'dvs EventArray changes the sensor size from '
                       f'{self._stated[0]}x{self._stated[1]} to {stated[0]}x{stated[1]}')
            raise PacketError(message)
        self.messages += 1
        return DecodeResult(self._gate(dvs_to_events(array_msg)), empty_triggers())


def events_to_dvs(events, width, height, stamp_ns, frame_id='', *, record=False):
    """Pack ``events`` into a dvs EventArray (rclpy message, or rosbags record if ``record``)."""
    types = message_types(['builtin_interfaces/msg/Time', DVS_EVENT, DVS_EVENT_ARRAY], record)
    event_type, time_type = types['Event'], types['Time']
    items = [event_type(x=int(x), y=int(y), ts=time_type(**time_fields(t)), polarity=bool(p))
             for x, y, p, t in zip(events['x'].tolist(), events['y'].tolist(),
                                   events['p'].tolist(), events['t'].tolist())]
    return types['EventArray'](header=make_header(stamp_ns, frame_id, record),
                               height=int(height), width=int(width), events=items)
