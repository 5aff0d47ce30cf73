"""``vibes bench decode``: EVT 3.0 decode rate beside faery (and expelliarmus) on the same bytes.

Two streams are timed. A synthetic 1280x720 stream from our encoder: a static scene of straight
edges seen by a shaking camera, about 13 events per busy microsecond along the edges, read out
row by row (runs along rows become vector words, as an IMX636 writes them; edges across rows
give ADDR_Y, ADDR_X pairs). And the real, nearly static recording of the test suite. Each is
written as a Prophesee ``.raw`` file; our RawFile reader and each peer decode the whole file
into event arrays, the peers in a throw-away venv. Ours runs on one thread and on several (large
payloads are split over threads). Runs are interleaved and the best of several (after a warm-up)
counts. Single-thread rates come from CPU time, as the machine may be shared; multi-thread rates
from wall-clock time (CPU time adds up the threads), each compared with faery's on the same
clock. The floor verdicts are printed per stream: one thread >= 2x faery (CPU time), and our
encoder (one thread, writing the synthetic stream's bytes from its events) at least as fast as
our decoder on one thread.
"""

from functools import partial
import json
import pathlib
import subprocess
import sys
import tempfile
import time

HELP = 'EVT 3.0 decode Mev/s on a 1280x720 stream, beside faery on the same bytes'

WIDTH, HEIGHT = 1280, 720
PEER_PACKAGES = ('faery==0.7.1', 'expelliarmus==1.1.12')
GOLDEN_BAG = pathlib.Path(__file__).resolve().parents[2] / 'test/data/test_data_evt3_trigger'
PEER_VENV = pathlib.Path(tempfile.gettempdir()) / 'vibes-peers'
FLOOR_RATIO = 2.0

# Run inside the peer venv: decode a .raw file `repeats` times, print events and best seconds.
_PEER_SCRIPT = """
import json, sys, time
library, path, repeats = sys.argv[1], sys.argv[2], int(sys.argv[3])
if library == 'faery':
    from faery.extension import evt

    def decode():
        count = 0
        with evt.Decoder(path, None, None) as decoder:
            for packet in decoder:
                if 'events' in packet:
                    count += len(packet['events'])
        return count
else:
    import expelliarmus
    wizard = expelliarmus.Wizard(encoding='evt3')

    def decode():
        events = wizard.read(path)
        if events is None:
            raise RuntimeError('expelliarmus returned no events')
        return len(events)
decode()
wall = cpu = float('inf')
for _ in range(repeats):
    start_wall, start_cpu = time.perf_counter(), time.process_time()
    count = decode()
    wall = min(wall, time.perf_counter() - start_wall)
    cpu = min(cpu, time.process_time() - start_cpu)
print(json.dumps({'events': count, 'wall': wall, 'cpu': cpu}))
"""


def configure(parser):
    """Add the benchmark's options."""
    parser.add_argument('--events', type=int, default=20_000_000,
                        help='CD events in the synthetic stream (default 20,000,000)')
    parser.add_argument('--peer-venv', type=pathlib.Path, default=PEER_VENV,
                        help='venv holding the peer decoders; created if missing')
    parser.add_argument('--repeats', type=int, default=7, help='timed runs per decoder (best)')
    parser.add_argument('--seed', type=int, default=1, help='seed of the synthetic stream')
    parser.add_argument('--threads', type=int, default=None,
                        help='threads of the multi-thread runs (default: the decoder default)')


def vibrating_scene_events(count, rng, rate_ev_per_us=10.0, frequency_hz=50.0,
                           amplitude_px=4.0, n_edges=300, mean_run=6.0):
    """Return up to ``count`` time-ordered events of a static scene seen by a vibrating camera.

    The scene is ``n_edges`` straight edges. The camera shakes sinusoidally, so events come at
    a rate that follows the speed, ``rate_ev_per_us`` on average: runs of about ``mean_run``
    neighbouring pixels along an edge fire together, with one polarity per edge and direction
    of motion, and the events of one microsecond are read out row by row, as an IMX636 does.
    """
    import numpy as np

    from vibes_ros.core.events import empty_events
    length = rng.integers(40, 400, n_edges)
    angle = rng.uniform(0.0, np.pi, n_edges)
    start_x = rng.uniform(0, WIDTH, n_edges)
    start_y = rng.uniform(0, HEIGHT, n_edges)
    contrast = rng.integers(0, 2, n_edges)
    duration_us = max(1, int(count / rate_ev_per_us))
    # Draw more runs than needed: pixels off the sensor and repeated pixels are dropped.
    n_runs = int(1.4 * count / mean_run) + 64
    # Runs start at times drawn with density |cos|: events come while the camera moves fast.
    t_us = rng.integers(0, duration_us, 2 * n_runs)
    phase = 2 * np.pi * frequency_hz * t_us * 1e-6
    t_us = np.sort(t_us[rng.random(t_us.size) < np.abs(np.cos(phase))][:n_runs])
    phase = 2 * np.pi * frequency_hz * t_us * 1e-6
    edge = rng.integers(0, n_edges, t_us.size)
    run = np.minimum(rng.geometric(1.0 / mean_run, t_us.size), length[edge])
    first = rng.integers(0, length[edge] - run + 1)
    owner = np.repeat(np.arange(t_us.size), run)
    along = np.arange(owner.size) - np.repeat(np.cumsum(run) - run, run) + first[owner]
    shift_x = amplitude_px * np.sin(phase)
    shift_y = 0.5 * amplitude_px * np.sin(phase + 1.0)
    edge = edge[owner]
    x = np.round(start_x[edge] + along * np.cos(angle[edge]) + shift_x[owner]).astype(np.int64)
    y = np.round(start_y[edge] + along * np.sin(angle[edge]) + shift_y[owner]).astype(np.int64)
    polarity = contrast[edge] ^ (np.cos(phase[owner]) > 0)
    inside = (x >= 0) & (x < WIDTH) & (y >= 0) & (y < HEIGHT)
    t_us, x, y, polarity = t_us[owner][inside], x[inside], y[inside], polarity[inside]
    # One event per pixel, polarity and microsecond, in readout order: time, row, column.
    key = np.unique((((t_us * HEIGHT + y) * WIDTH + x) << 1) | polarity)[:count]
    events = empty_events(key.size)
    events['p'] = key & 1
    key >>= 1
    events['x'] = key % WIDTH
    events['y'] = key // WIDTH % HEIGHT
    events['t'] = key // (WIDTH * HEIGHT) * 1000
    return events


def golden_payload():
    """Return the concatenated EVT 3.0 bytes of the test recording, or None if not shipped."""
    import numpy as np
    from rosbags.rosbag2 import Reader

    from msg_adapters.typestore import get_typestore
    if not GOLDEN_BAG.exists():
        return None
    typestore = get_typestore()
    with Reader(GOLDEN_BAG) as reader:
        payloads = [np.array(typestore.deserialize_cdr(raw, connection.msgtype).events)
                    for connection, _, raw in reader.messages()]
    return np.concatenate(payloads)


def time_once(decode):
    """Return (events, wall seconds, CPU seconds) of one ``decode()`` after a warm-up call.

    The peers do the same in their process, so each timed run starts with warm caches.
    """
    decode()
    start_wall, start_cpu = time.perf_counter(), time.process_time()
    count = decode()
    return count, time.perf_counter() - start_wall, time.process_time() - start_cpu


def best_of(results):
    """Return (events, best wall, best CPU seconds) over timed runs, or the first failed run."""
    for result in results:
        if result[0] is None:
            return result
    return results[0][0], min(r[1] for r in results), min(r[2] for r in results)


def decode_raw_file(path, threads):
    """Read ``path`` with RawFile into event arrays (default chunks); return the event count."""
    from vibes_ros.core.codecs.raw_file import RawFile
    return sum(result.events.size for result in RawFile(path).iter_chunks(threads=threads))


def encode_events(events):
    """Encode ``events`` with one Evt3Encoder.encode() call; return the event count."""
    from vibes_ros.core.codecs.evt3 import Evt3Encoder
    Evt3Encoder(WIDTH, HEIGHT).encode(events)
    return events.size


def decode_one_call(payload, threads):
    """Decode all of ``payload`` with one Evt3Decoder.decode() call; return the event count."""
    from vibes_ros.core.codecs.evt3 import Evt3Decoder
    return Evt3Decoder(WIDTH, HEIGHT, threads=threads).decode(payload).events.size


def ensure_peer_venv(venv):
    """Return the peer venv's python, creating the venv and installing the peers if needed."""
    python = venv / 'bin' / 'python'
    probe = [str(python), '-c', 'import faery, expelliarmus']
    if python.exists() and subprocess.run(probe, capture_output=True).returncode == 0:
        return python
    print(f'creating peer venv {venv} ({", ".join(PEER_PACKAGES)})', file=sys.stderr)
    subprocess.run([sys.executable, '-m', 'venv', str(venv)], check=True)
    subprocess.run([str(python), '-m', 'pip', 'install', '--quiet', *PEER_PACKAGES], check=True)
    return python


def time_peer(python, library, path):
    """Time ``library`` decoding ``path`` in the peer venv; give (None, error, None) on failure."""
    command = [str(python), '-c', _PEER_SCRIPT, library, str(path), '1']
    completed = subprocess.run(command, capture_output=True, text=True)
    if completed.returncode != 0:
        lines = (completed.stderr.strip() or completed.stdout.strip() or 'failed').splitlines()
        return None, lines[-1], None
    figures = json.loads(completed.stdout.strip().splitlines()[-1])
    return figures['events'], figures['wall'], figures['cpu']


ENCODER = 'vibes_ros encode(), 1 thread'


def our_runs(path, payload, events, threads):
    """Return {label: (timed run, uses threads)} for ours on one and on ``threads`` threads.

    The encoder's run writes ``events`` (the stream's own events) back into bytes.
    """
    runs = {ENCODER: (partial(time_once, partial(encode_events, events)), False)}
    for count in sorted({1, threads}):
        label = f'{count} thread' + ('s' if count > 1 else '')
        runs[f'vibes_ros RawFile, {label}'] = (
            partial(time_once, partial(decode_raw_file, path, count)), count > 1)
        runs[f'vibes_ros decode() once, {label}'] = (
            partial(time_once, partial(decode_one_call, payload, count)), count > 1)
    return runs


def rate(count, seconds):
    """Return events per second in millions."""
    return count / seconds / 1e6


def run(args):
    """Build the streams, time ours and the peers, print rates and ratios; return the figures."""
    import numpy as np

    from vibes_ros.bench.figures import Figure
    from vibes_ros.cli.main import CommandError
    from vibes_ros.cli.progress import progress_bar
    from vibes_ros.core.codecs.evt3 import Evt3Decoder, Evt3Encoder
    from vibes_ros.core.codecs.raw_file import write_raw_file
    if args.events < 1 or args.repeats < 1 or (args.threads is not None and args.threads < 1):
        raise CommandError('--events, --repeats and --threads must be positive')
    threads = Evt3Decoder(WIDTH, HEIGHT, threads=args.threads).threads
    try:
        python = ensure_peer_venv(args.peer_venv)
    except (OSError, subprocess.CalledProcessError) as error:
        raise CommandError(f'cannot set up the peer venv {args.peer_venv}: {error}') from error
    rng = np.random.default_rng(args.seed)
    with tempfile.TemporaryDirectory(prefix='vibes-bench-decode-') as folder:
        events = vibrating_scene_events(args.events, rng)
        streams = [('synthetic', f'synthetic {events.size:,} events',
                    Evt3Encoder(WIDTH, HEIGHT).encode(events), events)]
        golden = golden_payload()
        if golden is not None:
            streams.append(('real', 'real IMX636 recording', golden,
                            Evt3Decoder(WIDTH, HEIGHT).decode(golden).events))
        rows = []
        for key, name, payload, events in progress_bar(streams, desc='decoding', unit='stream'):
            path = pathlib.Path(folder) / 'stream.raw'
            write_raw_file(path, payload, WIDTH, HEIGHT)
            ours = our_runs(path, payload, events, threads)
            # Interleave the runs so every decoder meets the same machine load; keep the best.
            runs = {label: timed_run for label, (timed_run, _) in ours.items()}
            runs['faery'] = partial(time_peer, python, 'faery', path)
            runs['expelliarmus'] = partial(time_peer, python, 'expelliarmus', path)
            results = {decoder: [] for decoder in runs}
            for _ in range(args.repeats):
                for decoder, timed_run in runs.items():
                    results[decoder].append(timed_run())
            timings = {decoder: best_of(found) for decoder, found in results.items()}
            threaded = {label for label, (_, uses_threads) in ours.items() if uses_threads}
            rows.append((key, name, payload.size, timings, threaded))
    print(f'EVT 3.0 decode, {WIDTH}x{HEIGHT}, whole .raw file to event arrays, best of '
          f'{args.repeats} after a warm-up; Mev/s from CPU time (wall clock in brackets), '
          f'multi-thread runs ({threads} threads) from wall clock (CPU time in brackets)')
    verdicts, figures = [], {}
    single = 'vibes_ros RawFile, 1 thread'
    for key, name, size, timings, threaded in rows:
        faery_count, faery_wall, faery_cpu = timings['faery']
        print(f'\n{name} ({size / 1e6:.1f} MB, {timings[single][0]:,} CD events)')
        for decoder, (count, wall, cpu) in timings.items():
            if count is None:
                print(f'  {decoder:<36} failed: {wall}')
                continue
            first, second = (wall, cpu) if decoder in threaded else (cpu, wall)
            line = f'  {decoder:<36} {rate(count, first):7.1f} Mev/s ({rate(count, second):5.1f})'
            if decoder == ENCODER:
                ratio = rate(count, cpu) / rate(timings[single][0], timings[single][2])
                line += f'   {ratio:.2f}x our decode (CPU)'
                verdicts.append((name, 'encode', ratio, 1.0))
                figures[f'encode_evt3_{key}'] = Figure(
                    rate(count, cpu), 'Mev/s', 'vibes_ros decode, 1 thread',
                    rate(timings[single][0], timings[single][2]))
            elif decoder.startswith('vibes_ros') and faery_count is not None:
                faery_first = faery_wall if decoder in threaded else faery_cpu
                ratio = rate(count, first) / rate(faery_count, faery_first)
                line += f'   {ratio:.2f}x faery ({"wall" if decoder in threaded else "CPU"})'
                if decoder.startswith('vibes_ros RawFile'):
                    label = decoder.split(', ')[1].replace(' ', '')
                    figures[f'decode_evt3_{key}_{label}'] = Figure(
                        rate(count, first), 'Mev/s',
                        f'faery ({"wall" if decoder in threaded else "CPU"})',
                        rate(faery_count, faery_first))
                    if decoder == single:
                        verdicts.append((name, 'decode', ratio, FLOOR_RATIO))
            elif not decoder.startswith('vibes_ros') and count != timings[single][0]:
                line += f' (it found {count:,} events)'
            print(line)
    print(f'\nfloors: RawFile on 1 thread >= {FLOOR_RATIO:g}x faery (CPU time); encode() >= '
          f'decode on 1 thread (CPU time)')
    for name, what, ratio, floor in verdicts:
        print(f'  {name:<32} {what:<7} {ratio:.2f}x  {"met" if ratio >= floor else "NOT met"}')
    if sum(what == 'decode' for _, what, _, _ in verdicts) < len(rows):
        print('  faery failed on a stream: no decode verdict for it')
    return figures
