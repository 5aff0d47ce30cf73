"""Compensation where the bytes are: one plane's integer shift applied to EVT 3.0 words.

With one global plane and no undistortion table, every event of one microsecond moves by the
same whole pixels (compensation.pixel_shift), so the words can be rewritten instead of decoding
to 16-byte events and encoding again. Time, trigger and other words are copied unchanged, so
downstream decoders see the same clock; ADDR_Y and VECT_BASE_X are written again, shifted,
before the first event that needs them after the shift changed; ADDR_X moves its column. A
vector whose shifted columns all lie on the sensor stays one word; one that crosses the border
is split into ADDR_X words for the columns left on it. Events decoders would drop (outside the
sensor, or before time and row are known) and events moved off the sensor are dropped and
counted. A decoder holds its time at the last event it read when the clock steps back, also
at an event it drops: where the last event of a time was dropped, one event word off the
sensor (row ADDRESS_LIMIT - 1, which a decoder counts out of range) stands in for it before
the clock moves, so the events after a back step decode at the same time. The result decodes
to what decoding and then compensation.compensate give.
"""

import numpy as np

from vibes_ros.core.codecs import evt3_words as words
from vibes_ros.core.compensation import pixel_shift
from vibes_ros.core.events import NS_PER_US
from vibes_ros.core.numba_config import kernel

# Stream state slots (one int64 array carried across payloads).
_CLOCK = 0       # input sensor time in us with wraps, as the decoder keeps it
_FLAGS = 1       # _SEEN_HIGH | _TIME_KNOWN | _ROW_KNOWN | _BASE_KNOWN
_ROW = 2         # input ADDR_Y value (system bit included)
_BASE = 3        # input vector base column
_POLARITY = 4    # input vector polarity
_LAST_T = 5      # last delivered event time in ns before the time base (-1 before any)
_OUT_ROW = 6     # ADDR_Y value last written (-1: none, or stale)
_OUT_BASE = 7    # output vector base column after the last vector word written (-1: stale)
_OUT_POLARITY = 8
_OUT_LAST_T = 9  # the last event time the written words give a decoder (-1 before any)
_STATE_SIZE = 10

_SEEN_HIGH = 1
_TIME_KNOWN = 2
_ROW_KNOWN = 4
_BASE_KNOWN = 8

_ADDRESS_MASK = words.ADDRESS_LIMIT - 1
_POLARITY_BIT = words.ADDRESS_LIMIT
#: The row of the stand-in for a dropped event: beyond every sensor an EVT 3.0 word addresses.
_OFF_ROW = words.ADDRESS_LIMIT - 1


def unshifted():
    """Return the shift (t_ref ns, theta_ref, omega, (1, 4) plane) that moves no event."""
    return 0, 0.0, 0.0, np.zeros((1, 4))


@kernel
def _word(code, value):
    """Return the EVT 3.0 word of type ``code`` carrying ``value``."""
    return np.uint16((code << words.CODE_SHIFT) | value)


@kernel(fast=True)
def _shift_evt3_kernel(data, state, time_base_ns, t_ref, theta_ref, omega, coefficients,
                       width, height, out):
    """Rewrite ``data`` (words) into ``out``; return (words written, events dropped)."""
    clock = state[_CLOCK]
    flags = state[_FLAGS]
    row = state[_ROW]
    base = state[_BASE]
    polarity = state[_POLARITY]
    last_t = state[_LAST_T]
    out_row = state[_OUT_ROW]
    out_base = state[_OUT_BASE]
    out_polarity = state[_OUT_POLARITY]
    out_last_t = state[_OUT_LAST_T]
    n_out = 0
    dropped = 0
    shift_t = np.int64(-1)     # the time the shift below belongs to
    shift_x = np.int64(0)
    shift_y = np.int64(0)
    for position in range(data.size):
        word = np.int64(data[position])
        code = word >> words.CODE_SHIFT
        value = word & words.TIME_WORD_MASK
        if code == words.TIME_HIGH or code == words.TIME_LOW:
            # a dropped event's time, not yet in the words written, before the clock moves
            n_out, out_row, out_last_t = _stand_in(out, n_out, out_row, out_last_t, last_t)
            if code == words.TIME_HIGH:
                wrapped = ((clock >> words.TIME_WORD_BITS) & words.TIME_WORD_MASK) - value > \
                    words.WRAP_TOLERANCE
                clock = ((((clock >> words.CLOCK_BITS) + wrapped) << words.CLOCK_BITS)
                         | (value << words.TIME_WORD_BITS) | (clock & words.TIME_WORD_MASK))
                flags |= _SEEN_HIGH
            else:
                clock = (clock & ~words.TIME_WORD_MASK) | value
                if flags & _SEEN_HIGH:
                    flags |= _TIME_KNOWN
            out[n_out] = data[position]
            n_out += 1
            continue
        if code == words.ADDR_Y:
            row = value
            flags |= _ROW_KNOWN
            continue
        if code == words.VECT_BASE_X:
            base = value & _ADDRESS_MASK
            polarity = value >> words.ADDRESS_BITS
            flags |= _BASE_KNOWN
            continue
        is_vector = code == words.VECT_12 or code == words.VECT_8
        if code != words.ADDR_X and not is_vector:
            if code == words.EXT_TRIGGER and flags & _TIME_KNOWN:
                last_t = max(clock * NS_PER_US, last_t)     # a trigger holds time as events do
                out_last_t = last_t
            out[n_out] = data[position]     # triggers and words decoders skip: unchanged
            n_out += 1
            continue
        span = words.VECT_12_WIDTH if code == words.VECT_12 else words.VECT_8_WIDTH
        mask = value & ((1 << span) - 1)
        count = 1 if code == words.ADDR_X else _bit_count(mask)
        ready = _TIME_KNOWN | _ROW_KNOWN | (_BASE_KNOWN if is_vector else 0)
        if (flags & ready) != ready:
            dropped += count
            base += span if is_vector else 0
            continue
        # the decoder's time: held at the last delivered one when the clock stepped back
        t_now = max(clock * NS_PER_US, last_t)
        last_t = t_now
        if t_now != shift_t:
            shift_x, shift_y = pixel_shift(t_now + time_base_ns, t_ref, theta_ref, omega,
                                           coefficients)
            shift_t = t_now
        y = row & _ADDRESS_MASK
        new_y = y + shift_y
        if y >= height or new_y < 0 or new_y >= height:
            dropped += count
            base += span if is_vector else 0
            continue
        new_row = (row & ~_ADDRESS_MASK) | new_y
        if code == words.ADDR_X:
            x = value & _ADDRESS_MASK
            new_x = x + shift_x
            if x >= width or new_x < 0 or new_x >= width:
                dropped += 1
                continue
            if out_row != new_row:
                out[n_out] = _word(words.ADDR_Y, new_row)
                n_out += 1
                out_row = new_row
            out[n_out] = _word(words.ADDR_X, (value & _POLARITY_BIT) | new_x)
            n_out += 1
            out_last_t = t_now
            continue
        # columns decoders drop (beyond the sensor) go first
        keep = min(max(width - base, 0), span)
        inside = mask & ((1 << keep) - 1)
        dropped += count - _bit_count(inside)
        new_base = base + shift_x
        base += span
        if inside == 0:
            continue
        if out_row != new_row:
            out[n_out] = _word(words.ADDR_Y, new_row)
            n_out += 1
            out_row = new_row
        if new_base >= 0 and new_base + _highest_bit(inside) < width:
            if out_base != new_base or out_polarity != polarity:
                out[n_out] = _word(words.VECT_BASE_X, (polarity << words.ADDRESS_BITS)
                                   | new_base)
                n_out += 1
            out[n_out] = _word(code, inside)
            n_out += 1
            out_base = new_base + span
            out_polarity = polarity
            out_last_t = t_now
            continue
        # across the border: one ADDR_X per column left on the sensor
        for bit in range(span):
            if (inside >> bit) & 1:
                column = new_base + bit
                if column < 0 or column >= width:
                    dropped += 1
                    continue
                out[n_out] = _word(words.ADDR_X, (polarity << words.ADDRESS_BITS) | column)
                n_out += 1
                out_last_t = t_now
    state[_CLOCK] = clock
    state[_FLAGS] = flags
    state[_ROW] = row
    state[_BASE] = base
    state[_POLARITY] = polarity
    state[_LAST_T] = last_t
    state[_OUT_ROW] = out_row
    state[_OUT_BASE] = out_base
    state[_OUT_POLARITY] = out_polarity
    state[_OUT_LAST_T] = out_last_t
    return n_out, dropped


@kernel
def _stand_in(out, n_out, out_row, out_last_t, t_now):
    """Return (n_out, out_row, out_last_t) after an off-sensor event word at ``t_now`` where
    the words written would leave a decoder's time hold behind the input's.

    Called before each time word: until then an event written at the same time moves the hold
    as well, and while the time is held (after a back step) the hold is already settled.
    """
    if out_last_t >= t_now:
        return n_out, out_row, out_last_t
    if out_row != _OFF_ROW:
        out[n_out] = _word(words.ADDR_Y, _OFF_ROW)
        n_out += 1
    out[n_out] = _word(words.ADDR_X, 0)
    return n_out + 1, _OFF_ROW, t_now


@kernel
def _bit_count(mask):
    """Return the number of set bits of a 12-bit mask."""
    count = 0
    while mask:
        mask &= mask - 1
        count += 1
    return count


@kernel
def _highest_bit(mask):
    """Return the position of the highest set bit of a non-zero mask."""
    highest = 0
    while mask > 1:
        mask >>= 1
        highest += 1
    return highest


class Evt3Shifter:
    """Compensate one EVT 3.0 stream in place of its words (payloads must arrive in order)."""

    def __init__(self, width, height):
        """Rewrite for a ``width`` x ``height`` sensor (under 2048 rows: one row stays off it)."""
        if not 0 < int(height) <= _OFF_ROW:
            raise ValueError(f'EVT 3.0 words are rewritten for sensors of 1 to {_OFF_ROW} rows, '
                             f'not {height}')
        self.width, self.height = int(width), int(height)
        self._state = np.zeros(_STATE_SIZE, np.int64)
        self._state[[_LAST_T, _OUT_ROW, _OUT_BASE, _OUT_POLARITY, _OUT_LAST_T]] = -1
        self.dropped = 0

    def shift(self, payload, time_base_ns, t_ref_ns, theta_ref, omega, plane):
        """Return the compensated EVT 3.0 bytes of ``payload`` (whole 16-bit words).

        ``plane``: (K, 4) coefficients of the harmonics (one global plane); events are timed
        as a decoder times them, ``time_base_ns`` + sensor time.
        """
        data = np.frombuffer(payload, np.uint8)
        if data.size % 2:
            raise ValueError(f'an EVT 3.0 payload holds whole 16-bit words, got {data.size} '
                             'bytes')
        data = data.view('<u2')
        # a vector word may come with a row word and split into 12 ADDR_X words
        out = np.empty((words.VECT_12_WIDTH + 1) * data.size + 2, '<u2')
        plane = np.ascontiguousarray(plane, np.float64).reshape(-1, 4)
        count, dropped = _shift_evt3_kernel(
            data, self._state, np.int64(time_base_ns), np.int64(t_ref_ns), float(theta_ref),
            float(omega), plane, self.width, self.height, out)
        self.dropped += int(dropped)
        return out[:count].view(np.uint8)
