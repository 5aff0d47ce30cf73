"""``vibes simulate (--scene NAME | --image PATH) OUT_BAG``: a simulated event-camera run.

``--image`` takes any photograph (grey or colour, any format scikit-image reads, or
``skimage:NAME`` for one it ships) as a plane filling the view; every motion option applies to
it (``--scene-motion``, harmonics with their phases, a motor step with ``--frequency-step``).

The bag (rosbag2 folder, MCAP storage) is laid out as a real run recorded from
metavision_driver, plus ground-truth topics:

=====================================  ==================================  =====================
topic                                  type                                content
=====================================  ==================================  =====================
/event_camera/events                   event_camera_msgs/msg/EventPacket   evt3, one per 1 ms
/event_camera/camera_info              sensor_msgs/msg/CameraInfo          intrinsics, plumb_bob
/vibes/ground_truth/displacement       geometry_msgs/msg/Vector3Stamped    camera x, y (m)
/vibes/ground_truth/velocity           geometry_msgs/msg/Vector3Stamped    camera x, y (m/s)
/vibes/ground_truth/image_displacement geometry_msgs/msg/Vector3Stamped    reference plane (px)
/vibes/ground_truth/omega              std_msgs/msg/Float64                rad/s, instantaneous
/vibes/ground_truth/amplitude_px       std_msgs/msg/Float64MultiArray      plane x axis (px)
/vibes/ground_truth/phase              geometry_msgs/msg/Vector3Stamped    phi_x, phi_y (rad)
/vibes/ground_truth/motor              std_msgs/msg/Float64MultiArray      V, A, rad/s
/vibes/ground_truth/json               std_msgs/msg/String                 the JSON below
=====================================  ==================================  =====================

Event times are sensor time from 0 (EVT 3.0 microseconds, ``time_base`` 0, as the driver
writes); bag and header times are ``--start-ns`` + sensor time. Sampled topics run at the
ground-truth rate (1 kHz); the others are written once at the start. The same ground truth is
written as ``OUT_BAG/ground_truth.json`` (see vibes_ros.core.simulation.truth). The same
arguments and seed give the same bytes.
"""

import argparse
import json
import pathlib

from vibes_ros.cli.main import CommandError

HELP = 'simulate a vibrating (or static) event camera and write a bag with ground truth'

#: Bag start time (ns since the epoch): 2026-01-01 00:00 UTC, fixed so output is reproducible.
DEFAULT_START_NS = 1_767_225_600_000_000_000

EVENTS_TOPIC = '/event_camera/events'
CAMERA_INFO_TOPIC = '/event_camera/camera_info'
TRUTH_PREFIX = '/vibes/ground_truth'
FRAME_ID = 'event_camera'


def _resolution(text):
    """Parse ``WxH``."""
    try:
        width, height = (int(part) for part in text.lower().split('x'))
    except ValueError:
        raise argparse.ArgumentTypeError(f'resolution must look like 1280x720, got {text!r}')
    return width, height


def configure(parser):
    """Add the simulation options."""
    from vibes_ros.core.simulation.names import RECORDINGS, SCENE_MOTIONS, SCENE_NAMES

    parser.add_argument('out_bag', type=pathlib.Path, metavar='OUT_BAG',
                        help='rosbag2 folder to create (must not exist)')
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument('--scene', choices=SCENE_NAMES)
    source.add_argument('--image', metavar='PATH',
                        help='a photograph as the scene (a file, or skimage:NAME)')
    parser.add_argument('--recording', default='vev', choices=RECORDINGS,
                        help='sev: static camera, vev: vibrating, oracle: vev with the true '
                             'motion removed (default vev)')
    parser.add_argument('--seconds', type=float, default=1.0)
    parser.add_argument('--resolution', type=_resolution, default=(1280, 720), metavar='WxH',
                        help='sensor size (default 1280x720, IMX636 with a 5 mm lens)')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--distortion', action='store_true',
                        help='apply the IMX636 calibration radtan distortion')
    parser.add_argument('--scene-motion', choices=SCENE_MOTIONS,
                        help='override the scene default (robot / robot_fast / static)')
    parser.add_argument('--scene-frequency', type=float, default=10.0, metavar='HZ',
                        help='circle scene: object frequency (default 10)')
    parser.add_argument('--depth-ratio', type=float, default=0.5,
                        help='stagger and side_by_side scenes: Z_near / Z_far (default 0.5)')
    parser.add_argument('--voltage', type=float, default=2.0, help='motor voltage (default 2.0)')
    parser.add_argument('--frequency', type=float, metavar='HZ',
                        help='vibration frequency instead of the motor model')
    parser.add_argument('--amplitude', type=float, nargs=2, metavar=('AX', 'AY'),
                        help='image amplitude (px) on the reference plane')
    parser.add_argument('--phase', type=float, nargs=2, metavar=('PX', 'PY'),
                        help='vibration phases (rad)')
    parser.add_argument('--transient', action='store_true', help='simulate the motor start-up')
    parser.add_argument('--drift', type=float, default=0.0, metavar='HZ_PER_S',
                        help='slow frequency drift (battery sag when negative)')
    parser.add_argument('--harmonics', type=float, nargs='+', default=(), metavar='R',
                        help='relative amplitudes of harmonics 2, 3, ...')
    parser.add_argument('--harmonic-phases', type=float, nargs='+', default=(), metavar='PSI',
                        help='phase offsets (rad) of harmonics 2, 3, ... (default 0)')
    parser.add_argument('--frequency-step', type=float, nargs=2, metavar=('T', 'HZ'),
                        help='step the motor at T s to the voltage that spins it at HZ')
    parser.add_argument('--contrast', type=float, default=0.25,
                        help='ON and OFF contrast threshold (log units, default 0.25)')
    parser.add_argument('--noise-hz', type=float, default=0.05,
                        help='background activity per pixel and polarity (default 0.05 Hz)')
    parser.add_argument('--threads', type=int, default=2)
    parser.add_argument('--start-ns', type=int, default=DEFAULT_START_NS,
                        help='bag time of sensor time 0 (ns since the epoch)')
    parser.add_argument('--json', action='store_true',
                        help='print the ground truth (without the sampled arrays) as JSON')


def _config(args):
    """Build the SimulationConfig of ``args``."""
    from vibes_ros.core.simulation import SensorConfig, SimulationConfig

    width, height = args.resolution
    sensor = SensorConfig(contrast_on=args.contrast, contrast_off=args.contrast,
                          noise_on_hz=args.noise_hz, noise_off_hz=args.noise_hz)
    scene, scene_motion = args.scene, args.scene_motion
    if args.image:
        import numpy as np

        from vibes_ros.core.simulation import CameraModel, image_scene, load_image
        camera = CameraModel.for_resolution(width, height, args.distortion)
        rng = np.random.default_rng(np.random.SeedSequence(args.seed).spawn(1)[0])
        scene = image_scene(load_image(args.image), camera, rng, args.seconds,
                            scene_motion=scene_motion or 'static',
                            name=pathlib.Path(args.image).stem.replace('skimage:', ''))
        scene_motion = None
    return SimulationConfig(
        scene=scene, recording=args.recording, seconds=args.seconds, width=width,
        height=height, seed=args.seed, distortion=args.distortion, scene_motion=scene_motion,
        scene_frequency_hz=args.scene_frequency, depth_ratio=args.depth_ratio,
        voltage_v=args.voltage, frequency_hz=args.frequency,
        amplitude_px=tuple(args.amplitude) if args.amplitude else None,
        phase_rad=tuple(args.phase) if args.phase else None, startup_transient=args.transient,
        frequency_drift_hz_s=args.drift, harmonics=tuple(args.harmonics),
        harmonic_phases=tuple(args.harmonic_phases),
        frequency_step=tuple(args.frequency_step) if args.frequency_step else None,
        sensor=sensor, threads=args.threads)


def _camera_info(types, camera, stamp_ns, make_header):
    """Return the CameraInfo record of ``camera`` (a truth camera dict)."""
    import numpy as np

    fx, fy, cx, cy = camera['fx'], camera['fy'], camera['cx'], camera['cy']
    distortion = camera['distortion'] or [0.0] * 5
    return types['sensor_msgs/msg/CameraInfo'](
        header=make_header(stamp_ns, FRAME_ID, True), height=camera['height'],
        width=camera['width'], distortion_model='plumb_bob', d=np.array(distortion, float),
        k=np.array([fx, 0, cx, 0, fy, cy, 0, 0, 1], float),
        r=np.eye(3).ravel(), p=np.array([fx, 0, cx, 0, 0, fy, cy, 0, 0, 0, 1, 0], float),
        binning_x=0, binning_y=0,
        roi=types['sensor_msgs/msg/RegionOfInterest'](x_offset=0, y_offset=0, height=0,
                                                      width=0, do_rectify=False))


class TruthWriter:
    """Write the ground-truth topics of a recording into an open BagWriter."""

    VECTOR = 'geometry_msgs/msg/Vector3Stamped'
    ARRAY = 'std_msgs/msg/Float64MultiArray'

    def __init__(self, bag, truth, start_ns):
        """Declare the topics on ``bag`` for ``truth``; bag time of sensor time 0 is start_ns."""
        from msg_adapters.typestore import get_typestore, make_header

        self.bag, self.truth, self.start_ns = bag, truth, start_ns
        self.types = get_typestore().types
        self.make_header = make_header
        self.sampled = {'displacement': self.VECTOR, 'velocity': self.VECTOR,
                        'image_displacement': self.VECTOR, 'omega': 'std_msgs/msg/Float64'}
        self.once = {'amplitude_px': self.ARRAY, 'phase': self.VECTOR, 'motor': self.ARRAY,
                     'json': 'std_msgs/msg/String'}
        for name, msgtype in {**self.sampled, **self.once}.items():
            bag.add_topic(f'{TRUTH_PREFIX}/{name}', msgtype)
        self.next_sample = 0
        self.image_displacement = truth.sample_displacement_m * [
            truth.camera['fx'] / truth.planes[truth.reference_plane].depth_m,
            truth.camera['fy'] / truth.planes[truth.reference_plane].depth_m]

    def _vector(self, stamp_ns, x, y, z=0.0):
        """Return a Vector3Stamped record."""
        return self.types[self.VECTOR](
            header=self.make_header(stamp_ns, FRAME_ID, True),
            vector=self.types['geometry_msgs/msg/Vector3'](x=float(x), y=float(y), z=float(z)))

    def _array(self, values, labels):
        """Return a Float64MultiArray record with one dimension per (label, size)."""
        import numpy as np

        dims, stride = [], int(np.prod([size for _, size in labels]))
        for label, size in labels:
            dims.append(self.types['std_msgs/msg/MultiArrayDimension'](
                label=label, size=size, stride=stride))
            stride //= size
        layout = self.types['std_msgs/msg/MultiArrayLayout'](dim=dims, data_offset=0)
        return self.types[self.ARRAY](layout=layout, data=np.asarray(values, dtype=float))

    def write_static(self, truth_json):
        """Write the once-only topics at the bag start."""
        truth, stamp = self.truth, self.start_ns
        planes = [value for plane in truth.planes for value in plane.amplitude_px]
        self.bag.write(f'{TRUTH_PREFIX}/amplitude_px', stamp,
                       self._array(planes, [('plane', len(truth.planes)), ('axis_xy', 2)]))
        self.bag.write(f'{TRUTH_PREFIX}/phase', stamp, self._vector(stamp, *truth.phase_rad))
        self.bag.write(f'{TRUTH_PREFIX}/motor', stamp, self._array(
            [truth.motor_voltage_v, truth.motor_current_a, truth.motor_omega_rad_s],
            [('voltage_v,current_a,omega_rad_s', 3)]))
        self.bag.write(f'{TRUTH_PREFIX}/json', stamp,
                       self.types['std_msgs/msg/String'](data=truth_json))

    def write_until(self, t_ns):
        """Write the sampled topics for every sample time <= ``t_ns`` not yet written."""
        truth = self.truth
        while (self.next_sample < truth.sample_t_ns.size
               and truth.sample_t_ns[self.next_sample] <= t_ns):
            i = self.next_sample
            stamp = self.start_ns + int(truth.sample_t_ns[i])
            self.bag.write(f'{TRUTH_PREFIX}/displacement', stamp,
                           self._vector(stamp, *truth.sample_displacement_m[i]))
            self.bag.write(f'{TRUTH_PREFIX}/velocity', stamp,
                           self._vector(stamp, *truth.sample_velocity_m_s[i]))
            self.bag.write(f'{TRUTH_PREFIX}/image_displacement', stamp,
                           self._vector(stamp, *self.image_displacement[i]))
            self.bag.write(f'{TRUTH_PREFIX}/omega', stamp, self.types['std_msgs/msg/Float64'](
                data=float(truth.sample_omega_rad_s[i])))
            self.next_sample += 1


def write_simulation_bag(simulator, out_bag, start_ns=DEFAULT_START_NS, progress=True):
    """Run ``simulator`` into the bag folder ``out_bag`` and its ground_truth.json; return stats.

    Empty 1 ms windows produce no packet (a driver sends nothing without events).
    """
    from msg_adapters.bags import BagWriter
    from msg_adapters.event_packet import PacketWriter
    from msg_adapters.typestore import CAMERA_INFO, EVENT_PACKET, get_typestore, make_header
    from vibes_ros.cli.progress import progress_bar
    from vibes_ros.core.simulation.truth import GROUND_TRUTH_FILE

    truth = simulator.ground_truth
    truth_json = truth.to_json()
    camera = simulator.camera
    packets = PacketWriter(camera.width, camera.height, 'evt3', FRAME_ID)
    chunk_ns = simulator.config.chunk_ns
    bar = progress_bar(total=round(simulator.config.seconds * 1e3), unit='ms',
                       disable=None if progress else True, desc='simulate')
    with BagWriter(out_bag) as bag:
        bag.add_topic(EVENTS_TOPIC, EVENT_PACKET)
        bag.add_topic(CAMERA_INFO_TOPIC, CAMERA_INFO)
        bag.write(CAMERA_INFO_TOPIC, start_ns, _camera_info(get_typestore().types,
                                                            truth.camera, start_ns, make_header))
        truths = TruthWriter(bag, truth, start_ns)
        truths.write_static(truth_json)
        t_start = 0
        for chunk in simulator.chunks():
            t_stop = min(t_start + chunk_ns, round(simulator.config.seconds * 1e9))
            truths.write_until(t_stop)
            if chunk.size:
                packet = packets.pack(chunk, start_ns + t_start, record=True)
                bag.write(EVENTS_TOPIC, start_ns + t_stop, packet)
            bar.update(round((t_stop - t_start) / 1e6))
            t_start = t_stop
        truths.write_until(t_start)
    bar.close()
    (pathlib.Path(out_bag) / GROUND_TRUTH_FILE).write_text(truth_json)
    return simulator.stats


def summary(truth, stats, out_bag):
    """Return the --json summary: ground truth without the sampled arrays, plus run figures."""
    data = {key: value for key, value in truth.to_dict().items()
            if not key.startswith('sample_') or key == 'sample_rate_hz'}
    data['bag'] = str(out_bag)
    data['stats'] = {'events': stats.events, 'signal_events': stats.signal_events,
                     'noise_events': stats.noise_events,
                     'refractory_dropped': stats.refractory_dropped,
                     'oracle_dropped': stats.oracle_dropped,
                     'render_samples': stats.render_samples, 'wall_s': stats.wall_s,
                     'mev_per_s': stats.mev_per_s, 'render_samples_per_s': stats.samples_per_s}
    return data


def run(args):
    """Simulate and write the bag."""
    from msg_adapters.bags import BagError
    from vibes_ros.core.simulation import Simulator

    if args.out_bag.exists():
        raise CommandError(f'{args.out_bag} exists already; choose a new bag folder')
    try:
        simulator = Simulator(_config(args))
    except ValueError as error:     # SceneError, SimulationConfigError, MotorModelError
        raise CommandError(str(error)) from error
    try:
        stats = write_simulation_bag(simulator, args.out_bag, args.start_ns)
    except BagError as error:
        raise CommandError(str(error)) from error
    if args.json:
        print(json.dumps(summary(simulator.ground_truth, stats, args.out_bag), sort_keys=True))
    else:
        print(f'{args.out_bag}: {stats.events} events ({stats.noise_events} noise) in '
              f'{args.seconds} s; {stats.mev_per_s:.2f} Mev/s, '
              f'{stats.samples_per_s:.0f} render samples/s')
    return 0
