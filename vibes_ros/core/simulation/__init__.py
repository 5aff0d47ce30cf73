"""Ground-truth simulator of a vibrating event camera (ROS-free).

API (stable)::

    from vibes_ros.core.simulation import SimulationConfig, Simulator, simulate

    config = SimulationConfig(scene='checkerboard', recording='vev', seconds=1.0,
                              width=640, height=480, seed=0)
    recording = simulate(config)          # Recording(events, ground_truth, stats)
    recording.events                      # EVENT_DTYPE, time-ordered, t in ns from 0
    truth = recording.ground_truth        # GroundTruth (truth.py)

    simulator = Simulator(config)         # streaming: same events, chunk by chunk
    for chunk in simulator.chunks():      # one EVENT_DTYPE array per config.chunk_ns (1 ms)
        ...
    simulator.ground_truth, simulator.stats, simulator.render(t_ns)   # log-intensity frame
    join_events(chunks)                   # concatenate with zeroed padding (deterministic
                                          # bytes; np.concatenate leaves padding undefined)
    recording, oracle = simulate_with_oracle(config)   # V-EV and its oracle from one run
    image_scene(load_image('photo.png'), config.camera_model(), rng)   # a photograph as scene
    load_ground_truth(bag_folder)         # GroundTruth of a `vibes simulate` bag
    simulator.inverse_depth_map()         # per-pixel ground truth: 1/Z (1/m) seen at rest

``Recording.stats`` / ``Simulator.stats`` (SimulationStats): events, signal_events,
noise_events, refractory_dropped, oracle_dropped, render_samples, chunks, wall_s, mev_per_s,
samples_per_s.

``SimulationConfig`` fields (all keyword, frozen):

- ``scene``: 'logo' | 'checkerboard' | 'pattern' | 'circle' | 'stagger' | 'side_by_side' |
  'three_planes' | 'tilted', or a :class:`~vibes_ros.core.simulation.scenes.Scene`;
  ``scene_motion``: 'robot' | 'robot_fast' | 'static' | None (scene default: robot for
  logo/checkerboard, robot_fast for pattern, static for the others); ``scene_frequency_hz``
  (circle object, 10), ``circle_radius_px`` (None: 1.5 % of the height), ``depth_ratio``
  (stagger and side_by_side Z_near / Z_far, 0.5). side_by_side: the left half of the view near,
  the right half far; three_planes: thirds at 0.5, 0.7 and 1.0 of the far depth; tilted: one
  plane whose inverse depth falls linearly from 1.25 to 0.75 of its centre's, left to right.
- ``recording``: 'sev' (static camera) | 'vev' (vibrating) | 'oracle' (vev with each event's true
  image motion removed). The three share scene, scene motion, threshold mismatch and noise for a
  seed.
- ``seconds`` (1.0), ``width`` x ``height`` (1280 x 720), ``seed`` (0), ``distortion`` (False:
  radtan of the IMX636 calibration when True), ``camera`` (a CameraModel overriding all that).
- Vibration: ``voltage_v`` (2.0 V through DcMotor ``motor`` and MassSpringDamper ``mount``);
  overrides ``frequency_hz`` (Hz), ``amplitude_px`` ((x, y) px on the reference plane),
  ``phase_rad`` ((x, y)); ``startup_transient`` (False), ``frequency_drift_hz_s`` (0.0),
  ``harmonics`` ((r_2, r_3, ...)).
- Sensor: ``sensor`` = SensorConfig(contrast_on, contrast_off, contrast_sigma, contrast_min,
  refractory_ns, noise_on_hz, noise_off_hz, noise_rate_sigma).
- Rendering: ``max_motion_px`` (0.2: largest image motion between render samples),
  ``chunk_ns`` (1 ms), ``threads`` (2), ``texels_per_px`` (2.0), ``ground_truth_rate_hz`` (1000).

``GroundTruth`` (units: ns, m, s, rad, px, V, A):
``recording, scene, scene_motion, seed, seconds, camera`` (dict fx fy cx cy width height
distortion), ``sensor`` (dict), ``vibrating, compensated, omega_rad_s, omega_rate_rad_s2,
amplitude_m (x, y), phase_rad (x, y)`` with d_i(t) = A_i cos(omega t + rate t^2 / 2 + phi_i),
``frequency_hz`` (property), ``harmonics, harmonic_phase_rad, startup_transient, motor_voltage_v,
motor_voltage_slope_v_s, motor_current_a, motor_omega_rad_s, planes`` (PlaneTruth name, depth_m,
amplitude_px (x, y) = f A / Z), ``reference_plane, scene_frequency_hz, depth_ratio,
static_intervals_ns`` ((start, stop) where nothing in the scene moves), ``sample_rate_hz,
sample_t_ns, sample_displacement_m (N, 2), sample_velocity_m_s (N, 2), sample_omega_rad_s``;
methods ``displacement_m(t_ns)``, ``velocity_m_s(t_ns)``, ``pixel_displacement(t_ns, plane)``,
``to_dict() / to_json() / from_dict() / from_json()``. An S-EV truth has ``vibrating`` False and
zero motion; an oracle truth describes the motion that was removed.
"""

import importlib

#: Public name -> module that defines it (imported on first use, so the CLI starts fast).
_EXPORTS = {
    'CameraModel': 'camera', 'GroundTruth': 'truth', 'PlaneTruth': 'truth',
    'load_ground_truth': 'truth', 'Plane': 'scenes', 'Scene': 'scenes', 'build_scene': 'scenes',
    'SensorConfig': 'sensor', 'Recording': 'simulator', 'SimulationConfig': 'simulator',
    'SimulationConfigError': 'simulator', 'SimulationStats': 'simulator',
    'Simulator': 'simulator', 'join_events': 'simulator', 'simulate': 'simulator',
    'simulate_with_oracle': 'simulator', 'image_scene': 'scenes', 'load_image': 'scenes',
    'RECORDINGS': 'names', 'SCENE_MOTIONS': 'names', 'SCENE_NAMES': 'names',
}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    """Import the public ``name`` from its module on first access."""
    module = _EXPORTS.get(name)
    if module is None:
        message = f'module {__name__!r} has no attribute {name!r}'
        raise AttributeError(message)
    return getattr(importlib.import_module(f'{__name__}.{module}'), name)
