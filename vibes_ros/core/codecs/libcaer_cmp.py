"""The ``libcaer_cmp`` encoding of libcaer_driver: libcaer events compressed into 16-bit words.

Little-endian words, the code in bits 15..12: 0 TIME_HIGH ([11:0] time bits 23..12), 1 TIME_LOW
([11:0] time bits 11..0), 2 ADDR_X ([10:0] x for the following events), 3 ADDR_Y ([11]
polarity, [10:0] y: one event at the current x), 4 VECT_BASE_Y ([11] polarity, [10:0] base y),
5 VECT_8 ([7:0] mask: an event at (x, base + i) per set bit i; base += 8). Times are
microseconds after the packet's ``time_base`` (ns), starting from 0 in every packet, as in
event_camera_codecs; x and the vector base carry over from packet to packet.

Events before the stream's first ADDR_X (or a VECT_8 before its first VECT_BASE_Y) are counted
as ``skipped_before_time``, other codes as ``unknown_words``; events outside the sensor are
dropped (``out_of_range``) and times that step back held (``backsteps``).
"""

import numpy as np

from vibes_ros.core.codecs.base import WordStreamDecoder, stat_index
from vibes_ros.core.events import EVENT_DTYPE, NS_PER_US
from vibes_ros.core.numba_config import kernel

CODE_SHIFT = 12
TIME_HIGH = 0
TIME_LOW = 1
ADDR_X = 2
ADDR_Y = 3
VECT_BASE_Y = 4
VECT_8 = 5
VALUE_MASK = (1 << 12) - 1
ADDRESS_MASK = (1 << 11) - 1
POLARITY_SHIFT = 11
VECT_8_WIDTH = 8
#: Sensors up to 2048 pixels wide or tall.
ADDRESS_LIMIT = 1 << 11

# Decoder state slots (what carries across packets).
_X = 0           # current column, -1 before the first ADDR_X
_BASE_Y = 1      # next row of a VECT_8, -1 before the first VECT_BASE_Y
_POLARITY = 2    # polarity of vector events
_LAST_T = 3      # last delivered time in ns, -1 before any
_RESUMING = 4    # 1 after decode_until stopped inside a packet: its rest follows
_HIGH = 5        # that packet's TIME_HIGH bits, kept for the rest
_LOW = 6         # and its TIME_LOW bits
_STATE_SIZE = 7

_OUT_OF_RANGE = stat_index('out_of_range')
_SKIPPED = stat_index('skipped_before_time')
_UNKNOWN = stat_index('unknown_words')
_BACKSTEPS = stat_index('backsteps')

_Y_FIELD = 8 * EVENT_DTYPE.fields['y'][1]
_P_FIELD = 8 * EVENT_DTYPE.fields['p'][1]


@kernel
def _decode_libcaer_cmp_kernel(words, state, counters, width, height, time_base_ns, limit_ns,
                               out_events):
    """Decode one packet's ``words`` into a flat int64 view of the output; stop before the
    first event at or after ``limit_ns``. Return (events written, words consumed, reached)."""
    x = state[_X]
    base_y = state[_BASE_Y]
    polarity = state[_POLARITY]
    last_t = state[_LAST_T]
    # A packet's time starts at its time base, unless this is the rest of a stopped packet.
    high = state[_HIGH] if state[_RESUMING] else np.int64(0)
    low = state[_LOW] if state[_RESUMING] else np.int64(0)
    raw_t = time_base_ns + (high | low) * NS_PER_US
    t = max(raw_t, last_t)
    n_events = 0
    position = 0
    reached = False
    while position < words.size:
        word = np.int64(words[position])
        code = word >> CODE_SHIFT
        value = word & VALUE_MASK
        if code == ADDR_Y or code == VECT_8:
            if x < 0 or (code == VECT_8 and base_y < 0):
                counters[_SKIPPED] += 1
                position += 1
                continue
            if t >= limit_ns:
                reached = True
                break
            stepped_back = raw_t < last_t
            if code == ADDR_Y:
                y = value & ADDRESS_MASK
                if x < width and y < height:
                    out_events[2 * n_events] = ((y << _Y_FIELD)
                                                | ((value >> POLARITY_SHIFT) << _P_FIELD) | x)
                    out_events[2 * n_events + 1] = t
                    n_events += 1
                    counters[_BACKSTEPS] += stepped_back
                else:
                    counters[_OUT_OF_RANGE] += 1
            else:
                for bit in range(VECT_8_WIDTH):
                    if (value >> bit) & 1:
                        y = base_y + bit
                        if x < width and y < height:
                            out_events[2 * n_events] = (y << _Y_FIELD) | (polarity << _P_FIELD) | x
                            out_events[2 * n_events + 1] = t
                            n_events += 1
                            counters[_BACKSTEPS] += stepped_back
                        else:
                            counters[_OUT_OF_RANGE] += 1
                base_y += VECT_8_WIDTH
            last_t = t
        elif code == TIME_HIGH or code == TIME_LOW:
            # As event_camera_codecs: an event's time is the latest TIME_HIGH | TIME_LOW.
            if code == TIME_HIGH:
                high = value << CODE_SHIFT
            else:
                low = value
            raw_t = time_base_ns + (high | low) * NS_PER_US
            t = max(raw_t, last_t)
        elif code == ADDR_X:
            x = value & ADDRESS_MASK
        elif code == VECT_BASE_Y:
            base_y = value & ADDRESS_MASK
            polarity = value >> POLARITY_SHIFT
        else:
            counters[_UNKNOWN] += 1
        position += 1
    state[_X] = x
    state[_BASE_Y] = base_y
    state[_POLARITY] = polarity
    state[_LAST_T] = last_t
    state[_RESUMING] = reached
    state[_HIGH] = high
    state[_LOW] = low
    return n_events, position, reached


class LibcaerCmpDecoder(WordStreamDecoder):
    """Decoder for ``libcaer_cmp`` packets of one stream (packets in order)."""

    encoding = 'libcaer_cmp'
    word_dtype = '<u2'
    address_limit = ADDRESS_LIMIT
    state_size = _STATE_SIZE
    unset_slots = (_X, _BASE_Y, _LAST_T)

    def _capacity(self, words):
        """Return (most events, most triggers): one per ADDR_Y, eight per VECT_8, no triggers."""
        codes = words >> CODE_SHIFT
        return (int(np.count_nonzero(codes == ADDR_Y))
                + VECT_8_WIDTH * int(np.count_nonzero(codes == VECT_8))), 0

    def _run(self, words, time_base_ns, limit_ns, events, triggers):
        """Run the kernel over one packet's ``words``."""
        n_events, position, reached = _decode_libcaer_cmp_kernel(
            words, self._state, self._counters, self.width, self.height, time_base_ns,
            limit_ns, events)
        return n_events, 0, position, reached
