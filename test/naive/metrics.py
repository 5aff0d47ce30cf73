"""Plain-numpy twins of the metric kernels in vibes_ros.core.metrics, written for clarity."""

import math

import numpy as np
from scipy import ndimage
from scipy.special import gamma

from vibes_ros.core.metrics.niqe import BLOCK_SIZE, PAIR_SHIFTS


def accumulate_counts(events, width, height):
    """Count events per pixel with np.add.at."""
    counts = np.zeros((height, width), dtype=np.int64)
    np.add.at(counts, (events['y'].astype(np.int64), events['x'].astype(np.int64)), 1)
    return counts


def count_frames(events, width, height, window_ns, t_start_ns):
    """Return the count frames of every complete window after ``t_start_ns``, one mask each."""
    if events.size == 0:
        return np.zeros((0, height, width), dtype=np.int64)
    windows = (int(events['t'][-1]) - t_start_ns) // window_ns
    frames = []
    for index in range(windows):
        start = t_start_ns + index * window_ns
        inside = (events['t'] >= start) & (events['t'] < start + window_ns)
        frames.append(accumulate_counts(events[inside], width, height))
    return np.array(frames).reshape(-1, height, width)


def binary_entropy(counts):
    """Return the entropy in bits of the binary frame from its symbol probabilities."""
    values, occurrences = np.unique(counts > 0, return_counts=True)
    probabilities = occurrences / counts.size
    return float(-(probabilities * np.log2(probabilities)).sum())


def count_variance(counts):
    """Return the population variance of the counts."""
    return float(np.var(counts.astype(np.float64)))


def mean_gradient_magnitude(counts):
    """Average sqrt(Gx^2 + Gy^2), Gx = [-1 1] * X and Gy = [1 -1]^T * X, on (H-1)x(W-1)."""
    counts = counts.astype(np.float64)
    gx = np.diff(counts, axis=1)[:-1, :]
    gy = np.diff(counts, axis=0)[:, :-1]
    return float(np.sqrt(gx ** 2 + gy ** 2).mean())


def junction_count(edges):
    """Count edge pixels with more than two edge neighbours, by convolution."""
    edges = edges.astype(np.int64)
    ring = np.ones((3, 3), dtype=np.int64)
    ring[1, 1] = 0
    neighbours = ndimage.convolve(edges, ring, mode='constant', cval=0)
    return int(((neighbours > 2) & (edges > 0)).sum())


def high_pass_images(events, width, height, times_ns, contrast, cutoff_hz):
    """Scheerlinck's high-pass filter, event by event in plain Python."""
    alpha = 2 * math.pi * cutoff_hz
    log_intensity = np.zeros((height, width))
    last_t = np.full((height, width), events['t'][0] if events.size else 0, dtype=np.int64)
    images = []
    index = 0
    for t_ns in times_ns:
        while index < events.size and events['t'][index] < t_ns:
            x, y, p, t = (int(events[name][index]) for name in ('x', 'y', 'p', 't'))
            decay = math.exp(-alpha * (t - last_t[y, x]) * 1e-9)
            log_intensity[y, x] = decay * log_intensity[y, x] + (contrast if p else -contrast)
            last_t[y, x] = t
            index += 1
        images.append(log_intensity * np.exp(-alpha * (t_ns - last_t) * 1e-9))
    return np.array(images)


def _aggd(samples):
    """Fit an AGGD as estimateaggdparam of the MATLAB release, on one sample vector."""
    shapes = np.arange(0.2, 10.001, 0.001)
    ratios = gamma(2 / shapes) ** 2 / (gamma(1 / shapes) * gamma(3 / shapes))
    with np.errstate(invalid='ignore', divide='ignore'):
        left_std = np.sqrt(np.mean(samples[samples < 0] ** 2)) if (samples < 0).any() else np.nan
        right_std = np.sqrt(np.mean(samples[samples > 0] ** 2)) if (samples > 0).any() else np.nan
        gamma_hat = left_std / right_std
        r_hat = np.mean(np.abs(samples)) ** 2 / np.mean(samples ** 2)
        r_hat_norm = r_hat * (gamma_hat ** 3 + 1) * (gamma_hat + 1) / (gamma_hat ** 2 + 1) ** 2
    alpha = shapes[np.argmin((ratios - r_hat_norm) ** 2)]
    scale = np.sqrt(gamma(1 / alpha) / gamma(3 / alpha))
    return alpha, left_std * scale, right_std * scale


def _features(block):
    """Return the 18 features of one block, with np.roll for MATLAB's circshift."""
    alpha, left, right = _aggd(block.ravel())
    features = [alpha, (left + right) / 2]
    for shift in PAIR_SHIFTS:
        alpha, left, right = _aggd((block * np.roll(block, shift, axis=(0, 1))).ravel())
        features += [alpha, (right - left) * gamma(2 / alpha) / gamma(1 / alpha), left, right]
    return features


def _imresize_half(image):
    """Halve as MATLAB imresize(image, 0.5), with dense matrices built tap by tap."""
    def matrix(length):
        out = math.ceil(length / 2)
        resize = np.zeros((out, length))
        for k in range(1, out + 1):
            centre = 2 * k - 0.5
            for tap in range(int(math.floor(centre - 4)), int(math.floor(centre - 4)) + 10):
                distance = abs(centre - tap) / 2
                weight = 0.0
                if distance <= 1:
                    weight = 1.5 * distance ** 3 - 2.5 * distance ** 2 + 1
                elif distance <= 2:
                    weight = -0.5 * distance ** 3 + 2.5 * distance ** 2 - 4 * distance + 2
                source = tap - 1
                while not 0 <= source < length:
                    source = -source - 1 if source < 0 else 2 * length - source - 1
                resize[k - 1, source] += weight / 2
            resize[k - 1] /= resize[k - 1].sum()
        return resize
    return matrix(image.shape[0]) @ image @ matrix(image.shape[1]).T


def niqe(image, model):
    """NIQE with scipy's 2-D Gaussian correlation, per-block Python loops and dense resizing."""
    rows, columns = image.shape[0] // BLOCK_SIZE, image.shape[1] // BLOCK_SIZE
    image = np.round(image.astype(np.float64))[:rows * BLOCK_SIZE, :columns * BLOCK_SIZE]
    scales = []
    for size in (BLOCK_SIZE, BLOCK_SIZE // 2):
        mu = ndimage.correlate(image, model.window, mode='nearest')
        sigma = np.sqrt(np.abs(ndimage.correlate(image ** 2, model.window, mode='nearest')
                               - mu ** 2))
        mscn = (image - mu) / (sigma + 1)
        scales.append([_features(mscn[r * size:(r + 1) * size, c * size:(c + 1) * size])
                       for r in range(rows) for c in range(columns)])
        image = _imresize_half(image)
    features = np.concatenate([np.array(scale) for scale in scales], axis=1)
    complete = features[~np.isnan(features).any(axis=1)]
    mean = np.nanmean(features, axis=0)
    covariance = np.cov(complete, rowvar=False)
    difference = model.mean - mean
    return float(np.sqrt(difference @ np.linalg.pinv((model.covariance + covariance) / 2)
                         @ difference))
