"""``vibes bench soak``: the graph for minutes at a sustained rate; memory, rate and latency.

The synthetic driver recording of ``vibes bench throughput`` is replayed in a loop by
``vibes_ingest`` at ``--rate`` Mev/s (each pass a new stream) into the tracker (on the ingest's
sampled copy), the compensator and the recorder (writing ``/vibes/motion`` and
``/diagnostics``: a soak's compensated stream would fill the disk), each a process of its own.
Every ``--sample-s`` the resident memory (RSS) of every node is read from /proc and the
compensator's input rate and stamp-to-publish latency from its ``/diagnostics``. Printed: the
samples over time, each node's RSS at the end against the first minute's peak (flat: a ratio
near 1), the mean rate against the target, the latency p99 range and the messages the
consumers found missing by seq (0: every seq arrived). A PNG of memory, rate and latency over
time is written to the working folder.
"""

HELP = 'the graph for minutes at a sustained rate: RSS per node, rate and latency over time'


def configure(parser):
    """Add the duration, the rate and the working folder."""
    parser.add_argument('--minutes', type=float, default=10.0,
                        help='how long the graph runs (default %(default)s)')
    parser.add_argument('--rate', type=float, default=2.0,
                        help='replayed event rate in Mev/s (default %(default)s)')
    parser.add_argument('--sample-s', type=float, default=2.0,
                        help='seconds between samples (default %(default)s)')
    parser.add_argument('--out', help='working folder (default: a temporary folder)')


#: Native rate and length of the synthetic recording that is looped.
NATIVE_MEV_S, RECORDING_S = 2.0, 2.0


def _rss_mb(pid):
    """Return the resident memory of process ``pid`` in MB (Linux /proc), NaN once it ended."""
    try:
        for line in open(f'/proc/{pid}/status'):
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float('nan')


class _Diagnostics:
    """The latest key/values per node from ``/diagnostics``, on a node of this process."""

    def __init__(self, env):
        import os
        import threading

        import rclpy

        from vibes_ros.nodes.common import watch_diagnostics
        # this process joins the graph with the graph's transport
        os.environ.update({key: value for key, value in env.items()
                           if key.startswith(('FASTRTPS', 'ROS_'))})
        rclpy.init(args=[])
        self.node = rclpy.create_node('vibes_bench_soak')
        self.latest = watch_diagnostics(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        import rclpy
        from rclpy.executors import ExternalShutdownException
        try:
            rclpy.spin(self.node)
        except ExternalShutdownException:
            pass

    def value(self, node, key):
        """Return the latest ``key`` of ``node`` as a float (NaN before the first)."""
        try:
            return float(self.latest.get(node, {})[key])
        except (KeyError, ValueError):
            return float('nan')

    def close(self):
        """Shut this process's node down."""
        import rclpy
        self.node.destroy_node()
        rclpy.try_shutdown()
        self._thread.join(timeout=5.0)


def _plot(path, samples, names):
    """Write memory, rate and latency over time as one PNG."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    t = [sample['t'] / 60 for sample in samples]
    figure, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for name in names:
        axes[0].plot(t, [sample['rss'][name] for sample in samples], label=name)
    axes[0].set_ylabel('RSS (MB)')
    axes[0].legend(fontsize='small')
    axes[1].plot(t, [sample['rate'] / 1e6 for sample in samples])
    axes[1].set_ylabel('compensator input (Mev/s)')
    axes[2].plot(t, [sample['p50'] * 1e3 for sample in samples], label='p50')
    axes[2].plot(t, [sample['p99'] * 1e3 for sample in samples], label='p99')
    axes[2].set_ylabel('latency (ms)')
    axes[2].set_xlabel('minutes')
    axes[2].legend(fontsize='small')
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)


def run(args):
    """Start the graph on the looped recording, sample it for ``--minutes``, report."""
    import math
    import pathlib
    import sys
    import tempfile
    import time

    import numpy as np
    import yaml

    from vibes_ros.bench.figures import Figure
    from vibes_ros.bench.throughput import synthesize
    from vibes_ros.cli.launch import Graph
    from vibes_ros.cli.main import CommandError
    from vibes_ros.nodes.graph import EVENTS_SAMPLED, node_by_name
    if args.minutes <= 0 or args.rate <= 0 or args.sample_s <= 0:
        raise CommandError('--minutes, --rate and --sample-s must be positive')
    work = pathlib.Path(args.out or tempfile.mkdtemp(prefix='vibes_soak_'))
    work.mkdir(parents=True, exist_ok=True)
    bag = work / 'synthetic'
    if not bag.exists():
        print(f'synthesizing {RECORDING_S} s at {NATIVE_MEV_S} Mev/s into {bag}', file=sys.stderr)
        synthesize(bag, NATIVE_MEV_S, RECORDING_S)
    names = ['vibes_recorder', 'vibes_compensator', 'vibes_tracker', 'vibes_ingest']
    parameters = {
        'vibes_ingest': {'ros__parameters': {
            'source': 'bag', 'path': str(bag), 'topic': '', 'rate': args.rate / NATIVE_MEV_S,
            'loop': True, 'wait_for_subscribers': 2, 'start_delay_s': 2.0, 'batch_s': 0.005,
            'sampled_rate': 2e6}},
        'vibes_tracker': {'ros__parameters': {'events_topic': EVENTS_SAMPLED}},
        'vibes_recorder': {'ros__parameters': {
            'output': str(work / f'bag_{time.strftime("%Y%m%d_%H%M%S")}'),
            'topics': ['/vibes/motion', '/diagnostics'], 'discovery_period': 0.2}},
    }
    config = work / 'params.yaml'
    config.write_text(yaml.safe_dump(parameters))
    graph = Graph([node_by_name(name) for name in names], config, log_dir=str(work))
    diagnostics = _Diagnostics(graph.env)
    graph.start()
    samples = []
    print(f'{"min":>5} ' + ' '.join(f'{name.replace("vibes_", ""):>11}' for name in names)
          + f' {"Mev/s":>6} {"p50 ms":>7} {"p99 ms":>7} {"seq gaps":>8}   (RSS in MB)')
    try:
        started = time.monotonic()
        while time.monotonic() - started < args.minutes * 60:
            time.sleep(args.sample_s)
            exited = graph.exited()
            if exited:
                raise CommandError(f'nodes exited during the soak: {exited}; see {work}')
            gaps = {node: diagnostics.value(node, 'sequence_gaps')
                    for node in ('vibes_tracker', 'vibes_compensator')}
            sample = {'t': time.monotonic() - started,
                      'rss': {name: _rss_mb(process.pid)
                              for name, process in graph.processes.items()},
                      'rate': diagnostics.value('vibes_compensator', 'rate_in_ev_s'),
                      'p50': diagnostics.value('vibes_compensator', 'latency_p50_s'),
                      'p99': diagnostics.value('vibes_compensator', 'latency_p99_s'),
                      'gaps': gaps}
            samples.append(sample)
            print(f'{sample["t"] / 60:5.2f} ' + ' '.join(
                f'{sample["rss"][name]:11.0f}' for name in names)
                + f' {sample["rate"] / 1e6:6.2f} {sample["p50"] * 1e3:7.1f} '
                f'{sample["p99"] * 1e3:7.1f} {sum(gaps.values()):8.0f}', flush=True)
    finally:
        graph.stop()
        diagnostics.close()
    if not samples:
        raise CommandError('no sample was taken: give --minutes longer than --sample-s')
    png = work / 'soak.png'
    _plot(png, samples, names)
    first_minute = [sample for sample in samples if sample['t'] <= 60] or samples[:1]
    peaks = {name: max(sample['rss'][name] for sample in first_minute) for name in names}
    growth = {name: samples[-1]['rss'][name] / peaks[name] for name in names}
    rates = np.array([sample['rate'] for sample in samples[len(samples) // 4:]])
    p99 = np.array([sample['p99'] for sample in samples if math.isfinite(sample['p99'])])
    print('RSS at the end / peak of the first minute: ' + ', '.join(
        f'{name.replace("vibes_", "")} {ratio:.2f}' for name, ratio in growth.items()))
    print(f'compensator input over the last 3/4: {np.nanmean(rates) / 1e6:.2f} Mev/s mean '
          f'(target {args.rate:g}), latency p99 {np.min(p99) * 1e3:.1f}-{np.max(p99) * 1e3:.1f}'
          f' ms' if len(p99) else 'no latency reported')
    print('messages missing by seq (dropped by a consumer that fell behind): ' + ', '.join(
        f'{node.replace("vibes_", "")} {gaps:.0f}' for node, gaps in samples[-1]['gaps'].items()))
    print(f'figure: {png}')
    worst = max(growth, key=growth.get)
    return {'soak_rss_growth': Figure(growth[worst], 'x', f'{worst} first minute', 1.0),
            'soak_rate': Figure(float(np.nanmean(rates)) / 1e6, 'Mev/s', 'target', args.rate)}
