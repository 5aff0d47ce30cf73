"""Seed choice on textured regions, spacing, explicit seeds and re-seeding of lost trackers."""

import numpy as np
from naive import seeding as naive_seeding
import pytest

from vibes_ros.core.events import make_events
from vibes_ros.core.params import HasteParams, SeedingParams
from vibes_ros.core.tracking.haste import COLLECTING, FREE, HasteTrackers
from vibes_ros.core.tracking.seeding import SeedKeeper, choose_seeds, count_image, texture_score


def corner_image(width=160, height=120, corners=((40, 30), (120, 90), (120, 30))):
    image = np.zeros((height, width))
    for x, y in corners:
        image[y - 6:y + 6, x - 6] = 5.0        # a vertical and a horizontal edge: a corner
        image[y - 6, x - 6:x + 6] = 5.0
    image[60, 10:150] += 5.0                   # one long horizontal line: no x texture
    return image


def test_seeds_sit_on_corners_not_on_a_straight_line():
    seeds = choose_seeds(corner_image(), 3, 15, 20, 8, 1e-6)
    assert len(seeds) == 3
    for x, y in seeds:
        assert min(abs(x - cx) + abs(y - cy) for cx, cy in ((34, 24), (114, 84), (114, 24))) < 16
    scores = texture_score(corner_image(), 15)
    assert scores[60, 80] < 0.05 * scores.max()


def test_seeds_keep_their_distance_and_the_border():
    image = np.random.default_rng(0).poisson(3.0, (120, 160)).astype(float)
    seeds = choose_seeds(image, 6, 15, 40, 20, 0.0)
    assert len(seeds) >= 3
    for i, (x, y) in enumerate(seeds):
        assert 20 <= x < 140 and 20 <= y < 100
        for u, v in seeds[i + 1:]:
            assert (x - u) ** 2 + (y - v) ** 2 >= 40 ** 2
    assert choose_seeds(np.zeros((120, 160)), 3, 15, 20, 8, 1e-6) == []


def test_count_image_counts_events():
    events = make_events([1, 1, 3], [2, 2, 0], 1, [0, 1, 2])
    image = count_image(events, 4, 3)
    assert image[2, 1] == 2 and image[0, 3] == 1 and image.sum() == 3


def test_keeper_seeds_then_reseeds_a_lost_tracker():
    image = corner_image()
    ys, xs = np.nonzero(image)
    t = np.arange(len(xs) * 40) * 1000
    events = make_events(np.tile(xs, 40), np.tile(ys, 40), 1, t)
    trackers = HasteTrackers(2, HasteParams(patch_size=15))
    keeper = SeedKeeper(SeedingParams(num_trackers=2, seed_events=len(events) // 2,
                                      min_separation=20, border=8, lost_after_us=1000), 15)
    assert keeper.update(trackers, events[:100], 160, 120) == []
    assert sorted(keeper.update(trackers, events, 160, 120)) == [0, 1]
    assert (trackers.status == COLLECTING).all()
    # nothing near tracker 0 for longer than lost_after_us: it is released and seeded again
    x0, y0 = keeper.origin[0]
    later = make_events([159], [119], 1, [int(t[-1]) + 10_000_000])
    trackers.last_event_t[1] = later['t'][0]
    # a packet that skips the check leaves it alone; the next check releases it
    keeper.update(trackers, later, 160, 120, check_lost=False)
    assert trackers.status[0] == COLLECTING
    keeper.update(trackers, later, 160, 120)
    assert trackers.status[0] == FREE
    restarted = keeper.update(trackers, events, 160, 120)
    assert restarted == [0] and trackers.status[0] == COLLECTING


def test_explicit_seeds_are_used_and_restored():
    trackers = HasteTrackers(2, HasteParams(patch_size=15))
    keeper = SeedKeeper(SeedingParams(seeds=((30, 40), (80, 60)), lost_after_us=1000), 15)
    events = make_events([30], [40], 1, [0])
    assert keeper.update(trackers, events, 160, 120) == [0, 1]
    assert (trackers.cx.tolist(), trackers.cy.tolist()) == ([30, 80], [40, 60])
    trackers.last_event_t[1] = 5_000_000
    assert keeper.update(trackers, make_events([80], [60], 1, [5_000_000]), 160, 120) == [0]
    assert (trackers.cx[0], trackers.cy[0]) == (30, 40)


def _two_textures(width=320, height=240):
    """Return a count image: many strong corners on the right half, fainter ones on the left."""
    image = np.zeros((height, width))
    for x in range(30, width - 30, 30):
        for y in range(30, height - 30, 30):
            strength = 1.0 if x < width // 2 else 20.0
            image[y - 6:y + 6, x - 6] += strength
            image[y - 6, x - 6:x + 6] += strength
    return image


def test_grid_gives_every_textured_cell_trackers_before_any_gets_more():
    image = _two_textures()
    best_first = choose_seeds(image, 8, 15, 30, 16, 1e-6)
    assert all(x >= 150 for x, _ in best_first)       # one plane outshines the other
    spread = choose_seeds(image, 8, 15, 30, 16, 1e-6, grid=(2, 1))
    assert len(spread) == 8
    assert sum(x < 160 for x, _ in spread) == 4
    covered = choose_seeds(image, 12, 15, 30, 16, 1e-6, grid=(4, 3))
    cells = {(min(x * 4 // 320, 3), min(y * 3 // 240, 2)) for x, y in covered}
    assert len(cells) == 12
    for x, y in covered:
        for u, v in covered:
            assert (x, y) == (u, v) or (x - u) ** 2 + (y - v) ** 2 >= 30 ** 2


def test_grid_counts_running_trackers_and_skips_cells_without_texture():
    image = _two_textures()
    image[:, :160] = 0.0                               # the left half shows nothing
    running = [(200, 60), (260, 60), (200, 180)]
    seeds = choose_seeds(image, 4, 15, 30, 16, 1e-6, exclude=running, grid=(2, 2))
    assert len(seeds) == 4 and all(x >= 150 for x, _ in seeds)
    # the right-hand cell below held one tracker, the one above two: it is filled first
    assert seeds[0][1] >= 120


def test_keeper_spreads_trackers_over_both_planes_of_a_simulated_scene():
    from vibes_ros.core.simulation import SimulationConfig, simulate
    recording = simulate(SimulationConfig(
        scene='side_by_side', recording='vev', width=320, height=240, seconds=0.06, threads=1,
        frequency_hz=44.0, amplitude_px=(2.2, 1.7), seed=1))
    params = SeedingParams(num_trackers=12, seed_events=20000, min_separation=32)
    keeper = SeedKeeper(params, 31)
    trackers = HasteTrackers(12, HasteParams(), 320, 240)
    keeper.update(trackers, recording.events, 320, 240)
    started = np.flatnonzero(trackers.status != FREE)
    near = int((trackers.cx[started] < 160 - 16).sum())
    far = int((trackers.cx[started] >= 160 + 16).sum())
    assert near >= 3 and far >= 3


def test_cells_that_see_only_noise_get_no_seed():
    image = 10.0 * _two_textures()      # corners of hundreds of events, as a textured plane
    image[:, :160] = np.random.default_rng(1).poisson(0.02, (240, 160))
    anywhere = choose_seeds(image, 8, 15, 30, 16, 1e-6, grid=(2, 1))
    assert any(x < 150 for x, _ in anywhere)            # the best noise spot of the cell
    textured = choose_seeds(image, 8, 15, 30, 16, 1e-6, grid=(2, 1), min_relative_score=0.02)
    assert len(textured) == 8 and all(x >= 150 for x, _ in textured)


def test_texture_score_equals_the_loop_oracle():
    rng = np.random.default_rng(3)
    image = rng.poisson(2.0, (23, 31)).astype(float)
    image[5:9, 4:20] += 6.0                      # a bright bar: strong, one-sided gradients
    for patch_size in (3, 5, 7):
        np.testing.assert_allclose(texture_score(image, patch_size),
                                   naive_seeding.texture_score(image, patch_size),
                                   rtol=1e-9, atol=1e-12)
    single = np.zeros((12, 12))
    single[6, 6] = 1.0                           # one event still has texture
    np.testing.assert_allclose(texture_score(single, 3), naive_seeding.texture_score(single, 3),
                               atol=1e-12)
    assert texture_score(single, 3).max() > 0
    np.testing.assert_array_equal(texture_score(np.zeros((12, 12)), 3), 0.0)


def test_seeds_fill_the_view_up_to_the_patch_margin():
    # without a border, seeds keep half a patch and two pixels from the edges (the patch fits)
    image = np.random.default_rng(1).poisson(3.0, (120, 160)).astype(float)
    seeds = np.array(choose_seeds(image, 500, 15, 1, 0, 0.0))
    margin = 15 // 2 + 2
    assert (seeds.min(axis=0) == margin).all()
    assert seeds[:, 0].max() < 160 - margin and seeds[:, 1].max() < 120 - margin


def blob_image(blobs, width=160, height=120, sigma=2.0):
    """Return an image of Gaussian blobs, ``blobs``: ((x, y), peak) each."""
    ys, xs = np.mgrid[0:height, 0:width]
    return sum(peak * np.exp(-((xs - x) ** 2 + (ys - y) ** 2) / (2 * sigma ** 2))
               for (x, y), peak in blobs)


@pytest.mark.parametrize('centre', [(80, 60), (81, 60), (80, 61), (81, 61)])
def test_a_seed_sits_on_the_centre_of_a_round_blob(centre):
    # the texture window is centred on its pixel: a symmetric spot's best pixel is its centre
    assert choose_seeds(blob_image([(centre, 50.0)]), 1, 15, 20, 8, 0.0) == [centre]


def test_without_a_grid_the_seeds_are_the_most_textured_first():
    image = blob_image([((40, 30), 50.0), ((80, 30), 40.0), ((120, 30), 30.0),
                        ((80, 95), 5.0)])       # a faint spot alone in the bottom half
    assert choose_seeds(image, 3, 15, 20, 8, 0.0) == [(40, 30), (80, 30), (120, 30)]
    # two rows of cells: the bottom one gets its tracker before the top one a second
    two_rows = choose_seeds(image, 3, 15, 20, 8, 0.0, grid=(1, 2))
    assert two_rows == [(40, 30), (80, 95), (80, 30)]


def spotted_image(height, width, seed):
    """Return a count image of sparse noise and a dozen bright squares of random strength."""
    rng = np.random.default_rng(seed)
    image = rng.poisson(0.5, (height, width)).astype(float)
    for _ in range(12):
        x, y = rng.integers(0, width), rng.integers(0, height)
        image[max(y - 4, 0):y + 4, max(x - 4, 0):x + 4] += rng.uniform(2.0, 10.0)
    return image


@pytest.mark.parametrize('case', [
    # (height, width, seed, count, patch, separation, border, grid, exclude, relative)
    (72, 96, 0, 6, 15, 12, 8, (1, 1), (), 0.0),
    (90, 120, 1, 8, 15, 12, 8, (2, 1), ((100, 20),), 0.05),
    (60, 80, 2, 6, 15, 10, 4, (3, 2), ((10, 50), (70, 10)), 0.05),
    (72, 96, 3, 9, 15, 12, 8, (4, 3), ((30, 30), (80, 60), (20, 65)), 0.1),
    (80, 100, 4, 7, 19, 8, 10, (2, 3), ((95, 75), (5, 78), (50, 79)), 0.0),
    (72, 96, 5, 12, 11, 9, 6, (3, 3), ((200, 40), (-5, 90), (40, 70)), 0.02),
])
def test_seeds_equal_the_oracle_of_the_documented_rule(case):
    height, width, seed, count, patch, separation, border, grid, exclude, relative = case
    image = spotted_image(height, width, seed)
    want = naive_seeding.choose_seeds(image, count, patch, separation, border, 1e-3, exclude,
                                      grid, relative)
    assert len(want) >= 4
    assert choose_seeds(image, count, patch, separation, border, 1e-3, exclude, grid,
                        relative) == want


@pytest.mark.parametrize('height, width, found', [
    (35, 48, True),    # one row of 7-pixel squares inside the 14-pixel margins
    (34, 48, False),   # a pixel short of it
    (48, 35, True),    # one column
    (48, 34, False),
])
def test_seeds_need_one_whole_candidate_square_inside_the_margin(height, width, found):
    image = spotted_image(height, width, 6) + blob_image([((20, 20), 30.0)], width, height)
    seeds = choose_seeds(image, 3, 15, 4, 14, 0.0)
    assert seeds == naive_seeding.choose_seeds(image, 3, 15, 4, 14, 0.0)
    assert bool(seeds) == found


def test_a_seed_exactly_the_separation_away_and_exactly_at_the_floor_is_taken():
    image = blob_image([((40, 30), 50.0), ((80, 30), 20.0)])
    assert choose_seeds(image, 1, 15, 40, 8, 0.0, exclude=[(40, 30)]) == [(80, 30)]
    assert choose_seeds(image, 1, 15, 41, 8, 0.0, exclude=[(40, 30)]) != [(80, 30)]
    # the floor: the second spot's own score (as the choice computes it) still counts
    spot = texture_score(np.sqrt(image), 15 // 2 - 3 | 1)[30, 80]
    assert choose_seeds(image, 2, 15, 20, 8, spot) == [(40, 30), (80, 30)]
    assert choose_seeds(image, 2, 15, 20, 8, np.nextafter(spot, np.inf)) == [(40, 30)]


def events_of(image, count, t0, t1):
    """Return ``count`` events cycling over the lit pixels of ``image``, evenly from t0 to t1."""
    ys, xs = np.nonzero(image)
    index = np.arange(count) % len(xs)
    return make_events(xs[index], ys[index], 1, np.linspace(t0, t1, count).astype(np.int64))


def test_keeper_seeds_at_exactly_seed_events_and_counts_afresh_after_each_seeding():
    image = corner_image()
    keeper = SeedKeeper(SeedingParams(num_trackers=1, seed_events=1000, seed_after_s=100.0,
                                      min_separation=20, border=8), 15)
    trackers = HasteTrackers(1, HasteParams(patch_size=15))
    for start in (0, 10_000_000):
        events = events_of(image, 1000, start, start + 999_000)
        assert keeper.update(trackers, events[:999], 160, 120) == []
        assert keeper.update(trackers, events[999:], 160, 120) == [0]
        trackers.release(0)
    # an empty packet changes nothing
    assert keeper.update(trackers, make_events([], [], 1, []), 160, 120) == []
    assert trackers.status[0] == FREE


@pytest.mark.parametrize('t0', [0, 3_000_000_000])
def test_a_sparse_scene_seeds_after_seed_after_s_with_a_tenth_of_seed_events(t0):
    image = corner_image()
    params = SeedingParams(num_trackers=1, seed_events=1005, seed_after_s=0.5,
                           min_separation=20, border=8)
    # 100 events (a tenth: 1005 // 10) over just under 0.5 s, then one at exactly 0.5 s
    keeper, trackers = SeedKeeper(params, 15), HasteTrackers(1, HasteParams(patch_size=15))
    events = events_of(image, 101, t0, t0 + 500_000_000)
    assert keeper.update(trackers, events[:100], 160, 120) == []
    assert keeper.update(trackers, events[100:], 160, 120) == [0]
    # 99 events within a millisecond, one more 0.6 s later: a tenth after 0.5 s
    keeper, trackers = SeedKeeper(params, 15), HasteTrackers(1, HasteParams(patch_size=15))
    events = events_of(image, 99, t0, t0 + 1_000_000)
    assert keeper.update(trackers, events, 160, 120) == []
    late = events_of(image, 1, t0 + 600_000_000, t0 + 600_000_000)
    assert keeper.update(trackers, late, 160, 120) == [0]
    # 98 and one: still short of a tenth
    keeper, trackers = SeedKeeper(params, 15), HasteTrackers(1, HasteParams(patch_size=15))
    keeper.update(trackers, events[:98], 160, 120)
    assert keeper.update(trackers, late, 160, 120) == []


def near(trackers, k, spot):
    """Return whether tracker k sits on the disc (of 8 px) around ``spot``."""
    return (trackers.cx[k] - spot[0]) ** 2 + (trackers.cy[k] - spot[1]) ** 2 <= 8 ** 2


def test_explicit_seeds_start_only_as_many_trackers_as_there_are_seeds():
    trackers = HasteTrackers(3, HasteParams(patch_size=15))
    keeper = SeedKeeper(SeedingParams(seeds=((30, 40), (80, 60))), 15)
    assert keeper.update(trackers, make_events([30], [40], 1, [0]), 160, 120) == [0, 1]
    assert trackers.status[2] == FREE


def keeper_and_bank(count, **settings):
    """Return a keeper of ``count`` trackers of 15 px (seeding after 500 events) and its bank."""
    params = dict(num_trackers=count, seed_events=500, min_separation=20, border=8,
                  lost_after_us=10_000_000)
    return (SeedKeeper(SeedingParams(**{**params, **settings}), 15),
            HasteTrackers(count, HasteParams(patch_size=15)))


def two_spots():
    """Return a count image of a bright spot at (40, 30) and a fainter one at (120, 90)."""
    image = blob_image([((40, 30), 50.0), ((120, 90), 20.0)])
    image[image < 0.5] = 0.0
    return image


def test_the_next_seeding_counts_only_the_events_since_the_last():
    # 500 events on one spot seed it; 200 later on another are then alone in the count image
    # (about 1000 of texture score on an empty view, 0.02 if the first ones had left a count
    # of one everywhere: below min_score)
    bright = blob_image([((40, 30), 50.0)])
    faint = blob_image([((120, 90), 50.0)])
    keeper, trackers = keeper_and_bank(1, seed_events=200, min_score=1.0)
    assert keeper.update(trackers, events_of(bright > 1.0, 500, 0, 1000), 160, 120) == [0]
    assert near(trackers, 0, (40, 30))
    trackers.release(0)
    assert keeper.update(trackers, events_of(faint > 1.0, 200, 2000, 3000), 160, 120) == [0]
    assert near(trackers, 0, (120, 90))


def test_a_rejected_spot_is_avoided_for_two_seconds_of_sensor_time():
    image = two_spots()
    keeper, trackers = keeper_and_bank(1)
    assert keeper.update(trackers, events_of(image, 500, 0, 1000), 160, 120) == [0]
    assert near(trackers, 0, (40, 30))
    keeper.reject(trackers, 0, 1_000_000)
    assert trackers.status[0] == FREE
    # until 2 s after the rejection the spot is avoided: the other one is seeded
    just_before = 2_001_000_000 - 1
    assert keeper.update(trackers, events_of(image, 500, just_before - 1000, just_before),
                         160, 120) == [0]
    assert near(trackers, 0, (120, 90))
    keeper.reject(trackers, 0, just_before)
    keeper.update(trackers, events_of(image, 500, just_before + 1, 2_001_000_000), 160, 120)
    # the first spot is free again at exactly 2 s; the second one is still avoided
    assert near(trackers, 0, (40, 30))


def test_a_running_tracker_keeps_its_spot_from_a_new_seed():
    image = two_spots()
    keeper, trackers = keeper_and_bank(2)
    assert keeper.update(trackers, events_of(image, 500, 0, 1000), 160, 120) == [0, 1]
    assert near(trackers, 0, (40, 30)) and near(trackers, 1, (120, 90))
    trackers.release(1)
    assert keeper.update(trackers, events_of(image, 500, 2000, 3000), 160, 120) == [1]
    assert near(trackers, 1, (120, 90))


SEEDS = ((40, 50), (100, 70))


def restarted_after(setting, max_drift_px=3.0, silent_ns=0):
    """Return the trackers that an explicit-seed keeper restarts once ``setting`` moved them.

    ``setting(trackers)`` changes the seeded trackers' positions; both saw their last event
    ``silent_ns`` before the packet (lost after 1 ms of silence).
    """
    keeper = SeedKeeper(SeedingParams(seeds=SEEDS, lost_after_us=1000,
                                      max_drift_px=max_drift_px), 15)
    trackers = HasteTrackers(2, HasteParams(patch_size=15))
    assert keeper.update(trackers, make_events([0], [0], 1, [1000]), 160, 120) == [0, 1]
    setting(trackers)
    now = 50_000_000
    trackers.last_event_t[:] = now - silent_ns
    return keeper.update(trackers, make_events([0], [0], 1, [now]), 160, 120)


def moved(k, dx=0, dy=0, x=None, y=None):
    def setting(trackers):
        trackers.cx[k] = SEEDS[k][0] + dx if x is None else x
        trackers.cy[k] = SEEDS[k][1] + dy if y is None else y
    return setting


def test_trackers_at_their_seeds_hearing_events_are_kept():
    assert restarted_after(moved(0)) == []
    assert restarted_after(moved(1, dx=2, dy=2)) == []          # within 3 px
    assert restarted_after(moved(0, dx=3)) == []                # exactly 3 px


@pytest.mark.parametrize('k, dx, dy', [(0, -4, 0), (0, 4, 0), (1, 0, -4), (1, 0, 4),
                                       (1, -3, -3)])
def test_a_tracker_drifted_beyond_max_drift_px_is_restarted_at_its_seed(k, dx, dy):
    assert restarted_after(moved(k, dx, dy)) == [k]


def test_drift_is_not_checked_with_max_drift_px_zero_and_checked_from_one_pixel():
    assert restarted_after(moved(0, dx=5, dy=5), max_drift_px=0.0) == []
    assert restarted_after(moved(0, dx=2), max_drift_px=1.0) == [0]


@pytest.mark.parametrize('x, y, lost', [
    # half a 15-pixel patch and two pixels (9) from each edge of 160 x 120 is still inside
    (9, 60, False), (8, 60, True), (150, 60, False), (151, 60, True),
    (80, 9, False), (80, 8, True), (80, 110, False), (80, 111, True)])
def test_a_tracker_at_the_border_is_restarted(x, y, lost):
    assert restarted_after(moved(0, x=x, y=y), max_drift_px=0.0) == ([0] if lost else [])


def test_a_tracker_silent_for_longer_than_lost_after_us_is_restarted():
    assert restarted_after(moved(0), silent_ns=1_000_000) == []
    assert restarted_after(moved(0), silent_ns=1_000_001) == [0, 1]
