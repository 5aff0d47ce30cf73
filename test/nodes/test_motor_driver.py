"""Motor driver over real DDS: open loop, closed-loop frequency hold, adaptive vibration."""

import math

import pytest
from geometry_msgs.msg import TwistWithCovarianceStamped
from rclpy.parameter import Parameter
from std_msgs.msg import Float32, Float64MultiArray

from vibes_ros.core.motor_model import DcMotor
from vibes_ros.nodes import graph
from vibes_ros.nodes.common import STATE_QOS
from vibes_ros.nodes.motor_driver import MotorDriverNode, STATE_LABELS

pytestmark = pytest.mark.ros


def _states(ros):
    """Subscribe to the motor state; return the list of ``{label: value}`` it fills."""
    listener = ros.plain_node('listener')
    states = []
    listener.create_subscription(
        Float64MultiArray, graph.MOTOR_STATE,
        lambda msg: states.append(dict(zip(STATE_LABELS, msg.data))), STATE_QOS)
    return listener, states


def test_open_loop_state_follows_the_motor_model(ros):
    _, states = _states(ros)
    ros.add(MotorDriverNode, voltage=2.0, state_rate_hz=200.0)
    steady = DcMotor().steady_state(2.0)
    ros.wait_for(lambda: states and abs(states[-1]['omega_rad_s'] - steady.omega_rad_s) < 1.0,
                 10, 'the spin-up to the steady speed')
    state = states[-1]
    assert state['voltage_v'] == 2.0 and state['enabled'] == 1.0
    assert state['current_a'] == pytest.approx(steady.current_a, rel=0.05)
    assert state['power_w'] == pytest.approx(2.0 * state['current_a'])


def test_frequency_hold_raises_voltage_while_the_estimate_is_slow(ros):
    listener, states = _states(ros)
    motion = listener.create_publisher(TwistWithCovarianceStamped, graph.MOTION, STATE_QOS)
    target_hz = 45.0
    motor = ros.add(MotorDriverNode, frequency_hold=True, target_frequency_hz=target_hz,
                    hold_gain=0.01, state_rate_hz=200.0)
    feed_forward = DcMotor().voltage_for_speed(2 * math.pi * target_hz)
    ros.wait_for(lambda: states and states[-1]['voltage_v'] == pytest.approx(feed_forward),
                 10, 'the feed-forward voltage without an estimate')
    # The EKF reports 10 % below the target: the integral term must push the voltage up.
    slow = TwistWithCovarianceStamped()
    slow.twist.twist.angular.z = 0.9 * 2 * math.pi * target_hz

    def pushed_up():
        motion.publish(slow)
        return states[-1]['voltage_v'] > feed_forward + 0.05
    ros.wait_for(pushed_up, 10, 'the hold to raise the voltage')
    # Switching the hold off live returns to the open-loop voltage at once.
    motor.set_parameters([Parameter('frequency_hold', value=False)])
    ros.wait_for(lambda: states[-1]['voltage_v'] == motor.params.config['voltage'], 5,
                 'the open-loop voltage')


def test_adaptive_vibration_stops_for_a_busy_scene_and_restarts_when_quiet(ros):
    listener, states = _states(ros)
    rate = listener.create_publisher(Float32, graph.INGEST_RATE, STATE_QOS)
    ros.add(MotorDriverNode, adaptive=True, adaptive_off_rate=1e6, adaptive_on_rate=1e5,
            adaptive_probe_period_s=1.0, adaptive_probe_s=0.1, state_rate_hz=200.0)

    def motor_with_rate(events_per_s, running):
        rate.publish(Float32(data=events_per_s))
        return bool(states) and (states[-1]['voltage_v'] > 0.0) == running and all(
            (state['voltage_v'] > 0.0) == running for state in states[-20:])
    # The scene alone gives 5 Mev/s during a probe: the motor stays off.
    ros.wait_for(lambda: motor_with_rate(5e6, running=False), 10, 'the motor to stop')
    # The scene goes quiet: the motor starts again and keeps running.
    ros.wait_for(lambda: motor_with_rate(1e4, running=True), 10, 'the motor to restart')
