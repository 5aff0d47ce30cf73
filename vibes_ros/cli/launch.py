"""``vibes launch [--config FILE]``: start the node graph as separate processes.

The same nodes and parameter file as ``ros2 launch vibes_ros vibes.launch.py``, for machines
without ros2 launch. Ctrl-C (or SIGTERM) is passed on to the nodes one by one, producers first
and the recorder last, so each consumer takes what it was sent and the recorder finishes its bag;
a node still running ``--grace`` seconds after its interrupt is terminated. ``--transport``
chooses the Fast DDS profile as the launch file's ``transport`` argument does (default robot:
shared memory on this host, UDP to other hosts).
"""

HELP = 'start the node graph (motor, ingest, tracker, compensator, recorder) as processes'

#: Seconds a node gets to finish after its interrupt before it is terminated.
DEFAULT_GRACE = 10.0

#: Seconds between one node's exit and the next one's interrupt (queues drain meanwhile).
DEFAULT_SETTLE = 0.5


def configure(parser):
    """Add the config, node selection and parameter override options."""
    parser.add_argument('--config', help='ROS parameter file (default: config/vibes.yaml)')
    parser.add_argument('--nodes', help='comma-separated node names to start (default: '
                        'vibes_recorder,vibes_compensator,vibes_tracker,vibes_motor,vibes_ingest)')
    parser.add_argument('--without', default='', help='comma-separated node names to leave out')
    parser.add_argument('-p', '--param', action='append', default=[], metavar='NODE:NAME:=VALUE',
                        help='parameter override passed to every node (repeatable)')
    parser.add_argument('--duration', type=float, default=0.0,
                        help='stop after this many seconds (0: run until Ctrl-C)')
    parser.add_argument('--grace', type=float, default=DEFAULT_GRACE,
                        help='seconds to wait for a clean stop (default %(default)s)')
    from vibes_ros.nodes.graph import DEFAULT_TRANSPORT, TRANSPORTS
    parser.add_argument('--transport', choices=TRANSPORTS, default=DEFAULT_TRANSPORT,
                        help="Fast DDS profile, as the launch file's transport argument: robot "
                        '(config/fastdds_robot.xml: shared memory, UDP to other hosts), local '
                        '(config/fastdds_local.xml: loopback only) or environment (the settings '
                        'as they are); default %(default)s')


def transport_env(transport, environ=None):
    """Return ``environ`` (default: this process's) for the nodes with Fast DDS ``transport``.

    ``robot`` and ``local`` set config/fastdds_<transport>.xml (beside the parameter file) and
    the node settings of ``graph.NODE_ENVIRONMENT`` (existing ones of those win);
    ``environment`` leaves the environment as it is.
    """
    import os

    from vibes_ros.cli.main import CommandError
    from vibes_ros.core.params import default_config_path
    from vibes_ros.nodes.graph import NODE_ENVIRONMENT
    env = dict(os.environ if environ is None else environ)
    if transport == 'environment':
        return env
    config = default_config_path()
    profile = None if config is None else config.parent / f'fastdds_{transport}.xml'
    if profile is None or not profile.is_file():
        raise CommandError(f'the Fast DDS profile of transport {transport} is missing: {profile}')
    env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(profile)
    for name, value in NODE_ENVIRONMENT.items():
        env.setdefault(name, value)
    return env


def node_command(node, config, overrides=()):
    """Return the argv that runs ``node`` with the parameter file and overrides."""
    import sys
    argv = [sys.executable, '-m', node.module, '--ros-args']
    if config is not None:
        argv += ['--params-file', str(config)]
    for override in overrides:
        argv += ['-p', override]
    return argv


class Graph:
    """The started node processes: start, watch, and stop them cleanly."""

    def __init__(self, nodes, config, overrides=(), env=None, log_dir=None, transport='local'):
        self.nodes = nodes
        self.config = config
        self.overrides = overrides
        self.env = transport_env(transport, env)
        self.log_dir = log_dir
        self.processes = {}

    def start(self):
        """Start every node in its own process (own process group: Ctrl-C reaches us first)."""
        import os
        import subprocess
        import time

        from vibes_ros.core.processes import exit_with_parent
        self.started = time.monotonic()
        for node in self.nodes:
            output = None
            if self.log_dir is not None:
                output = open(os.path.join(self.log_dir, f'{node.name}.log'), 'wb')
            self.processes[node.name] = subprocess.Popen(
                node_command(node, self.config, self.overrides), env=self.env,
                stdout=output, stderr=subprocess.STDOUT if output else None,
                start_new_session=True, preexec_fn=exit_with_parent)
        return self

    def exited(self):
        """Return ``{name: returncode}`` of the nodes that have stopped."""
        return {name: process.poll() for name, process in self.processes.items()
                if process.poll() is not None}

    def stop(self, grace=DEFAULT_GRACE, settle=DEFAULT_SETTLE):
        """Interrupt the nodes one by one, producers first, so consumers drain their queues.

        Each node gets ``grace`` s to exit after its SIGINT (then SIGTERM, then SIGKILL); the
        next one is interrupted ``settle`` s after it exited, so what it sent is taken first.
        """
        import signal
        import subprocess
        import time
        for name in reversed(list(self.processes)):
            process = self.processes[name]
            if process.poll() is not None:
                continue
            process.send_signal(signal.SIGINT)
            try:
                process.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                process.terminate()
                try:
                    process.wait(timeout=2.0)
                except subprocess.TimeoutExpired:
                    process.kill()
                    process.wait()
            time.sleep(settle)
        return {name: process.returncode for name, process in self.processes.items()}


def wait_for_recording_to_settle(bag, quiet_s=1.5, limit_s=60.0):
    """Wait until the MCAP files of ``bag`` stopped growing for ``quiet_s``; return the wait.

    The recorder writes as the graph drains its queues, so a settled bag means every consumer
    caught up; the returned seconds are how far the recording lagged behind.
    """
    import time
    start = time.monotonic()
    last, still_since = -1, start
    while time.monotonic() < start + limit_s:
        size = sum(path.stat().st_size for path in bag.glob('*.mcap'))
        if size != last:
            last, still_since = size, time.monotonic()
        elif time.monotonic() - still_since >= quiet_s:
            break
        time.sleep(0.1)
    return still_since - start


def select_nodes(chosen, without):
    """Return the GraphNodes named in ``chosen`` (default set if None) minus ``without``."""
    from vibes_ros.cli.main import CommandError
    from vibes_ros.nodes.graph import DEFAULT_NODES, node_by_name
    names = [name for name in (chosen.split(',') if chosen else DEFAULT_NODES) if name]
    excluded = {name for name in without.split(',') if name}
    try:
        return [node_by_name(name) for name in names if name not in excluded]
    except KeyError as error:
        raise CommandError(error.args[0]) from error


def _interrupt(signum, frame):
    """Turn SIGTERM into the KeyboardInterrupt that stops the graph."""
    raise KeyboardInterrupt


def run(args):
    """Start the graph, wait for Ctrl-C / the duration / a node exiting, then stop it."""
    import pathlib
    import signal
    import sys
    import time

    from vibes_ros.cli.main import CommandError
    from vibes_ros.core.params import default_config_path
    config = pathlib.Path(args.config) if args.config else default_config_path()
    if config is not None and not config.is_file():
        raise CommandError(f'parameter file {config} does not exist')
    nodes = select_nodes(args.nodes, args.without)
    if not nodes:
        raise CommandError('no node left to start')
    # SIGTERM stops the graph like Ctrl-C; SIGINT is re-armed since a shell that starts us in
    # the background hands it down ignored.
    signal.signal(signal.SIGTERM, _interrupt)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    graph = Graph(nodes, config, args.param, transport=args.transport).start()
    print(f'vibes launch: started {", ".join(graph.processes)} with {config}; Ctrl-C stops',
          file=sys.stderr)
    end = time.monotonic() + args.duration if args.duration > 0 else None
    status = 0
    try:
        while end is None or time.monotonic() < end:
            exited = graph.exited()
            if exited:
                print(f'vibes launch: node(s) exited: {exited}; stopping the graph',
                      file=sys.stderr)
                status = 1 if any(exited.values()) else 0
                break
            time.sleep(0.2)
    except KeyboardInterrupt:
        print('vibes launch: stopping', file=sys.stderr)
    codes = graph.stop(args.grace)
    print(f'vibes launch: exit codes {codes}', file=sys.stderr)
    return status
