"""Quality-of-service profiles and the process boilerplate shared by every vibes_ros node."""

import contextlib
import faulthandler
import gc
import os
import signal
import threading
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import (
    DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy)

#: What metavision_driver / libcaer_driver offer on ``/event_camera/events``.
DRIVER_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE)

#: Event streams inside the graph: reliable, the newest 1000 messages queued per writer and per
#: reader, so a burst reaches a consumer that falls behind late, and one that stays behind loses
#: the oldest (its seq counts them) instead of queuing without bound (keep-all did: 10 MB per
#: 1000 small messages behind).
EVENT_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE)

#: Estimates, states, diagnostics: reliable, shallow.
STATE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=50, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE)

#: Sensor geometry (CameraInfo): the last message is kept for late subscribers.
LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL)

#: Preview images: the newest frame matters, old ones may be dropped.
PREVIEW_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=2, reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE)


def stamp_to_ns(stamp):
    """Return a builtin_interfaces/Time as integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def ns_to_stamp(t_ns, stamp):
    """Fill the builtin_interfaces/Time ``stamp`` from integer nanoseconds and return it."""
    stamp.sec, stamp.nanosec = divmod(int(t_ns), 1_000_000_000)
    return stamp


#: Seconds a node whose context a signal shut down may stay inside a callback; then it exits.
STUCK_CALLBACK_S = 2.0
#: Seconds an error out of spinning may precede the context's shutdown by a signal.
SHUTDOWN_GRACE_S = 1.0


def _exit_when_stuck(context, spun):
    """Exit the process if a signal shut ``context`` down and spinning did not end in time.

    A callback inside a first Numba compile cannot be interrupted (llvmlite ignores the
    KeyboardInterrupt that lands in its ctypes callbacks), and launch escalates after 5 s.
    """
    while context.ok():
        if spun.wait(0.1):
            return
    if not spun.wait(STUCK_CALLBACK_S):
        os._exit(0)


def _shut_down_within(context, seconds):
    """Return whether ``context`` is shut down now or within ``seconds``."""
    deadline = time.monotonic() + seconds
    while context.ok():
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.01)
    return True


class _Interrupts:
    """Ctrl-C as Python raises it, held back while a section runs that a cut would break."""

    def __init__(self):
        self.holding = 0
        self.pending = False

    def handle(self, signum, frame):
        """Raise KeyboardInterrupt now, or at the end of the section being held."""
        if self.holding:
            self.pending = True
            return
        signal.default_int_handler(signum, frame)

    @contextlib.contextmanager
    def held(self, raise_after=True):
        """Run the with-block to its end; a Ctrl-C that came meanwhile is raised after it.

        With ``raise_after`` False it is dropped instead: the process is ending anyway.
        """
        self.holding += 1
        try:
            yield
        finally:
            self.holding -= 1
            if not self.holding and self.pending:
                self.pending = False
                if raise_after:
                    raise KeyboardInterrupt


_INTERRUPTS = _Interrupts()
#: ``with uninterrupted(): ...`` (a bag write) runs to its end before Ctrl-C interrupts it.
uninterrupted = _INTERRUPTS.held


def spin_node(node_class, args=None):
    """Run one node until Ctrl-C / SIGTERM / external shutdown (the Jazzy idiom), then clean up."""
    # a node that crashes in native code logs every thread's Python stack
    faulthandler.enable()
    # before rclpy.init, whose signal handler calls the Python one it finds
    signal.signal(signal.SIGINT, _INTERRUPTS.handle)
    rclpy.init(args=args)
    spun = threading.Event()
    threading.Thread(target=_exit_when_stuck, args=(rclpy.get_default_context(), spun),
                     name='exit_when_stuck', daemon=True).start()
    node = None
    try:
        node = node_class()
        # Start-up objects (modules, type support) live on: collections skip them from now on.
        gc.freeze()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        # A signal that shuts the context down mid-wait can surface as another rclpy error,
        # even a moment before rclpy's signal thread has shut the context down.
        if not _shut_down_within(rclpy.get_default_context(), SHUTDOWN_GRACE_S):
            raise
    finally:
        spun.set()
        # a second Ctrl-C must not cut the clean-up short (the recorder's bag summary)
        with _INTERRUPTS.held(raise_after=False):
            if node is not None:
                node.close()
                node.destroy_node()
            rclpy.try_shutdown()
            # nor end the process with SIGINT's default action as the interpreter exits (it
            # restores that action where a Python handler was set, but leaves an ignored one)
            signal.signal(signal.SIGINT, signal.SIG_IGN)


def watch_diagnostics(node):
    """Return ``{node name: {key: value}}`` of ``/diagnostics``, kept up to date on ``node``."""
    from diagnostic_msgs.msg import DiagnosticArray

    from vibes_ros.nodes import graph
    latest = {}

    def on_diagnostics(message):
        for status in message.status:
            latest[status.name] = {value.key: value.value for value in status.values}
    node.create_subscription(DiagnosticArray, graph.DIAGNOSTICS, on_diagnostics, STATE_QOS)
    return latest


def diagnostics(node, values, message='ok', warn=False):
    """Return a one-status DiagnosticArray named after ``node`` with ``values`` as key/values."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    status = DiagnosticStatus(
        level=DiagnosticStatus.WARN if warn else DiagnosticStatus.OK, name=node.get_name(),
        message=message, hardware_id='vibes_ros',
        values=[KeyValue(key=key, value=f'{value:.6g}' if isinstance(value, float) else
                         str(value)) for key, value in values.items()])
    array = DiagnosticArray(status=[status])
    array.header.stamp = node.get_clock().now().to_msg()
    return array


def count_sequence(node, received, topic):
    """Count and log the messages missing before a ReceivedPacket, and a restarted stream.

    ``node.counters`` holds ``sequence_gaps`` (messages lost between the publisher and this
    node, as ``seq`` shows) and ``input_restarts``.
    """
    seq = received.packet.seq
    if received.missing:
        node.counters['sequence_gaps'] += received.missing
        warn_missing(node, topic, seq, received.missing, node.counters['sequence_gaps'])
    if received.restarted:
        node.counters['input_restarts'] += 1
        node.get_logger().info(f'{topic} started a new stream (seq {seq})')


def warn_missing(node, topic, seq, missing, total):
    """Log the ``missing`` messages before ``seq`` on ``topic`` (``total`` so far)."""
    node.get_logger().warning(f'{missing} messages missing before seq {seq} on {topic} '
                              f'({total} so far)', throttle_duration_sec=2.0)
