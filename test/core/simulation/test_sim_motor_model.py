"""DC motor and mass-spring-damper model against the paper's table and a scipy integration."""

import math

import numpy as np
import pytest
from naive.simulation import integrate_vibration_naive

from vibes_ros.core.motor_model import (DcMotor, MassSpringDamper, MotorModelError,
                                        SpeedChangeWatch, integrate_vibration,
                                        steady_vibration)


def test_paper_table_values():
    motor = DcMotor()
    # Paper table: T_q = 0.216 N mm from e m g.
    assert motor.load_torque_n_m * 1e3 == pytest.approx(0.216, abs=5e-4)
    state = motor.steady_state(2.0)
    expected = 2.0 / 0.00374 - 3.75 / 0.00374 ** 2 * motor.load_torque_n_m
    assert state.omega_rad_s == pytest.approx(expected)
    assert state.current_a == pytest.approx(motor.load_torque_n_m / 0.00374)
    assert state.power_w == pytest.approx(2.0 * state.current_a)
    assert motor.voltage_for_speed(state.omega_rad_s) == pytest.approx(2.0)


def test_a_speed_change_is_the_closed_form_difference_with_a_stalled_shaft_at_rest():
    motor = DcMotor()
    # omega = V / k_phi - R T_q / k_phi^2 without friction: a volt moves it by 1 / k_phi
    assert motor.speed_change_rad_s(2.0, 2.4) == pytest.approx(0.4 / 0.00374)
    assert motor.speed_change_rad_s(2.4, 2.0) == pytest.approx(0.4 / 0.00374)
    stall = 0.5 * motor.start_voltage_v
    assert motor.speed_change_rad_s(stall, 2.0) == pytest.approx(motor.steady_state(2.0)
                                                                 .omega_rad_s)
    assert motor.speed_change_rad_s(stall, motor.start_voltage_v) == 0.0


def test_the_speed_watch_flags_steps_past_the_jump_never_the_first_voltage_or_a_drift():
    watch = SpeedChangeWatch()
    jump = 0.3 / 0.00374        # 0.3 V on the paper's motor
    seen = [watch.see(voltage, jump) for voltage in (2.4, 2.0, 2.001, 2.2, 2.6, 0.0)]
    assert seen == [False, True, False, False, True, True] and watch.voltage_v == 0.0


def test_motor_rejects_stall_voltage_and_bad_parameters():
    with pytest.raises(MotorModelError, match='does not turn'):
        DcMotor().steady_state(0.1)
    with pytest.raises(MotorModelError, match='positive'):
        DcMotor(resistance_ohm=0.0)
    with pytest.raises(MotorModelError, match='one value per axis'):
        MassSpringDamper(stiffness_n_m=(1.0,))


def test_steady_amplitude_follows_forced_oscillator_formula():
    motor, mount = DcMotor(), MassSpringDamper()
    vibration = steady_vibration(2.0, motor, mount)
    omega = vibration.omega_rad_s
    force = motor.eccentric_mass_kg * motor.eccentricity_m * omega ** 2
    for axis in range(2):
        k, c = mount.stiffness_n_m[axis], mount.damping_n_s_m[axis]
        expected = force / math.hypot(k - mount.mass_kg * omega ** 2, c * omega)
        assert vibration.amplitude_m[axis] == pytest.approx(expected)
    # Far above resonance the amplitude tends to m e / M.
    soft = MassSpringDamper(stiffness_n_m=(1e-3, 1e-3), damping_n_s_m=(1e-6, 1e-6))
    fast = steady_vibration(2.0, motor, soft)
    limit = motor.eccentric_mass_kg * motor.eccentricity_m / mount.mass_kg
    assert fast.amplitude_m[0] == pytest.approx(limit, rel=1e-6)


def test_rk4_kernel_matches_scipy_integration():
    motor, mount = DcMotor(), MassSpringDamper()
    t, states = integrate_vibration(0.05, 2.0, motor, mount, voltage_slope_v_s=-0.5)
    _, reference = integrate_vibration_naive(0.05, 2.0, motor, mount, -0.5, t_eval=t)
    assert np.abs(states[:, 1] - reference[:, 1]).max() < 1e-6 * reference[:, 1].max()
    for column in (2, 4):
        scale = np.abs(reference[:, column]).max()
        assert np.abs(states[:, column] - reference[:, column]).max() < 1e-6 * scale


def test_spin_up_settles_into_closed_form_steady_state():
    t, states = integrate_vibration(0.6, 2.0)
    shaft = states[-1, 0] - steady_vibration(2.0).omega_rad_s * t[-1]
    steady = steady_vibration(2.0, shaft_angle_rad=shaft)
    tail = slice(-5000, None)
    for axis, column in ((0, 2), (1, 4)):
        model = steady.amplitude_m[axis] * np.cos(steady.omega_rad_s * t[tail]
                                                  + steady.phase_rad[axis])
        assert np.abs(states[tail, column] - model).max() < 1e-3 * steady.amplitude_m[axis]
    assert states[0, 1] == 0.0 and states[-1, 1] == pytest.approx(steady.omega_rad_s, rel=1e-5)


def test_zero_duration_and_bad_step():
    t, states = integrate_vibration(0.0, 2.0)
    assert t.shape == (1,) and np.all(states == 0)
    with pytest.raises(MotorModelError, match='step_s'):
        integrate_vibration(1.0, 2.0, step_s=0.0)
