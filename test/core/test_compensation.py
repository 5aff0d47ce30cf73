"""Compensation kernel against its numpy twin, rounding, border drops and the amplitude grid."""

import numpy as np
import pytest
from naive import compensation as naive
from naive import estimation as naive_estimation

from vibes_ros.core.compensation import (amplitude_grid, compensate, EventWarp, global_grid,
                                         interleaved_lut, warped_variance)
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


def test_an_output_buffer_of_exactly_the_size_is_reused_and_a_short_one_is_not():
    events = random_events(3000, 15)
    grid = global_grid(0.9, 0.3, -0.6, 1.1)
    fresh, _ = compensate(events, 0, 0.1, 230.0, grid, WIDTH, HEIGHT)
    exact = empty_events(len(events))
    out, _ = compensate(events, 0, 0.1, 230.0, grid, WIDTH, HEIGHT, out=exact)
    np.testing.assert_array_equal(out, fresh)
    assert np.shares_memory(out, exact)
    short = empty_events(len(events) - 1)
    out, _ = compensate(events, 0, 0.1, 230.0, grid, WIDTH, HEIGHT, out=short)
    np.testing.assert_array_equal(out, fresh)
    assert not np.shares_memory(out, short)


def test_warped_variance_matches_its_twin_at_any_reference_time():
    events = random_events(3000, 16)
    coefficients = (1.2, -0.4, 0.8, 0.6)
    for t_ref in (0, 9_876_543):
        want = naive_estimation.warped_variance(events, t_ref, 0.7, 260.0, coefficients, WIDTH,
                                                HEIGHT)
        assert warped_variance(events, t_ref, 0.7, 260.0, coefficients, WIDTH,
                               HEIGHT) == pytest.approx(want, rel=1e-9)


def test_a_warp_evaluates_many_planes_on_one_window_as_its_twin():
    """The image, cleared only where events voted, starts every evaluation empty."""
    events = random_events(3000, 16)
    plane = np.array([[1.2, -0.4, 0.8, 0.6], [0.3, 0.1, -0.2, 0.05]])
    warp = EventWarp(events, 9_876_543, 0.7, 260.0, 2, WIDTH, HEIGHT)
    for trial in (plane, 3.0 * plane, np.zeros((2, 4)), plane, -plane):
        want = naive_estimation.warped_variance(events, 9_876_543, 0.7, 260.0, trial, WIDTH,
                                                HEIGHT)
        assert warp.variance(trial) == pytest.approx(want, rel=1e-9)
    np.testing.assert_allclose(warp.image(plane), naive_estimation.warped_image(
        events, 9_876_543, 0.7, 260.0, plane, WIDTH, HEIGHT), atol=1e-9)
    # at half the resolution; a 5 x 5 sensor's image keeps 2 x 2 pixels
    want = naive_estimation.warped_image(events, 9_876_543, 0.7, 260.0, plane, WIDTH, HEIGHT,
                                         0.5).var()
    assert warp.variance(plane, 0.5) == pytest.approx(want, rel=1e-9)
    tiny = events[(events['x'] < 5) & (events['y'] < 5)]
    want = naive_estimation.warped_image(tiny, 0, 0.7, 260.0, 0.1 * plane, 5, 5, 0.5)
    assert want.shape == (2, 2) and want.any()
    assert EventWarp(tiny, 0, 0.7, 260.0, 2, 5, 5).variance(0.1 * plane, 0.5) == pytest.approx(
        want.var(), rel=1e-9)
    with pytest.raises(ValueError, match='holds 2 orders'):
        warp.variance(plane[:1])


def test_the_first_event_gets_its_own_basis_however_close_the_next():
    events = random_events(200, 5)
    events['t'][1] = events['t'][0] + 1          # 1 ns apart: a distinct time all the same
    plane = np.array([[1.2, -0.4, 0.8, 0.6]])
    assert EventWarp(events, 0, 0.7, 260.0, 1, WIDTH, HEIGHT).variance(plane) == pytest.approx(
        naive_estimation.warped_variance(events, 0, 0.7, 260.0, plane, WIDTH, HEIGHT), rel=1e-9)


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


def test_interpolated_grid_weights_tracks_by_inverse_squared_distance():
    # 1 and 3 px from the centre (4, 4) of the first 8-pixel cell: weights 1 and 1/9
    tracks = [(5.0, 4.0), (4.0, 7.0)]
    coefficients = [(1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 2.0)]
    grid = amplitude_grid(tracks, coefficients, 16, 8, 8, 'interpolated')
    # 1/d would give (0.75, 0, 0, 0.5)
    np.testing.assert_allclose(grid[0, 0, 0], (0.9, 0.0, 0.0, 0.2))
    # nearer than a pixel weighs as at one pixel: no division by zero on a cell centre
    grid = amplitude_grid([(4.0, 4.0), (4.5, 4.0), (12.0, 4.0)], [(1.0, 0, 0, 0), (3.0, 0, 0, 0),
                                                                  (5.0, 0, 0, 0)],
                          16, 8, 8, 'interpolated')
    first = (1 + 3 + 5 / 64) / (2 + 1 / 64)
    second = (1 / 64 + 3 / 56.25 + 5) / (1 / 64 + 1 / 56.25 + 1)
    np.testing.assert_allclose(grid[0, :, 0, 0], (first, second))


@pytest.mark.parametrize('mode', ['nearest', 'interpolated'])
@pytest.mark.parametrize('seed', [0, 1])
def test_per_track_grid_matches_its_twin_on_random_tracks(mode, seed):
    rng = np.random.default_rng(seed)
    tracks = rng.uniform(0, [WIDTH, HEIGHT], (7, 2))
    coefficients = rng.normal(0, 2, (7, 4))
    np.testing.assert_allclose(
        amplitude_grid(tracks, coefficients, WIDTH, HEIGHT, 6, mode)[:, :, 0],
        naive.amplitude_grid(tracks, coefficients, WIDTH, HEIGHT, 6, mode), atol=1e-12)
    # a cell size that does not divide the sensor: the last row and column are partial
    assert amplitude_grid(tracks, coefficients, 20, 10, 6, mode).shape == (2, 4, 1, 4)


def test_events_already_off_the_sensor_are_dropped_on_every_path():
    wide = random_events(3000, 8, WIDTH + 12, HEIGHT + 6)
    lut = undistortion_lut(WIDTH, HEIGHT, 60.0, 60.0, 31.5, 23.5, (-0.3, 0.1, 0.0, 0.0, 0.0))
    grid = amplitude_grid([(10.0, 10.0), (50.0, 40.0)], [(1.0, 0.0, 0.5, 0.5),
                                                         (2.0, 1.0, -1.0, 0.0)],
                          WIDTH, HEIGHT, 8, 'nearest')
    for kwargs in ({'grid': global_grid(0.4, 0.2, -0.3, 0.1)},
                   {'grid': global_grid(1.4, 0.3, -1.2, 0.2)},   # shifts back onto the sensor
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


@pytest.mark.parametrize('share_timestamps', [True, False])
def test_half_pixel_rounds_up(share_timestamps):
    # x 5 + 0.5 -> 6, y 5 - 0.5 -> 5; at the border 0 - 0.5 rounds up to 0 and stays
    events = make_events([5, 0], [5, 0], [1, 1], [0, 0])
    out, dropped = compensate(events, 0, np.pi / 2, 0.0, global_grid(-0.5, 0.0, 0.5, 0.0),
                              WIDTH, HEIGHT, share_timestamps=share_timestamps)
    assert out['x'].tolist() == [6, 1] and out['y'].tolist() == [5, 0] and dropped == 0
    out, dropped = compensate(events, 0, np.pi / 2, 0.0, global_grid(0.5, 0.0, 0.5, 0.0),
                              WIDTH, HEIGHT, share_timestamps=share_timestamps)
    assert out['x'].tolist() == [5, 0] and out['y'].tolist() == [5, 0] and dropped == 0


@pytest.mark.parametrize('path', ['plane', 'grid', 'one row', 'one column', 'lut',
                                  'each event'])
def test_every_path_matches_the_oracle_from_the_first_event_at_any_time(path):
    # the first event's time is whatever the stream gives: -1, 0 or 1 ns included
    events = random_events(500, 12)
    events['t'][:3] = (-1, 0, 1)
    lut = undistortion_lut(WIDTH, HEIGHT, 60.0, 60.0, 31.5, 23.5, (-0.3, 0.1, 0.0, 0.0, 0.0))
    plane = global_grid(1.3, -0.8, 0.6, 2.1)
    tracks = [(10.0, 10.0), (50.0, 40.0)]
    coefficients = [(1.0, 0.5, 0.5, 0.5), (2.0, 1.0, -1.0, 0.3)]
    # rows x columns of cells: 6 x 8 of 8 px, and grids smaller than the sensor, whose last
    # row or column holds every pixel beyond: 1 x 2 of 32 px and 2 x 1 of 24 px
    grids = {'grid': (amplitude_grid(tracks, coefficients, WIDTH, HEIGHT, 8, 'interpolated'), 8),
             'one row': (np.stack([plane[0], -plane[0]], axis=1), 32),
             'one column': (np.stack([plane[0], -plane[0]]), 24)}
    grid, cell = grids.get(path, (plane, 1))
    t_ref = 7_654_321
    for head in (1, 2, 3):
        chosen = events[head - 1:]
        if path == 'each event':
            got, dropped = compensate(chosen, t_ref, 0.9, 240.0, grid, WIDTH, HEIGHT,
                                      share_timestamps=False)
            want, want_dropped = naive.compensate(chosen, t_ref, 0.9, 240.0, grid, WIDTH,
                                                  HEIGHT)
            np.testing.assert_array_equal(got, want)
            assert dropped == want_dropped
        else:
            assert_same(chosen, t_ref, 0.9, 240.0, grid, WIDTH, HEIGHT, cell=cell,
                        lut=lut if path == 'lut' else None)


def test_an_interleaved_table_compensates_as_the_two_tables_do():
    lut_x, lut_y = undistortion_lut(WIDTH, HEIGHT, 60.0, 60.0, 31.5, 23.5,
                                    (-0.3, 0.1, 0.0, 0.0, 0.0))
    events = random_events(2000, 13)
    grid = global_grid(1.0, 0.5, 0.2, -0.7)
    want, want_dropped = compensate(events, 0, 0.3, 300.0, grid, WIDTH, HEIGHT,
                                    undistort_lut=(lut_x, lut_y))
    table = interleaved_lut((lut_x, lut_y))
    assert table.shape == (WIDTH * HEIGHT, 2) and table.dtype == np.float32
    np.testing.assert_array_equal(table, np.stack([lut_x.ravel(), lut_y.ravel()], axis=1))
    assert interleaved_lut(table) is table      # already interleaved: no copy
    for given in (table, table.astype(np.float64)):
        got, dropped = compensate(events, 0, 0.3, 300.0, grid, WIDTH, HEIGHT,
                                  undistort_lut=given)
        np.testing.assert_array_equal(got, want)
        assert dropped == want_dropped


def test_grid_edge_cases():
    # no track: no motion; one track: its own coefficients, whatever the mode
    for mode in ('global', 'nearest', 'interpolated'):
        np.testing.assert_array_equal(amplitude_grid([], [], WIDTH, HEIGHT, 8, mode),
                                      np.zeros((1, 1, 1, 4)))
        np.testing.assert_array_equal(
            amplitude_grid([(3.0, 4.0)], [(0.5, -0.2, 0.1, 0.7)], WIDTH, HEIGHT, 8, mode),
            [[[[0.5, -0.2, 0.1, 0.7]]]])
    # a grid of one pixel per cell is what compensate assumes when no cell size is given
    grid = amplitude_grid([(10.0, 10.0), (50.0, 40.0)], [(1.0, 0.5, 0.5, 0.5),
                                                         (2.0, 1.0, -1.0, 0.3)],
                          WIDTH, HEIGHT, 1, 'nearest')
    assert grid.shape == (HEIGHT, WIDTH, 1, 4)
    events = random_events(1000, 14)
    got, dropped = compensate(events, 0, 0.2, 260.0, grid, WIDTH, HEIGHT)
    want, want_dropped = naive.compensate(events, 0, 0.2, 260.0, grid, WIDTH, HEIGHT)
    np.testing.assert_array_equal(got, want)
    assert dropped == want_dropped


def test_a_one_pixel_sensor_reads_its_undistortion_table():
    # the table moves the only pixel to (0.6, 0.2): it rounds off the sensor and is dropped
    events = make_events([0, 0], [0, 0], [1, 0], [0, 5])
    lut = (np.array([[0.6]], np.float32), np.array([[0.2]], np.float32))
    out, dropped = compensate(events, 0, 0.0, 0.0, global_grid(0, 0, 0, 0), 1, 1,
                              undistort_lut=lut)
    assert len(out) == 0 and dropped == 2
    out, dropped = compensate(events, 0, 0.0, 0.0, global_grid(0, 0, 0, 0), 1, 1)
    assert len(out) == 2 and dropped == 0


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


def test_no_tracks_give_a_zero_grid_of_every_order():
    for coefficients, orders in ((np.zeros((0, 3, 4)), 3), (np.zeros((0, 4)), 1)):
        grid = amplitude_grid(np.zeros((0, 2)), coefficients, WIDTH, HEIGHT, 8, 'nearest')
        assert grid.shape == (1, 1, orders, 4) and not grid.any()


@pytest.mark.parametrize('shape', [(1, 1, 0, 4), (1, 1, 2, 3), (1, 1, 3), (4,)])
def test_a_grid_of_the_wrong_shape_is_a_clear_error(shape):
    with pytest.raises(ValueError, match='amplitude grid must have shape'):
        compensate(random_events(10), 0, 0.0, 1.0, np.zeros(shape), WIDTH, HEIGHT)


def test_warped_variance_takes_every_order_of_the_plane():
    events = random_events(3000, 21)
    plane = np.array([[1.2, -0.4, 0.8, 0.6], [0.4, 0.3, -0.5, 0.2]])
    want = naive_estimation.warped_variance(events, 0, 0.3, 240.0, plane, WIDTH, HEIGHT)
    assert warped_variance(events, 0, 0.3, 240.0, plane, WIDTH, HEIGHT) == pytest.approx(
        want, rel=1e-9)
    assert want != pytest.approx(naive_estimation.warped_variance(
        events, 0, 0.3, 240.0, plane[:1], WIDTH, HEIGHT), rel=1e-3)
