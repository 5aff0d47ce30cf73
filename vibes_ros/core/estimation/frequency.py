"""Scene-frequency estimation: a static camera watching an object that vibrates.

The initialisation stack of the pipeline (HASTE trackers, NUFFT peak refined below the bin,
least squares) applied to the object's own motion (paper, Section 5.1).
"""

import dataclasses
import math

from vibes_ros.core.estimation.nufft_init import initialise
from vibes_ros.core.tracking.haste import HasteTrackers
from vibes_ros.core.tracking.seeding import choose_seeds, count_image


@dataclasses.dataclass(frozen=True)
class SceneFrequency:
    """Frequency found in a recording, with the tracks and the NUFFT result it came from."""

    frequency_hz: float
    omega: float
    peak_ratio: float
    seeds: tuple
    init: object


def scene_frequency(events, width, height, params):
    """Return the SceneFrequency of time-ordered ``events`` (VibesParams ``params``).

    Seeds come from ``params.seeding.seeds`` or from the first ``seed_events`` events; the
    whole recording after seeding goes into one NUFFT (``init.window_s`` is not a limit here).
    """
    seeding = params.seeding
    if seeding.seeds:
        seeds = [tuple(seed) for seed in seeding.seeds]
    else:
        image = count_image(events[:seeding.seed_events], width, height)
        seeds = choose_seeds(image, seeding.num_trackers, params.haste.patch_size,
                             seeding.min_separation, seeding.border, seeding.min_score)
    if not seeds:
        raise ValueError('no textured region to track in these events')
    trackers = HasteTrackers(len(seeds), params.haste, width, height)
    for k, (x, y) in enumerate(seeds):
        trackers.seed(k, x, y, int(events['t'][0]))
    samples = trackers.process(events)
    result = initialise(samples, params.init)
    return SceneFrequency(result.omega / (2.0 * math.pi), result.omega,
                          result.peak_ratio, tuple(seeds), result)
