"""A private rclpy context per test, spun in a background thread, with bounded waits."""

import threading
import time

import pytest

rclpy = pytest.importorskip('rclpy')

from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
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
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        try:
            self.executor.spin()
        except Exception:  # the executor raises once its context is shut down
            pass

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

    @staticmethod
    def wait_for(predicate, timeout, message='condition'):
        """Wait until ``predicate()`` is true; fail the test after ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return
            time.sleep(0.02)
        pytest.fail(f'timed out after {timeout} s waiting for {message}')

    def remove(self, node):
        """Stop spinning ``node``, close it and destroy it."""
        self.executor.remove_node(node)
        if hasattr(node, 'close'):
            node.close()
        node.destroy_node()
        self.nodes.remove(node)

    def shutdown(self):
        """Stop the executor, close and destroy every node, then the context."""
        self.executor.shutdown(timeout_sec=2.0)
        for node in list(self.nodes):
            if hasattr(node, 'close'):
                node.close()
            node.destroy_node()
        self.nodes.clear()
        rclpy.try_shutdown(context=self.context)
        self._thread.join(timeout=5.0)


@pytest.fixture
def ros():
    """Yield a :class:`RosHarness`; everything is torn down after the test."""
    harness = RosHarness()
    try:
        yield harness
    finally:
        harness.shutdown()
