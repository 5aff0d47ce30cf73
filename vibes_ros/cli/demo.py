"""``vibes demo [--out DIR]``: the whole system on a simulated vibrating camera, end to end.

1. Starts the node graph as separate processes (motor driver with the ``sim`` backend, ingestion
   from the built-in simulator, tracker, compensator, recorder) and records ``DIR/bag`` (MCAP).
2. Simulates the same scene seen by a still camera (S-EV) for reference.
3. Computes the paper's frame metrics (entropy, variance, gradient; NIQE with ``--niqe``) of
   S-EV, V-EV (the recorded raw events) and the recorded compensated events, writes
   ``DIR/metrics.json`` and PNG figures (count frames with y-t slices, metrics over time, the
   estimate against the true vibration), and prints a summary table.
"""

HELP = 'run the node graph on a simulated vibrating camera; write a bag, metrics and figures'

DEFAULT_OUT = 'vibes_out/demo'


def configure(parser):
    """Add the output folder and the simulation size options."""
    parser.add_argument('--out', default=DEFAULT_OUT, help='output folder (default %(default)s)')
    parser.add_argument('--seconds', type=float, default=2.0, help='simulated seconds (2.0)')
    parser.add_argument('--width', type=int, default=346, help='sensor width (346)')
    parser.add_argument('--height', type=int, default=260, help='sensor height (260)')
    parser.add_argument('--scene', default='checkerboard', help='simulated scene (checkerboard)')
    parser.add_argument('--voltage', type=float, default=2.0, help='motor voltage (2.0 V)')
    parser.add_argument('--amplitude-px', type=float, default=1.5,
                        help='vibration amplitude override in pixels (0: the motor and mount '
                        'model at this resolution; default 1.5)')
    parser.add_argument('--seed', type=int, default=0, help='simulation seed (0)')
    parser.add_argument('--niqe', action='store_true', help='also compute NIQE (slower)')
    parser.add_argument('--timeout', type=float, default=900.0,
                        help='give up if the graph has not finished after this many seconds')


def _write_parameters(args, out):
    """Write the demo's ROS parameter file: the packaged one with the demo's settings."""
    import yaml

    from vibes_ros.core.params import default_config_path
    from vibes_ros.nodes import graph
    document = yaml.safe_load(default_config_path().read_text()) or {}

    def section(node):
        return document.setdefault(node, {}).setdefault('ros__parameters', {})

    section('vibes_ingest').update(
        source='sim', sim_scene=args.scene, sim_seconds=float(args.seconds),
        sim_width=args.width, sim_height=args.height, sim_seed=args.seed, rate=0.0, loop=False,
        sim_follow_motor=True, sim_amplitude_px=float(args.amplitude_px),
        sim_scene_motion='static', exit_when_done=True,
        # Tracker, compensator and recorder subscribe first, the recorder also to the
        # compensator's and tracker's topics (late on a loaded machine); then the delay lets
        # the publishers match it.
        wait_for_subscribers=3, wait_for_topics=[graph.COMPENSATED, graph.MOTION],
        start_delay_s=1.0)
    section('vibes_motor').update(backend='sim', enable=True, voltage=float(args.voltage))
    section('vibes_recorder').update(output=str(out / 'bag'), discovery_period=0.05)
    path = out / 'demo_params.yaml'
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    return path


def _run_graph(args, out, parameters):
    """Run the graph until the simulated recording is ingested; return the ingest log text."""
    import re
    import time

    from vibes_ros.cli.launch import Graph, wait_for_recording_to_settle
    from vibes_ros.cli.main import CommandError
    from vibes_ros.cli.progress import progress_bar
    from vibes_ros.nodes.graph import DEFAULT_NODES, node_by_name
    logs = out / 'logs'
    logs.mkdir(parents=True, exist_ok=True)
    graph = Graph([node_by_name(name) for name in DEFAULT_NODES], parameters,
                  log_dir=str(logs)).start()
    ingest_log = logs / 'vibes_ingest.log'
    position = re.compile(r'replayed t=([0-9.]+) s')
    bar = progress_bar(total=round(args.seconds, 2), unit='sim s', desc='graph')
    deadline = time.monotonic() + args.timeout
    try:
        while 'vibes_ingest' not in graph.exited():
            exited = graph.exited()
            if exited:
                raise CommandError(f'node(s) stopped early: {exited}; logs in {logs}')
            if time.monotonic() > deadline:
                raise CommandError(f'the graph did not finish within {args.timeout:g} s')
            found = position.findall(ingest_log.read_text(errors='replace')
                                     if ingest_log.exists() else '')
            if found:
                # update() (not a refresh) keeps the bar's throttle into files and CI logs
                bar.update(min(round(float(found[-1]), 2), bar.total) - bar.n)
            time.sleep(0.5)
        bar.update(bar.total - bar.n)
        # The tracker, compensator and recorder drain their queues: the bag stops growing.
        wait_for_recording_to_settle(out / 'bag', quiet_s=2.0, limit_s=args.timeout)
    finally:
        bar.close()
        codes = graph.stop()
    if codes.get('vibes_ingest'):
        raise CommandError(f'ingestion failed (exit {codes["vibes_ingest"]}); see {ingest_log}')
    return codes


def _static_reference(args):
    """Simulate the same scene with a still camera (S-EV) in this process."""
    from vibes_ros.core.simulation import SimulationConfig, simulate
    config = SimulationConfig(scene=args.scene, scene_motion='static', recording='sev',
                              seconds=args.seconds, width=args.width, height=args.height,
                              seed=args.seed, voltage_v=args.voltage)
    return simulate(config).events


def _read_bag(bag):
    """Return raw events, compensated events and the (t_ns, omega, amplitude) estimates."""
    import math

    import numpy as np

    from msg_adapters.bags import iter_event_packets, iter_messages
    from vibes_ros.core.events import join_events
    from vibes_ros.nodes import graph
    estimates = []
    for _, _, _, record in iter_messages(bag, [graph.MOTION]):
        twist = record.twist.twist
        estimates.append((record.header.stamp.sec * 10**9 + record.header.stamp.nanosec,
                          twist.angular.z, math.hypot(twist.linear.x, twist.linear.y),
                          math.hypot(twist.linear.z, twist.angular.x)))
    # both event streams are EventPacket evt3, each decoded in order by one stream
    raw, compensated = ([result.events for _, _, _, result in iter_event_packets(bag, topic)]
                        for topic in (graph.EVENTS, graph.COMPENSATED))
    joined = [join_events(raw), join_events(compensated)]
    return joined[0], joined[1], np.array(estimates).reshape(-1, 4)


def _evaluate(streams, args):
    """Return ``{label: StreamEvaluator}`` after feeding each stream."""
    from vibes_ros.core.metrics import MetricsConfig, StreamEvaluator
    config = MetricsConfig(compute_niqe=args.niqe)
    evaluators = {}
    for label, events in streams.items():
        evaluator = StreamEvaluator(args.width, args.height, config)
        for start in range(0, len(events), 1_000_000):
            evaluator.add(events[start:start + 1_000_000])
        evaluators[label] = evaluator
    return evaluators


def estimate_series(estimates):
    """Return (t_s, frequency_hz, amplitude_x, amplitude_y) of the (t_ns, omega, a_x, a_y) rows.

    Rows published while not tracking carry zeros: they become NaN, so a plot shows a gap
    until the first estimate instead of a ramp from zero.
    """
    import numpy as np
    t_s = (estimates[:, 0] - estimates[0, 0]) * 1e-9
    tracking = estimates[:, 1] > 0
    values = np.where(tracking[:, None], estimates[:, 1:], np.nan)
    return t_s, values[:, 0] / (2 * np.pi), values[:, 1], values[:, 2]


def _plot_estimate(estimates, truth_hz, truth_amplitude, path):
    """Plot the published frequency and amplitude against the simulated truth."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    if len(estimates):
        t_s, frequency_hz, amplitude_x, amplitude_y = estimate_series(estimates)
        top.plot(t_s, frequency_hz, label='estimate')
        bottom.plot(t_s, amplitude_x, label='estimate x')
        bottom.plot(t_s, amplitude_y, label='estimate y')
    if truth_hz:
        top.axhline(truth_hz, color='k', linestyle='--', label='truth')
    for value, axis_name in zip(truth_amplitude, 'xy'):
        bottom.axhline(value, linestyle=':', color='k', label=f'truth {axis_name}')
    top.set_ylabel('frequency [Hz]')
    bottom.set_ylabel('amplitude [px]')
    bottom.set_xlabel('t [s]')
    top.legend(fontsize='small')
    bottom.legend(fontsize='small')
    figure.savefig(path, dpi=110, bbox_inches='tight')
    plt.close(figure)


def run(args):
    """Run the demo and print where everything went."""
    import json
    import pathlib
    import shutil
    import sys

    from vibes_ros.cli.main import CommandError
    from vibes_ros.core.metrics.figures import plot_frames_and_slices, plot_metrics_over_time
    out = pathlib.Path(args.out)
    if args.seconds <= 0 or args.width < 64 or args.height < 64:
        raise CommandError('--seconds must be positive and the sensor at least 64x64')
    if (out / 'bag').exists():
        shutil.rmtree(out / 'bag')
    out.mkdir(parents=True, exist_ok=True)
    parameters = _write_parameters(args, out)
    print(f'vibes demo: node graph -> {out / "bag"} (logs in {out / "logs"})', file=sys.stderr)
    _run_graph(args, out, parameters)
    print('vibes demo: reading the bag and simulating the still-camera reference',
          file=sys.stderr)
    raw, compensated, estimates = _read_bag(out / 'bag')
    if len(raw) == 0:
        raise CommandError(f'the bag {out / "bag"} holds no events; see {out / "logs"}')
    streams = {'S-EV': _static_reference(args), 'V-EV': raw, 'compensated': compensated}
    print('vibes demo: metrics', file=sys.stderr)
    evaluators = _evaluate(streams, args)
    series = {label: evaluator.series() for label, evaluator in evaluators.items()}
    plot_frames_and_slices({label: evaluator.samples for label, evaluator in
                            evaluators.items()}, out / 'frames_and_slices.png')
    plot_metrics_over_time(series, out / 'metrics_over_time.png',
                           metrics=('entropy', 'variance', 'gradient'))
    truth_hz, truth_amplitude = _truth(args)
    _plot_estimate(estimates, truth_hz, truth_amplitude, out / 'estimate.png')
    names = ('entropy', 'variance', 'gradient') + (('niqe',) if args.niqe else ())
    summary = {label: {name: result.summary()[name] for name in names}
               for label, result in series.items()}
    final = ({'frequency_hz': float(estimates[-1, 1] / (2 * 3.141592653589793)),
              'amplitude_px': [float(estimates[-1, 2]), float(estimates[-1, 3])]}
             if len(estimates) else None)
    report = {'events': {label: int(len(events)) for label, events in streams.items()},
              'metrics_mean_std': summary, 'final_estimate': final,
              'truth': {'frequency_hz': truth_hz, 'amplitude_px': list(truth_amplitude)}}
    (out / 'metrics.json').write_text(json.dumps(report, indent=2))
    print(f'{"":12s}' + ''.join(f'{name:>20s}' for name in names))
    for label, values in summary.items():
        print(f'{label:12s}' + ''.join(f'{values[name][0]:>12.4g} ± {values[name][1]:<5.2g}'
                                       for name in names))
    if final:
        print(f'estimate: {final["frequency_hz"]:.2f} Hz, amplitude {final["amplitude_px"][0]:.2f}'
              f' / {final["amplitude_px"][1]:.2f} px (truth {truth_hz:.2f} Hz, '
              f'{truth_amplitude[0]:.2f} / {truth_amplitude[1]:.2f} px)')
    print(f'wrote {out}/bag, metrics.json, frames_and_slices.png, metrics_over_time.png, '
          f'estimate.png')
    return 0


def _truth(args):
    """Return the simulated vibration's frequency (Hz) and reference-plane amplitude (px)."""
    from vibes_ros.core.simulation import SimulationConfig, Simulator
    overrides = {'amplitude_px': (args.amplitude_px,) * 2} if args.amplitude_px > 0 else {}
    truth = Simulator(SimulationConfig(
        scene=args.scene, scene_motion='static', recording='vev', seconds=args.seconds,
        width=args.width, height=args.height, seed=args.seed, voltage_v=args.voltage,
        **overrides)).ground_truth
    plane = truth.planes[truth.reference_plane]
    return truth.frequency_hz, tuple(plane.amplitude_px)
