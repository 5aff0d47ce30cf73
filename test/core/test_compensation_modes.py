"""The amplitude modes end to end: two planes at two depths through the streaming pipeline.

The near plane (a checkerboard on the left) moves twice as far as the far one behind it. Four
trackers on the near plane, two on the far one: the global plane is the near one's, so only the
per-track modes (``nearest``, ``interpolated``) can sharpen the far plane.
"""

import dataclasses

import numpy as np
import pytest

from vibes_ros.core.compensation import compensate, global_grid
from vibes_ros.core.metrics import count_frames, count_variance
from vibes_ros.core.params import (CompensationParams, HasteParams, InitParams, SeedingParams,
                                   VibesParams)
from vibes_ros.core.pipeline import ACTIVE, VibesPipeline

WIDTH, HEIGHT = 160, 120
NEAR_SEEDS = ((30, 40), (40, 80), (60, 60), (55, 30))
FAR_SEEDS = ((138, 55), (112, 75))
#: Inside the near plane (x 10-77, y 18-102) and well inside the far plane's free part.
NEAR_REGION = (16, 70, 24, 96)
FAR_REGION = (90, 150, 10, 110)
PARAMS = VibesParams(
    haste=HasteParams(rotation_deg=0.0),
    seeding=SeedingParams(seeds=NEAR_SEEDS + FAR_SEEDS),
    init=InitParams(min_samples=50, background=False, window_s=0.2, recheck_s=0.2,
                    omega_min=40.0))


@pytest.fixture(scope='module')
def recording():
    from vibes_ros.core.simulation import SimulationConfig, simulate
    return simulate(SimulationConfig(
        scene='stagger', recording='vev', seconds=0.4, width=WIDTH, height=HEIGHT, seed=3,
        depth_ratio=0.5, frequency_hz=45.0, amplitude_px=(1.5, 1.0)))


def run(events, mode):
    """Return (compensated events of the second half, the pipeline's tracks) for ``mode``."""
    params = dataclasses.replace(PARAMS, compensation=CompensationParams(amplitude_mode=mode))
    half = int(events['t'][-1]) // 2
    kept = []
    with VibesPipeline(params, WIDTH, HEIGHT) as pipeline:
        edges = np.searchsorted(events['t'], np.arange(0, int(events['t'][-1]) + 10**6, 10**6))
        for start, end in zip(edges[:-1], edges[1:]):
            out, _ = pipeline.process(events[start:end])
            if len(out) and out['t'][0] >= half:
                assert pipeline.state == ACTIVE
                kept.append(out.copy())
        return np.concatenate(kept), pipeline.tracks


def sharpness(events, region):
    """Return the mean count variance of 10 ms frames inside ``region`` (x0, x1, y0, y1)."""
    x0, x1, y0, y1 = region
    _, frames = count_frames(events, WIDTH, HEIGHT, 10_000_000)
    return float(np.mean([count_variance(frame[y0:y1, x0:x1]) for frame in frames]))


@pytest.fixture(scope='module')
def outcomes(recording):
    return {mode: run(recording.events, mode) for mode in ('global', 'nearest', 'interpolated')}


def oracle_sharpness(recording, plane, region):
    """Return the sharpness in ``region`` of the events moved back by ``plane``'s true motion."""
    truth = recording.ground_truth
    events = recording.events[recording.events['t'] >= int(recording.events['t'][-1]) // 2]
    # truth: d = A cos(w t + phi) = -A sin(phi) sin(w t) + A cos(phi) cos(w t)
    (a_x, b_x), (a_y, b_y) = ((-amplitude * np.sin(phase), amplitude * np.cos(phase))
                              for amplitude, phase in zip(plane.amplitude_px, truth.phase_rad))
    compensated, _ = compensate(events, 0, 0.0, truth.omega_rad_s,
                                global_grid(a_x, b_x, a_y, b_y), WIDTH, HEIGHT)
    return sharpness(compensated, region)


def test_tracks_carry_the_amplitude_of_their_own_plane(recording, outcomes):
    near, far = recording.ground_truth.planes
    assert near.amplitude_px == pytest.approx((3.0, 2.0)) and far.amplitude_px == (1.5, 1.0)
    for mode, (_, tracks) in outcomes.items():
        assert len(tracks) == 6
        for track in tracks:
            plane = near if track.x < 80 else far
            assert track.amplitude_px == pytest.approx(plane.amplitude_px, abs=0.25), mode


def test_per_track_modes_sharpen_the_far_plane_the_global_plane_misses(recording, outcomes):
    far_plane = recording.ground_truth.planes[1]
    best = oracle_sharpness(recording, far_plane, FAR_REGION)
    far = {mode: sharpness(events, FAR_REGION) for mode, (events, _) in outcomes.items()}
    near = {mode: sharpness(events, NEAR_REGION) for mode, (events, _) in outcomes.items()}
    # the global plane moves the far plane by the near plane's amplitude: no sharper than
    # leaving it; each track's own amplitude comes close to the true motion's sharpness
    assert far['global'] < 0.85 * best
    assert far['nearest'] > 0.95 * best and far['interpolated'] > 0.95 * best
    assert far['nearest'] > 1.25 * far['global'] and far['interpolated'] > 1.25 * far['global']
    # and the near plane stays as sharp as the global plane (its own) makes it
    assert near['nearest'] > 0.98 * near['global'] and near['interpolated'] > 0.98 * near['global']
