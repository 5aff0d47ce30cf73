"""Every parameter of every node, set over DDS out of range, to a wrong type and to NaN.

A second node calls each node's standard parameter services (list, describe, set, get) as
``ros2 param`` does. What it sends follows what the node advertises: below and above every
declared range, NaN and infinity for every double, a value of another type for every
parameter, a name outside every list of choices, and the current value for every read-only
parameter. Each set must be refused with a reason, and the node must keep its old values, both
as its services report them and in the configuration it runs on.
"""

import math

import pytest

from nodes import ros_harness

pytestmark = pytest.mark.ros

ros = ros_harness.ros

from rcl_interfaces.msg import ParameterType  # noqa: E402
from rcl_interfaces.srv import (  # noqa: E402
    DescribeParameters, GetParameters, ListParameters, SetParameters)
from rclpy.parameter import Parameter, parameter_value_to_python  # noqa: E402

#: A value of another type for each parameter type.
WRONG_TYPE = {
    ParameterType.PARAMETER_BOOL: 'yes',
    ParameterType.PARAMETER_INTEGER: 'seven',
    ParameterType.PARAMETER_DOUBLE: 'fast',
    ParameterType.PARAMETER_STRING: 7,
    ParameterType.PARAMETER_BOOL_ARRAY: 'text',
    ParameterType.PARAMETER_INTEGER_ARRAY: 'text',
    ParameterType.PARAMETER_DOUBLE_ARRAY: 'text',
    ParameterType.PARAMETER_STRING_ARRAY: 3.5,
    ParameterType.PARAMETER_BYTE_ARRAY: 'text',
}
NUMBERS = (ParameterType.PARAMETER_INTEGER, ParameterType.PARAMETER_DOUBLE)


def _call(harness, node, service_type, name, request, timeout=10.0):
    """Call the service ``name`` of ``service_type`` from ``node``; return the response."""
    client = node.create_client(service_type, name)
    harness.wait_for(client.service_is_ready, timeout, f'the service {name}')
    future = client.call_async(request)
    harness.wait_for(future.done, timeout, f'a response of {name}')
    node.destroy_client(client)
    return future.result()


def _values(harness, prober, target, names):
    """Return {name: value} of ``names`` as ``target``'s get_parameters service reports.

    One name per call: a parameter declared with a type and no value (an empty list) makes
    the service answer nothing for the whole request; it is reported as None.
    """
    values = {}
    for name in names:
        response = _call(harness, prober, GetParameters, f'/{target}/get_parameters',
                         GetParameters.Request(names=[name]))
        values[name] = (parameter_value_to_python(response.values[0]) if response.values
                        else None)
    return values


def bad_values(descriptor, value):
    """Return [(why, value)] that a parameter of ``descriptor`` now at ``value`` must refuse."""
    if descriptor.read_only:
        return [('read-only', value)]
    probes = [('wrong type', WRONG_TYPE[descriptor.type])]
    ranges = list(descriptor.integer_range) + list(descriptor.floating_point_range)
    if descriptor.type in NUMBERS:
        assert ranges, f'{descriptor.name}: a live number without a range'
    for declared in ranges:
        low, high = declared.from_value, declared.to_value
        if descriptor.type == ParameterType.PARAMETER_INTEGER:
            probes += [('below range', low - 1), ('above range', high + 1)]
        else:
            probes += [('below range', low - abs(low) - 1.0),
                       ('above range', high + abs(high) + 1.0)]
    if descriptor.type == ParameterType.PARAMETER_DOUBLE:
        probes += [('NaN', math.nan), ('infinity', math.inf), ('-infinity', -math.inf)]
    if descriptor.type == ParameterType.PARAMETER_DOUBLE_ARRAY and value:
        probes += [('NaN', [math.nan] + list(value)[1:])]
    if descriptor.additional_constraints.startswith('one of'):
        probes.append(('not a choice', 'no-such-choice'))
    return probes


def assert_bad_values_refused(harness, node):
    """Send every bad value to ``node`` over DDS; check refusals and that nothing changed."""
    prober = harness.plain_node('parameter_prober')
    target = node.get_name()
    names = _call(harness, prober, ListParameters, f'/{target}/list_parameters',
                  ListParameters.Request()).result.names
    descriptors = _call(harness, prober, DescribeParameters, f'/{target}/describe_parameters',
                        DescribeParameters.Request(names=names)).descriptors
    before = _values(harness, prober, target, list(names))
    config = node.params.config
    probes = [(descriptor.name, why, value) for descriptor in descriptors
              for why, value in bad_values(descriptor, before[descriptor.name])]
    request = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()
                                                for name, _, value in probes])
    results = _call(harness, prober, SetParameters, f'/{target}/set_parameters',
                    request).results
    accepted = [f'{name} ({why}: {value!r})' for (name, why, value), result
                in zip(probes, results) if result.successful or not result.reason]
    assert not accepted, f'{target} accepted or gave no reason for: {accepted}'
    after = _values(harness, prober, target, list(names))
    assert after == before
    assert node.params.config == config
    harness.remove(prober)
    return probes


def test_motor_driver_refuses_every_bad_value(ros):
    from vibes_ros.nodes.motor_driver import MotorDriverNode
    probes = assert_bad_values_refused(ros, ros.add(MotorDriverNode))
    assert ('voltage', 'above range', 49.0) in probes


def test_compensator_refuses_every_bad_value(ros):
    from vibes_ros.nodes.compensator import CompensatorNode
    probes = assert_bad_values_refused(ros, ros.add(CompensatorNode, preview_rate_hz=0.0))
    assert ('preview_rate_hz', 'NaN') in [probe[:2] for probe in probes]


def test_tracker_refuses_every_bad_value_of_its_own_and_the_estimation(ros):
    from vibes_ros.nodes.tracker import TrackerNode
    probes = assert_bad_values_refused(ros, ros.add(TrackerNode))
    refused = {(name, why) for name, why, _ in probes}
    # One of each kind the estimation parameters had no range for before.
    assert {('haste.rotation_deg', 'NaN'), ('ekf.q_c', 'infinity'),
            ('haste.window_size', 'above range'), ('compensation.distortion', 'NaN'),
            ('compensation.amplitude_mode', 'not a choice')} <= refused


def test_ingest_refuses_every_bad_value(ros):
    from vibes_ros.nodes.ingest import IngestNode
    probes = assert_bad_values_refused(ros, ros.add(IngestNode, source='driver'))
    assert ('source', 'read-only') in [probe[:2] for probe in probes]


def test_player_refuses_every_bad_value(ros, evt3_trigger_bag):
    from vibes_ros.nodes.player import PlayerNode
    assert_bad_values_refused(ros, ros.add(PlayerNode, bag=str(evt3_trigger_bag),
                                           wait_for_subscribers=1))


def test_recorder_refuses_every_bad_value(ros, tmp_path):
    from vibes_ros.nodes.recorder import RecorderNode
    assert_bad_values_refused(ros, ros.add(RecorderNode, output=str(tmp_path / 'bag'),
                                           topics=['/no_such_topic']))
