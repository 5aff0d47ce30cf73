"""The node-test harness hands a callback's exception to the test that caused it."""

import time

import pytest
from std_msgs.msg import Int32

from nodes.ros_harness import RosHarness
from vibes_ros.nodes.common import STATE_QOS

pytestmark = pytest.mark.ros


class CallbackFault(RuntimeError):
    """Raised on purpose by a test callback."""


def test_a_raising_subscription_fails_the_wait_with_its_exception(ros):
    node = ros.plain_node('faulty')
    received = []

    def on_message(message):
        received.append(message.data)
        if message.data == 3:
            raise CallbackFault(f'bad message {message.data}')
    node.create_subscription(Int32, '/harness_probe', on_message, STATE_QOS)
    publisher = node.create_publisher(Int32, '/harness_probe', STATE_QOS)
    ros.wait_for(lambda: publisher.get_subscription_count() >= 1, 10, 'the subscription')
    for value in range(1, 6):
        publisher.publish(Int32(data=value))
    with pytest.raises(CallbackFault, match='bad message 3'):
        ros.wait_for(lambda: False, 10, 'a condition that never holds')
    # the executor kept spinning after the fault: the later messages still arrived
    ros.wait_for(lambda: received == [1, 2, 3, 4, 5], 10, 'the messages after the fault')


def test_an_unreported_callback_exception_is_raised_at_shutdown():
    harness = RosHarness()
    node = harness.plain_node('faulty_timer')
    ticks = []

    def tick():
        ticks.append(1)
        if len(ticks) == 2:
            raise CallbackFault('timer failed')
    node.create_timer(0.01, tick)
    # no wait_for between the fault and the end of the test: only the shutdown can report it
    deadline = time.monotonic() + 10
    while len(ticks) < 5 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert len(ticks) >= 5, 'the timer stopped after its fault'
    with pytest.raises(CallbackFault, match='timer failed'):
        harness.shutdown()


def test_a_clean_run_raises_nothing():
    harness = RosHarness()
    node = harness.plain_node('clean')
    ticks = []
    node.create_timer(0.01, lambda: ticks.append(1))
    harness.wait_for(lambda: len(ticks) >= 3, 10, 'three ticks')
    harness.shutdown()
