"""Robust fusion of tracks into the global plane: weights by explained share, dominant group."""

import numpy as np
import pytest

from vibes_ros.core.estimation.fusion import fuse, fusion_weights, track_weights

PLANE = np.array([[2.0, 1.0, -1.0, 1.5], [0.5, 0.2, 0.1, -0.3]])


def test_tracks_that_explain_little_count_little():
    # five tracks on the plane, three on weak texture that report a fraction of the motion
    coefficients = np.array([PLANE] * 5 + [0.2 * PLANE, 0.1 * PLANE, 0.3 * PLANE])
    quality = np.array([[0.95, 0.95]] * 5 + [[0.2, 0.3], [0.1, 0.1], [0.25, 0.2]])
    np.testing.assert_allclose(fuse(coefficients, quality), PLANE, atol=1e-12)
    # a plain mean would have followed them
    assert np.abs(coefficients.mean(axis=0) - PLANE).max() > 0.5


def test_each_axis_is_weighted_by_what_the_track_measures_on_it():
    # a track sliding along a vertical edge measures x well and y not at all
    sliding = PLANE.copy()
    sliding[:, 2:] *= 0.05
    coefficients = np.array([PLANE, PLANE * 1.1, sliding])
    quality = np.array([[0.9, 0.9], [0.9, 0.9], [0.95, 0.0]])
    weights = fusion_weights(coefficients, quality)
    np.testing.assert_allclose(weights.sum(axis=0), 1.0)
    fused = fuse(coefficients, quality)
    assert fused[0, 2] == pytest.approx(np.average([-1.0, -1.1], weights=[9, 9]))


def test_tracks_on_another_depth_stay_out_of_the_plane():
    coefficients = np.array([PLANE, PLANE, PLANE, 0.5 * PLANE, 0.5 * PLANE])
    weights = fusion_weights(coefficients, np.full((5, 2), 0.9))
    assert weights[3:].sum() == 0.0
    np.testing.assert_allclose(fuse(coefficients), PLANE)


def test_weights_before_judging_and_degenerate_inputs():
    np.testing.assert_array_equal(track_weights(np.zeros((3, 2))), np.ones((3, 2)))
    assert track_weights([[0.5, 0.99999]])[0, 0] == pytest.approx(1.0)
    assert np.isfinite(track_weights([[0.5, 0.99999]])).all()
    assert fuse(np.zeros((0, 3, 4))).shape == (3, 4)


def test_alike_tracks_are_weighted_by_the_odds_of_their_explained_share():
    # both move with the plane (within the group's 20 %): odds 9 and 1 on x, 3/7 and 1/4 on y
    coefficients = np.array([PLANE, 1.1 * PLANE])
    quality = np.array([[0.9, 0.3], [0.5, 0.2]])
    weights = fusion_weights(coefficients, quality)
    np.testing.assert_allclose(weights[:, 0], [0.9, 0.1], rtol=1e-12)
    np.testing.assert_allclose(weights[:, 1], np.array([3 / 7, 1 / 4]) / (3 / 7 + 1 / 4),
                               rtol=1e-12)
    fused = fuse(coefficients, quality)
    np.testing.assert_allclose(fused[:, :2], 1.01 * PLANE[:, :2], rtol=1e-12)


def test_an_axis_no_track_of_the_group_measures_weighs_them_equally():
    coefficients = np.array([PLANE, PLANE, 1.05 * PLANE])
    weights = fusion_weights(coefficients, np.array([[0.9, 0.0]] * 3))
    np.testing.assert_allclose(weights[:, 0], 1 / 3, rtol=1e-12)
    np.testing.assert_allclose(weights[:, 1], 1 / 3, rtol=1e-12)


def test_the_group_is_chosen_by_the_fundamental_not_by_noisy_harmonics():
    # four tracks on one plane whose faint second harmonics scatter by their own size
    rng = np.random.default_rng(4)
    coefficients = np.array([PLANE + [[0, 0, 0, 0], list(rng.normal(0.0, 0.5, 4))]
                             for _ in range(4)])
    weights = fusion_weights(coefficients)
    assert weights.shape == (4, 2)
    np.testing.assert_allclose(weights, 0.25, rtol=1e-12)


def test_a_perfect_fit_is_capped_so_it_does_not_take_all_the_weight():
    np.testing.assert_allclose(track_weights([[0.5, 1.0], [0.5, 0.99999]]),
                               [[1.0, 99.0], [1.0, 99.0]], rtol=1e-12)


def test_no_tracks_give_a_still_plane_of_the_orders_asked():
    np.testing.assert_array_equal(fuse(np.zeros((0, 3, 4))), np.zeros((3, 4)))
    np.testing.assert_array_equal(fuse([]), np.zeros((1, 4)))
