"""The canonical event model of vibes_ros, defined once for the whole package.

Every array of change-detection (CD) events inside the package has dtype :data:`EVENT_DTYPE`:

=====  ======  ======  ===========================================================
field  type    offset  meaning
=====  ======  ======  ===========================================================
x      uint16  0       column, 0 <= x < width
y      uint16  2       row, 0 <= y < height
p      int8    4       polarity: 1 = ON (brighter), 0 = OFF (darker)
t      int64   8       time in **nanoseconds** (sensor clock; ROS time where known)
=====  ======  ======  ===========================================================

The first five bytes follow the Metavision / event_camera_py ``EventCD`` layout; time is a 64-bit
nanosecond count so 24-bit sensor wraps, microsecond sensors (EVT 3.0), nanosecond sensors (mono)
and multi-day runs all stay exact. Arrays are in time order unless a function says otherwise.

External trigger events have dtype :data:`TRIGGER_DTYPE` (``t`` ns, ``id`` channel, ``p`` edge).
"""

import numpy as np

from vibes_ros.core.numba_config import kernel

# Aligned structs keep their padding through numpy's dtype promotion (np.concatenate etc.).

#: Canonical CD event: x, y, polarity, time in ns (offsets 0, 2, 4, 8; itemsize 16).
EVENT_DTYPE = np.dtype([('x', '<u2'), ('y', '<u2'), ('p', 'i1'), ('t', '<i8')], align=True)

#: External trigger event: time in ns, trigger channel id, edge (1 rising, 0 falling).
TRIGGER_DTYPE = np.dtype([('t', '<i8'), ('id', 'u1'), ('p', 'i1')], align=True)

#: Nanoseconds per microsecond: the EVT 3.0 time unit.
NS_PER_US = 1000


def empty_events(count=0):
    """Return a zeroed event array of ``count`` events."""
    return np.zeros(count, dtype=EVENT_DTYPE)


def event_buffer(count, buffer=None):
    """Return ``buffer`` if it holds ``count`` events, else a new EVENT_DTYPE one twice as big.

    A stream reuses one output buffer: fresh memory for every packet costs page faults.
    """
    if buffer is not None and buffer.dtype == EVENT_DTYPE and len(buffer) >= count:
        return buffer
    return np.empty(2 * count, EVENT_DTYPE)


#: Bits of an event's first int64 word that hold x, y and p (the rest is padding).
_FIELD_BITS = (1 << (8 * (EVENT_DTYPE.fields['p'][1] + 1))) - 1


def join_events(chunks):
    """Concatenate event arrays with zeroed padding (np.concatenate leaves it undefined).

    The copy goes through int64 views: numpy copies padded records several times slower.
    """
    if not chunks:
        return empty_events()
    words = np.concatenate([np.ascontiguousarray(as_events(chunk)).view(np.int64)
                            for chunk in chunks])
    words[0::2] &= _FIELD_BITS
    return words.view(EVENT_DTYPE)


def empty_triggers(count=0):
    """Return a zeroed trigger array of ``count`` triggers."""
    return np.zeros(count, dtype=TRIGGER_DTYPE)


def make_events(x, y, p, t):
    """Build an event array from field arrays (broadcast, cast to the canonical types)."""
    x, y, p, t = np.broadcast_arrays(np.asarray(x), np.asarray(y), np.asarray(p), np.asarray(t))
    events = empty_events(x.size)
    events['x'] = x.ravel()
    events['y'] = y.ravel()
    events['p'] = p.ravel()
    events['t'] = t.ravel()
    return events


def as_events(array):
    """Return ``array`` as an :data:`EVENT_DTYPE` array, converting field by field if needed.

    Accepts any structured array with fields x, y, p and t (for example Metavision's EventCD with
    32-bit microsecond time, which must be converted by the caller to ns first).
    """
    array = np.asarray(array)
    if array.dtype == EVENT_DTYPE:
        return array
    names = array.dtype.names or ()
    missing = [name for name in EVENT_DTYPE.names if name not in names]
    if missing:
        raise ValueError(f'event array lacks fields {missing}; it has {list(names)}')
    return make_events(array['x'], array['y'], array['p'], array['t'])


@kernel
def _box_index_kernel(xs, ys, x0, y0, x1, y1, index):
    """Write the indices of the events with x0 <= x < x1, y0 <= y < y1 into ``index``.

    Return their count. Every index is written and only those inside are kept: no branch
    per event.
    """
    count = 0
    for i in range(xs.shape[0]):
        x, y = xs[i], ys[i]
        index[count] = i
        count += (x >= x0) & (x < x1) & (y >= y0) & (y < y1)
    return count


class EventsByBox:
    """The events inside boxes of the sensor, one pass per box with no temporary arrays.

    For searches around many tracks in one window of events (four numpy comparisons and their
    masks per box took three times as long).
    """

    def __init__(self, events):
        """Hold ``events`` (EVENT_DTYPE) and an index buffer of their length."""
        self.events = events
        self._index = np.empty(len(events), np.int64)

    def inside(self, x0, y0, x1, y1):
        """Return a copy of the events with x0 <= x < x1 and y0 <= y < y1, in their order."""
        count = _box_index_kernel(self.events['x'], self.events['y'], int(x0), int(y0),
                                  int(x1), int(y1), self._index)
        return self.events[self._index[:count]]


@kernel
def first_backwards(t):
    """Return the index of the first time earlier than its predecessor, or -1 if in order.

    One pass that stops at the first disorder, where ``np.diff`` would allocate a whole array.
    """
    for i in range(1, t.shape[0]):
        if t[i] < t[i - 1]:
            return i
    return -1


def time_ordered(events):
    """Return ``events`` in time order (a stable sort), the same array where they already are."""
    if first_backwards(events['t']) >= 0:
        return events[np.argsort(events['t'], kind='stable')]
    return events
