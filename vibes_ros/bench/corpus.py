"""A broad, seeded corpus of simulated vibrating-camera recordings for ``vibes bench accuracy``.

Every case draws, from one seed: a scene (every photograph scikit-image ships, band-limited
noise, or one of the simulator's procedural boards), a sensor size (320x240 to 1280x720), a
vibration of 15-150 Hz with 0.5-6 px per axis, second and third harmonics at 0-60 % of the
fundamental with their own phases, scene motion (none, or robot-arm moves with pauses), a
contrast threshold, and for a few cases a motor step to another frequency. The tests never use
these cases.

Simulating a case is the slow part, so each one is kept in a cache folder (default
``~/.cache/vibes_ros/corpus``): the vibrating recording's events and, per 10 ms window, the
count variance of the vibrating stream and of its oracle (the same events with the true
motion, harmonics included, removed). The cache key holds every drawn value and
:data:`CORPUS_VERSION`.
"""

import dataclasses
import hashlib
import json
import math
import os
import pathlib

import numpy as np

#: Bump when the simulator or the drawing changes what a case's events are.
CORPUS_VERSION = 1
#: Every picture bundled with scikit-image 0.26 that loads without a download.
PHOTOGRAPHS = ('astronaut', 'brick', 'camera', 'cat', 'cell', 'chelsea', 'checkerboard',
               'clock', 'coffee', 'coins', 'grass', 'gravel', 'horse', 'hubble_deep_field',
               'immunohistochemistry', 'logo', 'microaneurysms', 'moon', 'page', 'retina',
               'rocket', 'text')
#: Procedural scenes: band-limited noise of a feature size (px) or a named simulator scene.
PROCEDURAL = ('noise:4', 'noise:10', 'scene:logo', 'scene:checkerboard',
              'scene:pattern')
#: Sensor sizes and how often each is drawn.
RESOLUTIONS = ((320, 240), (346, 260), (640, 480), (1280, 720))
RESOLUTION_WEIGHTS = (0.35, 0.2, 0.3, 0.15)
#: Count windows of the sharpness metric (ns).
WINDOW_NS = 10_000_000
#: The largest image motion between two render samples (px): coarser than a demo's 0.2 px,
#: which keeps the 1280x720 cases affordable; crossing times are still interpolated.
MAX_MOTION_PX = 0.4


@dataclasses.dataclass(frozen=True)
class Case:
    """One drawn recording (see the module docstring)."""

    index: int
    source: str
    width: int
    height: int
    seconds: float
    frequency_hz: float
    amplitude_px: tuple
    phase_rad: tuple
    harmonics: tuple
    harmonic_phases: tuple
    scene_motion: str
    contrast: float
    seed: int
    step: tuple = None          # (t_s, hz): the motor steps to hz at t_s

    @property
    def label(self):
        """Return a short description for tables."""
        step = f' step->{self.step[1]:.1f}Hz@{self.step[0]:.1f}s' if self.step else ''
        return (f'{self.source} {self.width}x{self.height} {self.frequency_hz:.1f}Hz '
                f'A{self.amplitude_px[0]:.1f}/{self.amplitude_px[1]:.1f} '
                f'h{self.harmonics[0]:.2f}/{self.harmonics[1]:.2f} {self.scene_motion}{step}')

    def key(self):
        """Return the cache key of this case."""
        text = json.dumps([CORPUS_VERSION, dataclasses.asdict(self)], sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:20]


def draw_cases(count=64, steps=8, seed=2026):
    """Return ``count`` cases drawn from ``seed``; the last ``steps`` have a frequency step.

    Photographs and procedural scenes alternate so that every photograph appears.
    """
    rng = np.random.default_rng(seed)
    sources = list(PHOTOGRAPHS) + list(PROCEDURAL)
    order = [sources[i % len(sources)] for i in range(count)]
    cases = []
    for index, source in enumerate(order):
        width, height = RESOLUTIONS[rng.choice(len(RESOLUTIONS), p=RESOLUTION_WEIGHTS)]
        frequency = float(math.exp(rng.uniform(math.log(15.0), math.log(150.0))))
        amplitude = tuple(float(v) for v in rng.uniform(0.5, 6.0, 2))
        stepped = index >= count - steps
        step = None
        if stepped:
            factor = rng.choice([rng.uniform(0.7, 0.9), rng.uniform(1.15, 1.4)])
            step = (1.0, float(min(frequency * factor, 150.0)))
        cases.append(Case(
            index=index, source=source, width=int(width), height=int(height),
            seconds=2.0 if stepped else 1.2, frequency_hz=frequency, amplitude_px=amplitude,
            phase_rad=tuple(float(v) for v in rng.uniform(-math.pi, math.pi, 2)),
            harmonics=tuple(float(v) for v in rng.uniform(0.0, 0.6, 2)),
            harmonic_phases=tuple(float(v) for v in rng.uniform(-math.pi, math.pi, 2)),
            scene_motion=str(rng.choice(['static', 'robot'])),
            contrast=float(rng.uniform(0.2, 0.35)), seed=int(rng.integers(1 << 30)), step=step))
    return cases


def _scene(case, camera, rng):
    """Return the Scene (or simulator scene name) of ``case``."""
    from vibes_ros.core.simulation.scenes import image_scene, load_image, noise_image

    kind, _, value = case.source.partition(':')
    if kind == 'scene':
        return value
    if kind == 'noise':
        # one noise sample per image pixel of the plane (the view and its margin)
        margin = camera.width // 2
        image = noise_image(camera.height + margin, camera.width + margin, rng, float(value))
    else:
        image = load_image(f'skimage:{case.source}')
    return image_scene(image, camera, rng, case.seconds, scene_motion=case.scene_motion,
                       name=case.source)


def config_of(case, threads=2):
    """Return the SimulationConfig of ``case``."""
    from vibes_ros.core.simulation import CameraModel, SensorConfig, SimulationConfig

    camera = CameraModel.for_resolution(case.width, case.height)
    scene = _scene(case, camera, np.random.default_rng(case.seed))
    named = isinstance(scene, str)
    return SimulationConfig(
        scene=scene, scene_motion=case.scene_motion if named else None, recording='vev',
        seconds=case.seconds, width=case.width, height=case.height, seed=case.seed,
        frequency_hz=case.frequency_hz, amplitude_px=case.amplitude_px,
        phase_rad=None if case.step else case.phase_rad, harmonics=case.harmonics,
        harmonic_phases=case.harmonic_phases, frequency_step=case.step,
        sensor=SensorConfig(contrast_on=case.contrast, contrast_off=case.contrast),
        max_motion_px=MAX_MOTION_PX, threads=threads)


def window_variances(events, width, height, count, window_ns=WINDOW_NS):
    """Return the count variance of ``events`` in each of ``count`` windows from t = 0."""
    from vibes_ros.core.metrics.accumulation import accumulate_counts

    edges = np.searchsorted(events['t'], np.arange(count + 1, dtype=np.int64) * window_ns)
    frame = np.zeros((height, width), np.int32)
    out = np.zeros(count)
    for k in range(count):
        frame[:] = 0
        accumulate_counts(events[edges[k]:edges[k + 1]], width, height, frame)
        out[k] = frame.var()
    return out


@dataclasses.dataclass
class SimulatedCase:
    """A case's recording: events, ground truth, per-window variances of V-EV and oracle."""

    case: Case
    events: np.ndarray
    truth: object
    vev_variance: np.ndarray
    oracle_variance: np.ndarray


def default_cache():
    """Return the default cache folder of simulated cases."""
    base = os.environ.get('XDG_CACHE_HOME') or pathlib.Path.home() / '.cache'
    return pathlib.Path(base) / 'vibes_ros' / 'corpus'


def simulate_case(case, cache=None, threads=2):
    """Return the SimulatedCase of ``case``, from ``cache`` (a folder) when it holds it."""
    from vibes_ros.core.simulation import simulate_with_oracle
    from vibes_ros.core.simulation.truth import GroundTruth

    count = int(round(case.seconds * 1e9)) // WINDOW_NS
    folder = None if cache is None else pathlib.Path(cache) / case.key()
    if folder is not None and (folder / 'done').is_file():
        arrays = np.load(folder / 'variances.npz')
        truth = GroundTruth.from_json((folder / 'truth.json').read_text())
        return SimulatedCase(case, np.load(folder / 'events.npy'), truth, arrays['vev'],
                             arrays['oracle'])
    recording, oracle = simulate_with_oracle(config_of(case, threads))
    result = SimulatedCase(
        case, recording.events, recording.ground_truth,
        window_variances(recording.events, case.width, case.height, count),
        window_variances(oracle, case.width, case.height, count))
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
        np.save(folder / 'events.npy', result.events)
        np.savez(folder / 'variances.npz', vev=result.vev_variance,
                 oracle=result.oracle_variance)
        (folder / 'truth.json').write_text(result.truth.to_json())
        (folder / 'case.json').write_text(json.dumps(dataclasses.asdict(case)))
        (folder / 'done').write_text('')
    return result
