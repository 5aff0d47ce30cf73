"""Prophesee EVT 2.0 decoder and encoder (Gen3 / Gen3.1 ``.raw`` files, ``evt2`` packets).

EVT 2.0 is a stream of 32-bit little-endian words, the type in bits 31..28: 0x0 CD_OFF and 0x1
CD_ON ([27:22] time bits 5..0, [21:11] x, [10:0] y), 0x8 EVT_TIME_HIGH ([27:0] time bits
33..6), 0xA EXT_TRIGGER ([27:22] time bits 5..0, [12:8] channel id, [0] edge), 0xE OTHERS and
0xF CONTINUED (skipped). Times are microseconds; a TIME_HIGH far below the last one is a wrap of
the 34-bit clock.

The decoder has the EVT 3.0 decoder's accounting: nothing is delivered before the first
TIME_HIGH (``skipped_before_time``), events outside the sensor are dropped
(``out_of_range``), times that step back are held at the last delivered time (``backsteps``),
unknown word types are counted and a partial trailing word is carried to the next payload.
"""

import numpy as np

from vibes_ros.core.codecs.base import (
    WordStreamDecoder, check_encodable, check_geometry, stat_index)
from vibes_ros.core.events import EVENT_DTYPE, NS_PER_US, TRIGGER_DTYPE
from vibes_ros.core.numba_config import kernel

CODE_SHIFT = 28
CD_OFF = 0x0
CD_ON = 0x1
TIME_HIGH = 0x8
EXT_TRIGGER = 0xA
OTHERS = 0xE
CONTINUED = 0xF

TIME_LOW_BITS = 6
TIME_LOW_SHIFT = 22
TIME_LOW_MASK = (1 << TIME_LOW_BITS) - 1
TIME_HIGH_MASK = (1 << 28) - 1
CLOCK_BITS = 28 + TIME_LOW_BITS
X_SHIFT = 11
ADDRESS_MASK = (1 << 11) - 1
#: Sensors up to 2048 pixels wide or tall.
ADDRESS_LIMIT = 1 << 11
TRIGGER_ID_SHIFT = 8
TRIGGER_ID_MASK = 0x1F
#: A TIME_HIGH more than this below the last one is a wrap of the clock, not jitter.
WRAP_DISTANCE = 1 << 27

# Decoder state slots.
_HIGH = 0        # last TIME_HIGH with the wraps above it: (wraps << 28) | high
_HIGH_KNOWN = 1  # 1 once a TIME_HIGH was seen
_LAST_T = 2      # last delivered time in ns including the time base (-1 before any)
_STATE_SIZE = 3

_OUT_OF_RANGE = stat_index('out_of_range')
_SKIPPED = stat_index('skipped_before_time')
_UNKNOWN = stat_index('unknown_words')
_BACKSTEPS = stat_index('backsteps')
_WRAPS = stat_index('wraps')

_Y_SHIFT = 8 * EVENT_DTYPE.fields['y'][1]
_P_SHIFT = 8 * EVENT_DTYPE.fields['p'][1]
_EDGE_SHIFT = 8 * (TRIGGER_DTYPE.fields['p'][1] - TRIGGER_DTYPE.fields['id'][1])


@kernel
def _decode_evt2_kernel(words, state, counters, width, height, time_base_ns, limit_ns,
                        out_events, out_triggers):
    """Decode ``words`` into flat int64 views of the outputs; stop at the first event at or
    after ``limit_ns``. Return (events, triggers, words consumed, limit reached)."""
    high = state[_HIGH]
    high_known = state[_HIGH_KNOWN]
    last_t = state[_LAST_T]
    n_events = 0
    n_triggers = 0
    reached = False
    position = 0
    while position < words.size:
        word = np.int64(words[position])
        code = word >> CODE_SHIFT
        if code == CD_OFF or code == CD_ON or code == EXT_TRIGGER:
            if not high_known:
                counters[_SKIPPED] += 1
                position += 1
                continue
            raw_t = (((high << TIME_LOW_BITS) | ((word >> TIME_LOW_SHIFT) & TIME_LOW_MASK))
                     * NS_PER_US + time_base_ns)
            t = max(raw_t, last_t)
            if t >= limit_ns:
                reached = True
                break
            if code == EXT_TRIGGER:
                out_triggers[2 * n_triggers] = t
                out_triggers[2 * n_triggers + 1] = (((word >> TRIGGER_ID_SHIFT) & TRIGGER_ID_MASK)
                                                    | ((word & 1) << _EDGE_SHIFT))
                n_triggers += 1
            else:
                x = (word >> X_SHIFT) & ADDRESS_MASK
                y = word & ADDRESS_MASK
                if x >= width or y >= height:
                    counters[_OUT_OF_RANGE] += 1
                    position += 1
                    continue
                out_events[2 * n_events] = (y << _Y_SHIFT) | (code << _P_SHIFT) | x
                out_events[2 * n_events + 1] = t
                n_events += 1
            counters[_BACKSTEPS] += raw_t < last_t
            last_t = t
        elif code == TIME_HIGH:
            value = word & TIME_HIGH_MASK
            wrapped = np.int64(high_known != 0 and (high & TIME_HIGH_MASK) - value > WRAP_DISTANCE)
            counters[_WRAPS] += wrapped
            high = (((high >> 28) + wrapped) << 28) | value
            high_known = 1
        elif code != OTHERS and code != CONTINUED:
            counters[_UNKNOWN] += 1
        position += 1
    state[_HIGH] = high
    state[_HIGH_KNOWN] = high_known
    state[_LAST_T] = last_t
    return n_events, n_triggers, position, reached


class Evt2Decoder(WordStreamDecoder):
    """Stateful EVT 2.0 decoder for one sensor stream (payloads must arrive in order)."""

    encoding = 'evt2'
    word_dtype = '<u4'
    address_limit = ADDRESS_LIMIT
    state_size = _STATE_SIZE
    unset_slots = (_LAST_T,)

    def _capacity(self, words):
        """Return (most events, most triggers) of ``words``: one per CD or trigger word."""
        triggers = int(np.count_nonzero((words >> CODE_SHIFT) == EXT_TRIGGER))
        return words.size - triggers, triggers

    def _run(self, words, time_base_ns, limit_ns, events, triggers):
        """Run the kernel over ``words``."""
        return _decode_evt2_kernel(words, self._state, self._counters, self.width, self.height,
                                   time_base_ns, limit_ns, events, triggers)


#: Largest TIME_HIGH step the encoder writes: a decoder sees a wrap exactly when one happened
#: (a step of WRAP_DISTANCE across the 28-bit wrap would read as a back step of as much).
HIGH_STRIDE = WRAP_DISTANCE - 1


@kernel
def _encode_evt2_kernel(x, y, p, t_us, state, out):
    """Write EVT 2.0 words for time-ordered events into ``out``; return the word count."""
    high = state[0]
    n_words = 0
    for i in range(t_us.size):
        target = t_us[i] >> TIME_LOW_BITS
        if target != high:
            current = max(high, 0)
            while target - current > HIGH_STRIDE:
                current += HIGH_STRIDE
                out[n_words] = (TIME_HIGH << CODE_SHIFT) | (current & TIME_HIGH_MASK)
                n_words += 1
            out[n_words] = (TIME_HIGH << CODE_SHIFT) | (target & TIME_HIGH_MASK)
            n_words += 1
            high = target
        out[n_words] = ((np.int64(p[i]) << CODE_SHIFT)
                        | ((t_us[i] & TIME_LOW_MASK) << TIME_LOW_SHIFT)
                        | (np.int64(x[i]) << X_SHIFT) | np.int64(y[i]))
        n_words += 1
    state[0] = high
    return n_words


class Evt2Encoder:
    """Stateful EVT 2.0 encoder: a TIME_HIGH whenever time bits 33..6 change, a word per event."""

    encoding = 'evt2'

    def __init__(self, width, height):
        """Encode for a ``width`` x ``height`` sensor; events outside it raise ValueError."""
        self.width, self.height = check_geometry(width, height, ADDRESS_LIMIT, ADDRESS_LIMIT)
        self._state = np.zeros(2, dtype=np.int64)
        self.reset()

    def reset(self):
        """Start a new stream: the next output begins with a TIME_HIGH."""
        self._state[:] = (-1, 0)

    def encode(self, events):
        """Return the EVT 2.0 bytes of time-ordered ``events`` (times floored to microseconds)."""
        events = check_encodable(events, self.width, self.height)
        if events.size == 0:
            return np.zeros(0, dtype=np.uint8)
        t_us = events['t'] // NS_PER_US
        if t_us[0] < self._state[1]:
            message = (f'events must continue the stream in time order: t={events["t"][0]} ns '
                       f'precedes the last encoded microsecond {self._state[1]}')
            raise ValueError(message)
        walked = int(t_us[-1] >> TIME_LOW_BITS) - max(int(self._state[0]), 0)
        out = np.empty(2 * events.size + walked // HIGH_STRIDE + 1, dtype='<u4')
        n_words = _encode_evt2_kernel(events['x'], events['y'], events['p'], t_us, self._state,
                                      out)
        self._state[1] = t_us[-1]
        return out[:n_words].view(np.uint8)
