"""The robot install path for real: colcon builds the package into a workspace, and the real
``launch`` / ``launch_ros`` packages run launch/vibes.launch.py from its install tree.

colcon and the launch packages' dependencies come from requirements-robot.txt (scripts/robot_tools
installs them into .venv/robot-tools); ``launch``, ``launch_ros`` and the sources of
``composition_interfaces`` are the unmodified Jazzy packages in ../shared/third_party/ros2-jazzy
(scripts/test builds composition_interfaces into the venv).
"""

import contextlib
import importlib.util
import os
import pathlib
import re
import shutil
import signal
import subprocess
import sys
import time

import pytest
import yaml

from msg_adapters.bags import iter_event_packets
from vibes_ros.nodes import graph

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ROOT = pathlib.Path(__file__).resolve().parents[1]
THIRD_PARTY = ROOT.parent / 'shared' / 'third_party' / 'ros2-jazzy'
TOOLS = pathlib.Path(sys.prefix) / 'robot-tools'
#: What setup.py installs from (the rest of the clone is no part of the package).
PACKAGE_FILES = ('setup.py', 'setup.cfg', 'package.xml', 'resource', 'config', 'launch',
                 'vibes_ros', 'msg_adapters')
#: What ``ros2 launch PACKAGE FILE ARG:=VALUE...`` does with launch.LaunchService.
LAUNCH_RUNNER = '''
import sys
from launch import LaunchService
from launch.actions import IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
arguments = [tuple(argument.split(':=', 1)) for argument in sys.argv[2:]]
service = LaunchService(argv=sys.argv[2:])
service.include_launch_description(IncludeLaunchDescription(
    PythonLaunchDescriptionSource(sys.argv[1]), launch_arguments=arguments))
sys.exit(service.run())
'''
#: Seconds a cold start may take (Numba compiles every kernel of the installed copy once).
START_TIMEOUT_S = 240.0
#: Seconds from the first ingested events to the first compensated ones in the recorder (the
#: compensator compiles its kernels before it subscribes: 0.05-0.16 s on the loaded 2-core
#: machine with a cold cache; 6-23 s when it compiled at the first packet).
COMPENSATED_WITHIN_S = 5.0
#: Seconds each node has to exit after one SIGINT (launch sends SIGTERM after 5).
STOP_WITHIN_S = 5.0


@pytest.fixture(scope='module')
def install():
    """Build the package with colcon into build/robot_ws (made anew); return the install prefix.

    The workspace keeps one path so that Numba's cache of the installed modules (keyed by their
    path and time stamps, which the copies keep) serves the next run.
    """
    if not (TOOLS / 'colcon_core').is_dir():
        pytest.skip(f'colcon is not installed in {TOOLS}: run scripts/robot_tools')
    workspace = ROOT / 'build' / 'robot_ws'
    shutil.rmtree(workspace, ignore_errors=True)
    source = workspace / 'src' / 'vibes_ros'
    source.mkdir(parents=True)
    ignore = shutil.ignore_patterns('__pycache__', '*.egg-info')
    for name in PACKAGE_FILES:
        path = ROOT / name
        if path.is_dir():
            shutil.copytree(path, source / name, ignore=ignore)
        else:
            shutil.copy2(path, source / name)
    env = dict(os.environ, PYTHONPATH=str(TOOLS))
    result = subprocess.run([sys.executable, '-m', 'colcon', 'build', '--paths', str(source)],
                            cwd=workspace, env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
    return workspace / 'install' / 'vibes_ros'


def _site_packages(prefix):
    return prefix / 'lib' / f'python{sys.version_info[0]}.{sys.version_info[1]}' / 'site-packages'


def test_colcon_install_tree(install, tmp_path):
    index = install / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'vibes_ros'
    assert index.is_file(), 'no ament index resource: ros2 launch could not find the package'
    share = install / 'share' / 'vibes_ros'
    assert (share / 'package.xml').read_bytes() == (ROOT / 'package.xml').read_bytes()
    for folder in ('launch', 'config'):
        shipped = sorted(path.name for path in (ROOT / folder).iterdir())
        assert sorted(path.name for path in (share / folder).iterdir()) == shipped
    for executable in [node.executable for node in graph.NODES] + ['vibes']:
        path = install / 'lib' / 'vibes_ros' / executable
        assert os.access(path, os.X_OK), f'{path} is missing or not executable'
        interpreter = path.read_text().splitlines()[0].removeprefix('#!')
        assert os.path.samefile(interpreter, sys.executable), (path, interpreter)
    # The installed modules run, not the clone's (a folder outside the clone, as on a robot).
    result = subprocess.run(
        [sys.executable, '-c', 'import vibes_ros.nodes.ingest as m; print(m.__file__)'],
        env=_launch_env(install, with_launch=False), cwd=tmp_path, capture_output=True,
        text=True, timeout=60)
    assert result.stdout.strip().startswith(str(_site_packages(install))), result


def _launch_env(install, with_launch=True, log_dir=None):
    """Return the environment of a sourced install tree (and the launch packages)."""
    paths = [str(_site_packages(install))]
    if with_launch:
        paths = [str(THIRD_PARTY / 'launch'), str(THIRD_PARTY / 'launch_ros'), *paths,
                 str(TOOLS)]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(paths), AMENT_PREFIX_PATH=str(install))
    if log_dir is not None:
        env['ROS_LOG_DIR'] = str(log_dir)
    return env


@pytest.fixture
def launch_ready():
    """Skip unless the launch packages and composition_interfaces are there."""
    if not THIRD_PARTY.is_dir():
        pytest.skip(f'{THIRD_PARTY} is absent: the ROS 2 launch packages are not beside this '
                    'clone')
    if importlib.util.find_spec('composition_interfaces') is None:
        pytest.skip('composition_interfaces is not installed: scripts/build_interfaces '
                    f'{THIRD_PARTY / "composition_interfaces"}')
    if not (TOOLS / 'osrf_pycommon').is_dir():
        pytest.skip(f'osrf_pycommon is not installed in {TOOLS}: run scripts/robot_tools')


def _test_config(tmp_path):
    """Write config/vibes.yaml with values apart from the nodes' defaults and a short source.

    The source starts once tracker, compensator and recorder take its events and the recorder
    the compensated ones (as `vibes demo` does), so that every event can be counted through.
    """
    document = yaml.safe_load((ROOT / 'config' / 'vibes.yaml').read_text())
    changes = {
        'vibes_ingest': {'sim_seconds': 0.5, 'sim_seed': 3, 'wait_for_subscribers': 3,
                         'wait_for_topics': [graph.COMPENSATED], 'start_delay_s': 0.5},
        'vibes_motor': {'voltage': 2.2},
        'vibes_tracker': {'seeding': {'num_trackers': 6}},
        'vibes_compensator': {'preview_rate_hz': 5.0},
        'vibes_recorder': {'output': str(tmp_path / 'bag'), 'queue_depth': 500},
    }
    for node, values in changes.items():
        parameters = document[node]['ros__parameters']
        for name, value in values.items():
            if isinstance(value, dict):
                parameters[name].update(value)
            else:
                parameters[name] = value
    path = tmp_path / 'vibes.yaml'
    path.write_text(yaml.safe_dump(document))
    return path, document


def _flatten(parameters, prefix=''):
    """Return ROS parameter names (dotted) and values of a parameter-file section."""
    flat = {}
    for name, value in parameters.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f'{prefix}{name}.'))
        else:
            flat[f'{prefix}{name}'] = value
    return flat


@contextlib.contextmanager
def _test_node():
    """Yield an rclpy node of the test's own (and its context shut down afterwards)."""
    import rclpy
    rclpy.init(args=[])
    node = rclpy.create_node('robot_install_test', start_parameter_services=False)
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _check_graph_parameters(document, timeout):
    """Wait for every default node; check each one's parameters against the file."""
    from rclpy.parameter import parameter_value_to_python

    from vibes_ros.cli.param import ParameterClient
    with _test_node() as node:
        deadline = time.monotonic() + timeout
        while not set(graph.DEFAULT_NODES) <= set(node.get_node_names()):
            assert time.monotonic() < deadline, f'nodes up: {node.get_node_names()}'
            time.sleep(0.2)
        for name in graph.DEFAULT_NODES:
            expected = _flatten(document[name]['ros__parameters'])
            # A node compiling its kernels answers once done: wait as long as for the start.
            values = ParameterClient(node, name, timeout).get(list(expected))
            for (parameter, value), message in zip(expected.items(), values):
                live = parameter_value_to_python(message)
                live = list(live) if isinstance(live, (list, tuple)) else live
                assert live == value, f'{name} {parameter}: {live!r}, the file says {value!r}'


def _wait_until_compensated(events, timeout):
    """Wait until the compensator's diagnostics count ``events`` compensated events."""
    import rclpy

    from vibes_ros.nodes.common import watch_diagnostics
    with _test_node() as node:
        latest = watch_diagnostics(node)
        deadline = time.monotonic() + timeout
        while int(latest.get('vibes_compensator', {}).get('events_out', 0)) < events:
            assert time.monotonic() < deadline, f'{events} ingested, diagnostics: {latest}'
            rclpy.spin_once(node, timeout_sec=0.2)


def _wait_for_line(log, pattern, timeout, process):
    """Wait until the text file ``log`` has a line matching ``pattern``; return the match."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        match = re.search(pattern, log.read_text(errors='replace'))
        if match:
            return match
        assert process.poll() is None, log.read_text(errors='replace')
        time.sleep(0.2)
    pytest.fail(f'no {pattern!r} within {timeout} s:\n{log.read_text(errors="replace")}')


def _interrupt_and_time(process, pids):
    """SIGINT the process group once, as Ctrl-C in a terminal; return each pid's exit time."""
    os.killpg(process.pid, signal.SIGINT)
    sent = time.monotonic()
    exited = {}
    while len(exited) < len(pids) and time.monotonic() < sent + 30.0:
        for name, pid in pids.items():
            if name not in exited and not _alive(pid):
                exited[name] = time.monotonic() - sent
        time.sleep(0.02)
    process.wait(timeout=30.0)
    return exited


def _environment(pid):
    """Return the environment of the running process ``pid``."""
    items = pathlib.Path(f'/proc/{pid}/environ').read_bytes().decode().split('\0')
    return dict(item.split('=', 1) for item in items if '=' in item)


def _alive(pid):
    """Return True while ``pid`` runs (not yet exited, or a zombie not yet reaped)."""
    try:
        state = pathlib.Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
    except OSError:
        return False
    return state != 'Z'


def _run_graph(command, install, tmp_path, document, node_pids):
    """Start ``command``; check the nodes' parameters; once the source finished, send one SIGINT.

    Return (exit code, output, seconds from the SIGINT to each node's exit); ``node_pids(text)``
    returns ``{node name: pid}`` from the output.
    """
    log = tmp_path / 'launch.log'
    with open(log, 'wb') as output:
        # Started outside the clone, so that `python -m` finds the installed modules only.
        process = subprocess.Popen(command, env=_launch_env(install, log_dir=tmp_path / 'logs'),
                                   cwd=tmp_path, stdout=output, stderr=subprocess.STDOUT,
                                   start_new_session=True)
    try:
        _check_graph_parameters(document, START_TIMEOUT_S)
        finished = _wait_for_line(log, r"source finished .*'events': (\d+)", START_TIMEOUT_S,
                                  process)
        # ros2 launch interrupts every node at once: the compensator's queue must be empty.
        _wait_until_compensated(int(finished.group(1)), START_TIMEOUT_S)
        pids = node_pids(log.read_text(errors='replace'))
        assert set(pids) == set(graph.DEFAULT_NODES), pids
        # Tests keep to loopback: every node runs with the local profile of the install.
        profile = str(install / 'share' / 'vibes_ros' / 'config' / 'fastdds_local.xml')
        for name, pid in pids.items():
            assert _environment(pid).get('FASTRTPS_DEFAULT_PROFILES_FILE') == profile, name
        time.sleep(2.0)  # the recorder takes the last messages
        exited = _interrupt_and_time(process, pids)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
    text = log.read_text(errors='replace')
    assert len(exited) == len(graph.DEFAULT_NODES), (exited, text)
    # (A SIGINT that lands in a Numba compile at start-up is reported as ignored there, and the
    # node stops all the same.)
    assert 'Exception in thread' not in text, text
    # the tracker's depth-map worker process ignores the Ctrl-C: its parent stops it
    assert 'Process SpawnProcess' not in text, text
    return process.returncode, text, exited


def _check_compensated_recording(bag):
    """Check that every ingested event reached the recorder compensated, within seconds."""
    first, events = {}, {}
    for topic in (graph.EVENTS, graph.COMPENSATED):
        for t_ns, _, _, result in iter_event_packets(bag, topic):
            first.setdefault(topic, t_ns)
            events[topic] = events.get(topic, 0) + len(result.events)
    assert graph.COMPENSATED in first, f'no compensated events recorded: {events}'
    latency = (first[graph.COMPENSATED] - first[graph.EVENTS]) * 1e-9
    print(f'first compensated events {latency:.2f} s after the first ingested; {events}')
    assert latency < COMPENSATED_WITHIN_S
    assert events[graph.COMPENSATED] == events[graph.EVENTS] > 0


def test_launch_file_runs_the_graph_from_the_install_tree(install, launch_ready, tmp_path):
    config, document = _test_config(tmp_path)
    launch_file = install / 'share' / 'vibes_ros' / 'launch' / 'vibes.launch.py'
    names = {node.executable: node.name for node in graph.NODES}

    def node_pids(text):
        started = re.findall(r'\[INFO\] \[(\w+)-\d+\]: process started with pid \[(\d+)\]',
                             text)
        return {names[executable]: int(pid) for executable, pid in started}

    code, text, exited = _run_graph(
        [sys.executable, '-c', LAUNCH_RUNNER, str(launch_file), f'config:={config}',
         'transport:=local'],
        install, tmp_path, document, node_pids)
    print(f'seconds from one SIGINT to the exit of each node: {exited}')
    # launch sends SIGTERM to a process still running 5 s after the SIGINT
    assert max(exited.values()) < STOP_WITHIN_S, (exited, text)
    assert code == 0, text
    assert text.count('process has finished cleanly') == len(graph.DEFAULT_NODES), text
    assert 'SIGTERM' not in text, text
    # The simulated camera vibrates with the motor's voltage from the file, not a fallback.
    assert 'simulating 0.5 s of vev at 2.20 V' in text, text
    _check_compensated_recording(tmp_path / 'bag')


def test_vibes_launch_starts_the_same_graph(install, launch_ready, tmp_path):
    config, document = _test_config(tmp_path)
    modules = {node.module: node.name for node in graph.NODES}

    def node_pids(text):
        pids = {}
        for entry in pathlib.Path('/proc').iterdir():
            try:
                argv = (entry / 'cmdline').read_bytes().decode().split('\0')
            except OSError:
                continue
            if str(config) in argv and '-m' in argv:
                pids[modules[argv[argv.index('-m') + 1]]] = int(entry.name)
        return pids

    vibes = install / 'lib' / 'vibes_ros' / 'vibes'
    code, text, exited = _run_graph(
        [str(vibes), 'launch', '--config', str(config), '--transport', 'local'], install,
        tmp_path, document, node_pids)
    # The launcher interrupts the nodes one by one, each exits cleanly (code 0, no SIGTERM).
    print(f'seconds from one SIGINT to the exit of each node: {exited}')
    assert code == 0, text
    assert re.search(r'exit codes \{[^}]*\}', text).group(0).count(': 0') == len(exited), text
    assert 'simulating 0.5 s of vev at 2.20 V' in text, text
    _check_compensated_recording(tmp_path / 'bag')


#: A laptop beside the robot: wait for the graph's nodes; with ``watch``, receive compensated
#: events and diagnostics and set a parameter live; print what it saw as JSON.
OBSERVER = '''
import json, sys, time
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from event_camera_msgs.msg import EventPacket
from msg_adapters.event_packet import PacketStream
from vibes_ros.cli.param import ParameterClient
from vibes_ros.nodes import graph
from vibes_ros.nodes.common import EVENT_QOS, STATE_QOS
wait_s, watch = float(sys.argv[1]), sys.argv[2] == 'watch'
rclpy.init(args=[])
node = rclpy.create_node('laptop', start_parameter_services=False)
seen = {'nodes': [], 'events': 0, 'payload_bytes': 0, 'diagnostics': set(), 'set': None,
        'read_back': None}
deadline = time.monotonic() + wait_s
while time.monotonic() < deadline:
    seen['nodes'] = sorted(set(node.get_node_names()) & set(graph.DEFAULT_NODES))
    if len(seen['nodes']) == len(graph.DEFAULT_NODES):
        break
    time.sleep(0.2)
if watch and len(seen['nodes']) == len(graph.DEFAULT_NODES):
    stream = PacketStream()

    def on_events(message):
        seen['events'] += len(stream.decode(message).events)
        seen['payload_bytes'] += len(message.events)
    node.create_subscription(EventPacket, graph.COMPENSATED, on_events, EVENT_QOS)
    node.create_subscription(DiagnosticArray, graph.DIAGNOSTICS, lambda message: seen[
        'diagnostics'].update(status.name for status in message.status), STATE_QOS)
    client = ParameterClient(node, 'vibes_compensator', 30.0)
    seen['set'] = client.set('preview_rate_hz', 2.5).successful
    seen['read_back'] = client.get(['preview_rate_hz'])[0].double_value
    deadline = time.monotonic() + 60.0
    wanted = {'vibes_ingest', 'vibes_tracker', 'vibes_compensator'}
    while time.monotonic() < deadline and (seen['events'] == 0
                                           or not wanted <= seen['diagnostics']):
        rclpy.spin_once(node, timeout_sec=0.1)
seen['diagnostics'] = sorted(seen['diagnostics'])
print(json.dumps(seen))
'''
#: The test hosts' addresses on their own veth pair (no other interface is in the namespaces).
ROBOT_ADDRESS, LAPTOP_ADDRESS = '10.200.64.1', '10.200.64.2'


def _ip(*args):
    """Run one ``ip`` command; return its CompletedProcess."""
    return subprocess.run(['ip', *args], capture_output=True, text=True, timeout=30)


@pytest.fixture
def two_hosts():
    """Two network namespaces joined by a veth pair (a robot and a laptop); removed afterwards.

    Skips with the reason where the namespaces cannot be made (not root, no ``ip``, a sandbox
    without network namespaces).
    """
    if shutil.which('ip') is None:
        pytest.skip('two-host test: the ip command (iproute2) is not installed')
    if os.geteuid() != 0:
        pytest.skip('two-host test: creating network namespaces needs root')
    robot, laptop = f'vibes_robot_{os.getpid()}', f'vibes_laptop_{os.getpid()}'
    made = []
    try:
        for name in (robot, laptop):
            result = _ip('netns', 'add', name)
            if result.returncode != 0:
                pytest.skip(f'two-host test: ip netns add failed: {result.stderr.strip()}')
            made.append(name)
        links = (f'vbr{os.getpid() % 100000}', f'vbl{os.getpid() % 100000}')
        steps = [('link', 'add', links[0], 'netns', robot, 'type', 'veth', 'peer', 'name',
                  links[1], 'netns', laptop)]
        for name, link, address in ((robot, links[0], ROBOT_ADDRESS),
                                    (laptop, links[1], LAPTOP_ADDRESS)):
            steps += [('-n', name, 'addr', 'add', f'{address}/24', 'dev', link),
                      ('-n', name, 'link', 'set', 'lo', 'up'),
                      ('-n', name, 'link', 'set', link, 'up'),
                      # DDS discovers participants by multicast on the veth.
                      ('-n', name, 'route', 'add', '224.0.0.0/4', 'dev', link)]
        # (ip netns exec also mounts a /sys of the namespace, which some sandboxes refuse.)
        for step in steps + [('netns', 'exec', robot, sys.executable, '-c', 'pass')]:
            result = _ip(*step)
            if result.returncode != 0:
                pytest.skip(f'two-host test: ip {" ".join(step)} failed: {result.stderr.strip()}')
        yield robot, laptop, links[0]
    finally:
        for name in made:
            _ip('netns', 'delete', name)


def _sent_bytes(namespace, link):
    """Return the bytes sent so far on ``link`` of ``namespace``."""
    import json
    result = _ip('-j', '-s', '-n', namespace, 'link', 'show', 'dev', link)
    return json.loads(result.stdout)[0]['stats64']['tx']['bytes']


def _in_namespace(namespace, command):
    return ['ip', 'netns', 'exec', namespace, *command]


def _observe(laptop, env, wait_s, watch):
    """Run the laptop's observer in its namespace; return what it saw."""
    import json
    result = subprocess.run(
        _in_namespace(laptop, [sys.executable, '-c', OBSERVER, str(wait_s),
                               'watch' if watch else 'look']),
        env=env, capture_output=True, text=True, timeout=wait_s + 120)
    assert result.returncode == 0, result.stdout + result.stderr
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_robot_profile_reaches_a_second_host(install, launch_ready, two_hosts, tmp_path):
    robot, laptop, robot_link = two_hosts
    config, _ = _test_config(tmp_path)
    document = yaml.safe_load(config.read_text())
    document['vibes_ingest']['ros__parameters']['loop'] = True  # a stream that goes on
    config.write_text(yaml.safe_dump(document))
    launch_file = install / 'share' / 'vibes_ros' / 'launch' / 'vibes.launch.py'
    subnet = dict(_launch_env(install, log_dir=tmp_path / 'logs'),
                  ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET')
    subnet.pop('ROS_STATIC_PEERS', None)
    log = tmp_path / 'robot.log'
    with open(log, 'wb') as output:
        # The launch file's default transport: config/fastdds_robot.xml.
        process = subprocess.Popen(
            _in_namespace(robot, [sys.executable, '-c', LAUNCH_RUNNER, str(launch_file),
                                  f'config:={config}']),
            env=subnet, cwd=tmp_path, stdout=output, stderr=subprocess.STDOUT,
            start_new_session=True)
    try:
        _wait_for_line(log, r'simulating', START_TIMEOUT_S, process)
        laptop_env = dict(subnet, FASTRTPS_DEFAULT_PROFILES_FILE=str(
            install / 'share' / 'vibes_ros' / 'config' / 'fastdds_robot.xml'))
        sent_before = _sent_bytes(robot, robot_link)
        seen = _observe(laptop, laptop_env, START_TIMEOUT_S, watch=True)
        sent = _sent_bytes(robot, robot_link) - sent_before
        print(f'the laptop saw over the veth pair ({sent} bytes sent by the robot): {seen}')
        # The events crossed the veth pair (16 bytes each), not shared memory.
        assert sent > seen['payload_bytes'], (sent, seen)
        assert seen['nodes'] == sorted(graph.DEFAULT_NODES), seen
        assert seen['events'] > 0, seen
        assert seen['set'] is True and seen['read_back'] == 2.5, seen
        assert {'vibes_ingest', 'vibes_tracker', 'vibes_compensator'} <= set(
            seen['diagnostics']), seen
        # LOCALHOST keeps the laptop to itself; a static peer names the robot again.
        localhost = dict(laptop_env, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        assert _observe(laptop, localhost, 8.0, watch=False)['nodes'] == []
        peers = dict(localhost, ROS_STATIC_PEERS=ROBOT_ADDRESS)
        assert _observe(laptop, peers, 60.0, watch=False)['nodes'] == sorted(
            graph.DEFAULT_NODES)
    finally:
        os.killpg(process.pid, signal.SIGINT)
        try:
            process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
