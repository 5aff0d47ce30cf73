"""Natural Image Quality Evaluator (NIQE) compatible with the authors' MATLAB release.

NIQE (Mittal, Soundararajan and Bovik, "Making a 'Completely Blind' Image Quality Analyzer",
IEEE SPL 2013) fits a multivariate Gaussian to natural-scene statistics of 96x96 blocks at two
scales and reports its distance to the Gaussian of a pristine image corpus. Lower is better.

This implementation follows the MATLAB release (``niqe_release.zip``): MSCN coefficients with the
7x7 Gaussian window (sigma 7/6) and replicated borders, 18 AGGD features per block (shape and
scale of the coefficients, plus shape, mean and left/right scales of their products with the
circularly shifted block along four orientations), the image halved by MATLAB's bicubic
``imresize`` with antialiasing for the second scale, and the pristine model ``mu_pris_param`` /
``cov_pris_param`` that MATLAB ships. The model is read from ``data/niqe_pris_params.npz``
(from BasicSR 1.4.2, Apache-2.0, see ``data/README.md``); nothing is downloaded.
"""

import functools
import math
import pathlib
from typing import NamedTuple

import numpy as np
from scipy.special import gamma

from vibes_ros.core.numba_config import kernel

#: The pristine multivariate Gaussian and the Gaussian window of the MATLAB release.
PRISTINE_PARAMS_PATH = pathlib.Path(__file__).parent / 'data' / 'niqe_pris_params.npz'

#: Block side in pixels at the first scale (the value the pristine model was fitted with).
BLOCK_SIZE = 96

#: Candidate AGGD shape parameters searched by the MATLAB release (0.2 to 10 in steps of 0.001).
_SHAPE_GRID = np.arange(0.2, 10.001, 0.001)

#: Generalised-Gaussian ratio (E|x|)^2 / E[x^2] for each candidate shape; strictly increasing.
_RATIO_GRID = np.square(gamma(2.0 / _SHAPE_GRID)) / (
    gamma(1.0 / _SHAPE_GRID) * gamma(3.0 / _SHAPE_GRID))

#: Shifts (rows, columns) of the paired-product features: H, V and both diagonals.
PAIR_SHIFTS = ((0, 1), (1, 0), (1, 1), (1, -1))

#: Sums kept per sample set for the AGGD fit, in this order.
MOMENT_FIELDS = ('negative_squares', 'negatives', 'positive_squares', 'positives',
                 'absolute_sum')


class PristineModel(NamedTuple):
    """The MATLAB release's pristine NIQE model."""

    mean: np.ndarray
    covariance: np.ndarray
    window: np.ndarray


@functools.lru_cache(maxsize=1)
def load_pristine_model():
    """Load the pristine NIQE model shipped with the package."""
    with np.load(PRISTINE_PARAMS_PATH) as params:
        return PristineModel(params['mu_pris_param'].ravel(), params['cov_pris_param'],
                             params['gaussian_window'])


def _nearest_shape_index(ratios):
    """Return the grid index whose ratio is nearest ``ratios`` (lowest index on ties, 0 if NaN)."""
    upper = np.clip(np.searchsorted(_RATIO_GRID, ratios), 1, _RATIO_GRID.size - 1)
    lower = upper - 1
    pick_lower = np.square(_RATIO_GRID[lower] - ratios) <= np.square(_RATIO_GRID[upper] - ratios)
    index = np.where(pick_lower, lower, upper)
    # MATLAB's min over an all-NaN or all-Inf distance vector returns the first element.
    return np.where(np.isfinite(ratios), index, 0)


def fit_aggd(moments, count):
    """Fit asymmetric generalised Gaussians by moment matching, as MATLAB's ``estimateaggdparam``.

    ``moments[..., :]`` holds, per sample set of ``count`` values, the sums
    :data:`MOMENT_FIELDS`. Return ``(alpha, beta_left, beta_right)`` arrays of the leading
    shape; sets with no negative or no positive sample give NaN scales.
    """
    negative_squares, negatives, positive_squares, positives, absolute_sum = np.moveaxis(
        np.asarray(moments, dtype=np.float64), -1, 0)
    with np.errstate(invalid='ignore', divide='ignore'):
        left_std = np.sqrt(negative_squares / negatives)
        right_std = np.sqrt(positive_squares / positives)
        gamma_hat = left_std / right_std
        r_hat = np.square(absolute_sum / count) / ((negative_squares + positive_squares) / count)
        r_hat_norm = (r_hat * (gamma_hat ** 3 + 1) * (gamma_hat + 1)
                      / np.square(gamma_hat ** 2 + 1))
    alpha = _SHAPE_GRID[_nearest_shape_index(r_hat_norm)]
    scale = np.sqrt(gamma(1.0 / alpha) / gamma(3.0 / alpha))
    return alpha, left_std * scale, right_std * scale


@kernel
def _block_moments_kernel(mscn, size, shifts, moments):
    block_columns = mscn.shape[1] // size
    for block in range(moments.shape[0]):
        row0 = (block // block_columns) * size
        column0 = (block % block_columns) * size
        for feature in range(shifts.shape[0] + 1):
            negative_squares = 0.0
            negatives = 0.0
            positive_squares = 0.0
            positives = 0.0
            absolute_sum = 0.0
            for i in range(size):
                row = row0 + i
                # feature 0 is the coefficient itself, others its product with a circular shift
                shift_row = shifts[feature - 1, 0] if feature > 0 else 0
                shift_column = shifts[feature - 1, 1] if feature > 0 else 0
                shifted_row = row0 + (i - shift_row + size) % size
                for j in range(size):
                    value = mscn[row, column0 + j]
                    if feature > 0:
                        value *= mscn[shifted_row, column0 + (j - shift_column + size) % size]
                    square = value * value
                    is_negative = value < 0
                    is_positive = value > 0
                    negative_squares += square * is_negative
                    negatives += is_negative
                    positive_squares += square * is_positive
                    positives += is_positive
                    absolute_sum += abs(value)
            moments[block, feature, 0] = negative_squares
            moments[block, feature, 1] = negatives
            moments[block, feature, 2] = positive_squares
            moments[block, feature, 3] = positives
            moments[block, feature, 4] = absolute_sum


def block_moments(mscn, size):
    """Return the AGGD moment sums of every ``size`` x ``size`` block of ``mscn``.

    The result has shape ``(blocks, 5, 5)``: blocks in row-major order; the coefficients
    themselves, then their products with the block circularly shifted along
    :data:`PAIR_SHIFTS`; the sums :data:`MOMENT_FIELDS`.
    """
    mscn = np.ascontiguousarray(mscn, dtype=np.float64)
    blocks = (mscn.shape[0] // size) * (mscn.shape[1] // size)
    moments = np.zeros((blocks, 1 + len(PAIR_SHIFTS), len(MOMENT_FIELDS)))
    _block_moments_kernel(mscn, size, np.asarray(PAIR_SHIFTS, dtype=np.int64), moments)
    return moments


def block_features(moments, count):
    """Return the 18 NIQE features per block from :func:`block_moments` sums over ``count``."""
    alpha, beta_left, beta_right = fit_aggd(moments, count)
    features = [alpha[:, 0], (beta_left[:, 0] + beta_right[:, 0]) / 2]
    for pair in range(1, moments.shape[1]):
        a, left, right = alpha[:, pair], beta_left[:, pair], beta_right[:, pair]
        mean = (right - left) * gamma(2.0 / a) / gamma(1.0 / a)
        features.extend([a, mean, left, right])
    return np.stack(features, axis=1)


def _cubic(distance):
    """Evaluate MATLAB's bicubic kernel (a = -0.5)."""
    a = np.abs(distance)
    near = (1.5 * a ** 3 - 2.5 * a ** 2 + 1) * (a <= 1)
    far = (-0.5 * a ** 3 + 2.5 * a ** 2 - 4 * a + 2) * ((a > 1) & (a <= 2))
    return near + far


@functools.lru_cache(maxsize=16)
def half_resize_taps(length):
    """Return ``(weights, indices)`` of MATLAB's ``imresize(., 0.5)`` along an axis of ``length``.

    Both have shape ``(ceil(length / 2), taps)``; output sample ``k`` is
    ``sum(weights[k] * input[indices[k]])``.
    """
    scale = 0.5
    out_length = math.ceil(length * scale)
    kernel_width = 4.0 / scale  # antialiasing widens the bicubic kernel when shrinking
    centres = np.arange(1, out_length + 1) / scale + 0.5 * (1 - 1 / scale)
    left = np.floor(centres - kernel_width / 2)
    taps = left[:, None] + np.arange(math.ceil(kernel_width) + 2)[None, :]
    weights = scale * _cubic((centres[:, None] - taps) * scale)
    weights /= weights.sum(axis=1, keepdims=True)
    # MATLAB mirrors out-of-range taps, repeating the edge pixel.
    mirror = np.concatenate([np.arange(length), np.arange(length)[::-1]])
    return weights, mirror[np.mod(taps.astype(np.int64) - 1, mirror.size)]


@kernel
def _resize_rows_kernel(image, weights, indices, out):
    for row in range(out.shape[0]):
        for tap in range(weights.shape[1]):
            weight = weights[row, tap]
            source = indices[row, tap]
            for column in range(image.shape[1]):
                out[row, column] += weight * image[source, column]


def _resize_rows(image):
    weights, indices = half_resize_taps(image.shape[0])
    out = np.zeros((weights.shape[0], image.shape[1]))
    _resize_rows_kernel(image, weights, indices, out)
    return out


def matlab_imresize_half(image):
    """Halve ``image`` as MATLAB's ``imresize(image, 0.5)`` (bicubic, antialiased, double)."""
    image = np.ascontiguousarray(image, dtype=np.float64)
    return _resize_rows(np.ascontiguousarray(_resize_rows(image).T)).T


def separable_window(window):
    """Return the 1-D factor of the separable, normalised 2-D Gaussian ``window``."""
    factor = window.sum(axis=1)
    if not np.allclose(np.outer(factor, factor), window, rtol=0, atol=1e-12):
        raise ValueError('the NIQE Gaussian window is not separable')
    return factor


@kernel
def _mscn_kernel(image, taps, mscn):
    rows, columns = image.shape
    radius = taps.size // 2
    # Vertical pass of the local mean and mean square, borders replicated.
    mean = np.zeros((rows, columns))
    mean_square = np.zeros((rows, columns))
    for r in range(rows):
        for k in range(taps.size):
            source = min(max(r + k - radius, 0), rows - 1)
            weight = taps[k]
            for c in range(columns):
                value = image[source, c]
                mean[r, c] += weight * value
                mean_square[r, c] += weight * (value * value)
    line = np.empty(columns)
    line_square = np.empty(columns)
    for r in range(rows):
        line[:] = mean[r]
        line_square[:] = mean_square[r]
        for c in range(columns):
            mu = 0.0
            mu_square = 0.0
            for k in range(taps.size):
                source = min(max(c + k - radius, 0), columns - 1)
                mu += taps[k] * line[source]
                mu_square += taps[k] * line_square[source]
            sigma = np.sqrt(abs(mu_square - mu * mu))
            mscn[r, c] = (image[r, c] - mu) / (sigma + 1.0)


def mscn_coefficients(image, window_taps):
    """Return the mean-subtracted, contrast-normalised coefficients of ``image``.

    Local mean and deviation use the separable Gaussian ``window_taps`` with replicated borders
    (MATLAB's ``imfilter(..., 'replicate')``); the deviation gets 1 added as in the release.
    """
    image = np.ascontiguousarray(image, dtype=np.float64)
    mscn = np.empty_like(image)
    _mscn_kernel(image, np.ascontiguousarray(window_taps, dtype=np.float64), mscn)
    return mscn


def niqe(image, model=None):
    """Return the NIQE score of a grey image with values in [0, 255] (lower is better).

    ``image`` is rounded to integers first (the scores of the MATLAB release are for 8-bit
    images) and cropped to whole 96x96 blocks. Blocks without contrast on one side give
    undefined features and are left out of the covariance as by MATLAB's ``nancov``; an image
    with fewer than two usable blocks (a constant image, for one) scores NaN. In exactly flat
    regions the coefficients are rounding residues, in MATLAB as here, so scores of images with
    large flat areas agree with other implementations only to about 1e-2.
    ``model`` defaults to the pristine model of the MATLAB release.
    """
    image = np.asarray(image)
    if image.ndim != 2:
        raise ValueError(f'NIQE needs a 2-D grey image, got shape {image.shape}')
    block_rows, block_columns = image.shape[0] // BLOCK_SIZE, image.shape[1] // BLOCK_SIZE
    if block_rows == 0 or block_columns == 0:
        message = f'NIQE needs an image of at least {BLOCK_SIZE}x{BLOCK_SIZE}, got {image.shape}'
        raise ValueError(message)
    model = load_pristine_model() if model is None else model
    taps = separable_window(model.window)
    image = image[:block_rows * BLOCK_SIZE, :block_columns * BLOCK_SIZE]
    image = (image.astype(np.float64) if np.issubdtype(image.dtype, np.integer)
             else np.round(image.astype(np.float64)))
    features = []
    for size in (BLOCK_SIZE, BLOCK_SIZE // 2):
        moments = block_moments(mscn_coefficients(image, taps), size)
        features.append(block_features(moments, size * size))
        image = matlab_imresize_half(image)
    return mvg_distance(np.concatenate(features, axis=1), model)


def mvg_distance(features, model):
    """Return the NIQE distance between the Gaussian of per-block ``features`` and ``model``."""
    complete = features[~np.isnan(features).any(axis=1)]
    if complete.shape[0] < 2:
        return math.nan
    mean = np.nanmean(features, axis=0)
    covariance = np.cov(complete, rowvar=False)
    difference = model.mean - mean
    pooled_inverse = np.linalg.pinv((model.covariance + covariance) / 2)
    return float(np.sqrt(difference @ pooled_inverse @ difference))
