"""Sharpness refinement of the global plane against its twin and on events of known motion."""

import dataclasses
import math

import numpy as np
import pytest
from naive import estimation as naive
from naive.scenes import Motion, render_events

from vibes_ros.core.compensation import warped_variance
from vibes_ros.core.estimation.refine import (_grid_start, parabola_vertex, PlaneCorrection,
                                              refine_plane, refine_tracks, sharpen_plane)

MOTION = Motion(omega=300.0, a_x=2.0, b_x=1.0, a_y=-1.0, b_y=1.5)
TRUTH = (MOTION.a_x, MOTION.b_x, MOTION.a_y, MOTION.b_y)


@pytest.fixture(scope='module')
def events():
    return render_events(width=80, height=64, seconds=0.06, motion=MOTION, seed=8)[0]


def test_warped_variance_matches_its_twin(events):
    for coefficients in (TRUTH, (0.0, 0.0, 0.0, 0.0), (1.0, -2.0, 0.5, 0.0)):
        assert warped_variance(events, 0, 0.0, 300.0, coefficients, 80, 64) == pytest.approx(
            naive.warped_variance(events, 0, 0.0, 300.0, coefficients, 80, 64), rel=1e-9)
    assert warped_variance(events[:0], 0, 0.0, 300.0, TRUTH, 80, 64) == 0.0


def test_events_are_sharpest_under_their_true_motion(events):
    sharp = warped_variance(events, 0, 0.0, 300.0, TRUTH, 80, 64)
    for wrong in (PlaneCorrection(1.1, 0.0), PlaneCorrection(1.0, 0.2)):
        assert warped_variance(events, 0, 0.0, 300.0, wrong.apply(TRUTH), 80, 64) < sharp


@pytest.mark.parametrize('scale,phase', [(1.08, -0.1), (0.92, 0.15)])
def test_refinement_undoes_a_scaled_and_shifted_plane(events, scale, phase):
    biased = PlaneCorrection(scale, phase).apply(TRUTH)
    correction = refine_plane(events, 0, 0.0, 300.0, biased, 80, 64)
    fixed = correction.apply(biased).ravel()
    assert correction.gain > 1.0 and correction.inside
    assert math.hypot(fixed[0], fixed[1]) == pytest.approx(math.hypot(2.0, 1.0), abs=0.06)
    assert math.hypot(fixed[2], fixed[3]) == pytest.approx(math.hypot(1.0, 1.5), abs=0.06)
    np.testing.assert_allclose(fixed, TRUTH, atol=0.12)


def test_an_optimum_beyond_the_search_range_is_flagged(events):
    biased = PlaneCorrection(1.4, 0.0).apply(TRUTH)
    assert not refine_plane(events, 0, 0.0, 300.0, biased, 80, 64).inside


def test_correction_rotates_and_scales_both_axes():
    a_x, b_x, a_y, b_y = PlaneCorrection(2.0, math.pi / 2).apply((1.0, 0.0, 0.0, 1.0))[0]
    np.testing.assert_allclose((a_x, b_x, a_y, b_y), (0.0, 2.0, -2.0, 0.0), atol=1e-12)
    # order k turns by k times the offset: the same shift of theta for every harmonic
    second = PlaneCorrection(1.0, math.pi / 4).apply([[0, 0, 0, 0], [1.0, 0.0, 0.0, 1.0]])
    np.testing.assert_allclose(second[1], (0.0, 1.0, -1.0, 0.0), atol=1e-12)
    assert refine_plane(np.zeros(0, dtype=[('x', 'u2'), ('y', 'u2'), ('t', 'i8')]), 0, 0.0,
                        1.0, TRUTH, 8, 8) == PlaneCorrection()


def test_each_track_is_refined_on_its_own_depth():
    # left half at twice the plane's motion, right half at once (twice as far): a few pixels
    # each, where sharpness peaks at the true motion
    motion = Motion(omega=300.0, a_x=4.0, b_x=2.0, a_y=-2.0, b_y=3.0)
    truth = (motion.a_x, motion.b_x, motion.a_y, motion.b_y)
    scale = np.ones((64, 128))
    scale[:, 64:] = 0.5
    events = render_events(width=128, height=64, seconds=0.06, motion=motion, seed=9,
                           scale=scale)[0]
    near = PlaneCorrection(1.1, 0.1).apply(truth)
    far = PlaneCorrection(0.46, -0.1).apply(truth)
    corrections = refine_tracks(events, 0, 0.0, 300.0, [(0, 32, 32, near), (1, 96, 32, far)],
                                15, 128, 64)
    for k, biased, factor in ((0, near, 1.0), (1, far, 0.5)):
        assert corrections[k].gain > 1.0 and corrections[k].inside
        np.testing.assert_allclose(corrections[k].apply(biased).ravel(),
                                   np.multiply(truth, factor), atol=0.12 * factor)


def test_sharpness_gradient_is_the_derivative_of_the_sharpness(events):
    from vibes_ros.core.compensation import EventWarp
    plane = np.array([[1.8, 1.1, -0.9, 1.3], [0.2, -0.1, 0.1, 0.05]])
    warp = EventWarp(events, 0, 0.0, 300.0, 2, 80, 64)
    for scale in (1.0, 0.5):
        variance, gradient = warp.variance_and_gradient(plane, scale)
        for index in np.ndindex(plane.shape):
            step = np.zeros_like(plane)
            step[index] = 1e-5
            up = warp.variance(plane + step, scale)
            down = warp.variance(plane - step, scale)
            assert gradient[index] == pytest.approx((up - down) / 2e-5, rel=2e-3, abs=0.05)
    # the sensor-scale image is the plain warped image of the refinement
    assert warp.variance_and_gradient(plane)[0] == pytest.approx(
        naive.warped_variance(events, 0, 0.0, 300.0, plane, 80, 64), rel=1e-9)
    # after a plane that kept every event on the image, one that moves some off it: those
    # events leave the gradient, not where they landed before
    shifted = plane.copy()
    shifted[0] *= 6.0
    assert naive.warped_image(events, 0, 0.0, 300.0, shifted, 80, 64).sum() < len(events) - 50
    variance, gradient = warp.variance_and_gradient(shifted)
    for index in np.ndindex(plane.shape):
        step = np.zeros_like(plane)
        step[index] = 1e-5
        slope = (warp.variance(shifted + step) - warp.variance(shifted - step)) / 2e-5
        # no event lies near a pixel edge here: the difference is exact to 1e-7
        assert gradient[index] == pytest.approx(slope, rel=1e-6, abs=1e-5)


@pytest.mark.parametrize('start', [0.5, 0.1])
def test_sharpening_finds_the_motion_from_far_below_it(events, start):
    truth = np.array([TRUTH, (0.0, 0.0, 0.0, 0.0)])
    plane, gain = sharpen_plane(events, 0, 0.0, 300.0, start * truth, 80, 64)
    assert gain > 1.2
    np.testing.assert_allclose(plane[0], TRUTH, atol=0.15)
    assert np.abs(plane[1]).max() < 0.1          # no second harmonic in these events
    # from the motion itself nothing sharper is found far from it
    again, _ = sharpen_plane(events, 0, 0.0, 300.0, plane, 80, 64)
    np.testing.assert_allclose(again, plane, atol=0.05)


@pytest.mark.parametrize('x_target, y_target', [
    ((1.0, 0.0), (8.0, 7 * math.pi / 4)), ((2.0, math.pi / 4), (4.0, math.pi)),
    ((4.0, 3 * math.pi / 4), (1.0, math.pi / 2)), ((8.0, 3 * math.pi / 2), (2.0, 0.0))])
def test_the_grid_start_tries_every_amplitude_and_phase_of_each_axis(x_target, y_target):
    # a sharpness that peaks on one grid point per axis (amplitude, phase of the fundamental)
    want = np.array([[x_target[0] * math.cos(x_target[1]), x_target[0] * math.sin(x_target[1]),
                      y_target[0] * math.cos(y_target[1]), y_target[0] * math.sin(y_target[1])],
                     [0.3, -0.2, 0.1, 0.4]])

    def peaking_at(peak):
        return lambda values: -np.square(values.reshape(peak.shape)[0] - peak[0]).sum()

    start = np.array([[0.1, 0.0, 0.0, -0.1], [0.3, -0.2, 0.1, 0.4]])
    np.testing.assert_allclose(_grid_start(start, peaking_at(want)), want, atol=1e-12)
    # a start off the grid, sharper than every grid point, is kept
    np.testing.assert_array_equal(_grid_start(want + 1e-3, peaking_at(want + 1e-3)),
                                  want + 1e-3)


@pytest.fixture(scope='module')
def wide_events():
    """Events of a 6 x 4.2 px motion, wider than one ascent's basin on the sensor's pixels."""
    motion = Motion(omega=300.0, a_x=6.0, b_x=0.0, a_y=0.0, b_y=4.2)
    return render_events(width=80, height=64, seconds=0.06, motion=motion, seed=3)[0]


def test_coarse_stages_widen_the_ascents_basin(wide_events):
    start = np.array([[6.0, 0.0, 0.0, 0.0]])
    plane, gain = sharpen_plane(wide_events, 0, 0.0, 300.0, start, 80, 64)
    np.testing.assert_allclose(plane, [[6.0, 0.0, 0.0, 4.2]], atol=0.1)
    # the gain is the variance after over before
    assert gain == pytest.approx(
        warped_variance(wide_events, 0, 0.0, 300.0, plane, 80, 64)
        / warped_variance(wide_events, 0, 0.0, 300.0, start, 80, 64), rel=1e-9)
    # on the sensor's pixels alone the ascent stops short of it
    alone, _ = sharpen_plane(wide_events, 0, 0.0, 300.0, start, 80, 64, scales=(1.0,))
    assert np.abs(alone - [[6.0, 0.0, 0.0, 4.2]]).max() > 0.5


def test_sharpening_a_few_events_or_none(events):
    start = np.zeros((1, 4))
    plane, gain = sharpen_plane(events[:0], 0, 0.0, 300.0, start, 80, 64)
    assert gain == 1.0 and (plane == start).all()
    # 300 events: an image variance under 1, still made sharper
    few = events[:300]
    assert warped_variance(few, 0, 0.0, 300.0, start, 80, 64) < 1.0
    plane, gain = sharpen_plane(few, 0, 0.0, 300.0, start, 80, 64)
    assert gain > 1.2


@pytest.mark.parametrize('values, vertex', [
    ([-1.69, -0.09, -0.49, -2.89], 1.3),           # -(x - 1.3)^2 at 0, 1, 2, 3
    ([-2.89, -0.49, -0.09, -1.69], 1.7),           # -(x - 1.7)^2
    ([0.0, 1.0, 1.0, 0.0], 1.5),                   # ties: the first best and its neighbours
    ([-0.09, -0.49, -2.89], 0.0),                  # best at an end: no parabola
    ([-2.89, -0.49, -0.09], 2.0),
])
def test_parabola_vertex_against_the_formula(values, vertex):
    grid = np.arange(len(values), dtype=float)
    assert parabola_vertex(np.array(values), grid) == pytest.approx(vertex, abs=1e-12)
    # on a grid of step 0.25 from 0.5 the vertex scales and moves with it
    assert parabola_vertex(np.array(values), 0.5 + 0.25 * grid) == pytest.approx(
        0.5 + 0.25 * vertex, abs=1e-12)


def test_no_correction_is_the_identity():
    correction = PlaneCorrection()
    assert (correction.scale, correction.phase, correction.gain, correction.inside) == (
        1.0, 0.0, 1.0, True)
    plane = np.array([[2.0, 1.0, -1.0, 1.5], [0.5, 0.25, 0.0, -0.5]])
    np.testing.assert_allclose(correction.apply(plane), plane, atol=1e-15)
    assert refine_plane(np.zeros(0, events_dtype()), 0, 0.0, 300.0, plane, 80, 64) == correction
    assert refine_plane(np.zeros(3, events_dtype()), 0, 0.0, 300.0, 0 * plane, 80, 64) == (
        correction)


def events_dtype():
    from vibes_ros.core.events import EVENT_DTYPE
    return EVENT_DTYPE


def test_a_correction_gain_is_its_sharpness_over_the_planes(events):
    plane = np.array([TRUTH]) * 0.9
    correction = refine_plane(events, 0, 0.0, 300.0, plane, 80, 64)
    assert correction.inside and correction.scale == pytest.approx(1 / 0.9, abs=0.02)
    assert correction.gain == pytest.approx(
        warped_variance(events, 0, 0.0, 300.0, correction.apply(plane), 80, 64)
        / warped_variance(events, 0, 0.0, 300.0, plane, 80, 64), rel=1e-9)


@pytest.mark.parametrize('scale, phase, inside', [
    # the correction undoes the bias: 1 / scale on the grid 0.85 .. 1.15 (9 steps), -phase on
    # -0.3 .. 0.3; an optimum on the grid's first or last step is flagged, one step in is not
    (0.8, 0.0, False), (0.8989, 0.0, True), (1.1268, 0.0, True), (1.25, 0.0, False),
    (1.0, 0.4, False), (1.0, 0.225, True), (1.0, -0.225, True), (1.0, -0.4, False)])
def test_an_optimum_on_the_grids_edge_is_flagged_one_step_in_is_not(events, scale, phase,
                                                                    inside):
    biased = PlaneCorrection(scale, phase).apply(TRUTH)
    assert refine_plane(events, 0, 0.0, 300.0, biased, 80, 64).inside == inside


def test_each_track_is_refined_on_the_events_of_its_region_alone():
    motion = Motion(omega=300.0, a_x=2.0, b_x=1.0, a_y=-1.0, b_y=1.5)
    events = render_events(width=96, height=72, seconds=0.04, motion=motion, seed=2)[0]
    plane = np.array([[1.8, 0.9, -0.9, 1.4]])
    # the region: 10 px plus the amplitudes (2.0 + 1.7, rounded up) plus 1 around the rest
    # position, clipped to the sensor, in the region's own coordinates
    tracks = [(0, 6.4, 5.6, plane), (1, 48.0, 36.0, plane), (2, 85.5, 66.6, plane)]
    corrections = refine_tracks(events, 0, 0.0, 300.0, tracks, 10, 96, 72)
    # each region holds events enough for a correction of its own (the first and the last
    # clipped to the sensor)
    assert all(correction != PlaneCorrection() for correction in corrections.values())
    for k, x, y, _ in tracks:
        reach = 10 + math.ceil(math.hypot(1.8, 0.9) + math.hypot(0.9, 1.4)) + 1
        left, top = max(round(x) - reach, 0), max(round(y) - reach, 0)
        right, bottom = min(round(x) + reach, 95), min(round(y) + reach, 71)
        chosen = events[(events['x'] >= left) & (events['x'] <= right)
                        & (events['y'] >= top) & (events['y'] <= bottom)].copy()
        chosen['x'] -= left
        chosen['y'] -= top
        assert corrections[k] == refine_plane(chosen, 0, 0.0, 300.0, plane, right - left + 1,
                                              bottom - top + 1)


def test_a_correction_is_a_frozen_value():
    with pytest.raises(dataclasses.FrozenInstanceError):
        PlaneCorrection().scale = 2.0
