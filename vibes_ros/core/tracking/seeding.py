"""Choose well-textured, well-spread tracker seeds from events and watch trackers for loss.

Texture score of a seed: the smaller eigenvalue of the structure tensor of the square-rooted
event-count image (Poisson counts made evenly noisy, so dense regions do not outweigh sparse
ones) summed over a window half as wide as the tracker's gate (Shi-Tomasi), so the seed carries
edges in both directions near its centre and can be tracked along x and y. A window as large as
the patch would also rank a spot between two stripes, whose edges lie at the gate's rim: its
tracker sees one axis only and reports no motion on the other.

Seeds cover the view: the candidates (the best pixel of each half-patch cell) are bucketed over a
grid of ``grid_columns`` x ``grid_rows`` cells, and the next seed always comes from the textured
cell that holds the fewest trackers (ties: its best remaining candidate), with a minimum
separation. Every cell whose texture allows gets a tracker before any gets a second, so every
textured region, and every depth plane in it, is tracked; best-first alone put all trackers on
the most textured plane.
"""

import heapq

import numpy as np

from vibes_ros.core.tracking.haste import FREE, gate_radius


def count_image(events, width, height):
    """Return the (height, width) float image of event counts."""
    flat = events['y'].astype(np.int64) * width + events['x']
    return np.bincount(flat, minlength=width * height).astype(np.float64).reshape(height, width)


def _box_sum(image, size):
    """Return the sum over a size x size box centred on each pixel (zero padded)."""
    half = size // 2
    padded = np.pad(image, half + 1)
    integral = padded.cumsum(0).cumsum(1)
    h, w = image.shape
    return (integral[size:size + h, size:size + w] - integral[:h, size:size + w]
            - integral[size:size + h, :w] + integral[:h, :w])


def texture_score(image, patch_size):
    """Return the per-pixel Shi-Tomasi score of ``patch_size`` patches of a count image."""
    total = image.sum()
    if total <= 0:
        return np.zeros_like(image)
    normalised = image / (total / image.size)
    gy, gx = np.gradient(normalised)
    sxx = _box_sum(gx * gx, patch_size)
    syy = _box_sum(gy * gy, patch_size)
    sxy = _box_sum(gx * gy, patch_size)
    trace, det = sxx + syy, sxx * syy - sxy * sxy
    return (0.5 * trace - np.sqrt(np.maximum(0.25 * trace * trace - det, 0.0))) / patch_size ** 2


def choose_seeds(image, count, patch_size, min_separation, border, min_score, exclude=(),
                 grid=(1, 1), min_relative_score=0.0):
    """Return up to ``count`` (x, y) seeds spread over ``grid`` (columns, rows) of cells.

    Seeds keep ``min_separation`` from ``exclude`` (running trackers, avoided spots) and each
    other; a cell's points in ``exclude`` count as its trackers (see the module docstring).
    A seed scores at least ``min_score`` and ``min_relative_score`` times the best candidate:
    a cell without texture of its own gets none (its best spot may see only noise).
    """
    score = texture_score(np.sqrt(image), gate_radius(patch_size) | 1)
    h, w = image.shape
    edge = max(border, patch_size // 2 + 2)
    # candidates: the best pixel of each cell of half a patch, so sorting stays cheap
    step = patch_size // 2         # patches are at least 8 pixels wide
    rows, cols = (h - 2 * edge) // step, (w - 2 * edge) // step
    if rows <= 0 or cols <= 0:
        return []
    cells = score[edge:edge + rows * step, edge:edge + cols * step].reshape(rows, step, cols, step)
    cells = cells.transpose(0, 2, 1, 3).reshape(rows, cols, step * step)
    best = cells.argmax(axis=2)
    values = np.take_along_axis(cells, best[..., None], axis=2)[..., 0]
    cell_row, cell_col = np.mgrid[0:rows, 0:cols]
    ys = edge + cell_row * step + best // step
    xs = edge + cell_col * step + best % step
    columns, grid_rows = grid
    textured = values.ravel() >= max(min_score, min_relative_score * values.max())
    order = np.flatnonzero(textured)[np.argsort(values.ravel()[textured])[::-1]]

    def grid_cell(x, y):
        # a point beyond the image (a tracker past the edge) counts for the nearest cell
        return (np.clip(x * columns // w, 0, columns - 1) * grid_rows
                + np.clip(y * grid_rows // h, 0, grid_rows - 1))

    cell_of = grid_cell(xs.ravel(), ys.ravel())
    # per grid cell its candidates, best last (popped first)
    candidates = [[] for _ in range(columns * grid_rows)]
    for flat in order[::-1]:
        candidates[cell_of[flat]].append(flat)
    chosen = [tuple(point) for point in exclude]
    trackers = np.zeros(columns * grid_rows, np.int64)
    if chosen:
        points = np.array(chosen).astype(np.int64).reshape(-1, 2)
        np.add.at(trackers, grid_cell(points[:, 0], points[:, 1]), 1)
    queue = [(trackers[cell], -values.flat[found[-1]], cell)
             for cell, found in enumerate(candidates) if found]
    heapq.heapify(queue)
    seeds = []
    separation2 = min_separation * min_separation
    while queue and len(seeds) < count:
        held, _, cell = heapq.heappop(queue)
        found = candidates[cell]
        while found:
            flat = found.pop()
            x, y = int(xs.flat[flat]), int(ys.flat[flat])
            if all((x - px) ** 2 + (y - py) ** 2 >= separation2 for px, py in chosen):
                seeds.append((x, y))
                chosen.append((x, y))
                held += 1
                break
        if found:
            heapq.heappush(queue, (held, -values.flat[found[-1]], cell))
    return seeds


#: A spot whose tracker was rejected is not seeded again for this long (ns of sensor time).
REJECTED_SPOT_NS = 2_000_000_000


class SeedKeeper:
    """Seed a HasteTrackers bank automatically (or from explicit seeds) and re-seed lost ones.

    ``update(trackers, events, width, height) -> list of re-seeded tracker ids``: call it after
    each packet has been tracked; it accumulates a count image, seeds once ``seed_events``
    arrived (or a tenth of them over ``seed_after_s``: a sparse scene), and re-seeds trackers
    that saw no event for ``lost_after_us``, drifted more than ``max_drift_px`` from their
    seed, or reached the sensor border. ``reject(trackers, k,
    t_ns)`` frees a tracker whose measurements disagree (weak texture, a slipped tracker); its
    spot is avoided for REJECTED_SPOT_NS.
    """

    def __init__(self, seeding_params, patch_size):
        """Watch trackers of ``patch_size`` pixels with SeedingParams ``seeding_params``."""
        seeding_params.validate()
        self.params = seeding_params
        self.patch_size = patch_size
        self.origin = {}
        self._image = None
        self._accumulated = 0
        self._accumulating_since = None
        self._rejected = []         # (x, y, until ns)

    def update(self, trackers, events, width, height, check_lost=True):
        """Seed or re-seed trackers from ``events``; return the ids that got a new seed.

        ``check_lost=False`` skips releasing lost trackers (a stream checks every few packets).
        """
        if not len(events):
            return []       # no time and no counts: nothing to decide on
        params = self.params
        if self._image is None:
            self._image = np.zeros((height, width), np.float64)
        now = int(events['t'][-1])
        if check_lost:
            for k in np.flatnonzero(self._lost(trackers, now, width, height)):
                trackers.release(int(k))
                self.origin.pop(int(k), None)
        free = [int(k) for k in np.flatnonzero(trackers.status == FREE)]
        if not free:
            return []
        if not params.seeds:
            # the count image is only needed while a tracker waits for a seed
            self._image += count_image(events, width, height)
            self._accumulated += len(events)
            if self._accumulating_since is None:
                self._accumulating_since = int(events['t'][0])
        if params.seeds:
            # explicit seeds: tracker k always restarts at seed k
            free = [k for k in free if k < len(params.seeds)]
            seeds = [tuple(params.seeds[k]) for k in free]
        else:
            waited = now - self._accumulating_since >= params.seed_after_s * 1e9
            if self._accumulated < params.seed_events and not (
                    waited and self._accumulated >= params.seed_events // 10):
                return []
            self._rejected = [spot for spot in self._rejected if spot[2] > now]
            exclude = [(int(trackers.cx[k]), int(trackers.cy[k]))
                       for k in range(trackers.capacity) if trackers.status[k] != FREE]
            exclude += [(x, y) for x, y, _ in self._rejected]
            seeds = choose_seeds(self._image, len(free), self.patch_size, params.min_separation,
                                 params.border, params.min_score, exclude,
                                 (params.grid_columns, params.grid_rows),
                                 params.min_relative_score)
            self._image[:] = 0.0
            self._accumulated = 0
            self._accumulating_since = None
        started = []
        for k, (x, y) in zip(free, seeds):
            trackers.seed(k, x, y, now)
            self.origin[k] = (x, y)
            started.append(k)
        return started

    def reject(self, trackers, k, t_ns):
        """Free tracker ``k`` and avoid its spot for a while (explicit seeds restart there)."""
        if not self.params.seeds:
            self._rejected.append((int(trackers.cx[k]), int(trackers.cy[k]),
                                   int(t_ns) + REJECTED_SPOT_NS))
        trackers.release(k)
        self.origin.pop(k, None)

    def _lost(self, trackers, now, width, height):
        """Return the mask of started trackers that are silent, drifted or at the border."""
        params = self.params
        started = trackers.status != FREE
        origin = np.zeros((trackers.capacity, 2))
        for k, point in self.origin.items():
            origin[k] = point
        drift2 = (trackers.cx - origin[:, 0]) ** 2 + (trackers.cy - origin[:, 1]) ** 2
        half = self.patch_size // 2 + 2
        outside = ((trackers.cx < half) | (trackers.cx >= width - half)
                   | (trackers.cy < half) | (trackers.cy >= height - half))
        silent = now - trackers.last_event_t > params.lost_after_us * 1000
        drifted = (params.max_drift_px > 0.0) & (drift2 > params.max_drift_px ** 2)
        return started & (silent | drifted | outside)
