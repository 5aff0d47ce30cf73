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
