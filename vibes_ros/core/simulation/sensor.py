"""ESIM-style event sensor: per-pixel log-intensity references and level crossings.

Each pixel keeps a reference log intensity ``L_ref`` and its last rendered log intensity. When a
new render sample arrives, every crossing of ``L_ref + n C_on`` (ON) or ``L_ref - n C_off`` (OFF)
between the two samples becomes one event, its time linearly interpolated between the samples;
the reference moves by one threshold per crossing. Thresholds differ per pixel (Gaussian
mismatch); a crossing within the refractory period after the pixel's last event is dropped (and
counted) while the reference still follows the signal. Background activity is added separately
by :func:`background_activity`.

The renderer samples each plane's texture bilinearly at the inverse-mapped pixel position and
composites the planes front to back (a one-pixel feather at plane borders stands in for partial
pixel coverage). It writes K samples per pixel into one buffer, which the crossing kernel then
turns into events, pixel by pixel.
"""

import dataclasses
import typing

import numpy as np

from vibes_ros.core.numba_config import kernel

#: Reference times before the first event (ns): far enough in the past to never be refractory.
NEVER_NS = -1.0e18


class SensorConfigError(ValueError):
    """Sensor parameters out of range."""


@dataclasses.dataclass(frozen=True)
class SensorConfig:
    """Event pixel parameters (log-intensity thresholds, refractory period, noise rates)."""

    contrast_on: float = 0.25
    contrast_off: float = 0.25
    #: Standard deviation of the per-pixel threshold mismatch (log units).
    contrast_sigma: float = 0.03
    #: Thresholds are clipped below at this value (log units).
    contrast_min: float = 0.05
    refractory_ns: int = 20_000
    #: Mean background-activity rate per pixel and polarity (Hz).
    noise_on_hz: float = 0.05
    noise_off_hz: float = 0.05
    #: Log-normal spread (sigma of the log) of the per-pixel noise rates.
    noise_rate_sigma: float = 0.5

    def __post_init__(self):
        """Reject thresholds and rates outside their ranges."""
        if not (self.contrast_on > 0 and self.contrast_off > 0 and self.contrast_min > 0):
            message = (f'contrast thresholds must be positive, got on={self.contrast_on}, '
                       f'off={self.contrast_off}, min={self.contrast_min}')
            raise SensorConfigError(message)
        if self.contrast_sigma < 0 or self.refractory_ns < 0 or self.noise_rate_sigma < 0:
            message = 'contrast_sigma, refractory_ns and noise_rate_sigma must be >= 0'
            raise SensorConfigError(message)
        if self.noise_on_hz < 0 or self.noise_off_hz < 0:
            message = f'noise rates must be >= 0, got {self.noise_on_hz}, {self.noise_off_hz}'
            raise SensorConfigError(message)

    def to_dict(self):
        """Return the sensor parameters as a JSON-ready dict."""
        return dataclasses.asdict(self)


#: Largest change between neighbouring texels (relative) that still counts as flat texture.
FLAT_TOLERANCE = 1e-6


@dataclasses.dataclass
class PackedPlanes:
    """Plane textures packed for the kernels (near to far order)."""

    textures: np.ndarray      # float32, all textures flattened one after another
    flat_radius: np.ndarray   # float32, same layout: distance (texels) to non-flat texture
    offsets: np.ndarray       # int64 (P,), start of each texture in ``textures``
    widths: np.ndarray        # int64 (P,)
    heights: np.ndarray       # int64 (P,)
    feathers: np.ndarray      # float64 (P,), border feather in texels
    background: float         # linear intensity where no plane is hit


def flat_radius(texture):
    """Return, per texel, the distance in texels to the nearest texel that is not flat.

    A texel is flat when its 3x3 neighbourhood varies by at most :data:`FLAT_TOLERANCE`
    (relative); inside a flat disc the rendered value cannot change, so the renderer may reuse
    one sample for all samples of a chunk.
    """
    from scipy import ndimage

    texture = np.asarray(texture, dtype=np.float64)
    spread = ndimage.maximum_filter(texture, 3) - ndimage.minimum_filter(texture, 3)
    flat = spread <= FLAT_TOLERANCE * np.abs(texture)
    if flat.all():
        return np.full(texture.shape, np.float32(np.hypot(*texture.shape)))
    return ndimage.distance_transform_edt(flat).astype(np.float32)


def pack_planes(textures, feathers, background):
    """Pack a list of 2D float textures (and their flat radii) for the kernels."""
    flat = [np.ascontiguousarray(texture, dtype=np.float32).ravel() for texture in textures]
    sizes = np.array([part.size for part in flat], dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    radii = [flat_radius(texture).ravel() for texture in textures]
    return PackedPlanes(
        textures=np.concatenate(flat) if flat else np.zeros(0, np.float32),
        flat_radius=np.concatenate(radii) if radii else np.zeros(0, np.float32),
        offsets=offsets,
        widths=np.array([t.shape[1] for t in textures], dtype=np.int64),
        heights=np.array([t.shape[0] for t in textures], dtype=np.int64),
        feathers=np.asarray(feathers, dtype=np.float64),
        background=float(background))


@kernel(fast=True)
def _render_kernel(pixel_start, pixel_stop, ideal_x, ideal_y, textures, flat_radius, offsets,
                   widths, heights, feathers, transforms, bounds, background, gains,
                   previous_log, previous_gain, out_log, out_plane, out_unchanged):
    """Render log intensity and dominant plane (-1: background) of pixels over K samples.

    Row ``i - pixel_start`` of ``out_log`` / ``out_plane`` (n, K) holds pixel i. Planes are
    composited front to back; alpha ramps over ``feathers[j]`` texels at plane borders.
    ``bounds[j]`` bounds how far (texels) any pixel's texel position on plane j moves from
    sample 0 over the chunk (and since the previous sample when ``previous_log`` has one value
    per pixel). A pixel whose sample 0 sits that far inside flat texture and away from plane
    borders cannot change: it keeps the previous value (or its first sample) plus the gains.
    When the gains also equal ``previous_gain`` such a pixel's rows are not written at all and
    ``out_unchanged[row]`` is set: its samples all equal ``previous_log[i]``. Returns the number
    of pixels that kept their value.
    """
    static_pixels = 0
    has_previous = previous_log.shape[0] == ideal_x.shape[0]
    steady_gain = has_previous
    for k in range(gains.shape[0]):
        steady_gain = steady_gain and gains[k] == previous_gain
    for i in range(pixel_start, pixel_stop):
        px = ideal_x[i]
        py = ideal_y[i]
        row = i - pixel_start
        # Geometry at sample 0: does the pixel stay on flat texture of one opaque plane?
        settled = True
        front = -1
        for j in range(offsets.shape[0]):
            u = transforms[0, j, 0] * px + transforms[0, j, 1] * py + transforms[0, j, 2]
            v = transforms[0, j, 3] * px + transforms[0, j, 4] * py + transforms[0, j, 5]
            last_u = widths[j] - 1.0
            last_v = heights[j] - 1.0
            margin = bounds[j] + 2.0
            if u < -margin or v < -margin or u > last_u + margin or v > last_v + margin:
                continue
            inside = min(min(u, last_u - u), min(v, last_v - v))
            base = (offsets[j] + min(int(u), widths[j] - 2)
                    + min(int(v), heights[j] - 2) * widths[j])
            if inside < margin + feathers[j] or flat_radius[base] < margin:
                settled = False
            front = j
            break
        if settled:
            static_pixels += 1
        out_unchanged[row] = settled and steady_gain
        if settled and steady_gain:
            continue
        if settled and has_previous:
            for k in range(transforms.shape[0]):
                out_log[row, k] = previous_log[i] - previous_gain + gains[k]
                out_plane[row, k] = front
            continue
        for k in range(transforms.shape[0]):
            if settled and k > 0:
                out_log[row, k] = out_log[row, 0] - gains[0] + gains[k]
                out_plane[row, k] = out_plane[row, 0]
                continue
            value = 0.0
            remaining = 1.0
            best_weight = 0.0
            best_plane = -1
            for j in range(offsets.shape[0]):
                u = transforms[k, j, 0] * px + transforms[k, j, 1] * py + transforms[k, j, 2]
                v = transforms[k, j, 3] * px + transforms[k, j, 4] * py + transforms[k, j, 5]
                last_u = widths[j] - 1.0
                last_v = heights[j] - 1.0
                if u < 0.0 or v < 0.0 or u > last_u or v > last_v:
                    continue
                alpha = 1.0
                if feathers[j] > 0.0:
                    inside = min(min(u, last_u - u), min(v, last_v - v))
                    alpha = min(1.0, inside / feathers[j])
                u0 = min(int(u), widths[j] - 2)
                v0 = min(int(v), heights[j] - 2)
                fu = u - u0
                fv = v - v0
                base = offsets[j] + v0 * widths[j] + u0
                top = textures[base] * (1.0 - fu) + textures[base + 1] * fu
                bottom = (textures[base + widths[j]] * (1.0 - fu)
                          + textures[base + widths[j] + 1] * fu)
                weight = remaining * alpha
                value += weight * (top * (1.0 - fv) + bottom * fv)
                if weight > best_weight:
                    best_weight = weight
                    best_plane = j
                remaining -= weight
                if remaining <= 0.0:
                    break
            if remaining > best_weight:
                best_plane = -1
            value += remaining * background
            out_log[row, k] = np.log(value) + gains[k]
            out_plane[row, k] = best_plane
    return static_pixels


class RenderedSamples(typing.NamedTuple):
    """K render samples of n pixels: log intensity (n, K), dominant plane (n, K), static count.

    Rows where ``unchanged`` (n,) is set are not written: those pixels keep their previous value.
    """

    log: np.ndarray
    plane: np.ndarray
    static_pixels: int
    unchanged: np.ndarray


def motion_bounds(transforms, x_range, y_range):
    """Return per plane the largest texel displacement from sample 0 over a pixel box.

    The maps are affine, so the largest displacement over the box is at one of its corners.
    """
    corners = np.array([[x, y, 1.0] for x in x_range for y in y_range])
    texels = np.einsum('kpij,cj->kpci', transforms.reshape(transforms.shape[:2] + (2, 3)),
                       corners)
    return np.linalg.norm(texels - texels[:1], axis=-1).max(axis=(0, 2))


def render_samples(ideal_x, ideal_y, planes, transforms, gains, pixel_range=None,
                   previous=None):
    """Return the :class:`RenderedSamples` of K render samples of the pixels in ``pixel_range``.

    ``transforms`` (K, P, 6) maps ideal pixel coordinates to texel coordinates of each plane:
    u = t0 x + t1 y + t2, v = t3 x + t4 y + t5; ``gains`` (K,) is added to every log value.
    ``previous`` = (log (N,), transforms (P, 6), gain) of the sample before lets pixels on flat
    texture skip rendering altogether.
    """
    transforms = _check_transforms(transforms, planes)
    gains = np.ascontiguousarray(gains, dtype=np.float64)
    if transforms.ndim != 3 or gains.shape != (transforms.shape[0],):
        message = (f'transforms (K, P, 6) and gains (K,) must agree, got {transforms.shape} '
                   f'and {gains.shape}')
        raise ValueError(message)
    start, stop = pixel_range if pixel_range is not None else (0, ideal_x.shape[0])
    out_log = np.empty((stop - start, transforms.shape[0]), dtype=np.float64)
    out_plane = np.empty((stop - start, transforms.shape[0]), dtype=np.int8)
    out_unchanged = np.zeros(stop - start, dtype=np.bool_)
    if stop <= start:
        return RenderedSamples(out_log, out_plane, 0, out_unchanged)
    previous_log, previous_gain, checked = np.zeros(0), 0.0, transforms
    if previous is not None:
        previous_log, previous_transforms, previous_gain = previous
        checked = np.concatenate([transforms, _check_transforms(previous_transforms,
                                                                planes)[None]])
    x, y = ideal_x[start:stop], ideal_y[start:stop]
    bounds = motion_bounds(checked, (x.min(), x.max()), (y.min(), y.max()))
    static = _render_kernel(start, stop, ideal_x, ideal_y, planes.textures, planes.flat_radius,
                            planes.offsets, planes.widths, planes.heights, planes.feathers,
                            transforms, bounds, planes.background, gains, previous_log,
                            float(previous_gain), out_log, out_plane, out_unchanged)
    return RenderedSamples(out_log, out_plane, int(static), out_unchanged)


def render_log_intensity(ideal_x, ideal_y, planes, transforms, gain=0.0):
    """Return (log intensity (N,), dominant plane (N,)) of one sample; transforms (P, 6)."""
    rendered = render_samples(ideal_x, ideal_y, planes, np.asarray(transforms)[None],
                              np.array([gain], dtype=np.float64))
    return rendered.log[:, 0], rendered.plane[:, 0]


def _check_transforms(transforms, planes):
    """Return ``transforms`` as float64 C-contiguous after checking its plane count."""
    transforms = np.ascontiguousarray(transforms, dtype=np.float64)
    if transforms.shape[-2:] != (planes.offsets.shape[0], 6):
        message = (f'transforms must end in shape ({planes.offsets.shape[0]}, 6), '
                   f'got {transforms.shape}')
        raise ValueError(message)
    return transforms


@kernel(fast=True)
def _crossings_kernel(pixel_start, log, plane, unchanged, sample_t_ns, prev_t_ns, c_on, c_off,
                      refractory_ns, ref_log, prev_log, last_t_ns, out_pixel, out_t, out_p,
                      out_plane, dropped):
    """Generate the level crossings of pixels pixel_start + row over K rendered samples.

    ``log`` / ``plane`` (n, K) come from :func:`_render_kernel`; ``unchanged`` rows keep their
    previous value, so they cannot cross a level and are skipped. Returns (events written, rows
    done). A pixel is committed (state and events) only when all its events fit; rows done < n
    tells the caller to continue with fresh buffers.
    """
    count = 0
    samples = sample_t_ns.shape[0]
    capacity = out_t.shape[0]
    for row in range(log.shape[0]):
        if unchanged[row]:
            continue
        i = pixel_start + row
        ref = ref_log[i]
        last = prev_log[i]
        last_event = last_t_ns[i]
        t0 = prev_t_ns
        written = count
        refractory_drops = 0
        for k in range(samples):
            value = log[row, k]
            t1 = sample_t_ns[k]
            delta = value - last
            if delta > 0.0:
                threshold = c_on[i]
                polarity = 1
                step = threshold
            else:
                threshold = c_off[i]
                polarity = 0
                step = -threshold
            while (polarity == 1 and value - ref >= threshold) or \
                    (polarity == 0 and ref - value >= threshold):
                ref += step
                t_cross = t0 + (ref - last) / delta * (t1 - t0)
                if t_cross - last_event < refractory_ns:
                    refractory_drops += 1
                    continue
                if written >= capacity:
                    return count, row
                last_event = t_cross
                out_pixel[written] = i
                out_t[written] = np.int64(t_cross + 0.5)
                out_p[written] = polarity
                out_plane[written] = plane[row, k]
                written += 1
            last = value
            t0 = t1
        ref_log[i] = ref
        prev_log[i] = last
        last_t_ns[i] = last_event
        dropped[0] += refractory_drops
        count = written
    return count, log.shape[0]


@dataclasses.dataclass
class PixelState:
    """Per-pixel sensor state: references, last log intensity, last event time (ns)."""

    ref_log: np.ndarray
    prev_log: np.ndarray
    last_t_ns: np.ndarray
    t_ns: float

    @classmethod
    def start(cls, log_intensity, t_ns):
        """Return the state of a sensor that has just seen ``log_intensity`` at ``t_ns``."""
        log_intensity = np.asarray(log_intensity, dtype=np.float64)
        return cls(ref_log=log_intensity.copy(), prev_log=log_intensity.copy(),
                   last_t_ns=np.full(log_intensity.shape, NEVER_NS), t_ns=float(t_ns))


@dataclasses.dataclass
class EventBatch:
    """Events of one call, in pixel-major order: pixel index, time ns, polarity, plane."""

    pixel: np.ndarray
    t: np.ndarray
    p: np.ndarray
    plane: np.ndarray
    refractory_dropped: int


def generate_events(state, ideal_x, ideal_y, planes, transforms, gains, sample_t_ns,
                    c_on, c_off, refractory_ns, pixel_range=None, previous=None, capacity=None):
    """Advance ``state`` over render samples and return the :class:`EventBatch` of crossings.

    ``transforms`` (K, P, 6), ``gains`` (K,) and ``sample_t_ns`` (K,, increasing, after
    ``state.t_ns``) describe the K new samples; ``previous`` = (transforms (P, 6), gain) of the
    sample at ``state.t_ns`` lets flat pixels skip rendering. Only pixels in ``pixel_range``
    (start, stop) advance; the caller sets ``state.t_ns`` once all pixels have.
    """
    sample_t_ns = np.ascontiguousarray(sample_t_ns, dtype=np.float64)
    if transforms.shape[0] != sample_t_ns.shape[0]:
        message = (f'{transforms.shape[0]} transforms and {sample_t_ns.shape[0]} sample times '
                   'must agree')
        raise ValueError(message)
    if sample_t_ns.size and (sample_t_ns[0] <= state.t_ns or np.any(np.diff(sample_t_ns) <= 0)):
        message = 'sample times must increase and follow the state time'
        raise ValueError(message)
    start, stop = pixel_range if pixel_range is not None else (0, ideal_x.shape[0])
    if previous is not None:
        previous = (state.prev_log, *previous)
    rendered = render_samples(ideal_x, ideal_y, planes, transforms, gains, (start, stop),
                              previous)
    return crossings(state, rendered.log, rendered.plane, sample_t_ns, c_on, c_off,
                     refractory_ns, start, capacity, rendered.unchanged)


def crossings(state, log, plane, sample_t_ns, c_on, c_off, refractory_ns, pixel_start=0,
              capacity=None, unchanged=None):
    """Return the :class:`EventBatch` of level crossings of rendered samples; advance ``state``.

    ``log`` / ``plane`` (n, K) are the samples of pixels pixel_start .. pixel_start + n at
    ``sample_t_ns`` (K,); the previous sample of each pixel is in ``state``. Rows flagged in
    ``unchanged`` (n,) are skipped (their value did not change).
    """
    capacity = capacity or max(4096, 2 * log.shape[0])
    if unchanged is None:
        unchanged = np.zeros(log.shape[0], dtype=np.bool_)
    pieces = []
    dropped = np.zeros(1, dtype=np.int64)
    row = 0
    while row < log.shape[0]:
        out_pixel = np.empty(capacity, dtype=np.int32)
        out_t = np.empty(capacity, dtype=np.int64)
        out_p = np.empty(capacity, dtype=np.int8)
        out_plane = np.empty(capacity, dtype=np.int8)
        count, rows_done = _crossings_kernel(
            pixel_start + row, log[row:], plane[row:], unchanged[row:], sample_t_ns, state.t_ns,
            c_on, c_off, float(refractory_ns), state.ref_log, state.prev_log, state.last_t_ns,
            out_pixel, out_t, out_p, out_plane, dropped)
        pieces.append((out_pixel[:count], out_t[:count], out_p[:count], out_plane[:count]))
        if rows_done == 0:
            capacity *= 2
        row += rows_done
    if not pieces:
        pieces.append((np.zeros(0, np.int32), np.zeros(0, np.int64), np.zeros(0, np.int8),
                       np.zeros(0, np.int8)))
    return EventBatch(*(np.concatenate(column) for column in zip(*pieces)),
                      refractory_dropped=int(dropped[0]))


def pixel_thresholds(config, pixel_count, rng):
    """Return per-pixel (C_on, C_off) float64 arrays with Gaussian mismatch."""
    c_on = config.contrast_on + config.contrast_sigma * rng.standard_normal(pixel_count)
    c_off = config.contrast_off + config.contrast_sigma * rng.standard_normal(pixel_count)
    return (np.maximum(c_on, config.contrast_min), np.maximum(c_off, config.contrast_min))


def noise_rates(config, pixel_count, rng):
    """Return per-pixel (ON, OFF) background-activity rates in Hz (log-normal spread)."""
    spread = config.noise_rate_sigma
    # exp(sigma z - sigma^2 / 2) has mean one, so the mean rate is the configured one.
    factor_on = np.exp(spread * rng.standard_normal(pixel_count) - spread ** 2 / 2)
    factor_off = np.exp(spread * rng.standard_normal(pixel_count) - spread ** 2 / 2)
    return config.noise_on_hz * factor_on, config.noise_off_hz * factor_off


def background_activity(cumulative_on, cumulative_off, t_start_ns, t_stop_ns, rng):
    """Return (pixel, t_ns, polarity) of Poisson noise events in (t_start_ns, t_stop_ns].

    ``cumulative_on`` / ``cumulative_off`` are ``np.cumsum`` of the per-pixel rates (Hz): a
    pixel is drawn with probability proportional to its rate.
    """
    duration_s = (t_stop_ns - t_start_ns) * 1e-9
    pixels, times, polarities = [], [], []
    for polarity, cumulative in ((1, cumulative_on), (0, cumulative_off)):
        total = cumulative[-1] if cumulative.size else 0.0
        count = rng.poisson(total * duration_s) if total > 0 else 0
        pixel = np.searchsorted(cumulative, rng.uniform(0, total, count), side='right')
        pixels.append(np.minimum(pixel, cumulative.size - 1).astype(np.int32))
        times.append(rng.integers(t_start_ns + 1, t_stop_ns + 1, count, dtype=np.int64))
        polarities.append(np.full(count, polarity, dtype=np.int8))
    return np.concatenate(pixels), np.concatenate(times), np.concatenate(polarities)
