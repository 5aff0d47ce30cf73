"""Scenes for relative depth: planes side by side, three staggered planes, a tilted plane."""

import numpy as np
import pytest

from vibes_ros.core.simulation import Plane, SimulationConfig, Simulator, simulate
from vibes_ros.core.simulation.scenes import STAGGER_FAR_DEPTH_M, THREE_PLANE_RATIOS


def _simulator(scene, **overrides):
    base = dict(scene=scene, recording='vev', width=96, height=72, seconds=0.05, threads=1,
                frequency_hz=45.0, amplitude_px=(2.0, 1.5), seed=4)
    base.update(overrides)
    return Simulator(SimulationConfig(**base))


def test_side_by_side_has_the_near_plane_on_the_left_half():
    simulator = _simulator('side_by_side', depth_ratio=0.5)
    inverse = simulator.inverse_depth_map()
    near, far = simulator.ground_truth.planes
    assert near.depth_m == pytest.approx(0.5 * far.depth_m)
    # a pixel either side of the border is blended with the other plane
    np.testing.assert_allclose(inverse[:, :46], 1.0 / near.depth_m)
    np.testing.assert_allclose(inverse[:, 50:], 1.0 / far.depth_m)
    assert near.amplitude_px[0] == pytest.approx(2.0 * far.amplitude_px[0])


def test_three_planes_take_a_third_of_the_view_each():
    inverse = _simulator('three_planes').inverse_depth_map()
    depths = STAGGER_FAR_DEPTH_M * np.asarray(THREE_PLANE_RATIOS)
    for third, depth in enumerate(depths):
        columns = inverse[:, 32 * third + 2:32 * (third + 1) - 2]
        np.testing.assert_allclose(columns, 1.0 / depth)


def test_tilted_plane_inverse_depth_falls_linearly_along_x():
    simulator = _simulator('tilted')
    inverse = simulator.inverse_depth_map()
    plane = simulator.scene.planes[0]
    row = inverse[36]
    assert np.all(np.diff(row) < 0.0)
    np.testing.assert_allclose(np.diff(row), np.diff(row).mean(), rtol=1e-6)
    assert row[0] * plane.depth_m == pytest.approx(1.25, abs=0.02)
    assert row[-1] * plane.depth_m == pytest.approx(0.75, abs=0.02)
    np.testing.assert_allclose(inverse, np.broadcast_to(row, inverse.shape), rtol=1e-6)


def test_a_tilted_plane_maps_each_pixel_to_the_texel_it_showed_at_rest_moved_by_its_depth():
    texture = np.ones((40, 60), np.float32)
    tilt = (0.004, -0.002)
    plane = Plane('tilted', texture, 0.5, (30.0, 20.0), 2.0, tilt_per_px=tilt)
    shift = np.array([[1.5, -0.7], [-2.0, 0.4]])
    moved = plane.transforms(np.zeros(2), shift)
    rest = plane.transforms(np.zeros(1), np.zeros((1, 2)))[0]
    pixels = np.array([[3.0, 4.0], [55.0, 37.0], [30.0, 20.0], [12.5, 30.25]])
    for sample in range(2):
        for x, y in pixels:
            # the camera moves a point at relative inverse depth g by g times the anchor's shift
            g = 1.0 + tilt[0] * (x - 30.0) + tilt[1] * (y - 20.0)
            bx, by = x - g * shift[sample, 0], y - g * shift[sample, 1]
            got = moved[sample].reshape(2, 3) @ [x, y, 1.0]
            want = rest.reshape(2, 3) @ [bx, by, 1.0]
            np.testing.assert_allclose(got, want, atol=1e-9)


def test_the_oracle_removes_each_pixels_own_motion_on_a_tilted_plane():
    config = dict(width=96, height=72, seconds=0.1, threads=1, frequency_hz=45.0,
                  amplitude_px=(3.0, 0.0), seed=4, scene='tilted')
    vev = simulate(SimulationConfig(recording='vev', **config)).events
    oracle = simulate(SimulationConfig(recording='oracle', **config)).events

    def spread_x(events):
        """Return the mean over rows of the count image's x spread of ON events per edge."""
        image = np.zeros((72, 96))
        np.add.at(image, (events['y'], events['x']), 1.0)
        return float((image ** 2).sum() / max(image.sum(), 1.0))

    # the oracle's events pile up on the edges at rest: a much sharper count image
    assert spread_x(oracle) > 1.5 * spread_x(vev)
