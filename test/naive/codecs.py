"""Slow, obvious twins of the codec kernels: the oracles the Numba codecs are compared with."""

import numpy as np

from vibes_ros.core.events import EVENT_DTYPE, TRIGGER_DTYPE, make_events


def _triggers(rows):
    """Return trigger tuples (t, id, edge) as a TRIGGER_DTYPE array."""
    triggers = np.zeros(len(rows), dtype=TRIGGER_DTYPE)
    for index, (t, channel, edge) in enumerate(rows):
        triggers[index] = (t, channel, edge)
    return triggers


def _events(rows):
    """Return event tuples (x, y, p, t) as an EVENT_DTYPE array."""
    if not rows:
        return np.zeros(0, dtype=EVENT_DTYPE)
    x, y, p, t = zip(*rows)
    return make_events(x, y, p, t)


class NaiveEvt3Decoder:
    """EVT 3.0 decoding word by word in plain Python, with the package decoder's rules."""

    IGNORED = (0x7, 0xE, 0xF)

    def __init__(self, width, height):
        """Decode for a ``width`` x ``height`` sensor."""
        self.width = width
        self.height = height
        self.wraps = 0
        self.high = None
        self.low = None
        self.time_known = False
        self.row = None
        self.base_x = None
        self.vector_polarity = 0
        self.last_t = -1
        self.carry = None
        self.counts = {'out_of_range': 0, 'skipped_before_time': 0, 'unknown_words': 0,
                       'truncated_bytes': 0, 'backsteps': 0, 'wraps': 0}

    def _time_ns(self):
        """Return the current sensor time in ns."""
        return ((self.wraps << 24) + (self.high << 12) + self.low) * 1000

    def decode(self, payload, time_base_ns=0, t_limit_ns=None):
        """Return (events, triggers, reached, consumed_bytes) for ``payload``."""
        data = bytes(payload)
        prefix = b'' if self.carry is None or not data else bytes([self.carry])
        data = prefix + data
        events, triggers = [], []
        for start in range(0, len(data) - 1, 2):
            word = data[start] | (data[start + 1] << 8)
            code, value = word >> 12, word & 0xFFF
            if code in (0x2, 0x4, 0x5, 0xA):
                ready = self.time_known and (code == 0xA or self.row is not None)
                if code in (0x4, 0x5):
                    ready = ready and self.base_x is not None
                if not ready:
                    self.counts['skipped_before_time'] += 1
                    if code in (0x4, 0x5) and self.base_x is not None:
                        self.base_x += 12 if code == 0x4 else 8
                    continue
                raw_t = self._time_ns()
                t = max(raw_t, self.last_t)
                if t_limit_ns is not None and time_base_ns + t >= t_limit_ns:
                    if start > 0 or not prefix:
                        self.carry = None
                    return _events(events), _triggers(triggers), True, max(start - len(prefix), 0)
                self.last_t = t
                if code == 0xA:
                    triggers.append((time_base_ns + t, value >> 8, value & 1))
                    self.counts['backsteps'] += t != raw_t
                    continue
                if code == 0x2:
                    columns = [(value & 0x7FF, value >> 11)]
                else:
                    span = 12 if code == 0x4 else 8
                    columns = [(self.base_x + bit, self.vector_polarity) for bit in range(span)
                               if value >> bit & 1]
                    self.base_x += span
                for x, p in columns:
                    if x < self.width and self.row < self.height:
                        events.append((x, self.row, p, time_base_ns + t))
                        self.counts['backsteps'] += t != raw_t
                    else:
                        self.counts['out_of_range'] += 1
            elif code == 0x8:
                if self.high is not None and value < self.high - 10:
                    self.wraps += 1
                    self.counts['wraps'] += 1
                self.high = value
            elif code == 0x6:
                self.low = value
                self.time_known = self.time_known or self.high is not None
            elif code == 0x0:
                self.row = value & 0x7FF
            elif code == 0x3:
                self.base_x = value & 0x7FF
                self.vector_polarity = value >> 11
            elif code not in self.IGNORED:
                self.counts['unknown_words'] += 1
        if len(data) % 2:
            self.carry = data[-1]
            self.counts['truncated_bytes'] += 1
        elif data:
            self.carry = None
        return _events(events), _triggers(triggers), False, len(data) - len(prefix)


def naive_evt3_state_at(words, start, state):
    """Return the decoder state (a dict) before word ``start``, walking forward from ``state``.

    Keys: high, low, row, base_x, polarity and the flags seen_high, time_known, row_known,
    base_known; the wrap count and the last delivered time are not tracked.
    """
    state = dict(state)
    for word in words[:start]:
        code, value = int(word) >> 12, int(word) & 0xFFF
        if code == 0x8:
            state.update(high=value, seen_high=True)
        elif code == 0x6:
            state.update(low=value, time_known=state['time_known'] or state['seen_high'])
        elif code == 0x0:
            state.update(row=value & 0x7FF, row_known=True)
        elif code == 0x3:
            state.update(base_x=value & 0x7FF, polarity=value >> 11, base_known=True)
        elif code in (0x4, 0x5):
            state['base_x'] += 12 if code == 0x4 else 8
    return state


def naive_evt3_encode(events, state=None):
    """Return (EVT 3.0 bytes, state) for time-ordered events, with the package encoder's rules.

    ``state`` is the (high, low, row) tuple returned by the previous call of the same stream.
    """
    high, low, row = state or (None, None, None)
    out = []
    rows = [(int(e['x']), int(e['y']), int(e['p']), int(e['t']) // 1000) for e in events]
    index = 0
    while index < len(rows):
        x, y, p, t = rows[index]
        target = t >> 12
        if target != high:
            current = 0 if high is None else high
            while target - current > 2048:
                current += 2048
                out.append(0x8000 | (current & 0xFFF))
            out.append(0x8000 | (target & 0xFFF))
            high = target
        if (t & 0xFFF) != low:
            low = t & 0xFFF
            out.append(0x6000 | low)
        if y != row:
            row = y
            out.append(0x0000 | y)
        # Columns of the run, each window of 12 columns holding at least one event.
        run = [x]
        windows = 1
        scan = index + 1
        while scan < len(rows):
            nx, ny, np_, nt = rows[scan]
            if (nt, ny, np_) != (t, y, p) or nx <= run[-1] or nx >= x + 12 * (windows + 1):
                break
            if nx >= x + 12 * windows:
                windows += 1
            run.append(nx)
            scan += 1
        if len(run) <= windows + 1:
            out.append(0x2000 | (p << 11) | x)
            index += 1
            continue
        out.append(0x3000 | (p << 11) | x)
        for window in range(windows):
            mask = sum(1 << (c - x - 12 * window) for c in run
                       if x + 12 * window <= c < x + 12 * (window + 1))
            last = window == windows - 1
            out.append((0x5000 if last and mask < 256 else 0x4000) | mask)
        index = scan
    return np.array(out, dtype='<u2').view(np.uint8), (high, low, row)


def naive_mono_decode(payload, time_base_ns, width, height):
    """Return the events of a ``mono`` payload (no clamping; whole words only)."""
    rows = []
    data = bytes(payload)
    for start in range(0, len(data) - 7, 8):
        word = int.from_bytes(data[start:start + 8], 'little')
        x, y = (word >> 32) & 0xFFFF, (word >> 48) & 0x7FFF
        if x < width and y < height:
            rows.append((x, y, word >> 63, time_base_ns + (word & 0xFFFFFFFF)))
    return _events(rows)


def naive_mono_encode(events):
    """Return (mono bytes, time base) with the first event's time as the base."""
    if len(events) == 0:
        return np.zeros(0, np.uint8), 0
    base = int(events['t'][0])
    words = [(int(e['p']) << 63) | (int(e['y']) << 48) | (int(e['x']) << 32)
             | (int(e['t']) - base) for e in events]
    return np.array(words, dtype='<u8').view(np.uint8), base


class NaiveEvt2Decoder:
    """EVT 2.0 decoding word by word in plain Python, with the package decoder's rules."""

    def __init__(self, width, height):
        """Decode for a ``width`` x ``height`` sensor."""
        self.width = width
        self.height = height
        self.high = None
        self.wraps = 0
        self.last_t = -1
        self.carry = b''
        self.counts = {'out_of_range': 0, 'skipped_before_time': 0, 'unknown_words': 0,
                       'truncated_bytes': 0, 'backsteps': 0, 'wraps': 0}

    def decode(self, payload, time_base_ns=0, t_limit_ns=None):
        """Return (events, triggers, reached, consumed_bytes) for ``payload``."""
        data = bytes(payload)
        prefix = self.carry if data else b''
        data = prefix + data
        events, triggers = [], []
        for start in range(0, len(data) - 3, 4):
            word = int.from_bytes(data[start:start + 4], 'little')
            code = word >> 28
            if code in (0x0, 0x1, 0xA):
                if self.high is None:
                    self.counts['skipped_before_time'] += 1
                    continue
                micros = (self.wraps * 2**28 + self.high) * 64 + ((word >> 22) & 63)
                raw_t = time_base_ns + micros * 1000
                t = max(raw_t, self.last_t)
                if t_limit_ns is not None and t >= t_limit_ns:
                    if start:
                        self.carry = b''
                    return _events(events), _triggers(triggers), True, max(start - len(prefix), 0)
                if code == 0xA:
                    triggers.append((t, (word >> 8) & 31, word & 1))
                else:
                    x, y = (word >> 11) & 2047, word & 2047
                    if x >= self.width or y >= self.height:
                        self.counts['out_of_range'] += 1
                        continue
                    events.append((x, y, code, t))
                self.counts['backsteps'] += raw_t < self.last_t
                self.last_t = t
            elif code == 0x8:
                value = word & (2**28 - 1)
                if self.high is not None and self.high - value > 2**27:
                    self.wraps += 1
                    self.counts['wraps'] += 1
                self.high = value
            elif code not in (0xE, 0xF):
                self.counts['unknown_words'] += 1
        if data:
            self.carry = data[len(data) - len(data) % 4:]
            self.counts['truncated_bytes'] += len(self.carry)
        return _events(events), _triggers(triggers), False, len(data) - len(prefix)


def naive_evt2_encode(events):
    """Return EVT 2.0 bytes of time-ordered events: a TIME_HIGH per change of t >> 6."""
    out = []
    high = None
    for event in events:
        micros = int(event['t']) // 1000
        if micros >> 6 != high:
            current = 0 if high is None else high
            while (micros >> 6) - current > 2**27 - 1:
                current += 2**27 - 1
                out.append(0x80000000 | (current % 2**28))
            high = micros >> 6
            out.append(0x80000000 | (high % 2**28))
        out.append((int(event['p']) << 28) | ((micros & 63) << 22) | (int(event['x']) << 11)
                   | int(event['y']))
    return np.array(out, dtype='<u4').view(np.uint8)


class NaiveLibcaerDecoder:
    """``libcaer`` decoding record by record in plain Python, with the package decoder's rules."""

    def __init__(self, width, height):
        """Decode for a ``width`` x ``height`` sensor."""
        self.width = width
        self.height = height
        self.last_t = -1
        self.carry = b''
        self.resume = None
        self.counts = {'out_of_range': 0, 'backsteps': 0, 'wraps': 0, 'invalid': 0,
                       'truncated_bytes': 0}

    def decode(self, payload, time_base_ns=0, t_limit_ns=None):
        """Return (events, reached, consumed_bytes) for one packet's ``payload``."""
        data = bytes(payload)
        prefix = self.carry if data else b''
        data = prefix + data
        wraps, previous = self.resume or (0, None)
        self.resume = None
        events = []
        for start in range(0, len(data) - 7, 8):
            info = int.from_bytes(data[start:start + 4], 'little')
            stamp = int.from_bytes(data[start + 4:start + 8], 'little', signed=True)
            if stamp < 0:
                self.counts['invalid'] += 1
                continue
            wrapped = previous is not None and previous - stamp > 2**30
            raw_t = time_base_ns + ((wraps + wrapped) * 2**31 + stamp) * 1000
            t = max(raw_t, self.last_t)
            if t_limit_ns is not None and t >= t_limit_ns:
                self.resume = (wraps, previous)
                if start:
                    self.carry = b''
                return _events(events), True, max(start - len(prefix), 0)
            wraps += wrapped
            self.counts['wraps'] += wrapped
            previous = stamp
            if not info & 1:
                self.counts['invalid'] += 1
                continue
            x, y = (info >> 17) & 0x7FFF, (info >> 2) & 0x7FFF
            if x >= self.width or y >= self.height:
                self.counts['out_of_range'] += 1
                continue
            events.append((x, y, (info >> 1) & 1, t))
            self.counts['backsteps'] += raw_t < self.last_t
            self.last_t = t
        if data:
            self.carry = data[len(data) - len(data) % 8:]
            self.counts['truncated_bytes'] += len(self.carry)
        return _events(events), False, len(data) - len(prefix)


class NaiveLibcaerCmpDecoder:
    """``libcaer_cmp`` decoding word by word in plain Python, with the package decoder's rules."""

    def __init__(self, width, height):
        """Decode for a ``width`` x ``height`` sensor."""
        self.width = width
        self.height = height
        self.x = None
        self.base_y = None
        self.polarity = 0
        self.last_t = -1
        self.carry = b''
        self.resume = None
        self.counts = {'out_of_range': 0, 'skipped_before_time': 0, 'unknown_words': 0,
                       'backsteps': 0, 'truncated_bytes': 0}

    def decode(self, payload, time_base_ns=0, t_limit_ns=None):
        """Return (events, reached, consumed_bytes) for one packet's ``payload``."""
        data = bytes(payload)
        prefix = self.carry if data else b''
        data = prefix + data
        high, low = self.resume or (0, 0)
        self.resume = None
        events = []
        for start in range(0, len(data) - 1, 2):
            word = data[start] | (data[start + 1] << 8)
            code, value = word >> 12, word & 0xFFF
            if code in (3, 5):
                if self.x is None or (code == 5 and self.base_y is None):
                    self.counts['skipped_before_time'] += 1
                    continue
                raw_t = time_base_ns + (high * 4096 + low) * 1000
                t = max(raw_t, self.last_t)
                if t_limit_ns is not None and t >= t_limit_ns:
                    self.resume = (high, low)
                    if start:
                        self.carry = b''
                    return _events(events), True, max(start - len(prefix), 0)
                if code == 3:
                    rows = [(value & 0x7FF, value >> 11)]
                else:
                    rows = [(self.base_y + bit, self.polarity) for bit in range(8)
                            if value >> bit & 1]
                    self.base_y += 8
                for y, p in rows:
                    if self.x < self.width and y < self.height:
                        events.append((self.x, y, p, t))
                        self.counts['backsteps'] += raw_t < self.last_t
                    else:
                        self.counts['out_of_range'] += 1
                self.last_t = t
            elif code == 0:
                high = value
            elif code == 1:
                low = value
            elif code == 2:
                self.x = value & 0x7FF
            elif code == 4:
                self.base_y, self.polarity = value & 0x7FF, value >> 11
            else:
                self.counts['unknown_words'] += 1
        if data:
            self.carry = data[len(data) - len(data) % 2:]
            self.counts['truncated_bytes'] += len(self.carry)
        return _events(events), False, len(data) - len(prefix)


def naive_first_unencodable(events, width, height):
    """Return (index, reason) of the first event an encoder must reject, or (-1, 0).

    Reasons: 1 outside the sensor, 2 polarity not 0/1, 3 negative first time, 4 time backwards.
    """
    for index, event in enumerate(events):
        if event['x'] >= width or event['y'] >= height:
            return index, 1
        if event['p'] not in (0, 1):
            return index, 2
        if index == 0 and event['t'] < 0:
            return index, 3
        if index > 0 and event['t'] < events['t'][index - 1]:
            return index, 4
    return -1, 0


def decode_with_oracle(kernel, oracle, pieces, limit=None, time_base_ns=5):
    """Decode ``pieces`` in order with a package decoder and its oracle; return both outcomes.

    Returns (per piece: ((events, triggers, reached, consumed), the oracle's result), the
    decoder's stats, the oracle's counts), for :func:`assert_same_decoding`.
    """
    outcomes = []
    for piece in pieces:
        if limit is None:
            result = kernel.decode(piece, time_base_ns=time_base_ns)
            got = (result.events, result.triggers, False, len(piece))
        else:
            result, reached, consumed = kernel.decode_until(piece, limit,
                                                            time_base_ns=time_base_ns)
            got = (result.events, result.triggers, reached, consumed)
        outcomes.append((got, oracle.decode(piece, time_base_ns=time_base_ns, t_limit_ns=limit)))
    return outcomes, kernel.stats, oracle.counts


def assert_same_decoding(outcomes, stats, counts):
    """Assert a decoder and its oracle gave identical results and counters."""
    for (events, triggers, reached, consumed), expected in outcomes:
        np.testing.assert_array_equal(events, expected[0])
        np.testing.assert_array_equal(triggers, expected[1])
        assert (reached, consumed) == expected[2:]
    for name, value in counts.items():
        assert getattr(stats, name) == value, name
