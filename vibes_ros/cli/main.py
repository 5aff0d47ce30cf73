"""Entry point of the ``vibes`` command; each subcommand lives in its own module.

A subcommand module defines ``HELP`` (one line), ``configure(parser)`` and ``run(args) -> int``,
and keeps heavy imports inside ``run`` so ``vibes --help`` stays fast.
"""

import argparse
import importlib
import sys
import warnings

#: Subcommand name -> module path, in the order ``vibes --help`` lists them.
SUBCOMMANDS = {
    'info': 'vibes_ros.cli.info',
    'bench': 'vibes_ros.cli.bench',
    'simulate': 'vibes_ros.cli.simulate',
    'param': 'vibes_ros.cli.param',
    'process': 'vibes_ros.cli.process',
    'fit': 'vibes_ros.cli.fit',
    'eval': 'vibes_ros.cli.eval',
    'launch': 'vibes_ros.cli.launch',
    'demo': 'vibes_ros.cli.demo',
    'fuzz': 'vibes_ros.cli.fuzz',
}


class CommandError(Exception):
    """A user-facing failure: printed as ``vibes: error: ...`` with exit status 2."""


def build_parser():
    """Build the argument parser with every registered subcommand."""
    parser = argparse.ArgumentParser(
        prog='vibes', description='Vibration-induced event streams for static scenes.')
    subparsers = parser.add_subparsers(dest='command', metavar='COMMAND', required=True)
    for name, module_path in SUBCOMMANDS.items():
        module = importlib.import_module(module_path)
        subparser = subparsers.add_parser(name, help=module.HELP, description=module.HELP)
        module.configure(subparser)
        subparser.set_defaults(handler=module.run)
    return parser


def _message_shower(command, shown):
    """Return a ``warnings.showwarning`` that prints the package's own warnings as
    ``vibes COMMAND: warning: ...`` lines and hands the others to ``shown``."""
    def show(message, category, filename, lineno, file=None, line=None):
        if category.__module__.startswith('vibes_ros.'):
            print(f'vibes {command}: warning: {message}', file=sys.stderr)
        else:
            shown(message, category, filename, lineno, file, line)
    return show


def main(argv=None):
    """Run ``vibes`` with ``argv`` (default: the process arguments); return the exit status."""
    args = build_parser().parse_args(argv)
    with warnings.catch_warnings():
        warnings.showwarning = _message_shower(args.command, warnings.showwarning)
        try:
            return int(args.handler(args) or 0)
        except CommandError as error:
            print(f'vibes {args.command}: error: {error}', file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            print(f'vibes {args.command}: interrupted', file=sys.stderr)
            return 130


if __name__ == '__main__':
    sys.exit(main())
