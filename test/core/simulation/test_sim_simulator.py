"""End-to-end behaviour of the simulator: physics checks, recordings, determinism, truth."""

import dataclasses
import math

import numpy as np
import pytest
from naive.simulation import profile_crossing
from scipy import ndimage

from vibes_ros.core.events import EVENT_DTYPE
from vibes_ros.core.motor_model import DcMotor
from vibes_ros.core.simulation import (SCENE_NAMES, GroundTruth, Plane, Scene, SensorConfig,
                                       SimulationConfig, SimulationConfigError, Simulator,
                                       join_events, simulate)
from vibes_ros.core.simulation.motion import ConstantVelocity
from vibes_ros.core.simulation.simulator import SENSOR_CLOCK_NS

QUIET = SensorConfig(contrast_sigma=0.0, refractory_ns=0, noise_on_hz=0.0, noise_off_hz=0.0)
SMALL = dict(width=64, height=48, seconds=0.1, threads=1)


def _count_image(events, width, height):
    return np.bincount(events['y'].astype(np.int64) * width + events['x'],
                       minlength=width * height)


def test_brightness_ramp_count_matches_log_contrast_theory():
    texture = np.full((200, 200), 0.4, dtype=np.float32)
    plane = Plane('grey', texture, 1.0, (32.0, 24.0), 2.0)
    scene = Scene('ramp', (plane,), brightness_log_rate=2.0)
    sensor = dataclasses.replace(QUIET, contrast_sigma=0.04)
    simulator = Simulator(SimulationConfig(scene=scene, recording='sev', sensor=sensor,
                                           width=64, height=48, seconds=0.5))
    events = join_events(list(simulator.chunks()))
    assert np.all(events['p'] == 1)
    counts = _count_image(events, 64, 48)
    # Log intensity rises by 2.0 * 0.5 = 1.0: each pixel fires floor(1.0 / C_on) times.
    expected = np.floor((1.0 - 1e-9) / simulator.c_on).astype(np.int64)
    np.testing.assert_array_equal(counts, expected)
    assert len(set(expected.tolist())) > 1
    # Event n of a pixel comes when the ramp has risen n C_on: t = n C_on / rate.
    first = np.full(64 * 48, np.iinfo(np.int64).max)
    np.minimum.at(first, events['y'].astype(np.int64) * 64 + events['x'], events['t'])
    # The sensor clock floors each crossing time to whole microseconds.
    crossing_ns = simulator.c_on / 2.0 * 1e9
    assert np.all(first <= crossing_ns + 2.0) and np.all(first > crossing_ns - SENSOR_CLOCK_NS)


def test_moving_edge_events_lie_on_the_true_trajectory():
    scale, velocity, anchor_x = 2.0, 200.0, 10.0
    columns = np.arange(240)
    row = np.where(columns < 119.5, 0.1, 0.9)
    row = ndimage.gaussian_filter1d(row, 1.5)
    texture = np.tile(row, (160, 1)).astype(np.float32)
    plane = Plane('edge', texture, 1.0, (anchor_x, 24.0), scale,
                  ConstantVelocity((velocity, 0.0)))
    simulator = Simulator(SimulationConfig(scene=Scene('edge', (plane,)),
                                           recording='sev', sensor=QUIET, **SMALL))
    initial = simulator.render(0)
    events = join_events(list(simulator.chunks()))
    centre = (texture.shape[1] - 1) / 2
    residuals = []
    for x in range(14, 27):
        column = events[(events['x'] == x) & (events['y'] == 20)]
        assert column.size == 8 and np.all(column['p'] == 0)
        levels = initial[20, x] - 0.25 * np.arange(1, column.size + 1)
        for level, t_ns in zip(levels, column['t']):
            edge_x = anchor_x + velocity * t_ns * 1e-9
            offset = (profile_crossing(row.astype(np.float32), level) - centre) / scale
            residuals.append(x - (edge_x + offset))
    assert np.abs(residuals).max() < 0.05


def _config(**overrides):
    base = dict(scene='checkerboard', scene_motion='static', amplitude_px=(1.5, 1.2),
                frequency_hz=50.0, seed=3, **SMALL)
    base.update(overrides)
    return SimulationConfig(**base)


def test_static_scene_sev_has_only_noise_while_vev_keeps_firing():
    sev = simulate(_config(recording='sev'))
    assert sev.stats.signal_events == 0
    assert sev.events.size == sev.stats.noise_events > 0
    quiet = simulate(_config(recording='sev', sensor=QUIET))
    assert quiet.events.size == 0
    vev = simulate(_config(recording='vev'))
    assert vev.stats.signal_events > 50 * sev.events.size
    windows = np.bincount(vev.events['t'] // 5_000_000, minlength=20)
    assert windows.min() > 0.2 * windows.mean()


def test_oracle_compensation_accumulates_to_a_sharper_image():
    vev = simulate(_config(recording='vev'))
    oracle = simulate(_config(recording='oracle'))
    assert oracle.ground_truth.compensated and not vev.ground_truth.compensated
    assert oracle.events.size == vev.events.size - oracle.stats.oracle_dropped
    np.testing.assert_array_equal(np.sort(oracle.events['t']), oracle.events['t'])
    sharp = _count_image(oracle.events, 64, 48).var()
    blurred = _count_image(vev.events, 64, 48).var()
    assert sharp > 1.5 * blurred


def test_same_seed_gives_same_bytes_and_streams_match_in_memory():
    first = simulate(_config(scene='logo', scene_motion='robot'))
    second = Simulator(_config(scene='logo', scene_motion='robot'))
    chunks = list(second.chunks())
    assert len(chunks) == 100
    assert first.events.dtype == EVENT_DTYPE
    assert join_events(chunks).tobytes() == first.events.tobytes()
    assert simulate(_config(scene='logo', scene_motion='robot', seed=4)).events.tobytes() \
        != first.events.tobytes()
    for index, chunk in enumerate(chunks):
        if chunk.size:
            assert index * 1_000_000 <= chunk['t'].min() and chunk['t'].max() < (index + 1) * 1e6


def test_recordings_share_noise_and_two_threads_equal_one():
    one = simulate(_config(recording='vev'))
    two = simulate(_config(recording='vev', threads=2))
    assert one.events.tobytes() == two.events.tobytes()
    sev = simulate(_config(recording='sev'))
    assert sev.stats.noise_events == one.stats.noise_events


def test_ground_truth_overrides_and_units():
    truth = simulate(_config(recording='vev', phase_rad=(0.3, -1.0))).ground_truth
    assert truth.frequency_hz == pytest.approx(50.0)
    reference = truth.planes[truth.reference_plane]
    assert reference.amplitude_px == pytest.approx((1.5, 1.2))
    displacement = truth.pixel_displacement(truth.sample_t_ns)
    np.testing.assert_allclose(displacement[:, 0], 1.5 * np.cos(
        2 * math.pi * 50.0 * truth.sample_t_ns * 1e-9 + 0.3), atol=1e-12)
    assert truth.motor_voltage_v == pytest.approx(
        (2 * math.pi * 50 * (0.00374 ** 2) + 3.75 * 0.0071 * 0.0031 * 9.80665) / 0.00374)
    wall = truth.planes[1]
    assert wall.amplitude_px[0] / reference.amplitude_px[0] == pytest.approx(
        reference.depth_m / wall.depth_m)
    sev = simulate(_config(recording='sev')).ground_truth
    assert not sev.vibrating and sev.omega_rad_s == 0 and np.all(sev.sample_displacement_m == 0)


def test_ground_truth_json_round_trip():
    truth = simulate(_config(startup_transient=True, amplitude_px=None,
                             frequency_hz=None)).ground_truth
    again = GroundTruth.from_json(truth.to_json())
    assert again.to_json() == truth.to_json()
    t_ns = np.linspace(3e6, 9e7, 777)
    exact = truth.displacement_m(t_ns)
    np.testing.assert_allclose(again.displacement_m(t_ns), exact,
                               atol=2e-3 * np.abs(exact).max())
    # The motor spins up from rest: the first millisecond barely moves.
    assert np.abs(truth.sample_displacement_m[:2]).max() < 0.05 * max(truth.amplitude_m)


def test_motor_path_defaults_follow_the_paper_model():
    board = Plane('board', np.full((8, 8), 0.5, np.float32), 0.4, (640.0, 360.0))
    truth = Simulator(SimulationConfig(scene=Scene('board', (board,)), width=1280, height=720,
                                       seconds=0.01)).ground_truth
    assert truth.motor_voltage_v == 2.0
    assert truth.camera['fx'] == pytest.approx(1047.56)
    assert truth.motor_omega_rad_s == pytest.approx(2.0 / 0.00374 - 3.75 / 0.00374 ** 2
                                                    * 0.0071 * 0.0031 * 9.80665)
    assert 0.5 < truth.planes[0].amplitude_px[0] < 5


def test_frequency_drift_and_harmonics_are_in_the_truth():
    truth = simulate(_config(frequency_drift_hz_s=-20.0, amplitude_px=None, frequency_hz=None,
                             harmonics=(0.05,))).ground_truth
    omega = truth.sample_omega_rad_s
    # The motor follows the voltage ramp with its first-order lag tau.
    tau, rate = DcMotor().time_constant_s, -2 * math.pi * 20.0
    assert truth.omega_rate_rad_s2 == pytest.approx(rate)
    lagged = rate * (0.1 - tau * (1 - math.exp(-0.1 / tau)))
    assert omega[-1] - omega[0] == pytest.approx(lagged, rel=0.02)
    assert truth.harmonics == (0.05,)


def test_application_scenes():
    circle = simulate(_config(scene='circle', recording='sev', scene_frequency_hz=15.0,
                              sensor=QUIET))
    assert circle.ground_truth.scene_frequency_hz == 15.0
    assert circle.events.size > 0 and circle.ground_truth.static_intervals_ns == ()
    stagger = Simulator(_config(scene='stagger', depth_ratio=0.33)).ground_truth
    near, far = stagger.planes
    assert near.depth_m / far.depth_m == pytest.approx(0.33)
    assert far.amplitude_px[1] / near.amplitude_px[1] == pytest.approx(0.33)


def test_distortion_keeps_oracle_events_on_the_sensor():
    oracle = simulate(_config(recording='oracle', distortion=True))
    assert oracle.events.size > 0
    assert oracle.events['x'].max() < 64 and oracle.events['y'].max() < 48


@pytest.mark.parametrize('overrides, match', [
    (dict(recording='both'), 'recording'),
    (dict(seconds=0), 'seconds'),
    (dict(amplitude_px=(1.0,)), 'amplitude_px'),
    (dict(phase_rad=(0.0, 0.0), startup_transient=True), 'phase_rad'),
])
def test_bad_configs_are_rejected(overrides, match):
    with pytest.raises(SimulationConfigError, match=match):
        _config(**overrides)


def test_start_up_transient_settles_onto_the_reported_steady_state():
    truth = Simulator(_config(seconds=0.6, startup_transient=True, frequency_hz=None,
                              amplitude_px=(2.0, 1.0))).ground_truth
    late = truth.sample_t_ns[truth.sample_t_ns > 0.45e9]
    t_s = late * 1e-9
    model = np.column_stack([
        a * np.cos(truth.omega_rad_s * t_s + phi)
        for a, phi in zip(truth.amplitude_m, truth.phase_rad)])
    np.testing.assert_allclose(truth.displacement_m(late), model,
                               atol=2e-3 * max(truth.amplitude_m))
    np.testing.assert_allclose(np.abs(truth.pixel_displacement(late)).max(axis=0), (2.0, 1.0),
                               rtol=0.01)


def test_fast_motion_is_rendered_in_bounded_batches():
    config = _config(scene='circle', recording='sev', scene_frequency_hz=100.0,
                     circle_radius_px=6.0, seconds=0.01, sensor=QUIET)
    simulator = Simulator(config)
    events = join_events(list(simulator.chunks()))
    # 6 px at 100 Hz moves 3.8 px per ms: at least 19 samples per 1 ms chunk.
    assert simulator.stats.render_samples >= 10 * 19
    assert np.all(np.diff(events['t']) >= 0) and events.size > 0


@pytest.mark.parametrize('scene', SCENE_NAMES)
def test_every_scene_builds_and_fires(scene):
    recording = simulate(_config(scene=scene, scene_motion=None, seconds=0.01))
    events = recording.events
    assert recording.stats.signal_events > 0
    assert events['x'].max() < 64 and events['y'].max() < 48
    assert recording.ground_truth.scene == scene
