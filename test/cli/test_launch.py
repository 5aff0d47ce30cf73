"""``vibes launch``: nodes as separate processes from one parameter file, clean Ctrl-C."""

import pathlib
import signal
import subprocess
import sys
import time

import pytest
import yaml

from msg_adapters.bags import iter_messages

pytestmark = pytest.mark.ros


def _config(tmp_path):
    """Write a parameter file: the motor at 50 Hz state rate, the recorder into tmp_path."""
    config = {
        'vibes_motor': {'ros__parameters': {'backend': 'sim', 'voltage': 2.2,
                                            'state_rate_hz': 50.0}},
        'vibes_recorder': {'ros__parameters': {'output': str(tmp_path / 'bag'),
                                               'topics': ['/vibes/motor/state'],
                                               'discovery_period': 0.05}},
    }
    path = tmp_path / 'vibes.yaml'
    path.write_text(yaml.safe_dump(config))
    return path


def test_launch_starts_nodes_and_stops_cleanly_on_ctrl_c(tmp_path):
    config = _config(tmp_path)
    launcher = subprocess.Popen(
        [sys.executable, '-m', 'vibes_ros', 'launch', '--config', str(config),
         '--nodes', 'vibes_recorder,vibes_motor', '--transport', 'local'],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 20
        bag = tmp_path / 'bag'
        # The recorder subscribes once the motor publishes; let it record a couple of seconds.
        while not list(bag.glob('*.mcap')):
            assert time.monotonic() < deadline, 'the recorder did not start'
            time.sleep(0.1)
        time.sleep(3.0)
        launcher.send_signal(signal.SIGINT)
        output, _ = launcher.communicate(timeout=20)
    finally:
        if launcher.poll() is None:
            launcher.kill()
    text = output.decode()
    assert launcher.returncode == 0, text
    assert "'vibes_recorder': 0" in text and "'vibes_motor': 0" in text
    assert (bag / 'metadata.yaml').is_file(), 'the recorder did not close its bag'
    states = [record for topic, _, _, record in iter_messages(bag)]
    # 50 Hz for about 2-3 s of recording, each carrying the configured voltage.
    assert len(states) > 40
    assert all(record.data[0] == pytest.approx(2.2) for record in states)


def test_launch_rejects_unknown_node_and_missing_config(tmp_path):
    result = subprocess.run([sys.executable, '-m', 'vibes_ros', 'launch', '--nodes', 'nope'],
                            capture_output=True, text=True, timeout=30)
    assert result.returncode == 2 and "no node 'nope'" in result.stderr
    result = subprocess.run([sys.executable, '-m', 'vibes_ros', 'launch', '--config',
                             str(tmp_path / 'absent.yaml')], capture_output=True, text=True,
                            timeout=30)
    assert result.returncode == 2 and 'does not exist' in result.stderr


def _node_processes(marker):
    """Return the pids of running processes whose command line mentions ``marker``."""
    pids = []
    for entry in pathlib.Path('/proc').iterdir():
        try:
            command = (entry / 'cmdline').read_bytes().replace(b'\0', b' ').decode()
        except OSError:
            continue
        if marker in command and 'vibes_ros.nodes.' in command:
            pids.append(int(entry.name))
    return pids


@pytest.mark.skipif(not sys.platform.startswith('linux'), reason='parent-death signal is Linux')
def test_nodes_stop_when_the_launcher_is_killed(tmp_path):
    config = _config(tmp_path)
    launcher = subprocess.Popen(
        [sys.executable, '-m', 'vibes_ros', 'launch', '--config', str(config),
         '--nodes', 'vibes_motor', '--transport', 'local'], stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 20
        while not _node_processes(str(config)):
            assert time.monotonic() < deadline, 'the motor node did not start'
            time.sleep(0.1)
    finally:
        launcher.kill()
        launcher.wait()
    deadline = time.monotonic() + 15
    while _node_processes(str(config)):
        assert time.monotonic() < deadline, 'a node outlived its killed launcher'
        time.sleep(0.1)
