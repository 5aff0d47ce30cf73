"""``vibes fuzz [--minutes M] [--target NAME...] [--engine E] [--seed N] [--input-timeout S]
[--json]``.

A fuzzing campaign: runs the targets of :mod:`vibes_ros.fuzz` (the same strategies and
properties the test suite runs for a few seconds) through hypothesis for ``--minutes`` in all,
shared equally, each run from a fresh seed. ``--engine atheris`` (where atheris installs:
requirements.txt pins it on x86-64) lets libFuzzer's coverage-guided mutation drive the same
strategies, one child process per target, which stops at its first failing input (``--seed``
does not apply). Progress goes to stderr; at the end one line per
target says how many inputs were tried and which distinct failures were found, with a shrunk
failing input each (``--json``:
``{target: {inputs, runs, seconds, slowest_input_s, failures: {failure: {count, example}}}}``).
The exit status is 1 when anything failed. An input that runs past ``--input-timeout`` is a
hang: the input and every thread's stack go to stderr and the campaign ends with status 3.
hypothesis is needed (requirements.txt pins it); a robot that only runs the nodes does without
it.
"""

import dataclasses
import json
import sys

from vibes_ros.cli.main import CommandError

HELP = 'fuzz the decoders, readers and parameter files for minutes'

#: Seconds between two progress lines of one target.
PROGRESS_INTERVAL_S = 10.0


def configure(parser):
    """Add the arguments of ``vibes fuzz``."""
    parser.add_argument('--minutes', type=float, default=5.0,
                        help='length of the whole campaign (default 5)')
    parser.add_argument('--target', nargs='+', metavar='NAME', default=None,
                        help='targets to run (default: all; unknown names list the choices)')
    parser.add_argument('--seed', type=int, default=None,
                        help='seed of the campaign (default: a fresh one)')
    parser.add_argument('--input-timeout', type=float, default=None, metavar='S',
                        help='seconds one input may take: a longer one is a hang that ends the '
                             'campaign with the input and every stack (exit 3; default 30)')
    parser.add_argument('--engine', choices=('hypothesis', 'atheris'), default='hypothesis',
                        help='what drives the inputs (default hypothesis; atheris: '
                             'coverage-guided libFuzzer mutation, one child per target)')
    parser.add_argument('--json', action='store_true', help='print the reports as JSON')


def _load():
    """Return the fuzz module, or raise CommandError where hypothesis is not installed."""
    try:
        from vibes_ros import fuzz
    except ImportError as error:
        if error.name != 'hypothesis':
            raise
        raise CommandError('vibes fuzz needs hypothesis: pip install hypothesis==6.170.15 '
                           '(pinned in requirements.txt)') from error
    return fuzz


def _progress_printer():
    """Return a progress callback that prints a target's counts every PROGRESS_INTERVAL_S."""
    printed = {}

    def show(report, elapsed, seconds):
        if elapsed - printed.get(report.name, -PROGRESS_INTERVAL_S) < PROGRESS_INTERVAL_S \
                and elapsed < seconds:
            return
        printed[report.name] = elapsed
        print(f'[fuzz] {report.name}: {report.inputs} inputs, {len(report.failures)} distinct '
              f'failures ({min(elapsed, seconds):.0f} of {seconds:.0f} s)', file=sys.stderr,
              flush=True)
    return show


def _atheris_campaign(fuzz, names, seconds, timeout):
    """Return the reports of ``names`` run under atheris for ``seconds`` in all."""
    import importlib.util
    if importlib.util.find_spec('atheris') is None:
        raise CommandError('vibes fuzz --engine atheris needs atheris: pip install '
                           'atheris==3.0.0 (pinned in requirements.txt, x86-64 wheels)')
    share = seconds / len(names)
    reports = []
    for name in names:
        print(f'[fuzz] {name}: atheris for {share:.0f} s', file=sys.stderr, flush=True)
        reports.append(fuzz.run_atheris_target(name, share, timeout))
        report = reports[-1]
        print(f'[fuzz] {name}: {report.inputs} inputs, {len(report.failures)} distinct '
              f'failures', file=sys.stderr, flush=True)
    return reports


def run(args):
    """Run ``vibes fuzz``."""
    fuzz = _load()
    names = args.target or list(fuzz.TARGETS)
    unknown = [name for name in names if name not in fuzz.TARGETS]
    if unknown:
        raise CommandError(f'unknown targets {unknown}; choose from {", ".join(fuzz.TARGETS)}')
    if not args.minutes > 0:
        raise CommandError(f'--minutes must be > 0, got {args.minutes}')
    timeout = fuzz.INPUT_TIMEOUT_S if args.input_timeout is None else args.input_timeout
    if not timeout > 0:
        raise CommandError(f'--input-timeout must be > 0, got {timeout}')
    if args.engine == 'atheris':
        reports = _atheris_campaign(fuzz, names, 60.0 * args.minutes, timeout)
    else:
        reports = fuzz.run_campaign(names, 60.0 * args.minutes, _progress_printer(), args.seed,
                                    timeout)
    failed = any(report.failures for report in reports)
    if args.json:
        print(json.dumps({report.name: {key: value for key, value in
                                        dataclasses.asdict(report).items() if key != 'name'}
                          for report in reports}))
        return int(failed)
    print(f'{"target":<14}{"inputs":>9}{"runs":>6}{"slowest s":>11}  failures')
    for report in reports:
        print(f'{report.name:<14}{report.inputs:>9}{report.runs:>6}'
              f'{report.slowest_input_s:>11.3f}  {len(report.failures) or "none"}')
    for report in reports:
        for failure, entry in report.failures.items():
            print(f'\n{report.name}: {failure} ({entry["count"]} runs)\n{entry["example"]}')
    print(f'\n{sum(report.inputs for report in reports)} inputs in '
          f'{sum(report.seconds for report in reports):.0f} s; '
          f'{"failures above" if failed else "nothing failed"}')
    return int(failed)
