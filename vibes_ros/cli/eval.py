"""``vibes eval BAG [BAG ...] [--topic T] [--out DIR] [--json]``: the paper's metrics per bag.

For each bag's event topic (its only one; /vibes/compensated in a bag the graph recorded or ``vibes
process`` wrote, which also hold the input on /vibes/events): Shannon entropy of 10 ms binary
frames, variance and mean gradient magnitude of 10 ms count frames, components / contour length /
junctions of 33 ms edge maps, and NIQE of high-pass-filter reconstructions at 100 Hz (a model-free
stand-in for the paper's E2VID,
see :mod:`vibes_ros.core.metrics.reconstruction`). Prints mean +- std per metric and bag and a
Markdown table in the paper's layout, or with ``--json`` one object
``{"<bag>": {"entropy": [mean, std], ...}}`` (null where a metric has no value). ``--out DIR``
writes PNG figures: count frames beside y-t slices, entropy and NIQE over time, reconstructions,
and the last relative-depth map of each bag that holds ``/vibes/depth`` (the tracker node's, or
``vibes process --depth-map``'s) in ``depth_map.png``.

``vibes eval --paper [--size WxH] [--seconds S] [--repetitions N] [--tables ...]`` regenerates
the paper's tables on simulated scenes (see :mod:`vibes_ros.core.metrics.paper`) and prints our
numbers beside the paper's. At the paper's 1280x720 this is a long run: the simulator renders
about a second of recording in minutes.
"""

import json
import math
import pathlib
import sys

from vibes_ros.cli.main import CommandError

HELP = "compute the paper's event-stream quality metrics of bags (entropy, edges, NIQE, ...)"

#: Messages from which the progress bar is shown.
PROGRESS_MIN_MESSAGES = 200


def configure(parser):
    """Add the bag arguments, --topic, --out, --json and the metric windows."""
    parser.add_argument('bags', nargs='*', type=pathlib.Path, metavar='BAG',
                        help='rosbag2 folders or .mcap files with an event topic')
    parser.add_argument('--topic', help="event topic (default: the bag's only event topic, "
                        "else /vibes/compensated)")
    parser.add_argument('--out', type=pathlib.Path, metavar='DIR', help='write PNG figures here')
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    parser.add_argument('--frame-window-ms', type=float, default=10.0,
                        help='window of the entropy, variance and gradient frames (10)')
    parser.add_argument('--edge-window-ms', type=float, default=33.0,
                        help='window of the edge-map count frames (33)')
    parser.add_argument('--reconstruction-rate-hz', type=float, default=100.0,
                        help='reconstruction (NIQE) rate (100)')
    parser.add_argument('--no-niqe', action='store_true', help='skip reconstruction scores')
    paper = parser.add_argument_group("--paper: the paper's tables on simulated scenes")
    paper.add_argument('--paper', action='store_true',
                       help='regenerate the scene comparison and the application tables')
    paper.add_argument('--tables', default='scenes,frequency,depth',
                       help='which of scenes,frequency,depth to regenerate (all)')
    paper.add_argument('--seconds', type=float, default=1.0, help='per recording (1.0)')
    paper.add_argument('--size', default='1280x720', help='sensor WIDTHxHEIGHT (1280x720)')
    paper.add_argument('--repetitions', type=int, default=10,
                       help='runs per scene frequency (10)')
    paper.add_argument('--frequencies', help='comma-separated target scene frequencies in Hz '
                       "(the paper's 7.5 ... 22.6 Hz, then 30, 45 and 60 Hz)")
    paper.add_argument('--params', type=pathlib.Path,
                       help='pipeline parameter file (default: config/vibes.yaml)')


def _event_topic(path, requested):
    """Return the topic of ``path`` to evaluate and its message count."""
    from msg_adapters.bags import EVENT_MSGTYPES, open_reader
    with open_reader(path) as reader:
        counts = {}
        for connection in reader.connections:
            if connection.msgtype in EVENT_MSGTYPES:
                counts[connection.topic] = counts.get(connection.topic, 0) + connection.msgcount
    if requested is not None:
        if requested not in counts:
            found = ', '.join(sorted(counts)) or 'none'
            raise CommandError(f'{path}: no event topic {requested} (event topics: {found})')
        return requested, counts[requested]
    if len(counts) != 1:
        from vibes_ros.nodes.graph import COMPENSATED
        if COMPENSATED in counts:
            # a recorded or processed bag: its input and the compensated stream
            return COMPENSATED, counts[COMPENSATED]
        found = ', '.join(sorted(counts)) or 'none'
        raise CommandError(f'{path}: choose the event topic with --topic (event topics: {found})')
    return next(iter(counts.items()))


def evaluate_bag(path, topic, config):
    """Return the StreamEvaluator that has consumed the event topic of bag ``path``."""
    from msg_adapters.bags import iter_event_packets
    from vibes_ros.cli.progress import progress_bar
    from vibes_ros.core.metrics import StreamEvaluator
    topic, messages = _event_topic(path, topic)
    evaluator = None
    progress = progress_bar(total=messages, unit='msg', desc=path.name, leave=False,
                            disable=messages < PROGRESS_MIN_MESSAGES)
    with progress:
        for _, width, height, result in iter_event_packets(path, topic):
            if evaluator is None:
                evaluator = StreamEvaluator(width, height, config)
            evaluator.add(result.events)
            progress.update()
    if evaluator is None or not evaluator.series().times_ns['entropy'].size:
        raise CommandError(f'{path}: topic {topic} holds less than one metric window of events')
    return evaluator


def _cell(mean, std, decimals):
    if math.isnan(mean):
        return 'n/a'
    return f'{mean:.{decimals}f} ± {std:.{decimals}f}'


def markdown_table(summaries):
    """Return the Markdown table of ``{label: {metric: (mean, std)}}``, one row per label."""
    from vibes_ros.core.metrics.evaluation import METRIC_COLUMNS
    header = '| Recording | ' + ' | '.join(title for title, _ in METRIC_COLUMNS.values()) + ' |'
    rule = '|' + '---|' * (len(METRIC_COLUMNS) + 1)
    rows = [f'| {label} | ' + ' | '.join(_cell(*summary[name], decimals)
                                         for name, (_, decimals) in METRIC_COLUMNS.items())
            + ' |'
            for label, summary in summaries.items()]
    return '\n'.join([header, rule] + rows)


def _json_value(value):
    return None if math.isnan(value) else value


#: The tracker node's (and ``vibes process --depth-map``'s) relative-depth map topic.
DEPTH_TOPIC = '/vibes/depth'


def last_depth_map(path, width):
    """Return the last DepthMap on DEPTH_TOPIC of bag ``path`` (None when it holds none)."""
    import numpy as np

    from msg_adapters.bags import iter_messages
    from vibes_ros.core.estimation.depth_map import from_image
    last = None
    for _, _, _, record in iter_messages(path, [DEPTH_TOPIC]):
        last = record
    if last is None or last.encoding != '32FC1' or not last.width:
        return None
    rows = np.frombuffer(bytes(last.data), '<f4').reshape(last.height, last.width)
    return from_image(rows, width)


def write_figures(out, evaluators, depth_maps=None):
    """Write the evaluation figures of ``{label: StreamEvaluator}`` into ``out``.

    ``depth_maps``: ``{label: DepthMap}`` of the bags that hold one (a figure when not empty).
    """
    from vibes_ros.core.metrics import figures
    series = {label: evaluator.series() for label, evaluator in evaluators.items()}
    samples = {label: evaluator.samples for label, evaluator in evaluators.items()}
    written = [figures.plot_frames_and_slices(samples, out / 'frames_and_slices.png'),
               figures.plot_metrics_over_time(series, out / 'entropy_niqe_over_time.png'),
               figures.plot_reconstructions(samples, out / 'reconstructions.png')]
    if depth_maps:
        first = evaluators[next(iter(depth_maps))]
        written.append(figures.plot_depth_maps(depth_maps, first.width, first.height,
                                               out / 'depth_map.png'))
    return written


def _paper_run(args):
    """Return the PaperRun and table names of the --paper options."""
    from vibes_ros.core.metrics.paper import PaperRun
    tables = [name.strip() for name in args.tables.split(',') if name.strip()]
    unknown = sorted(set(tables) - {'scenes', 'frequency', 'depth'})
    if unknown:
        raise CommandError(f'unknown --tables {", ".join(unknown)}; '
                           'choose from scenes, frequency, depth')
    try:
        width, height = (int(value) for value in args.size.lower().split('x'))
    except ValueError as error:
        raise CommandError(f'--size must be WIDTHxHEIGHT, got {args.size!r}') from error
    if width <= 0 or height <= 0 or args.seconds <= 0 or args.repetitions <= 0:
        raise CommandError('--size, --seconds and --repetitions must be positive')
    return PaperRun(args.seconds, width, height, repetitions=args.repetitions), tables


def _frequencies(text):
    """Return the target frequencies of ``--frequencies`` (default: the paper's and higher)."""
    from vibes_ros.core.metrics import paper
    if text is None:
        return paper.PAPER_FREQUENCIES_HZ + paper.HIGHER_FREQUENCIES_HZ
    try:
        values = tuple(float(value) for value in text.split(','))
    except ValueError as error:
        raise CommandError(f'--frequencies must be numbers in Hz, got {text!r}') from error
    if not values or min(values) <= 0:
        raise CommandError(f'--frequencies must be positive, got {text!r}')
    return values


def run_paper(args, config):
    """Regenerate the paper's tables on simulated scenes and print them beside the paper's."""
    from vibes_ros.cli.progress import progress_bar
    from vibes_ros.core.metrics import paper
    from vibes_ros.core.params import ParameterError, default_config_path, load_params
    run, tables = _paper_run(args)
    try:
        params = load_params(args.params if args.params else default_config_path())
    except ParameterError as error:
        raise CommandError(str(error)) from error
    chunks = max(1, int(round(run.seconds * 1000)))  # the simulator's 1 ms chunks
    frequencies = _frequencies(args.frequencies)
    steps = {'scenes': 2 * chunks * len(paper.SCENES),
             'frequency': run.repetitions * len(frequencies),
             'depth': chunks * len(paper.DEPTH_RATIOS)}
    output = []
    with progress_bar(total=sum(steps[name] for name in tables), leave=False,
                      desc='paper') as progress:
        if 'scenes' in tables:
            results = {scene: paper.compare_scene(scene, run, params, config, progress.update)
                       for scene in paper.SCENES}
            output += ['## Scenes: S-EV, V-EV and VibES', '', paper.scene_tables(results), '']
        if 'frequency' in tables:
            rows = [paper.frequency_row(target, run, params, progress.update)
                    for target in frequencies]
            output += ['## Scene frequency', '', paper.frequency_table(rows), '']
        if 'depth' in tables:
            estimates = {ratio: paper.depth_ratio_estimate(ratio, run, params, progress.update)
                         for ratio in paper.DEPTH_RATIOS}
            output += ['## Relative depth', '', paper.depth_table(estimates), '']
    print(f'Simulated {run.width}x{run.height}, {run.seconds:g} s per recording; NIQE on '
          'high-pass reconstructions (the paper: E2VID on real recordings).\n')
    print('\n'.join(output))
    return 0


def run(args):
    """Evaluate every bag (or the paper's simulated scenes); print the summaries."""
    from msg_adapters.bags import BagError
    from msg_adapters.event_packet import PacketError
    from vibes_ros.core.metrics import METRIC_NAMES, MetricsConfig
    try:
        config = MetricsConfig(frame_window_ns=int(round(args.frame_window_ms * 1e6)),
                               edge_window_ns=int(round(args.edge_window_ms * 1e6)),
                               reconstruction_rate_hz=args.reconstruction_rate_hz,
                               compute_niqe=not args.no_niqe)
    except ValueError as error:
        raise CommandError(str(error)) from error
    if args.paper:
        if args.bags:
            raise CommandError('give either BAG arguments or --paper, not both')
        return run_paper(args, config)
    if not args.bags:
        raise CommandError('give at least one BAG (or --paper)')
    evaluators = {}
    for path in args.bags:
        try:
            evaluators[str(path)] = evaluate_bag(path, args.topic, config)
        except (BagError, PacketError) as error:
            raise CommandError(f'{path}: {error}') from error
    summaries = {label: evaluator.series().summary() for label, evaluator in evaluators.items()}
    for label, evaluator in evaluators.items():
        if evaluator.unsorted_chunks:
            print(f'{label}: sorted {evaluator.unsorted_chunks} messages whose events were out '
                  'of time order', file=sys.stderr)
    if args.out is not None:
        depth_maps = {label: depth for label, depth in
                      ((str(path), last_depth_map(path, evaluators[str(path)].width))
                       for path in args.bags) if depth is not None}
        for figure in write_figures(args.out, evaluators, depth_maps):
            print(f'wrote {figure}', file=sys.stderr)
    if args.json:
        print(json.dumps({label: {name: [_json_value(value) for value in summary[name]]
                                  for name in METRIC_NAMES}
                          for label, summary in summaries.items()}, indent=2))
        return 0
    for label, summary in summaries.items():
        print(label)
        for name in METRIC_NAMES:
            print(f'  {name:15s} {_cell(*summary[name], 4)}')
    print()
    print(markdown_table(summaries))
    return 0
