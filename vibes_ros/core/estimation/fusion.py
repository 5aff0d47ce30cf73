"""Robust fusion of per-track fits into the motion of the global image plane.

Each track's fit is weighted per axis by how much of its motion it explains: the share q of
its samples' variance the fit accounts for, as the odds q / (1 - q), so a track on weak texture
(or sliding along an edge on one axis) counts little where it measures little. The plane is the
weighted mean of the largest group of tracks that move alike (estimation/depth.py), so tracks on
other depths or slipped off their feature do not skew it.
"""

import numpy as np

from vibes_ros.core.estimation.depth import dominant_plane
from vibes_ros.core.estimation.harmonics import PLANE_COLUMNS

#: Explained shares are capped here so one perfect fit does not take all the weight.
MAX_SHARE = 0.99


def track_weights(quality):
    """Return the (N, 2) per-axis weights of explained shares ``quality`` (N, 2).

    Equal weights until the tracks have been judged (every share 0).
    """
    share = np.clip(np.asarray(quality, np.float64), 0.0, MAX_SHARE)
    if not share.any():
        return np.ones_like(share)
    return share / (1.0 - share)


def fusion_weights(coefficients, quality=None):
    """Return the (N, 2) weights of each track in the plane per axis, summing to 1 per axis.

    Tracks outside the largest group moving alike weigh 0.
    """
    coefficients = np.asarray(coefficients, np.float64)
    weights = track_weights(np.zeros((len(coefficients), 2)) if quality is None else quality)
    group = dominant_plane(coefficients[:, 0], weights=weights.sum(axis=1))
    out = np.zeros_like(weights)
    for axis in range(2):
        w = weights[group, axis]
        out[group, axis] = w / w.sum() if w.sum() > 0.0 else 1.0 / len(group)
    return out


def fuse(coefficients, quality=None):
    """Return the (K, 4) plane of tracks' (N, K, 4) coefficients (see the module docstring)."""
    coefficients = np.asarray(coefficients, np.float64)
    if not len(coefficients):
        return np.zeros((coefficients.shape[1] if coefficients.ndim == 3 else 1,
                         PLANE_COLUMNS))
    weights = fusion_weights(coefficients, quality)
    plane = np.empty(coefficients.shape[1:])
    for axis in range(2):
        columns = slice(2 * axis, 2 * axis + 2)
        plane[:, columns] = np.tensordot(weights[:, axis], coefficients[:, :, columns], axes=1)
    return plane
