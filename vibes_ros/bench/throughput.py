"""``vibes bench throughput``: sustained event rate of ingest, tracker, compensator, recorder.

A synthetic driver recording (EventPacket evt3, 1 ms packets, vibrating edges on a 1280x720
sensor) is replayed by ``vibes_ingest`` at each target rate; the tracker, the compensator and
the recorder (writing ``/vibes/compensated`` to MCAP) run as separate processes, as on a robot.
A rate passes when the recorded bag holds every event (zero loss), the replay kept the target
pace and the recorder finished within a second of the source (no backlog building up). The
baseline in the same run is the source alone (bag reading, EVT 3.0 decoding for its counters
and forwarding the bytes by ``vibes_ingest`` without subscribers, as fast as possible); the
printed ratio is graph / source. Every event topic carries EventPacket evt3.
Each node's CPU seconds per million events are counted from just before the replay (process
start-up left out; in brackets with it), the share of the two cores each stage needs. The
compensator's latency p50/p99 (from a packet's stamp at the ingest to its compensated publish)
is printed per rate.
"""

HELP = 'sustained zero-loss event rate through ingest, tracker, compensator and recorder'

#: Stamp-to-publish latency p99 the compensated stream must stay under (ms).
LATENCY_FLOOR_MS = 10.0


def configure(parser):
    """Add rates, data size and the tracker's event budget."""
    parser.add_argument('--rates', default='10,20,30,45',
                        help='target rates in Mev/s, comma-separated (default %(default)s)')
    parser.add_argument('--native-rate', type=float, default=10.0,
                        help='event rate of the synthetic recording in Mev/s (10)')
    parser.add_argument('--seconds', type=float, default=2.0,
                        help='length of the synthetic recording at its native rate (2.0 s)')
    parser.add_argument('--tracker-rate', type=float, default=2e6,
                        help='events/s of the ingest\'s sampled copy the tracker takes (2e6; '
                        '0: the tracker takes the whole stream)')
    parser.add_argument('--batch-s', type=float, default=0.005,
                        help='batch_s of the ingest node: event time per message (0.005 s)')
    parser.add_argument('--out', help='working folder (default: a temporary folder)')


def synthesize(path, rate_mev_s, seconds, width=1280, height=720, seed=0):
    """Write a driver-style bag of vibrating edges; return the number of events."""
    import numpy as np

    from msg_adapters.bags import BagWriter
    from msg_adapters.event_packet import PacketWriter
    from msg_adapters.typestore import EVENT_PACKET
    from vibes_ros.core.events import empty_events
    rng = np.random.default_rng(seed)
    per_packet = int(rate_mev_s * 1e3)
    omega, amplitude = 2 * np.pi * 45.0, 2.0
    columns = np.linspace(64, width - 64, 24).astype(np.int64)
    rows = np.linspace(64, height - 64, 14).astype(np.int64)
    writer = PacketWriter(width, height, 'evt3', 'event_camera')
    total = 0
    with BagWriter(path) as bag:
        bag.add_topic('/event_camera/events', EVENT_PACKET)
        for index in range(int(seconds * 1000)):
            events = empty_events(per_packet)
            t_us = np.sort(rng.integers(index * 1000, (index + 1) * 1000, per_packet))
            shift = amplitude * np.sin(omega * t_us * 1e-6)
            vertical = rng.random(per_packet) < 0.6
            line_x = columns[rng.integers(0, len(columns), per_packet)] + np.rint(shift)
            line_y = rows[rng.integers(0, len(rows), per_packet)] + np.rint(0.5 * shift)
            events['x'] = np.where(vertical, line_x, rng.integers(32, width - 32, per_packet))
            events['y'] = np.where(vertical, rng.integers(32, height - 32, per_packet), line_y)
            events['p'] = rng.integers(0, 2, per_packet)
            events['t'] = t_us * 1000
            stamp = 10**18 + index * 1_000_000
            bag.write('/event_camera/events', stamp, writer.pack(events, stamp, record=True))
            total += per_packet
    return total


def _run_graph(folder, bag, nodes, rate_factor, recorded_topic, tracker_rate, batch_s):
    """Run ``nodes`` on ``bag``; return (events recorded, replay s, ingest counters, CPU s)."""
    # Every node but ingest subscribes to /vibes/events, except the recorder (it records
    # ``recorded_topic``, None: no recorder).
    subscribers = len(nodes) - 1 - int(recorded_topic is not None)
    import ast
    import re
    import shutil
    import time

    import yaml

    from msg_adapters.bags import iter_event_packets
    from vibes_ros.cli.launch import Graph, wait_for_recording_to_settle
    from vibes_ros.nodes.graph import EVENTS, EVENTS_SAMPLED, node_by_name
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    parameters = {
        'vibes_ingest': {'ros__parameters': {
            'source': 'bag', 'path': str(bag), 'topic': '', 'rate': float(rate_factor),
            'exit_when_done': True, 'wait_for_subscribers': subscribers,
            'start_delay_s': 2.0, 'batch_s': float(batch_s),
            'sampled_rate': float(tracker_rate)}},
        # the tracker takes the sampled copy: the rest of the stream never crosses to it
        'vibes_tracker': {'ros__parameters': {
            'events_topic': EVENTS_SAMPLED if tracker_rate > 0 else EVENTS}},
        'vibes_recorder': {'ros__parameters': {
            'output': str(folder / 'bag'), 'topics': [recorded_topic or '/unused'],
            'discovery_period': 0.05}},
    }
    if recorded_topic is not None:
        # the recorder also subscribed to what it records before the replay starts
        parameters['vibes_ingest']['ros__parameters']['wait_for_topics'] = [recorded_topic]
    config = folder / 'params.yaml'
    config.write_text(yaml.safe_dump(parameters))
    graph = Graph([node_by_name(name) for name in nodes], config, log_dir=str(folder)).start()
    # Ingest replays once every consumer subscribed to /vibes/events, and 2 s later (the
    # recorder discovers /vibes/compensated meanwhile); the other nodes' CPU is counted from
    # then on, so their start-up is left out.
    ingest_log = folder / 'vibes_ingest.log'
    cpu_before = None
    try:
        while 'vibes_ingest' not in graph.exited():
            if time.monotonic() - graph.started > 600:
                break
            if cpu_before is None and 'replaying in' in _read(ingest_log):
                cpu_before = _cpu_of(graph)
            time.sleep(0.1)
        lag = wait_for_recording_to_settle(folder / 'bag')
        cpu = {name: (seconds - (cpu_before or {}).get(name, 0.0), seconds)
               for name, seconds in _cpu_of(graph).items()}
    finally:
        graph.stop()
    found = re.search(r'source finished in ([0-9.]+) s.*replay CPU ([0-9.]+) s of process CPU '
                      r'([0-9.]+) s\): (\{.*\})', _read(ingest_log))
    if found is None:
        raise RuntimeError(f'ingest did not finish; see {folder}/vibes_ingest.log')
    seconds, counters = float(found.group(1)), ast.literal_eval(found.group(4))
    cpu['vibes_ingest'] = (float(found.group(2)), float(found.group(3)))
    counters['recorder_lag_s'] = lag
    # the compensator logs its stamp-to-publish latency percentiles when it stops
    latency = re.search(r"stopping: .* (\{'latency_p50_ms'.*\})",
                        _read(folder / 'vibes_compensator.log'))
    if latency is not None:
        counters.update(ast.literal_eval(latency.group(1)))
    recorded = 0 if recorded_topic is None else sum(
        len(result.events) for _, _, _, result in iter_event_packets(folder / 'bag',
                                                                     recorded_topic))
    return recorded, seconds, counters, cpu


def _bag_bytes(folder):
    """Return the bytes of a bag folder's storage files."""
    return sum(path.stat().st_size for path in folder.iterdir() if path.suffix == '.mcap')


def _read(path):
    """Return the text of a log file ('' while it does not exist)."""
    return path.read_text(errors='replace') if path.exists() else ''


def _cpu_of(graph):
    """Return ``{node: CPU seconds so far}`` of the graph's running processes."""
    return {name: _cpu_seconds(process.pid) for name, process in graph.processes.items()
            if process.poll() is None}


def _cpu_seconds(pid):
    """Return the user + system CPU seconds a process used so far (Linux /proc)."""
    import os
    fields = open(f'/proc/{pid}/stat').read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def run(args):
    """Synthesize the recording, measure the transport baseline, then each target rate."""
    import math
    import pathlib
    import sys
    import tempfile

    from vibes_ros.cli.main import CommandError
    try:
        rates = [float(text) for text in args.rates.split(',') if text]
    except ValueError as error:
        raise CommandError(f'--rates must be numbers in Mev/s: {error}') from error
    work = pathlib.Path(args.out or tempfile.mkdtemp(prefix='vibes_bench_'))
    work.mkdir(parents=True, exist_ok=True)
    bag = work / 'synthetic'
    if not bag.exists():
        print(f'synthesizing {args.seconds} s at {args.native_rate} Mev/s into {bag}',
              file=sys.stderr)
        synthesize(bag, args.native_rate, args.seconds)
    print('baseline: the source alone (bag read, evt3 decode, bytes forwarded), as fast as '
          'possible',
          file=sys.stderr)
    _, seconds, counters, _ = _run_graph(work / 'baseline', bag, ['vibes_ingest'], 0.0, None,
                                         0.0, args.batch_s)
    total = counters['events']
    source = total / seconds
    print(f'source alone: {source / 1e6:.1f} Mev/s')
    best, best_p99 = 0.0, math.nan
    nodes = ['vibes_recorder', 'vibes_compensator', 'vibes_tracker', 'vibes_ingest']
    for rate in rates:
        recorded, seconds, counters, cpu = _run_graph(
            work / f'rate_{rate:g}', bag, nodes, rate / args.native_rate, '/vibes/compensated',
            args.tracker_rate, args.batch_s)
        achieved = counters['events'] / seconds
        lossless = recorded == counters['events'] == total
        # The source kept the pace and the recorder was done within a second of it.
        kept_pace = achieved >= 0.95 * rate * 1e6 and counters['recorder_lag_s'] <= 1.0
        print(f'target {rate:5.1f} Mev/s: achieved {achieved / 1e6:5.1f} Mev/s, recorded '
              f'{recorded}/{total} compensated events, recorder lag '
              f'{counters["recorder_lag_s"]:.1f} s'
              f'{"" if lossless else " (LOSS)"}{"" if kept_pace else " (fell behind)"}; '
              f'latency p50 {counters.get("latency_p50_ms", math.nan):.1f} ms, p99 '
              f'{counters.get("latency_p99_ms", math.nan):.1f} ms')
        # CPU per million events while replaying shows which stage limits the rate.
        print('    CPU s per Mev while replaying (with start-up): ' + ', '.join(
            f'{name.replace("vibes_", "")} {window / (total / 1e6):.3f} '
            f'({whole / (total / 1e6):.3f})' for name, (window, whole) in cpu.items()))
        # the recorded stream against the driver's own bytes (floor: 1.2x)
        ratio = (_bag_bytes(work / f'rate_{rate:g}' / 'bag') / max(recorded, 1)) / (
            _bag_bytes(bag) / total)
        print(f'    recorded bag: {ratio:.2f}x the input bag\'s bytes per event')
        if lossless and kept_pace and achieved > best:
            best, best_p99 = achieved, counters.get('latency_p99_ms', math.nan)
    print(f'sustained zero-loss rate: {best / 1e6:.1f} Mev/s through ingest -> tracker -> '
          f'compensator -> recorder (tracker on the ingest\'s sampled copy at '
          f'{args.tracker_rate:g} ev/s, '
          f'ingest batch_s {args.batch_s:g} s)')
    print(f'ratio to the source alone (same run): {best / source:.2f}')
    from vibes_ros.bench.figures import Figure
    print(f'latency p99 at that rate: {best_p99:.1f} ms (floor {LATENCY_FLOOR_MS:g} ms)')
    return {'graph_zero_loss': Figure(best / 1e6, 'Mev/s', 'source alone', source / 1e6),
            'graph_latency_p99': Figure(best_p99, 'ms', 'floor', LATENCY_FLOOR_MS)}
