"""``vibes process IN OUT``: estimate the vibration of a recording and write it compensated.

IN is a rosbag2 bag (EventPacket evt3/mono or dvs_msgs EventArray on the camera topic) or a
Prophesee .raw file. OUT is a new rosbag2 MCAP bag with:

=============================  ==========================================  ==================
topic                          type                                        when
=============================  ==========================================  ==================
/vibes/events_compensated      event_camera_msgs/msg/EventPacket (evt3)    one per input
                                                                           message, same
                                                                           stamps
/vibes/harmonics               sensor_msgs/msg/PointCloud2                 one per packet,
                                                                           before the motion
/vibes/motion                  geometry_msgs/msg/TwistWithCovarianceStamped  one per packet
/vibes/tracks                  sensor_msgs/msg/PointCloud2                 every 50 ms
                                                                           and at the end
/vibes/depth                   sensor_msgs/msg/Image (32FC1, per tile)     with --depth-map,
                                                                           once at the end
=============================  ==========================================  ==================

/vibes/motion, /vibes/harmonics and /vibes/tracks use the tracker node's layout
(vibes_ros/nodes/motion_messages): twist.linear = (a_x, b_x, a_y), twist.angular = (b_y, theta,
omega), stamp = the time theta refers to; the harmonics cloud carries FLOAT64 order, a_x, b_x,
a_y, b_y, amplitude_x, amplitude_y, phase_x, phase_y of the orders 2..K with the motion's stamp;
tracks carry FLOAT32 id, x, y, amplitude_x, amplitude_y, phase_x, phase_y, quality_x, quality_y,
relative_depth, relative_depth_std.
A .raw input is cut into 1 ms packets stamped with their first event's time. Until the
estimator has initialised (and while the camera is still) events pass through unchanged.

``--depth-map OUT.png`` writes the dense relative-depth map of the last ``depth.window_s`` of
events under the final estimate (estimation/depth_map.py): a colour map with its scale bar, and
OUT.npy beside it, the (rows, cols) float32 amplitude over the dominant plane per
``depth.tile_px`` tile (NaN where not confident).

``--json`` prints frequency_hz, omega_rad_s, amplitude_px [x, y] and phase_rad [x, y] of the
fundamental, harmonics (for each order k >= 2: order, amplitude_px [x, y], phase_rad [x, y] at
the estimate's time), tracks (x, y, amplitude_px, phase_rad, quality, relative_depth: the
track's amplitude over the dominant plane's, the inverse-depth ratio Z_plane / Z_track, and
relative_depth_std) and the event counts.
"""

import json
import math
import pathlib
import shutil
import sys
import time

from vibes_ros.cli.main import CommandError

HELP = 'estimate the vibration of a bag or .raw recording and write it compensated'

OUT_EVENTS = '/vibes/events_compensated'
OUT_MOTION = '/vibes/motion'
OUT_HARMONICS = '/vibes/harmonics'
OUT_TRACKS = '/vibes/tracks'
OUT_DEPTH = '/vibes/depth'
DEFAULT_TOPIC = '/event_camera/events'
FRAME_ID = 'event_camera'
TRACKS_PERIOD_NS = 50_000_000
RAW_CHUNK_BYTES = 1 << 20
RAW_PACKET_NS = 1_000_000


def configure(parser):
    """Add the arguments of ``vibes process``."""
    parser.add_argument('input', type=pathlib.Path, help='rosbag2 folder, .mcap/.db3 or .raw')
    parser.add_argument('output', type=pathlib.Path, help='new rosbag2 folder to write')
    parser.add_argument('--params', type=pathlib.Path, default=None,
                        help='ROS parameter file (default: config/vibes.yaml)')
    parser.add_argument('--topic', default=None,
                        help=f'event topic of a bag (default {DEFAULT_TOPIC}, or the only one)')
    parser.add_argument('--json', action='store_true', help='print the summary as JSON')
    parser.add_argument('--depth-map', type=pathlib.Path, metavar='OUT.png', default=None,
                        help='write the relative-depth map of the last events (colour map '
                             'with a scale bar; the per-tile float32 array beside it as .npy)')


def _choose_topic(path, topic):
    from msg_adapters.bags import EVENT_MSGTYPES, open_reader
    with open_reader(path) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections
                  if c.msgtype in EVENT_MSGTYPES}
        types = {c.topic: c.msgtype for c in reader.connections}
    if topic is not None:
        if topic not in counts:
            found = types.get(topic, 'not in the bag')
            raise CommandError(f'{path}: topic {topic} is not an event topic ({found}); '
                               f'event topics: {sorted(counts) or "none"}')
        return topic, counts[topic]
    if DEFAULT_TOPIC in counts:
        return DEFAULT_TOPIC, counts[DEFAULT_TOPIC]
    if len(counts) == 1:
        return next(iter(counts.items()))
    raise CommandError(f'{path}: no event topic chosen; use --topic with one of '
                       f'{sorted(counts) or "none (the bag holds no events)"}')


def _stamp_ns(record, fallback):
    header = getattr(record, 'header', None)
    if header is None:
        return fallback
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def bag_packets(path, topic):
    """Yield (bag time ns, stamp ns, width, height, events) per event message of ``topic``."""
    from msg_adapters.bags import EVENT_MSGTYPES, iter_messages
    from msg_adapters.dvs import DvsStream
    from msg_adapters.event_packet import PacketStream
    from msg_adapters.typestore import EVENT_PACKET
    stream = None
    for _, msgtype, t_ns, record in iter_messages(path, [topic]):
        if msgtype not in EVENT_MSGTYPES:
            continue
        if stream is None:
            stream = PacketStream() if msgtype == EVENT_PACKET else DvsStream()
        result = stream.decode(record)
        yield t_ns, _stamp_ns(record, t_ns), stream.width, stream.height, result.events


def raw_packets(path):
    """Yield (t, t, width, height, events) per 1 ms of a Prophesee .raw file."""
    import numpy as np

    from vibes_ros.core.codecs.raw_file import RawFile
    raw = RawFile(path)
    for result in raw.iter_chunks(RAW_CHUNK_BYTES):
        events = result.events
        if len(events) == 0:
            continue
        slots = events['t'] // RAW_PACKET_NS
        edges = np.flatnonzero(np.diff(slots)) + 1
        for part in np.split(events, edges):
            stamp = int(part['t'][0])
            yield stamp, stamp, raw.width, raw.height, part


def _motion_record(types, make_header, estimate, t_ns):
    from vibes_ros.core.pipeline import ACTIVE
    tracking = estimate is not None and estimate.state == ACTIVE
    a_x, b_x, a_y, b_y = estimate.coefficients if tracking else (0.0, 0.0, 0.0, 0.0)
    theta = estimate.theta if estimate else 0.0
    omega = estimate.omega if estimate else 0.0
    stamp = estimate.t_ns if estimate else t_ns
    vector = types['geometry_msgs/msg/Vector3']
    twist = types['geometry_msgs/msg/Twist'](linear=vector(x=a_x, y=b_x, z=a_y),
                                             angular=vector(x=b_y, y=theta, z=omega))
    import numpy as np
    covariance = np.zeros(36)
    return types['geometry_msgs/msg/TwistWithCovarianceStamped'](
        header=make_header(stamp, FRAME_ID, True),
        twist=types['geometry_msgs/msg/TwistWithCovariance'](twist=twist,
                                                             covariance=covariance))


def _cloud_record(types, make_header, points, t_ns):
    """Return the PointCloud2 record of a structured array of one float type (4 or 8 bytes)."""
    import numpy as np
    dtype = points.dtype
    datatype = 7 if dtype[0].itemsize == 4 else 8          # FLOAT32 / FLOAT64
    field = types['sensor_msgs/msg/PointField']
    fields = [field(name=name, offset=dtype.fields[name][1], datatype=datatype, count=1)
              for name in dtype.names]
    return types['sensor_msgs/msg/PointCloud2'](
        header=make_header(t_ns, FRAME_ID, True), height=1, width=len(points), fields=fields,
        is_bigendian=False, point_step=dtype.itemsize, row_step=dtype.itemsize * len(points),
        data=points.view(np.uint8).copy(), is_dense=True)


def _tracks_record(types, make_header, tracks, t_ns):
    from vibes_ros.core.estimation.layouts import track_points
    return _cloud_record(types, make_header, track_points(tracks), t_ns)


def _harmonics_record(types, make_header, pipeline, t_ns):
    import numpy as np

    from vibes_ros.core.estimation.layouts import harmonic_points
    from vibes_ros.core.pipeline import ACTIVE
    estimate = pipeline.estimate
    if estimate is None or estimate.state != ACTIVE:
        return _cloud_record(types, make_header, harmonic_points(
            np.zeros((pipeline.orders, 4)), 0.0), estimate.t_ns if estimate else t_ns)
    return _cloud_record(types, make_header, harmonic_points(estimate.plane, estimate.theta),
                         estimate.t_ns)


def _number(value):
    """Return ``value`` for JSON: None where it is not finite (JSON has no NaN)."""
    return float(value) if math.isfinite(value) else None


def summary(pipeline, seconds):
    """Return the --json summary of a finished pipeline run."""
    estimate = pipeline.estimate
    totals = pipeline.totals
    harmonics = []
    if estimate:
        harmonics = [{'order': k, 'amplitude_px': list(amplitude), 'phase_rad': list(phase)}
                     for k, amplitude, phase in zip(range(2, estimate.orders + 1),
                                                    estimate.harmonic_amplitude_px,
                                                    estimate.harmonic_phase_rad)]
    return {
        'frequency_hz': estimate.frequency_hz if estimate else None,
        'omega_rad_s': estimate.omega if estimate else None,
        'amplitude_px': list(estimate.amplitude_px) if estimate else None,
        'phase_rad': list(estimate.phase_rad) if estimate else None,
        'harmonics': harmonics,
        'state': pipeline.state,
        'tracks': [{'x': track.x, 'y': track.y, 'amplitude_px': list(track.amplitude_px),
                    'phase_rad': list(track.phase_rad), 'quality': list(track.quality),
                    'relative_depth': _number(track.relative_depth),
                    'relative_depth_std': _number(track.relative_depth_std)}
                   for track in pipeline.tracks],
        'events_in': totals.events_in,
        'events_out': totals.events_out,
        'events_dropped': totals.events_dropped,
        'seconds': seconds,
        'mev_per_s': totals.events_in / seconds / 1e6 if seconds > 0 else math.inf,
    }


def process(input_path, output_path, params, packets, total, progress=True, depth_path=None):
    """Run the pipeline over ``packets`` into the bag ``output_path``; return the summary.

    ``depth_path``: where to write the depth map of the last ``depth.window_s`` of events
    (a PNG and the .npy beside it), under the final estimate.
    """
    from tqdm import tqdm

    from msg_adapters.bags import BagWriter
    from msg_adapters.event_packet import PacketWriter
    from msg_adapters.typestore import EVENT_PACKET, get_typestore, make_header
    from vibes_ros.core.estimation.depth_map import DepthMapper
    from vibes_ros.core.events import event_buffer
    from vibes_ros.core.pipeline import VibesPipeline

    types = get_typestore().types
    pipeline = writer = buffer = mapper = None
    next_tracks = None
    elapsed = 0.0
    bar = tqdm(total=total, unit='msg', file=sys.stderr, disable=None if progress else True,
               desc='process')
    try:
        with BagWriter(output_path) as bag:
            bag.add_topic(OUT_EVENTS, EVENT_PACKET)
            bag.add_topic(OUT_HARMONICS, 'sensor_msgs/msg/PointCloud2')
            bag.add_topic(OUT_MOTION, 'geometry_msgs/msg/TwistWithCovarianceStamped')
            bag.add_topic(OUT_TRACKS, 'sensor_msgs/msg/PointCloud2')
            for t_ns, stamp_ns, width, height, events in packets:
                if pipeline is None:
                    pipeline = VibesPipeline(params, width, height)
                    mapper = (DepthMapper(params.depth, width, height, background=False)
                              if depth_path is not None else None)
                    writer = PacketWriter(width, height, 'evt3', FRAME_ID)
                    next_tracks = t_ns
                started = time.perf_counter()
                buffer = event_buffer(len(events), buffer)
                out, _ = pipeline.process(events, buffer)
                elapsed += time.perf_counter() - started
                if mapper is not None:
                    mapper.add(events)
                bag.write(OUT_EVENTS, t_ns, writer.pack(out, stamp_ns, record=True))
                bag.write(OUT_HARMONICS, t_ns, _harmonics_record(types, make_header, pipeline,
                                                                 stamp_ns))
                bag.write(OUT_MOTION, t_ns, _motion_record(types, make_header,
                                                           pipeline.estimate, stamp_ns))
                if t_ns >= next_tracks:
                    bag.write(OUT_TRACKS, t_ns, _tracks_record(types, make_header,
                                                               pipeline.tracks, stamp_ns))
                    next_tracks = t_ns + TRACKS_PERIOD_NS
                last = (t_ns, stamp_ns)
                bar.update(1)
            if pipeline is not None:
                pipeline.settle()
            if pipeline is not None and next_tracks != last[0] + TRACKS_PERIOD_NS:
                # the final tracks, so the bag ends with what the summary reports
                bag.write(OUT_TRACKS, last[0], _tracks_record(types, make_header,
                                                              pipeline.tracks, last[1]))
            if mapper is not None:
                depth = final_depth_map(mapper, pipeline)
                bag.add_topic(OUT_DEPTH, 'sensor_msgs/msg/Image')
                bag.write(OUT_DEPTH, last[0], _depth_record(types, make_header, depth))
    finally:
        bar.close()
        if pipeline is not None:
            pipeline.close()
    if pipeline is None or pipeline.totals.events_in == 0:
        shutil.rmtree(output_path, ignore_errors=True)
        raise CommandError(f'{input_path} holds no events')
    result = summary(pipeline, elapsed)
    if mapper is not None:
        result['depth_map'] = write_depth_map(depth, mapper.width, mapper.height, depth_path)
    return result


def final_depth_map(mapper, pipeline):
    """Return the DepthMap of ``mapper``'s window under the final estimate (unknown without)."""
    import numpy as np

    from vibes_ros.core.estimation.depth_map import DepthMap
    from vibes_ros.core.pipeline import ACTIVE
    estimate = pipeline.estimate
    if estimate is not None and estimate.state == ACTIVE and mapper.request(estimate):
        return mapper.collect()
    rows, cols = mapper.height // mapper.tile, mapper.width // mapper.tile
    return DepthMap(np.full((rows, cols), np.nan, np.float32), np.zeros((rows, cols), np.float32),
                    mapper.tile)


def _depth_record(types, make_header, depth):
    """Return the 32FC1 sensor_msgs/Image record of a DepthMap (one pixel per tile)."""
    import numpy as np
    shown = np.ascontiguousarray(depth.shown, '<f4')
    return types['sensor_msgs/msg/Image'](
        header=make_header(depth.t_ns, FRAME_ID, True), height=shown.shape[0],
        width=shown.shape[1], encoding='32FC1', is_bigendian=0, step=4 * shown.shape[1],
        data=shown.view(np.uint8).ravel().copy())


def write_depth_map(depth, width, height, path):
    """Write ``depth`` as ``path`` (PNG) and the .npy beside it; return the summary entry."""
    import numpy as np

    from vibes_ros.core.metrics.figures import plot_depth_maps
    path = pathlib.Path(path)
    plot_depth_maps({'relative depth': depth}, width, height, path)
    array_path = path.with_suffix('.npy')
    np.save(array_path, depth.shown)
    return {'png': str(path), 'npy': str(array_path), 'tile_px': depth.tile,
            'tiles': int(depth.shown.size), 'confident_tiles': int(depth.confident.sum())}


def run(args):
    """Run ``vibes process``."""
    from msg_adapters.bags import BagError
    from vibes_ros.core.params import ParameterError, default_config_path, load_params

    if args.output.exists():
        raise CommandError(f'{args.output} exists already; choose a new output folder')
    if not args.input.exists():
        raise CommandError(f'{args.input} does not exist')
    try:
        params = load_params(args.params if args.params else default_config_path())
    except ParameterError as error:
        raise CommandError(str(error)) from error
    try:
        if args.input.suffix == '.raw':
            packets, total = raw_packets(args.input), None
        else:
            topic, total = _choose_topic(args.input, args.topic)
            packets = bag_packets(args.input, topic)
        result = process(args.input, args.output, params, packets, total,
                         depth_path=args.depth_map)
    except (BagError, ValueError) as error:
        shutil.rmtree(args.output, ignore_errors=True)
        raise CommandError(str(error)) from error
    if args.json:
        print(json.dumps(result))
    else:
        estimate = (f'{result["frequency_hz"]:.3f} Hz, amplitude '
                    f'{result["amplitude_px"][0]:.2f} x {result["amplitude_px"][1]:.2f} px'
                    if result['frequency_hz'] is not None else 'no vibration found')
        print(f'{args.output}: {estimate}; {result["events_in"]} events in, '
              f'{result["events_out"]} out, {result["events_dropped"]} dropped, '
              f'{result["mev_per_s"]:.1f} Mev/s')
    return 0
