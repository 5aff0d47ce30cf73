"""DC motor with an eccentric mass on a mass-spring-damper mount: the vibration source.

The paper (supplementary "Motor Modelling") drives a hobby DC motor at armature voltage ``V_A``;
neglecting inductance, ``V_A = i_A R + k_phi omega_m`` and, with the load torque of the eccentric
mass ``T_q = e m g``, the steady speed is ``omega_m = V_A / k_phi - R T_q / k_phi**2``.

The rotating unbalance (mass ``m`` at radius ``e``) pushes the camera body (total mass ``M``) with
the force ``m e omega**2 (cos(theta), sin(theta))``. Each camera axis is a forced damped oscillator
``M x'' + c x' + k x = F(t)`` (the foam casing; stiffness and damping may differ per axis) whose
steady state is ``A cos(omega t + phi)`` with

    A = m e omega**2 / sqrt((k - M omega**2)**2 + (c omega)**2),
    lag = atan2(c omega, k - M omega**2).

(The paper's supplementary writes ``m omega**2`` in the denominator; the oscillator it states has
the total mass ``M`` there, which is what is used here.) The defaults for ``M``, ``k`` and ``c``
are not in the paper; they are chosen so that 2.0 V gives about half a millimetre of motion, a
pixel or two at 0.4 m on the IMX636 (the paper's own model estimate is 1 mm).

:func:`integrate_vibration` integrates the full start-up (motor spin-up plus oscillator transient)
for the simulator; the motor driver node uses :meth:`DcMotor.steady_state` to map voltage to
speed and current.
"""

import dataclasses
import math

import numpy as np

from vibes_ros.core.numba_config import kernel

#: Standard gravity in m/s^2 (load torque of the eccentric mass, T_q = e m g).
GRAVITY_M_S2 = 9.80665


class MotorModelError(ValueError):
    """A motor or oscillator parameter is out of its physical range."""


@dataclasses.dataclass(frozen=True)
class MotorState:
    """Steady operating point of the motor at one armature voltage."""

    voltage_v: float
    omega_rad_s: float
    current_a: float

    @property
    def power_w(self):
        """Return the electrical input power in watts."""
        return self.voltage_v * self.current_a


@dataclasses.dataclass(frozen=True)
class DcMotor:
    """Permanent-magnet DC motor with an eccentric mass (paper table "Motor and vibration setup").

    ``rotor_inertia_kg_m2`` (rotor only; the eccentric mass adds ``m e**2``) and
    ``viscous_friction_n_m_s`` are not in the paper and only shape the start-up transient and the
    speed under load.
    """

    k_phi_v_s: float = 0.00374
    resistance_ohm: float = 3.75
    eccentric_mass_kg: float = 0.0071
    eccentricity_m: float = 0.0031
    rotor_inertia_kg_m2: float = 1.0e-7
    viscous_friction_n_m_s: float = 0.0

    def __post_init__(self):
        """Reject non-physical parameters."""
        for name in ('k_phi_v_s', 'resistance_ohm', 'eccentric_mass_kg', 'eccentricity_m',
                     'rotor_inertia_kg_m2'):
            value = getattr(self, name)
            if not value > 0:
                message = f'{name} must be positive, got {value!r}'
                raise MotorModelError(message)
        if self.viscous_friction_n_m_s < 0:
            message = f'viscous_friction_n_m_s must be >= 0, got {self.viscous_friction_n_m_s}'
            raise MotorModelError(message)

    @property
    def load_torque_n_m(self):
        """Return the load torque of the eccentric mass, T_q = e m g, in N m."""
        return self.eccentricity_m * self.eccentric_mass_kg * GRAVITY_M_S2

    @property
    def inertia_kg_m2(self):
        """Return the total rotating inertia: rotor plus eccentric mass (m e^2)."""
        return self.rotor_inertia_kg_m2 + self.eccentric_mass_kg * self.eccentricity_m ** 2

    @property
    def time_constant_s(self):
        """Return the mechanical time constant J R / k_phi^2 of the spin-up."""
        return self.inertia_kg_m2 * self.resistance_ohm / (
            self.k_phi_v_s ** 2 + self.resistance_ohm * self.viscous_friction_n_m_s)

    @property
    def start_voltage_v(self):
        """Return the smallest voltage that turns the shaft against the load torque."""
        return self.resistance_ohm * self.load_torque_n_m / self.k_phi_v_s

    def steady_state(self, voltage_v):
        """Return the steady :class:`MotorState` at armature voltage ``voltage_v``.

        omega_m = (V k_phi - R T_q) / (k_phi^2 + R b); i_A = (V - k_phi omega_m) / R.
        """
        voltage_v = float(voltage_v)
        if not voltage_v > self.start_voltage_v:
            message = (f'voltage {voltage_v} V does not turn the motor: it needs more than '
                       f'{self.start_voltage_v:.3f} V against the load torque')
            raise MotorModelError(message)
        k, resistance = self.k_phi_v_s, self.resistance_ohm
        omega = (voltage_v * k - resistance * self.load_torque_n_m) / (
            k ** 2 + resistance * self.viscous_friction_n_m_s)
        current = (voltage_v - k * omega) / resistance
        return MotorState(voltage_v=voltage_v, omega_rad_s=omega, current_a=current)

    def speed_change_rad_s(self, from_voltage_v, to_voltage_v):
        """Return how far the steady shaft speed moves from one voltage to another (rad/s).

        A voltage that does not turn the shaft stands for a speed of 0.
        """
        speeds = [self.steady_state(v).omega_rad_s if v > self.start_voltage_v else 0.0
                  for v in (from_voltage_v, to_voltage_v)]
        return abs(speeds[1] - speeds[0])

    def voltage_for_speed(self, omega_rad_s):
        """Return the armature voltage whose steady speed is ``omega_rad_s`` (inverse model)."""
        k, resistance = self.k_phi_v_s, self.resistance_ohm
        return (omega_rad_s * (k ** 2 + resistance * self.viscous_friction_n_m_s)
                + resistance * self.load_torque_n_m) / k


class SpeedChangeWatch:
    """Tell from successive motor voltages which ones move the steady speed past a jump.

    The frequency-change hint that the tracker node and ``vibes process`` take from the motor
    state.
    """

    def __init__(self, motor=None):
        """Watch the voltages of ``motor`` (default: the paper's :class:`DcMotor`)."""
        self.motor = DcMotor() if motor is None else motor
        #: The last voltage seen (V); None before the first.
        self.voltage_v = None

    def see(self, voltage_v, jump_rad_s):
        """Take the next voltage; return whether it moves the speed by more than ``jump_rad_s``."""
        previous, self.voltage_v = self.voltage_v, float(voltage_v)
        return (previous is not None
                and self.motor.speed_change_rad_s(previous, self.voltage_v) > jump_rad_s)


@dataclasses.dataclass(frozen=True)
class MassSpringDamper:
    """The camera body on its foam mount: mass, and stiffness / damping per camera axis (x, y)."""

    mass_kg: float = 0.1
    stiffness_n_m: tuple = (14212.0, 11940.0)
    damping_n_s_m: tuple = (11.3, 10.4)

    def __post_init__(self):
        """Reject non-physical parameters."""
        values = (self.mass_kg, *self.stiffness_n_m, *self.damping_n_s_m)
        if len(self.stiffness_n_m) != 2 or len(self.damping_n_s_m) != 2:
            message = 'stiffness_n_m and damping_n_s_m need one value per axis (x, y)'
            raise MotorModelError(message)
        if not all(value > 0 for value in values):
            message = f'mass, stiffness and damping must be positive, got {values}'
            raise MotorModelError(message)

    def natural_frequency_hz(self):
        """Return the undamped natural frequency of each axis in Hz."""
        return tuple(math.sqrt(k / self.mass_kg) / (2 * math.pi) for k in self.stiffness_n_m)

    def response(self, omega_rad_s):
        """Return (gain m/N, lag rad) per axis of the steady response to a force at omega."""
        omega = np.asarray(omega_rad_s, dtype=float)
        gains, lags = [], []
        for k, c in zip(self.stiffness_n_m, self.damping_n_s_m):
            real = k - self.mass_kg * omega ** 2
            gains.append(1.0 / np.hypot(real, c * omega))
            lags.append(np.arctan2(c * omega, real))
        return np.stack(gains, axis=-1), np.stack(lags, axis=-1)


@dataclasses.dataclass(frozen=True)
class SteadyVibration:
    """Steady camera translation d_i(t) = amplitude_m[i] cos(omega t + phase_rad[i]), i = x, y."""

    omega_rad_s: float
    amplitude_m: tuple
    phase_rad: tuple
    motor: MotorState = None


def steady_vibration(voltage_v, motor=DcMotor(), mount=MassSpringDamper(), shaft_angle_rad=0.0):
    """Return the :class:`SteadyVibration` of the camera when the motor runs at ``voltage_v``.

    The eccentric mass is at angle omega t + ``shaft_angle_rad``; the force on the body along x is
    m e omega^2 cos(angle) and along y m e omega^2 sin(angle) = cos(angle - pi/2).
    """
    state = motor.steady_state(voltage_v)
    omega = state.omega_rad_s
    gain, lag = mount.response(omega)
    force = motor.eccentric_mass_kg * motor.eccentricity_m * omega ** 2
    amplitude = tuple(float(force * g) for g in gain)
    phase = (_wrap(shaft_angle_rad - lag[0]), _wrap(shaft_angle_rad - math.pi / 2 - lag[1]))
    return SteadyVibration(omega_rad_s=omega, amplitude_m=amplitude, phase_rad=phase, motor=state)


def _wrap(angle):
    """Return ``angle`` wrapped to (-pi, pi]."""
    return float(-((math.pi - angle) % (2 * math.pi)) + math.pi)


@kernel
def _vibration_derivative(state, voltage, k_phi, resistance, load_torque, friction, inertia,
                          unbalance, mass, stiffness_x, stiffness_y, damping_x, damping_y, out):
    """Write d/dt of (theta, omega, x, vx, y, vy) for the motor and mount into ``out``."""
    theta, omega, x, vx, y, vy = state[0], state[1], state[2], state[3], state[4], state[5]
    current = (voltage - k_phi * omega) / resistance
    # The shaft does not turn backwards: below the start voltage the load torque holds it.
    drive = k_phi * current - friction * omega
    accel = (drive - load_torque) / inertia
    if omega <= 0.0 and drive <= load_torque:
        accel = 0.0
    cos_t, sin_t = np.cos(theta), np.sin(theta)
    # Reaction of the rotating unbalance: centripetal plus tangential (spin-up) terms.
    force_x = unbalance * (omega * omega * cos_t + accel * sin_t)
    force_y = unbalance * (omega * omega * sin_t - accel * cos_t)
    out[0] = omega
    out[1] = accel
    out[2] = vx
    out[3] = (force_x - damping_x * vx - stiffness_x * x) / mass
    out[4] = vy
    out[5] = (force_y - damping_y * vy - stiffness_y * y) / mass


@kernel
def _integrate_vibration_kernel(step_s, voltage_start, voltage_slope, k_phi, resistance,
                                load_torque, friction, inertia, unbalance, mass, stiffness_x,
                                stiffness_y, damping_x, damping_y, states):
    """Integrate the start-up with classic RK4 at fixed step; ``states[0]`` holds the start."""
    k1 = np.empty(6)
    k2 = np.empty(6)
    k3 = np.empty(6)
    k4 = np.empty(6)
    trial = np.empty(6)
    for n in range(states.shape[0] - 1):
        t = n * step_s
        current = states[n]
        _vibration_derivative(current, voltage_start + voltage_slope * t, k_phi, resistance,
                              load_torque, friction, inertia, unbalance, mass, stiffness_x,
                              stiffness_y, damping_x, damping_y, k1)
        half_voltage = voltage_start + voltage_slope * (t + 0.5 * step_s)
        for i in range(6):
            trial[i] = current[i] + 0.5 * step_s * k1[i]
        _vibration_derivative(trial, half_voltage, k_phi, resistance, load_torque, friction,
                              inertia, unbalance, mass, stiffness_x, stiffness_y, damping_x,
                              damping_y, k2)
        for i in range(6):
            trial[i] = current[i] + 0.5 * step_s * k2[i]
        _vibration_derivative(trial, half_voltage, k_phi, resistance, load_torque, friction,
                              inertia, unbalance, mass, stiffness_x, stiffness_y, damping_x,
                              damping_y, k3)
        for i in range(6):
            trial[i] = current[i] + step_s * k3[i]
        _vibration_derivative(trial, voltage_start + voltage_slope * (t + step_s), k_phi,
                              resistance, load_torque, friction, inertia, unbalance, mass,
                              stiffness_x, stiffness_y, damping_x, damping_y, k4)
        for i in range(6):
            states[n + 1, i] = current[i] + step_s / 6.0 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i])


def vibration_ode_parameters(motor, mount):
    """Return the scalar parameters of the start-up ODE in kernel argument order (after V)."""
    return (motor.k_phi_v_s, motor.resistance_ohm, motor.load_torque_n_m,
            motor.viscous_friction_n_m_s, motor.inertia_kg_m2,
            motor.eccentric_mass_kg * motor.eccentricity_m, mount.mass_kg,
            mount.stiffness_n_m[0], mount.stiffness_n_m[1],
            mount.damping_n_s_m[0], mount.damping_n_s_m[1])


def integrate_vibration(duration_s, voltage_v, motor=DcMotor(), mount=MassSpringDamper(),
                        voltage_slope_v_s=0.0, step_s=1e-5, initial_state=None):
    """Integrate motor spin-up and mount motion from rest; return (t_s, states).

    ``states`` has one row per step with columns theta (rad), omega (rad/s), x (m), vx (m/s),
    y (m), vy (m/s); the voltage is ``voltage_v + voltage_slope_v_s * t`` (battery sag when the
    slope is negative). ``initial_state`` (six values) replaces the rest state.
    """
    if not duration_s >= 0 or not step_s > 0:
        message = f'need duration_s >= 0 and step_s > 0, got {duration_s} and {step_s}'
        raise MotorModelError(message)
    steps = int(math.ceil(duration_s / step_s))
    states = np.zeros((steps + 1, 6))
    if initial_state is not None:
        states[0] = np.asarray(initial_state, dtype=float)
    _integrate_vibration_kernel(step_s, float(voltage_v), float(voltage_slope_v_s),
                                *vibration_ode_parameters(motor, mount), states)
    return np.arange(steps + 1) * step_s, states
