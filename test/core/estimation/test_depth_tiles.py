"""Per-tile and per-track depth scales against the rules written out, on images and events."""

import dataclasses
import math
import types

import numpy as np
import pytest
from naive.scenes import Motion, render_events

from vibes_ros.core.estimation import depth_map as tiles
from vibes_ros.core.events import make_events

SCALES = np.array([0.5, 1.0, 2.0, 4.0])


def images_of(curves, means, own, tile=4):
    """Return [own image, one per scale] whose tile (0, c) has mean means[s][c] and the
    variance curves[s][c] * means[s][c] (a block of two values) and own mean own[c]."""
    cols = len(own)

    def image(mean, variance):
        # half the pixels at m - d, half at m + d: mean m, variance d^2
        out = np.zeros((tile, tile * cols))
        for c in range(cols):
            d = math.sqrt(variance[c])
            block = np.full((tile, tile), mean[c] - d)
            block[:, tile // 2:] = mean[c] + d
            out[:, c * tile:(c + 1) * tile] = block
        return out

    return [image(own, [0.0] * cols)] + [
        image(means[s], [curves[s][c] * means[s][c] for c in range(cols)])
        for s in range(len(curves))]


def log_parabola_peak(curve, scales=SCALES):
    """Return exp of the vertex of the parabola through the peak and its neighbours in log s."""
    i = int(np.argmax(curve))
    step = math.log(scales[1] / scales[0])
    below, top, above = curve[i - 1], curve[i], curve[i + 1]
    return math.exp(math.log(scales[i]) + 0.5 * step * (below - above)
                    / (below - 2.0 * top + above))


def test_a_tile_takes_the_parabola_peak_of_its_variance_over_mean_in_log_scale():
    # tile 0: peak at scale 1 (inside); 1: at the first scale (the edge); 2: at the last;
    # 3: peak at 2, but its events there are 1.3 times its own (imported), though the first
    # scale's image holds as many; 4: no events at any scale; 5: peak at the last scale but
    # one; 6: means below one pixel that change with the scale (the curve is variance over
    # mean, not variance); 7: a curve whose peak is below 1
    curves = [[1.0, 4.0, 1.0, 1.0, 0.0, 1.0, 1.0, 0.2], [3.0, 3.0, 2.0, 2.0, 0.0, 2.0, 3.0, 0.6],
              [2.0, 2.0, 3.0, 3.0, 0.0, 3.0, 2.0, 0.4], [0.5, 1.0, 4.0, 1.0, 0.0, 1.0, 0.5, 0.1]]
    means = [[2.0, 2.0, 2.0, 2.6, 0.0, 2.0, 0.9, 2.0], [2.0, 2.0, 2.0, 2.0, 0.0, 2.0, 0.2, 2.0],
             [2.0, 2.0, 2.0, 2.6, 0.0, 2.0, 0.9, 2.0], [2.0, 2.0, 2.0, 2.0, 0.0, 2.0, 0.9, 2.0]]
    own = [2.0, 2.0, 2.0, 2.0, 0.0, 2.0, 0.9, 2.0]
    found, confidence = tiles.scales_of_images(images_of(curves, means, own), 4, SCALES)
    curve = np.array(curves).T          # per tile
    for c in (0, 5, 6, 7):
        assert found[0, c] == pytest.approx(log_parabola_peak(curve[c]), rel=1e-12)
        assert confidence[0, c] == pytest.approx(1.0 - curve[c].min() / curve[c].max(),
                                                 rel=1e-12)
    assert found[0, 6] == pytest.approx(found[0, 0], rel=1e-12)
    assert np.isnan(found[0, 1:5]).all() and (confidence[0, 1:5] == 0.0).all()


def test_a_tile_at_exactly_the_import_limit_still_counts():
    curves = [[1.0], [3.0], [2.0], [0.5]]
    means = [[2.0], [2.5], [2.0], [2.0]]         # 1.25 times its own 2.0 at the peak
    found, _ = tiles.scales_of_images(images_of(curves, means, [2.0]), 4, SCALES)
    assert np.isfinite(found[0, 0])


def test_whole_tiles_only_and_clear_answers_without_events_or_motion():
    events = render_events(width=50, height=30, seconds=0.01, motion=Motion(), seed=1)[0]
    plane = np.array([[2.0, 1.0, -1.0, 1.5]])
    found, confidence = tiles.tile_scales(events, 0, 0.0, 300.0, plane, 50, 30, 24)
    assert found.shape == confidence.shape == (1, 2)        # one row, two whole columns
    for args in ((events[:0], plane, 50, 30), (events, 0 * plane, 50, 30),
                 (events, plane, 50, 20), (events, plane, 20, 30)):
        empty, none = tiles.tile_scales(args[0], 0, 0.0, 300.0, args[1], args[2], args[3], 24)
        assert np.isnan(empty).all() and (none == 0).all()
        assert empty.shape == (args[3] // 24, args[2] // 24)
    with pytest.raises(ValueError, match='at least 4 pixels'):
        tiles.depth_map(events, 0, 0.0, 300.0, plane, 50, 30, tile=3)
    assert tiles.depth_map(events, 0, 0.0, 300.0, plane, 50, 30, tile=4).t_ns == \
        events['t'][-1]
    assert tiles.depth_map(events[:0], 0, 0.0, 300.0, plane, 50, 30, tile=4).t_ns == 0


def test_the_first_image_holds_the_events_where_they_fired_and_one_follows_per_scale():
    events = render_events(width=50, height=30, seconds=0.01, motion=Motion(), seed=1)[0]
    plane = np.array([[2.0, 1.0, -1.0, 1.5]])
    images = tiles.scale_images(events, 0, 0.0, 300.0, plane, 50, 30, SCALES)
    # a bilinear vote needs the pixel right of and below its own: the last column and row
    # take none
    inside = events[(events['x'] < 49) & (events['y'] < 29)]
    counts = np.zeros((30, 50))
    np.add.at(counts, (inside['y'], inside['x']), 1.0)
    assert len(images) == 1 + len(SCALES)
    np.testing.assert_array_equal(images[0], counts)
    assert all(not np.array_equal(image, counts) for image in images[1:])


def test_scales_are_taken_over_the_median_of_the_confident_tiles_near_one():
    just_outside = np.nextafter(1.0 + tiles.DOMINANT_TOLERANCE, 2.0)
    found = np.array([[1.12, 0.96, just_outside, 0.95, 2.0, np.nan]])
    confidence = np.array([[0.9, tiles.CONFIDENT, 0.9, np.nextafter(tiles.CONFIDENT, 0.0),
                            0.95, 0.0]])
    # the dominant tiles: 1.12 and 0.96 (at the confidence floor); median 1.04
    np.testing.assert_allclose(tiles.dominant_normalised(found, confidence), found / 1.04,
                               rtol=1e-15)
    # without a tile near 1 there is nothing to refer to: the scales stay as found
    alone = np.array([[2.0, 0.5]])
    np.testing.assert_array_equal(tiles.dominant_normalised(alone, np.array([[0.9, 0.9]])),
                                  alone)


def test_an_image_as_the_depth_topic_carries_it_is_a_map_of_its_finite_tiles():
    depth = tiles.from_image(np.array([[1.0, np.nan, 0.5], [2.0, 1.5, np.nan]]), 80)
    assert depth.tile == 26 and isinstance(depth.tile, int)       # whole tiles of 80 px
    assert depth.scale.dtype == np.float32
    np.testing.assert_array_equal(depth.confidence, [[1, 0, 1], [1, 1, 0]])
    assert depth.confident.tolist() == [[True, False, True], [True, True, False]]


def test_each_track_takes_the_scale_of_its_own_square_and_halves():
    motion = Motion(omega=300.0, a_x=3.0, b_x=1.0, a_y=-1.0, b_y=2.4)
    events = render_events(width=160, height=120, seconds=0.06, motion=motion, seed=3)[0]
    plane = 0.8 * np.array([[motion.a_x, motion.b_x, motion.a_y, motion.b_y]])
    side = tiles.TRACK_TILE_PX
    # squares of 40 px: four a pixel beyond an edge (one first: the others still count), two
    # inside, two exactly at the edges, one where no event fired
    events = events[(events['x'] < 100) | (events['y'] >= 40)]
    tracks = [(4, 19.4, 60.0), (0, 50.0, 50.0), (1, 110.4, 70.6), (2, 20.0, 20.0),
              (3, 140.0, 100.0), (5, 100.0, 100.6), (6, 140.6, 60.0), (7, 60.0, 19.4),
              (8, 130.0, 20.0)]
    got = tiles.track_scales(events, 0, 0.0, 300.0, plane, tracks, 160, 120)
    want = {}
    for k, x, y in tracks:
        left, top = round(x) - side // 2, round(y) - side // 2
        if left < 0 or top < 0 or left + side > 160 or top + side > 120:
            continue
        local = events[(events['x'] >= left) & (events['x'] < left + side)
                       & (events['y'] >= top) & (events['y'] < top + side)].copy()
        local['x'] -= left
        local['y'] -= top
        first, second = local[:len(local) // 2], local[len(local) // 2:]
        values = []
        for part in (local, first, second):
            scale, confidence = tiles.tile_scales(part, 0, 0.0, 300.0, plane, side, side, side)
            values.append(scale[0, 0] if confidence[0, 0] >= tiles.CONFIDENT else math.nan)
        if all(map(math.isfinite, values)):
            want[k] = (values[0], 0.5 * abs(values[1] - values[2]))
    assert sorted(want) == [0, 1, 2, 3]
    assert got.keys() == want.keys()
    for k in want:
        np.testing.assert_allclose(got[k], want[k], rtol=1e-9, atol=1e-12)
    # the events moved by 1 / 0.8 of the plane given
    assert got[0][0] == pytest.approx(1.25, rel=0.1)
    assert tiles.track_scales(events, 0, 0.0, 300.0, 0 * plane, tracks, 160, 120) == {}


def test_the_scales_searched_run_from_a_quarter_to_four_in_eighths_of_an_octave():
    np.testing.assert_allclose(tiles.DEPTH_SCALES, 2.0 ** (np.arange(-16, 17) / 8.0),
                               rtol=1e-15)


def test_a_map_counts_tiles_from_the_confidence_floor_and_is_a_frozen_value():
    depth = tiles.DepthMap(np.array([[1.0, 2.0, np.nan]]),
                           np.array([[tiles.CONFIDENT, np.nextafter(tiles.CONFIDENT, 0.0), 1.0]]),
                           24)
    assert depth.t_ns == 0
    assert depth.confident.tolist() == [[True, False, False]]
    np.testing.assert_array_equal(depth.shown, [[1.0, np.nan, np.nan]])
    with pytest.raises(dataclasses.FrozenInstanceError):
        depth.tile = 12


def test_planes_of_several_orders_are_taken():
    events = render_events(width=50, height=30, seconds=0.01, motion=Motion(), seed=1)[0]
    plane = np.array([[2.0, 1.0, -1.0, 1.5], [0.2, 0.0, 0.0, -0.1]])
    found, _ = tiles.tile_scales(events, 0, 0.0, 300.0, plane, 50, 30, 24)
    assert found.shape == (1, 2)
    assert tiles.track_scales(events, 0, 0.0, 300.0, plane.ravel(), [(0, 25.0, 15.0)], 50, 30,
                              side=24) is not None


def test_the_worker_warm_up_compiles_the_warp_without_error():
    assert tiles._warm_up() is None


def packet(last_ns, count=4, step_ns=1000):
    """Return ``count`` events ``step_ns`` apart ending at ``last_ns``."""
    return make_events(np.arange(count) + 10, np.full(count, 12), 1,
                       last_ns - step_ns * np.arange(count)[::-1])


def test_the_mapper_keeps_exactly_its_window_and_maps_once_a_period():
    from vibes_ros.core.params import DepthParams
    mapper = tiles.DepthMapper(DepthParams(window_s=0.01, period_s=0.005), 48, 48,
                               background=False)
    estimate = types.SimpleNamespace(t_ns=0, theta=0.0, omega=300.0,
                                     plane=np.array([[1.0, 0.0, 0.0, 1.0]]))
    assert len(mapper.window()) == 0 and not mapper.due()
    mapper.add(packet(0)[:0])
    assert not mapper.due() and not mapper.request(estimate)
    first = packet(20_000_000)
    mapper.add(first)
    # a chunk stays while its last event is within 10 ms of the newest: exactly 10 ms too
    mapper.add(packet(30_000_000))
    assert len(mapper.window()) == 8
    mapper.add(packet(30_000_001))
    assert mapper.window()['t'].tolist() == (packet(30_000_000)['t'].tolist()
                                             + packet(30_000_001)['t'].tolist())
    assert mapper.due() and not mapper.request(None)
    assert (mapper.computed, mapper.skipped) == (0, 0)
    assert mapper.request(estimate)
    assert isinstance(mapper.collect(), tiles.DepthMap) and mapper.collect() is None
    assert mapper.computed == 1
    # the next map is due 5 ms of events after the last request's newest event, not before
    mapper.add(packet(35_000_000))
    assert not mapper.due() and not mapper.request(estimate)
    mapper.add(packet(35_000_001))
    assert mapper.due() and mapper.request(estimate)
    # a finished map not yet collected does not hold the next one back
    mapper.add(packet(40_000_001))
    assert mapper.request(estimate) and mapper.skipped == 0
    mapper.close()


def test_the_mapper_keeps_its_window_and_period_to_the_nanosecond_over_seconds():
    from vibes_ros.core.params import DepthParams
    mapper = tiles.DepthMapper(DepthParams(window_s=2.0, period_s=1.5), 48, 48,
                               background=False)
    estimate = types.SimpleNamespace(t_ns=0, theta=0.0, omega=300.0,
                                     plane=np.array([[1.0, 0.0, 0.0, 1.0]]))
    mapper.add(packet(1_000_000_000))
    mapper.add(packet(3_000_000_000))
    assert len(mapper.window()) == 8              # exactly 2 s apart: both kept
    mapper.add(packet(3_000_000_001))
    assert len(mapper.window()) == 8 and mapper.window()['t'][0] > 2_000_000_000
    assert mapper.request(estimate)
    mapper.add(packet(4_500_000_000))
    assert not mapper.due()
    mapper.add(packet(4_500_000_001))             # 1.5 s after the request's newest event
    assert mapper.due()
    mapper.close()
