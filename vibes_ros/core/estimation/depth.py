"""Relative depth from the vibration amplitudes of tracks on different planes.

A point at depth Z moves by f Y0 / Z in the image for a camera translation Y0 (paper,
supplementary "Depth Amplitude Relation"), so for two tracks A_1 / A_2 = Z_2 / Z_1.
"""

import numpy as np


def amplitude(coefficients):
    """Return the planar amplitude sqrt(A_x^2 + A_y^2) of (a_x, b_x, a_y, b_y) rows."""
    coefficients = np.asarray(coefficients, np.float64).reshape(-1, 4)
    return np.sqrt((coefficients ** 2).sum(axis=1))


def depth_ratio(amplitude_near, amplitude_far):
    """Return Z_near / Z_far from the amplitudes of the nearer and the farther track."""
    if amplitude_near <= 0.0:
        raise ValueError(f'the near amplitude must be positive, got {amplitude_near}')
    return float(amplitude_far) / float(amplitude_near)


def relative_depths(coefficients, reference=None):
    """Return each track's depth relative to ``reference`` (default: the largest amplitude).

    ``coefficients``: (N, 4) a_x, b_x, a_y, b_y per track; the result is Z_i / Z_reference =
    A_reference / A_i (1 for the reference, > 1 for farther tracks).
    """
    amplitudes = amplitude(coefficients)
    if len(amplitudes) == 0:
        return amplitudes
    index = int(np.argmax(amplitudes)) if reference is None else int(reference)
    if np.any(amplitudes <= 0.0):
        raise ValueError('every track needs a positive amplitude for a relative depth')
    return amplitudes[index] / amplitudes


def cluster_depth_ratio(coefficients):
    """Return Z_near / Z_far of a scene with two planes: tracks split at the largest gap.

    Amplitudes are sorted; the two groups either side of the largest gap are averaged, the
    paper's averaging of two trackers per pattern.
    """
    amplitudes = np.sort(amplitude(coefficients))
    if len(amplitudes) < 2:
        raise ValueError('two planes need at least two tracks')
    split = int(np.argmax(np.diff(amplitudes))) + 1
    return depth_ratio(amplitudes[split:].mean(), amplitudes[:split].mean())


def dominant_plane(coefficients, tolerance=0.2, weights=None):
    """Return the indices of the largest group of tracks that move alike (one depth plane).

    Two tracks are alike when their (a_x, b_x, a_y, b_y) differ by less than ``tolerance``
    times the larger planar amplitude; the group of the track with the most alike others wins,
    counted by ``weights`` (one per track, default 1 each) when given.
    """
    coefficients = np.asarray(coefficients, np.float64).reshape(-1, 4)
    if len(coefficients) == 0:
        return np.zeros(0, np.int64)
    scale = amplitude(coefficients)
    distance = np.sqrt(((coefficients[:, None] - coefficients[None]) ** 2).sum(axis=2))
    alike = distance <= tolerance * np.maximum(scale[:, None], scale[None])
    weights = np.ones(len(coefficients)) if weights is None else np.asarray(weights, float)
    return np.flatnonzero(alike[int(np.argmax(alike @ weights))])


def relative_to_plane(coefficients, variances, reference, reference_variance):
    """Return (ratio, std) of each track's fundamental amplitude over the reference plane's.

    ``coefficients`` / ``variances``: (N, 4) a_x, b_x, a_y, b_y per track and their variances;
    ``reference`` / ``reference_variance``: (4,) of the dominant plane. The ratio is the
    least-squares scale r with c_i ~ r c_ref (the inverse-depth ratio Z_ref / Z_i for a
    translating camera); its std propagates both variances to first order.
    """
    coefficients = np.asarray(coefficients, np.float64).reshape(-1, 4)
    variances = np.asarray(variances, np.float64).reshape(-1, 4)
    reference = np.asarray(reference, np.float64).reshape(4)
    norm2 = float(reference @ reference)
    if not norm2 > 0.0:
        nothing = np.full(len(coefficients), np.nan)
        return nothing, nothing
    ratio = coefficients @ reference / norm2
    # d r / d c_i = c_ref / |c_ref|^2; d r / d c_ref = (c_i - 2 r c_ref) / |c_ref|^2
    from_track = variances @ (reference ** 2) / norm2 ** 2
    slope = (coefficients - 2.0 * ratio[:, None] * reference[None]) / norm2
    from_reference = (slope ** 2) @ np.asarray(reference_variance, np.float64).reshape(4)
    return ratio, np.sqrt(from_track + from_reference)
