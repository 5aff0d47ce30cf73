"""``vibes param`` against a running node over the standard parameter services."""

import subprocess
import sys

import pytest

from nodes import ros_harness
from vibes_ros.cli.param import parse_value

pytestmark = pytest.mark.ros

#: The rclpy harness fixture of the node tests.
ros = ros_harness.ros


def _vibes(*args, timeout=30):
    """Run ``vibes ARGS`` in a fresh interpreter; return (returncode, stdout, stderr)."""
    result = subprocess.run([sys.executable, '-m', 'vibes_ros', *args], capture_output=True,
                            text=True, timeout=timeout)
    return result.returncode, result.stdout, result.stderr


def test_parse_value_follows_the_declared_type():
    from rcl_interfaces.msg import ParameterType
    assert parse_value('2', ParameterType.PARAMETER_DOUBLE) == 2.0
    assert isinstance(parse_value('2', ParameterType.PARAMETER_DOUBLE), float)
    assert parse_value('true', ParameterType.PARAMETER_BOOL) is True
    assert parse_value('[1, 2]', ParameterType.PARAMETER_DOUBLE_ARRAY) == [1.0, 2.0]
    assert parse_value('evt3', ParameterType.PARAMETER_STRING) == 'evt3'
    from vibes_ros.cli.main import CommandError
    with pytest.raises(CommandError, match='expected an integer'):
        parse_value('1.5', ParameterType.PARAMETER_INTEGER)


def test_param_set_changes_motor_voltage_mid_run_and_rejects_bad_values(ros):
    from std_msgs.msg import Float64MultiArray

    from vibes_ros.nodes import graph
    from vibes_ros.nodes.motor_driver import MotorDriverNode
    motor = ros.add(MotorDriverNode, voltage=2.0, state_rate_hz=100.0)
    listener = ros.plain_node('listener')
    voltages = []
    listener.create_subscription(Float64MultiArray, graph.MOTOR_STATE,
                                 lambda msg: voltages.append(msg.data[0]), 10)
    ros.wait_for(lambda: voltages and voltages[-1] == 2.0, 10, 'the motor at 2.0 V')

    code, out, err = _vibes('param', 'list', 'vibes_motor')
    assert code == 0, err
    assert 'voltage = 2.0  (live [0.0, 24.0])' in out
    assert 'backend = ' in out and 'read-only' in out

    code, out, err = _vibes('param', 'set', 'vibes_motor', 'voltage', '2.5')
    assert code == 0, err
    ros.wait_for(lambda: voltages[-1] == 2.5, 5, 'the published voltage to follow the set')

    # Out of the descriptor range: rejected with the reason, old value kept.
    code, out, err = _vibes('param', 'set', 'vibes_motor', 'voltage', '30')
    assert code == 2 and 'out of range' in err
    # Above max_voltage: rejected by the node's own check, with its reason.
    code, out, err = _vibes('param', 'set', 'vibes_motor', 'voltage', '3.5')
    assert code == 2 and 'exceeds max_voltage' in err
    # A read-only parameter cannot change while running.
    code, out, err = _vibes('param', 'set', 'vibes_motor', 'backend', 'topic')
    assert code == 2 and 'read-only' in err
    code, out, err = _vibes('param', 'get', 'vibes_motor', 'voltage')
    assert code == 0 and out.strip() == '2.5'
    assert motor.params.config['voltage'] == 2.5
    assert voltages[-1] == 2.5


def test_param_reports_missing_node_and_parameter(ros):
    from vibes_ros.nodes.motor_driver import MotorDriverNode
    ros.add(MotorDriverNode)
    code, _, err = _vibes('param', 'get', 'vibes_motor', 'no_such_parameter')
    assert code == 2 and "no parameter 'no_such_parameter'" in err
    code, _, err = _vibes('param', 'list', 'vibes_absent', '--timeout', '0.5')
    assert code == 2 and 'does not answer' in err
