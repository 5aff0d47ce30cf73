"""``vibes fit FILE... [--json]``: the estimator on centroid traces from any tracker.

For users who track with something else. Give one file per axis with ``position,time_s``
lines (the x file, then the y file; the format of the paper authors' published traces), or one
CSV with columns t, x, y and optionally id (seconds, pixels; a header row may name them).
The harmonic-aware start finds the fundamental on the whole trace, then each track gets a least
squares fit of ``--harmonics`` orders beside its slow drift (vibes_ros/core/estimation/traces.py);
by default the fit chooses the orders: the highest (up to 8) that takes 5 % off the rms left.
``--json`` prints the keys of ``vibes process --json`` that apply (frequency_hz, omega_rad_s,
amplitude_px, phase_rad, harmonics, tracks), the orders used and what the fit leaves:
residual_px [x, y] (rms,
the harmonic model), sine_residual_px (one sine at the fundamental) and strongest_sine (one
sine at the band's strongest line, where a pure-sine estimator would lock). Phases refer to the
first sample (t_ref_s).
"""

import json
import pathlib

from vibes_ros.cli.main import CommandError

HELP = 'fit the vibration model to centroid traces from any tracker'


def configure(parser):
    """Add the arguments of ``vibes fit``."""
    parser.add_argument('files', type=pathlib.Path, nargs='+', metavar='FILE',
                        help='one CSV (t, x, y[, id]) or an x and a y "position,time_s" file')
    parser.add_argument('--harmonics', type=int, default=None, metavar='K',
                        help='orders of the model (default: chosen, the highest of up to 8 '
                             'that takes 5 %% off the rms left)')
    parser.add_argument('--params', type=pathlib.Path, default=None,
                        help='ROS parameter file (default: config/vibes.yaml)')
    parser.add_argument('--json', action='store_true', help='print the result as JSON')


def run(args):
    """Run ``vibes fit``."""
    from vibes_ros.core.estimation.traces import TraceError, fit_traces, load_traces, summary
    from vibes_ros.core.params import ParameterError, default_config_path, load_params

    try:
        params = load_params(args.params if args.params else default_config_path())
    except ParameterError as error:
        raise CommandError(str(error)) from error
    orders = args.harmonics
    if orders is not None and not 1 <= orders <= 16:
        raise CommandError(f'--harmonics must be in [1, 16], got {orders}')
    try:
        samples = load_traces(args.files)
    except TraceError as error:
        raise CommandError(str(error)) from error
    result = summary(fit_traces(samples, params.init, orders))
    if args.json:
        print(json.dumps(result))
        return 0
    if result['frequency_hz'] is None:
        print(f'no vibration found in {result["samples"]} samples: {result["reason"]}')
        return 0
    print(f'{result["samples"]} samples, {len(result["tracks"])} track(s): fundamental '
          f'{result["frequency_hz"]:.3f} Hz, amplitude {result["amplitude_px"][0]:.2f} x '
          f'{result["amplitude_px"][1]:.2f} px')
    for harmonic in result['harmonics']:
        print(f'  order {harmonic["order"]}: {harmonic["amplitude_px"][0]:.2f} x '
              f'{harmonic["amplitude_px"][1]:.2f} px')
    strongest = result['strongest_sine']
    print(f'rms left (x, y): {_model(result["orders"])} {_pair(result["residual_px"])} px; '
          f'one sine at the fundamental {_pair(result["sine_residual_px"])} px; one sine at '
          f'the strongest line ({strongest["frequency_hz"]:.2f} Hz) '
          f'{_pair(strongest["residual_px"])} px')
    return 0


def _model(orders):
    return f'{orders} harmonic{"s" if orders > 1 else ""}'


def _pair(values):
    return f'{values[0]:.2f}, {values[1]:.2f}'
