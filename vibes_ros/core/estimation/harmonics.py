"""The harmonic motion model shared by the start, the filter, the compensation and every output.

The image motion of a plane on each axis is a sum of K harmonics of one shared phase::

    d(t) = sum_{k=1..K} a_k sin(k theta(t)) + b_k cos(k theta(t)),  theta(t) = theta + omega dt

An eccentric mass on a foam mount does not move as a pure sine: its strongest line is often a
harmonic. K = 1 is the paper's model.

Layouts:

* plane coefficients: ``(K, 4)`` rows (a_x, b_x, a_y, b_y) of orders 1..K;
* a track's filter block: per axis a_1, b_1, ..., a_K, b_K, c (rest position), x then y,
  ``block_size(K)`` values.
"""

import numpy as np

from vibes_ros.core.numba_config import kernel

#: Plane coefficient columns: a_x, b_x, a_y, b_y.
PLANE_COLUMNS = 4


def axis_size(orders):
    """Return the values per axis of a track block: a_k, b_k of each order, then c."""
    return 2 * orders + 1


def block_size(orders):
    """Return the values per track in the filter state (both axes)."""
    return 2 * axis_size(orders)


def split_blocks(blocks, orders):
    """Return (coefficients (N, K, 4), rest positions (N, 2)) of track blocks (N, B)."""
    blocks = np.asarray(blocks, np.float64).reshape(-1, block_size(orders))
    size = axis_size(orders)
    x, y = blocks[:, :size - 1], blocks[:, size:2 * size - 1]
    coefficients = np.empty((len(blocks), orders, PLANE_COLUMNS))
    coefficients[:, :, 0], coefficients[:, :, 1] = x[:, 0::2], x[:, 1::2]
    coefficients[:, :, 2], coefficients[:, :, 3] = y[:, 0::2], y[:, 1::2]
    return coefficients, blocks[:, [size - 1, 2 * size - 1]]


def join_blocks(coefficients, rest):
    """Return track blocks (N, B) from coefficients (N, K, 4) and rest positions (N, 2)."""
    coefficients = np.asarray(coefficients, np.float64)
    count, orders = coefficients.shape[:2]
    size = axis_size(orders)
    blocks = np.empty((count, 2 * size))
    blocks[:, 0:size - 1:2], blocks[:, 1:size - 1:2] = coefficients[:, :, 0], coefficients[:, :, 1]
    blocks[:, size:2 * size - 1:2] = coefficients[:, :, 2]
    blocks[:, size + 1:2 * size - 1:2] = coefficients[:, :, 3]
    blocks[:, [size - 1, 2 * size - 1]] = rest
    return blocks


def basis(theta, orders):
    """Return the (M, 2K) design columns sin(k theta), cos(k theta) for k = 1..K."""
    theta = np.asarray(theta, np.float64)
    k = np.arange(1, orders + 1)
    angles = theta[..., None] * k
    out = np.empty(theta.shape + (2 * orders,))
    out[..., 0::2], out[..., 1::2] = np.sin(angles), np.cos(angles)
    return out


def displacement(coefficients, theta):
    """Return (d_x, d_y) at phases ``theta`` of plane coefficients (K, 4)."""
    coefficients = np.asarray(coefficients, np.float64).reshape(-1, PLANE_COLUMNS)
    design = basis(theta, len(coefficients))
    return (design[..., 0::2] @ coefficients[:, 0] + design[..., 1::2] @ coefficients[:, 1],
            design[..., 0::2] @ coefficients[:, 2] + design[..., 1::2] @ coefficients[:, 3])


def amplitudes(coefficients):
    """Return the (K, 2) amplitude per order and axis of plane coefficients (K, 4)."""
    coefficients = np.asarray(coefficients, np.float64).reshape(-1, PLANE_COLUMNS)
    return np.stack([np.hypot(coefficients[:, 0], coefficients[:, 1]),
                     np.hypot(coefficients[:, 2], coefficients[:, 3])], axis=1)


def phases(coefficients, theta):
    """Return the (K, 2) phase per order and axis at phase ``theta``, wrapped to (-pi, pi].

    Order k on one axis is A_k sin(k (theta + s) + phi_k): the sine form of a_k sin + b_k cos.
    """
    coefficients = np.asarray(coefficients, np.float64).reshape(-1, PLANE_COLUMNS)
    k = np.arange(1, len(coefficients) + 1)
    out = np.stack([np.arctan2(coefficients[:, 1], coefficients[:, 0]),
                    np.arctan2(coefficients[:, 3], coefficients[:, 2])], axis=1)
    return np.angle(np.exp(1j * (out + (k * theta)[:, None])))


def rotated(coefficients, scale, offset):
    """Return plane coefficients (K, 4) scaled and advanced by a phase offset of theta.

    d(theta + offset) for every order k: (a_k, b_k) rotated by k offset, then scaled.
    """
    coefficients = np.asarray(coefficients, np.float64).reshape(-1, PLANE_COLUMNS)
    k = np.arange(1, len(coefficients) + 1)
    c, s = np.cos(k * offset)[:, None], np.sin(k * offset)[:, None]
    a, b = coefficients[:, 0::2], coefficients[:, 1::2]
    out = np.empty_like(coefficients)
    out[:, 0::2], out[:, 1::2] = scale * (a * c - b * s), scale * (a * s + b * c)
    return out


@kernel
def _displacement_kernel(coefficients, s1, c1):
    """Return (d_x, d_y) of plane coefficients (K, 4) at sin, cos of theta.

    sin and cos of k theta come from those of theta by the angle-addition recurrence.
    """
    s, c = s1, c1
    dx = 0.0
    dy = 0.0
    for k in range(coefficients.shape[0]):
        dx += coefficients[k, 0] * s + coefficients[k, 1] * c
        dy += coefficients[k, 2] * s + coefficients[k, 3] * c
        s, c = s * c1 + c * s1, c * c1 - s * s1     # sin, cos of (k + 2) theta
    return dx, dy


@kernel
def _basis_kernel(theta, basis):
    """Write sin(k theta), cos(k theta) of k = 1..K into ``basis`` (2K,) by the recurrence."""
    s1 = np.sin(theta)
    c1 = np.cos(theta)
    s, c = s1, c1
    for k in range(basis.shape[0] // 2):
        basis[2 * k] = s
        basis[2 * k + 1] = c
        s, c = s * c1 + c * s1, c * c1 - s * s1
