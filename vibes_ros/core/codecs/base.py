"""Types and checks shared by every codec: decode results, decoder counters, payload input."""

import dataclasses
import operator
import typing

import numpy as np

from vibes_ros.core.events import as_events, EVENT_DTYPE, TRIGGER_DTYPE
from vibes_ros.core.numba_config import kernel


class DecodeResult(typing.NamedTuple):
    """Events decoded from one payload: CD events and external triggers, both in time order."""

    events: np.ndarray
    triggers: np.ndarray


@dataclasses.dataclass
class DecoderStats:
    """Counters a decoder keeps over its stream; drops are counted here instead of raised."""

    #: CD events delivered.
    events: int = 0
    #: Trigger events delivered.
    triggers: int = 0
    #: CD events dropped because x >= width or y >= height.
    out_of_range: int = 0
    #: Event words dropped because the time (or the row, or the vector base) was not yet known.
    skipped_before_time: int = 0
    #: Words with a code the format does not define, skipped.
    unknown_words: int = 0
    #: Bytes that ended a payload mid-word (carried to the next payload, or dropped).
    truncated_bytes: int = 0
    #: Events whose time stepped back and was held at the last delivered time.
    backsteps: int = 0
    #: Sensor clock wraps seen (EVT 3.0: 24 bits, EVT 2.0: 34 bits, libcaer: 31 bits).
    wraps: int = 0
    #: Events the format itself marks invalid (libcaer's valid bit clear), dropped.
    invalid: int = 0


#: Field order of the counter arrays the kernels update in place.
STAT_FIELDS = tuple(field.name for field in dataclasses.fields(DecoderStats))


def new_stat_counters():
    """Return a zeroed counter array laid out as :data:`STAT_FIELDS`."""
    return np.zeros(len(STAT_FIELDS), dtype=np.int64)


def stats_from_counters(counters):
    """Return the :class:`DecoderStats` held in a counter array."""
    return DecoderStats(*(int(value) for value in counters))


def stat_index(name):
    """Return the position of counter ``name`` in the counter arrays."""
    return STAT_FIELDS.index(name)


#: Largest time base a decoder takes (ns, year 2116 after the epoch): it leaves 2^62 ns (146
#: years) of sensor time before event times overflow signed 64-bit nanoseconds.
MAX_TIME_BASE_NS = 1 << 62


def check_time_base(time_base_ns):
    """Return ``time_base_ns`` as an int; raise ValueError unless in 0..MAX_TIME_BASE_NS."""
    try:
        value = operator.index(time_base_ns)
    except TypeError:
        value = None
    if value is None or not 0 <= value <= MAX_TIME_BASE_NS:
        message = (f'time base must be an integer in 0..{MAX_TIME_BASE_NS} ns (event times are '
                   f'signed 64-bit nanoseconds), got {time_base_ns!r}')
        raise ValueError(message)
    return value


class StreamDecoder:
    """What every stateful decoder offers; a subclass implements ``_decode`` and ``reset``.

    ``_decode(payload, time_base_ns, t_limit_ns)`` returns ``(result, reached, consumed_bytes)``
    and ``t_limit_ns`` None means no limit. Subclasses keep their counters in ``_counters``.
    """

    @property
    def stats(self):
        """Return the stream's counters as a :class:`DecoderStats`."""
        return stats_from_counters(self._counters)

    def decode(self, payload, time_base_ns=0):
        """Decode all of ``payload``; event times are ``time_base_ns`` + sensor time in ns."""
        result, _, _ = self._decode(payload, check_time_base(time_base_ns), None)
        return result

    def decode_until(self, payload, t_limit_ns, time_base_ns=0):
        """Decode ``payload`` up to the first event at or after ``t_limit_ns``.

        Return ``(result, reached, consumed_bytes)``: when ``reached``, the bytes from
        ``consumed_bytes`` on were not decoded and are passed to the next call.
        """
        return self._decode(payload, check_time_base(time_base_ns), int(t_limit_ns))


def as_payload(payload):
    """Return ``payload`` (bytes, bytearray, memoryview or uint8 array) as a 1-D uint8 array."""
    if isinstance(payload, np.ndarray):
        if payload.dtype != np.uint8 or payload.ndim != 1:
            message = f'payload array must be 1-D uint8, got {payload.ndim}-D {payload.dtype}'
            raise TypeError(message)
        return np.ascontiguousarray(payload)
    try:
        return np.frombuffer(payload, dtype=np.uint8)
    except TypeError as error:
        message = f'payload must be bytes-like or a uint8 array, got {type(payload).__name__}'
        raise TypeError(message) from error


def check_geometry(width, height, width_limit, height_limit):
    """Return (width, height) as ints; raise ValueError unless both lie in the format's range."""
    checked = []
    for name, value, limit in (('width', width, width_limit), ('height', height, height_limit)):
        try:
            size = operator.index(value)
        except TypeError:
            size = None
        if size is None or not 1 <= size <= limit:
            message = f'sensor {name} must be an integer in 1..{limit}, got {value!r}'
            raise ValueError(message)
        checked.append(size)
    return tuple(checked)


#: Why an event cannot be encoded (what :func:`first_unencodable` reports).
ENCODABLE = 0
OUTSIDE_SENSOR = 1
BAD_POLARITY = 2
NEGATIVE_TIME = 3
BACKWARDS_IN_TIME = 4

# Bit positions of y and p in the first int64 word of an EVENT_DTYPE record (x is at bit 0).
HEAD_Y_SHIFT = 8 * EVENT_DTYPE.fields['y'][1]
HEAD_P_SHIFT = 8 * EVENT_DTYPE.fields['p'][1]
FIELD_MASK_16 = (1 << 16) - 1
FIELD_MASK_8 = (1 << 8) - 1


def packed_events(events):
    """Return ``events`` (EVENT_DTYPE) as flat int64 words, two per event, for the kernels.

    The first word holds x, y and p (bytes 5-7 are padding and may hold anything), the second t.
    """
    return np.ascontiguousarray(events).view(np.int64)


@kernel
def unencodable_reason(head, t, previous_t, index, width, height):
    """Return why event ``index`` (``head``, ``t``) cannot follow one at ``previous_t``.

    ENCODABLE where it can; ``previous_t`` is 0 for the first event of a call.
    """
    if (head & FIELD_MASK_16) >= width or ((head >> HEAD_Y_SHIFT) & FIELD_MASK_16) >= height:
        return OUTSIDE_SENSOR
    # int8 polarities other than 0 and 1 read as bytes above 1.
    if ((head >> HEAD_P_SHIFT) & FIELD_MASK_8) > 1:
        return BAD_POLARITY
    if t < previous_t:
        return NEGATIVE_TIME if index == 0 else BACKWARDS_IN_TIME
    return ENCODABLE


@kernel
def first_unencodable(packed, width, height):
    """Return (index, reason) of the first event that cannot be encoded, or (-1, ENCODABLE).

    ``packed`` is :func:`packed_events`' view; one pass, no temporary arrays.
    """
    previous_t = 0
    for index in range(packed.size // 2):
        # Unsigned indices spare Numba's negative-index fix-up on every access.
        t = packed[np.uint64(2 * index + 1)]
        reason = unencodable_reason(packed[np.uint64(2 * index)], t, previous_t, index, width,
                                    height)
        if reason != ENCODABLE:
            return index, reason
        previous_t = t
    return -1, ENCODABLE


def check_encodable(events, width, height):
    """Return ``events`` as a 1-D EVENT_DTYPE array after checking positions, polarities, times.

    Raises ValueError naming the first event that cannot be encoded and why.
    """
    events = event_vector(events)
    index, reason = first_unencodable(packed_events(events), width, height)
    if index >= 0:
        raise_unencodable(events, index, reason, width, height)
    return events


def event_vector(events):
    """Return ``events`` as a 1-D EVENT_DTYPE array; raise ValueError for other shapes."""
    events = as_events(events)
    if events.ndim != 1:
        raise ValueError(f'events must be a 1-D array, got shape {events.shape}')
    return events


def raise_unencodable(events, index, reason, width, height):
    """Raise the ValueError that says why event ``index`` of ``events`` cannot be encoded
    for a ``width`` x ``height`` sensor."""
    event = events[index]
    if reason == OUTSIDE_SENSOR:
        message = (f'event {index} at x={event["x"]}, y={event["y"]} is outside the '
                   f'{width}x{height} sensor')
    elif reason == BAD_POLARITY:
        message = f'event {index} has polarity {event["p"]}; expected 0 or 1'
    elif reason == NEGATIVE_TIME:
        message = f'event time must be >= 0 ns, got {event["t"]}'
    else:
        message = (f'events must be in time order: event {index} at t={event["t"]} ns '
                   f'follows t={events["t"][index - 1]} ns')
    raise ValueError(message)


#: Largest event time in ns: "no limit" for the kernels.
NO_TIME_LIMIT = np.iinfo(np.int64).max


def as_words64(array):
    """View a 16-byte event or trigger array as the flat int64 words kernels pack into."""
    return array.view(np.int64)


class WordStreamDecoder(StreamDecoder):
    """A decoder of fixed-size little-endian words; a subclass supplies the kernel's side.

    The subclass sets ``word_dtype``, ``address_limit`` (the largest width and height its
    words can address), ``state_size`` and ``unset_slots`` (the kernel state's slots that
    start at -1, the rest at 0), and implements ``_capacity(words)`` -> (most events, most
    triggers) and ``_run(words, time_base_ns, limit_ns, events, triggers)`` -> (events written,
    triggers written, words consumed, whether the limit was reached), writing into flat int64
    views of the outputs and updating ``_counters`` and ``_state``. Bytes of a partial trailing
    word are carried to the next payload and counted as ``truncated_bytes``.
    """

    word_dtype = None
    address_limit = None
    state_size = 0
    unset_slots = ()

    def __init__(self, width, height):
        """Decode for a ``width`` x ``height`` sensor; events outside it are dropped, counted."""
        self.width, self.height = check_geometry(width, height, self.address_limit,
                                                 self.address_limit)
        self._counters = new_stat_counters()
        self._state = np.zeros(self.state_size, dtype=np.int64)
        self.reset()

    def reset(self):
        """Forget the stream's state, carried bytes and counters, as if newly built."""
        self._carry = np.zeros(0, dtype=np.uint8)
        self._counters[:] = 0
        self._state[:] = 0
        self._state[list(self.unset_slots)] = -1

    def _decode(self, payload, time_base_ns, t_limit_ns):
        """Decode the whole words of ``payload`` (after any carried bytes) up to the limit."""
        data = as_payload(payload)
        carried = int(self._carry.size) if data.size else 0
        if carried:
            data = np.concatenate((self._carry, data))
        word_bytes = np.dtype(self.word_dtype).itemsize
        whole = data.size - data.size % word_bytes
        words = data[:whole].view(self.word_dtype)
        event_capacity, trigger_capacity = self._capacity(words)
        events = np.empty(event_capacity, dtype=EVENT_DTYPE)
        triggers = np.empty(trigger_capacity, dtype=TRIGGER_DTYPE)
        limit_ns = NO_TIME_LIMIT if t_limit_ns is None else int(t_limit_ns)
        n_events, n_triggers, position, reached = self._run(
            words, int(time_base_ns), limit_ns, as_words64(events), as_words64(triggers))
        self._counters[stat_index('events')] += n_events
        self._counters[stat_index('triggers')] += n_triggers
        # Capacities are tight upper bounds: views keep little unused memory.
        result = DecodeResult(events[:n_events], triggers[:n_triggers])
        if reached:
            if position:
                self._carry = np.zeros(0, dtype=np.uint8)
            return result, True, max(position * word_bytes - carried, 0)
        if data.size:
            self._carry = data[whole:].copy()
            self._counters[stat_index('truncated_bytes')] += self._carry.size
        return result, False, data.size - carried


class EventGate:
    """Drop events outside the sensor and hold back-stepping times, counting both.

    For sources that deliver decoded events (dvs messages, AEDAT files): the same rules and
    counters (``out_of_range``, ``backsteps``, ``events`` in ``stats``) as the decoders.
    """

    def __init__(self, width, height, stats):
        """Gate events for a ``width`` x ``height`` sensor into the DecoderStats ``stats``."""
        self.width = width
        self.height = height
        self.stats = stats
        self._last_t = None

    def __call__(self, events):
        """Return the in-range events of ``events`` with times held monotonic (a copy)."""
        inside = (events['x'] < self.width) & (events['y'] < self.height)
        self.stats.out_of_range += int(events.size - np.count_nonzero(inside))
        events = events[inside]
        if events.size:
            start = events['t'][0] if self._last_t is None else self._last_t
            held = np.maximum.accumulate(np.concatenate(([start], events['t'])))[1:]
            self.stats.backsteps += int(np.count_nonzero(held != events['t']))
            events['t'] = held
            self._last_t = int(held[-1])
        self.stats.events += int(events.size)
        return events
