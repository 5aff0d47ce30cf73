"""Compensation kernel against its numpy twin, rounding, border drops and the amplitude grid."""

import numpy as np
import pytest
from naive import estimation as naive

from vibes_ros.core.compensation import amplitude_grid, compensate, global_grid
from vibes_ros.core.events import empty_events, make_events
from vibes_ros.core.undistort import distort_points, undistortion_lut

WIDTH, HEIGHT = 64, 48


def random_events(count, seed=0, width=WIDTH, height=HEIGHT):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.integers(0, 50_000, count)) * 1000
    return make_events(rng.integers(0, width, count), rng.integers(0, height, count),
                       rng.integers(0, 2, count), t)


def assert_same(events, *args, **kwargs):
    lut = kwargs.pop('lut', None)
    got, dropped = compensate(events, *args, undistort_lut=lut, **kwargs)
    want, want_dropped = naive.compensate(events, *args, lut=lut, **kwargs)
    assert dropped == want_dropped
    np.testing.assert_array_equal(got, want)
    return got, dropped


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_global_plane_matches_oracle_on_random_events(seed):
    grid = global_grid(2.3, -1.1, 0.7, 3.9)
    _, dropped = assert_same(random_events(5000, seed), 12_345_000, 0.4, 314.0, grid, WIDTH,
                             HEIGHT)
    assert dropped > 0


def test_reused_output_buffer_gives_the_fresh_result_as_a_view_of_it():
    events = random_events(4000, 6)
    grid = global_grid(1.2, -0.4, 0.9, 2.2)
    fresh, fresh_dropped = compensate(events, 0, 0.2, 250.0, grid, WIDTH, HEIGHT)
    buffer = empty_events(5000)
    reused, dropped = compensate(events, 0, 0.2, 250.0, grid, WIDTH, HEIGHT, out=buffer)
    np.testing.assert_array_equal(reused, fresh)
    assert dropped == fresh_dropped and np.shares_memory(reused, buffer)


def test_sharing_a_timestamp_gives_the_per_event_result():
    events = random_events(3000, 5)
    grid = global_grid(1.5, 0.5, -2.0, 1.0)
    shared, _ = compensate(events, 0, 0.0, 200.0, grid, WIDTH, HEIGHT)
    each, _ = compensate(events, 0, 0.0, 200.0, grid, WIDTH, HEIGHT, share_timestamps=False)
    np.testing.assert_array_equal(shared, each)


@pytest.mark.parametrize('mode', ['nearest', 'interpolated'])
def test_per_track_grid_matches_oracle(mode):
    tracks = [(10.0, 10.0), (50.0, 40.0), (30.0, 5.0)]
    coefficients = [(1.0, 0.0, 0.5, 0.5), (3.0, 1.0, -2.0, 0.0), (0.2, 0.1, 0.0, 1.0)]
    grid = amplitude_grid(tracks, coefficients, WIDTH, HEIGHT, 8, mode)
    assert grid.shape == (6, 8, 1, 4)
    np.testing.assert_allclose(grid[1, 1, 0], coefficients[0],
                               atol=0.3 if mode != 'nearest' else 0)
    assert_same(random_events(4000, 3), 0, 1.0, 250.0, grid, WIDTH, HEIGHT, cell=8)


HARMONIC_PLANE = np.array([[2.3, -1.1, 0.7, 3.9], [0.9, 0.4, -1.2, 0.3], [0.0, -0.5, 0.4, 0.2]])


def test_harmonics_match_the_oracle_on_every_path():
    lut = undistortion_lut(WIDTH, HEIGHT, 60.0, 60.0, 31.5, 23.5, (-0.3, 0.1, 0.0, 0.0, 0.0))
    tracks = [(10.0, 10.0), (50.0, 40.0)]
    grid = amplitude_grid(tracks, [HARMONIC_PLANE, 0.5 * HARMONIC_PLANE], WIDTH, HEIGHT, 8,
                          'interpolated')
    assert grid.shape == (6, 8, 3, 4)
    events = random_events(5000, 11)
    for kwargs in ({'grid': global_grid(HARMONIC_PLANE)}, {'grid': grid, 'cell': 8},
                   {'grid': global_grid(HARMONIC_PLANE), 'lut': lut}):
        run_grid = kwargs.pop('grid')
        out, dropped = assert_same(events, 3_000_000, 0.4, 314.0, run_grid, WIDTH, HEIGHT,
                                   **kwargs)
        assert dropped > 0 and len(out) > 0
    # the harmonics move events: a pure sine leaves other positions
    sine, _ = compensate(events, 3_000_000, 0.4, 314.0, global_grid(HARMONIC_PLANE[:1]), WIDTH,
                         HEIGHT)
    every, _ = compensate(events, 3_000_000, 0.4, 314.0, global_grid(HARMONIC_PLANE), WIDTH,
                          HEIGHT)
    assert len(sine) != len(every) or not np.array_equal(sine['x'], every['x'])


def test_events_already_off_the_sensor_are_dropped_on_every_path():
    wide = random_events(3000, 8, WIDTH + 12, HEIGHT + 6)
    lut = undistortion_lut(WIDTH, HEIGHT, 60.0, 60.0, 31.5, 23.5, (-0.3, 0.1, 0.0, 0.0, 0.0))
    grid = amplitude_grid([(10.0, 10.0), (50.0, 40.0)], [(1.0, 0.0, 0.5, 0.5),
                                                         (2.0, 1.0, -1.0, 0.0)],
                          WIDTH, HEIGHT, 8, 'nearest')
    for kwargs in ({'grid': global_grid(0.4, 0.2, -0.3, 0.1)},
                   {'grid': grid, 'cell': 8},
                   {'grid': global_grid(0.4, 0.2, -0.3, 0.1), 'lut': lut}):
        grid_of_run = kwargs.pop('grid')
        out, dropped = assert_same(wide, 0, 0.7, 280.0, grid_of_run, WIDTH, HEIGHT, **kwargs)
        off = int(((wide['x'] >= WIDTH) | (wide['y'] >= HEIGHT)).sum())
        assert dropped >= off > 0 and (out['x'] < WIDTH).all() and (out['y'] < HEIGHT).all()


def test_global_mode_takes_the_median_of_the_dominant_plane():
    coefficients = [(1.0, 0.0, 1.0, 0.0), (1.2, 0.0, 1.0, 0.0), (9.0, 9.0, 9.0, 9.0),
                    (1.1, 0.1, 0.9, 0.0)]
    grid = amplitude_grid([(0, 0)] * 4, coefficients, WIDTH, HEIGHT, 8, 'global')
    np.testing.assert_allclose(grid[0, 0, 0], (1.1, 0.0, 1.0, 0.0))


def test_rounds_to_nearest_pixel_and_drops_events_leaving_the_sensor():
    # theta = pi/2 at t_ref: displacement (a_x, a_y) = (0.6, -0.4)
    events = make_events([0, 5, 63, 10], [0, 5, 47, 47], [1, 0, 1, 0], [0, 0, 0, 0])
    out, dropped = compensate(events, 0, np.pi / 2, 0.0, global_grid(0.6, 0.0, -0.4, 0.0),
                              WIDTH, HEIGHT)
    # x 0 - 0.6 -> -0.6 rounds to -1: dropped; 5 - 0.6 = 4.4 -> 4; y 5 + 0.4 -> 5
    # (63, 47) -> (62.4, 47.4) -> (62, 47); (10, 47) -> (9.4, 47.4) -> (9, 47)
    assert dropped == 1
    assert out['x'].tolist() == [4, 62, 9] and out['y'].tolist() == [5, 47, 47]
    assert out['p'].tolist() == [0, 1, 0]


def test_half_pixel_rounds_up():
    events = make_events([5], [5], [1], [0])
    out, _ = compensate(events, 0, np.pi / 2, 0.0, global_grid(-0.5, 0.0, 0.5, 0.0), WIDTH,
                        HEIGHT)
    assert (int(out['x'][0]), int(out['y'][0])) == (6, 5)


def test_degenerate_inputs():
    grid = global_grid(1.0, 1.0, 1.0, 1.0)
    out, dropped = compensate(empty_events(), 0, 0.0, 100.0, grid, WIDTH, HEIGHT)
    assert len(out) == 0 and dropped == 0
    assert_same(random_events(1, 9), 0, 0.0, 100.0, grid, WIDTH, HEIGHT)
    zero, dropped = compensate(random_events(100), 0, 0.0, 100.0, global_grid(0, 0, 0, 0),
                               WIDTH, HEIGHT)
    np.testing.assert_array_equal(zero, random_events(100))
    assert dropped == 0
    wide = random_events(100)
    out, dropped = compensate(wide, 0, 0.0, 0.0, global_grid(0, 0, 0, 0), 32, HEIGHT)
    assert dropped == int((wide['x'] >= 32).sum()) and (out['x'] < 32).all()
    with pytest.raises(ValueError, match='shape'):
        compensate(random_events(10), 0, 0.0, 1.0, np.zeros((2, 2)), WIDTH, HEIGHT)


def test_undistortion_table_inverts_radtan_and_feeds_the_kernel():
    distortion = (-0.4353, 0.1981, 0.00103, -0.00042, 0.0)
    fx, cx, cy = 60.0, 31.5, 23.5
    lut_x, lut_y = undistortion_lut(WIDTH, HEIGHT, fx, fx, cx, cy, distortion)
    xd, yd = distort_points((lut_x - cx) / fx, (lut_y - cy) / fx, distortion)
    v, u = np.mgrid[0:HEIGHT, 0:WIDTH]
    np.testing.assert_allclose(xd * fx + cx, u, atol=1e-3)
    np.testing.assert_allclose(yd * fx + cy, v, atol=1e-3)
    assert_same(random_events(3000, 4), 0, 0.3, 300.0, global_grid(1.0, 0.5, 0.2, -0.7),
                WIDTH, HEIGHT, lut=(lut_x, lut_y))
    with pytest.raises(ValueError, match='5 coefficients'):
        undistortion_lut(WIDTH, HEIGHT, fx, fx, cx, cy, (0.1, 0.2))
