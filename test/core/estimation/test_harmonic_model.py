"""The harmonic motion model's layouts and forms, each against the formula written out."""

import math

import numpy as np
import pytest

from vibes_ros.core.estimation import harmonics

RNG = np.random.default_rng(11)
#: Three orders of (a_x, b_x, a_y, b_y), then two tracks of them.
PLANE = np.array([[2.0, -1.0, 0.5, 1.5], [0.4, 0.3, -0.2, 0.6], [0.1, -0.25, 0.3, 0.05]])
TRACKS = np.stack([PLANE, -0.5 * PLANE[:, ::-1]])
REST = np.array([[100.0, 50.0], [7.0, -3.0]])


def sine_sum(plane, theta):
    """d_x, d_y = sum_k a_k sin(k theta) + b_k cos(k theta), order by order."""
    dx = dy = 0.0
    for k, (a_x, b_x, a_y, b_y) in enumerate(plane, start=1):
        dx += a_x * math.sin(k * theta) + b_x * math.cos(k * theta)
        dy += a_y * math.sin(k * theta) + b_y * math.cos(k * theta)
    return dx, dy


def test_sizes_of_a_track_block():
    assert [harmonics.axis_size(k) for k in (1, 2, 3)] == [3, 5, 7]
    assert [harmonics.block_size(k) for k in (1, 2, 3)] == [6, 10, 14]


def test_a_track_block_is_each_axis_a1_b1_a2_b2_then_its_rest_position():
    blocks = harmonics.join_blocks(TRACKS, REST)
    assert blocks.shape == (2, 14)
    for n in range(2):
        expected = []
        for axis in range(2):
            for k in range(3):
                expected += [TRACKS[n, k, 2 * axis], TRACKS[n, k, 2 * axis + 1]]
            expected.append(REST[n, axis])
        np.testing.assert_array_equal(blocks[n], expected)
    coefficients, rest = harmonics.split_blocks(blocks, 3)
    np.testing.assert_array_equal(coefficients, TRACKS)
    np.testing.assert_array_equal(rest, REST)
    # one flat block reads as one track
    coefficients, rest = harmonics.split_blocks(blocks[1].tolist(), 3)
    np.testing.assert_array_equal(coefficients, TRACKS[1:])
    np.testing.assert_array_equal(rest, REST[1:])


def test_basis_and_displacement_are_the_sine_sum():
    theta = RNG.uniform(-10.0, 10.0, 7)
    design = harmonics.basis(theta, 3)
    assert design.shape == (7, 6)
    for m, value in enumerate(theta):
        np.testing.assert_allclose(design[m], [f(k * value) for k in (1, 2, 3)
                                               for f in (math.sin, math.cos)], rtol=1e-14)
    dx, dy = harmonics.displacement(PLANE, theta)
    expected = np.array([sine_sum(PLANE, value) for value in theta])
    np.testing.assert_allclose(np.stack([dx, dy], axis=1), expected, rtol=1e-13, atol=1e-14)
    # a single phase and a flat one-order plane
    dx, dy = harmonics.displacement(PLANE[0].tolist(), 0.7)
    assert (float(dx), float(dy)) == pytest.approx(sine_sum(PLANE[:1], 0.7), rel=1e-14)


def test_amplitude_and_phase_of_each_order_in_the_sine_form():
    theta = 0.9
    amplitude = harmonics.amplitudes(PLANE)
    phase = harmonics.phases(PLANE, theta)
    assert amplitude.shape == phase.shape == (3, 2)
    for k in range(3):
        for axis in range(2):
            a, b = PLANE[k, 2 * axis], PLANE[k, 2 * axis + 1]
            assert amplitude[k, axis] == pytest.approx(math.hypot(a, b), rel=1e-15)
            # A sin(k (t + theta) + phi) at t = 0 is this order's a sin(k theta) + b cos(k theta)
            value = a * math.sin((k + 1) * theta) + b * math.cos((k + 1) * theta)
            assert amplitude[k, axis] * math.sin(phase[k, axis]) == pytest.approx(value,
                                                                                  abs=1e-14)
            assert -math.pi < phase[k, axis] <= math.pi
    # a filter's phase after minutes of running wraps like the same phase near zero
    far = harmonics.phases(PLANE, theta + 2.0 * math.pi * 150)
    np.testing.assert_allclose(np.exp(1j * far), np.exp(1j * phase), atol=1e-10)
    # one order given flat
    np.testing.assert_allclose(harmonics.amplitudes(PLANE[0].tolist()), amplitude[:1])


def test_a_rotated_plane_is_the_motion_advanced_by_the_offset_and_scaled():
    theta = RNG.uniform(-4.0, 4.0, 5)
    offset, scale = 0.8, 1.7
    turned = harmonics.rotated(PLANE, scale, offset)
    for value in theta:
        advanced = np.array(sine_sum(PLANE, value + offset))
        np.testing.assert_allclose(sine_sum(turned, value), scale * advanced, rtol=1e-13,
                                   atol=1e-13)
    np.testing.assert_allclose(harmonics.rotated(PLANE[0].tolist(), scale, offset),
                               turned[:1], rtol=1e-15)


@pytest.mark.parametrize('orders', [1, 3, 8])
def test_the_kernels_recurrence_matches_sin_and_cos_of_each_order(orders):
    plane = RNG.normal(0.0, 1.0, (orders, 4))
    for theta in (0.0, 1.3, -2.9, 400.7):
        dx, dy = harmonics._displacement_kernel(plane, math.sin(theta), math.cos(theta))
        assert (dx, dy) == pytest.approx(sine_sum(plane, theta), rel=1e-11, abs=1e-11)
        basis = np.empty(2 * orders)
        harmonics._basis_kernel(theta, basis)
        np.testing.assert_allclose(basis, harmonics.basis(theta, orders), rtol=1e-11,
                                   atol=1e-12)
