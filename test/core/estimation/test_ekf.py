"""Shared-phase EKF of the harmonic model: kernels pinned to the dense forms and to an oracle
written apart, convergence of frequency and of every harmonic, gating."""

import dataclasses
import math

import numpy as np
import pytest
from naive import estimation as naive

from vibes_ros.core.estimation import ekf, harmonics
from vibes_ros.core.params import EkfParams
from vibes_ros.core.tracking.haste import SAMPLE_DTYPE

PARAMS = EkfParams()


def random_state(n_tracks, orders, seed):
    rng = np.random.default_rng(seed)
    n = 2 + harmonics.block_size(orders) * n_tracks
    x = rng.normal(0, 1, n)
    x[1] = 300.0
    A = rng.normal(0, 0.3, (n, n))
    return x, A @ A.T + np.eye(n) * 0.1


@pytest.mark.parametrize('seed,orders', [(0, 1), (1, 2), (2, 3)])
def test_sparse_predict_equals_dense_predict(seed, orders):
    params = dataclasses.replace(PARAMS, harmonics=orders)
    x, P = random_state(3, orders, seed)
    dt = 1.7e-3
    F = np.eye(len(x))
    F[0, 1] = dt
    want_x, want_P = ekf.predict(x, P, F, ekf.process_noise(3, dt, params))
    q_diagonal = np.diag(ekf.process_noise(3, 1.0, params)).copy()
    ekf._predict_kernel(x, P, dt, q_diagonal)
    assert np.linalg.norm(x - want_x) < 1e-12
    assert np.linalg.norm(P - want_P) < 1e-12


@pytest.mark.parametrize('track,axis,orders', [(0, 0, 1), (1, 1, 3), (2, 0, 2), (2, 1, 4)])
def test_sparse_joseph_update_equals_dense_joseph_update(track, axis, orders):
    x, P = random_state(3, orders, 7 + track)
    h, H = ekf.measurement(x, track, axis, orders)
    S = H @ P @ H + PARAMS.r
    want_x, want_P = ekf.update(x, P, h + 0.3, PARAMS.r, H, h)
    n = len(x)
    basis = np.zeros(2 * orders)
    harmonics._basis_kernel(x[0], basis)
    nis = ekf._update_kernel(x, P, h + 0.3, PARAMS.r, ekf.track_index(track, axis, orders),
                             orders, basis, np.zeros(n), np.zeros(n), 1e9)
    assert nis == pytest.approx(0.09 / S, rel=1e-12)
    assert np.linalg.norm(x - want_x) < 1e-12
    assert np.linalg.norm(P - want_P) < 1e-10
    assert np.allclose(P, P.T, atol=1e-12)


def test_measurement_jacobian_is_the_derivative_of_the_prediction():
    x, _ = random_state(2, 3, 4)
    h, H = ekf.measurement(x, 1, 1, 3)
    for i in np.flatnonzero(H):
        step = np.zeros(len(x))
        step[i] = 1e-6
        slope = (ekf.measurement(x + step, 1, 1, 3)[0] - ekf.measurement(x - step, 1, 1, 3)[0])
        assert H[i] == pytest.approx(slope / 2e-6, rel=1e-6, abs=1e-9)
    assert h == pytest.approx(naive.harmonic_prediction(x, ekf.track_index(1, 1, 3), 3))


def synthetic_samples(omega, tracks, seconds, rate=2000.0, noise=0.2, seed=0):
    """Samples of x = sum_k a_k sin(k w t) + b_k cos(k w t) + c per track (+ noise).

    ``tracks``: per track a (K, 4) array of a_x, b_x, a_y, b_y per order and (c_x, c_y).
    """
    rng = np.random.default_rng(seed)
    count = int(seconds * rate)
    samples = np.zeros(count * len(tracks), SAMPLE_DTYPE)
    for k, (plane, (c_x, c_y)) in enumerate(tracks):
        part = samples[k * count:(k + 1) * count]
        part['id'] = k
        part['t'] = np.sort(rng.uniform(0, seconds, count) * 1e9).astype(np.int64)
        d_x, d_y = naive.plane_displacement(plane, omega * part['t'] * 1e-9)
        part['x'] = d_x + c_x + rng.normal(0, noise, count)
        part['y'] = d_y + c_y + rng.normal(0, noise, count)
    return samples[np.argsort(samples['t'], kind='stable')]


PLANES = [np.array([[2.0, 1.0, -0.5, 1.5], [0.8, -0.6, 0.3, 0.9], [0.0, 0.4, -0.3, 0.0]]),
          np.array([[1.0, 0.5, -0.25, 0.75], [0.4, -0.3, 0.15, 0.45], [0.0, 0.2, -0.15, 0.0]])]
TRACKS = list(zip(PLANES, [(100.0, 50.0), (300.0, 200.0)]))


def blocks_of(tracks, orders, offset=0.0):
    planes = np.array([plane[:orders] for plane, _ in tracks]) + offset
    return harmonics.join_blocks(planes, np.array([rest for _, rest in tracks]))


@pytest.mark.parametrize('orders', [1, 3])
def test_filter_matches_the_oracle_written_apart_with_gating_that_fires(orders):
    params = dataclasses.replace(PARAMS, harmonics=orders, gate=3.0)
    samples = synthetic_samples(300.0, TRACKS, 0.05)
    samples['x'][::40] += 25.0                      # a slipped tracker now and then
    filt = ekf.SharedPhaseEkf(2, params)
    filt.start(299.0, 0, [0, 1], blocks_of(TRACKS, orders, 0.1))
    x0, P0 = filt.x.copy(), filt.P.copy()
    filt.filter(samples)
    x, P, t_ns, rejected = naive.ekf_filter(x0, P0, 0, samples, {0: 0, 1: 1}, params, orders)
    assert rejected >= len(samples[::40])            # the gate fired on every outlier
    assert filt.t_ns == t_ns and filt.rejected == rejected
    np.testing.assert_allclose(filt.x, x, atol=1e-6)
    np.testing.assert_allclose(filt.P, P, atol=1e-8)


def test_filter_converges_in_frequency_and_in_every_harmonic():
    omega = 2 * math.pi * 50.0
    samples = synthetic_samples(omega, TRACKS, 1.0)
    filt = ekf.SharedPhaseEkf(2, dataclasses.replace(PARAMS, harmonics=3))
    filt.start(omega + 0.6, 0, [0, 1], blocks_of(TRACKS, 3))
    filt.filter(samples)
    assert abs(filt.omega - omega) / (2 * math.pi) < 0.002
    ids, blocks = filt.blocks()
    planes, rest = harmonics.split_blocks(blocks, 3)
    for k, plane in zip(ids, planes):
        t_s = np.linspace(0.9, 1.0, 50)
        want = naive.plane_displacement(TRACKS[k][0], omega * t_s)
        got = naive.plane_displacement(plane, filt.x[0] + filt.omega * (t_s - filt.t_ns * 1e-9))
        np.testing.assert_allclose(got, want, atol=0.05)
        np.testing.assert_allclose(harmonics.amplitudes(plane),
                                   harmonics.amplitudes(TRACKS[k][0]), atol=0.04)
        # the rest position follows scene motion (q_c), so it wanders with the noise
        np.testing.assert_allclose(rest[list(ids).index(k)], TRACKS[k][1], atol=0.25)


def test_a_pure_sine_filter_misses_the_harmonics_a_harmonic_filter_holds():
    omega = 2 * math.pi * 40.0
    samples = synthetic_samples(omega, TRACKS[:1], 0.5, noise=0.05)
    residual = {}
    for orders in (1, 3):
        filt = ekf.SharedPhaseEkf(1, dataclasses.replace(PARAMS, harmonics=orders))
        filt.start(omega, 0, [0], blocks_of(TRACKS[:1], orders))
        filt.filter(samples)
        planes, rest = harmonics.split_blocks(filt.blocks()[1], orders)
        late = samples[samples['t'] > 0.4e9]
        theta = filt.x[0] + filt.omega * (late['t'] - filt.t_ns) * 1e-9
        d_x, _ = naive.plane_displacement(planes[0], theta)
        residual[orders] = np.sqrt(np.mean((late['x'] - rest[0, 0] - d_x) ** 2))
    assert residual[3] < 0.08 < 0.5 < residual[1]


def test_outliers_are_gated_and_inactive_tracks_ignored():
    samples = synthetic_samples(300.0, TRACKS, 0.05, noise=0.05)
    samples['x'][::50] += 30.0
    filt = ekf.SharedPhaseEkf(3, dataclasses.replace(PARAMS, gate=4.0))
    filt.start(300.0, 0, [0], blocks_of(TRACKS[:1], PARAMS.harmonics))
    used = filt.filter(samples)
    assert filt.rejected >= (samples['id'][::50] == 0).sum() - 1
    assert used == 2 * (samples['id'] == 0).sum() - filt.rejected
    assert filt.track_used[0] == used and filt.track_rejected[0] == filt.rejected
    assert not filt.active[1] and filt.x[ekf.track_index(1, 0, PARAMS.harmonics)] == 0.0
    assert filt.filter(samples[:0]) == 0


def test_moving_a_rest_position_makes_it_uncertain_and_leaves_the_rest():
    filt = ekf.SharedPhaseEkf(2, PARAMS)
    filt.start(300.0, 0, [0, 1], blocks_of(TRACKS, PARAMS.harmonics))
    filt.filter(synthetic_samples(300.0, TRACKS, 0.05))
    before = filt.x.copy()
    filt.move_rest(1, 301.0, 199.0)
    _, rest = harmonics.split_blocks(filt.blocks()[1], PARAMS.harmonics)
    assert tuple(rest[1]) == (301.0, 199.0) and tuple(rest[0]) == tuple(
        harmonics.split_blocks(before[2:].reshape(2, -1), PARAMS.harmonics)[1][0])
    _, variance = filt.block_variances()
    c_x = harmonics.axis_size(PARAMS.harmonics) - 1
    assert variance[1, c_x] == PARAMS.p0_c
    # uncorrelated with everything else again
    j = ekf.track_index(1, 0, PARAMS.harmonics) + c_x
    row = filt.P[j].copy()
    row[j] = 0.0
    assert not row.any() and not np.delete(filt.P[:, j], j).any()


def test_a_plane_measurement_is_the_textbook_update_of_the_weighted_plane():
    filt = ekf.SharedPhaseEkf(2, PARAMS)
    filt.start(300.0, 0, [0, 1], blocks_of(TRACKS, PARAMS.harmonics))
    filt.filter(synthetic_samples(300.0, TRACKS, 0.05))
    x, P = filt.x.copy(), filt.P.copy()
    weights = np.array([[0.75, 0.5], [0.25, 0.5]])
    H = filt.plane_measurement([0, 1], weights)
    planes, _ = harmonics.split_blocks(filt.blocks()[1], PARAMS.harmonics)
    # H picks the weighted plane out of the state
    np.testing.assert_allclose(H @ x, (planes * np.repeat(weights, 2, axis=1)[:, None, :]).sum(
        axis=0).ravel(), atol=1e-12)
    z = PLANES[0][:PARAMS.harmonics] * 1.1
    filt.update_plane([0, 1], weights, z, 1e-4)
    R = np.eye(H.shape[0]) * 1e-4
    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
    K[:2] = 0.0                                     # the plane says nothing of theta, omega
    np.testing.assert_allclose(filt.x, x + K @ (z.ravel() - H @ x), atol=1e-9)
    I_KH = np.eye(len(x)) - K @ H
    np.testing.assert_allclose(filt.P, I_KH @ P @ I_KH.T + K @ R @ K.T, atol=1e-9)
    assert filt.x[0] == x[0] and filt.x[1] == x[1]
    # a measurement far more certain than the filter moves the weighted plane most of the way
    assert (np.abs(H @ filt.x - z.ravel()).max()
            < 0.25 * np.abs(H @ x - z.ravel()).max())


def test_a_start_sets_the_phase_origin_and_the_prior_and_a_fresh_filter_reports_nothing():
    filt = ekf.SharedPhaseEkf(2, PARAMS)
    assert filt.last_nis == 0.0 and filt.last_gated == 0 and filt.rejected == 0
    filt.start(300.0, 5_000_000, [0, 1], blocks_of(TRACKS, PARAMS.harmonics))
    assert filt.x[0] == 0.0 and filt.omega == 300.0 and filt.theta_at(5_000_000) == 0.0
    assert filt.P[0, 0] == PARAMS.p0_theta and filt.P[1, 1] == PARAMS.p0_omega
    assert filt.P[0, 1] == 0.0 and filt.P[1, 0] == 0.0 and filt.P[1, 2] == 0.0


def test_a_sample_on_the_prediction_adds_no_innovation():
    filt = ekf.SharedPhaseEkf(1, PARAMS)
    filt.start(300.0, 1_000, [0], blocks_of(TRACKS[:1], PARAMS.harmonics))
    before = filt.x.copy()
    sample = np.zeros(1, SAMPLE_DTYPE)
    sample['t'] = 1_000                             # no time passes: the prior is the state
    sample['x'] = ekf.measurement(filt.x, 0, 0, PARAMS.harmonics)[0]
    sample['y'] = ekf.measurement(filt.x, 0, 1, PARAMS.harmonics)[0]
    assert filt.filter(sample) == 2                 # both axes used, none gated
    assert filt.last_nis == 0.0 and filt.track_nis[0] == 0.0 and filt.last_gated == 0
    np.testing.assert_allclose(filt.x, before, atol=1e-12)
    # one axis far off (gated), the other a little off: the mean is over the one update
    sample['x'] += 50.0
    sample['y'] += 0.2
    filt.reset_counters()
    assert filt.filter(sample) == 1 and filt.last_gated == 1
    assert filt.last_nis == filt.track_nis[0] > 0.0


def test_restarting_a_track_forgets_what_the_filter_learnt_of_it():
    filt = ekf.SharedPhaseEkf(2, PARAMS)
    filt.start(300.0, 0, [0, 1], blocks_of(TRACKS, PARAMS.harmonics))
    filt.filter(synthetic_samples(300.0, TRACKS, 0.05))
    j = ekf.track_index(1, 0, PARAMS.harmonics)
    size = harmonics.block_size(PARAMS.harmonics)
    assert np.abs(filt.P[j:j + size, :j]).max() > 0.0         # correlated with theta, track 0
    filt.reset_track(1, blocks_of(TRACKS[1:], PARAMS.harmonics)[0])
    assert not filt.P[j:j + size, :j].any() and not filt.P[:j, j:j + size].any()
    np.testing.assert_array_equal(filt.P[j:j + size, j:j + size], filt._p0_block())
    assert filt.track_nis[1] == 0.0 and filt.track_used[1] == 0


def test_the_phase_runs_on_from_the_last_update_at_omega():
    filt = ekf.SharedPhaseEkf(2, PARAMS)
    filt.start(300.0, 0, [0, 1], blocks_of(TRACKS, PARAMS.harmonics))
    filt.filter(synthetic_samples(300.0, TRACKS, 0.05))
    assert filt.theta_at(filt.t_ns) == filt.x[0]
    later = filt.t_ns + 2_500_000
    assert filt.theta_at(later) == pytest.approx(filt.x[0] + filt.omega * 2.5e-3, abs=1e-12)
    assert filt.theta_at(filt.t_ns - 1_000_000) == pytest.approx(filt.x[0] - filt.omega * 1e-3,
                                                                 abs=1e-12)


def test_counters_report_the_mean_innovation_and_reset_and_dropped_tracks_stay_out():
    filt = ekf.SharedPhaseEkf(2, PARAMS)
    filt.start(300.0, 0, [0, 1], blocks_of(TRACKS, PARAMS.harmonics))
    samples = synthetic_samples(300.0, TRACKS, 0.05)
    samples['x'][::30] += 25.0
    used = filt.filter(samples)
    assert used == filt.track_used.sum() and filt.last_gated == filt.track_rejected.sum() > 0
    assert filt.last_nis == pytest.approx(filt.track_nis.sum() / used, rel=1e-12)
    assert filt.filter(samples[:0]) == 0 and filt.last_gated == 0
    filt.reset_counters()
    assert not filt.track_nis.any() and not filt.track_used.any()
    assert not filt.track_rejected.any()
    filt.drop_track(1)
    assert not filt.active[1]
    later = synthetic_samples(300.0, TRACKS, 0.1)
    filt.filter(later[later['t'] > filt.t_ns])
    assert filt.track_used[1] == 0 and filt.track_used[0] > 0
