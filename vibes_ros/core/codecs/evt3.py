"""Prophesee EVT 3.0 decoder and encoder (the ``evt3`` encoding of event_camera_msgs).

The decoder follows event_camera_codecs: a TIME_HIGH more than
:data:`~vibes_ros.core.codecs.evt3_words.WRAP_TOLERANCE` below the last one is a wrap of the
24-bit microsecond clock, and nothing is delivered before a TIME_HIGH and then a TIME_LOW were
seen. It also keeps time monotonic (TIME_LOW back-steps are held at the last delivered time),
needs a row before CD events, and counts every drop in :class:`DecoderStats` instead of raising.
State carries across payloads, including an odd trailing byte.

The encoder writes what sensors write: TIME_HIGH and TIME_LOW when they change, ADDR_Y when the
row changes, ADDR_X per event, and VECT_BASE_X with VECT_12/VECT_8 masks for runs of
same-time, same-row, same-polarity events where that takes fewer words.
"""

import numpy as np

from vibes_ros.core.codecs import evt3_words as words
from vibes_ros.core.codecs.base import (
    DecodeResult, as_payload, check_encodable, check_geometry, new_stat_counters, stat_index,
    stats_from_counters)
from vibes_ros.core.events import EVENT_DTYPE, NS_PER_US, TRIGGER_DTYPE
from vibes_ros.core.numba_config import kernel

INT64_MAX = np.iinfo(np.int64).max

# Decoder state slots (one int64 array, updated in place by the kernel).
_CLOCK = 0       # sensor time in us: (wraps << 24) | (TIME_HIGH << words.CODE_SHIFT) | TIME_LOW
_ROW = 1         # last ADDR_Y
_BASE_X = 2      # next column of a vector word
_POLARITY = 3    # polarity of vector words
_FLAGS = 4       # what is known so far: _SEEN_HIGH, _TIME_KNOWN, _ROW_KNOWN, _BASE_KNOWN
_LAST_T = 5      # last delivered sensor time in ns (-1 before the first event)
_CARRY = 6       # odd byte left over from the last payload (-1 for none)
_STATE_SIZE = 7

_SEEN_HIGH = 1
_TIME_KNOWN = 2
_ROW_KNOWN = 4
_BASE_KNOWN = 8
_CD_READY = _TIME_KNOWN | _ROW_KNOWN
_VECTOR_READY = _CD_READY | _BASE_KNOWN

# Why the kernel returned.
_DONE = 0
_LIMIT_REACHED = 1
_EVENTS_FULL = 2
_TRIGGERS_FULL = 3

_EVENTS = stat_index('events')
_TRIGGERS = stat_index('triggers')
_OUT_OF_RANGE = stat_index('out_of_range')
_SKIPPED = stat_index('skipped_before_time')
_UNKNOWN = stat_index('unknown_words')
_TRUNCATED = stat_index('truncated_bytes')
_BACKSTEPS = stat_index('backsteps')
_WRAPS = stat_index('wraps')

# Bit positions of the fields in the first int64 word of EVENT_DTYPE and TRIGGER_DTYPE.
_Y_SHIFT = 8 * EVENT_DTYPE.fields['y'][1]
_P_SHIFT = 8 * EVENT_DTYPE.fields['p'][1]
_EDGE_SHIFT = 8 * (TRIGGER_DTYPE.fields['p'][1] - TRIGGER_DTYPE.fields['id'][1])
_ADDRESS_MASK = words.ADDRESS_LIMIT - 1
_POLARITY_SHIFT = words.ADDRESS_BITS


@kernel
def _decode_evt3_kernel(data, position, state, counters, width, height, time_base_ns,
                        limit_ns, out_events, out_triggers, n_events, n_triggers):
    """Decode ``data`` (words) from ``position``; stop early at the limit or when full.

    Return (n_events, n_triggers, next position, status). Events are packed straight into
    flat int64 views of EVENT_DTYPE / TRIGGER_DTYPE arrays, two words per record.
    """
    clock = state[_CLOCK]
    row = state[_ROW]
    base_x = state[_BASE_X]
    polarity = state[_POLARITY]
    flags = state[_FLAGS]
    last_t = state[_LAST_T]
    # What events share until the next time or row word, worked out once per such word.
    t_now, t_out, stepped_back = _clamped_time(clock, last_t, time_base_ns)
    row_bits = row << _Y_SHIFT
    # Columns kept in this row: none when the row lies outside the sensor.
    x_limit = width if row < height else 0
    # Counters live in locals so stores to the outputs cannot force reloads.
    out_of_range = 0
    skipped = 0
    unknown = 0
    backsteps = 0
    wraps = 0
    events_capacity = out_events.size // 2 - words.VECT_12_WIDTH
    status = _DONE
    n_words = data.size
    while position < n_words:
        # Unsigned indices spare Numba's negative-index fix-up on every access.
        word = np.int64(data[np.uint64(position)])
        code = word >> words.CODE_SHIFT
        value = word & words.TIME_WORD_MASK
        # Sensors write TIME_HIGH, TIME_LOW, ADDR_Y, ADDR_X in that order: each of these blocks
        # hands the next word straight to the next block, saving a hard-to-predict dispatch.
        if code == words.TIME_HIGH:
            wrapped = ((clock >> words.TIME_WORD_BITS) & words.TIME_WORD_MASK) - value > \
                words.WRAP_TOLERANCE
            wraps += wrapped
            clock = ((((clock >> words.CLOCK_BITS) + wrapped) << words.CLOCK_BITS)
                     | (value << words.TIME_WORD_BITS) | (clock & words.TIME_WORD_MASK))
            flags |= _SEEN_HIGH
            t_now, t_out, stepped_back = _clamped_time(clock, last_t, time_base_ns)
            position += 1
            if position == n_words or data[np.uint64(position)] >> words.CODE_SHIFT != \
                    words.TIME_LOW:
                continue
            code = words.TIME_LOW
            value = np.int64(data[np.uint64(position)]) & words.TIME_WORD_MASK
        if code == words.TIME_LOW:
            clock = (clock & ~words.TIME_WORD_MASK) | value
            if flags & _SEEN_HIGH:
                flags |= _TIME_KNOWN
            t_now, t_out, stepped_back = _clamped_time(clock, last_t, time_base_ns)
            position += 1
            if position == n_words or data[np.uint64(position)] >> words.CODE_SHIFT != \
                    words.ADDR_Y:
                continue
            code = words.ADDR_Y
            value = np.int64(data[np.uint64(position)]) & words.TIME_WORD_MASK
        if code == words.ADDR_Y:
            row = value & _ADDRESS_MASK
            row_bits = row << _Y_SHIFT
            x_limit = width if row < height else 0
            flags |= _ROW_KNOWN
            position += 1
            if position == n_words or data[np.uint64(position)] >> words.CODE_SHIFT != \
                    words.ADDR_X:
                continue
            code = words.ADDR_X
            value = np.int64(data[np.uint64(position)]) & words.TIME_WORD_MASK
        if code == words.ADDR_X:
            if (flags & _CD_READY) != _CD_READY:
                skipped += 1
                position += 1
                continue
            if t_now >= limit_ns:
                status = _LIMIT_REACHED
                break
            if n_events > events_capacity:
                status = _EVENTS_FULL
                break
            last_t = t_now
            x = value & _ADDRESS_MASK
            slot = np.uint64(2 * n_events)
            out_events[slot] = row_bits | ((value >> _POLARITY_SHIFT) << _P_SHIFT) | x
            out_events[slot + np.uint64(1)] = t_out
            # Drops and back-steps are rare: branches on them are predicted and cost least.
            if x >= x_limit:
                out_of_range += 1
                position += 1
                continue
            n_events += 1
            if stepped_back:
                backsteps += 1
        elif code == words.VECT_12 or code == words.VECT_8:
            span = words.VECT_12_WIDTH if code == words.VECT_12 else words.VECT_8_WIDTH
            if (flags & _VECTOR_READY) != _VECTOR_READY:
                skipped += 1
                base_x += span
                position += 1
                continue
            if t_now >= limit_ns:
                status = _LIMIT_REACHED
                break
            if n_events > events_capacity:
                status = _EVENTS_FULL
                break
            last_t = t_now
            mask = value & ((1 << span) - 1)
            packed = row_bits | (polarity << _P_SHIFT)
            first = n_events
            for bit in range(words.VECT_12_WIDTH):
                # Write every slot, advance over kept events only: no branch per bit.
                column = base_x + bit
                fired = (mask >> bit) & 1
                slot = np.uint64(2 * n_events)
                out_events[slot] = packed | column
                out_events[slot + np.uint64(1)] = t_out
                kept = fired & (column < x_limit)
                out_of_range += fired - kept
                n_events += kept
            base_x += span
            backsteps += (n_events - first) * stepped_back
        elif code == words.VECT_BASE_X:
            base_x = value & _ADDRESS_MASK
            polarity = value >> _POLARITY_SHIFT
            flags |= _BASE_KNOWN
        elif code == words.EXT_TRIGGER:
            if (flags & _TIME_KNOWN) == 0:
                skipped += 1
                position += 1
                continue
            if t_now >= limit_ns:
                status = _LIMIT_REACHED
                break
            if 2 * n_triggers >= out_triggers.size:
                status = _TRIGGERS_FULL
                break
            last_t = t_now
            out_triggers[2 * n_triggers] = t_out
            out_triggers[2 * n_triggers + 1] = (value >> 8) | ((value & 1) << _EDGE_SHIFT)
            n_triggers += 1
            backsteps += stepped_back
        elif _is_skipped_code(code):
            # Monitoring words come in runs of OTHERS and CONTINUED words: skip the run at once.
            while (position + 1 < n_words
                   and _is_skipped_code(data[np.uint64(position + 1)] >> words.CODE_SHIFT)):
                position += 1
        else:
            unknown += 1
        position += 1
    state[_CLOCK] = clock
    state[_ROW] = row
    state[_BASE_X] = base_x
    state[_POLARITY] = polarity
    state[_FLAGS] = flags
    state[_LAST_T] = last_t
    counters[_OUT_OF_RANGE] += out_of_range
    counters[_SKIPPED] += skipped
    counters[_UNKNOWN] += unknown
    counters[_BACKSTEPS] += backsteps
    counters[_WRAPS] += wraps
    return n_events, n_triggers, position, status


@kernel
def _clamped_time(clock, last_t, time_base_ns):
    """Return (sensor time in ns events at ``clock`` get, it plus the base, whether it was held).

    Delivered times never step back: a time below ``last_t`` is held there.
    """
    time_ns = clock * NS_PER_US
    t_now = max(time_ns, last_t)
    return t_now, t_now + time_base_ns, last_t > time_ns


@kernel
def _is_skipped_code(code):
    """Return whether words of ``code`` carry nothing a decoder uses (OTHERS, CONTINUED)."""
    return code == words.OTHERS or code == words.CONTINUED_4 or code == words.CONTINUED_12


def _as_words64(array):
    """View a 16-byte event or trigger array as the flat int64 words the kernel packs into."""
    return array.view(np.int64)


def _grown(array, used, needed):
    """Return a larger copy of ``array`` keeping its first ``used`` entries."""
    bigger = np.empty(max(2 * array.size, used + needed), dtype=array.dtype)
    _as_words64(bigger)[:2 * used] = _as_words64(array)[:2 * used]
    return bigger


def _copied(array):
    """Return a copy of a 16-byte event or trigger array (numpy copies padded records slowly)."""
    return _as_words64(array).copy().view(array.dtype).reshape(array.size)


class Evt3Decoder:
    """Stateful EVT 3.0 decoder for one sensor stream (payloads must arrive in order)."""

    encoding = 'evt3'

    def __init__(self, width, height):
        """Decode for a ``width`` x ``height`` sensor; events outside it are dropped, counted."""
        self.width, self.height = check_geometry(width, height, words.ADDRESS_LIMIT,
                                                 words.ADDRESS_LIMIT)
        self._state = np.zeros(_STATE_SIZE, dtype=np.int64)
        self._counters = new_stat_counters()
        self.reset()

    def reset(self):
        """Forget all stream state and counters, as if newly built."""
        self._state[:] = 0
        self._state[_LAST_T] = -1
        self._state[_CARRY] = -1
        self._counters[:] = 0
        self._words_decoded = 0

    @property
    def stats(self):
        """Return the stream's counters as a :class:`DecoderStats`."""
        return stats_from_counters(self._counters)

    def decode(self, payload, time_base_ns=0):
        """Decode all of ``payload``; times are ``time_base_ns`` + sensor time in ns."""
        result, _, _ = self._decode(payload, time_base_ns, None)
        return result

    def decode_until(self, payload, t_limit_ns, time_base_ns=0):
        """Decode ``payload`` up to the first event at or after ``t_limit_ns``.

        Return ``(result, reached, consumed_bytes)``: when ``reached``, the bytes from
        ``consumed_bytes`` on were not decoded and are passed to the next call.
        """
        return self._decode(payload, time_base_ns, int(t_limit_ns))

    def _expected_events(self, n_words):
        """Return an output size for ``n_words``: the stream's events per word so far, plus slack.

        The kernel stops when the output is full and the wrapper grows it, so a low guess costs
        a copy, not events.
        """
        if self._words_decoded < max(n_words, 1):
            return n_words + words.VECT_12_WIDTH
        per_word = int(self._counters[_EVENTS]) / self._words_decoded
        return int(n_words * per_word * 1.25) + 4 * words.VECT_12_WIDTH

    def _decode(self, payload, time_base_ns, t_limit_ns):
        """Run the kernel over ``payload`` (after any carried byte) until done or at the limit."""
        data = as_payload(payload)
        time_base_ns = int(time_base_ns)
        carried = int(self._state[_CARRY]) >= 0 and data.size > 0
        if carried:
            data = np.concatenate((self._state[_CARRY:_CARRY + 1].astype(np.uint8), data))
        limit_ns = INT64_MAX if t_limit_ns is None else min(t_limit_ns - time_base_ns, INT64_MAX)
        word_data = data[:data.size - data.size % 2].view('<u2')
        events = np.empty(self._expected_events(word_data.size), dtype=EVENT_DTYPE)
        triggers = np.empty(4, dtype=TRIGGER_DTYPE)
        n_events = n_triggers = position = 0
        while True:
            n_events, n_triggers, position, status = _decode_evt3_kernel(
                word_data, position, self._state, self._counters, self.width, self.height,
                time_base_ns, limit_ns, _as_words64(events), _as_words64(triggers), n_events,
                n_triggers)
            if status == _EVENTS_FULL:
                events = _grown(events, n_events, words.VECT_12_WIDTH)
            elif status == _TRIGGERS_FULL:
                triggers = _grown(triggers, n_triggers, 1)
            else:
                break
        self._counters[_EVENTS] += n_events
        self._counters[_TRIGGERS] += n_triggers
        self._words_decoded += position
        # A result that fills under half of its buffer is copied, so kept results stay small.
        events = _copied(events[:n_events]) if 2 * n_events < events.size else events[:n_events]
        result = DecodeResult(events, _copied(triggers[:n_triggers]))
        reached = status == _LIMIT_REACHED
        if reached:
            consumed = max(2 * position - int(carried), 0)
            if position > 0:
                self._state[_CARRY] = -1
            return result, True, consumed
        if data.size % 2:
            self._state[_CARRY] = data[-1]
            self._counters[_TRUNCATED] += 1
        elif data.size:
            self._state[_CARRY] = -1
        return result, False, data.size - int(carried)


# Encoder state slots.
_ENC_HIGH = 0    # full TIME_HIGH count (microseconds >> 12) last written, -1 before any
_ENC_LOW = 1     # TIME_LOW last written, -1 before any
_ENC_ROW = 2     # ADDR_Y last written, -1 before any
_ENC_LAST_US = 3  # time of the last encoded event in microseconds
_ENC_STATE_SIZE = 4

#: Largest TIME_HIGH step the encoder writes: a decoder sees a wrap exactly when one happened.
HIGH_STRIDE = 1 << (words.TIME_WORD_BITS - 1)


@kernel
def _word(code, value):
    """Return the EVT 3.0 word of type ``code`` carrying ``value``."""
    return (code << words.CODE_SHIFT) | value


@kernel
def _encode_evt3_kernel(x, y, p, t_us, state, out):
    """Write EVT 3.0 words for time-ordered events into ``out``; return the word count."""
    high = state[_ENC_HIGH]
    low = state[_ENC_LOW]
    row = state[_ENC_ROW]
    n_words = 0
    n = t_us.size
    i = 0
    while i < n:
        t = t_us[i]
        target_high = t >> words.TIME_WORD_BITS
        if target_high != high:
            # A decoder starts from TIME_HIGH 0: walk up in strides so every wrap is visible.
            current = max(high, 0)
            while target_high - current > HIGH_STRIDE:
                current += HIGH_STRIDE
                out[n_words] = _word(words.TIME_HIGH, current & words.TIME_WORD_MASK)
                n_words += 1
            out[n_words] = _word(words.TIME_HIGH, target_high & words.TIME_WORD_MASK)
            n_words += 1
            high = target_high
        target_low = t & words.TIME_WORD_MASK
        if target_low != low:
            out[n_words] = _word(words.TIME_LOW, target_low)
            n_words += 1
            low = target_low
        if y[i] != row:
            row = y[i]
            out[n_words] = _word(words.ADDR_Y, row)
            n_words += 1
        # Find the run of same-time, same-row, same-polarity events in rising, unbroken windows.
        base = np.int64(x[i])
        window_end = base + words.VECT_12_WIDTH
        windows = 1
        j = i + 1
        while (j < n and t_us[j] == t and y[j] == row and p[j] == p[i] and x[j] > x[j - 1]
               and x[j] < window_end + words.VECT_12_WIDTH):
            if x[j] >= window_end:
                windows += 1
                window_end += words.VECT_12_WIDTH
            j += 1
        if j - i <= windows + 1:
            out[n_words] = _word(words.ADDR_X, (np.int64(p[i]) << _POLARITY_SHIFT) | x[i])
            n_words += 1
            i += 1
            continue
        out[n_words] = _word(words.VECT_BASE_X, (np.int64(p[i]) << _POLARITY_SHIFT) | base)
        n_words += 1
        while i < j:
            mask = 0
            while i < j and x[i] < base + words.VECT_12_WIDTH:
                mask |= 1 << (x[i] - base)
                i += 1
            if i == j and mask < (1 << words.VECT_8_WIDTH):
                out[n_words] = _word(words.VECT_8, mask)
            else:
                out[n_words] = _word(words.VECT_12, mask)
            n_words += 1
            base += words.VECT_12_WIDTH
    state[_ENC_HIGH] = high
    state[_ENC_LOW] = low
    state[_ENC_ROW] = row
    return n_words


class Evt3Encoder:
    """Stateful EVT 3.0 encoder: consecutive calls continue one stream."""

    encoding = 'evt3'

    def __init__(self, width, height):
        """Encode for a ``width`` x ``height`` sensor; events outside it raise ValueError."""
        self.width, self.height = check_geometry(width, height, words.ADDRESS_LIMIT,
                                                 words.ADDRESS_LIMIT)
        self._state = np.zeros(_ENC_STATE_SIZE, dtype=np.int64)
        self.reset()

    def reset(self):
        """Start a new stream: the next output begins with TIME_HIGH, TIME_LOW and ADDR_Y."""
        self._state[:] = -1
        self._state[_ENC_LAST_US] = 0

    def encode(self, events):
        """Return the EVT 3.0 bytes of time-ordered ``events`` (times floored to microseconds).

        Sensor time starts at 0; a decoder that has seen the whole stream recovers every time,
        however many 24-bit wraps lie between events.
        """
        events = check_encodable(events, self.width, self.height)
        if events.size == 0:
            return np.zeros(0, dtype=np.uint8)
        t_us = events['t'] // NS_PER_US
        last_us = int(self._state[_ENC_LAST_US])
        if t_us[0] < last_us:
            message = (f'events must continue the stream in time order: t={events["t"][0]} ns '
                       f'precedes the last encoded microsecond {last_us}')
            raise ValueError(message)
        walked = int(t_us[-1] >> words.TIME_WORD_BITS) - max(int(self._state[_ENC_HIGH]), 0)
        out = np.empty(4 * events.size + walked // HIGH_STRIDE + 2, dtype='<u2')
        n_words = _encode_evt3_kernel(events['x'], events['y'], events['p'], t_us,
                                      self._state, out)
        self._state[_ENC_LAST_US] = t_us[-1]
        return out[:n_words].view(np.uint8)
