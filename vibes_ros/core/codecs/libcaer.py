"""The ``libcaer`` encoding of libcaer_driver (iniVation DAVIS, DVXplorer): libcaer's polarity
events as they leave the camera library.

Each event is 8 little-endian bytes: a uint32 of data (bit 0 valid, bit 1 polarity, bits 16..2
y, bits 31..17 x) and an int32 timestamp in microseconds. The event's time is the packet's
``time_base`` (ns; the driver adds the high bits of the sensor clock to it) plus the timestamp;
a timestamp far below the previous one in the same packet is a wrap of the 31-bit clock (as in
event_camera_codecs, which takes any step back for one; a small step back is held here). The
decoder drops events marked invalid or with a negative timestamp (``invalid``) or outside the
sensor (``out_of_range``) and holds times that step back (``backsteps``).
"""

import numpy as np

from vibes_ros.core.codecs.base import (
    WordStreamDecoder, check_encodable, check_geometry, stat_index)
from vibes_ros.core.events import EVENT_DTYPE, NS_PER_US
from vibes_ros.core.numba_config import kernel

VALID_BIT = 1
POLARITY_SHIFT = 1
Y_SHIFT = 2
X_SHIFT = 17
ADDRESS_MASK = (1 << 15) - 1
#: Largest sensor the encoding can address.
ADDRESS_LIMIT = 1 << 15
#: The timestamp wraps after 2^31 microseconds.
CLOCK_WRAP_NS = (1 << 31) * NS_PER_US
#: A timestamp more than this (us) below the previous one is a wrap, not jitter.
WRAP_DISTANCE_US = 1 << 30
TIMESTAMP_SHIFT = 32

# Decoder state slots.
_LAST_T = 0      # last delivered time in ns, -1 before any
_RESUMING = 1    # 1 after decode_until stopped inside a packet: its rest follows
_WRAP_NS = 2     # that packet's wraps so far (ns)
_PREVIOUS_US = 3  # and its last timestamp
_STATE_SIZE = 4

_OUT_OF_RANGE = stat_index('out_of_range')
_BACKSTEPS = stat_index('backsteps')
_WRAPS = stat_index('wraps')
_INVALID = stat_index('invalid')

_Y_FIELD = 8 * EVENT_DTYPE.fields['y'][1]
_P_FIELD = 8 * EVENT_DTYPE.fields['p'][1]


@kernel
def _decode_libcaer_kernel(records, state, counters, width, height, time_base_ns, limit_ns,
                           out_events):
    """Decode 8-byte ``records`` into a flat int64 view of the output; stop at ``limit_ns``.

    Return (events written, records consumed, limit reached).
    """
    last_t = state[_LAST_T]
    # Wraps count within a packet, unless this is the rest of a stopped packet.
    wrap_ns = state[_WRAP_NS] if state[_RESUMING] else np.int64(0)
    previous_us = state[_PREVIOUS_US] if state[_RESUMING] else np.int64(-(1 << 62))
    n_events = 0
    position = 0
    reached = False
    while position < records.size:
        record = records[position]
        data = np.int64(record & np.uint64(0xFFFFFFFF))
        stamp_us = np.int64(np.int32(np.uint32(record >> np.uint64(TIMESTAMP_SHIFT))))
        if stamp_us < 0:
            # libcaer never writes a negative timestamp: the record is damaged
            counters[_INVALID] += 1
            position += 1
            continue
        wrapped = previous_us - stamp_us > WRAP_DISTANCE_US
        raw_t = time_base_ns + wrap_ns + wrapped * CLOCK_WRAP_NS + stamp_us * NS_PER_US
        t = max(raw_t, last_t)
        if t >= limit_ns:
            reached = True
            break
        wrap_ns += wrapped * CLOCK_WRAP_NS
        counters[_WRAPS] += wrapped
        previous_us = stamp_us
        position += 1
        if (data & VALID_BIT) == 0:
            counters[_INVALID] += 1
            continue
        x = (data >> X_SHIFT) & ADDRESS_MASK
        y = (data >> Y_SHIFT) & ADDRESS_MASK
        if x >= width or y >= height:
            counters[_OUT_OF_RANGE] += 1
            continue
        out_events[2 * n_events] = ((y << _Y_FIELD) | (((data >> POLARITY_SHIFT) & 1) << _P_FIELD)
                                    | x)
        out_events[2 * n_events + 1] = t
        n_events += 1
        counters[_BACKSTEPS] += raw_t < last_t
        last_t = t
    state[_LAST_T] = last_t
    state[_RESUMING] = reached
    state[_WRAP_NS] = wrap_ns
    state[_PREVIOUS_US] = previous_us
    return n_events, position, reached


class LibcaerDecoder(WordStreamDecoder):
    """Decoder for ``libcaer`` packets; a stream's times are held monotonic across packets."""

    encoding = 'libcaer'
    word_dtype = '<u8'
    address_limit = ADDRESS_LIMIT
    state_size = _STATE_SIZE
    unset_slots = (_LAST_T,)

    def _capacity(self, words):
        """Return (most events, most triggers): one event per record, no triggers."""
        return words.size, 0

    def _run(self, words, time_base_ns, limit_ns, events, triggers):
        """Run the kernel over ``words`` (8-byte records)."""
        n_events, position, reached = _decode_libcaer_kernel(
            words, self._state, self._counters, self.width, self.height, time_base_ns,
            limit_ns, events)
        return n_events, 0, position, reached


class LibcaerEncoder:
    """Encoder for ``libcaer`` packets; each packet's time base is its first event's time."""

    encoding = 'libcaer'

    def __init__(self, width, height):
        """Encode for a ``width`` x ``height`` sensor; events outside it raise ValueError."""
        self.width, self.height = check_geometry(width, height, ADDRESS_LIMIT, ADDRESS_LIMIT)
        self.reset()

    def reset(self):
        """Forget the last packet's time base."""
        self.time_base_ns = 0

    def encode(self, events):
        """Return the ``libcaer`` bytes of time-ordered ``events``; set :attr:`time_base_ns`.

        Times are floored to microseconds after the base; a packet spans under 2^31 us.
        """
        events = check_encodable(events, self.width, self.height)
        if events.size == 0:
            return np.zeros(0, dtype=np.uint8)
        time_base_ns = int(events['t'][0])
        stamp_us = (events['t'] - time_base_ns) // NS_PER_US
        if int(stamp_us[-1]) >= 1 << 31:
            message = (f'a libcaer packet spans under 2^31 us; these events span '
                       f'{int(stamp_us[-1])} us: split them into shorter packets')
            raise ValueError(message)
        data = ((events['x'].astype(np.uint64) << np.uint64(X_SHIFT))
                | (events['y'].astype(np.uint64) << np.uint64(Y_SHIFT))
                | (events['p'].astype(np.uint64) << np.uint64(POLARITY_SHIFT))
                | np.uint64(VALID_BIT))
        self.time_base_ns = time_base_ns
        records = data | (stamp_us.astype(np.uint64) << np.uint64(TIMESTAMP_SHIFT))
        return records.astype('<u8').view(np.uint8)
