"""HASTE kernel against a from-scratch twin that shares no code, and tracking of known motion."""

import math

import numpy as np
import pytest
from naive import tracking as naive
from naive.scenes import Motion, render_events, render_rotating_events

from vibes_ros.core.events import empty_events, make_events
from vibes_ros.core.params import HasteParams
from vibes_ros.core.tracking.haste import (COLLECTING, FREE, TRACKING, HasteTrackers,
                                           _subpixel, hypothesis_lut)
from vibes_ros.core.tracking.seeding import choose_seeds, count_image


@pytest.fixture(scope='module')
def scene():
    motion = Motion(omega=250.0, a_x=1.5, b_x=0.5, a_y=-0.5, b_y=1.2)
    events, _ = render_events(width=80, height=64, seconds=0.12, motion=motion, seed=4)
    return events, motion


@pytest.fixture(scope='module')
def wheel():
    """Events of a spoked wheel spinning at 2 rad/s about pixel (24, 24), and the wheel's rate."""
    rate = 2.0
    return render_rotating_events(size=49, seconds=0.25, rate_rad_s=rate, step_s=1e-4), rate


def run_oracle(events, seed, params, watch=None):
    """Feed the oracle event by event; ``watch(oracle)`` sees it after each event."""
    oracle = naive.HasteTracker(seed[0], seed[1], params.patch_size, params.window_size,
                                params.rotation_deg, params.template_update, params.hysteresis,
                                params.sample_interval_us * 1000)
    for event in events:
        oracle.feed(event['x'], event['y'], event['t'])
        if watch is not None:
            watch(oracle)
    # a decision this close could go either way on rounding alone: the input proves nothing
    assert oracle.margin > 1e-9
    return oracle


def assert_kernel_matches_oracle(events, seed, params, parts=7, watch=None):
    """Run the kernel in ``parts`` packets and the oracle event by event; compare everything."""
    trackers = HasteTrackers(1, params)
    trackers.seed(0, *seed)
    samples = np.concatenate([trackers.process(part) for part in np.array_split(events, parts)])
    oracle = run_oracle(events, seed, params, watch)
    assert len(samples) == len(oracle.samples) > 5
    want = np.array(oracle.samples)
    np.testing.assert_array_equal(samples['t'], want[:, 0].astype(np.int64))
    np.testing.assert_allclose(samples['x'], want[:, 1], atol=1e-9)
    np.testing.assert_allclose(samples['y'], want[:, 2], atol=1e-9)
    assert (trackers.cx[0], trackers.cy[0]) == (oracle.x, oracle.y)
    assert trackers.moves[0] == len(oracle.moves)
    assert trackers.orientation[0] == pytest.approx(oracle.angle, abs=1e-12)
    np.testing.assert_allclose(trackers.template[0], oracle.template, atol=1e-12)
    # every hypothesis' running score equals the one recomputed from the whole window
    np.testing.assert_allclose(trackers.scores[0], oracle.scores(), rtol=1e-9, atol=1e-12)
    return trackers, oracle


def test_lut_null_hypothesis_is_the_identity_inside_the_patch():
    lut = hypothesis_lut(7, 4.0)
    radius = 7 // 2 - 1
    assert lut[0, radius, radius] == 3 * 7 + 3
    assert lut[1, radius, radius + 1] == 3 * 7 + 3     # +x motion: the point came from x - 1
    assert (lut[:9] >= 0).all()                # translations never leave the template


@pytest.mark.parametrize('patch_size, rotation', [(7, 4.0), (31, 4.0), (31, 11.0), (15, 30.0)])
def test_hypothesis_table_matches_an_independent_one(patch_size, rotation):
    np.testing.assert_array_equal(hypothesis_lut(patch_size, rotation),
                                  naive.hypothesis_table(patch_size, rotation))


def test_a_bank_holds_1_to_63_trackers():
    assert HasteTrackers(63, HasteParams()).capacity == 63
    for capacity in (0, 64):
        with pytest.raises(ValueError, match='1 to 63 trackers'):
            HasteTrackers(capacity, HasteParams())


def test_trackers_at_the_far_edges_see_the_last_pixels():
    # 70 x 50: the last 16-pixel cells are partial; trackers near each far edge and corner
    trackers = HasteTrackers(3, HasteParams(window_size=16), width=70, height=50)
    for k, (x, y) in enumerate(((60, 40), (60, 20), (20, 40))):
        trackers.seed(k, x, y)
    corner = make_events([69, 69, 30], [49, 25, 49], 1, [1000, 2000, 3000])
    assert len(trackers.process(corner)) == 0
    assert trackers.win_count.tolist() == [1, 1, 1]
    assert (trackers.last_event_t == [1000, 2000, 3000]).all()
    # beyond the sensor, also beyond the occupancy cells and at the largest coordinates: no
    # tracker, no error, and the events after them still count
    beyond = make_events([75, 10, 85, 65535, 69], [10, 55, 10, 65535, 49], 1,
                         [4000, 5000, 6000, 7000, 8000])
    assert len(trackers.process(beyond)) == 0
    beyond = make_events([10, 69], [70, 49], 1, [9000, 9100])
    assert len(trackers.process(beyond)) == 0
    assert trackers.win_count.tolist() == [3, 1, 1]


def test_an_event_outside_one_gate_still_reaches_the_next_tracker():
    trackers = HasteTrackers(2, HasteParams(window_size=16))
    trackers.seed(0, 30, 30)
    trackers.seed(1, 50, 30)             # (45, 30): in tracker 0's cells, in 1's gate only
    trackers.process(make_events([45, 45], [30, 31], 1, [10, 20]))
    assert trackers.win_count.tolist() == [0, 2]
    # and one inside both gates reaches both
    trackers.process(make_events([40], [30], 1, [30]))
    assert trackers.win_count.tolist() == [1, 3]


def test_a_flat_score_gives_no_sub_pixel_offset():
    # a V no deeper than 1e-12 is noise, not a minimum between two pixels
    assert _subpixel(1e-12, 0.0, 0.0) == 0.0 and _subpixel(0.0, 0.0, 1e-12) == 0.0
    assert _subpixel(2e-12, 0.0, 0.0) == pytest.approx(0.5)
    assert _subpixel(3.0, 1.0, 5.0) == pytest.approx(0.5 * (3.0 - 5.0) / 4.0)


def test_releasing_a_tracker_leaves_its_neighbours_events_to_them():
    trackers = HasteTrackers(2, HasteParams(window_size=16))
    trackers.seed(0, 30, 30)
    trackers.seed(1, 40, 30)             # their gates share occupancy cells
    trackers.release(0)
    trackers.seed(0, 200, 200)           # re-seeded far away: its old cells are cleared
    events = make_events([35, 36, 37], [30, 31, 32], 1, [10, 20, 30])
    trackers.process(events)
    assert trackers.win_count.tolist() == [0, 3]


def occupied_cells(trackers, k):
    """Return the set of occupancy cells (row, column) that hold tracker k's bit."""
    return {tuple(cell) for cell in np.argwhere((trackers.mask >> k) & 1)}


def gate_cells(trackers, k):
    """Return the cells of the mask that tracker k's gate overlaps (16-pixel cells)."""
    rows, columns = trackers.mask.shape
    gate = trackers.gate
    return {(row, column)
            for row in range(max((trackers.cy[k] - gate) // 16, 0),
                             min((trackers.cy[k] + gate) // 16, rows - 1) + 1)
            for column in range(max((trackers.cx[k] - gate) // 16, 0),
                                min((trackers.cx[k] + gate) // 16, columns - 1) + 1)}


def test_the_occupancy_cells_hold_exactly_each_busy_trackers_gate(wide_motion):
    # the cells only let events near no tracker skip the trackers: a stale bit costs time
    trackers = HasteTrackers(3, HasteParams(window_size=400, sample_interval_us=200), 80, 64)
    for k, (x, y) in enumerate(((40, 32), (20, 20), (79, 63))):
        trackers.seed(k, x, y)
    trackers.process(wide_motion)
    assert trackers.moves[0] >= 20
    for k in range(3):
        assert occupied_cells(trackers, k) == gate_cells(trackers, k)
    trackers.release(1)
    assert occupied_cells(trackers, 1) == set()
    trackers.release(1)
    assert occupied_cells(trackers, 0) == gate_cells(trackers, 0)
    # a tracker seeded past the sensor's corner, its gate beyond the last cells, takes the
    # last cells its gate overlaps and sees the corner's events inside its gate
    trackers.seed(1, 90, 72)
    last_cells = {(3, 4), (3, 5), (4, 4), (4, 5)}
    assert occupied_cells(trackers, 1) == last_cells == gate_cells(trackers, 1)
    trackers.process(make_events([79], [63], 1, [int(wide_motion['t'][-1]) + 1]))
    assert trackers.win_count[1] == 1


def test_free_far_and_empty_inputs_give_no_samples():
    trackers = HasteTrackers(3, HasteParams())
    assert len(trackers.process(empty_events())) == 0
    far = make_events(np.full(500, 5), np.full(500, 5), 1, np.arange(500) * 1000)
    assert len(trackers.process(far)) == 0
    trackers.seed(1, 200, 200)
    assert len(trackers.process(far)) == 0
    assert trackers.status.tolist() == [FREE, COLLECTING, FREE]
    trackers.release(1)
    assert trackers.status[1] == FREE


def still_square(count, step_us):
    """Return ``count`` events of a 5x5 square at (30..34, 30..34), pixel by pixel, ``step_us``
    apart."""
    pixel = np.arange(count) % 25
    return make_events(30 + pixel % 5, 30 + pixel // 5, 1, np.arange(count) * step_us * 1000)


def test_a_still_pattern_gives_one_sample_per_interval_exactly():
    # a 5x5 square firing pixel by pixel every 50 us: the tracker never moves
    count, step_us, window, interval_us = 2000, 50, 75, 1000
    events = still_square(count, step_us)
    trackers = HasteTrackers(1, HasteParams(window_size=window, sample_interval_us=interval_us))
    trackers.seed(0, 32, 32)
    samples = trackers.process(events)
    assert trackers.moves[0] == 0
    # the template forms at event 74; then every 20th event is one interval later
    assert len(samples) == (count - window) // (interval_us // step_us)
    np.testing.assert_array_equal(np.diff(samples['t']), interval_us * 1000)
    # three whole cycles of the square in every window: the fit finds its centre exactly
    assert (samples['x'] == 32.0).all() and (samples['y'] == 32.0).all()


def test_one_event_gives_a_sample_to_every_tracker_it_reaches():
    count, step_us, window = 400, 50, 75
    events = still_square(count, step_us)
    trackers = HasteTrackers(3, HasteParams(window_size=window, sample_interval_us=1000))
    for k, x in enumerate((31, 32, 33)):
        trackers.seed(k, x, 32)
    trackers.process(events)
    # one event 2 ms later: every tracker is due a sample, from the same packet of one event
    late = make_events([32], [32], 1, [int(events['t'][-1]) + 2_000_000])
    assert sorted(trackers.process(late)['id']) == [0, 1, 2]


def test_samples_are_rate_limited_and_stamped_inside_the_window(scene):
    events = scene[0]
    trackers = HasteTrackers(1, HasteParams(sample_interval_us=1000))
    trackers.seed(0, 40, 32)
    samples = trackers.process(events)
    span_ms = (events['t'][-1] - events['t'][0]) / 1e6
    # one sample per millisecond at most; at least one per millisecond plus the longest pause
    # between events inside the gate (12 px, less the 3 px the tracker moves) once the first
    # window (193 events, under 2 ms here) is full
    inner = ((np.abs(events['x'].astype(int) - 40) <= 9)
             & (np.abs(events['y'].astype(int) - 32) <= 9))
    gaps_ms = np.diff(events['t'][inner]) / 1e6
    assert np.abs(trackers.cx[0] - 40) <= 3 and np.abs(trackers.cy[0] - 32) <= 3
    assert (span_ms - 2.0) / (1.0 + gaps_ms.max()) - 1 <= len(samples) <= span_ms + 1
    assert (samples['t'] <= events['t'][-1]).all() and (samples['t'] >= events['t'][0]).all()


@pytest.mark.parametrize('rotation', [0.0, 4.0, 25.0])   # at 25 degrees corners leave the patch
def test_kernel_matches_from_scratch_oracle(scene, rotation):
    params = HasteParams(window_size=64, rotation_deg=rotation, sample_interval_us=200)
    _, oracle = assert_kernel_matches_oracle(scene[0][:6000], (40, 32), params)
    assert len(oracle.moves) >= 5


def test_centroids_follow_the_true_motion(scene):
    events, motion = scene
    params = HasteParams(rotation_deg=0.0)
    seeds = choose_seeds(count_image(events[:20000], 80, 64), 2, params.patch_size, 20, 8, 1e-3)
    trackers = HasteTrackers(2, params)
    for k, seed in enumerate(seeds):
        trackers.seed(k, *seed)
    samples = trackers.process(events)
    assert (trackers.status == TRACKING).all()
    for k in range(2):
        chosen = samples[samples['id'] == k]
        assert len(chosen) > 100
        dx, dy = motion.displacement(chosen['t'] * 1e-9)
        # the centroid minus the true displacement stays at the rest position (to 0.2-0.27 px
        # here), and the centroid follows the motion at its full size (0.92-1.08 of it here)
        assert np.std(chosen['x'] - dx) < 0.35 and np.std(chosen['y'] - dy) < 0.35
        for centroid, truth in ((chosen['x'], dx), (chosen['y'], dy)):
            gain = np.polyfit(truth, centroid, 1)[0]
            assert 0.85 < gain < 1.15


@pytest.mark.parametrize('direction', [1.0, -1.0])
def test_tracker_turns_its_template_with_a_spinning_wheel(wheel, direction):
    events, rate = wheel
    if direction < 0:
        events = events.copy()
        events['y'] = 48 - events['y']
    trackers = HasteTrackers(1, HasteParams())
    trackers.seed(0, 24, 24)
    samples = trackers.process(events)
    turned = direction * rate * (events['t'][-1] * 1e-9)
    # the template lags the wheel by less than one 4-degree step and never slides sideways
    assert -math.radians(4.5) < direction * (trackers.orientation[0] - turned) < 0.0
    assert (trackers.cx[0], trackers.cy[0]) == (24, 24)
    assert np.abs(samples['x'] - 24).max() < 0.5 and np.abs(samples['y'] - 24).max() < 0.5


@pytest.mark.parametrize('direction', [1.0, -1.0])
def test_kernel_matches_oracle_on_a_spinning_wheel(wheel, direction):
    events, rate = wheel
    if direction < 0:
        events = events.copy()
        events['y'] = 48 - events['y']     # the mirror image spins the other way
    params = HasteParams(window_size=96, sample_interval_us=500)
    _, oracle = assert_kernel_matches_oracle(events, (24, 24), params, parts=5)
    rotations = [move for move in oracle.moves if naive.MOTIONS[move][2]]
    # the wheel turns by 28.6 degrees: about 7 rotations of 4 degrees, all one way
    assert len(rotations) >= 5
    assert all(naive.MOTIONS[move][2] == direction for move in rotations)


@pytest.fixture(scope='module')
def wide_motion():
    """Events of the plane moving 5 x 4 px at 24 Hz."""
    motion = Motion(omega=150.0, a_x=5.0, b_x=0.0, a_y=0.0, b_y=4.0)
    return render_events(width=80, height=64, seconds=0.05, motion=motion, seed=4)[0]


@pytest.mark.parametrize('rotation', [0.0, 25.0])
def test_kernel_matches_oracle_while_window_events_trail_the_tracker(wide_motion, rotation):
    # with a 400-event window the tracker moves 3 px and more while events of its window stay,
    # so some leave the hypothesis table's reach (the range checks matter) and, turned by 25
    # degrees, the patch (the table's -1 entries matter)
    events = wide_motion
    params = HasteParams(window_size=400, rotation_deg=rotation, sample_interval_us=200)
    reach = params.patch_size // 2 - 1
    trailing = []

    def count_trailing(oracle):
        if oracle.template is not None:
            xs, ys = oracle.offsets()
            trailing.append(bool(((np.abs(xs) > reach) | (np.abs(ys) > reach)).any()))

    _, oracle = assert_kernel_matches_oracle(events, (40, 32), params, watch=count_trailing)
    assert len(oracle.moves) >= 20
    assert sum(trailing) > 1000
