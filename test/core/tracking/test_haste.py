"""HASTE kernel against its from-scratch Python twin, and tracking of known motion."""

import math

import numpy as np
import pytest
from naive import estimation as naive
from naive.scenes import Motion, render_events

from vibes_ros.core.events import empty_events, make_events
from vibes_ros.core.params import HasteParams
from vibes_ros.core.tracking.haste import (COLLECTING, FREE, HYPOTHESES, TRACKING, HasteTrackers,
                                           hypothesis_lut)
from vibes_ros.core.tracking.seeding import choose_seeds, count_image


@pytest.fixture(scope='module')
def scene():
    motion = Motion(omega=250.0, a_x=1.5, b_x=0.5, a_y=-0.5, b_y=1.2)
    events, _ = render_events(width=80, height=64, seconds=0.12, motion=motion, seed=4)
    return events, motion


def run_oracle(events, seed, params):
    lut = hypothesis_lut(params.patch_size, params.rotation_deg)
    oracle = naive.HasteOracle(seed[0], seed[1], lut, HYPOTHESES, params.patch_size,
                               params.window_size, math.radians(params.rotation_deg),
                               params.template_update, params.hysteresis,
                               params.sample_interval_us * 1000)
    for event in events:
        oracle.feed(event['x'], event['y'], event['t'])
    return oracle


@pytest.mark.parametrize('rotation', [0.0, 4.0])
def test_kernel_matches_from_scratch_oracle(scene, rotation):
    events = scene[0][:6000]
    params = HasteParams(window_size=64, rotation_deg=rotation, sample_interval_us=200)
    seed = (40, 32)
    trackers = HasteTrackers(1, params)
    trackers.seed(0, *seed)
    samples = np.concatenate([trackers.process(part) for part in np.array_split(events, 7)])
    oracle = run_oracle(events, seed, params)
    assert len(samples) == len(oracle.samples) > 5
    want = np.array(oracle.samples)
    np.testing.assert_array_equal(samples['t'], want[:, 0].astype(np.int64))
    np.testing.assert_allclose(samples['x'], want[:, 1], atol=1e-9)
    np.testing.assert_allclose(samples['y'], want[:, 2], atol=1e-9)
    assert (trackers.cx[0], trackers.cy[0]) == (oracle.cx, oracle.cy)
    np.testing.assert_allclose(trackers.template[0], oracle.template, atol=1e-12)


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
        # the centroid minus the true displacement stays at the rest position
        assert np.std(chosen['x'] - dx) < 0.5 and np.std(chosen['y'] - dy) < 0.5
        assert np.std(chosen['x']) > 0.8


def test_samples_are_rate_limited_and_stamped_inside_the_window(scene):
    events = scene[0]
    trackers = HasteTrackers(1, HasteParams(sample_interval_us=1000))
    trackers.seed(0, 40, 32)
    samples = trackers.process(events)
    assert len(samples) <= (events['t'][-1] - events['t'][0]) / 1e6 + 1
    assert (samples['t'] <= events['t'][-1]).all() and (samples['t'] >= events['t'][0]).all()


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


def test_lut_null_hypothesis_is_the_identity_inside_the_patch():
    lut = hypothesis_lut(7, 4.0)
    radius = 7 // 2 - 1
    assert lut[0, radius, radius] == 3 * 7 + 3
    assert lut[1, radius, radius + 1] == 3 * 7 + 3     # +x motion: the point came from x - 1
    assert (lut[:9] >= 0).all()                # translations never leave the template
