"""``vibes bench NAME``: performance benchmarks that print their figure beside a peer's."""

import importlib

HELP = 'run a benchmark and print its figures (with the peer ratio measured in the same run)'

#: Benchmark name -> module with ``configure(parser)`` and ``run(args) -> int``.
BENCHMARKS = {
    'throughput': 'vibes_ros.bench.throughput',
    'decode': 'vibes_ros.bench.decode',
    'compensate': 'vibes_ros.bench.compensate',
    'pipeline': 'vibes_ros.bench.pipeline',
    'accuracy': 'vibes_ros.bench.accuracy',
    'depth': 'vibes_ros.bench.depth',
}


def configure(parser):
    """Add one sub-parser per benchmark."""
    subparsers = parser.add_subparsers(dest='benchmark', metavar='NAME', required=True)
    for name, module_path in BENCHMARKS.items():
        module = importlib.import_module(module_path)
        subparser = subparsers.add_parser(name, help=module.HELP, description=module.HELP)
        module.configure(subparser)
        subparser.set_defaults(benchmark_run=module.run)


def run(args):
    """Run the chosen benchmark."""
    return args.benchmark_run(args)
