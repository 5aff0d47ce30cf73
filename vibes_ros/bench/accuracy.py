"""``vibes bench accuracy``: estimation errors against ground truth on a broad seeded corpus.

The corpus (bench/corpus.py) draws cases the tests never use: every photograph scikit-image
ships and procedural textures, 320x240 to 1280x720, 15-150 Hz, 0.5-6 px per axis, second and
third harmonics at 0-60 % of the fundamental, with and without scene motion, and motor steps to
another frequency. For each case the pipeline runs over the vibrating recording in 1 ms packets
(the NUFFT in the calling thread, so runs repeat exactly) and is judged on:

- frequency error (Hz) at the end of the recording (after a step: against the new speed);
- fundamental amplitude error per axis (px) on the reference plane, and the amplitude error of
  each harmonic order the model holds (px);
- sharpness: the mean 10 ms count variance of the output stream (compensated while tracking,
  passed through otherwise) over that of the oracle stream (the true motion, harmonics
  included, removed), from when the pipeline first compensated to the end (over the whole
  recording where it never did);
- after a motor step: the same ratio from 0.3 s after the step, and the lowest ratio of output
  to raw vibrating stream of any window in between; each step case runs twice, the second time
  told of the step at its time, as the motor node tells the tracker of a new command.

Printed per metric: median, 90th percentile, worst and the number of failures against the
floors; ``--figure PNG`` plots the errors against amplitude and frequency. The two staggered-
plane depth scenes of the earlier benchmark run too (``--no-depth`` skips them).
"""

import dataclasses
import json
import math

import numpy as np

HELP = ('estimation accuracy on a broad seeded corpus of simulated scenes the tests do not use '
        '(errors vs ground truth, with distributions and failures)')

DEPTH_RATIOS = (0.33, 0.5, 0.66)
#: Floors of the estimation issue: (metric, how a case passes, share of cases that must pass).
FREQUENCY_FLOOR_HZ = 0.02
AMPLITUDE_FLOOR = (0.1, 0.05)        # px, relative: max of the two
HARMONIC_FLOOR = (0.1, 0.15)
VARIANCE_FLOOR = 0.95
STEP_SETTLE_S = 0.3


def configure(parser):
    """Add the benchmark's options."""
    parser.add_argument('--cases', type=int, default=64, help='corpus size (default 64)')
    parser.add_argument('--steps', type=int, default=8,
                        help='how many of the cases have a motor step (default 8)')
    parser.add_argument('--seed', type=int, default=2026, help='corpus seed (default 2026)')
    parser.add_argument('--only', type=int, nargs='+', default=None, metavar='INDEX',
                        help='run these case indices only')
    parser.add_argument('--cache', default=None,
                        help='folder of simulated cases (default ~/.cache/vibes_ros/corpus)')
    parser.add_argument('--threads', type=int, default=2, help='simulator threads')
    parser.add_argument('--no-depth', action='store_true', help='skip the depth scenes')
    parser.add_argument('--params', default=None, help='ROS parameter file')
    parser.add_argument('--figure', default=None, metavar='PNG',
                        help='write the errors against amplitude and frequency as a PNG')
    parser.add_argument('--delays', default=None, metavar='S,S,...',
                        help='run the corpus again at each of these init.replay_delay_s (s) '
                             'and print every metric\'s failures at each: how far a change '
                             'of schedule alone moves them')
    parser.add_argument('--json', action='store_true', help='print the rows as JSON')


class WindowVariance:
    """Count variance of a stream in consecutive windows from t = 0, fed packet by packet."""

    def __init__(self, width, height, count, window_ns):
        """Hold one count frame; ``count`` windows of ``window_ns``."""
        self.frame = np.zeros((height, width), np.int32)
        self.values = np.zeros(count)
        self.window_ns = window_ns
        self.current = 0

    def add(self, events):
        """Add a time-ordered packet."""
        from vibes_ros.core.metrics.accumulation import accumulate_counts
        while len(events):
            window = int(events['t'][0]) // self.window_ns
            if window >= len(self.values):
                return
            self._close_until(window)
            end = np.searchsorted(events['t'], (window + 1) * self.window_ns)
            accumulate_counts(events[:end], self.frame.shape[1], self.frame.shape[0],
                              self.frame)
            events = events[end:]

    def _close_until(self, window):
        while self.current < window:
            self.values[self.current] = self.frame.var()
            self.frame[:] = 0
            self.current += 1

    def finish(self):
        """Return the variance of every window."""
        self._close_until(len(self.values))
        return self.values


def _packets(events, step_ns=1_000_000):
    edges = np.searchsorted(events['t'], np.arange(0, int(events['t'][-1]) + step_ns, step_ns))
    return [events[a:b] for a, b in zip(edges[:-1], edges[1:]) if b > a]


def _wrap(angle):
    return abs(math.remainder(angle, 2.0 * math.pi))


def true_plane(truth, orders):
    """Return the (K, 4) coefficients of the truth in the filter's form at theta = w t.

    d = A cos(w t + phi) + r_k A cos(k (w t + phi) + psi_k); A cos(x) = A sin(x + pi / 2).
    """
    plane = truth.planes[truth.reference_plane]
    out = np.zeros((orders, 4))
    for k in range(1, orders + 1):
        ratio = 1.0 if k == 1 else (truth.harmonics[k - 2] if k - 2 < len(truth.harmonics)
                                    else 0.0)
        offset = (0.0 if k == 1 or k - 2 >= len(truth.harmonic_phase_rad)
                  else truth.harmonic_phase_rad[k - 2])
        for axis in range(2):
            amplitude = ratio * plane.amplitude_px[axis]
            angle = k * truth.phase_rad[axis] + offset + math.pi / 2
            out[k - 1, 2 * axis] = amplitude * math.cos(angle)       # sin(k w t) coefficient
            out[k - 1, 2 * axis + 1] = amplitude * math.sin(angle)   # cos(k w t) coefficient
    return out


def evaluate_case(simulated, params, motor_hint=False):
    """Return the error row of one simulated corpus case.

    With ``motor_hint`` the pipeline is told of the case's frequency step when it happens.
    """
    from vibes_ros.bench.corpus import WINDOW_NS
    from vibes_ros.core.checked_output import pipeline_output
    from vibes_ros.core.estimation import harmonics
    from vibes_ros.core.pipeline import VibesPipeline

    case, truth = simulated.case, simulated.truth
    count = len(simulated.oracle_variance)
    output = WindowVariance(case.width, case.height, count, WINDOW_NS)
    first_active = None
    hint_ns = int(round(case.step[0] * 1e9)) if motor_hint and case.step else None
    with VibesPipeline(params, case.width, case.height, replay=True) as pipeline:
        stream = pipeline_output(pipeline, params)
        for packet in _packets(simulated.events):
            if hint_ns is not None and int(packet['t'][0]) >= hint_ns:
                pipeline.frequency_changed(hint_ns)
                hint_ns = None
            for released in stream.process(packet):
                output.add(released.events)
            if pipeline.compensating and first_active is None:
                first_active = int(packet['t'][0])
        for released in stream.flush():
            output.add(released.events)
        estimate = pipeline.recording_estimate
        totals = pipeline.totals
    row = {'index': case.index, 'case': case.label, 'source': case.source,
           'resolution': f'{case.width}x{case.height}', 'frequency_hz': case.frequency_hz,
           'amplitude_px': list(case.amplitude_px), 'harmonics': list(case.harmonics),
           'scene_motion': case.scene_motion, 'step': list(case.step) if case.step else None,
           'events': int(len(simulated.events)), 'divergences': totals.divergences,
           'tracks_rejected': totals.tracks_rejected}
    variance = output.finish()
    if estimate is None or first_active is None:
        # the output is the vibrating stream passed through: judged as it is, from t = 0
        row['error'] = 'never compensated'
        row['variance_ratio'] = float(variance.mean() / simulated.oracle_variance.mean())
        return row
    start = first_active // WINDOW_NS + 1
    oracle = simulated.oracle_variance
    row['variance_ratio'] = float(variance[start:].mean() / oracle[start:].mean())
    row['vev_variance_ratio'] = float(simulated.vev_variance[start:].mean()
                                      / oracle[start:].mean())
    row['tracking_from_s'] = first_active * 1e-9
    row['state'] = estimate.state
    true_omega = float(truth.sample_omega_rad_s[-1]) if case.step else truth.omega_rad_s
    row['true_frequency_hz'] = true_omega / (2 * math.pi)
    row['estimated_frequency_hz'] = estimate.frequency_hz
    row['frequency_error_hz'] = abs(estimate.frequency_hz - true_omega / (2 * math.pi))
    if case.step:
        settle = int(round((case.step[0] + STEP_SETTLE_S) * 1e9)) // WINDOW_NS
        step = int(round(case.step[0] * 1e9)) // WINDOW_NS
        row['settled_variance_ratio'] = float(variance[settle:].mean() / oracle[settle:].mean())
        row['worst_to_raw_during_step'] = float(
            (variance[step:settle] / np.maximum(simulated.vev_variance[step:settle],
                                                1e-12)).min())
        return row
    # amplitudes and phases against the truth at the estimate's reference time
    plane = true_plane(truth, estimate.orders)
    shift = estimate.t_ns * 1e-9 * truth.omega_rad_s
    truth_amplitudes = harmonics.amplitudes(plane)
    truth_phases = harmonics.phases(plane, shift)
    estimated = harmonics.amplitudes(estimate.plane)
    phases = harmonics.phases(estimate.plane, estimate.theta)
    errors = np.abs(estimated - truth_amplitudes)
    row['amplitude_error_px'] = [float(e) for e in errors[0]]
    row['phase_error_rad'] = [_wrap(e - t) for e, t in zip(phases[0], truth_phases[0])]
    row['harmonic_error_px'] = [[float(e) for e in errors[k]] for k in range(1, estimate.orders)]
    row['harmonic_truth_px'] = [[float(t) for t in truth_amplitudes[k]]
                                for k in range(1, estimate.orders)]
    return row


def run_depth(params, width, height, seconds, threads, ratio, seed):
    """Return the depth-ratio row of one stagger scene (two trackers per plane, as the paper).

    ``depth_ratio`` is the paper's, the far tracks' amplitude over the near ones';
    ``relative_depth_ratio`` the package's own, from each track's ``relative_depth``.
    """
    from vibes_ros.core.estimation.depth import depth_ratio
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
    params = dataclasses.replace(params, seeding=dataclasses.replace(params.seeding,
                                                                     seeds=tuple(seeds)))
    with VibesPipeline(params, width, height, replay=True) as pipeline:
        for packet in _packets(vev.events):
            pipeline.process(packet)
        tracks = {track.id: (math.hypot(*track.amplitude_px), track.relative_depth)
                  for track in pipeline.tracks}
    row = {'scene': 'stagger', 'true_ratio': ratio, 'seed': seed, 'tracks': len(tracks)}
    near = np.array([tracks[k] for k in (0, 1) if k in tracks]).reshape(-1, 2)
    far = np.array([tracks[k] for k in (2, 3) if k in tracks]).reshape(-1, 2)
    if not len(near) or not len(far):
        row['error'] = 'a plane lost both of its tracks'
        return row
    planes = vev.ground_truth.planes
    true_ratio = planes[0].depth_m / planes[1].depth_m
    estimate = depth_ratio(float(near[:, 0].mean()), float(far[:, 0].mean()))
    # relative_depth is each track's amplitude over the dominant plane's: the same ratio
    by_events = depth_ratio(float(near[:, 1].mean()), float(far[:, 1].mean()))
    row.update({'true_ratio': true_ratio, 'depth_ratio': estimate,
                'depth_ratio_error': abs(estimate - true_ratio),
                'relative_depth_ratio': by_events,
                'relative_depth_ratio_error': abs(by_events - true_ratio)})
    return row


def judge(rows):
    """Return {metric: (values, failures, cases judged, floor text)} over the corpus rows."""
    scenes = [row for row in rows if 'index' in row]
    steady = [row for row in scenes if not row['step']]
    stepped = [row for row in scenes if row['step']]
    out = {}
    judged = [row for row in scenes if max(row['amplitude_px']) >= 1.0]
    values = [row.get('frequency_error_hz', math.inf) for row in judged]
    out['frequency_error_hz'] = (values, sum(v >= FREQUENCY_FLOOR_HZ for v in values),
                                 len(values), f'< {FREQUENCY_FLOOR_HZ} Hz in every case >= 1 px')
    values, failures = [], 0
    for row in steady:
        for axis in range(2):
            truth = row['amplitude_px'][axis]
            if truth >= 1.5:
                error = row.get('amplitude_error_px', [math.inf] * 2)[axis]
                values.append(error)
                failures += error >= max(AMPLITUDE_FLOOR[0], AMPLITUDE_FLOOR[1] * truth)
    out['amplitude_error_px'] = (values, failures, len(values),
                                 '< max(0.1 px, 5 %) on >= 95 % of axes >= 1.5 px')
    values, failures = [], 0
    for row in steady:
        for axis in range(2):
            if row['amplitude_px'][axis] < 1.5 or 'harmonic_error_px' not in row:
                continue
            for error, truth in zip(row['harmonic_error_px'], row['harmonic_truth_px']):
                values.append(error[axis])
                failures += error[axis] >= max(HARMONIC_FLOOR[0], HARMONIC_FLOOR[1] * truth[axis])
    out['harmonic_error_px'] = (values, failures, len(values),
                                '< max(0.1 px, 15 %) (axes >= 1.5 px)')
    values = [row['variance_ratio'] for row in scenes]
    out['variance_ratio'] = (values, sum(v < VARIANCE_FLOOR for v in values), len(values),
                             f'>= {VARIANCE_FLOOR} of the oracle in >= 95 % of cases')
    out.update(_step_metrics(stepped, 'step', ''))
    out.update(_step_metrics([row['motor_hint'] for row in stepped if 'motor_hint' in row],
                             'hinted', ', told of the step'))
    return out


def _step_metrics(rows, prefix, told):
    """Return judge's two step metrics of ``rows``, named ``<prefix>_...``."""
    settled = [row.get('settled_variance_ratio', 0.0) for row in rows]
    worst = [row.get('worst_to_raw_during_step', 0.0) for row in rows]
    return {f'{prefix}_settled_ratio': (
                settled, sum(v < VARIANCE_FLOOR for v in settled), len(settled),
                f'>= {VARIANCE_FLOOR} of the oracle from {STEP_SETTLE_S} s after the step{told}'),
            f'{prefix}_worst_to_raw': (worst, sum(v < 1.0 for v in worst), len(worst),
                                       f'>= 1 (never below the raw stream){told}')}


def _figure(rows, path):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    scenes = [row for row in rows if 'index' in row and not row['step']]
    figure = Figure(figsize=(12, 8), dpi=100)
    FigureCanvasAgg(figure)
    panels = [('frequency_error_hz', 'frequency error (Hz)', FREQUENCY_FLOOR_HZ, True),
              ('amplitude_error_px', 'fundamental amplitude error (px)', AMPLITUDE_FLOOR[0],
               True),
              ('variance_ratio', 'variance / oracle', VARIANCE_FLOOR, False)]
    for column, (key, label, floor, log) in enumerate(panels):
        for row_index, (axis_key, axis_label) in enumerate(
                (('amplitude', 'largest amplitude (px)'), ('frequency_hz', 'frequency (Hz)'))):
            axes = figure.add_subplot(2, 3, 1 + column + 3 * row_index)
            xs, ys = [], []
            for row in scenes:
                value = row.get(key, math.inf if key != 'variance_ratio' else 0.0)
                value = max(value) if isinstance(value, list) else value
                xs.append(max(row['amplitude_px']) if axis_key == 'amplitude'
                          else row['frequency_hz'])
                ys.append(value if math.isfinite(value) else 10.0)
            axes.scatter(xs, ys, s=12)
            axes.axhline(floor, color='red', linewidth=1)
            if log:
                axes.set_yscale('log')
            axes.set_xlabel(axis_label)
            axes.set_ylabel(label)
    figure.suptitle(f'vibes bench accuracy: {len(scenes)} corpus cases (red: floor)')
    figure.tight_layout()
    figure.savefig(path)


def run(args):
    """Run the corpus and print per metric the distribution and the failures."""
    from vibes_ros.bench.corpus import default_cache, draw_cases, simulate_case
    from vibes_ros.cli.progress import progress_bar
    from vibes_ros.core.params import default_config_path, load_params
    params = load_params(args.params or default_config_path())
    cases = draw_cases(args.cases, args.steps, args.seed)
    if args.only:
        cases = [cases[i] for i in args.only]
    cache = args.cache or default_cache()
    delays = _delays(args.delays)
    # the same corpus under other schedules too: how much of a count is chance
    schedules = [params] + [dataclasses.replace(params, init=dataclasses.replace(
        params.init, replay_delay_s=delay)) for delay in delays]
    rows_by_schedule = [[] for _ in schedules]
    for case in progress_bar(cases, desc='accuracy', unit='case', mininterval=10):
        simulated = simulate_case(case, cache, args.threads)
        for chosen, rows in zip(schedules, rows_by_schedule):
            rows.append(evaluate_case(simulated, chosen))
            if case.step:
                rows[-1]['motor_hint'] = evaluate_case(simulated, chosen, motor_hint=True)
    rows = rows_by_schedule[0]
    by_delay = {delay: judge(others) for delay, others in zip(delays, rows_by_schedule[1:])}
    if not args.no_depth and not args.only:
        for index, ratio in enumerate(DEPTH_RATIOS):
            rows.append(run_depth(params, 320, 240, 1.5, args.threads, ratio, 200 + index))
    if args.figure:
        _figure(rows, args.figure)
    if args.json:
        print(json.dumps({'rows': rows, 'failures_by_delay': {
            f'{delay:g}': {name: failures for name, (_, failures, _, _) in judged.items()}
            for delay, judged in by_delay.items()}} if delays else rows, indent=1))
        return worst_figures(rows)
    print(f'accuracy on {len(cases)} corpus cases (seed {args.seed}):')
    for row in rows:
        if 'index' not in row:
            continue
        if 'error' in row:
            print(f'  {row["index"]:3d} {row["case"]}: FAILED ({row["error"]})')
            continue
        text = (f'  {row["index"]:3d} {row["case"]}: df {row["frequency_error_hz"]:.4f} Hz, '
                f'var/oracle {row["variance_ratio"]:.3f} (V-EV {row["vev_variance_ratio"]:.3f})')
        if row['step']:
            text += (f', settled {row["settled_variance_ratio"]:.3f}, '
                     f'worst/raw {row["worst_to_raw_during_step"]:.2f}')
            hinted = row['motor_hint']
            if 'error' not in hinted:
                text += (f' (told of the step: settled {hinted["settled_variance_ratio"]:.3f},'
                         f' worst/raw {hinted["worst_to_raw_during_step"]:.2f})')
        else:
            text += (f', dA {row["amplitude_error_px"][0]:.3f}/{row["amplitude_error_px"][1]:.3f}'
                     f' px, dphi {row["phase_error_rad"][0]:.3f}/{row["phase_error_rad"][1]:.3f}')
        print(text)
    for row in rows:
        if row.get('scene') == 'stagger':
            if 'error' in row:
                print(f'  stagger FAILED: {row["error"]}')
            else:
                print(f'  stagger depth ratio {row["depth_ratio"]:.3f} vs {row["true_ratio"]:.3f}'
                      f' (error {row["depth_ratio_error"]:.3f}); by the tracks\' relative_depth'
                      f' {row["relative_depth_ratio"]:.3f} (error '
                      f'{row["relative_depth_ratio_error"]:.3f})')
    print(f'{"metric":<22}{"median":>10}{"p90":>10}{"worst":>10}{"failures":>10}  floor')
    judged_rows = judge(rows)
    for name, (values, failures, judged, floor) in judged_rows.items():
        if not values:
            continue
        worst, p90 = _worst(name, values)
        print(f'{name:<22}{np.median(values):>10.4g}{p90:>10.4g}{worst:>10.4g}'
              f'{f"{failures}/{judged}":>10}  {floor}')
    if delays:
        _print_failures_by_delay(params.init.replay_delay_s, judged_rows, by_delay)
    return worst_figures(rows)


def _delays(text):
    """Return the replay delays (s) of ``--delays``, or a CommandError naming the bad one."""
    from vibes_ros.cli.main import CommandError
    if not text:
        return []
    try:
        delays = [float(value) for value in text.split(',')]
    except ValueError:
        raise CommandError(f'--delays takes seconds separated by commas, got {text!r}') from None
    if not all(math.isfinite(delay) and delay >= 0.0 for delay in delays):
        raise CommandError(f'--delays must be finite and >= 0, got {text!r}')
    return delays


def _print_failures_by_delay(delay, judged, by_delay):
    """Print each metric's failures at ``delay`` and at each delay of ``by_delay``."""
    delays = [delay, *by_delay]
    print('failures by init.replay_delay_s (s): ' + ', '.join(f'{d:g}' for d in delays))
    for name, (values, failures, count, _) in judged.items():
        if not values:
            continue
        counts = [failures] + [by_delay[d][name][1] for d in by_delay]
        print(f'{name:<22}' + ''.join(f'{f"{c}/{count}":>10}' for c in counts)
              + f'   range {min(counts)}-{max(counts)}')


def _worst(name, values):
    """Return (worst, 90th percentile towards the worst) of one metric's values."""
    lower_is_worse = name in ('variance_ratio', 'step_settled_ratio', 'step_worst_to_raw',
                              'hinted_settled_ratio', 'hinted_worst_to_raw')
    values = np.array(values, np.float64)      # a case without an estimate is inf
    worst = values.min() if lower_is_worse else values.max()
    return worst, np.percentile(values, 10 if lower_is_worse else 90, method='nearest')


def worst_figures(rows):
    """Return ``{accuracy_<metric>_worst: Figure}``; the peer names the floor and its failures."""
    from vibes_ros.bench.figures import Figure
    return {f'accuracy_{name}_worst': Figure(float(_worst(name, values)[0]), '',
                                             f'floor {floor}: {failures}/{judged} fail', None)
            for name, (values, failures, judged, floor) in judge(rows).items() if values}
