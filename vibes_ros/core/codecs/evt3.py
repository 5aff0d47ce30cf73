"""Prophesee EVT 3.0 decoder and encoder (the ``evt3`` encoding of event_camera_msgs).

The decoder follows event_camera_codecs: a TIME_HIGH more than
:data:`~vibes_ros.core.codecs.evt3_words.WRAP_TOLERANCE` below the last one is a wrap of the
24-bit microsecond clock, and nothing is delivered before a TIME_HIGH and then a TIME_LOW were
seen. It also keeps time monotonic (TIME_LOW back-steps are held at the last delivered time),
needs a row before CD events, and counts every drop in :class:`DecoderStats` instead of raising.
State carries across payloads, including an odd trailing byte. Large payloads are split into
pieces decoded on several threads and merged into exactly what one pass would give.

The encoder writes what sensors write: TIME_HIGH and TIME_LOW when they change, ADDR_Y when the
row changes, ADDR_X per event, and VECT_BASE_X with VECT_12/VECT_8 masks for runs of
same-time, same-row, same-polarity events where that takes fewer words.
"""

from concurrent.futures import ThreadPoolExecutor
import functools
import operator
import os
import typing

import numpy as np

from vibes_ros.core.codecs import evt3_words as words
from vibes_ros.core.codecs.base import (
    check_geometry, DecodeResult, ENCODABLE, event_vector, FIELD_MASK_16, FIELD_MASK_8,
    first_unencodable, HEAD_P_SHIFT, HEAD_Y_SHIFT, new_stat_counters, packed_events,
    raise_unencodable, StreamDecoder, stat_index, as_payload, unencodable_reason)
from vibes_ros.core.events import EVENT_DTYPE, NS_PER_US, TRIGGER_DTYPE
from vibes_ros.core.numba_config import kernel

INT64_MAX = np.iinfo(np.int64).max

#: Payloads from this size on are decoded in pieces on several threads (live ~1 ms packets
#: stay on one); a piece is at least half of it.
PARALLEL_MIN_BYTES = 512 * 1024
#: Most threads a decoder uses unless told otherwise.
DEFAULT_MAX_THREADS = 4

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
            # Rows of single events (ADDR_Y, ADDR_X, ...) share one time: with the checks above
            # made once, decode them in a tight loop. Each word gives at most one event.
            run_end = min(n_words, position + events_capacity + 1 - n_events)
            while position < run_end:
                word = np.int64(data[np.uint64(position)])
                code = word >> words.CODE_SHIFT
                value = word & words.TIME_WORD_MASK
                if code == words.ADDR_X:
                    x = value & _ADDRESS_MASK
                    slot = np.uint64(2 * n_events)
                    out_events[slot] = row_bits | ((value >> _POLARITY_SHIFT) << _P_SHIFT) | x
                    out_events[slot + np.uint64(1)] = t_out
                    if x >= x_limit:
                        out_of_range += 1
                    else:
                        n_events += 1
                        backsteps += stepped_back
                elif code == words.ADDR_Y:
                    row = value & _ADDRESS_MASK
                    row_bits = row << _Y_SHIFT
                    x_limit = width if row < height else 0
                else:
                    break
                position += 1
            continue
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


@kernel
def _state_at_kernel(data, start, state):
    """Turn ``state`` (the state before word 0) into the state before word ``start``.

    Scan back from ``start`` for the last TIME_HIGH, TIME_LOW, ADDR_Y and VECT_BASE_X (plus the
    vector words after it); what is not found keeps its value from ``state``. The wrap count
    and the last delivered time cannot be found backwards and are left as they were.
    """
    flags = state[_FLAGS]
    high = low = row = base = -1
    high_at = low_at = -1
    spans = 0
    position = start - 1
    while position >= 0 and (high < 0 or low < 0 or row < 0):
        word = np.int64(data[position])
        code = word >> words.CODE_SHIFT
        value = word & words.TIME_WORD_MASK
        if code == words.TIME_HIGH and high < 0:
            high, high_at = value, position
        elif code == words.TIME_LOW and low < 0:
            low, low_at = value, position
        elif code == words.ADDR_Y and row < 0:
            row = value & _ADDRESS_MASK
        elif code == words.VECT_BASE_X and base < 0:
            base = value
        elif (code == words.VECT_12 or code == words.VECT_8) and base < 0:
            spans += words.VECT_12_WIDTH if code == words.VECT_12 else words.VECT_8_WIDTH
        position -= 1
    # Streams without vectors search back to word 0 for a base: a branch-free sum keeps it fast.
    while base < 0 and position >= 0:
        code = data[position] >> words.CODE_SHIFT
        if code == words.VECT_BASE_X:
            base = np.int64(data[position]) & words.TIME_WORD_MASK
        spans += ((code == words.VECT_12) * words.VECT_12_WIDTH
                  + (code == words.VECT_8) * words.VECT_8_WIDTH)
        position -= 1
    # The time is known once a TIME_LOW followed any TIME_HIGH: look before the last TIME_LOW.
    high_before_low = (flags & _SEEN_HIGH) != 0 or 0 <= high_at < low_at
    position = low_at - 1
    while not high_before_low and position >= 0:
        high_before_low = data[position] >> words.CODE_SHIFT == words.TIME_HIGH
        position -= 1
    clock = state[_CLOCK]
    if high >= 0:
        clock = (clock & ~(words.TIME_WORD_MASK << words.TIME_WORD_BITS)) | (
            high << words.TIME_WORD_BITS)
        flags |= _SEEN_HIGH
    if low >= 0:
        clock = (clock & ~words.TIME_WORD_MASK) | low
        if high_before_low:
            flags |= _TIME_KNOWN
    state[_CLOCK] = clock
    if row >= 0:
        state[_ROW] = row
        flags |= _ROW_KNOWN
    if base >= 0:
        state[_BASE_X] = (base & _ADDRESS_MASK) + spans
        state[_POLARITY] = base >> _POLARITY_SHIFT
        flags |= _BASE_KNOWN
    else:
        state[_BASE_X] += spans
    state[_FLAGS] = flags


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


def _positive_int(name, value):
    """Return ``value`` as an int; raise ValueError unless it is a positive integer."""
    try:
        number = operator.index(value)
    except TypeError:
        number = None
    if number is None or number < 1:
        message = f'{name} must be a positive integer, got {value!r}'
        raise ValueError(message)
    return number


def _piece_bounds(n_words, n_pieces):
    """Return the first word of each of ``n_pieces`` near-equal pieces, then ``n_words``."""
    return [n_words * index // n_pieces for index in range(n_pieces + 1)]


def _kept(events):
    """Return ``events`` (a view of a decode buffer), copied when it fills under half of it."""
    return _copied(events) if 2 * events.size < events.base.size else events


def _joined_events(parts):
    """Return the event arrays ``parts`` joined, in the first one's buffer when they fill it.

    Joined results that would fill under half of that buffer are copied out, as :func:`_kept`
    does for one pass.
    """
    total = sum(part.size for part in parts)
    buffer = parts[0].base
    if buffer is None or not total <= buffer.size <= 2 * total:
        return np.concatenate([_as_words64(part) for part in parts]).view(EVENT_DTYPE)
    flat = _as_words64(buffer)
    end = parts[0].size
    for part in parts[1:]:
        flat[2 * end:2 * (end + part.size)] = _as_words64(part)
        end += part.size
    return buffer[:total]


@functools.lru_cache(maxsize=None)
def _thread_pool(workers):
    """Return the process's pool of ``workers`` decoding threads (made on first use)."""
    return ThreadPoolExecutor(workers, thread_name_prefix='evt3-decode')


class _Run(typing.NamedTuple):
    """What one kernel pass over a run of words gave, from its entry state on."""

    entry: np.ndarray
    state: np.ndarray
    counters: np.ndarray
    events: np.ndarray
    triggers: np.ndarray
    reached: bool


def _decode_run(data, entry, width, height, time_base_ns, limit_ns, events):
    """Decode all of ``data`` (words) from state ``entry`` into ``events``, grown when full."""
    state = entry.copy()
    counters = new_stat_counters()
    triggers = np.empty(4, dtype=TRIGGER_DTYPE)
    n_events = n_triggers = position = 0
    while True:
        n_events, n_triggers, position, status = _decode_evt3_kernel(
            data, position, state, counters, width, height, time_base_ns, limit_ns,
            _as_words64(events), _as_words64(triggers), n_events, n_triggers)
        if status == _EVENTS_FULL:
            events = _grown(events, n_events, words.VECT_12_WIDTH)
        elif status == _TRIGGERS_FULL:
            triggers = _grown(triggers, n_triggers, 1)
        else:
            break
    counters[_EVENTS] = n_events
    counters[_TRIGGERS] = n_triggers
    return _Run(entry, state, counters, events[:n_events], triggers[:n_triggers],
                status == _LIMIT_REACHED), position


class Evt3Decoder(StreamDecoder):
    """Stateful EVT 3.0 decoder for one sensor stream (payloads must arrive in order)."""

    encoding = 'evt3'

    def __init__(self, width, height, threads=None, parallel_min_bytes=PARALLEL_MIN_BYTES):
        """Decode for a ``width`` x ``height`` sensor; events outside it are dropped, counted.

        :meth:`decode` splits payloads of ``parallel_min_bytes`` or more over up to ``threads``
        threads (None: the CPU count, at most :data:`DEFAULT_MAX_THREADS`; 1: never).
        """
        self.width, self.height = check_geometry(width, height, words.ADDRESS_LIMIT,
                                                 words.ADDRESS_LIMIT)
        self.threads = (min(os.cpu_count() or 1, DEFAULT_MAX_THREADS) if threads is None
                        else _positive_int('threads', threads))
        self.parallel_min_bytes = _positive_int('parallel_min_bytes', parallel_min_bytes)
        self._state = np.zeros(_STATE_SIZE, dtype=np.int64)
        self._counters = new_stat_counters()
        # Output buffers of the later pieces, kept so their memory is not mapped afresh per call.
        self._piece_buffers = {}
        self.reset()

    def reset(self):
        """Forget all stream state and counters, as if newly built."""
        self._state[:] = 0
        self._state[_LAST_T] = -1
        self._state[_CARRY] = -1
        self._counters[:] = 0
        self._words_decoded = 0

    def _expected_events(self, n_words):
        """Return an output size for ``n_words``: the stream's events per word so far, plus slack.

        The kernel stops when the output is full and the wrapper grows it, so a low guess costs
        a copy, not events.
        """
        if self._words_decoded < max(n_words, 1):
            return n_words + words.VECT_12_WIDTH
        per_word = int(self._counters[_EVENTS]) / self._words_decoded
        return int(n_words * per_word * 1.25) + 4 * words.VECT_12_WIDTH

    def _piece_count(self, n_bytes):
        """Return how many pieces to decode ``n_bytes`` of payload in (1: in one pass)."""
        if self.threads == 1 or n_bytes < self.parallel_min_bytes:
            return 1
        return max(min(self.threads, n_bytes // max(self.parallel_min_bytes // 2, 2)), 1)

    def _decode(self, payload, time_base_ns, t_limit_ns):
        """Run the kernel over ``payload`` (after any carried byte) until done or at the limit."""
        data = as_payload(payload)
        time_base_ns = int(time_base_ns)
        carried = int(self._state[_CARRY]) >= 0 and data.size > 0
        if carried:
            data = np.concatenate((self._state[_CARRY:_CARRY + 1].astype(np.uint8), data))
        limit_ns = INT64_MAX if t_limit_ns is None else min(t_limit_ns - time_base_ns, INT64_MAX)
        word_data = data[:data.size - data.size % 2].view('<u2')
        n_pieces = 1 if t_limit_ns is not None else self._piece_count(data.size)
        if n_pieces > 1:
            events, triggers = self._decode_in_pieces(word_data, time_base_ns, n_pieces)
            reached, position = False, word_data.size
        else:
            run, position = _decode_run(
                word_data, self._state, self.width, self.height, time_base_ns, limit_ns,
                np.empty(self._expected_events(word_data.size), dtype=EVENT_DTYPE))
            self._state[:] = run.state
            self._counters += run.counters
            # A result that fills under half of its buffer is copied, so kept results stay small.
            events = _kept(run.events)
            triggers = _copied(run.triggers)
            reached = run.reached
        self._words_decoded += position
        result = DecodeResult(events, triggers)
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

    def _decode_in_pieces(self, word_data, time_base_ns, n_pieces):
        """Decode ``word_data`` as ``n_pieces`` concurrent runs, merged as one pass would give.

        Each piece after the first starts from the state a backward scan finds, with nothing
        delivered yet and this payload's starting wrap count; the merge then adds the wraps of
        the pieces before it and re-decodes the start of any piece that the time held from
        earlier pieces would have clamped.
        """
        bounds = _piece_bounds(word_data.size, n_pieces)
        capacity = self._expected_events(bounds[1])
        entry = self._state.copy()
        pool = _thread_pool(self.threads - 1)
        later = [pool.submit(self._decode_piece, word_data, bounds[index], bounds[index + 1],
                             entry, time_base_ns, self._piece_buffer(index, capacity))
                 for index in range(1, n_pieces)]
        # The first piece decodes into a buffer sized for all, so the others are appended.
        runs = [_decode_run(word_data[:bounds[1]], entry, self.width, self.height, time_base_ns,
                            INT64_MAX, np.empty(self._expected_events(word_data.size),
                                                dtype=EVENT_DTYPE))[0]]
        runs.extend(future.result() for future in later)
        for index, run in enumerate(runs[1:], 1):
            self._piece_buffers[index] = run.events.base
        event_parts, trigger_parts = [], []
        wraps = 0
        last_t = int(entry[_LAST_T])
        for index, run in enumerate(runs):
            shift_ns = (wraps << words.CLOCK_BITS) * NS_PER_US
            held_ns = last_t - shift_ns
            events, triggers = [run.events], [run.triggers]
            counters, state = run.counters, run.state
            if index and held_ns >= 0:
                alone, held = self._restarts(
                    run.entry, word_data[bounds[index]:bounds[index + 1]], held_ns, time_base_ns)
                # Up to where the held time stops mattering, the held run replaces the start.
                events = [held.events, run.events[alone.events.size:]]
                triggers = [held.triggers, run.triggers[alone.triggers.size:]]
                counters = counters - alone.counters + held.counters
                if not held.reached:
                    state = held.state
            if shift_ns:
                for part in events + triggers:
                    part['t'] += shift_ns
            event_parts.extend(events)
            trigger_parts.extend(triggers)
            if state[_LAST_T] >= 0:
                last_t = int(state[_LAST_T]) + shift_ns
            self._counters += counters
            self._state[:_CARRY] = state[:_CARRY]
            self._state[_CLOCK] += wraps << words.CLOCK_BITS
            wraps += int(counters[_WRAPS])
        self._state[_LAST_T] = last_t
        triggers = np.concatenate([_as_words64(part) for part in trigger_parts])
        return _joined_events(event_parts), triggers.view(TRIGGER_DTYPE)

    def _piece_buffer(self, index, capacity):
        """Return the kept output buffer of piece ``index``, replaced if under ``capacity``."""
        buffer = self._piece_buffers.get(index)
        if buffer is None or buffer.size < capacity:
            buffer = np.empty(capacity, dtype=EVENT_DTYPE)
        return buffer

    def _decode_piece(self, word_data, first, end, entry, time_base_ns, events):
        """Decode words ``first`` to ``end``, starting from the state found before ``first``."""
        entry = entry.copy()
        _state_at_kernel(word_data, first, entry)
        entry[_LAST_T] = -1
        return _decode_run(word_data[first:end], entry, self.width, self.height, time_base_ns,
                           INT64_MAX, events)[0]

    def _restarts(self, entry, piece_words, held_ns, time_base_ns):
        """Re-decode a piece up to its first event after ``held_ns``: alone, then held there.

        Return both runs. Beyond that event the piece decodes the same either way, so the held
        run (what one pass gives) can replace the piece's own start.
        """
        held_entry = entry.copy()
        held_entry[_LAST_T] = held_ns
        return tuple(_decode_run(piece_words, start, self.width, self.height, time_base_ns,
                                 held_ns + 1, np.empty(4 * words.VECT_12_WIDTH, EVENT_DTYPE))[0]
                     for start in (entry, held_entry))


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


# Bits of the first packed word that a run of vector events shares: row and polarity.
_RUN_KEY_MASK = (FIELD_MASK_16 << HEAD_Y_SHIFT) | (FIELD_MASK_8 << HEAD_P_SHIFT)


@kernel
def _encode_evt3_kernel(packed, state, out, width, height):
    """Write the EVT 3.0 words of events into ``out``; return (count, -1, ENCODABLE).

    ``packed`` is :func:`~vibes_ros.core.codecs.base.packed_events`' view. Each event is
    checked as it is read (one pass over memory); at the first that cannot be encoded, return
    (count so far, its index, the reason): ``out`` and ``state`` then hold a partial stream.
    ``out`` has room for four words per event and the TIME_HIGH walk up to the last event.
    """
    high = state[_ENC_HIGH]
    low = state[_ENC_LOW]
    row = state[_ENC_ROW]
    n_words = 0
    n = packed.size // 2
    last_high = (packed[2 * n - 1] // NS_PER_US) >> words.TIME_WORD_BITS if n else 0
    previous_t = 0
    i = 0
    while i < n:
        head = packed[np.uint64(2 * i)]
        t_ns = packed[np.uint64(2 * i + 1)]
        x = head & FIELD_MASK_16
        y = (head >> HEAD_Y_SHIFT) & FIELD_MASK_16
        # unencodable_reason's four checks as one branch, never taken on a valid stream: 5 %
        # faster than calling it per event; it names the reason once one fails.
        if (x >= width) | (y >= height) | (((head >> HEAD_P_SHIFT) & FIELD_MASK_8) > 1) | (
                t_ns < previous_t):
            return n_words, i, unencodable_reason(head, t_ns, previous_t, i, width, height)
        previous_t = t_ns
        # Unsigned division by a constant is a multiply (times are >= 0 once checked).
        t = np.int64(np.uint64(t_ns) // np.uint64(NS_PER_US))
        target_high = t >> words.TIME_WORD_BITS
        if target_high != high:
            if target_high > last_high:
                # A later event lies earlier: ``out`` has no room to walk here.
                index, reason = first_unencodable(packed, width, height)
                return n_words, index, reason
            # A decoder starts from TIME_HIGH 0: walk up in strides so every wrap is visible.
            current = max(high, 0)
            while target_high - current > HIGH_STRIDE:
                current += HIGH_STRIDE
                out[n_words] = _word(words.TIME_HIGH, current & words.TIME_WORD_MASK)
                n_words += 1
            out[n_words] = _word(words.TIME_HIGH, target_high & words.TIME_WORD_MASK)
            n_words += 1
            high = target_high
        # TIME_LOW and ADDR_Y change about as often as not: write them always, keep them if new.
        target_low = t & words.TIME_WORD_MASK
        out[np.uint64(n_words)] = _word(words.TIME_LOW, target_low)
        n_words += target_low != low
        low = target_low
        out[np.uint64(n_words)] = _word(words.ADDR_Y, y)
        n_words += y != row
        row = y
        # Find the run of same-time, same-row, same-polarity events in rising, unbroken windows.
        key = head & _RUN_KEY_MASK
        end_ns = (t + 1) * NS_PER_US
        polarity_bits = ((head >> HEAD_P_SHIFT) & 1) << _POLARITY_SHIFT
        # Only runs of three or more events take vectors. Two events widen the run to at most
        # three windows, so a third lies before x + 36: a branch-free test most events fail.
        may_run = False
        if i + 2 < n:
            third = packed[np.uint64(2 * i + 4)]
            column = third & FIELD_MASK_16
            may_run = ((((third & _RUN_KEY_MASK) == key) & (packed[np.uint64(2 * i + 5)] < end_ns))
                       & ((column > x) & (column < x + 3 * words.VECT_12_WIDTH)))
        if not may_run:
            out[np.uint64(n_words)] = _word(words.ADDR_X, polarity_bits | x)
            n_words += 1
            i += 1
            continue
        column_limit = x + 2 * words.VECT_12_WIDTH
        window_end = x + words.VECT_12_WIDTH
        windows = 1
        last_x = x
        run_t = t_ns
        j = i + 1
        while j < n:
            other = packed[np.uint64(2 * j)]
            other_t = packed[np.uint64(2 * j + 1)]
            column = other & FIELD_MASK_16
            # Events the checks would refuse end the run, to be refused as the next head.
            if ((other & _RUN_KEY_MASK) != key or other_t >= end_ns or column <= last_x
                    or column >= column_limit or column >= width or other_t < run_t):
                break
            run_t = other_t
            if column >= window_end:
                windows += 1
                window_end += words.VECT_12_WIDTH
                column_limit = window_end + words.VECT_12_WIDTH
            last_x = column
            j += 1
        if j - i <= windows + 1:
            out[np.uint64(n_words)] = _word(words.ADDR_X, polarity_bits | x)
            n_words += 1
            i += 1
            continue
        previous_t = run_t
        out[np.uint64(n_words)] = _word(words.VECT_BASE_X, polarity_bits | x)
        n_words += 1
        vector_base = x
        while i < j:
            mask = 0
            while i < j and (packed[np.uint64(2 * i)] & FIELD_MASK_16) < vector_base + \
                    words.VECT_12_WIDTH:
                mask |= 1 << ((packed[np.uint64(2 * i)] & FIELD_MASK_16) - vector_base)
                i += 1
            if i == j and mask < (1 << words.VECT_8_WIDTH):
                out[np.uint64(n_words)] = _word(words.VECT_8, mask)
            else:
                out[np.uint64(n_words)] = _word(words.VECT_12, mask)
            n_words += 1
            vector_base += words.VECT_12_WIDTH
    state[_ENC_HIGH] = high
    state[_ENC_LOW] = low
    state[_ENC_ROW] = row
    return n_words, -1, ENCODABLE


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
        events = event_vector(events)
        if events.size == 0:
            return np.zeros(0, dtype=np.uint8)
        first_ns = int(events['t'][0])
        first_us, end_us = first_ns // NS_PER_US, int(events['t'][-1]) // NS_PER_US
        last_us = int(self._state[_ENC_LAST_US])
        # A negative first time is the kernel's to name.
        if first_ns >= 0 and first_us < last_us:
            message = (f'events must continue the stream in time order: t={first_ns} ns '
                       f'precedes the last encoded microsecond {last_us}')
            raise ValueError(message)
        # Room for four words per event plus the TIME_HIGH walk up to the last event's time.
        walked = max((end_us >> words.TIME_WORD_BITS) - max(int(self._state[_ENC_HIGH]), 0), 0)
        out = np.empty(4 * events.size + walked // HIGH_STRIDE + 2, dtype='<u2')
        entry = self._state.copy()
        n_words, index, reason = _encode_evt3_kernel(packed_events(events), self._state, out,
                                                     self.width, self.height)
        if index >= 0:
            self._state[:] = entry
            raise_unencodable(events, index, reason, self.width, self.height)
        self._state[_ENC_LAST_US] = end_us
        return out[:n_words].view(np.uint8)
