"""Render and crossing kernels against their numpy / pure-Python oracles; noise statistics."""

import math

import numpy as np
import pytest
from naive.simulation import crossings_naive, render_log_naive

from vibes_ros.core.simulation.sensor import (NEVER_NS, PixelState, SensorConfig,
                                              SensorConfigError, background_activity, crossings,
                                              noise_rates, pack_planes, render_samples)


def _planes(rng):
    textures = [rng.uniform(0.05, 1.0, size=(30, 40)).astype(np.float32),
                rng.uniform(0.05, 1.0, size=(50, 70)).astype(np.float32)]
    return textures, [1.5, 0.0], pack_planes(textures, [1.5, 0.0], 0.3)


def _random_transforms(rng, count, planes=2):
    angle = rng.uniform(-0.3, 0.3, size=(count, planes))
    scale = rng.uniform(0.8, 2.5, size=(count, planes))
    out = np.empty((count, planes, 6))
    out[..., 0] = scale * np.cos(angle)
    out[..., 1] = scale * np.sin(angle)
    out[..., 3] = -scale * np.sin(angle)
    out[..., 4] = scale * np.cos(angle)
    out[..., 2] = rng.uniform(-20, 10, size=(count, planes))
    out[..., 5] = rng.uniform(-20, 10, size=(count, planes))
    return out


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_render_kernel_matches_numpy_oracle(seed):
    rng = np.random.default_rng(seed)
    textures, feathers, planes = _planes(rng)
    ideal_x = rng.uniform(-5, 45, 500)
    ideal_y = rng.uniform(-5, 35, 500)
    transforms = _random_transforms(rng, 3)
    gains = rng.uniform(-1, 1, 3)
    log, plane = render_samples(ideal_x, ideal_y, planes, transforms, gains)[:2]
    for k in range(3):
        expected_log, expected_plane = render_log_naive(ideal_x, ideal_y, textures, feathers,
                                                        0.3, transforms[k], gains[k])
        np.testing.assert_allclose(log[:, k], expected_log, rtol=0, atol=1e-6)
        np.testing.assert_array_equal(plane[:, k], expected_plane)
    # Some pixels miss every plane: background, plane -1.
    assert np.any(plane == -1) and np.any(plane == 0)


def test_render_reuses_samples_only_inside_flat_texture():
    squares = np.kron(np.array([[0.2, 0.9, 0.2], [0.9, 0.2, 0.9]]), np.ones((20, 20)))
    textures = [squares.astype(np.float32), np.full((80, 90), 0.5, np.float32)]
    planes = pack_planes(textures, [1.0, 1.0], 0.3)
    y, x = np.mgrid[-10:50, -10:70].reshape(2, -1).astype(float)
    shift = np.linspace(0.0, 0.8, 5)
    transforms = np.zeros((5, 2, 6))
    transforms[:, :, 0] = transforms[:, :, 4] = 1.0
    transforms[:, 0, 2] = shift + 2.0
    transforms[:, 0, 5] = 0.5 * shift + 3.0
    transforms[:, 1, 2] = transforms[:, 1, 5] = 12.0
    gains = np.linspace(0.0, 0.1, 5)
    before = transforms[0].copy()
    before[0, 2] -= 0.3
    previous_log, _ = render_log_naive(x, y, textures, [1.0, 1.0], 0.3, before, -0.02)
    for previous in (None, (previous_log, before, -0.02)):
        rendered = render_samples(x, y, planes, transforms, gains, previous=previous)
        for k in range(5):
            expected_log, expected_plane = render_log_naive(x, y, textures, [1.0, 1.0], 0.3,
                                                            transforms[k], gains[k])
            np.testing.assert_allclose(rendered.log[:, k], expected_log, rtol=0, atol=1e-6)
            np.testing.assert_array_equal(rendered.plane[:, k], expected_plane)
        assert 0.3 * x.size < rendered.static_pixels < 0.9 * x.size
        assert not rendered.unchanged.any()
    # Steady brightness: flat pixels are not rendered at all and keep the previous value.
    previous_log, _ = render_log_naive(x, y, textures, [1.0, 1.0], 0.3, before, 0.05)
    rendered = render_samples(x, y, planes, transforms, np.full(5, 0.05),
                              previous=(previous_log, before, 0.05))
    unchanged = rendered.unchanged
    assert rendered.static_pixels == unchanged.sum() > 0.3 * x.size
    for k in range(5):
        expected_log, _ = render_log_naive(x, y, textures, [1.0, 1.0], 0.3, transforms[k], 0.05)
        np.testing.assert_allclose(rendered.log[~unchanged, k], expected_log[~unchanged],
                                   rtol=0, atol=1e-6)
        np.testing.assert_allclose(previous_log[unchanged], expected_log[unchanged], atol=1e-6)


def test_render_degenerate_inputs():
    rng = np.random.default_rng(3)
    _, _, planes = _planes(rng)
    transforms = _random_transforms(rng, 2)
    log, plane = render_samples(np.zeros(0), np.zeros(0), planes, transforms, np.zeros(2))[:2]
    assert log.shape == (0, 2) and plane.shape == (0, 2)
    far = np.full(1, 1e6)
    log, plane = render_samples(far, far, planes, transforms, np.zeros(2))[:2]
    np.testing.assert_allclose(log, math.log(0.3))
    assert np.all(plane == -1)
    with pytest.raises(ValueError, match='transforms'):
        render_samples(far, far, planes, transforms[:, :1], np.zeros(2))


def _random_log(rng, pixels, samples):
    steps = rng.normal(0, 0.3, size=(pixels, samples))
    steps[: pixels // 5] = 0.0
    return np.cumsum(steps, axis=1)


@pytest.mark.parametrize('seed, refractory_ns, capacity',
                         [(0, 0.0, None), (1, 300.0, None), (2, 2000.0, 3), (3, 0.0, 1)])
def test_crossing_kernel_matches_python_oracle(seed, refractory_ns, capacity):
    rng = np.random.default_rng(seed)
    pixels, samples, pixel_start = 40, 25, 7
    total = pixel_start + pixels
    log = _random_log(rng, pixels, samples)
    plane = rng.integers(-1, 2, size=log.shape).astype(np.int8)
    times = np.cumsum(rng.uniform(100, 1000, samples)) + 50.0
    c_on = rng.uniform(0.1, 0.3, total)
    c_off = rng.uniform(0.1, 0.3, total)
    state = PixelState.start(np.zeros(total), 0.0)
    state.ref_log[:] = rng.uniform(-0.05, 0.05, total)
    expected, ref, prev, last, dropped = crossings_naive(
        log, plane, times, 0.0, state.ref_log, state.prev_log, state.last_t_ns, c_on, c_off,
        refractory_ns, pixel_start)
    batch = crossings(state, log, plane, times, c_on, c_off, refractory_ns, pixel_start, capacity)
    got = sorted(zip(batch.pixel.tolist(), batch.t.tolist(), batch.p.tolist(),
                     batch.plane.tolist()))
    assert got == sorted(expected)
    assert len(got) > 50
    np.testing.assert_allclose(state.ref_log, ref)
    np.testing.assert_allclose(state.prev_log, prev)
    np.testing.assert_allclose(state.last_t_ns, last)
    assert batch.refractory_dropped == dropped
    assert (dropped > 0) == (refractory_ns > 0)


def test_crossings_of_constant_and_empty_input():
    state = PixelState.start(np.zeros(4), 0.0)
    ones = np.full(4, 0.2)
    batch = crossings(state, np.zeros((4, 3)), np.zeros((4, 3), np.int8),
                      np.array([1.0, 2.0, 3.0]), ones, ones, 0.0)
    assert batch.t.size == 0 and np.all(state.last_t_ns == NEVER_NS)
    batch = crossings(state, np.zeros((0, 3)), np.zeros((0, 3), np.int8),
                      np.array([1.0, 2.0, 3.0]), ones, ones, 0.0)
    assert batch.t.size == 0


def test_unchanged_rows_are_skipped_exactly():
    rng = np.random.default_rng(9)
    log = _random_log(rng, 30, 6)
    log[::2] = 0.0
    ones = np.full(30, 0.2)
    times = np.arange(1.0, 7.0) * 100
    plain, flagged = PixelState.start(np.zeros(30), 0.0), PixelState.start(np.zeros(30), 0.0)
    unchanged = np.zeros(30, dtype=bool)
    unchanged[::2] = True
    plane = np.zeros(log.shape, np.int8)
    expected = crossings(plain, log, plane, times, ones, ones, 0.0)
    got = crossings(flagged, log, plane, times, ones, ones, 0.0, unchanged=unchanged)
    assert got.t.size == expected.t.size > 0
    np.testing.assert_array_equal(got.pixel, expected.pixel)
    np.testing.assert_array_equal(flagged.ref_log, plain.ref_log)


def test_background_activity_is_poisson_at_the_configured_rate():
    config = SensorConfig(noise_on_hz=2.0, noise_off_hz=1.0)
    rng = np.random.default_rng(5)
    on, off = noise_rates(config, 20000, rng)
    assert on.mean() == pytest.approx(2.0, rel=0.05)
    pixel, t, p = background_activity(np.cumsum(on), np.cumsum(off), 0, 500_000_000, rng)
    expected_on, expected_off = on.sum() * 0.5, off.sum() * 0.5
    assert abs((p == 1).sum() - expected_on) < 5 * math.sqrt(expected_on)
    assert abs((p == 0).sum() - expected_off) < 5 * math.sqrt(expected_off)
    assert t.min() > 0 and t.max() <= 500_000_000
    assert pixel.min() >= 0 and pixel.max() < 20000


def test_sensor_config_rejects_bad_values():
    with pytest.raises(SensorConfigError, match='positive'):
        SensorConfig(contrast_on=0.0)
    with pytest.raises(SensorConfigError, match='noise'):
        SensorConfig(noise_on_hz=-1.0)
