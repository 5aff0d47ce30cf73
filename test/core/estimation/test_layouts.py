"""The tracks and harmonics point layouts, field by field against values written out."""

import math
import types

import numpy as np

from vibes_ros.core.estimation.layouts import (
    HARMONIC_DTYPE, harmonic_points, plane_of_points, TRACK_DTYPE, track_points)


def test_a_track_point_holds_every_field_in_the_documented_order():
    track = types.SimpleNamespace(
        id=7, x=320.5, y=-12.25, amplitude_px=(2.5, 1.25), phase_rad=(0.5, -1.5),
        quality=(0.75, 0.125), relative_depth=2.0, relative_depth_std=0.0625)
    other = types.SimpleNamespace(
        id=0, x=1.0, y=2.0, amplitude_px=(3.0, 4.0), phase_rad=(5.0, 6.0), quality=(7.0, 8.0),
        relative_depth=9.0, relative_depth_std=10.0)
    points = track_points([track, other])
    assert points.dtype == TRACK_DTYPE
    assert TRACK_DTYPE.names == ('id', 'x', 'y', 'amplitude_x', 'amplitude_y', 'phase_x',
                                 'phase_y', 'quality_x', 'quality_y', 'relative_depth',
                                 'relative_depth_std')
    assert all(TRACK_DTYPE[name] == np.dtype('<f4') for name in TRACK_DTYPE.names)
    assert points[0].tolist() == (7.0, 320.5, -12.25, 2.5, 1.25, 0.5, -1.5, 0.75, 0.125, 2.0,
                                  0.0625)
    assert points[1].tolist() == tuple(float(v) for v in range(11))
    assert track_points([]).shape == (0,)


def test_harmonic_points_are_orders_two_and_up_in_the_sine_form():
    # order 1 (dropped), order 2: a_x=3, b_x=4, a_y=0, b_y=-2; order 3: a_x=-1, b_x=0, a_y=1, b_y=1
    plane = [[9.0, 9.0, 9.0, 9.0], [3.0, 4.0, 0.0, -2.0], [-1.0, 0.0, 1.0, 1.0]]
    theta = 0.25
    points = harmonic_points(plane, theta)
    assert points.dtype == HARMONIC_DTYPE
    assert all(HARMONIC_DTYPE[name] == np.dtype('<f8') for name in HARMONIC_DTYPE.names)
    assert points['order'].tolist() == [2.0, 3.0]
    np.testing.assert_array_equal(points[['a_x', 'b_x', 'a_y', 'b_y']].tolist(),
                                  [(3.0, 4.0, 0.0, -2.0), (-1.0, 0.0, 1.0, 1.0)])
    np.testing.assert_allclose(points['amplitude_x'], [5.0, 1.0])
    np.testing.assert_allclose(points['amplitude_y'], [2.0, math.sqrt(2.0)])

    # A sin(k (theta + s) + phi) = a sin(k s) + b cos(k s) at s = 0 gives phi = atan2(b, a)
    def wrapped(angle):
        return math.atan2(math.sin(angle), math.cos(angle))

    np.testing.assert_allclose(points['phase_x'], [wrapped(math.atan2(4.0, 3.0) + 2 * theta),
                                                   wrapped(math.pi + 3 * theta)])
    np.testing.assert_allclose(points['phase_y'], [wrapped(-math.pi / 2 + 2 * theta),
                                                   wrapped(math.pi / 4 + 3 * theta)])


def test_a_one_order_plane_has_no_harmonic_points_and_a_flat_plane_reads_as_rows():
    assert harmonic_points([[1.0, 2.0, 3.0, 4.0]], 0.0).shape == (0,)
    assert harmonic_points(np.zeros((0, 4)), 0.0).shape == (0,)
    flat = harmonic_points([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0], 0.0)
    assert flat['order'].tolist() == [2.0]
    assert flat[['a_x', 'b_x', 'a_y', 'b_y']].tolist() == [(5.0, 6.0, 7.0, 8.0)]


def test_plane_of_points_sorts_by_order_and_inverts_harmonic_points():
    plane = np.array([[0.0, 0.0, 0.0, 0.0], [3.0, 4.0, 0.0, -2.0], [-1.0, 0.5, 1.0, 1.0],
                      [0.25, 0.0, -0.75, 2.0]])
    points = harmonic_points(plane, 1.0)
    np.testing.assert_array_equal(plane_of_points(points), plane[1:])
    np.testing.assert_array_equal(plane_of_points(points[::-1]), plane[1:])
    np.testing.assert_array_equal(plane_of_points(points[[1, 2, 0]]), plane[1:])
