"""Extended Kalman filter of the vibration with phase and frequency shared by every track.

State (filterpy notation, paper supplementary "Extended Kalman Filter Details")::

    x = [theta, omega, a_x0, b_x0, c_x0, a_y0, b_y0, c_y0, a_x1, ...]

theta and omega are common to the whole image (one rigid camera motion); each track i has its
own amplitudes and rest position per axis (depth differs). Process model theta += omega dt,
F = I with F[0, 1] = dt; measurement of track i on one axis z = a sin(theta) + b cos(theta) + c,
H = [a cos(theta) - b sin(theta), 0, ..., sin(theta), cos(theta), 1, ...]; Joseph-form update.

``predict``/``update`` are the textbook dense forms; ``_predict_kernel``/``_update_kernel`` are
the O(n^2) kernels that exploit F's and H's sparsity and are pinned to the dense forms in tests.
"""

import numpy as np

from vibes_ros.core.numba_config import kernel

#: Entries per track in the state: a_x, b_x, c_x, a_y, b_y, c_y.
PER_TRACK = 6
#: Index of the first track entry.
TRACK_BASE = 2


def track_index(track, axis):
    """Return the state index of ``a`` of ``track`` on ``axis`` (0 = x, 1 = y)."""
    return TRACK_BASE + PER_TRACK * track + 3 * axis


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


def measurement(x, track, axis):
    """Return (h, H) of the measurement of ``track`` on ``axis`` at state x (dense H)."""
    j = track_index(track, axis)
    s, c = np.sin(x[0]), np.cos(x[0])
    H = np.zeros(len(x))
    H[0] = x[j] * c - x[j + 1] * s              # dh/dtheta = a cos(theta) - b sin(theta)
    H[j], H[j + 1], H[j + 2] = s, c, 1.0        # dh/da, dh/db, dh/dc
    return x[j] * s + x[j + 1] * c + x[j + 2], H


def process_noise(n_tracks, dt, ekf_params):
    """Return the dense Q for a step of ``dt`` seconds (rates times |dt|)."""
    per_track = [ekf_params.q_ab, ekf_params.q_ab, ekf_params.q_c] * 2
    diagonal = [ekf_params.q_theta, ekf_params.q_omega] + per_track * n_tracks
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
def _update_kernel(x, P, z, R, j, u, K, gate):
    n = x.shape[0]
    s, c = np.sin(x[0]), np.cos(x[0])
    h = x[j] * s + x[j + 1] * c + x[j + 2]      # h = a sin(theta) + b cos(theta) + c
    h0 = x[j] * c - x[j + 1] * s                # H = [h0, 0.., s, c, 1, 0..]
    for i in range(n):                          # u = PH'
        u[i] = P[i, 0] * h0 + P[i, j] * s + P[i, j + 1] * c + P[i, j + 2]
    S = u[0] * h0 + u[j] * s + u[j + 1] * c + u[j + 2] + R   # S = HPH' + R
    y = z - h                                   # y = z - h(x)
    if y * y > gate * gate * S:                 # outlier: the tracker slipped, skip it
        return -1.0
    for i in range(n):
        K[i] = u[i] / S                         # K = PH'S^-1
        x[i] += K[i] * y                        # x = x + Ky
    # Joseph form expanded: (I-KH)P(I-KH)' + KRK' = P - Ku' - uK' + (HPH' + R) KK'
    for a in range(n):
        for b in range(n):
            P[a, b] += -K[a] * u[b] - u[a] * K[b] + S * K[a] * K[b]
    return y * y / S


@kernel
def _filter_kernel(x, P, t_state, q_diagonal, R, gate, slot_of_id, ids, ts, xs, ys, u, K):
    nis = 0.0
    used = 0
    rejected = 0
    for i in range(ts.shape[0]):
        slot = slot_of_id[ids[i]]
        if slot < 0:
            continue
        dt = (ts[i] - t_state) * 1e-9
        _predict_kernel(x, P, dt, q_diagonal)
        t_state = ts[i]
        j = 2 + 6 * slot
        for axis in range(2):
            value = _update_kernel(x, P, xs[i] if axis == 0 else ys[i], R, j + 3 * axis, u, K,
                                   gate)
            if value < 0.0:
                rejected += 1
            else:
                nis += value
                used += 1
    return t_state, nis, used, rejected


class SharedPhaseEkf:
    """The vibration EKF over ``capacity`` track slots, fed with centroid samples.

    ``SharedPhaseEkf(capacity, ekf_params)``; ``start(omega, t_ns, track_ids, coefficients)``
    sets theta = 0 at ``t_ns``; ``filter(samples)`` runs predict/update per sample (time order);
    ``reset_track(k, coefficients)`` restarts one track's block; ``theta_at(t_ns)``.
    """

    def __init__(self, capacity, ekf_params):
        """Allocate the state of ``capacity`` track slots; the filter starts with start()."""
        ekf_params.validate()
        self.params = ekf_params
        self.capacity = capacity
        n = TRACK_BASE + PER_TRACK * capacity
        self.x = np.zeros(n)
        self.P = np.zeros((n, n))
        self.t_ns = 0
        self.active = np.zeros(capacity, bool)
        self.q_diagonal = np.diag(process_noise(capacity, 1.0, ekf_params)).copy()
        self.last_nis = 0.0
        self.rejected = 0
        self._u = np.zeros(n)
        self._K = np.zeros(n)

    def _p0_block(self):
        p = self.params
        return np.diag([p.p0_ab, p.p0_ab, p.p0_c] * 2)

    def start(self, omega, t_ns, track_ids, coefficients):
        """Start the filter: theta 0 at ``t_ns``, the given tracks' (a, b, c) per axis."""
        p = self.params
        self.x[:] = 0.0
        self.P[:] = 0.0
        self.x[0], self.x[1] = 0.0, omega
        self.P[0, 0], self.P[1, 1] = p.p0_theta, p.p0_omega
        self.t_ns = int(t_ns)
        self.active[:] = False
        for k, values in zip(track_ids, coefficients):
            self.reset_track(int(k), values)

    def reset_track(self, k, coefficients):
        """Restart track ``k`` at ``coefficients`` (a_x, b_x, c_x, a_y, b_y, c_y)."""
        j = track_index(k, 0)
        self.x[j:j + PER_TRACK] = coefficients
        self.P[j:j + PER_TRACK, :] = 0.0
        self.P[:, j:j + PER_TRACK] = 0.0
        self.P[j:j + PER_TRACK, j:j + PER_TRACK] = self._p0_block()
        self.active[k] = True

    def drop_track(self, k):
        """Stop using track ``k``."""
        self.active[k] = False

    def filter(self, samples):
        """Run predict/update per sample of an active track; return the updates applied.

        An axis whose innovation exceeds ``gate`` standard deviations is skipped (counted in
        ``rejected``).
        """
        if len(samples) == 0:
            return 0
        order = np.argsort(samples['t'], kind='stable')
        chosen = samples[order]
        slot_of_id = np.where(self.active, np.arange(self.capacity), -1).astype(np.int64)
        t_state, nis, used, rejected = _filter_kernel(
            self.x, self.P, self.t_ns, self.q_diagonal, self.params.r, self.params.gate,
            slot_of_id,
            chosen['id'].astype(np.int64), chosen['t'], chosen['x'], chosen['y'], self._u,
            self._K)
        self.t_ns = int(t_state)
        self.last_nis = nis / max(used, 1)
        self.rejected += rejected
        return used

    @property
    def omega(self):
        """Return the current angular frequency (rad/s)."""
        return float(self.x[1])

    def theta_at(self, t_ns):
        """Return theta extrapolated to ``t_ns``."""
        return float(self.x[0] + self.x[1] * (t_ns - self.t_ns) * 1e-9)

    def coefficients(self):
        """Return (ids, (N, 6) a_x, b_x, c_x, a_y, b_y, c_y) of the active tracks."""
        ids = np.flatnonzero(self.active)
        blocks = self.x[TRACK_BASE:].reshape(self.capacity, PER_TRACK)
        return ids, blocks[ids].copy()
