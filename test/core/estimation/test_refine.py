"""Sharpness refinement of the global plane against its twin and on events of known motion."""

import math

import numpy as np
import pytest
from naive import estimation as naive
from naive.scenes import Motion, render_events

from vibes_ros.core.compensation import warped_variance
from vibes_ros.core.estimation.refine import PlaneCorrection, refine_plane, refine_tracks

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
    from vibes_ros.core.estimation.refine import sharpen_plane
    truth = np.array([TRUTH, (0.0, 0.0, 0.0, 0.0)])
    plane, gain = sharpen_plane(events, 0, 0.0, 300.0, start * truth, 80, 64)
    assert gain > 1.2
    np.testing.assert_allclose(plane[0], TRUTH, atol=0.15)
    assert np.abs(plane[1]).max() < 0.1          # no second harmonic in these events
    # from the motion itself nothing sharper is found far from it
    again, _ = sharpen_plane(events, 0, 0.0, 300.0, plane, 80, 64)
    np.testing.assert_allclose(again, plane, atol=0.05)
