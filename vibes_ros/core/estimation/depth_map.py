"""A dense relative-depth map: per tile, the amplitude scale that makes its events sharpest.

Beyond the paper, which measures depth at its trackers only. With frequency and phase from the
filter, every part of the view moves by s times the global plane's motion, s the inverse-depth
ratio of that part to the dominant plane (a translating camera). The events are moved back by
s times the plane for each s of a logarithmic grid (estimation/refine.py's sharpness of the
image of warped events); per tile, the image's variance over its mean (the index of dispersion:
events carried in from a blurred neighbour do not raise it, as they would the variance) gives a
sharpness curve, whose peak (a parabola through the best grid point and its neighbours in log s)
is the tile's scale. Confidence: 1 - (the curve's lowest) / (its peak), how much sharper the
best scale is than the worst; it is 0 where the peak lies on the grid's edge or where the tile
holds more than IMPORTED times its own events at the peak (a textureless tile that neighbours'
events sharpen). The scales are divided by the median scale of the confident tiles within
DOMINANT_TOLERANCE of 1, so the dominant plane reads 1 whatever small bias the global plane
carries.

``DepthMapper`` keeps the latest events and computes maps in a worker process at the lowest
priority, at most one at a time: a stream hands it work and never waits for it.
"""

import concurrent.futures
import dataclasses
import math
import multiprocessing
import os
import signal
from concurrent.futures.process import BrokenProcessPool

import numpy as np

from vibes_ros.core.compensation import EventWarp
from vibes_ros.core.events import empty_events, EventsByBox
from vibes_ros.core.estimation.refine import parabola_vertex
from vibes_ros.core.processes import exit_with_parent

#: Scales searched, relative to the global plane: 1/4 to 4, 2^(1/8) apart.
DEPTH_SCALES = 2.0 ** np.arange(-2.0, 2.0 + 1e-9, 0.125)
#: Confidence from which a tile's scale counts.
CONFIDENT = 0.8
#: A tile holding more than this many times its own events at its peak is not trusted.
IMPORTED = 1.25
#: Tiles whose scale lies this close to 1 are taken as the dominant plane's.
DOMINANT_TOLERANCE = 0.15
#: Side of the square of events around a track whose sharpest scale is the track's.
TRACK_TILE_PX = 40
#: Niceness of the worker process: the stream always comes first.
WORKER_NICE = 19


@dataclasses.dataclass(frozen=True)
class DepthMap:
    """Per tile: ``scale`` (rows, cols) float32, NaN where unknown, and ``confidence``.

    ``scale`` is the tile's amplitude over the dominant plane's: its inverse-depth ratio
    Z_plane / Z_tile (2: twice as near); tile (r, c) covers pixels [r tile, (r + 1) tile) x
    [c tile, (c + 1) tile). ``t_ns``: the latest event used.
    """

    scale: np.ndarray
    confidence: np.ndarray
    tile: int
    t_ns: int = 0

    @property
    def confident(self):
        """Return the mask of tiles whose scale counts."""
        return confident(self.scale, self.confidence)

    @property
    def shown(self):
        """Return the (rows, cols) float32 scales of the confident tiles, NaN elsewhere."""
        return np.where(self.confident, self.scale, np.nan).astype(np.float32)


def confident(scale, confidence):
    """Return where a (scale, confidence) pair counts: a known scale at CONFIDENT or above."""
    return np.isfinite(scale) & (confidence >= CONFIDENT)


def tile_statistics(image, tile):
    """Return (mean, variance) of each whole ``tile`` x ``tile`` block of ``image``."""
    rows, cols = image.shape[0] // tile, image.shape[1] // tile
    blocks = image[:rows * tile, :cols * tile].reshape(rows, tile, cols, tile)
    return blocks.mean(axis=(1, 3)), blocks.var(axis=(1, 3))


def tile_scales(events, t_ref_ns, theta_ref, omega, plane, width, height, tile,
                scales=DEPTH_SCALES):
    """Return (scale, confidence) per tile, the scale over ``plane``'s (not normalised)."""
    # no events, no motion or no whole tile need no case of their own: every tile reads unknown
    plane = np.asarray(plane, np.float64).reshape(-1, 4)
    return scales_of_images(scale_images(events, t_ref_ns, theta_ref, omega, plane, width,
                                         height, scales), tile, scales)


def scale_images(events, t_ref_ns, theta_ref, omega, plane, width, height,
                 scales=DEPTH_SCALES):
    """Return the images of ``events`` moved back by 0 and by each of ``scales`` x ``plane``."""
    warp = EventWarp(events, t_ref_ns, theta_ref, omega, len(plane), width, height)
    return [warp.image(scale * plane) for scale in (0.0, *scales)]


def scales_of_images(images, tile, scales=DEPTH_SCALES):
    """Return (scale, confidence) per tile of :func:`scale_images`' images (module docstring)."""
    own, _ = tile_statistics(images[0], tile)
    found = np.full(own.shape, np.nan)
    confidence = np.zeros(own.shape)
    means, curves = [], []
    for image in images[1:]:
        mean, variance = tile_statistics(image, tile)
        means.append(mean)
        # a tile without events is all zeros: its curve reads 0
        curves.append(variance / np.maximum(mean, 1e-300))
    means, curves = np.stack(means), np.stack(curves)             # (S, rows, cols)
    best = curves.argmax(axis=0)
    log_scales = np.log(scales)
    # a peak inside the grid is above the first scale's curve, so above 0
    for r, c in zip(*np.nonzero((best > 0) & (best < len(scales) - 1))):
        peak = curves[best[r, c], r, c]
        if means[best[r, c], r, c] > IMPORTED * own[r, c]:
            continue
        found[r, c] = math.exp(parabola_vertex(curves[:, r, c], log_scales))
        confidence[r, c] = 1.0 - curves[:, r, c].min() / peak
    return found, confidence


def depth_map(events, t_ref_ns, theta_ref, omega, plane, width, height, tile,
              scales=DEPTH_SCALES):
    """Return the DepthMap of ``events`` under the (K, 4) global ``plane`` (module docstring).

    ``t_ref_ns``, ``theta_ref``, ``omega``: the filter's phase reference, as for compensation.
    """
    if tile < 4:
        raise ValueError(f'a depth tile needs at least 4 pixels, got {tile}')
    found, confidence = tile_scales(events, t_ref_ns, theta_ref, omega, plane, width, height,
                                    tile, scales)
    return DepthMap(dominant_normalised(found, confidence).astype(np.float32),
                    confidence.astype(np.float32), tile,
                    int(events['t'][-1]) if len(events) else 0)


def dominant_normalised(found, confidence):
    """Return tile scales over the median of the confident ones within DOMINANT_TOLERANCE of 1.

    Unchanged where no tile is such (no dominant plane to refer to).
    """
    dominant = confident(found, confidence) & (np.abs(found - 1.0) <= DOMINANT_TOLERANCE)
    if dominant.any():
        return found / np.median(found[dominant])
    return found


def track_scales(events, t_ref_ns, theta_ref, omega, plane, tracks, width, height,
                 side=TRACK_TILE_PX):
    """Return ``{track id: (scale, std)}`` of the events in a ``side`` px square on each track.

    The scale (over ``plane``'s, as a tile's) of the events that fired there; std: half the
    difference of the scales of the window's two halves in time (two independent estimates).
    Tracks whose square is not confident are left out. ``tracks``: (id, x, y) each.
    """
    plane = np.asarray(plane, np.float64).reshape(-1, 4)
    out = {}
    if not np.any(plane):
        return out
    half = side // 2
    boxes = EventsByBox(events)
    for k, x, y in tracks:
        x0, y0 = int(round(x)) - half, int(round(y)) - half
        if x0 < 0 or y0 < 0 or x0 + side > width or y0 + side > height:
            continue
        local = boxes.inside(x0, y0, x0 + side, y0 + side)
        local['x'] -= x0
        local['y'] -= y0
        # the whole window's images are the sums of its two halves'
        halves = [scale_images(part, t_ref_ns, theta_ref, omega, plane, side, side)
                  for part in (local[:len(local) // 2], local[len(local) // 2:])]
        found = []
        for images in ([a + b for a, b in zip(*halves)], *halves):
            scale, confidence = scales_of_images(images, side)
            found.append(scale[0, 0] if confident(scale, confidence)[0, 0] else math.nan)
        if all(math.isfinite(value) for value in found):
            out[int(k)] = (float(found[0]), 0.5 * abs(found[1] - found[2]))
    return out


def from_image(scale, width):
    """Return the DepthMap of a (rows, cols) per-tile image as /vibes/depth carries it.

    ``width``: the sensor's, for the tile size; finite tiles are the confident ones.
    """
    scale = np.asarray(scale, np.float32)
    return DepthMap(scale, np.isfinite(scale).astype(np.float32), int(width) // scale.shape[1])


class DepthMapper:
    """Keep the latest ``depth.window_s`` of events; a DepthMap every ``depth.period_s`` beside.

    ``add(events)`` after each packet; ``request(estimate)`` hands the worker a map of the
    window under a MotionEstimate when one is due and the worker is idle (never waits);
    ``collect()`` returns a finished DepthMap once (else None). ``background=False`` computes
    in the calling thread (tests, offline tools). The worker is a spawned process: a script
    that maps in the background keeps its own work under ``if __name__ == '__main__':``.
    """

    def __init__(self, depth_params, width, height, background=True):
        """Map a ``width`` x ``height`` sensor with DepthParams ``depth_params``."""
        depth_params.validate()
        self.width, self.height, self.tile = int(width), int(height), depth_params.tile_px
        self.window_ns = int(depth_params.window_s * 1e9)
        self.period_ns = int(depth_params.period_s * 1e9)
        self._chunks = []
        self._next_ns = None
        self._job = None
        self._executor = _start_executor() if background else None
        #: Maps computed, requests skipped because the worker was busy, and workers restarted
        #: (one that died, say of a signal or the out-of-memory killer, is replaced).
        self.computed = 0
        self.skipped = 0
        self.restarts = 0

    def add(self, events):
        """Keep ``events`` (time-ordered) in the window."""
        if len(events) == 0:
            return
        self._chunks.append(events)
        horizon = int(events['t'][-1]) - self.window_ns
        while int(self._chunks[0]['t'][-1]) < horizon:
            self._chunks.pop(0)

    def window(self):
        """Return the events of the window, oldest first."""
        return joined(self._chunks)

    def due(self):
        """Return whether a map is due (a period of events passed since the last request)."""
        return bool(self._chunks) and (
            self._next_ns is None or int(self._chunks[-1]['t'][-1]) >= self._next_ns)

    def request(self, estimate):
        """Start a map under ``estimate`` if one is due and the worker is idle; return whether."""
        if estimate is None or not self.due():
            return False
        if self._job is not None and not self._job.done():
            self.skipped += 1
            return False
        self._next_ns = int(self._chunks[-1]['t'][-1]) + self.period_ns
        # the worker joins the packets: the stream only hands over the list
        args = (list(self._chunks), estimate.t_ns, estimate.theta, estimate.omega,
                estimate.plane, self.width, self.height, self.tile)
        if self._executor is None:
            self._job = concurrent.futures.Future()
            self._job.set_result(_map_of_chunks(*args))
        else:
            try:
                self._job = self._executor.submit(_map_of_chunks, *args)
            except BrokenProcessPool:
                self._restart()
                self._job = self._executor.submit(_map_of_chunks, *args)
        return True

    def collect(self):
        """Return the finished DepthMap once, or None while none is ready (or its worker died)."""
        if self._job is None or not self._job.done():
            return None
        job, self._job = self._job, None
        try:
            depth = job.result()
        except BrokenProcessPool:
            self._restart()
            return None
        self.computed += 1
        return depth

    def _restart(self):
        """Replace a worker process that died."""
        self.restarts += 1
        self._executor.shutdown(wait=False)
        self._executor = _start_executor()

    def wait(self, timeout=None):
        """Block until a running map finishes (offline tools)."""
        if self._job is not None:
            concurrent.futures.wait([self._job], timeout)

    def close(self):
        """Stop the worker at once: a map or warm-up still running would only be dropped.

        Waiting for it held a node's Ctrl-C for seconds (the worker runs at WORKER_NICE, so
        on a busy machine for longer than launch's 5 s before SIGTERM).
        """
        if self._executor is not None:
            # ProcessPoolExecutor ends its workers only between jobs (before Python 3.14)
            for worker in list((self._executor._processes or {}).values()):
                worker.terminate()
            self._executor.shutdown(wait=True, cancel_futures=True)


def joined(chunks):
    """Return event arrays ``chunks`` joined into one (empty without any)."""
    if not chunks:
        return empty_events(0)
    # concatenating the raw bytes avoids numpy's slow structured-dtype promotion
    return np.concatenate([np.ascontiguousarray(chunk).view(np.uint8)
                           for chunk in chunks]).view(chunks[0].dtype)


def _map_of_chunks(chunks, *args):
    """Return the depth_map of the joined ``chunks`` (the worker's job)."""
    return depth_map(joined(chunks), *args)


def _start_executor():
    """Return a one-process pool whose worker has started loading its kernels."""
    # a process of its own, at the lowest priority: the map never takes the stream's GIL
    # or its cores' time (spawned, not forked: a node's DDS threads must not be copied)
    executor = concurrent.futures.ProcessPoolExecutor(
        1, multiprocessing.get_context('spawn'), initializer=_start_worker)
    # start the process and load its kernels now, not when the first map is due
    executor.submit(_warm_up)
    return executor


def _warm_up():
    """Compile (or load) the warp kernel in the worker."""
    events = empty_events(1)
    EventWarp(events, 0, 0.0, 1.0, 1, 4, 4).image(np.zeros((1, 4)))


def _start_worker():
    """Run the worker process at WORKER_NICE, ended by its parent, never by Ctrl-C."""
    # Ctrl-C reaches the whole process group: the parent stops the worker, or its exit does
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    exit_with_parent()
    os.setpriority(os.PRIO_PROCESS, os.getpid(), WORKER_NICE)
