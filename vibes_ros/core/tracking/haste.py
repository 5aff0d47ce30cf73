"""Event-by-event patch trackers after HASTE's HasteDifferenceStar (Alzugaray and Chli, 2020).

Each tracker keeps the last ``window_size`` events that fall inside its gate (the patch less a
3-pixel margin, so every hypothesis compares the same events) and, for each of 11 hypotheses
(null, the 8 one-pixel translations, +-``rotation_deg``), the image of that window seen through
the hypothesis. The score of a hypothesis is the squared difference between that image
(normalised by the window size) and the tracker's template; it is updated in O(1) per event and
hypothesis. When the best hypothesis beats the null one by the hysteresis fraction the tracker
moves (or rotates its template), blends the new window image into the template ("star": the
template follows the scene) and rebuilds its scores.

The centroid output is sub-pixel: an equiangular fit through the null score and the two
one-pixel neighbours along each axis, stamped with the mean time of the window's events (the
window's position is an average over that time, so the mean time removes the window's lag).

Tracker states: FREE, COLLECTING (filling the first window that becomes the template),
TRACKING. A grid of 16-pixel cells holds one bit per tracker whose gate overlaps it, so an event
far from every tracker costs one lookup.
"""

import math

import numpy as np

from vibes_ros.core.numba_config import kernel

FREE = 0
COLLECTING = 1
TRACKING = 2

#: Hypothesis translations (dx, dy) and rotation sign; index 0 is the null hypothesis.
HYPOTHESES = np.array([(0, 0, 0),
                       (1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0),
                       (1, 1, 0), (1, -1, 0), (-1, 1, 0), (-1, -1, 0),
                       (0, 0, 1), (0, 0, -1)], dtype=np.int64)
NUM_HYPOTHESES = len(HYPOTHESES)
#: Indices of the +x, -x, +y, -y hypotheses used for the sub-pixel fit.
PLUS_X, MINUS_X, PLUS_Y, MINUS_Y = 1, 2, 3, 4

#: Gate-occupancy cells are 2**CELL_SHIFT pixels wide: one lookup skips events near no tracker.
CELL_SHIFT = 4
#: Trackers per bank: one bit each in the occupancy cells.
MAX_TRACKERS = 63

#: Samples dtype: tracker id, window-mean time (ns), sub-pixel centroid.
SAMPLE_DTYPE = np.dtype([('id', '<i4'), ('t', '<i8'), ('x', '<f8'), ('y', '<f8')])


def gate_radius(patch_size):
    """Return the half-width of the square of events a tracker takes into its window.

    Every hypothesis must see the same events: one that pushed events out of the template
    would score better merely for comparing fewer of them, and the tracker would slide. The
    gate keeps 3 pixels inside the patch: one for a hypothesis, two for moves since an event
    joined the window.
    """
    return patch_size // 2 - 3


def lut_radius(patch_size):
    """Return the half-width of the hypothesis table (the gate plus two pixels of moves)."""
    return patch_size // 2 - 1


def hypothesis_lut(patch_size, rotation_deg):
    """Return the (H, G, G) table mapping a gate offset to a template index (-1 outside).

    Under hypothesis h an event at offset (lx, ly) from the centre is compared with the template
    pixel the scene point had before the motion h: (lx - dx, ly - dy), or rotated by -angle.
    """
    half = patch_size // 2
    radius = lut_radius(patch_size)
    side = 2 * radius + 1
    lut = np.full((NUM_HYPOTHESES, side, side), -1, dtype=np.int32)
    offsets = np.arange(-radius, radius + 1)
    ly, lx = np.meshgrid(offsets, offsets, indexing='ij')
    angle = math.radians(rotation_deg)
    for index, (dx, dy, spin) in enumerate(HYPOTHESES):
        if spin:
            cos_a, sin_a = math.cos(-spin * angle), math.sin(-spin * angle)
            tx = np.floor(cos_a * lx - sin_a * ly + 0.5).astype(np.int64)
            ty = np.floor(sin_a * lx + cos_a * ly + 0.5).astype(np.int64)
        else:
            tx, ty = lx - dx, ly - dy
        inside = (np.abs(tx) <= half) & (np.abs(ty) <= half)
        lut[index][inside] = ((ty + half) * patch_size + (tx + half))[inside]
    return lut


@kernel
def _added(template_value, count, inv_window):
    """Return the score change (T - (w+1)/W)^2 - (T - w/W)^2 of one event joining a pixel.

    ``inv_window`` is 1/W: a multiplication, where two divisions per hypothesis and event
    would dominate the tracker's time.
    """
    return ((2.0 * count + 1.0) * inv_window - 2.0 * template_value) * inv_window


@kernel
def _removed(template_value, count, inv_window):
    """Return the score change (T - (w-1)/W)^2 - (T - w/W)^2 of one event leaving a pixel."""
    return ((1.0 - 2.0 * count) * inv_window + 2.0 * template_value) * inv_window


@kernel
def _scatter_kernel(k, lut, radius, cx, cy, win_x, win_y, win_count, template, images, scores,
                    inv_window, clear):
    """Clear (clear=True) or build the hypothesis images of tracker k's window and its scores.

    Only pixels the window touches are visited, so a rebuild costs O(window x hypotheses).
    """
    if not clear:
        total = 0.0
        for q in range(template.shape[1]):
            total += template[k, q] * template[k, q]
        for h in range(lut.shape[0]):
            scores[k, h] = total
    for j in range(win_count[k]):
        lx = win_x[k, j] - cx[k] + radius
        ly = win_y[k, j] - cy[k] + radius
        if lx < 0 or ly < 0 or lx > 2 * radius or ly > 2 * radius:
            continue
        for h in range(lut.shape[0]):
            q = lut[h, ly, lx]
            if q < 0:
                continue
            if clear:
                images[k, h, q] = 0.0
            else:
                w = images[k, h, q]
                scores[k, h] += _added(template[k, q], w, inv_window)
                images[k, h, q] = w + 1.0


@kernel
def _rebuild_kernel(k, lut, radius, cx, cy, win_x, win_y, win_count, template, images, scores,
                    inv_window):
    _scatter_kernel(k, lut, radius, cx, cy, win_x, win_y, win_count, template, images, scores,
                    inv_window, False)


@kernel
def _clear_kernel(k, lut, radius, cx, cy, win_x, win_y, win_count, template, images, scores,
                  inv_window):
    _scatter_kernel(k, lut, radius, cx, cy, win_x, win_y, win_count, template, images, scores,
                    inv_window, True)


@kernel
def _mark_kernel(mask, k, cx, cy, gate, cell_shift, on):
    """Set (on) or clear bit k of the gate-occupancy cells covering tracker k's gate."""
    rows, cols = mask.shape
    bit = np.int64(1) << k
    row0 = max((cy - gate) >> cell_shift, 0)
    row1 = min((cy + gate) >> cell_shift, rows - 1)
    col0 = max((cx - gate) >> cell_shift, 0)
    col1 = min((cx + gate) >> cell_shift, cols - 1)
    for row in range(row0, row1 + 1):
        for col in range(col0, col1 + 1):
            if on:
                mask[row, col] |= bit
            else:
                mask[row, col] &= ~bit


@kernel
def _rotate_template_kernel(k, template, patch_size, angle, scratch):
    half = patch_size // 2
    cos_a, sin_a = math.cos(-angle), math.sin(-angle)
    for ty in range(patch_size):
        for tx in range(patch_size):
            ox, oy = tx - half, ty - half
            sx = cos_a * ox - sin_a * oy + half
            sy = sin_a * ox + cos_a * oy + half
            x0, y0 = int(math.floor(sx)), int(math.floor(sy))
            fx, fy = sx - x0, sy - y0
            value = 0.0
            for yy, wy in ((y0, 1.0 - fy), (y0 + 1, fy)):
                for xx, wx in ((x0, 1.0 - fx), (x0 + 1, fx)):
                    if 0 <= xx < patch_size and 0 <= yy < patch_size:
                        value += wx * wy * template[k, yy * patch_size + xx]
            scratch[ty * patch_size + tx] = value
    template[k, :] = scratch


@kernel
def _subpixel(minus, centre, plus):
    """Return the sub-pixel offset of the score minimum from the scores at -1, 0 and +1.

    An equiangular (V) fit: the difference score of thin event edges grows about linearly
    with the misalignment, where a parabola would pull offsets towards 0 and past +-0.5.
    """
    rise = max(minus, plus) - centre
    if rise <= 1e-12:
        return 0.0
    offset = 0.5 * (minus - plus) / rise
    return min(1.0, max(-1.0, offset))


@kernel
def _track_kernel(xs, ys, ts, mask, cell_shift, lut, hypotheses, gate, radius, patch_size,
                  window_size, angle,
                  template_update, hysteresis, sample_interval_ns,
                  status, cx, cy, orientation, win_x, win_y, win_t, win_head, win_count, win_tsum,
                  template, images, scores, last_event_t, last_sample_t, moves,
                  out_id, out_t, out_x, out_y, scratch):
    num_trackers = status.shape[0]
    inv_window = 1.0 / window_size
    n_pixels = patch_size * patch_size
    n_out = 0
    capacity = out_id.shape[0]
    for i in range(xs.shape[0]):
        x = np.int64(xs[i])
        y = np.int64(ys[i])
        t = ts[i]
        row = y >> cell_shift
        col = x >> cell_shift
        if row >= mask.shape[0] or col >= mask.shape[1]:
            continue
        candidates = mask[row, col]
        if candidates == 0:
            continue
        for k in range(num_trackers):
            if (candidates >> k) & 1 == 0 or status[k] == FREE:
                continue
            if abs(x - cx[k]) > gate or abs(y - cy[k]) > gate:
                continue
            lx = x - cx[k] + radius
            ly = y - cy[k] + radius
            last_event_t[k] = t
            head = win_head[k]
            if status[k] == COLLECTING:
                win_x[k, head] = x
                win_y[k, head] = y
                win_t[k, head] = t
                win_tsum[k] += t
                win_head[k] = head + 1 if head + 1 < window_size else 0
                win_count[k] += 1
                if win_count[k] == window_size:
                    template[k, :] = 0.0
                    for j in range(window_size):
                        q = lut[0, win_y[k, j] - cy[k] + radius, win_x[k, j] - cx[k] + radius]
                        if q >= 0:
                            template[k, q] += inv_window
                    _rebuild_kernel(k, lut, radius, cx, cy, win_x, win_y, win_count, template,
                                    images, scores, inv_window)
                    status[k] = TRACKING
                    last_sample_t[k] = t
                continue
            # the oldest event leaves the full window
            ox = win_x[k, head] - cx[k] + radius
            oy = win_y[k, head] - cy[k] + radius
            if 0 <= ox <= 2 * radius and 0 <= oy <= 2 * radius:
                for h in range(lut.shape[0]):
                    q = lut[h, oy, ox]
                    if q >= 0:
                        w = images[k, h, q]
                        scores[k, h] += _removed(template[k, q], w, inv_window)
                        images[k, h, q] = w - 1.0
            win_tsum[k] += t - win_t[k, head]
            win_x[k, head] = x
            win_y[k, head] = y
            win_t[k, head] = t
            win_head[k] = head + 1 if head + 1 < window_size else 0
            for h in range(lut.shape[0]):
                q = lut[h, ly, lx]
                if q >= 0:
                    w = images[k, h, q]
                    scores[k, h] += _added(template[k, q], w, inv_window)
                    images[k, h, q] = w + 1.0
            best = 0
            for h in range(1, lut.shape[0]):
                if scores[k, h] < scores[k, best]:
                    best = h
            if best != 0 and scores[k, best] < (1.0 - hysteresis) * scores[k, 0]:
                _clear_kernel(k, lut, radius, cx, cy, win_x, win_y, win_count, template,
                              images, scores, inv_window)
                if hypotheses[best, 2] != 0:
                    spin = hypotheses[best, 2] * angle
                    _rotate_template_kernel(k, template, patch_size, spin, scratch)
                    orientation[k] += spin
                else:
                    _mark_kernel(mask, k, cx[k], cy[k], gate, cell_shift, False)
                    cx[k] += hypotheses[best, 0]
                    cy[k] += hypotheses[best, 1]
                    _mark_kernel(mask, k, cx[k], cy[k], gate, cell_shift, True)
                moves[k] += 1
                # template <- (1 - u) template + u window, the window seen at the new state
                for q in range(n_pixels):
                    template[k, q] *= 1.0 - template_update
                for j in range(window_size):
                    q = lut[0, win_y[k, j] - cy[k] + radius, win_x[k, j] - cx[k] + radius] \
                        if (abs(win_x[k, j] - cx[k]) <= radius
                            and abs(win_y[k, j] - cy[k]) <= radius) else -1
                    if q >= 0:
                        template[k, q] += template_update * inv_window
                _rebuild_kernel(k, lut, radius, cx, cy, win_x, win_y, win_count, template,
                                images, scores, inv_window)
            if t - last_sample_t[k] >= sample_interval_ns and n_out < capacity:
                last_sample_t[k] = t
                out_id[n_out] = k
                out_t[n_out] = win_tsum[k] // window_size
                out_x[n_out] = cx[k] + _subpixel(scores[k, MINUS_X], scores[k, 0],
                                                 scores[k, PLUS_X])
                out_y[n_out] = cy[k] + _subpixel(scores[k, MINUS_Y], scores[k, 0],
                                                 scores[k, PLUS_Y])
                n_out += 1
    return n_out


class HasteTrackers:
    """A bank of HASTE trackers fed with time-ordered event arrays.

    ``HasteTrackers(capacity, haste_params, width, height)``; ``seed(k, x, y)`` starts tracker
    ``k`` at pixel (x, y); ``process(events) -> samples`` (SAMPLE_DTYPE, time-ordered per
    tracker); ``release(k)`` frees a tracker. Positions: ``cx``, ``cy`` (integer centres),
    ``status``. Events beyond ``width`` x ``height`` reach no tracker.
    """

    def __init__(self, capacity, haste_params, width=4096, height=4096):
        """Allocate ``capacity`` free trackers for a sensor of up to ``width`` x ``height``."""
        haste_params.validate()
        if not 1 <= capacity <= MAX_TRACKERS:
            raise ValueError(f'a tracker bank holds 1 to {MAX_TRACKERS} trackers, not {capacity}')
        self.mask = np.zeros(((height >> CELL_SHIFT) + 1, (width >> CELL_SHIFT) + 1), np.int64)
        self.params = haste_params
        size = haste_params.patch_size
        self.gate = gate_radius(size)
        self.radius = lut_radius(size)
        self.lut = hypothesis_lut(size, haste_params.rotation_deg)
        window = haste_params.window_size
        self.status = np.zeros(capacity, np.int64)
        self.cx = np.zeros(capacity, np.int64)
        self.cy = np.zeros(capacity, np.int64)
        self.orientation = np.zeros(capacity, np.float64)
        self.win_x = np.zeros((capacity, window), np.int64)
        self.win_y = np.zeros((capacity, window), np.int64)
        self.win_t = np.zeros((capacity, window), np.int64)
        self.win_head = np.zeros(capacity, np.int64)
        self.win_count = np.zeros(capacity, np.int64)
        self.win_tsum = np.zeros(capacity, np.int64)
        self.template = np.zeros((capacity, size * size), np.float64)
        self.images = np.zeros((capacity, NUM_HYPOTHESES, size * size), np.float64)
        self.scores = np.zeros((capacity, NUM_HYPOTHESES), np.float64)
        self.last_event_t = np.zeros(capacity, np.int64)
        self.last_sample_t = np.zeros(capacity, np.int64)
        self.moves = np.zeros(capacity, np.int64)
        self._scratch = np.zeros(size * size, np.float64)

    @property
    def capacity(self):
        """Return how many trackers the bank holds."""
        return self.status.shape[0]

    def seed(self, k, x, y, t_ns=0):
        """Start tracker ``k`` at pixel (x, y); it tracks once its first window is full."""
        self.release(k)
        self.status[k] = COLLECTING
        self.cx[k], self.cy[k] = int(round(x)), int(round(y))
        self.orientation[k] = 0.0
        self.win_head[k] = self.win_count[k] = self.win_tsum[k] = self.moves[k] = 0
        self.images[k] = 0.0
        _mark_kernel(self.mask, k, self.cx[k], self.cy[k], self.gate, CELL_SHIFT, True)
        self.last_event_t[k] = self.last_sample_t[k] = int(t_ns)

    def release(self, k):
        """Free tracker ``k``."""
        if self.status[k] != FREE:
            _mark_kernel(self.mask, k, self.cx[k], self.cy[k], self.gate, CELL_SHIFT, False)
        self.status[k] = FREE

    def process(self, events):
        """Feed time-ordered events to every tracker; return the centroid samples produced."""
        params = self.params
        if len(events):
            # per tracker at most one sample per event and per interval (and the first)
            span = int(events['t'][-1]) - int(events['t'][0])
            per_tracker = span // (params.sample_interval_us * 1000) + 2
            capacity = min(len(events), per_tracker) * self.capacity
        else:
            capacity = 0
        out_id = np.empty(capacity, np.int32)
        out_t = np.empty(capacity, np.int64)
        out_x = np.empty(capacity, np.float64)
        out_y = np.empty(capacity, np.float64)
        count = _track_kernel(
            events['x'], events['y'], events['t'], self.mask, CELL_SHIFT, self.lut, HYPOTHESES,
            self.gate, self.radius,
            params.patch_size, params.window_size, math.radians(params.rotation_deg),
            params.template_update, params.hysteresis, params.sample_interval_us * 1000,
            self.status, self.cx, self.cy, self.orientation, self.win_x, self.win_y, self.win_t,
            self.win_head, self.win_count, self.win_tsum, self.template, self.images,
            self.scores, self.last_event_t, self.last_sample_t, self.moves, out_id, out_t, out_x,
            out_y,
            self._scratch)
        samples = np.empty(count, SAMPLE_DTYPE)
        samples['id'], samples['t'] = out_id[:count], out_t[:count]
        samples['x'], samples['y'] = out_x[:count], out_y[:count]
        return samples
