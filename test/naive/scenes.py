"""A small plain-numpy event generator: a textured plane translating sinusoidally, or spinning.

Log-intensity change detection per pixel (one reference level per pixel, contrast threshold C)
on a texture sampled through an 8x supersampled grid; crossing times are spread linearly inside
each render step. Used only by the estimation and tracking tests, which need known motion, not
realism.
"""

import dataclasses

import numpy as np

from vibes_ros.core.events import make_events

SUPERSAMPLE = 8


@dataclasses.dataclass(frozen=True)
class Motion:
    """Image displacement d(t) = (a_x sin(wt) + b_x cos(wt), a_y sin(wt) + b_y cos(wt))."""

    omega: float = 300.0
    a_x: float = 2.0
    b_x: float = 1.0
    a_y: float = -1.0
    b_y: float = 1.5

    def displacement(self, t_s):
        """Return (dx, dy) at times ``t_s`` (seconds)."""
        s, c = np.sin(self.omega * t_s), np.cos(self.omega * t_s)
        return self.a_x * s + self.b_x * c, self.a_y * s + self.b_y * c


def texture(width, height, seed=0, blobs=40, margin=12):
    """Return a supersampled log-intensity texture of random bright and dark blobs."""
    rng = np.random.default_rng(seed)
    side_x, side_y = (width + 2 * margin) * SUPERSAMPLE, (height + 2 * margin) * SUPERSAMPLE
    yy, xx = np.mgrid[0:side_y, 0:side_x] / SUPERSAMPLE
    image = np.full((side_y, side_x), 0.5)
    for _ in range(blobs):
        x0, y0 = rng.uniform(0, width + 2 * margin), rng.uniform(0, height + 2 * margin)
        sx, sy = rng.uniform(1.5, 4.0, size=2)
        image += rng.choice([-0.4, 0.4]) * (np.abs(xx - x0) < sx) * (np.abs(yy - y0) < sy)
    return np.log(np.clip(image, 0.05, None))


def render_events(width=96, height=72, seconds=0.4, motion=Motion(), seed=0, threshold=0.2,
                  step_s=5e-5, scale=None):
    """Return (events, log_texture) of the plane seen through ``motion``.

    ``scale`` (H, W) multiplies the displacement per pixel (depth planes); default 1.
    """
    margin = 12
    log_image = texture(width, height, seed, margin=margin)
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float64)
    factor = np.ones((height, width)) if scale is None else scale

    def sample(t_s):
        dx, dy = motion.displacement(t_s)
        sx = np.rint((xx - factor * dx + margin) * SUPERSAMPLE).astype(np.int64)
        sy = np.rint((yy - factor * dy + margin) * SUPERSAMPLE).astype(np.int64)
        return log_image[sy, sx]

    return _change_events(sample, seconds, seed, threshold, step_s), log_image


def render_rotating_events(size=49, seconds=0.3, rate_rad_s=1.0, spokes=9, seed=0,
                           threshold=0.1, step_s=5e-5):
    """Return the events of a spoked wheel spinning about the sensor's centre pixel.

    At time t the wheel is rotated by ``rate_rad_s * t``: pixel p shows the wheel at
    R(-phi) (p - c), with R(phi) (x, y) = (x cos phi - y sin phi, x sin phi + y cos phi). The
    wheel (``spokes`` bright and dark sectors between radii 3 and 14 px) is averaged over 4x4
    points per pixel, so an edge crossing a pixel fires over some time.
    """
    sub = (np.arange(4) + 0.5) / 4 - 0.5
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float64) - (size - 1) // 2
    xx = (xx[..., None, None] + sub[None, :]).reshape(size, size, -1)
    yy = (yy[..., None, None] + sub[:, None]).reshape(size, size, -1)
    radius = np.hypot(xx, yy)
    ring = (radius > 3.0) & (radius < 14.0)

    def sample(t_s):
        angle = np.arctan2(yy, xx) - rate_rad_s * t_s
        sectors = np.where(ring, np.sign(np.sin(spokes * angle)), 0.0)
        return np.log(0.5 + 0.15 * sectors.mean(axis=-1))

    return _change_events(sample, seconds, seed, threshold, step_s)


def _change_events(sample, seconds, seed, threshold, step_s):
    """Return time-ordered events of per-pixel log-intensity changes of ``sample(t_s)``."""
    rng = np.random.default_rng(seed + 1)
    reference = sample(0.0)
    chunks = []
    steps = int(seconds / step_s)
    for index in range(1, steps + 1):
        t_s = index * step_s
        level = sample(t_s)
        diff = level - reference
        count = np.floor(np.abs(diff) / threshold).astype(np.int64)
        rows, cols = np.nonzero(count)
        if rows.size == 0:
            continue
        n = count[rows, cols]
        polarity = (diff[rows, cols] > 0).astype(np.int8)
        reference[rows, cols] += np.sign(diff[rows, cols]) * n * threshold
        rows, cols, polarity = np.repeat(rows, n), np.repeat(cols, n), np.repeat(polarity, n)
        times = (t_s - step_s * rng.random(rows.size)) * 1e9
        chunks.append(make_events(cols, rows, polarity, times.astype(np.int64)))
    events = np.concatenate(chunks)
    return events[np.argsort(events['t'], kind='stable')]
