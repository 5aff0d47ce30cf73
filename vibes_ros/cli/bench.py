"""``vibes bench [NAME]``: performance benchmarks that print their figure beside a peer's.

With NAME, that benchmark runs with its own options. Without, every benchmark runs in turn
(``--quick``: smaller runs of the same measurements) and one table of their figures follows;
``--json`` prints the figures as ``{name: {value, unit, peer, peer_value, ratio}}`` instead
(the benchmarks' own reports then go to stderr).
"""

import argparse
import contextlib
import importlib
import json
import sys

HELP = 'run the benchmarks and print their figures (with the peer ratio measured in the same run)'

#: Benchmark name -> module with ``configure(parser)`` and ``run(args) -> {name: Figure}``.
BENCHMARKS = {
    'decode': 'vibes_ros.bench.decode',
    'compensate': 'vibes_ros.bench.compensate',
    'pipeline': 'vibes_ros.bench.pipeline',
    'process': 'vibes_ros.bench.process',
    'throughput': 'vibes_ros.bench.throughput',
    'accuracy': 'vibes_ros.bench.accuracy',
    'depth': 'vibes_ros.bench.depth',
    'soak': 'vibes_ros.bench.soak',
}

#: Options of each benchmark under ``--quick``.
QUICK = {
    'decode': ['--events', '2000000', '--repeats', '2'],
    'compensate': ['--events', '2000000', '--repeat', '2'],
    'pipeline': ['--seconds', '0.5'],
    'process': ['--seconds', '0.5', '--resolutions', '640x480'],
    'throughput': ['--rates', '10', '--seconds', '1'],
    'accuracy': ['--only', '0', '--no-depth'],
    'depth': ['--seconds', '0.5', '--trackers', '16', '--repeats', '1'],
    'soak': ['--minutes', '0.5'],
}


def configure(parser):
    """Add the run-all options and one sub-parser per benchmark."""
    parser.add_argument('--quick', dest='bench_quick', action='store_true',
                        help='without NAME: smaller runs of every benchmark')
    parser.add_argument('--json', dest='bench_json', action='store_true',
                        help='print the figures as JSON on stdout (reports go to stderr)')
    subparsers = parser.add_subparsers(dest='benchmark', metavar='NAME')
    for name, module_path in BENCHMARKS.items():
        module = importlib.import_module(module_path)
        subparser = subparsers.add_parser(name, help=module.HELP, description=module.HELP)
        module.configure(subparser)
        subparser.set_defaults(benchmark_run=module.run)


def benchmark_args(name, quick):
    """Return the parsed default (or ``--quick``) options of benchmark ``name``."""
    module = importlib.import_module(BENCHMARKS[name])
    parser = argparse.ArgumentParser(prog=f'vibes bench {name}')
    module.configure(parser)
    args = parser.parse_args(QUICK[name] if quick else [])
    args.benchmark_run = module.run
    return args


def table(figures):
    """Return the figures as a text table, one row per figure."""
    lines = [f'{"figure":<36} {"value":>10} {"unit":<6} {"peer":<34} {"peer value":>10} '
             f'{"ratio":>7}']
    for name, figure in figures.items():
        ratio = '' if figure.ratio is None else f'{figure.ratio:.2f}'
        peer_value = '' if figure.peer_value is None else f'{figure.peer_value:.4g}'
        lines.append(f'{name:<36} {figure.value:>10.4g} {figure.unit:<6} {figure.peer:<34} '
                     f'{peer_value:>10} {ratio:>7}')
    return '\n'.join(lines)


def run(args):
    """Run the chosen benchmark, or all of them; print the table or the JSON."""
    from vibes_ros.cli.main import CommandError
    if args.benchmark is not None and args.bench_quick:
        raise CommandError('--quick is for the run of every benchmark; give '
                           f'{args.benchmark} its own options instead')
    runs = ([(args.benchmark, args)] if args.benchmark is not None else
            [(name, benchmark_args(name, args.bench_quick)) for name in BENCHMARKS])
    figures = {}
    report = sys.stderr if args.bench_json else sys.stdout
    with contextlib.redirect_stdout(report):
        for name, benchmark in runs:
            if len(runs) > 1:
                print(f'\n== vibes bench {name} ==', flush=True)
            figures.update(benchmark.benchmark_run(benchmark) or {})
    if args.bench_json:
        print(json.dumps({name: figure.as_json() for name, figure in figures.items()},
                         indent=1))
    elif len(runs) > 1:
        print('\n' + table(figures))
    return 0
