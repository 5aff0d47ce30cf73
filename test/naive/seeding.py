"""Plain oracles of seeding: the texture score (a loop over pixels and 2x2 eigenvalues) and
the seed choice (a loop over cells, written from the documented rule).

Share nothing with vibes_ros/core/tracking/seeding.py: their own gradient, window sums,
eigen-decomposition, candidate cells and grid bookkeeping.
"""

import math

import numpy as np


def texture_score(image, patch_size):
    """Return per pixel the smaller eigenvalue of the structure tensor over a patch_size box
    (clipped at the border) of ``image`` scaled to mean 1, divided by patch_size squared."""
    image = np.asarray(image, np.float64)
    h, w = image.shape
    if image.sum() <= 0:
        return np.zeros((h, w))
    scaled = image * (h * w) / image.sum()
    gx, gy = np.zeros((h, w)), np.zeros((h, w))
    for y in range(h):
        for x in range(w):
            # central differences inside, one-sided at the border
            left, right = max(x - 1, 0), min(x + 1, w - 1)
            top, bottom = max(y - 1, 0), min(y + 1, h - 1)
            gx[y, x] = (scaled[y, right] - scaled[y, left]) / (right - left)
            gy[y, x] = (scaled[bottom, x] - scaled[top, x]) / (bottom - top)
    half = patch_size // 2
    score = np.zeros((h, w))
    for y in range(h):
        for x in range(w):
            rows = slice(max(y - half, 0), min(y + half + 1, h))
            cols = slice(max(x - half, 0), min(x + half + 1, w))
            wx, wy = gx[rows, cols], gy[rows, cols]
            tensor = [[np.sum(wx * wx), np.sum(wx * wy)], [np.sum(wx * wy), np.sum(wy * wy)]]
            score[y, x] = np.linalg.eigvalsh(tensor)[0] / patch_size ** 2
    return score


def choose_seeds(image, count, patch_size, min_separation, border, min_score, exclude=(),
                 grid=(1, 1), min_relative_score=0.0):
    """Return the seeds of the documented rule, one at a time from scratch.

    Candidates: the best pixel (first in row order on ties) of each half-patch square laid from
    the corner ``max(border, patch_size // 2 + 2)`` inside the image, whole squares only, scored
    by :func:`texture_score` of the square-rooted image over a box of the tracker's gate (half
    the patch less 3, made odd); those at ``max(min_score, min_relative_score * best)`` or
    more count. Each grid cell holds the candidates whose pixel lies in it. The next seed
    comes from the cell with the fewest points of ``exclude`` and seeds so far, ties to the
    cell whose best remaining candidate scores higher; that cell offers its candidates best
    first, and the first that keeps ``min_separation`` from every point and seed is taken
    (the others it offered are dropped).
    """
    height, width = image.shape
    score = texture_score(np.sqrt(image), (patch_size // 2 - 3) | 1)
    margin = max(border, patch_size // 2 + 2)
    side = max(patch_size // 2, 1)
    found = []
    for top in range(margin, height - margin - side + 1, side):
        for left in range(margin, width - margin - side + 1, side):
            square = score[top:top + side, left:left + side]
            row, column = divmod(int(np.argmax(square)), side)
            found.append((float(square[row, column]), left + column, top + row))
    if not found:
        return []
    floor = max(min_score, min_relative_score * max(value for value, _, _ in found))
    columns, rows = grid

    def cell_of(x, y):
        # a point beyond the image counts for the nearest cell
        column = int(np.clip(math.floor(x * columns / width), 0, columns - 1))
        return column, int(np.clip(math.floor(y * rows / height), 0, rows - 1))

    waiting = {}
    for value, x, y in sorted(found, key=lambda item: -item[0]):
        if value >= floor:
            waiting.setdefault(cell_of(x, y), []).append((value, x, y))
    held = {}
    points = [tuple(point) for point in exclude]
    for x, y in points:
        held[cell_of(x, y)] = held.get(cell_of(x, y), 0) + 1
    seeds = []
    while len(seeds) < count and any(waiting.values()):
        cell = min((cell for cell in waiting if waiting[cell]),
                   key=lambda cell: (held.get(cell, 0), -waiting[cell][0][0]))
        while waiting[cell]:
            _, x, y = waiting[cell].pop(0)
            if all(math.hypot(x - u, y - v) >= min_separation for u, v in points):
                seeds.append((x, y))
                points.append((x, y))
                held[cell] = held.get(cell, 0) + 1
                break
    return seeds
