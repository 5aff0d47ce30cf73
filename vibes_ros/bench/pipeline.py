"""``vibes bench pipeline``: the whole offline pipeline's speed on a simulated recording.

Tracking, seeding, EKF and compensation together (decoding excluded), packet by packet in 1 ms
packets as a driver sends them, timed after a warm-up, as a replay (``vibes process``: the
stream waits for its workers' results where they are due; with its output checked as
``compensation.checked`` says, and the other way for comparison) and live (the tracker node: it
takes them as they finish); in the same run the compensation kernel
alone on the same events and a plain copy into the same output buffer give the floor of the
cost. The NUFFT initialisation's own latency (it runs on a worker thread, beside the stream) is
printed beside the paper's.
"""

import dataclasses
import time

HELP = 'whole offline pipeline speed (Mev/s) on a simulated vibrating recording'

#: Latency of the NUFFT initialisation reported in the VibES paper.
PAPER_INIT_MS = 104.8


def configure(parser):
    """Add the benchmark's options."""
    parser.add_argument('--scene', default='checkerboard', help='simulator scene')
    parser.add_argument('--seconds', type=float, default=1.5, help='recording length')
    parser.add_argument('--resolution', default='320x240', help='sensor WxH')
    parser.add_argument('--threads', type=int, default=2, help='simulator threads')
    parser.add_argument('--params', default=None, help='ROS parameter file')


def simulated_packets(scene, seconds, width, height, threads):
    """Return (recording, 1 ms packets) of a vibrating simulated scene, as a driver sends them."""
    import numpy as np

    from vibes_ros.core.simulation import SimulationConfig, simulate
    recording = simulate(SimulationConfig(scene=scene, recording='vev', seconds=seconds,
                                          width=width, height=height, seed=11, threads=threads,
                                          frequency_hz=50.0, amplitude_px=(2.0, 1.5),
                                          scene_motion='static'))
    events = recording.events
    edges = np.searchsorted(events['t'], np.arange(0, int(events['t'][-1]) + 1_000_001,
                                                   1_000_000))
    return recording, [events[a:b] for a, b in zip(edges[:-1], edges[1:]) if b > a]


def time_pipeline(params, width, height, packets, replay=True, warm_up=50):
    """Return (seconds, totals, state, init seconds) of the pipeline over ``packets``.

    A warm-up run over the first ``warm_up`` packets compiles the kernels first (the start's
    and the refinement's run only once the estimate starts). A replay's output goes
    through the sharpness check (``compensation.checked``), as ``vibes process`` runs it;
    ``replay=False`` takes the workers' results as they finish, as the tracker node does.
    """
    from vibes_ros.core.checked_output import UncheckedOutput, pipeline_output
    from vibes_ros.core.pipeline import VibesPipeline

    def output(pipeline):
        return pipeline_output(pipeline, params) if replay else UncheckedOutput(pipeline)

    with VibesPipeline(params, width, height, replay=replay) as warm:
        stream = output(warm)
        for packet in packets[:warm_up]:
            stream.process(packet)
    with VibesPipeline(params, width, height, replay=replay) as pipeline:
        stream = output(pipeline)
        start = time.perf_counter()
        for packet in packets:
            stream.process(packet)
        stream.flush()
        seconds = time.perf_counter() - start
    return seconds, pipeline.totals, pipeline.state, pipeline.init_seconds


def run(args):
    """Simulate, run the pipeline, print Mev/s beside the kernel-only figure; return figures."""
    import numba

    from vibes_ros.bench.figures import Figure
    from vibes_ros.core.compensation import compensate, global_grid
    from vibes_ros.core.events import event_buffer
    from vibes_ros.core.params import default_config_path, load_params

    numba.set_num_threads(1)
    width, height = (int(v) for v in args.resolution.split('x'))
    recording, packets = simulated_packets(args.scene, args.seconds, width, height,
                                           args.threads)
    events = recording.events
    params = load_params(args.params or default_config_path())
    # the first timing after a whole warm-up run: every kernel compiled for every timing
    seconds, totals, state, init_seconds = time_pipeline(params, width, height, packets,
                                                         warm_up=len(packets))
    other = dataclasses.replace(params, compensation=dataclasses.replace(
        params.compensation, checked=not params.compensation.checked))
    other_seconds = time_pipeline(other, width, height, packets)[0]
    live = time_pipeline(params, width, height, packets, replay=False)[0]
    buffer = event_buffer(max(len(packet) for packet in packets))
    grid = global_grid(1.0, 0.5, -0.5, 1.0)
    compensate(events[:1000], 0, 0.0, 300.0, grid, width, height)
    start = time.perf_counter()
    for packet in packets:
        compensate(packet, 0, 0.0, 300.0, grid, width, height, out=buffer)
    kernel = time.perf_counter() - start
    start = time.perf_counter()
    for packet in packets:
        buffer[:len(packet)] = packet
    copy = time.perf_counter() - start
    rate = len(events) / recording.ground_truth.seconds / 1e6
    print(f'pipeline, {args.scene} {width}x{height} vibrating at 50 Hz, {len(events):,} events '
          f'({rate:.1f} Mev/s of sensor time) in {len(packets)} packets; final state {state}, '
          f'{totals.events_passed_through / len(events):.0%} passed through before the '
          f'estimate started:')
    checked = {True: 'checked', False: 'unchecked'}
    for label, value in ((f'whole pipeline (replay, {checked[params.compensation.checked]})',
                          seconds),
                         (f'whole pipeline (replay, {checked[other.compensation.checked]})',
                          other_seconds),
                         ('whole pipeline (live)', live),
                         ('compensation kernel alone', kernel), ('copying the packets', copy)):
        print(f'  {label:<34} {len(events) / value / 1e6:8.1f} Mev/s   '
              f'x{value / seconds:5.2f} the pipeline time')
    figures = {f'pipeline_{width}x{height}_1ms': Figure(
        len(events) / seconds / 1e6, 'Mev/s', 'compensation kernel alone',
        len(events) / kernel / 1e6),
        f'pipeline_{width}x{height}_1ms_live': Figure(
        len(events) / live / 1e6, 'Mev/s', 'compensation kernel alone',
        len(events) / kernel / 1e6)}
    if init_seconds:
        print(f'  NUFFT initialisation (on its worker thread): first {1e3 * init_seconds[0]:.1f}'
              f' ms, {len(init_seconds)} runs, longest {1e3 * max(init_seconds):.1f} ms; '
              f'the paper reports {PAPER_INIT_MS} ms')
        figures['init_nufft_latency'] = Figure(1e3 * init_seconds[0], 'ms',
                                               'VibES paper (C++)', PAPER_INIT_MS)
    return figures
