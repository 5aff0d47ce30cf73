"""The ``mono`` encoding of event_camera_msgs: one little-endian uint64 per CD event.

Bit 63 is the polarity, bits 62..48 y, bits 47..32 x and bits 31..0 the time in ns after the
packet's ``time_base``. The encoding carries no triggers. The decoder keeps time monotonic and
drops events outside the sensor, counting both, like the EVT 3.0 decoder.
"""

import numpy as np

from vibes_ros.core.codecs.base import (
    DecodeResult, StreamDecoder, as_payload, check_encodable, check_geometry, new_stat_counters,
    stat_index)
from vibes_ros.core.events import EVENT_DTYPE, empty_triggers

WORD_BYTES = 8
POLARITY_SHIFT = 63
Y_SHIFT = 48
X_SHIFT = 32
Y_MASK = (1 << 15) - 1
X_MASK = (1 << 16) - 1
DT_MASK = (1 << 32) - 1
#: Largest sensor the encoding can address.
WIDTH_LIMIT = X_MASK + 1
HEIGHT_LIMIT = Y_MASK + 1

_EVENTS = stat_index('events')
_OUT_OF_RANGE = stat_index('out_of_range')
_TRUNCATED = stat_index('truncated_bytes')
_BACKSTEPS = stat_index('backsteps')


class MonoDecoder(StreamDecoder):
    """Decoder for ``mono`` payloads; a partial trailing word is dropped and counted."""

    encoding = 'mono'

    def __init__(self, width, height):
        """Decode for a ``width`` x ``height`` sensor; events outside it are dropped, counted."""
        self.width, self.height = check_geometry(width, height, WIDTH_LIMIT, HEIGHT_LIMIT)
        self._counters = new_stat_counters()
        self.reset()

    def reset(self):
        """Forget the last delivered time and zero the counters."""
        self._last_t = None
        self._counters[:] = 0

    def _decode(self, payload, time_base_ns, t_limit_ns):
        """Unpack the whole words of ``payload``, held monotonic, up to the limit if any."""
        data = as_payload(payload)
        n_words = data.size // WORD_BYTES
        packed = data[:n_words * WORD_BYTES].view('<u8')
        raw_t = np.int64(time_base_ns) + (packed & DT_MASK).astype(np.int64)
        floor = raw_t[:1] if self._last_t is None else np.array([self._last_t], np.int64)
        t = np.maximum.accumulate(np.concatenate((floor, raw_t)))[1:]
        stop = n_words if t_limit_ns is None else int(np.searchsorted(t, t_limit_ns, 'left'))
        reached = stop < n_words
        packed, raw_t, t = packed[:stop], raw_t[:stop], t[:stop]
        x = (packed >> X_SHIFT) & X_MASK
        y = (packed >> Y_SHIFT) & Y_MASK
        inside = (x < self.width) & (y < self.height)
        events = np.empty(int(inside.sum()), dtype=EVENT_DTYPE)
        events['x'] = x[inside]
        events['y'] = y[inside]
        events['p'] = packed[inside] >> POLARITY_SHIFT
        events['t'] = t[inside]
        if stop:
            self._last_t = int(t[-1])
        self._counters[_EVENTS] += events.size
        self._counters[_OUT_OF_RANGE] += stop - events.size
        self._counters[_BACKSTEPS] += int(np.count_nonzero(t[inside] != raw_t[inside]))
        if reached:
            return DecodeResult(events, empty_triggers()), True, stop * WORD_BYTES
        self._counters[_TRUNCATED] += data.size - n_words * WORD_BYTES
        return DecodeResult(events, empty_triggers()), False, data.size


class MonoEncoder:
    """Encoder for ``mono`` payloads; each packet's time base is its first event's time."""

    encoding = 'mono'

    def __init__(self, width, height):
        """Encode for a ``width`` x ``height`` sensor; events outside it raise ValueError."""
        self.width, self.height = check_geometry(width, height, WIDTH_LIMIT, HEIGHT_LIMIT)
        self.reset()

    def reset(self):
        """Forget the last packet's time base."""
        self.time_base_ns = 0

    def encode(self, events):
        """Return the ``mono`` bytes of time-ordered ``events``; set :attr:`time_base_ns`."""
        events = check_encodable(events, self.width, self.height)
        if events.size == 0:
            return np.zeros(0, dtype=np.uint8)
        time_base_ns = int(events['t'][0])
        dt = events['t'] - time_base_ns
        if int(dt[-1]) > DT_MASK:
            message = (f'a mono packet spans at most {DT_MASK} ns; these events span '
                       f'{int(dt[-1])} ns: split them into shorter packets')
            raise ValueError(message)
        packed = ((events['p'].astype(np.uint64) << np.uint64(POLARITY_SHIFT))
                  | (events['y'].astype(np.uint64) << np.uint64(Y_SHIFT))
                  | (events['x'].astype(np.uint64) << np.uint64(X_SHIFT))
                  | dt.astype(np.uint64))
        self.time_base_ns = time_base_ns
        return packed.astype('<u8').view(np.uint8)
