"""A plain oracle of the seeding texture score: a loop over pixels and 2x2 eigenvalues.

Shares nothing with vibes_ros/core/tracking/seeding.py: its own gradient, window sums and
eigen-decomposition.
"""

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
