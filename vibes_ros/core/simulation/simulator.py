"""The simulation driver: scene + camera vibration + sensor -> time-ordered event chunks."""

import concurrent.futures
import dataclasses
import math
import time

import numpy as np

from vibes_ros.core.events import empty_events, join_events
from vibes_ros.core.motor_model import (DcMotor, MassSpringDamper, MotorState,
                                        integrate_vibration, steady_vibration)
from vibes_ros.core.simulation.camera import CameraModel
from vibes_ros.core.simulation.motion import HarmonicVibration, NoVibration, SampledVibration
from vibes_ros.core.simulation.names import RECORDINGS
from vibes_ros.core.simulation.scenes import DEFAULT_SCENE_MOTION, Scene, build_scene
from vibes_ros.core.simulation.sensor import (
    PixelState, SensorConfig, background_activity, generate_events, noise_rates, pack_planes,
    pixel_thresholds, render_log_intensity)
from vibes_ros.core.simulation.truth import GroundTruth, PlaneTruth

#: Sub-steps per chunk at which the motion is checked to choose the render rate.
MOTION_CHECKS_PER_CHUNK = 16
#: The sensor clock: IMX636-class sensors (EVT 3.0) stamp events in whole microseconds.
SENSOR_CLOCK_NS = 1000
#: Render samples rendered together (the render buffer holds this many values per pixel).
SAMPLES_PER_BATCH = 16


class SimulationConfigError(ValueError):
    """A simulation setting is out of range or contradicts another."""


@dataclasses.dataclass(frozen=True, eq=False)
class SimulationConfig:
    """All settings of one simulated recording (keyword arguments; defaults = a real run).

    Vibration: by default the motor model at ``voltage_v`` drives the mount (``motor``,
    ``mount``). ``frequency_hz`` replaces the motor speed, ``amplitude_px`` (x, y) the image
    amplitude on the scene's reference plane, ``phase_rad`` (x, y) the phases; each override is
    independent. ``startup_transient`` integrates the spin-up from rest; ``frequency_drift_hz_s``
    is a slow linear drift (battery sag: a voltage ramp on the motor path); ``harmonics`` add
    r_k of the k-th harmonic (k = 2, 3, ...) with phase offsets ``harmonic_phases`` (psi_k);
    ``frequency_step`` = (t_s, hz) steps the motor voltage at ``t_s`` to the one that spins it
    at ``hz``: the motor model integrates the change of speed.
    """

    scene: object = 'checkerboard'
    recording: str = 'vev'
    seconds: float = 1.0
    width: int = 1280
    height: int = 720
    seed: int = 0
    distortion: bool = False
    camera: CameraModel = None
    scene_motion: str = None
    scene_frequency_hz: float = 10.0
    circle_radius_px: float = None
    depth_ratio: float = 0.5
    voltage_v: float = 2.0
    frequency_hz: float = None
    amplitude_px: tuple = None
    phase_rad: tuple = None
    startup_transient: bool = False
    frequency_drift_hz_s: float = 0.0
    harmonics: tuple = ()
    harmonic_phases: tuple = ()
    frequency_step: tuple = None
    motor: DcMotor = DcMotor()
    mount: MassSpringDamper = MassSpringDamper()
    sensor: SensorConfig = SensorConfig()
    max_motion_px: float = 0.2
    chunk_ns: int = 1_000_000
    threads: int = 2
    texels_per_px: float = 2.0
    ground_truth_rate_hz: float = 1000.0

    def __post_init__(self):
        """Reject settings out of range."""
        checks = [
            (self.recording in RECORDINGS,
             f'recording must be one of {", ".join(RECORDINGS)}, got {self.recording!r}'),
            (self.seconds > 0, f'seconds must be positive, got {self.seconds}'),
            (self.max_motion_px > 0, f'max_motion_px must be positive, got {self.max_motion_px}'),
            (self.chunk_ns >= 1000, f'chunk_ns must be >= 1000, got {self.chunk_ns}'),
            (self.threads >= 1, f'threads must be >= 1, got {self.threads}'),
            (self.frequency_hz is None or self.frequency_hz > 0,
             f'frequency_hz must be positive, got {self.frequency_hz}'),
            (self.amplitude_px is None or (len(self.amplitude_px) == 2
                                           and min(self.amplitude_px) >= 0),
             f'amplitude_px needs two values >= 0, got {self.amplitude_px}'),
            (self.phase_rad is None or len(self.phase_rad) == 2,
             f'phase_rad needs two values, got {self.phase_rad}'),
            (not (self.phase_rad is not None and self.integrates_motion),
             'phase_rad cannot be set with startup_transient or frequency_drift_hz_s '
             '(the integrated motion fixes the phases)'),
            (self.ground_truth_rate_hz > 0, 'ground_truth_rate_hz must be positive'),
            (len(self.harmonic_phases) <= len(self.harmonics),
             f'harmonic_phases holds more offsets ({len(self.harmonic_phases)}) than there are '
             f'harmonics ({len(self.harmonics)})'),
            (self.frequency_step is None or (len(self.frequency_step) == 2
                                             and 0 < self.frequency_step[0] < self.seconds
                                             and self.frequency_step[1] > 0),
             f'frequency_step needs (t_s, hz) with 0 < t_s < seconds and hz > 0, got '
             f'{self.frequency_step}'),
        ]
        for ok, message in checks:
            if not ok:
                raise SimulationConfigError(message)

    @property
    def integrates_motion(self):
        """Return whether the vibration is integrated numerically (transient, drift, step)."""
        return (self.startup_transient or self.frequency_drift_hz_s != 0
                or self.frequency_step is not None)

    def camera_model(self):
        """Return the camera: ``camera`` if given, else the IMX636 model at the resolution."""
        if self.camera is not None:
            return self.camera
        return CameraModel.for_resolution(self.width, self.height, self.distortion)


@dataclasses.dataclass
class SimulationStats:
    """Counters and timing of one simulation run."""

    events: int = 0
    signal_events: int = 0
    noise_events: int = 0
    refractory_dropped: int = 0
    oracle_dropped: int = 0
    render_samples: int = 0
    chunks: int = 0
    #: Seconds spent simulating (not counting the consumer between chunks).
    wall_s: float = 0.0

    @property
    def mev_per_s(self):
        """Return generated events per wall-clock second, in millions."""
        return self.events / self.wall_s / 1e6 if self.wall_s > 0 else 0.0

    @property
    def samples_per_s(self):
        """Return render samples (full frames) per wall-clock second."""
        return self.render_samples / self.wall_s if self.wall_s > 0 else 0.0


@dataclasses.dataclass
class Recording:
    """All events of one simulated recording with its ground truth and run statistics."""

    events: np.ndarray
    ground_truth: GroundTruth
    stats: SimulationStats


class Simulator:
    """One simulated recording; iterate :meth:`chunks` for time-ordered EVENT_DTYPE arrays.

    S-EV, V-EV and oracle simulators built from configs that differ only in ``recording`` share
    the scene, scene motion, sensor mismatch and noise (all drawn from ``seed``).
    """

    def __init__(self, config):
        """Build scene, motion, sensor and ground truth of ``config`` (no events yet)."""
        self.config = config
        self.camera = config.camera_model()
        scene_seed, sensor_seed, self._noise_seed = np.random.SeedSequence(config.seed).spawn(3)
        scene_rng = np.random.default_rng(scene_seed)
        if isinstance(config.scene, Scene):
            self.scene = config.scene
            scene_motion = config.scene_motion or 'custom'
        else:
            self.scene = build_scene(
                config.scene, self.camera, scene_rng, config.seconds,
                scene_motion=config.scene_motion, scene_frequency_hz=config.scene_frequency_hz,
                circle_radius_px=config.circle_radius_px, depth_ratio=config.depth_ratio,
                texels_per_px=config.texels_per_px)
            scene_motion = config.scene_motion or DEFAULT_SCENE_MOTION[config.scene]
        # a motor that cannot turn (0 V) leaves the camera still, whatever the recording
        spinning = (config.frequency_hz is not None
                    or config.voltage_v > config.motor.start_voltage_v)
        if spinning:
            self._true_vibration, steady, motor_state, slope = self._build_vibration()
        else:
            self._true_vibration, steady, slope = NoVibration(), None, 0.0
            motor_state = MotorState(float(config.voltage_v), 0.0, 0.0)
        vibrating = config.recording != 'sev' and spinning
        self.vibration = self._true_vibration if vibrating else NoVibration()
        self.ideal_x, self.ideal_y = self.camera.ideal_pixel_map()
        pixel_count = self.ideal_x.size
        sensor_rng = np.random.default_rng(sensor_seed)
        self.c_on, self.c_off = pixel_thresholds(config.sensor, pixel_count, sensor_rng)
        self.noise_on_hz, self.noise_off_hz = noise_rates(config.sensor, pixel_count, sensor_rng)
        self.planes = pack_planes([plane.texture for plane in self.scene.planes],
                                  [plane.texels_per_px for plane in self.scene.planes],
                                  self.scene.background)
        self._depth_scale = np.array([[self.camera.fx / plane.depth_m,
                                       self.camera.fy / plane.depth_m]
                                      for plane in self.scene.planes])
        self._corners = np.array([[self.ideal_x.min(), self.ideal_y.min()],
                                  [self.ideal_x.max(), self.ideal_y.min()],
                                  [self.ideal_x.min(), self.ideal_y.max()],
                                  [self.ideal_x.max(), self.ideal_y.max()]])
        self.ground_truth = self._ground_truth(steady, motor_state, slope, vibrating,
                                               scene_motion)
        self.stats = SimulationStats()

    # Motion -------------------------------------------------------------------------------------

    def _build_vibration(self):
        """Return (true vibration model, steady description, motor state, voltage slope)."""
        config = self.config
        motor, mount = config.motor, config.mount
        if config.frequency_hz is not None:
            voltage = motor.voltage_for_speed(2 * math.pi * config.frequency_hz)
        else:
            voltage = config.voltage_v
        steady = steady_vibration(voltage, motor, mount)
        omega = steady.omega_rad_s
        scale = np.ones(2)
        if config.amplitude_px is not None:
            depth = self.scene.planes[self.scene.reference_plane].depth_m
            wanted = np.asarray(config.amplitude_px, dtype=float) * depth / np.array(
                [self.camera.fx, self.camera.fy])
            scale = np.divide(wanted, steady.amplitude_m)
        amplitude = tuple(float(a) for a in np.asarray(steady.amplitude_m) * scale)
        phase = tuple(float(p) for p in (config.phase_rad or steady.phase_rad))
        omega_rate = 2 * math.pi * config.frequency_drift_hz_s
        # d omega / d V of the steady motor, to turn a frequency drift into a voltage ramp.
        slope = omega_rate * (motor.voltage_for_speed(1.0) - motor.voltage_for_speed(0.0))
        harmonics = (tuple(config.harmonics), tuple(config.harmonic_phases))
        if not config.integrates_motion:
            model = HarmonicVibration(omega, amplitude, phase, 0.0, *harmonics)
            return model, (omega, amplitude, phase, 0.0), steady.motor, 0.0
        if config.startup_transient:
            initial = None
        else:
            initial = [0.0, omega,
                       steady.amplitude_m[0] * math.cos(steady.phase_rad[0]),
                       -steady.amplitude_m[0] * omega * math.sin(steady.phase_rad[0]),
                       steady.amplitude_m[1] * math.cos(steady.phase_rad[1]),
                       -steady.amplitude_m[1] * omega * math.sin(steady.phase_rad[1])]
        step_s = 1e-5
        if config.frequency_step is None:
            _, states = integrate_vibration(config.seconds + 2 * step_s, voltage, motor, mount,
                                            slope, step_s, initial)
        else:
            t_step, hz = config.frequency_step
            steps = int(round(t_step / step_s))
            _, before = integrate_vibration(steps * step_s, voltage, motor, mount, slope,
                                            step_s, initial)
            stepped = motor.voltage_for_speed(2 * math.pi * hz) + slope * steps * step_s
            _, after = integrate_vibration(config.seconds - steps * step_s + 2 * step_s, stepped,
                                           motor, mount, slope, step_s, before[-1])
            states = np.concatenate([before[:-1], after])
        states[:, 2:4] *= scale[0]
        states[:, 4:6] *= scale[1]
        if config.startup_transient:
            # Steady phases refer to the shaft angle the spin-up settles to: theta - omega t.
            end = states.shape[0] - 1
            shaft = states[end, 0] - omega * end * step_s - 0.5 * omega_rate * (end * step_s) ** 2
            settled = steady_vibration(voltage, motor, mount, shaft_angle_rad=shaft)
            phase = tuple(float(p) for p in settled.phase_rad)
        model = SampledVibration(step_s, states, amplitude, phase, *harmonics)
        return model, (omega, amplitude, phase, omega_rate), steady.motor, slope

    def _ground_truth(self, steady, motor_state, slope, vibrating, scene_motion):
        """Build the :class:`GroundTruth` of this recording."""
        config = self.config
        omega, amplitude, phase, omega_rate = steady if vibrating else (0.0, (0.0, 0.0),
                                                                        (0.0, 0.0), 0.0)
        planes = tuple(PlaneTruth(plane.name, float(plane.depth_m),
                                  (float(amplitude[0] * self.camera.fx / plane.depth_m),
                                   float(amplitude[1] * self.camera.fy / plane.depth_m)))
                       for plane in self.scene.planes)
        step_ns = 1e9 / config.ground_truth_rate_hz
        sample_t_ns = np.round(np.arange(0, config.seconds * 1e9 + step_ns / 2, step_ns)
                               ).astype(np.int64)
        t_s = sample_t_ns * 1e-9
        return GroundTruth(
            recording=config.recording, scene=self.scene.name, scene_motion=scene_motion,
            seed=int(config.seed), seconds=float(config.seconds), camera=self.camera.to_dict(),
            sensor=config.sensor.to_dict(), vibrating=vibrating,
            compensated=config.recording == 'oracle', omega_rad_s=float(omega),
            omega_rate_rad_s2=float(omega_rate), amplitude_m=tuple(amplitude),
            phase_rad=tuple(phase), harmonics=tuple(config.harmonics) if vibrating else (),
            harmonic_phase_rad=tuple(config.harmonic_phases) if vibrating else (),
            startup_transient=bool(config.startup_transient and vibrating),
            motor_voltage_v=float(motor_state.voltage_v) if vibrating else 0.0,
            motor_voltage_slope_v_s=float(slope) if vibrating else 0.0,
            motor_current_a=float(motor_state.current_a) if vibrating else 0.0,
            motor_omega_rad_s=float(motor_state.omega_rad_s) if vibrating else 0.0,
            planes=planes, reference_plane=self.scene.reference_plane,
            scene_frequency_hz=self.scene.scene_frequency_hz, depth_ratio=self.scene.depth_ratio,
            static_intervals_ns=tuple((int(round(a * 1e9)), int(round(b * 1e9)))
                                      for a, b in self.scene.static_intervals(config.seconds)),
            sample_rate_hz=float(config.ground_truth_rate_hz), sample_t_ns=sample_t_ns,
            sample_displacement_m=self.vibration.displacement(t_s),
            sample_velocity_m_s=self.vibration.velocity(t_s),
            sample_omega_rad_s=self.vibration.omega(t_s), vibration=self.vibration)

    def transforms(self, t_ns):
        """Return (K, P, 6) pixel-to-texel maps of every plane at times ``t_ns``."""
        t_s = np.asarray(t_ns, dtype=float) * 1e-9
        displacement = self.vibration.displacement(t_s)
        out = np.empty((t_s.size, len(self.scene.planes), 6))
        for j, plane in enumerate(self.scene.planes):
            out[:, j] = plane.transforms(t_s, displacement * self._depth_scale[j])
        return out

    def gains(self, t_ns):
        """Return the global log-brightness offset at times ``t_ns``."""
        return self.scene.brightness_log_rate * np.asarray(t_ns, dtype=float) * 1e-9

    def render(self, t_ns):
        """Return the (height, width) log-intensity image the sensor sees at ``t_ns``."""
        log_image, _ = render_log_intensity(self.ideal_x, self.ideal_y, self.planes,
                                            self.transforms([t_ns])[0],
                                            float(self.gains([t_ns])[0]))
        return log_image.reshape(self.camera.height, self.camera.width)

    def sample_times(self, t_start_ns, t_stop_ns):
        """Return render times in (t_start_ns, t_stop_ns] so no pixel moves > max_motion_px.

        The motion is checked at sub-steps: the largest texel displacement (in image pixels) at
        the image corners and the brightness change (at most half the smallest threshold per
        sample) give a cumulative "work" curve; samples are spaced evenly along it.
        """
        checks = np.linspace(t_start_ns, t_stop_ns, MOTION_CHECKS_PER_CHUNK + 1)
        maps = self.transforms(checks)
        corners = np.einsum('kpij,cj->kpci', maps.reshape(maps.shape[:2] + (2, 3)),
                            np.column_stack([self._corners, np.ones(4)]))
        scales = np.array([plane.texels_per_px for plane in self.scene.planes])
        motion = np.linalg.norm(np.diff(corners, axis=0), axis=-1) / scales[None, :, None]
        moves = motion.max(axis=(1, 2)) / self.config.max_motion_px
        brightness = np.abs(np.diff(self.gains(checks))) / (0.5 * self.config.sensor.contrast_min)
        work = np.concatenate([[0.0], np.cumsum(np.maximum(moves, brightness))])
        count = int(math.ceil(work[-1] - 1e-9))
        if count <= 1:
            return np.array([float(t_stop_ns)])
        times = np.interp(np.arange(1, count + 1) * (work[-1] / count), work, checks)
        times[-1] = float(t_stop_ns)
        return np.unique(times)

    # Events -------------------------------------------------------------------------------------

    def chunks(self, progress=None, with_oracle=False):
        """Yield time-ordered EVENT_DTYPE arrays, one per ``chunk_ns`` window from t = 0.

        ``progress`` (optional) is called with the chunk's end time in ns after each chunk.
        ``with_oracle`` yields (events, the same events with the true motion removed) instead:
        a vibrating recording and its oracle from one run.
        """
        config = self.config
        self.stats = stats = SimulationStats()
        started = time.perf_counter()
        noise_rng = np.random.default_rng(self._noise_seed)
        noise_on, noise_off = np.cumsum(self.noise_on_hz), np.cumsum(self.noise_off_hz)
        initial, _ = render_log_intensity(self.ideal_x, self.ideal_y, self.planes,
                                          self.transforms([0.0])[0], float(self.gains([0.0])[0]))
        state = PixelState.start(initial, 0.0)
        plane_map = np.full(self.ideal_x.size, self.scene.reference_plane, dtype=np.int8)
        total_ns = int(round(config.seconds * 1e9))
        bands = np.linspace(0, self.ideal_x.size, config.threads + 1).astype(np.int64)
        with concurrent.futures.ThreadPoolExecutor(max_workers=config.threads) as pool:
            t_start = 0
            while t_start < total_ns:
                t_stop = min(t_start + config.chunk_ns, total_ns)
                times = self.sample_times(t_start, t_stop)
                batches = []
                # Fast motion needs many samples: render them in groups to bound memory.
                for first in range(0, times.size, SAMPLES_PER_BATCH):
                    group = times[first:first + SAMPLES_PER_BATCH]
                    previous = (self.transforms([state.t_ns])[0],
                                float(self.gains([state.t_ns])[0]))
                    jobs = [pool.submit(generate_events, state, self.ideal_x, self.ideal_y,
                                        self.planes, self.transforms(group), self.gains(group),
                                        group, self.c_on, self.c_off,
                                        config.sensor.refractory_ns, (int(a), int(b)), previous)
                            for a, b in zip(bands[:-1], bands[1:])]
                    batches.extend(job.result() for job in jobs)
                    state.t_ns = float(group[-1])
                pixel = np.concatenate([b.pixel for b in batches])
                t = np.concatenate([b.t for b in batches])
                p = np.concatenate([b.p for b in batches])
                plane = np.concatenate([b.plane for b in batches])
                plane_map[pixel] = plane
                noise_pixel, noise_t, noise_p = background_activity(
                    noise_on, noise_off, t_start, t_stop, noise_rng)
                stats.signal_events += pixel.size
                stats.noise_events += noise_pixel.size
                stats.refractory_dropped += sum(b.refractory_dropped for b in batches)
                stats.render_samples += times.size
                stats.chunks += 1
                crossings = (np.concatenate([pixel, noise_pixel]), np.concatenate([t, noise_t]),
                             np.concatenate([p, noise_p]),
                             np.concatenate([plane, plane_map[noise_pixel]]))
                events = self._assemble(*crossings, self.config.recording == 'oracle')
                stats.events += events.size
                if with_oracle:
                    events = (events, self._assemble(*crossings, True))
                # Only time spent here counts, not the consumer's between chunks.
                stats.wall_s += time.perf_counter() - started
                if progress is not None:
                    progress(t_stop)
                yield events
                started = time.perf_counter()
                t_start = t_stop

    def _assemble(self, pixel, t, p, plane, oracle):
        """Return time-sorted, sensor-clock stamped events (oracle: true image motion removed)."""
        order = np.argsort(t, kind='stable')
        pixel, t, p, plane = pixel[order], t[order], p[order], plane[order]
        stamp = (np.floor(t / SENSOR_CLOCK_NS) * SENSOR_CLOCK_NS).astype(np.int64)
        width, height = self.camera.width, self.camera.height
        if not oracle:
            events = empty_events(pixel.size)
            events['x'] = pixel % width
            events['y'] = pixel // width
            events['p'] = p
            events['t'] = stamp
            return events
        # Background (-1) is infinitely far: it does not move with the camera.
        depth_scale = np.vstack([self._depth_scale, np.zeros((1, 2))])
        shift = (self.vibration.displacement(t * 1e-9) * depth_scale[plane]
                 * self._tilt_scale(pixel, plane)[:, None])
        x_sensor, y_sensor = self.camera.distort(self.ideal_x[pixel] - shift[:, 0],
                                                 self.ideal_y[pixel] - shift[:, 1])
        x = np.rint(x_sensor)
        y = np.rint(y_sensor)
        keep = (x >= 0) & (x < width) & (y >= 0) & (y < height)
        self.stats.oracle_dropped += int(keep.size - keep.sum())
        events = empty_events(int(keep.sum()))
        events['x'] = x[keep]
        events['y'] = y[keep]
        events['p'] = p[keep]
        events['t'] = stamp[keep]
        return events

    def _tilt_scale(self, pixel, plane):
        """Return each pixel's inverse depth over its plane anchor's (1 off tilted planes)."""
        scale = np.ones(pixel.size)
        for j, scene_plane in enumerate(self.scene.planes):
            if any(scene_plane.tilt_per_px):
                on = plane == j
                scale[on] = scene_plane.inverse_depth_scale(self.ideal_x[pixel[on]],
                                                            self.ideal_y[pixel[on]])
        return scale

    def plane_map(self):
        """Return the (height, width) index of the plane each pixel sees at rest (-1: none)."""
        rest = np.stack([plane.transforms(np.zeros(1), np.zeros((1, 2)))[0]
                         for plane in self.scene.planes])
        _, plane = render_log_intensity(self.ideal_x, self.ideal_y, self.planes, rest)
        return plane.reshape(self.camera.height, self.camera.width)

    def inverse_depth_map(self):
        """Return the (height, width) inverse depth (1/m) of what each pixel sees at rest.

        Per-pixel ground truth of relative depth: 0 where the background (infinitely far)
        shows; a pixel's vibration amplitude over another's is the ratio of their values.
        """
        plane = self.plane_map().ravel()
        pixel = np.arange(self.ideal_x.size)
        inverse = np.zeros(self.ideal_x.size)
        seen = plane >= 0
        depths = np.array([p.depth_m for p in self.scene.planes])
        inverse[seen] = self._tilt_scale(pixel[seen], plane[seen]) / depths[plane[seen]]
        return inverse.reshape(self.camera.height, self.camera.width)


def simulate(config):
    """Run ``config`` to the end and return the :class:`Recording` (all events in memory)."""
    simulator = Simulator(config)
    events = join_events(list(simulator.chunks()))
    return Recording(events=events, ground_truth=simulator.ground_truth, stats=simulator.stats)


def simulate_with_oracle(config):
    """Return (the :class:`Recording` of ``config``, its oracle events) from one run."""
    simulator = Simulator(config)
    pairs = list(simulator.chunks(with_oracle=True))
    events = join_events([events for events, _ in pairs])
    oracle = join_events([removed for _, removed in pairs])
    return (Recording(events=events, ground_truth=simulator.ground_truth,
                      stats=simulator.stats), oracle)
