"""A from-scratch HASTE tracker (HasteDifferenceStar) that shares nothing with the package.

Its own hypothesis list and geometry, every score recomputed from the whole window for every
event, numpy image rotation: slow and obvious, the oracle of vibes_ros.core.tracking.haste.
Conventions (the package's documented ones): pixel offsets (x right, y down) from the tracker
centre; a rotation by phi maps (x, y) to (x cos phi - y sin phi, x sin phi + y cos phi); the
hypotheses are, in this order, the null motion, +x, -x, +y, -y, the four diagonals (+x+y, +x-y,
-x+y, -x-y) and the rotations by +angle and -angle (ties go to the earliest).
"""

import collections
import math

import numpy as np

#: (dx, dy, rotation in units of the angle), in the documented order.
MOTIONS = ((0, 0, 0), (1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0),
           (1, 1, 0), (1, -1, 0), (-1, 1, 0), (-1, -1, 0), (0, 0, 1), (0, 0, -1))


def template_pixel(motion, angle, offset_x, offset_y, patch_size):
    """Return the flat template index a scene point had before ``motion``, or None outside.

    ``offset_x``, ``offset_y``: arrays of event offsets from the centre. Offsets farther than
    half the patch less one pixel are outside every hypothesis (the package's table size).
    """
    half = patch_size // 2
    reach = half - 1
    offset_x = np.asarray(offset_x, np.int64)
    offset_y = np.asarray(offset_y, np.int64)
    dx, dy, turns = motion
    if turns:
        # undo the rotation: multiply by exp(-i turns angle) as a complex number
        undo = complex(math.cos(turns * angle), -math.sin(turns * angle))
        before = (offset_x + 1j * offset_y) * undo
        source_x = np.floor(before.real + 0.5).astype(np.int64)
        source_y = np.floor(before.imag + 0.5).astype(np.int64)
    else:
        source_x, source_y = offset_x - dx, offset_y - dy
    valid = ((np.abs(offset_x) <= reach) & (np.abs(offset_y) <= reach)
             & (np.abs(source_x) <= half) & (np.abs(source_y) <= half))
    index = (source_y + half) * patch_size + (source_x + half)
    return np.where(valid, index, -1)


def hypothesis_table(patch_size, rotation_deg):
    """Return the (11, G, G) table of template indices (-1 outside), G = patch_size - 1."""
    reach = patch_size // 2 - 1
    offsets = np.arange(-reach, reach + 1)
    offset_y, offset_x = np.meshgrid(offsets, offsets, indexing='ij')
    angle = math.radians(rotation_deg)
    return np.stack([template_pixel(motion, angle, offset_x, offset_y, patch_size)
                     for motion in MOTIONS])


def rotated(image, angle):
    """Return the square ``image`` rotated by ``angle`` about its centre (bilinear, 0 outside)."""
    size = image.shape[0]
    half = size // 2
    ty, tx = np.mgrid[0:size, 0:size]
    # the new pixel at p shows what the old image had at R(-angle) p
    c, s = math.cos(angle), math.sin(angle)
    source_x = c * (tx - half) + s * (ty - half) + half
    source_y = -s * (tx - half) + c * (ty - half) + half
    left, top = np.floor(source_x).astype(np.int64), np.floor(source_y).astype(np.int64)
    out = np.zeros_like(image)
    for corner_x, weight_x in ((left, 1.0 - (source_x - left)), (left + 1, source_x - left)):
        for corner_y, weight_y in ((top, 1.0 - (source_y - top)), (top + 1, source_y - top)):
            inside = ((corner_x >= 0) & (corner_x < size) & (corner_y >= 0)
                      & (corner_y < size))
            values = image[np.clip(corner_y, 0, size - 1), np.clip(corner_x, 0, size - 1)]
            out += np.where(inside, weight_x * weight_y * values, 0.0)
    return out


def equiangular_offset(score_minus, score_centre, score_plus):
    """Return the offset of a V's vertex through scores at -1, 0, +1, clipped to [-1, 1]."""
    steeper = max(score_minus, score_plus)
    if steeper - score_centre <= 1e-12:
        return 0.0
    return float(np.clip((score_minus - score_plus) / (2.0 * (steeper - score_centre)), -1, 1))


class HasteTracker:
    """One tracker: feed events with :meth:`feed`; read ``samples``, ``x``, ``y``, ``angle``."""

    def __init__(self, x, y, patch_size, window_size, rotation_deg, template_update,
                 hysteresis, sample_interval_ns, t0=0):
        """Start at pixel (x, y) with the given HASTE settings."""
        self.x, self.y = int(x), int(y)
        self.size, self.window_size = patch_size, window_size
        self.step = math.radians(rotation_deg)
        self.update, self.hysteresis = template_update, hysteresis
        self.interval = sample_interval_ns
        self.gate = patch_size // 2 - 3
        self.window = collections.deque()
        self.template = None
        #: Rotation of the scene accumulated by the template (radians).
        self.angle = 0.0
        #: Hypothesis index chosen at each move, in order.
        self.moves = []
        #: Smallest relative score gap of any decision (near 0: a rounding error could flip it).
        self.margin = math.inf
        self.last_sample = t0
        #: (window-mean time, x, y) per sample.
        self.samples = []

    def image(self, motion, offsets=None):
        """Return the window's event counts per template pixel under ``motion``, flattened."""
        xs, ys = self.offsets() if offsets is None else offsets
        index = template_pixel(motion, self.step, xs, ys, self.size)
        return np.bincount(index[index >= 0], minlength=self.size ** 2).astype(np.float64)

    def offsets(self):
        """Return the x and y offsets of the window's events from the centre."""
        window = np.array(self.window, np.int64).reshape(-1, 3)
        return window[:, 0] - self.x, window[:, 1] - self.y

    def scores(self):
        """Return the squared difference of every hypothesis' normalised image and the template."""
        offsets = self.offsets()
        return np.array([np.sum((self.template - self.image(motion, offsets)
                                 / self.window_size) ** 2) for motion in MOTIONS])

    def _note_margin(self, scores, best, moved):
        """Keep the closest call: how near the decision came to going another way."""
        threshold = (1.0 - self.hysteresis) * scores[0]
        gaps = [abs(scores[best] - threshold)] if best else []
        if moved:
            others = np.delete(scores, best)
            gaps.append(others.min() - scores[best])
        if gaps and scores[0] > 0:
            self.margin = min(self.margin, min(gaps) / scores[0])

    def feed(self, x, y, t):
        """Process one event."""
        x, y, t = int(x), int(y), int(t)
        if abs(x - self.x) > self.gate or abs(y - self.y) > self.gate:
            return
        self.window.append((x, y, t))
        if self.template is None:
            if len(self.window) == self.window_size:
                self.template = self.image(MOTIONS[0]) / self.window_size
                self.last_sample = t
            return
        if len(self.window) > self.window_size:
            self.window.popleft()
        scores = self.scores()
        best = int(np.argmin(scores))
        moved = bool(best) and scores[best] < (1.0 - self.hysteresis) * scores[0]
        self._note_margin(scores, best, moved)
        if moved:
            self.moves.append(best)
            dx, dy, turns = MOTIONS[best]
            if turns:
                rotation = turns * self.step
                flat = rotated(self.template.reshape(self.size, self.size), rotation)
                self.template = flat.ravel()
                self.angle += rotation
            else:
                self.x, self.y = self.x + dx, self.y + dy
            self.template = ((1.0 - self.update) * self.template
                             + self.update * self.image(MOTIONS[0]) / self.window_size)
            scores = self.scores()
        if t - self.last_sample >= self.interval:
            self.last_sample = t
            mean_t = sum(event[2] for event in self.window) // self.window_size
            self.samples.append((mean_t, self.x + equiangular_offset(scores[2], scores[0],
                                                                     scores[1]),
                                 self.y + equiangular_offset(scores[4], scores[0], scores[3])))
