"""A private rclpy context per test, spun in a background thread, with bounded waits.

An exception raised in a callback is kept and raised again in the test thread: by the next
:meth:`RosHarness.wait_for`, else when the harness shuts down (the test's teardown), so the test
that caused it fails with it instead of passing or timing out.
"""

import contextlib
import subprocess
import sys
import threading
import time

import pytest

rclpy = pytest.importorskip('rclpy')

from rclpy.context import Context  # noqa: E402
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402


class RosHarness:
    """Nodes of one test on one executor thread; helpers that wait with a deadline."""

    def __init__(self):
        self.context = Context()
        rclpy.init(context=self.context)
        # One thread, as each node runs in its own process: the multi-threaded executor
        # re-polls callbacks still running on its workers and starves the process of the GIL.
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes = []
        self._errors = []
        self._errors_lock = threading.Lock()
        self._stopping = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        """Spin until the executor or the context shuts down; keep what callbacks raise."""
        while True:
            try:
                self.executor.spin()
                return
            except ExternalShutdownException:
                return
            except Exception as error:
                if self._stopping or not self.context.ok():
                    # rclpy's own errors while the executor and context go down (its
                    # guard conditions vanish under a wait in progress)
                    return
                # keep spinning: the other nodes of the test still need their callbacks
                with self._errors_lock:
                    self._errors.append(error)

    def raise_callback_error(self):
        """Raise the first exception a callback raised since the last call (if any)."""
        with self._errors_lock:
            errors, self._errors = self._errors, []
        if errors:
            if len(errors) > 1:
                errors[0].add_note(f'{len(errors) - 1} more callback exceptions followed')
            raise errors[0]

    def add(self, node_class, **parameters):
        """Create ``node_class`` with parameter overrides and spin it."""
        overrides = [Parameter(name, value=value) for name, value in parameters.items()]
        node = node_class(context=self.context, parameter_overrides=overrides)
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def plain_node(self, name):
        """Create and spin a bare node for test publishers and subscriptions."""
        node = rclpy.create_node(name, context=self.context)
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def wait_for(self, predicate, timeout, message='condition'):
        """Wait until ``predicate()`` is true; fail the test after ``timeout`` seconds.

        A callback's exception is raised here as soon as it happened.
        """
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.raise_callback_error()
            if predicate():
                return
            time.sleep(0.02)
        self.raise_callback_error()
        pytest.fail(f'timed out after {timeout} s waiting for {message}')

    def remove(self, node, timeout=10.0):
        """Stop spinning ``node``, close it and destroy it.

        The executor's thread detaches and closes it between two callbacks, so none of the
        node's callbacks runs meanwhile (one could drive hardware after ``close``).
        """
        def detach():
            self.executor.remove_node(node)
            if hasattr(node, 'close'):
                node.close()
        task = self.executor.create_task(detach)
        self.wait_for(task.done, timeout, f'{node.get_name()} to be detached')
        self.raise_callback_error()
        node.destroy_node()
        self.nodes.remove(node)

    def shutdown(self):
        """Stop the executor, close and destroy every node, then the context.

        Raises the first exception a callback raised that no wait reported yet.
        """
        self._stopping = True
        self.executor.shutdown(timeout_sec=2.0)
        for node in list(self.nodes):
            if hasattr(node, 'close'):
                node.close()
            node.destroy_node()
        self.nodes.clear()
        rclpy.try_shutdown(context=self.context)
        self._thread.join(timeout=5.0)
        self.raise_callback_error()


@pytest.fixture
def ros():
    """Yield a :class:`RosHarness`; everything is torn down after the test."""
    harness = RosHarness()
    try:
        yield harness
    finally:
        harness.shutdown()


def collect_event_packets(node, topic, outputs, qos):
    """Subscribe ``node`` to the EventPacket stream ``topic``; append each packet's events.

    Skips the test where event_camera_msgs is not built (scripts/build_interfaces builds it).
    """
    from msg_adapters.event_packet import PacketReceiver
    messages = pytest.importorskip('event_camera_msgs.msg', reason='event_camera_msgs is not '
                                   'installed: build it with scripts/build_interfaces')
    # a new stream (seq 0 again) is decoded afresh
    receiver = PacketReceiver()
    return node.create_subscription(
        messages.EventPacket, topic, lambda data: outputs.append(receiver.receive(data).events),
        qos, raw=True)


class EventPacketTalker:
    """Publish event arrays on ``topic`` as one EventPacket stream (evt3, as the ingest does).

    Skips the test where event_camera_msgs is not built (scripts/build_interfaces builds it).
    """

    def __init__(self, node, topic, width, height, qos, encoding='evt3'):
        messages = pytest.importorskip('event_camera_msgs.msg', reason='event_camera_msgs is '
                                       'not installed: build it with scripts/build_interfaces')
        self.publisher = node.create_publisher(messages.EventPacket, topic, qos)
        self.size = (width, height)
        self.encoding = encoding
        self.writer = None
        self.restart()

    def restart(self):
        """Start a new stream (seq 0, fresh encoder state), as a restarted driver does."""
        from msg_adapters.event_packet import PacketWriter
        self.writer = PacketWriter(*self.size, self.encoding, 'cam')

    def publish(self, events, stamp_ns=0):
        """Encode ``events`` (after the last published) into the next packet and publish it."""
        self.publisher.publish(self.writer.pack(events, stamp_ns))

    def get_subscription_count(self):
        """Return the publisher's subscriber count."""
        return self.publisher.get_subscription_count()


@contextlib.contextmanager
def node_process(module, log, env=None, **parameters):
    """Run the node ``vibes_ros.nodes.<module>`` as a process of its own, its output to ``log``.

    ``env`` replaces the environment (default: this process's). Yields the
    ``subprocess.Popen``; one still running at the end is killed.
    """
    arguments = []
    for name, value in parameters.items():
        text = f'[{",".join(map(str, value))}]' if isinstance(value, (list, tuple)) else value
        arguments += ['-p', f'{name}:={text}']
    with open(log, 'wb') as output:
        process = subprocess.Popen(
            [sys.executable, '-m', f'vibes_ros.nodes.{module}', '--ros-args', *arguments],
            stdout=output, stderr=subprocess.STDOUT, env=env)
    try:
        yield process
    finally:
        if process.poll() is None:
            process.kill()
        process.wait()
