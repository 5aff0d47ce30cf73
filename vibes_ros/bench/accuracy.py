"""``vibes bench accuracy``: estimation errors against simulator ground truth.

A grid of simulated scenes that the tests do not use (other seeds, scenes, frequencies 20-80 Hz,
amplitudes 0.5-5 px on both axes, scene motion with static pauses). For each scene the pipeline
runs over the V-EV recording in 1 ms packets; reported at the end of the run:

- frequency error (Hz), amplitude error per axis (px) and phase error per axis (rad) of the
  global plane estimate against the reference plane's truth;
- variance of 10 ms event-count images of the compensated stream over that of the oracle
  stream (the true motion removed), and the same ratio for the uncompensated V-EV, over the
  time the pipeline was compensating;
- for two staggered planes (depth ratios 0.33 / 0.5 / 0.66), with two trackers seeded on each
  plane as in the paper (the best-textured spots of each plane's part of the image), the
  depth ratio from the mean amplitudes and its error.
"""

import dataclasses
import json
import math
import sys

from vibes_ros.core.estimation.depth import depth_ratio

HELP = 'estimation accuracy on simulated scenes the tests do not use (errors vs ground truth)'

#: (scene, scene motion, frequency Hz, amplitude x/y px, phase x/y rad, seed)
SCENES = (
    ('logo', 'robot', 25.0, (3.0, 1.0), (0.2, 1.9), 101),
    ('pattern', 'robot_fast', 47.0, (1.5, 2.5), (2.5, -0.7), 102),
    ('checkerboard', 'robot', 63.0, (0.8, 0.6), (-1.2, 0.4), 103),
    ('logo', 'static', 78.0, (2.0, 2.0), (1.0, 2.6), 104),
    ('pattern', 'robot', 35.0, (5.0, 4.0), (0.0, 1.5), 105),
    ('checkerboard', 'robot', 52.0, (0.5, 1.2), (2.0, -2.0), 106),
)
DEPTH_RATIOS = (0.33, 0.5, 0.66)
FLOORS = {'frequency_hz': 0.02, 'amplitude_px': 0.1, 'phase_rad': 0.05, 'variance_ratio': 0.95,
          'depth_ratio': 0.03}


def configure(parser):
    """Add the benchmark's options."""
    parser.add_argument('--resolution', default='320x240', help='sensor WxH')
    parser.add_argument('--seconds', type=float, default=1.5, help='length of each recording')
    parser.add_argument('--threads', type=int, default=2, help='simulator threads')
    parser.add_argument('--scenes', type=int, default=len(SCENES), help='how many grid scenes')
    parser.add_argument('--no-depth', action='store_true', help='skip the depth scenes')
    parser.add_argument('--params', default=None, help='ROS parameter file')
    parser.add_argument('--json', action='store_true', help='print the rows as JSON')


def _packets(events, step_ns=1_000_000):
    import numpy as np
    edges = np.searchsorted(events['t'], np.arange(0, int(events['t'][-1]) + step_ns, step_ns))
    return [events[a:b] for a, b in zip(edges[:-1], edges[1:]) if b > a]


def _variance(events, width, height, t0, t1):
    from vibes_ros.core.metrics.accumulation import count_frames
    from vibes_ros.core.metrics.frame_metrics import count_variance
    chosen = events[(events['t'] >= t0) & (events['t'] < t1)]
    _, frames = count_frames(chosen, width, height, 10_000_000, t_start_ns=t0)
    return float(sum(count_variance(frame) for frame in frames) / max(len(frames), 1))


def _wrap(angle):
    return abs(math.remainder(angle, 2.0 * math.pi))


def run_scene(params, width, height, seconds, threads, scene, motion, frequency, amplitude,
              phase, seed):
    """Return the error row of one grid scene."""
    import numpy as np

    from vibes_ros.core.pipeline import ACTIVE, VibesPipeline
    from vibes_ros.core.simulation import SimulationConfig, simulate
    config = SimulationConfig(scene=scene, scene_motion=motion, recording='vev', seconds=seconds,
                              width=width, height=height, seed=seed, frequency_hz=frequency,
                              amplitude_px=amplitude, phase_rad=phase, threads=threads)
    vev = simulate(config)
    oracle = simulate(dataclasses.replace(config, recording='oracle'))
    truth = vev.ground_truth
    compensated = []
    with VibesPipeline(params, width, height) as pipeline:
        for packet in _packets(vev.events):
            out, _ = pipeline.process(packet)
            if pipeline.state == ACTIVE:
                compensated.append(out)
        estimate = pipeline.estimate
    row = {'scene': scene, 'motion': motion, 'frequency_hz': frequency,
           'amplitude_px': list(amplitude), 'seed': seed}
    if estimate is None or not compensated:
        row['error'] = 'never initialised'
        return row
    plane = truth.planes[truth.reference_plane]
    # truth d = A cos(w t + phi) = A sin(w (t - t_ns) + w t_ns + phi + pi/2)
    true_phase = [truth.omega_rad_s * estimate.t_ns * 1e-9 + p + math.pi / 2
                  for p in truth.phase_rad]
    start = int(compensated[0]['t'][0])
    stop = int(vev.events['t'][-1])
    comp = np.concatenate(compensated)
    oracle_variance = _variance(oracle.events, width, height, start, stop)
    row.update({
        'frequency_error_hz': abs(estimate.frequency_hz - truth.frequency_hz),
        'amplitude_error_px': [abs(e - t) for e, t in zip(estimate.amplitude_px,
                                                          plane.amplitude_px)],
        'phase_error_rad': [_wrap(e - t) for e, t in zip(estimate.phase_rad, true_phase)],
        'variance_ratio': _variance(comp, width, height, start, stop) / oracle_variance,
        'vev_variance_ratio': _variance(vev.events, width, height, start, stop)
        / oracle_variance,
        'tracking_from_s': start * 1e-9,
    })
    return row


def run_depth(params, width, height, seconds, threads, ratio, seed):
    """Return the depth-ratio row of one stagger scene (two trackers per plane, as the paper)."""
    import numpy as np

    from vibes_ros.core.pipeline import VibesPipeline
    from vibes_ros.core.simulation import SimulationConfig, simulate
    from vibes_ros.core.tracking.seeding import choose_seeds, count_image
    config = SimulationConfig(scene='stagger', recording='vev', seconds=seconds, width=width,
                              height=height, seed=seed, depth_ratio=ratio, frequency_hz=41.0,
                              amplitude_px=(3.0, 2.0), threads=threads)
    vev = simulate(config)
    # the near plane covers x in [0.06, 0.48] of the width, the far plane the rest: the two
    # best-textured seeds inside each region
    image = count_image(vev.events[:params.seeding.seed_events], width, height)
    seeds = []
    for x0, x1 in ((0.08, 0.46), (0.52, 0.98)):
        left, right = int(x0 * width), int(x1 * width)
        found = choose_seeds(image[:, left:right], 2, params.haste.patch_size,
                             params.seeding.min_separation, params.seeding.border,
                             params.seeding.min_score)
        seeds += [(x + left, y) for x, y in found]
        if len(found) < 2:
            return {'scene': 'stagger', 'true_ratio': ratio, 'seed': seed,
                    'error': 'fewer than two textured seeds on a plane'}
    seeds = tuple(seeds)
    params = dataclasses.replace(params, seeding=dataclasses.replace(params.seeding, seeds=seeds))
    with VibesPipeline(params, width, height) as pipeline:
        for packet in _packets(vev.events):
            pipeline.process(packet)
        tracks = {track.id: math.hypot(*track.amplitude_px) for track in pipeline.tracks}
    row = {'scene': 'stagger', 'true_ratio': ratio, 'seed': seed, 'tracks': len(tracks)}
    near_amplitudes = [tracks[k] for k in (0, 1) if k in tracks]
    far_amplitudes = [tracks[k] for k in (2, 3) if k in tracks]
    if not near_amplitudes or not far_amplitudes:
        row['error'] = 'a plane lost both of its tracks'
        return row
    planes = vev.ground_truth.planes
    true_ratio = planes[0].depth_m / planes[1].depth_m
    estimate = depth_ratio(float(np.mean(near_amplitudes)), float(np.mean(far_amplitudes)))
    row.update({'true_ratio': true_ratio, 'depth_ratio': estimate,
                'depth_ratio_error': abs(estimate - true_ratio)})
    return row


def run(args):
    """Run the grid and print one line per scene and the worst errors beside the floors."""
    from tqdm import tqdm

    from vibes_ros.core.params import default_config_path, load_params
    width, height = (int(v) for v in args.resolution.split('x'))
    params = load_params(args.params or default_config_path())
    params = dataclasses.replace(params, init=dataclasses.replace(params.init, background=False))
    jobs = [('scene', spec) for spec in SCENES[:args.scenes]]
    if not args.no_depth:
        jobs += [('depth', (ratio, 200 + index)) for index, ratio in enumerate(DEPTH_RATIOS)]
    rows = []
    for kind, spec in tqdm(jobs, file=sys.stderr, desc='accuracy', unit='scene'):
        if kind == 'scene':
            rows.append(run_scene(params, width, height, args.seconds, args.threads, *spec))
        else:
            rows.append(run_depth(params, width, height, args.seconds, args.threads, *spec))
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    print(f'accuracy at {width}x{height}, {args.seconds:g} s per recording '
          '(errors at the end of each run):')
    for row in rows:
        if 'error' in row:
            print(f'  {row["scene"]:<12} FAILED: {row["error"]}')
        elif row['scene'] == 'stagger':
            print(f'  stagger      depth ratio {row["depth_ratio"]:.3f} vs {row["true_ratio"]:.3f}'
                  f' (error {row["depth_ratio_error"]:.3f}, {row["tracks"]} tracks)')
        else:
            print(f'  {row["scene"]:<12} {row["motion"]:<10} {row["frequency_hz"]:5.1f} Hz '
                  f'A {row["amplitude_px"]}: df {row["frequency_error_hz"]:.4f} Hz, '
                  f'dA {row["amplitude_error_px"][0]:.3f}/{row["amplitude_error_px"][1]:.3f} px, '
                  f'dphi {row["phase_error_rad"][0]:.3f}/{row["phase_error_rad"][1]:.3f} rad, '
                  f'var/oracle {row["variance_ratio"]:.3f} (V-EV {row["vev_variance_ratio"]:.3f})')
    scenes = [row for row in rows if 'error' not in row and row['scene'] != 'stagger']
    depths = [row for row in rows if 'error' not in row and row['scene'] == 'stagger']
    worst = {}
    if scenes:
        worst['frequency_hz'] = max(row['frequency_error_hz'] for row in scenes)
        worst['amplitude_px'] = max(max(row['amplitude_error_px']) for row in scenes)
        worst['phase_rad'] = max(max(row['phase_error_rad']) for row in scenes)
        worst['variance_ratio'] = min(row['variance_ratio'] for row in scenes)
    if depths:
        worst['depth_ratio'] = max(row['depth_ratio_error'] for row in depths)
    print('worst over the grid (floor):')
    for key, value in worst.items():
        print(f'  {key:<16} {value:.4f}   ({"<" if key != "variance_ratio" else ">="} '
              f'{FLOORS[key]})')
    failed = len(rows) - len(scenes) - len(depths)
    if failed:
        print(f'  {failed} scene(s) failed to initialise')
    return 0
