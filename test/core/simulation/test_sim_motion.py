"""Vibration and scene-motion models, and the camera model."""

import math

import numpy as np
import pytest

from vibes_ros.core.motor_model import integrate_vibration, steady_vibration
from vibes_ros.core.simulation import CameraModel
from vibes_ros.core.simulation.camera import CameraModelError
from vibes_ros.core.simulation.motion import (CircleMotion, HarmonicVibration, KeyframeMotion,
                                              SampledVibration, robot_arm_motion)


def _numeric_rate(function, t, step=1e-7):
    return (function(t + step) - function(t - step)) / (2 * step)


def test_harmonic_vibration_velocity_is_the_derivative_of_displacement():
    model = HarmonicVibration(300.0, (1e-3, 5e-4), (0.2, -1.1), omega_rate_rad_s2=-40.0,
                              harmonics=(0.1, 0.02))
    t = np.linspace(0.0, 0.3, 101)
    np.testing.assert_allclose(model.velocity(t), _numeric_rate(model.displacement, t),
                               atol=1e-6 * 300 * 1e-3)
    np.testing.assert_allclose(model.omega(t), 300.0 - 40.0 * t)
    plain = HarmonicVibration(300.0, (1e-3, 5e-4), (0.2, -1.1))
    np.testing.assert_allclose(plain.displacement(t)[:, 1], 5e-4 * np.cos(300.0 * t - 1.1))


def test_sampled_vibration_interpolates_the_integration():
    steady = steady_vibration(2.0)
    omega = steady.omega_rad_s
    start = [0.0, omega,
             steady.amplitude_m[0] * math.cos(steady.phase_rad[0]),
             -steady.amplitude_m[0] * omega * math.sin(steady.phase_rad[0]),
             steady.amplitude_m[1] * math.cos(steady.phase_rad[1]),
             -steady.amplitude_m[1] * omega * math.sin(steady.phase_rad[1])]
    _, states = integrate_vibration(0.05, 2.0, step_s=1e-5, initial_state=start)
    model = SampledVibration(1e-5, states)
    closed = HarmonicVibration(omega, steady.amplitude_m, steady.phase_rad)
    t = np.random.default_rng(0).uniform(0, 0.05, 500)
    scale = max(steady.amplitude_m)
    np.testing.assert_allclose(model.displacement(t), closed.displacement(t), atol=1e-6 * scale)
    np.testing.assert_allclose(model.velocity(t), closed.velocity(t),
                               atol=1e-4 * scale * omega)


def test_keyframe_motion_pauses_and_minimum_jerk_moves():
    poses = ((0, 0, 0), (0, 0, 0), (30, -10, 0.1), (30, -10, 0.1))
    motion = KeyframeMotion((0.0, 0.2, 0.5, 0.6), poses)
    assert motion.static_intervals(1.0) == [(0.0, 0.2), (0.5, 0.6)]
    np.testing.assert_allclose(motion.pose([0.1, 0.35, 0.5, 0.9]),
                               [[0, 0, 0], [15, -5, 0.05], [30, -10, 0.1], [30, -10, 0.1]])
    rate = _numeric_rate(lambda t: motion.pose(np.atleast_1d(t)), np.array([0.2, 0.5]), 1e-6)
    np.testing.assert_allclose(rate, 0.0, atol=1e-3)


@pytest.mark.parametrize('fast', [False, True])
def test_robot_arm_motion_alternates_pauses_and_moves(fast):
    motion = robot_arm_motion(2.0, np.random.default_rng(1), fast=fast, travel_px=40.0)
    pauses = motion.static_intervals(2.0)
    assert pauses[0][0] == 0.0 and len(pauses) >= 2
    poses = motion.pose(np.linspace(0, 2.0, 2001))
    limit = 80.0 if fast else 40.0
    assert np.abs(poses[:, :2]).max() <= limit and np.abs(poses[:, 2]).max() <= math.radians(8)
    assert np.ptp(poses[:, 0]) > 0.2 * limit


def test_circle_motion_frequency():
    motion = CircleMotion(5.0, 12.5)
    pose = motion.pose(np.array([0.0, 0.02, 0.04, 0.08]))
    np.testing.assert_allclose(pose[:, 0], [5.0, 5 * math.cos(math.pi / 2), -5.0, 5.0],
                               atol=1e-12)
    assert motion.static_intervals(1.0) == []


def test_camera_model_distortion_round_trip_and_fov():
    camera = CameraModel.for_resolution(1280, 720, distortion=True)
    assert camera.fx == pytest.approx(1047.56) and camera.cx == pytest.approx(641.74)
    assert camera.vertical_fov_deg == pytest.approx(37.9, abs=0.1)
    x, y = camera.ideal_pixel_map()
    xd, yd = camera.distort(x, y)
    grid_y, grid_x = np.mgrid[0:720, 0:1280]
    np.testing.assert_allclose(xd, grid_x.ravel(), atol=1e-5)
    np.testing.assert_allclose(yd, grid_y.ravel(), atol=1e-5)
    small = CameraModel.for_resolution(640, 480)
    assert small.fy == pytest.approx(1047.56 * 480 / 720) and small.distortion is None
    with pytest.raises(CameraModelError, match='sensor size'):
        CameraModel.for_resolution(0, 480)
