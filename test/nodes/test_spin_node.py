"""The node process boilerplate: one SIGINT ends a node, also one stuck inside a callback."""

import signal
import subprocess
import sys
import time

import pytest

from vibes_ros.nodes.common import STUCK_CALLBACK_S

pytestmark = pytest.mark.ros

#: A node run by spin_node: ``busy`` makes its first callback ignore KeyboardInterrupt for a
#: minute (as a Numba compile does), ``raise`` turns the interrupt into a RuntimeError (as
#: rclpy's bindings do when it lands in a take), ``fail`` raises one without a signal, ``held``
#: sleeps a second inside ``uninterrupted()`` (as the recorder writes) and then writes the
#: file named last with ``.held``; its close() takes 3 s, then writes the file named last;
#: ``linger`` goes on for a second after spin_node returns (an interpreter's slow exit), then
#: writes it with ``.exited``.
NODE_SCRIPT = '''
import pathlib, sys, time
from rclpy.node import Node
from vibes_ros.nodes.common import spin_node, uninterrupted
mode, closed = sys.argv[1], pathlib.Path(sys.argv[2])

class Node_(Node):
    def __init__(self):
        super().__init__('spin_node_test')
        self.create_timer(0.1, self.tick)

    def tick(self):
        end = time.monotonic() + (60.0 if mode == 'busy' else 0.0)
        print('spinning', flush=True)
        if mode == 'fail':
            raise RuntimeError('a callback failed')
        if mode == 'held':
            with uninterrupted():
                time.sleep(1.0)
                closed.with_suffix('.held').write_text('held')
        if mode == 'raise':
            try:
                time.sleep(60.0)
            except KeyboardInterrupt:
                raise RuntimeError('Unable to convert call argument')
        while time.monotonic() < end:
            try:
                while time.monotonic() < end:
                    time.sleep(0.01)
            except KeyboardInterrupt:
                pass

    def close(self):
        time.sleep(3.0)
        closed.write_text('closed')

spin_node(Node_)
if mode == 'linger':
    time.sleep(1.0)
    closed.with_suffix('.exited').write_text('exited')
'''


def _run(tmp_path, mode, interrupt=True, again_after_s=None):
    """Run the node, SIGINT it once it spins; return (exit code, seconds to exit, closed).

    ``again_after_s``: a second SIGINT that long after the first (a user pressing Ctrl-C twice).
    """
    closed = tmp_path / 'closed'
    process = subprocess.Popen([sys.executable, '-c', NODE_SCRIPT, mode, str(closed)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert process.stdout.readline().strip() == 'spinning'
        time.sleep(0.5)  # inside the callback's loop
        if interrupt:
            process.send_signal(signal.SIGINT)
        sent = time.monotonic()
        if again_after_s is not None:
            time.sleep(again_after_s)
            process.send_signal(signal.SIGINT)
        code = process.wait(timeout=90)
        return code, time.monotonic() - sent, closed.is_file(), process.stderr.read()
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


def test_node_stuck_in_a_callback_exits_soon_after_sigint(tmp_path):
    code, seconds, closed, _ = _run(tmp_path, 'busy')
    # launch sends SIGTERM 5 s after its SIGINT; the callback alone would take a minute
    assert code == 0 and seconds < STUCK_CALLBACK_S + 2.5, (code, seconds)
    assert not closed, seconds


def test_node_that_left_spinning_finishes_its_cleanup(tmp_path):
    code, seconds, closed, _ = _run(tmp_path, 'idle')
    # close() takes longer than STUCK_CALLBACK_S: the guard leaves it alone
    assert code == 0 and closed and seconds >= 3.0, (code, seconds)


def test_a_second_sigint_while_the_node_closes_lets_the_close_finish(tmp_path):
    # the recorder's close writes the MCAP summary and metadata.yaml: cut, the bag is unclosed
    code, seconds, closed, stderr = _run(tmp_path, 'idle', again_after_s=1.0)
    assert code == 0 and closed and 'Traceback' not in stderr, stderr
    assert seconds >= 3.0, seconds


def test_a_sigint_after_the_clean_up_does_not_end_the_exiting_process(tmp_path):
    # Python restores SIGINT's default action as it exits: a second Ctrl-C there ended the
    # recorder with -2 after its bag had closed
    code, seconds, closed, stderr = _run(tmp_path, 'linger', again_after_s=3.5)
    assert code == 0 and closed and 'Traceback' not in stderr, (code, stderr)
    assert (tmp_path / 'closed.exited').is_file() and seconds >= 4.0, seconds


def test_an_error_that_the_sigint_raised_is_a_clean_exit(tmp_path):
    # the error may reach spin_node before rclpy's signal thread has shut the context down
    # (seen once in the launch test); this run need not hit that moment
    code, _, closed, stderr = _run(tmp_path, 'raise')
    assert code == 0 and closed and 'Traceback' not in stderr, stderr


def test_a_held_section_runs_to_its_end_before_the_sigint_ends_the_node(tmp_path):
    # the recorder's bag write: a KeyboardInterrupt inside it left an MCAP record of size 0
    code, seconds, closed, stderr = _run(tmp_path, 'held')
    assert code == 0 and closed and 'Traceback' not in stderr, stderr
    assert (tmp_path / 'closed.held').is_file() and seconds >= 0.4, seconds


def test_an_error_without_a_signal_still_ends_the_node_with_its_traceback(tmp_path):
    code, _, closed, stderr = _run(tmp_path, 'fail', interrupt=False)
    assert code != 0 and closed and 'RuntimeError: a callback failed' in stderr, stderr
