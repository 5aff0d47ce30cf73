"""``vibes process IN OUT``: estimate the vibration of a recording and write it compensated.

IN is a rosbag2 bag (EventPacket of any registered encoding, or dvs_msgs EventArray, on the
camera topic), a Prophesee .raw file (EVT 3.0, EVT 2.0) or an iniVation AEDAT 4.0 file (its IMU
samples are copied to /vibes/imu as sensor_msgs/Imu). OUT is a new rosbag2 MCAP bag with the
topics and types the node graph records (vibes_ros/nodes/graph), so a processed and a recorded
bag are interchangeable:

=============================  ==========================================  ==================
topic                          type                                        when
=============================  ==========================================  ==================
/vibes/camera_info             sensor_msgs/msg/CameraInfo                  once, first
/vibes/events                  event_camera_msgs/msg/EventPacket (evt3)    one per batch
/vibes/compensated             event_camera_msgs/msg/EventPacket (evt3)    one per batch
/vibes/harmonics               sensor_msgs/msg/PointCloud2                 one per batch,
                                                                           before the motion
/vibes/motion                  geometry_msgs/msg/TwistWithCovarianceStamped  one per batch
/vibes/tracks                  sensor_msgs/msg/PointCloud2                 every 50 ms
                                                                           and at the end
/vibes/imu                     sensor_msgs/msg/Imu                         each IMU sample of
                                                                           an AEDAT 4.0 input
/vibes/depth                   sensor_msgs/msg/Image (32FC1, per tile)     with --depth-map,
                                                                           once at the end
=============================  ==========================================  ==================

Consecutive input messages are gathered into batches of at least ``--batch-s`` of event time
(5 ms; 0: one batch per message) before the pipeline sees them, so the cost per event does not
grow as messages shrink; each batch's outputs carry the stamp of its first message.
/vibes/events holds the input as the ingest node publishes it: the bytes of an evt3 bag topic or
an EVT 3.0 .raw file as they came (gathered per batch), other inputs encoded to evt3; each event
topic's ``seq`` counts its messages from 0. /vibes/compensated of an evt3 input is its words
rewritten with the integer shift per microsecond the pipeline applied
(core/compensation_evt3.py: one global plane and no undistortion table, as the compensator
node does), never decoded and encoded again; otherwise the pipeline's compensated events
encoded to evt3. Both decode to the pipeline's output.

/vibes/motion, /vibes/harmonics and /vibes/tracks use the tracker node's layout
(vibes_ros/nodes/motion_messages): twist.linear = (a_x, b_x, a_y), twist.angular = (b_y, theta,
omega), stamp = the time theta refers to; the harmonics cloud carries FLOAT64 order, a_x, b_x,
a_y, b_y, amplitude_x, amplitude_y, phase_x, phase_y of the orders 2..K with the motion's stamp;
tracks carry FLOAT32 id, x, y, amplitude_x, amplitude_y, phase_x, phase_y, quality_x, quality_y,
relative_depth, relative_depth_std.
An EVT 3.0 .raw input goes on as its bytes are, in pieces of 64 KiB of words (batched as bag
messages are); an EVT 2.0 .raw or an .aedat4 input is cut into 1 ms packets, each stamped with
its first event's time. Until the estimator has initialised (and while the camera is still)
events pass through unchanged.

``--depth-map OUT.png`` writes the dense relative-depth map of the last ``depth.window_s`` of
events under the final estimate (estimation/depth_map.py): a colour map with its scale bar, and
OUT.npy beside it, the (rows, cols) float32 amplitude over the dominant plane per
``depth.tile_px`` tile (NaN where not confident).

``--json`` prints frequency_hz and omega_rad_s (the slope of the filter's phase over the last
1 s of compensation: ``VibesPipeline.recording_estimate``), amplitude_px [x, y] and phase_rad
[x, y] of the fundamental, harmonics (for each order k >= 2: order, amplitude_px [x, y], phase_rad
[x, y] at the estimate's time), tracks (x, y, amplitude_px, phase_rad, quality, relative_depth: the
track's amplitude over the dominant plane's, the inverse-depth ratio Z_plane / Z_track, and
relative_depth_std), the event counts and motor_hints (the recorded motor voltage steps that
told the pipeline of a new speed, as the tracker node is told).
"""

import json
import math
import pathlib
import shutil
import time

from vibes_ros.cli.info import add_resolution_option
from vibes_ros.cli.main import CommandError

HELP = 'estimate the vibration of a bag, .raw or .aedat4 recording and write it compensated'

DEFAULT_TOPIC = '/event_camera/events'
#: Event time gathered into one pipeline call and one output message by default.
DEFAULT_BATCH_S = 0.005
FRAME_ID = 'event_camera'
#: The motor node's state message (voltage first), copied from the input as recorded.
MOTOR_STATE_TYPE = 'std_msgs/msg/Float64MultiArray'
TRACKS_PERIOD_NS = 50_000_000
RAW_CHUNK_BYTES = 1 << 20
#: Bytes of an EVT 3.0 file's words per piece passed on as they are (whole 16-bit words).
RAW_PIECE_BYTES = 1 << 16
RAW_PACKET_NS = 1_000_000


def configure(parser):
    """Add the arguments of ``vibes process``."""
    parser.add_argument('input', type=pathlib.Path,
                        help='rosbag2 folder, .mcap/.db3, .raw or .aedat4')
    parser.add_argument('output', type=pathlib.Path, help='new rosbag2 folder to write')
    parser.add_argument('--params', type=pathlib.Path, default=None,
                        help='ROS parameter file (default: config/vibes.yaml)')
    parser.add_argument('--topic', default=None,
                        help=f'event topic of a bag (default {DEFAULT_TOPIC}, or the only one)')
    add_resolution_option(parser)
    parser.add_argument('--batch-s', type=float, default=DEFAULT_BATCH_S,
                        help='event time per pipeline call and output message (default '
                        '%(default)s s; 0: one per input message)')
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


def bag_motor_states(path):
    """Yield the (bag time ns, record) of the motor states in the bag at ``path``, in order.

    The motor node's ``/vibes/motor/state`` as the graph records it (the voltage first), read
    as the events are (it comes at 500 Hz); none in a bag without it.
    """
    from msg_adapters.bags import iter_messages
    from vibes_ros.nodes import graph
    for _, msgtype, t_ns, record in iter_messages(path, [graph.MOTOR_STATE]):
        if msgtype == MOTOR_STATE_TYPE and len(record.data):
            yield t_ns, record


def bag_packets(path, topic, resolution=None):
    """Yield (bag time ns, stamp ns, width, height, events, payload) per message of ``topic``.

    ``payload`` is the message's (evt3 bytes, time base ns), None for other encodings.
    """
    from msg_adapters.bags import EVENT_MSGTYPES, iter_messages
    from msg_adapters.dvs import DvsStream
    from msg_adapters.event_packet import evt3_payload, PacketStream
    from msg_adapters.typestore import EVENT_PACKET
    stream = None
    for _, msgtype, t_ns, record in iter_messages(path, [topic]):
        if msgtype not in EVENT_MSGTYPES:
            continue
        if stream is None:
            stream = (PacketStream if msgtype == EVENT_PACKET else DvsStream)(resolution)
        result = stream.decode(record)
        yield (t_ns, _stamp_ns(record, t_ns), stream.width, stream.height, result.events,
               evt3_payload(record))


def file_packets(recording):
    """Yield (t, t, width, height, events, payload) per piece of a recording (open_recording).

    An EVT 3.0 file goes on in pieces of RAW_PIECE_BYTES of its words as they are, ``payload``
    (bytes, time base 0) beside the events they decode to, each stamped with its first event's
    time (the last stamp where it holds none); other files in 1 ms packets of their decoded
    events (payload None).
    """
    import numpy as np

    if recording.encoding == 'evt3':
        stamp = 0
        for data, result in recording.iter_payload_chunks(RAW_PIECE_BYTES):
            if len(result.events):
                stamp = int(result.events['t'][0])
            yield stamp, stamp, recording.width, recording.height, result.events, (data, 0)
        return
    for result in recording.iter_chunks(RAW_CHUNK_BYTES):
        events = result.events
        if len(events) == 0:
            continue
        slots = events['t'] // RAW_PACKET_NS
        edges = np.flatnonzero(np.diff(slots)) + 1
        for part in np.split(events, edges):
            stamp = int(part['t'][0])
            yield stamp, stamp, recording.width, recording.height, part, None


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


def summary(pipeline, seconds, motor_hints, events_held_back):
    """Return the --json summary of a finished pipeline run.

    ``motor_hints``: the speed changes it was told of; ``events_held_back``: the compensated
    events that went out unchanged, their stretch blurred (checked_output).
    """
    estimate = pipeline.recording_estimate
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
        'events_held_back': events_held_back,
        'motor_hints': motor_hints,
        'divergences': totals.divergences,
        'restarts': totals.reinitialisations,
        'starts_from_event_rate': totals.rate_starts,
        'divergences_from_event_rate': totals.rate_divergences,
        'seconds': seconds,
        'mev_per_s': totals.events_in / seconds / 1e6 if seconds > 0 else math.inf,
    }


def batches(packets, batch_ns):
    """Yield (bag time ns, stamp ns, width, height, events, messages, payload) per batch.

    A batch gathers consecutive messages of ``packets`` until their events span ``batch_ns``
    (0: one message each), or until the evt3 time base of their payloads changes, and carries
    its first message's times; ``messages`` counts the messages it holds, ``payload`` is their
    (evt3 bytes joined, time base ns) when every message had one, else None.
    """
    from msg_adapters.event_packet import joined_payloads
    from vibes_ros.core.events import join_events
    pending = []

    def batch():
        events = [part[4] for part in pending if len(part[4])]
        payloads = [part[5] for part in pending]
        payload = None
        if all(payloads):
            payload = joined_payloads([data for data, _ in payloads]), payloads[0][1]
        joined_events = events[0] if len(events) == 1 else join_events(events)
        return (*pending[0][:4], joined_events, len(pending), payload)

    for packet in packets:
        if pending and packet[5] and pending[-1][5] and packet[5][1] != pending[-1][5][1]:
            yield batch()
            pending = []
        pending.append(packet)
        events = [part[4] for part in pending if len(part[4])]
        if events and int(events[-1]['t'][-1]) - int(events[0]['t'][0]) >= batch_ns:
            yield batch()
            pending = []
    if pending:
        yield batch()


def prefetched(items, depth=4):
    """Yield ``items`` while a worker thread produces the next ``depth`` of them.

    Reading and decoding (whose kernels release the GIL) then overlap the pipeline on another
    core. The worker's exception is raised here, where its item would have come.
    """
    import queue
    import threading
    ready = queue.Queue(depth)
    stop = threading.Event()
    end = object()

    def produce():
        try:
            for item in items:
                while not stop.is_set():
                    try:
                        ready.put((item, None), timeout=0.1)
                        break
                    except queue.Full:
                        pass
                if stop.is_set():
                    return
            ready.put((end, None))
        except Exception as error:  # handed to the consumer, which raises it
            ready.put((end, error))

    worker = threading.Thread(target=produce, name='vibes-process-read', daemon=True)
    worker.start()
    try:
        while True:
            item, error = ready.get()
            if error is not None:
                raise error
            if item is end:
                return
            yield item
    finally:
        stop.set()
        worker.join()


class _OrderedWriter:
    """Run bag writes on one worker thread, in submission order, at most ``depth`` behind."""

    def __init__(self, depth=4):
        import collections
        import concurrent.futures
        self._executor = concurrent.futures.ThreadPoolExecutor(1, 'vibes-process-write')
        self._pending = collections.deque()
        self._depth = depth

    def submit(self, function, *args):
        """Queue ``function(*args)``; wait for the oldest write while too many are queued."""
        self._pending.append(self._executor.submit(function, *args))
        while len(self._pending) > self._depth:
            self._pending.popleft().result()

    def close(self):
        """Wait for every queued write (raising the first failure) and stop the worker."""
        try:
            while self._pending:
                self._pending.popleft().result()
        finally:
            self._executor.shutdown(wait=True)


def process(input_path, output_path, params, packets, total, progress=True,
            batch_s=DEFAULT_BATCH_S, imu=None, depth_path=None, motor_states=()):
    """Run the pipeline over ``packets`` in batches of ``batch_s`` into the bag ``output_path``.

    Reading and decoding run ahead on one worker thread, rewriting or encoding and writing
    behind on another; return the summary.

    ``imu`` (IMU_DTYPE samples of the input, if any) is copied to /vibes/imu in time order;
    ``motor_states`` ((bag time ns, record) in time order), the motor states recorded with the
    events, are copied and taken before the batch they precede, as the tracker node takes them:
    a voltage step that moves the motor's steady speed by more than ``init.jump_rad_s`` tells
    the pipeline;
    ``depth_path``: where to write the depth map of the last ``depth.window_s`` of events
    (a PNG and the .npy beside it), under the final estimate.
    """
    from msg_adapters.bags import BagWriter
    from msg_adapters.event_packet import PacketWriter
    from msg_adapters.imu import IMU as IMU_TYPE, imu_message
    from msg_adapters.pointcloud import camera_info
    from msg_adapters.typestore import CAMERA_INFO, EVENT_PACKET, get_typestore, make_header
    from vibes_ros.cli.progress import progress_bar
    from vibes_ros.core.checked_output import pipeline_output
    from vibes_ros.core.compensation_evt3 import Evt3Shifter
    from vibes_ros.core.estimation.depth_map import DepthMapper
    from vibes_ros.core.motor_model import SpeedChangeWatch
    from vibes_ros.core.pipeline import VibesPipeline
    from vibes_ros.nodes import graph
    from vibes_ros.nodes.graph import COMPENSATED, DEPTH, HARMONICS, IMU, MOTION, TRACKS

    types = get_typestore().types
    pipeline = stream = writer = input_writer = shifter = mapper = None
    next_tracks = None
    elapsed = 0.0
    speed_watch, motor_hints = SpeedChangeWatch(), 0
    # the next motor state not yet taken (None: no more)
    motor_states = iter(motor_states)
    next_state = next(motor_states, None)
    bar = progress_bar(total=total, unit='msg', disable=None if progress else True,
                       desc='process')
    imu = imu if imu is not None and imu.size else None

    def write_imu(bag, samples):
        for sample in samples:
            bag.write(IMU, int(sample['t']), imu_message(sample, FRAME_ID, record=True))

    def write_input(bag, t_ns, stamp_ns, events, payload):
        if payload is None:
            packet = input_writer.pack(events, stamp_ns, record=True)
        else:
            # The evt3 bytes as they came, not decoded and encoded again.
            packet = input_writer.wrap(payload[0], stamp_ns, payload[1], record=True)
        bag.write(graph.EVENTS, t_ns, packet)

    def write_records(bag, t_ns, records, imu_samples):
        write_imu(bag, imu_samples)
        for topic, record in records:
            bag.write(topic, t_ns, record)

    def write_output(bag, released):
        t_ns, stamp_ns, payload = released.tag
        if payload is None or released.shift is None:
            packet = writer.pack(released.events, stamp_ns, record=True)
        else:
            # The input's words rewritten: the events the pipeline put out, never encoded.
            packet = writer.wrap(shifter.shift(payload[0], payload[1], *released.shift),
                                 stamp_ns, payload[1], record=True)
        bag.write(COMPENSATED, t_ns, packet)

    try:
        with BagWriter(output_path) as bag:
            bag.add_topic(graph.CAMERA_INFO, CAMERA_INFO)
            bag.add_topic(graph.EVENTS, EVENT_PACKET)
            bag.add_topic(COMPENSATED, EVENT_PACKET)
            bag.add_topic(HARMONICS, 'sensor_msgs/msg/PointCloud2')
            bag.add_topic(MOTION, 'geometry_msgs/msg/TwistWithCovarianceStamped')
            bag.add_topic(TRACKS, 'sensor_msgs/msg/PointCloud2')
            if imu is not None:
                bag.add_topic(IMU, IMU_TYPE)
            if next_state is not None:
                bag.add_topic(graph.MOTOR_STATE, MOTOR_STATE_TYPE)
            next_imu = 0
            writes = _OrderedWriter()
            try:
                for t_ns, stamp_ns, width, height, events, messages, payload in prefetched(
                        batches(packets, int(batch_s * 1e9))):
                    if pipeline is None:
                        pipeline = VibesPipeline(params, width, height, replay=True)
                        stream = pipeline_output(pipeline, params)
                        mapper = (DepthMapper(params.depth, width, height, background=False)
                                  if depth_path is not None else None)
                        writer = PacketWriter(width, height, 'evt3', FRAME_ID)
                        input_writer = PacketWriter(width, height, 'evt3', FRAME_ID)
                        shifter = Evt3Shifter(width, height)
                        bag.write(graph.CAMERA_INFO, t_ns,
                                  camera_info(width, height, stamp_ns, FRAME_ID, record=True))
                        next_tracks = t_ns
                    while next_state is not None and next_state[0] <= t_ns:
                        writes.submit(bag.write, graph.MOTOR_STATE, *next_state)
                        if speed_watch.see(next_state[1].data[0], params.init.jump_rad_s):
                            motor_hints += 1
                            pipeline.frequency_changed()
                        next_state = next(motor_states, None)
                    writes.submit(write_input, bag, t_ns, stamp_ns, events, payload)
                    started = time.perf_counter()
                    released = stream.process(events, (t_ns, stamp_ns, payload))
                    elapsed += time.perf_counter() - started
                    if mapper is not None:
                        mapper.add(events)
                    records = [(HARMONICS, _harmonics_record(types, make_header, pipeline,
                                                             stamp_ns)),
                               (MOTION, _motion_record(types, make_header, pipeline.estimate,
                                                       stamp_ns))]
                    if t_ns >= next_tracks:
                        records.append((TRACKS, _tracks_record(types, make_header,
                                                               pipeline.tracks, stamp_ns)))
                        next_tracks = t_ns + TRACKS_PERIOD_NS
                    imu_samples = ()
                    if imu is not None:
                        # the IMU samples up to this batch, in time order before it
                        end = int(imu['t'].searchsorted(t_ns, 'right'))
                        imu_samples, next_imu = imu[next_imu:end], end
                    writes.submit(write_records, bag, t_ns, records, imu_samples)
                    for packet in released:
                        writes.submit(write_output, bag, packet)
                    last = (t_ns, stamp_ns)
                    bar.update(messages)
                for packet in stream.flush() if pipeline is not None else ():
                    writes.submit(write_output, bag, packet)
                if imu is not None and next_imu < len(imu):
                    writes.submit(write_imu, bag, imu[next_imu:])
                while next_state is not None:
                    writes.submit(bag.write, graph.MOTOR_STATE, *next_state)
                    next_state = next(motor_states, None)
            finally:
                writes.close()
            if pipeline is not None:
                pipeline.settle()
            if pipeline is not None and next_tracks != last[0] + TRACKS_PERIOD_NS:
                # the final tracks, so the bag ends with what the summary reports
                bag.write(TRACKS, last[0], _tracks_record(types, make_header, pipeline.tracks,
                                                          last[1]))
            if mapper is not None:
                depth = final_depth_map(mapper, pipeline)
                bag.add_topic(DEPTH, 'sensor_msgs/msg/Image')
                bag.write(DEPTH, last[0], _depth_record(types, make_header, depth))
    finally:
        bar.close()
        if pipeline is not None:
            pipeline.close()
    if pipeline is None or pipeline.totals.events_in == 0:
        shutil.rmtree(output_path, ignore_errors=True)
        raise CommandError(f'{input_path} holds no events')
    result = summary(pipeline, elapsed, motor_hints, stream.events_held_back)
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
    from vibes_ros.core.recordings import is_recording_file, open_recording

    if args.output.exists():
        raise CommandError(f'{args.output} exists already; choose a new output folder')
    if not args.input.exists():
        raise CommandError(f'{args.input} does not exist')
    try:
        params = load_params(args.params if args.params else default_config_path())
    except ParameterError as error:
        raise CommandError(str(error)) from error
    try:
        imu, motor_states = None, ()
        if is_recording_file(args.input):
            recording = open_recording(args.input, args.resolution)
            packets, total = file_packets(recording), None
            if getattr(recording, 'has_imu', False):
                imu = recording.imu()
        else:
            topic, total = _choose_topic(args.input, args.topic)
            packets = bag_packets(args.input, topic, args.resolution)
            motor_states = bag_motor_states(args.input)
        if args.batch_s < 0:
            raise CommandError(f'--batch-s must be >= 0 s, got {args.batch_s}')
        result = process(args.input, args.output, params, packets, total,
                         batch_s=args.batch_s, imu=imu, depth_path=args.depth_map,
                         motor_states=motor_states)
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
