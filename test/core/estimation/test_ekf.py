"""Shared-phase EKF: sparse kernels pinned to the dense textbook forms, convergence, gating."""

import dataclasses
import math

import numpy as np
import pytest
from naive import estimation as naive

from vibes_ros.core.estimation import ekf
from vibes_ros.core.params import EkfParams
from vibes_ros.core.tracking.haste import SAMPLE_DTYPE

PARAMS = EkfParams()


def random_state(n_tracks, seed):
    rng = np.random.default_rng(seed)
    n = 2 + 6 * n_tracks
    x = rng.normal(0, 1, n)
    x[1] = 300.0
    A = rng.normal(0, 0.3, (n, n))
    return x, A @ A.T + np.eye(n) * 0.1


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_sparse_predict_equals_dense_predict(seed):
    x, P = random_state(3, seed)
    dt = 1.7e-3
    F = np.eye(len(x))
    F[0, 1] = dt
    want_x, want_P = ekf.predict(x, P, F, ekf.process_noise(3, dt, PARAMS))
    q_diagonal = np.diag(ekf.process_noise(3, 1.0, PARAMS)).copy()
    ekf._predict_kernel(x, P, dt, q_diagonal)
    assert np.linalg.norm(x - want_x) < 1e-12
    assert np.linalg.norm(P - want_P) < 1e-12


@pytest.mark.parametrize('track,axis', [(0, 0), (1, 1), (2, 0)])
def test_sparse_joseph_update_equals_dense_joseph_update(track, axis):
    x, P = random_state(3, 7 + track)
    h, H = ekf.measurement(x, track, axis)
    S = H @ P @ H + PARAMS.r
    want_x, want_P = ekf.update(x, P, h + 0.3, PARAMS.r, H, h)
    n = len(x)
    nis = ekf._update_kernel(x, P, h + 0.3, PARAMS.r, ekf.track_index(track, axis), np.zeros(n),
                             np.zeros(n), 1e9)
    assert nis == pytest.approx(0.09 / S, rel=1e-12)
    assert np.linalg.norm(x - want_x) < 1e-12
    assert np.linalg.norm(P - want_P) < 1e-10
    assert np.allclose(P, P.T, atol=1e-12)


def synthetic_samples(omega, tracks, seconds, rate=2000.0, noise=0.2, seed=0):
    rng = np.random.default_rng(seed)
    count = int(seconds * rate)
    samples = np.zeros(count * len(tracks), SAMPLE_DTYPE)
    for k, (a_x, b_x, c_x, a_y, b_y, c_y) in enumerate(tracks):
        part = samples[k * count:(k + 1) * count]
        part['id'] = k
        part['t'] = np.sort(rng.uniform(0, seconds, count) * 1e9).astype(np.int64)
        theta = omega * part['t'] * 1e-9
        part['x'] = a_x * np.sin(theta) + b_x * np.cos(theta) + c_x + rng.normal(0, noise, count)
        part['y'] = a_y * np.sin(theta) + b_y * np.cos(theta) + c_y + rng.normal(0, noise, count)
    return samples[np.argsort(samples['t'], kind='stable')]


TRACKS = [(2.0, 1.0, 100.0, -0.5, 1.5, 50.0), (1.0, 0.5, 300.0, -0.25, 0.75, 200.0)]


def test_filter_matches_the_dense_oracle():
    samples = synthetic_samples(300.0, TRACKS, 0.05)
    filt = ekf.SharedPhaseEkf(2, PARAMS)
    filt.start(299.0, 0, [0, 1], np.array(TRACKS) + 0.1)
    x0, P0 = filt.x.copy(), filt.P.copy()
    filt.filter(samples)
    x, P, t_ns, rejected = naive.ekf_filter(x0, P0, 0, samples, {0: 0, 1: 1}, PARAMS, 2)
    np.testing.assert_allclose(filt.x, x, atol=1e-8)
    np.testing.assert_allclose(filt.P, P, atol=1e-10)
    assert filt.t_ns == t_ns and filt.rejected == rejected


def test_filter_converges_from_an_initial_frequency_error():
    omega = 2 * math.pi * 50.0
    samples = synthetic_samples(omega, TRACKS, 1.0)
    filt = ekf.SharedPhaseEkf(2, PARAMS)
    filt.start(omega + 0.6, 0, [0, 1], np.array(TRACKS))
    filt.filter(samples)
    assert abs(filt.omega - omega) / (2 * math.pi) < 0.01
    ids, coefficients = filt.coefficients()
    t = filt.t_ns * 1e-9
    for k, row in zip(ids, coefficients):
        a_x, b_x, c_x = TRACKS[k][:3]
        theta = filt.theta_at(filt.t_ns)
        want = a_x * math.sin(omega * t) + b_x * math.cos(omega * t)
        assert row[0] * math.sin(theta) + row[1] * math.cos(theta) == pytest.approx(want, abs=0.05)
        assert math.hypot(row[0], row[1]) == pytest.approx(math.hypot(a_x, b_x), abs=0.05)


def test_outliers_are_gated_and_inactive_tracks_ignored():
    samples = synthetic_samples(300.0, TRACKS, 0.05, noise=0.05)
    samples['x'][::50] += 30.0
    filt = ekf.SharedPhaseEkf(3, dataclasses.replace(PARAMS, gate=4.0))
    filt.start(300.0, 0, [0], np.array(TRACKS[:1]))
    used = filt.filter(samples)
    assert filt.rejected >= (samples['id'][::50] == 0).sum() - 1
    assert used == 2 * (samples['id'] == 0).sum() - filt.rejected
    assert not filt.active[1] and filt.x[ekf.track_index(1, 0)] == 0.0
    assert filt.filter(samples[:0]) == 0
