"""Extended Kalman filter of the vibration with phase and frequency shared by every track.

State (filterpy notation; the paper's supplementary "Extended Kalman Filter Details" with K
harmonics instead of one sine)::

    x = [theta, omega, track 0 block, track 1 block, ...]
    track block = a_1x, b_1x, ..., a_Kx, b_Kx, c_x, a_1y, b_1y, ..., a_Ky, b_Ky, c_y

theta and omega are common to the whole image (one rigid camera motion); each track i has its
own coefficients and rest position per axis (depth differs). Process model theta += omega dt,
F = I with F[0, 1] = dt; measurement of track i on one axis
z = sum_k a_k sin(k theta) + b_k cos(k theta) + c with
H = [sum_k k (a_k cos(k theta) - b_k sin(k theta)), 0, ..., sin(k theta), cos(k theta), ..., 1];
Joseph-form update. K = 1 is the paper's filter.

``predict``/``update`` are the textbook dense forms; ``_predict_kernel``/``_update_kernel`` are
the O(n^2) kernels that exploit F's and H's sparsity and are pinned to the dense forms in tests.
"""

import numpy as np

from vibes_ros.core.estimation.harmonics import _basis_kernel, axis_size, block_size
from vibes_ros.core.numba_config import kernel

#: Index of the first track entry.
TRACK_BASE = 2


def track_index(track, axis, orders):
    """Return the state index of ``a_1`` of ``track`` on ``axis`` (0 = x, 1 = y)."""
    return TRACK_BASE + block_size(orders) * track + axis_size(orders) * axis


def predict(x, P, F, Q):
    """Return (x, P) after the linear process model: x = F x, P = F P F' + Q."""
    x = F @ x                                   # x = Fx
    P = F @ P @ F.T + Q                         # P = FPF' + Q
    return x, P


def update(x, P, z, R, H, h):
    """Return (x, P) after a scalar measurement z with Jacobian H and prediction h (Joseph)."""
    y = z - h                                   # y = z - h(x), the innovation
    S = H @ P @ H.T + R                         # S = HPH' + R
    K = P @ H.T / S                             # K = PH'S^-1
    x = x + K * y                               # x = x + Ky
    I_KH = np.eye(len(x)) - np.outer(K, H)
    P = I_KH @ P @ I_KH.T + R * np.outer(K, K)  # P = (I-KH)P(I-KH)' + KRK'
    return x, P


def measurement(x, track, axis, orders):
    """Return (h, H) of the measurement of ``track`` on ``axis`` at state x (dense H)."""
    j = track_index(track, axis, orders)
    H = np.zeros(len(x))
    h = x[j + 2 * orders]                       # c
    for k in range(1, orders + 1):
        s, c = np.sin(k * x[0]), np.cos(k * x[0])
        a, b = x[j + 2 * (k - 1)], x[j + 2 * (k - 1) + 1]
        h += a * s + b * c                      # h = sum_k a_k sin(k theta) + b_k cos(k theta)
        H[0] += k * (a * c - b * s)             # dh/dtheta
        H[j + 2 * (k - 1)], H[j + 2 * (k - 1) + 1] = s, c    # dh/da_k, dh/db_k
    H[j + 2 * orders] = 1.0                     # dh/dc
    return h, H


def process_noise(n_tracks, dt, ekf_params):
    """Return the dense Q for a step of ``dt`` seconds (rates times |dt|)."""
    orders = ekf_params.harmonics
    per_axis = [ekf_params.q_ab] * (2 * orders) + [ekf_params.q_c]
    diagonal = [ekf_params.q_theta, ekf_params.q_omega] + per_axis * 2 * n_tracks
    return np.diag(diagonal) * abs(dt)


@kernel
def _predict_kernel(x, P, dt, q_diagonal):
    n = x.shape[0]
    x[0] += x[1] * dt                           # theta = theta + omega dt
    # P = FPF' with F = I + dt e0 e1': row 0 += dt row 1, then column 0 += dt column 1
    for j in range(n):
        P[0, j] += dt * P[1, j]
    for i in range(n):
        P[i, 0] += dt * P[i, 1]
    for i in range(n):
        P[i, i] += q_diagonal[i] * abs(dt)      # P = P + Q |dt|


@kernel
def _update_kernel(x, P, z, R, j, orders, basis, u, K, gate):
    """Update with one axis of one track (a_1 at index j); return y^2 / S, or -1 if gated.

    ``basis`` holds sin(k theta), cos(k theta) of k = 1..K at the prior theta.
    """
    n = x.shape[0]
    c_index = j + 2 * orders
    h = x[c_index]
    h0 = 0.0
    for k in range(orders):
        s = basis[2 * k]
        c = basis[2 * k + 1]
        a = x[j + 2 * k]
        b = x[j + 2 * k + 1]
        h += a * s + b * c                      # h = sum_k a_k sin(k theta) + b_k cos(k theta) + c
        h0 += (k + 1) * (a * c - b * s)         # H[0] = dh/dtheta
    for i in range(n):                          # u = PH'
        value = P[i, 0] * h0 + P[i, c_index]
        for k in range(orders):
            value += P[i, j + 2 * k] * basis[2 * k] + P[i, j + 2 * k + 1] * basis[2 * k + 1]
        u[i] = value
    S = u[0] * h0 + u[c_index] + R              # S = HPH' + R
    for k in range(orders):
        S += u[j + 2 * k] * basis[2 * k] + u[j + 2 * k + 1] * basis[2 * k + 1]
    y = z - h                                   # y = z - h(x)
    if y * y > gate * gate * S:                 # outlier: the tracker slipped, skip it
        return -1.0
    for i in range(n):
        K[i] = u[i] / S                         # K = PH'S^-1
        x[i] += K[i] * y                        # x = x + Ky
    # Joseph form expanded: (I-KH)P(I-KH)' + KRK' = P - Ku' - uK' + (HPH' + R) KK', which with
    # this gain K = u / S is P - KSK': one product per entry, rows in memory order
    for a in range(n):
        scaled = K[a] * S
        for b in range(n):
            P[a, b] -= scaled * K[b]
    return y * y / S


@kernel
def _filter_kernel(x, P, t_state, q_diagonal, R, gate, orders, slot_of_id, ids, ts, xs, ys, u,
                   K, basis, track_nis, track_used, track_rejected):
    nis = 0.0
    used = 0
    rejected = 0
    block = 2 * (2 * orders + 1)
    for i in range(ts.shape[0]):
        slot = slot_of_id[ids[i]]
        if slot < 0:
            continue
        dt = (ts[i] - t_state) * 1e-9
        _predict_kernel(x, P, dt, q_diagonal)
        t_state = ts[i]
        j = 2 + block * slot
        for axis in range(2):
            _basis_kernel(x[0], basis)
            value = _update_kernel(x, P, xs[i] if axis == 0 else ys[i], R,
                                   j + (2 * orders + 1) * axis, orders, basis, u, K, gate)
            if value < 0.0:
                rejected += 1
                track_rejected[slot] += 1
            else:
                nis += value
                used += 1
                track_nis[slot] += value
                track_used[slot] += 1
    return t_state, nis, used, rejected


class SharedPhaseEkf:
    """The vibration EKF over ``capacity`` track slots, fed with centroid samples.

    ``SharedPhaseEkf(capacity, ekf_params)``; ``start(omega, t_ns, track_ids, blocks)`` sets
    theta = 0 at ``t_ns``; ``filter(samples)`` runs predict/update per sample (time order);
    ``reset_track(k, block)`` restarts one track's block; ``theta_at(t_ns)``. Per track slot,
    ``track_nis``, ``track_used`` and ``track_rejected`` count the normalised innovations of
    the updates applied and skipped since the last ``reset_counters()``.
    """

    def __init__(self, capacity, ekf_params):
        """Allocate the state of ``capacity`` track slots; the filter starts with start()."""
        ekf_params.validate()
        self.params = ekf_params
        self.orders = ekf_params.harmonics
        self.capacity = capacity
        n = TRACK_BASE + block_size(self.orders) * capacity
        self.x = np.zeros(n)
        self.P = np.zeros((n, n))
        self.t_ns = 0
        self.active = np.zeros(capacity, bool)
        self.q_diagonal = np.diag(process_noise(capacity, 1.0, ekf_params)).copy()
        self.last_nis = 0.0
        self.last_gated = 0
        self.rejected = 0
        self.track_nis = np.zeros(capacity)
        self.track_used = np.zeros(capacity, np.int64)
        self.track_rejected = np.zeros(capacity, np.int64)
        self._u = np.zeros(n)
        self._K = np.zeros(n)
        self._basis = np.zeros(2 * self.orders)

    def _p0_block(self):
        p = self.params
        return np.diag(([p.p0_ab] * (2 * self.orders) + [p.p0_c]) * 2)

    def start(self, omega, t_ns, track_ids, blocks):
        """Start the filter: theta 0 at ``t_ns``, the given tracks' blocks (harmonics layout)."""
        p = self.params
        self.x[:] = 0.0
        self.P[:] = 0.0
        self.x[0], self.x[1] = 0.0, omega
        self.P[0, 0], self.P[1, 1] = p.p0_theta, p.p0_omega
        self.t_ns = int(t_ns)
        self.active[:] = False
        self.reset_counters()
        for k, values in zip(track_ids, blocks):
            self.reset_track(int(k), values)

    def reset_track(self, k, block):
        """Restart track ``k`` at ``block`` (per axis a_1, b_1, ..., a_K, b_K, c)."""
        j = track_index(k, 0, self.orders)
        size = block_size(self.orders)
        self.x[j:j + size] = block
        self.P[j:j + size, :] = 0.0
        self.P[:, j:j + size] = 0.0
        self.P[j:j + size, j:j + size] = self._p0_block()
        self.active[k] = True
        self.track_nis[k] = 0.0
        self.track_used[k] = self.track_rejected[k] = 0

    def move_rest(self, k, x, y):
        """Set track ``k``'s rest position to (x, y), uncertain again (the tracker restarted)."""
        size = axis_size(self.orders)
        for axis, value in enumerate((x, y)):
            j = track_index(k, axis, self.orders) + size - 1
            self.x[j] = value
            self.P[j, :] = 0.0
            self.P[:, j] = 0.0
            self.P[j, j] = self.params.p0_c

    def plane_measurement(self, ids, weights):
        """Return the (4K, n) H of the plane sum_i w_i coefficients_i (rows: order, column).

        ``ids`` of active tracks and their (N, 2) per-axis weights; columns a_x, b_x, a_y, b_y.
        """
        orders = self.orders
        H = np.zeros((4 * orders, len(self.x)))
        for k, weight in zip(ids, weights):
            for order in range(orders):
                for column in range(4):
                    axis = column // 2
                    j = track_index(int(k), axis, orders) + 2 * order + column % 2
                    H[4 * order + column, j] = weight[axis]
        return H

    def update_plane(self, ids, weights, plane, r):
        """Update with a measurement of the weighted plane: (K, 4) ``plane`` of variance ``r``.

        The textbook dense update (the sharpness of the events measures the plane once in a
        while, not per sample): y = z - Hx, S = HPH' + R, K = PH'S^-1, Joseph form, except that
        the gain leaves theta and omega alone: the search held them fixed, so its plane says
        nothing about them (the Joseph form holds for any gain).
        """
        H = self.plane_measurement(ids, weights)
        z = np.asarray(plane, np.float64).ravel()
        R = np.eye(len(z)) * r
        y = z - H @ self.x                              # y = z - Hx
        S = H @ self.P @ H.T + R                        # S = HPH' + R
        K = np.linalg.solve(S, H @ self.P).T            # K = PH'S^-1 (S, P symmetric)
        K[:TRACK_BASE] = 0.0                            # theta, omega: not measured
        self.x += K @ y                                 # x = x + Ky
        I_KH = np.eye(len(self.x)) - K @ H
        self.P[:] = I_KH @ self.P @ I_KH.T + K @ R @ K.T  # P = (I-KH)P(I-KH)' + KRK'

    def drop_track(self, k):
        """Stop using track ``k``."""
        self.active[k] = False

    def reset_counters(self):
        """Zero the per-track innovation counters."""
        self.track_nis[:] = 0.0
        self.track_used[:] = 0
        self.track_rejected[:] = 0

    def filter(self, samples):
        """Run predict/update per sample of an active track; return the updates applied.

        An axis whose innovation exceeds ``gate`` standard deviations is skipped (counted in
        ``rejected``). ``last_nis`` is the mean normalised innovation of this call's updates and
        ``last_gated`` the number of its axes that were skipped.
        """
        if len(samples) == 0:
            self.last_gated = 0
            return 0
        order = np.argsort(samples['t'], kind='stable')
        chosen = samples[order]
        slot_of_id = np.where(self.active, np.arange(self.capacity), -1).astype(np.int64)
        t_state, nis, used, rejected = _filter_kernel(
            self.x, self.P, self.t_ns, self.q_diagonal, self.params.r, self.params.gate,
            self.orders, slot_of_id, chosen['id'].astype(np.int64), chosen['t'], chosen['x'],
            chosen['y'], self._u, self._K, self._basis, self.track_nis, self.track_used,
            self.track_rejected)
        self.t_ns = int(t_state)
        self.last_nis = nis / max(used, 1)
        self.last_gated = rejected
        self.rejected += rejected
        return used

    @property
    def omega(self):
        """Return the current angular frequency (rad/s)."""
        return float(self.x[1])

    def theta_at(self, t_ns):
        """Return theta extrapolated to ``t_ns``."""
        return float(self.x[0] + self.x[1] * (t_ns - self.t_ns) * 1e-9)

    def blocks(self):
        """Return (ids, (N, block) coefficients) of the active tracks (harmonics layout)."""
        ids = np.flatnonzero(self.active)
        blocks = self.x[TRACK_BASE:].reshape(self.capacity, block_size(self.orders))
        return ids, blocks[ids].copy()

    def block_variances(self):
        """Return (ids, (N, block) variances of the active tracks' blocks)."""
        ids = np.flatnonzero(self.active)
        variance = np.diag(self.P)[TRACK_BASE:].reshape(self.capacity, block_size(self.orders))
        return ids, variance[ids].copy()
