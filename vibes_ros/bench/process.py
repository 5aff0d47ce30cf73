"""``vibes bench process``: ``vibes process`` bag to bag beside the in-memory pipeline.

A simulated vibrating recording is written as a driver's bag (EventPacket evt3, 1 ms messages)
and run through ``vibes process`` end to end: reading, decoding, the pipeline, encoding and
writing every output topic. In the same run the pipeline alone goes over the same 1 ms packets
in memory (``vibes bench pipeline``'s figure); the ratio is what the bag around it costs. Both
are timed after a warm-up run, each the best of TIMED_RUNS: the refinement runs on a worker
that shares the cores with the timed thread, so a single timing varies up to 2x.
"""

import time

HELP = 'vibes process bag -> bag (Mev/s, 1 ms messages) beside the in-memory pipeline'
#: Timed runs of each path; the fastest counts.
TIMED_RUNS = 2


def configure(parser):
    """Add the benchmark's options."""
    parser.add_argument('--scene', default='checkerboard', help='simulator scene')
    parser.add_argument('--seconds', type=float, default=1.0, help='recording length')
    parser.add_argument('--resolutions', default='640x480,1280x720',
                        help='sensor sizes WxH, comma-separated (default %(default)s)')
    parser.add_argument('--threads', type=int, default=2, help='simulator threads')
    parser.add_argument('--params', default=None, help='ROS parameter file')


def write_driver_bag(path, packets, width, height):
    """Write ``packets`` as a driver's EventPacket evt3 bag on /event_camera/events."""
    from msg_adapters.bags import BagWriter
    from msg_adapters.event_packet import PacketWriter
    from msg_adapters.typestore import EVENT_PACKET
    from vibes_ros.cli.process import DEFAULT_TOPIC
    writer = PacketWriter(width, height, 'evt3', 'event_camera')
    with BagWriter(path) as bag:
        bag.add_topic(DEFAULT_TOPIC, EVENT_PACKET)
        for packet in packets:
            stamp = int(packet['t'][0])
            bag.write(DEFAULT_TOPIC, stamp, writer.pack(packet, stamp, record=True))


def run(args):
    """Simulate, write the bag, time ``vibes process`` and the pipeline; return the figures."""
    import pathlib
    import tempfile

    import numba

    from vibes_ros.bench.figures import Figure
    from vibes_ros.bench.pipeline import simulated_packets, time_pipeline
    from vibes_ros.cli.process import bag_packets, DEFAULT_TOPIC, process
    from vibes_ros.core.params import default_config_path, load_params

    numba.set_num_threads(1)
    params = load_params(args.params or default_config_path())
    figures = {}
    for resolution in args.resolutions.split(','):
        width, height = (int(v) for v in resolution.split('x'))
        recording, packets = simulated_packets(args.scene, args.seconds, width, height,
                                               args.threads)
        count = len(recording.events)
        with tempfile.TemporaryDirectory(prefix='vibes-bench-process-') as folder:
            source = pathlib.Path(folder) / 'driver'
            write_driver_bag(source, packets, width, height)
            in_memory = min(time_pipeline(params, width, height, packets)[0]
                            for _ in range(TIMED_RUNS))
            end_to_end = []
            # The first run compiles what the bag path adds (its kernels see read-only views).
            for run_index in range(1 + TIMED_RUNS):
                start = time.perf_counter()
                process(source, pathlib.Path(folder) / f'processed{run_index}', params,
                        bag_packets(source, DEFAULT_TOPIC), len(packets), progress=False)
                end_to_end.append(time.perf_counter() - start)
            end_to_end = min(end_to_end[1:])
        ratio = in_memory / end_to_end
        print(f'vibes process, {args.scene} {width}x{height}, {count:,} events in '
              f'{len(packets)} messages of 1 ms: bag -> bag {count / end_to_end / 1e6:.1f} Mev/s,'
              f' the pipeline in memory {count / in_memory / 1e6:.1f} Mev/s in the same run '
              f'(each the best of {TIMED_RUNS}): {ratio:.2f} of it (floor 0.7)')
        figures[f'process_{width}x{height}_1ms'] = Figure(
            count / end_to_end / 1e6, 'Mev/s', 'pipeline in memory', count / in_memory / 1e6)
    return figures
