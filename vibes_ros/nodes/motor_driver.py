"""Motor driver node: drive the vibration motor through one of several backends.

Backends (parameter ``backend``, fixed at start):

* ``sim``: no hardware; the paper's DC-motor model gives speed and current, and the simulated
  camera (``vibes_ingest`` with ``source: sim``) vibrates with the published state.
* ``topic``: publishes the armature voltage as ``std_msgs/Float32`` on ``command_topic`` for a
  micro-ROS motor board (0.0 while disabled), at ``state_rate_hz``.
* ``sysfs_pwm``: drives a Linux PWM channel (``/sys/class/pwm/pwmchipN/pwmM``) with duty cycle
  voltage / ``supply_voltage``.

Every backend publishes the motor state on ``/vibes/motor/state`` (``std_msgs/Float64MultiArray``,
layout labels give the order: voltage_v, omega_rad_s, current_a, power_w, enabled); speed and
current come from the DC-motor model with its spin-up time constant (no sensor is assumed).

Beyond open-loop voltage (``voltage``), two live-switchable behaviours:

* frequency hold (``frequency_hold``): the voltage is the model's feed-forward for
  ``target_frequency_hz`` plus an integral term on the error between the target and the EKF's
  omega (``/vibes/motion``, angular.z), so the vibration frequency stays put under load changes;
* adaptive vibration (``adaptive``): with the event rate from ``/vibes/ingest/rate``, the motor
  is switched off while the scene alone produces more than ``adaptive_off_rate`` events/s
  (checked by a short probe every ``adaptive_probe_period_s`` while running) and back on when the
  rate falls under ``adaptive_on_rate``.
"""

import math
import pathlib
import time

from geometry_msgs.msg import TwistWithCovarianceStamped
from rclpy.node import Node
from std_msgs.msg import Float32, Float64MultiArray, MultiArrayDimension

from vibes_ros.core.motor_model import DcMotor
from vibes_ros.nodes import graph
from vibes_ros.nodes.common import STATE_QOS, spin_node
from vibes_ros.nodes.parameters import ParameterSet, Spec

NODE_NAME = 'vibes_motor'

#: Order of the values in the state message.
STATE_LABELS = ('voltage_v', 'omega_rad_s', 'current_a', 'power_w', 'enabled')

#: Seconds after which an EKF estimate is too old for the frequency hold.
ESTIMATE_TIMEOUT_S = 1.0

SPECS = (
    Spec('backend', 'sim', 'motor interface', choices=('sim', 'topic', 'sysfs_pwm'), live=False),
    Spec('enable', True, 'motor on (false: 0 V)'),
    Spec('voltage', 2.0, 'armature voltage in open loop (V)', low=0.0, high=24.0),
    Spec('max_voltage', 3.0, 'voltage limit of the motor (V)', low=0.1, high=24.0),
    Spec('frequency_hold', False, 'adjust the voltage so the EKF omega tracks the target'),
    Spec('target_frequency_hz', 45.0, 'vibration frequency held by frequency_hold (Hz)',
         low=1.0, high=500.0),
    Spec('hold_gain', 0.002, 'integral gain of the hold (V per rad/s per s)', low=0.0, high=1.0),
    Spec('adaptive', False, 'switch the motor off while the scene alone gives enough events'),
    Spec('adaptive_off_rate', 2.0e6, 'events/s of the scene alone above which the motor stops',
         low=0.0, high=1e9),
    Spec('adaptive_on_rate', 2.0e5, 'events/s below which a stopped motor starts again',
         low=0.0, high=1e9),
    Spec('adaptive_probe_period_s', 5.0, 'seconds between scene-rate probes while running',
         low=0.1, high=3600.0),
    Spec('adaptive_probe_s', 0.3, 'seconds the motor is off during a probe', low=0.05,
         high=10.0),
    Spec('state_rate_hz', 50.0, 'state publishing / control rate (Hz)', low=1.0, high=1000.0,
         live=False),
    Spec('command_topic', graph.MOTOR_COMMAND, 'voltage command topic (topic backend)',
         live=False),
    Spec('pwm_chip', '/sys/class/pwm/pwmchip0', 'sysfs PWM chip (sysfs_pwm backend)',
         live=False),
    Spec('pwm_channel', 0, 'PWM channel of the chip', low=0, high=63, live=False),
    Spec('pwm_period_ns', 50000, 'PWM period in ns (20 kHz default)', low=1000, high=100000000,
         live=False),
    Spec('supply_voltage', 5.0, 'supply voltage switched by the PWM (V)', low=0.1, high=48.0,
         live=False),
)


class MotorDriverError(RuntimeError):
    """The motor hardware interface failed."""


def _build(values):
    """Check the combinations the descriptors cannot express."""
    if values['voltage'] > values['max_voltage']:
        raise ValueError(f'voltage {values["voltage"]} V exceeds max_voltage '
                         f'{values["max_voltage"]} V')
    if values['adaptive_on_rate'] >= values['adaptive_off_rate']:
        raise ValueError(f'adaptive_on_rate ({values["adaptive_on_rate"]:g}) must be below '
                         f'adaptive_off_rate ({values["adaptive_off_rate"]:g})')
    if values['backend'] == 'sysfs_pwm' and values['max_voltage'] > values['supply_voltage']:
        raise ValueError('max_voltage cannot exceed supply_voltage with the sysfs_pwm backend')
    return dict(values)


class SimBackend:
    """No hardware: the model alone."""

    def apply(self, voltage_v):
        """Accept the voltage (the simulated camera follows the published state)."""

    def close(self):
        """Nothing to release."""


class TopicBackend:
    """Publish the armature voltage for a micro-ROS motor board."""

    def __init__(self, node, topic):
        self._publisher = node.create_publisher(Float32, topic, STATE_QOS)

    def apply(self, voltage_v):
        """Publish the voltage command."""
        self._publisher.publish(Float32(data=float(voltage_v)))

    def close(self):
        """Command 0 V before leaving."""
        self.apply(0.0)


class SysfsPwmBackend:
    """Drive a Linux sysfs PWM channel: duty cycle = voltage / supply voltage.

    Start: export the channel if needed (the kernel creates ``pwmN/``; udev may take a moment
    to let us write it), duty cycle 0, period, enable. The duty cycle is written only when it
    changes. Stop: duty cycle 0, then disable, each tried even if the other fails.
    """

    #: Seconds to wait for ``pwmN/`` to appear after an export.
    EXPORT_TIMEOUT_S = 2.0

    def __init__(self, chip, channel, period_ns, supply_voltage):
        self._chip = pathlib.Path(chip)
        self._channel = self._chip / f'pwm{channel}'
        self._period_ns = int(period_ns)
        self._supply = float(supply_voltage)
        self._duty_ns = None
        if not self._chip.is_dir():
            raise MotorDriverError(f'PWM chip {self._chip} does not exist (is the PWM overlay '
                                   f'enabled?)')
        if not self._channel.is_dir():
            self._write(self._chip / 'export', channel)
            deadline = time.monotonic() + self.EXPORT_TIMEOUT_S
            while not (self._channel / 'enable').exists():
                if time.monotonic() > deadline:
                    raise MotorDriverError(f'exported channel {channel} of {self._chip}, but '
                                           f'{self._channel} did not appear')
                time.sleep(0.01)
        # duty 0 first: a period shorter than the duty cycle left by an earlier user is refused
        self._set_duty(0)
        self._write(self._channel / 'period', self._period_ns)
        self._write(self._channel / 'enable', 1)

    @staticmethod
    def _write(path, value):
        """Write one sysfs attribute, as a MotorDriverError on failure."""
        try:
            path.write_text(f'{value}\n')
        except OSError as error:
            raise MotorDriverError(f'cannot write {value} to {path}: {error}') from error

    def _set_duty(self, duty_ns):
        if duty_ns != self._duty_ns:
            self._duty_ns = None  # unknown until the write succeeds
            self._write(self._channel / 'duty_cycle', duty_ns)
            self._duty_ns = duty_ns

    def apply(self, voltage_v):
        """Set the duty cycle for ``voltage_v`` (clamped to 0 .. supply voltage)."""
        duty = min(max(voltage_v / self._supply, 0.0), 1.0)
        self._set_duty(int(round(duty * self._period_ns)))

    def close(self):
        """Stop the motor and disable the channel."""
        errors = []
        for step in (lambda: self._set_duty(0),
                     lambda: self._write(self._channel / 'enable', 0)):
            try:
                step()
            except MotorDriverError as error:
                errors.append(str(error))
        if errors:
            raise MotorDriverError('; '.join(errors))


class MotorDriverNode(Node):
    """Command the motor, estimate its state, hold the frequency, adapt to the scene."""

    def __init__(self, **node_options):
        super().__init__(NODE_NAME, **node_options)
        self.motor = DcMotor()
        self.params = ParameterSet(self, SPECS, _build, self._reconfigure)
        config = self.params.config
        self._backend = self._make_backend(config)
        self._period = 1.0 / config['state_rate_hz']
        #: Model speed (rad/s) following the applied voltage with the spin-up time constant.
        self.omega = 0.0
        #: Voltage applied now (after enable, hold and adaptive logic).
        self.applied_voltage = 0.0
        #: Voltage commands the backend failed to apply (each logged, throttled).
        self.backend_failures = 0
        self._hold_correction = 0.0
        self._estimate = None  # (receive time s, omega rad/s)
        self._event_rate = None
        self._adaptive_off = False
        self._probe_until = None
        self._next_probe = None
        self._state_publisher = self.create_publisher(
            Float64MultiArray, graph.MOTOR_STATE, STATE_QOS)
        self.create_subscription(
            TwistWithCovarianceStamped, graph.MOTION, self._on_motion, STATE_QOS)
        self.create_subscription(Float32, graph.INGEST_RATE, self._on_rate, STATE_QOS)
        self._timer = self.create_timer(self._period, self._step)

    def _make_backend(self, config):
        """Create the configured hardware backend."""
        if config['backend'] == 'topic':
            return TopicBackend(self, config['command_topic'])
        if config['backend'] == 'sysfs_pwm':
            return SysfsPwmBackend(config['pwm_chip'], config['pwm_channel'],
                                   config['pwm_period_ns'], config['supply_voltage'])
        return SimBackend()

    def _reconfigure(self, config):
        """Reset the controllers' memory when their switches change."""
        if not config['frequency_hold']:
            self._hold_correction = 0.0
        if not config['adaptive']:
            self._adaptive_off = False
            self._probe_until = self._next_probe = None

    def _on_motion(self, message):
        """Keep the EKF's latest omega for the frequency hold."""
        self._estimate = (self._now_s(), message.twist.twist.angular.z)

    def _on_rate(self, message):
        """Keep the latest ingested event rate for adaptive vibration."""
        self._event_rate = float(message.data)

    def _now_s(self):
        return self.get_clock().now().nanoseconds * 1e-9

    def target_voltage(self, now_s):
        """Return the voltage to apply now from the switches, the hold and the adaptive state."""
        config = self.params.config
        if not config['enable'] or self._adaptive_state(now_s):
            return 0.0
        if not config['frequency_hold']:
            return config['voltage']
        omega_target = 2.0 * math.pi * config['target_frequency_hz']
        feed_forward = self.motor.voltage_for_speed(omega_target)
        if self._estimate is not None and now_s - self._estimate[0] < ESTIMATE_TIMEOUT_S:
            error = omega_target - self._estimate[1]
            self._hold_correction += config['hold_gain'] * error * self._period
        limit = config['max_voltage']
        # Anti-windup: the integral may only span the admissible voltage range.
        self._hold_correction = min(max(self._hold_correction, -feed_forward),
                                    limit - feed_forward)
        return feed_forward + self._hold_correction

    def _adaptive_state(self, now_s):
        """Return True while adaptive vibration keeps the motor off (probe or rich scene)."""
        config = self.params.config
        if not config['adaptive'] or self._event_rate is None:
            return False
        rate = self._event_rate
        if self._probe_until is not None:
            if now_s < self._probe_until:
                return True
            self._probe_until = None
            self._adaptive_off = rate >= config['adaptive_off_rate']
            self._next_probe = now_s + config['adaptive_probe_period_s']
        elif self._adaptive_off:
            if rate < config['adaptive_on_rate']:
                self._adaptive_off = False
                self._next_probe = now_s + config['adaptive_probe_period_s']
        elif self._next_probe is None or now_s >= self._next_probe:
            self._probe_until = now_s + config['adaptive_probe_s']
            return True
        return self._adaptive_off

    def _step(self):
        """Apply the voltage, advance the model speed and publish the state."""
        if self._timer.is_canceled():
            return  # stopped: the motor is never driven after close()
        now_s = self._now_s()
        voltage = min(max(self.target_voltage(now_s), 0.0), self.params.config['max_voltage'])
        try:
            self._backend.apply(voltage)
        except MotorDriverError as error:
            # the motor keeps the last voltage that reached it; the state says so
            self.backend_failures += 1
            self.get_logger().error(f'{error} ({self.backend_failures} failed commands so far)',
                                    throttle_duration_sec=5.0)
            voltage = self.applied_voltage
        self.applied_voltage = voltage
        steady = 0.0
        if voltage > self.motor.start_voltage_v:
            steady = self.motor.steady_state(voltage).omega_rad_s
        # First-order spin-up towards the steady speed (exact for a constant input).
        decay = math.exp(-self._period / self.motor.time_constant_s)
        self.omega = steady + (self.omega - steady) * decay
        current = (voltage - self.motor.k_phi_v_s * self.omega) / self.motor.resistance_ohm
        current = max(current, 0.0)
        values = (voltage, self.omega, current, voltage * current, float(voltage > 0.0))
        message = Float64MultiArray(data=[float(value) for value in values])
        message.layout.dim = [MultiArrayDimension(label=','.join(STATE_LABELS),
                                                  size=len(values), stride=len(values))]
        self._state_publisher.publish(message)

    def close(self):
        """Stop the motor and release the hardware."""
        self._timer.cancel()
        try:
            self._backend.close()
        except MotorDriverError as error:
            self.get_logger().error(f'while stopping the motor: {error}')


def main(args=None):
    """Run the motor driver until Ctrl-C; the motor is stopped on exit."""
    spin_node(MotorDriverNode, args)


if __name__ == '__main__':
    main()
