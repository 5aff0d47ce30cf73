"""The paper's comparison and application tables, regenerated on simulated recordings.

* Scenes (logo, checkerboard, pattern): S-EV (static camera), V-EV (vibrating) and VibES (V-EV
  through :class:`~vibes_ros.core.pipeline.VibesPipeline`), every metric of
  :mod:`vibes_ros.core.metrics.evaluation` on each.
* Scene frequency (Section 5.1): a static camera watching an object circling at a target
  frequency, estimated by :func:`~vibes_ros.core.estimation.frequency.scene_frequency`,
  repeated with different seeds: mean, mean absolute error and three standard deviations.
* Relative depth (Section 5.2): the staggered two-plane scene with a vibrating camera; the
  pipeline's track amplitudes, averaged over the recording after initialisation, give
  ``Z_near / Z_far`` through :func:`~vibes_ros.core.estimation.depth.cluster_depth_ratio`.

:data:`PAPER` holds the paper's numbers to print beside ours. The paper's scenes are real
recordings (depth: Blender + v2e); ours come from :mod:`vibes_ros.core.simulation`, and NIQE is
scored on high-pass reconstructions instead of E2VID, so the comparison is of trends.
"""

import dataclasses
import math

import numpy as np

from vibes_ros.core.metrics.evaluation import METRIC_COLUMNS, MetricsConfig, StreamEvaluator

#: Methods compared per scene, in table order.
METHODS = ('S-EV', 'V-EV', 'VibES')

#: Simulated stand-ins for the paper's real scenes.
SCENES = ('logo', 'checkerboard', 'pattern')

#: Target scene frequencies of the paper's Table (Hz) and its higher frequencies (simulated).
PAPER_FREQUENCIES_HZ = (7.5, 10.0, 12.6, 15.2, 17.4, 20.0, 22.6)
HIGHER_FREQUENCIES_HZ = (30.0, 45.0, 60.0)

#: Ground-truth depth ratios Z_near / Z_far of the paper's staggered scenes.
DEPTH_RATIOS = (0.33, 0.5, 0.66)

#: The paper's values: (mean, std) per scene and method, frequency rows, depth predictions.
PAPER = {
    'entropy': {'logo': {'S-EV': (0.21, 0.09), 'VibES': (0.52, 0.01)},
                'checkerboard': {'S-EV': (0.29, 0.13), 'VibES': (0.59, 0.04)},
                'pattern': {'S-EV': (0.30, 0.12), 'VibES': (0.39, 0.08)}},
    'niqe': {'logo': {'S-EV': (8.6, 9.4), 'V-EV': (5.1, 0.3)},
             'checkerboard': {'S-EV': (8.2, 9.0), 'V-EV': (6.3, 0.2)},
             'pattern': {'S-EV': (9.4, 5.0), 'V-EV': (8.2, 0.6)}},
    'variance': {'logo': {'S-EV': (0.11, 0.08), 'V-EV': (2.34, 0.13), 'VibES': (3.86, 0.34)},
                 'checkerboard': {'S-EV': (0.16, 0.11), 'V-EV': (1.9, 0.15),
                                  'VibES': (3.16, 0.33)},
                 'pattern': {'S-EV': (0.22, 0.18), 'V-EV': (0.76, 0.16),
                             'VibES': (1.11, 0.25)}},
    'gradient': {'logo': {'S-EV': (0.18, 0.07), 'V-EV': (0.48, 0.03), 'VibES': (0.56, 0.02)},
                 'checkerboard': {'S-EV': (0.22, 0.11), 'V-EV': (0.57, 0.04),
                                  'VibES': (0.60, 0.04)},
                 'pattern': {'S-EV': (0.19, 0.09), 'V-EV': (0.30, 0.06),
                             'VibES': (0.30, 0.06)}},
    'components': {'logo': {'S-EV': (265.8, 221.4), 'VibES': (175.0, 52.5)},
                   'checkerboard': {'S-EV': (300.3, 232.9), 'VibES': (140.7, 40.2)},
                   'pattern': {'S-EV': (138.7, 102.3), 'VibES': (116.3, 35.1)}},
    'contour_length': {'logo': {'S-EV': (3.6, 3.1), 'VibES': (32.1, 10.8)},
                       'checkerboard': {'S-EV': (6.7, 5.3), 'VibES': (49.9, 17.3)},
                       'pattern': {'S-EV': (5.6, 4.2), 'VibES': (15.6, 4.2)}},
    'junctions': {'logo': {'S-EV': (136.5, 165.8), 'VibES': (979.3, 349.2)},
                  'checkerboard': {'S-EV': (193.2, 176.3), 'VibES': (691.3, 63.2)},
                  'pattern': {'S-EV': (226.9, 197.5), 'VibES': (304.4, 127.6)}},
    # target Hz -> (estimate Hz, mean absolute error Hz, 3 sigma Hz)
    'frequency': {7.5: (7.486, 0.0617, 0.202), 10.0: (10.074, 0.0754, 0.177),
                  12.6: (12.684, 0.0923, 0.234), 15.2: (15.255, 0.0764, 0.264),
                  17.4: (17.476, 0.0829, 0.225), 20.0: (20.100, 0.1000, 0.189),
                  22.6: (22.644, 0.0517, 0.147)},
    # true ratio -> (predicted mean, std)
    'depth': {0.33: (0.41, 0.01), 0.5: (0.59, 0.02), 0.66: (0.80, 0.03)},
}


@dataclasses.dataclass(frozen=True)
class PaperRun:
    """Size of the simulated recordings (the paper's sensor is 1280x720)."""

    seconds: float = 1.0
    width: int = 1280
    height: int = 720
    seed: int = 0
    repetitions: int = 10


def _simulator(run, **settings):
    from vibes_ros.core.simulation import SimulationConfig, Simulator
    return Simulator(SimulationConfig(seconds=run.seconds, width=run.width, height=run.height,
                                      **settings))


def compare_scene(scene, run, params, config=MetricsConfig(), progress=None):
    """Return ``{method: {metric: (mean, std)}}`` of S-EV, V-EV and VibES on ``scene``.

    ``progress`` (optional) is called once per simulated chunk.
    """
    from vibes_ros.core.checked_output import pipeline_output
    from vibes_ros.core.pipeline import VibesPipeline
    evaluators = {method: StreamEvaluator(run.width, run.height, config) for method in METHODS}
    for chunk in _simulator(run, scene=scene, recording='sev', seed=run.seed).chunks():
        evaluators['S-EV'].add(chunk)
        if progress:
            progress()
    with VibesPipeline(params, run.width, run.height, replay=True) as pipeline:
        stream = pipeline_output(pipeline, params)
        for chunk in _simulator(run, scene=scene, recording='vev', seed=run.seed).chunks():
            evaluators['V-EV'].add(chunk)
            for released in stream.process(chunk):
                evaluators['VibES'].add(released.events)
            if progress:
                progress()
        for released in stream.flush():
            evaluators['VibES'].add(released.events)
    return {method: evaluator.series().summary() for method, evaluator in evaluators.items()}


@dataclasses.dataclass(frozen=True)
class FrequencyRow:
    """Scene-frequency estimates of one target over the repetitions (NaN: none found)."""

    target_hz: float
    estimates_hz: tuple

    @property
    def found(self):
        """Return the finite estimates."""
        return np.array([value for value in self.estimates_hz if math.isfinite(value)])

    @property
    def mean_hz(self):
        """Return the mean estimate."""
        return float(self.found.mean()) if self.found.size else math.nan

    @property
    def mean_abs_error_hz(self):
        """Return the mean absolute error to the target."""
        return float(np.abs(self.found - self.target_hz).mean()) if self.found.size else math.nan

    @property
    def three_sigma_hz(self):
        """Return three standard deviations of the estimates."""
        return float(3 * self.found.std()) if self.found.size else math.nan


def frequency_row(target_hz, run, params, progress=None):
    """Estimate the frequency of an object circling at ``target_hz`` in ``run.repetitions``."""
    from vibes_ros.core.estimation.frequency import scene_frequency
    from vibes_ros.core.simulation import join_events
    estimates = []
    for repetition in range(run.repetitions):
        simulator = _simulator(run, scene='circle', recording='sev', seed=run.seed + repetition,
                               scene_frequency_hz=target_hz)
        events = join_events(list(simulator.chunks()))
        try:
            estimates.append(scene_frequency(events, run.width, run.height, params).frequency_hz)
        except ValueError:  # nothing to track or no peak: counted as not found
            estimates.append(math.nan)
        if progress:
            progress()
    return FrequencyRow(float(target_hz), tuple(estimates))


def depth_ratio_estimate(ratio, run, params, progress=None):
    """Return (mean, std) of the predicted Z_near / Z_far on the staggered scene over time.

    After every chunk once the pipeline tracks, the ratio of the two amplitude clusters of its
    tracks is taken; NaN when it never tracked two planes.
    """
    from vibes_ros.core.estimation.depth import cluster_depth_ratio
    from vibes_ros.core.pipeline import ACTIVE, VibesPipeline
    ratios = []
    with VibesPipeline(params, run.width, run.height, replay=True) as pipeline:
        for chunk in _simulator(run, scene='stagger', recording='vev', seed=run.seed,
                                depth_ratio=ratio).chunks():
            pipeline.process(chunk)
            tracks = pipeline.tracks
            if pipeline.state == ACTIVE and len(tracks) >= 2:
                # (A_x, 0, A_y, 0) rows: cluster_depth_ratio needs only the amplitudes
                rows = [(track.amplitude_px[0], 0.0, track.amplitude_px[1], 0.0)
                        for track in tracks]
                ratios.append(cluster_depth_ratio(rows))
            if progress:
                progress()
    if not ratios:
        return math.nan, math.nan
    return float(np.mean(ratios)), float(np.std(ratios))


def _cell(value, decimals):
    if value is None or not math.isfinite(value[0]):
        return '-'
    return f'{value[0]:.{decimals}f} ± {value[1]:.{decimals}f}'


def scene_tables(results):
    """Return Markdown tables of ``{scene: {method: summary}}``: ours beside the paper's."""
    lines = ['| Scene | Method | Metric | Ours | Paper |', '|---|---|---|---|---|']
    for scene, methods in results.items():
        for method, summary in methods.items():
            for name, (title, decimals) in METRIC_COLUMNS.items():
                paper = PAPER[name].get(scene, {}).get(method)
                lines.append(f'| {scene} | {method} | {title} | '
                             f'{_cell(summary[name], decimals)} | {_cell(paper, decimals)} |')
    return '\n'.join(lines)


def frequency_table(rows):
    """Return the Markdown scene-frequency table, ours beside the paper's."""
    lines = ['| Target (Hz) | Est. (Hz) | Avg. Abs. Error | 3σ | found | '
             'Paper Est. | Paper Error | Paper 3σ |', '|---|---|---|---|---|---|---|---|']
    for row in rows:
        paper = PAPER['frequency'].get(row.target_hz)
        paper_cells = (f'{paper[0]:.3f} | {paper[1]:.4f} | {paper[2]:.3f}' if paper
                       else '- | - | -')
        lines.append(f'| {row.target_hz:.1f} | {row.mean_hz:.3f} | {row.mean_abs_error_hz:.4f} '
                     f'| {row.three_sigma_hz:.3f} | {row.found.size}/{len(row.estimates_hz)} '
                     f'| {paper_cells} |')
    return '\n'.join(lines)


def depth_table(estimates):
    """Return the Markdown relative-depth table of ``{true ratio: (mean, std)}``."""
    lines = ['| True Z_near / Z_far | Ours | Paper |', '|---|---|---|']
    for ratio, estimate in estimates.items():
        lines.append(f'| {ratio:.2f} | {_cell(estimate, 2)} | '
                     f'{_cell(PAPER["depth"].get(ratio), 2)} |')
    return '\n'.join(lines)
