"""The estimator on centroid traces from any tracker (``vibes fit``).

Two layouts are read: one file per axis with ``position,time_s`` lines (the x file, then the y
file, sharing their times line by line, as the paper authors publish their traces), or one CSV
with columns t, x, y and optionally id (seconds and pixels; a header row may name them).

The fit runs the pipeline's harmonic-aware start on the whole trace (the fundamental is the
frequency whose harmonic series explains the spectrum), then least squares per track of K
harmonics of that fundamental beside the track's slow drift, fused into one plane as the
pipeline fuses its tracks. For comparison it also reports what one sine leaves: at the
fundamental, and at the strongest line (what a pure-sine estimator would lock to). With no K
given, the fit chooses it (:func:`choose_orders`).
"""

import dataclasses
import math
import pathlib

import numpy as np

from vibes_ros.core.estimation import harmonics, nufft_init
from vibes_ros.core.estimation.fusion import fuse
from vibes_ros.core.tracking.haste import SAMPLE_DTYPE


#: An order joins the chosen model when it takes at least this share off the rms left.
ORDER_GAIN = 0.05
#: The most orders the chosen model holds.
MAX_ORDERS = 8


class TraceError(ValueError):
    """A trace file that cannot be read."""


def _numbers(path):
    """Return (header names or None, (rows, columns) float array) of a comma/space table."""
    path = pathlib.Path(path)
    try:
        lines = [line.strip() for line in path.read_text().splitlines()]
    except (OSError, UnicodeDecodeError) as error:
        raise TraceError(f'cannot read {path}: {error}') from error
    lines = [line for line in lines if line and not line.startswith('#')]
    if not lines:
        raise TraceError(f'{path} holds no samples')
    header = None
    first = lines[0].replace(',', ' ').split()
    try:
        [float(value) for value in first]
    except ValueError:
        header, lines = [name.lower() for name in first], lines[1:]
    if not lines:
        raise TraceError(f'{path} holds no samples')
    try:
        rows = [[float(value) for value in line.replace(',', ' ').split()] for line in lines]
    except ValueError as error:
        raise TraceError(f'{path}: every line must hold numbers ({error})') from error
    if len({len(row) for row in rows}) != 1:
        raise TraceError(f'{path}: every line must hold the same number of values')
    table = np.array(rows, np.float64)
    if not np.isfinite(table).all():
        raise TraceError(f'{path}: a value is not finite')
    return header, table


def load_traces(paths):
    """Return the samples (SAMPLE_DTYPE, time-ordered) of one CSV or an x and a y trace file."""
    paths = [pathlib.Path(path) for path in paths]
    if len(paths) == 2:
        (_, x), (_, y) = _numbers(paths[0]), _numbers(paths[1])
        if x.shape[1] != 2 or y.shape[1] != 2:
            raise TraceError('an x and a y trace file hold "position,time_s" lines')
        if len(x) != len(y) or np.abs(x[:, 1] - y[:, 1]).max() > 1e-6:
            raise TraceError(f'{paths[0]} and {paths[1]} must share their times line by line')
        samples = np.zeros(len(x), SAMPLE_DTYPE)
        samples['t'] = np.round(x[:, 1] * 1e9).astype(np.int64)
        samples['x'], samples['y'] = x[:, 0], y[:, 0]
    elif len(paths) == 1:
        header, table = _numbers(paths[0])
        if header is None and table.shape[1] == 2:
            raise TraceError(f'{paths[0]} holds one axis ("position,time_s"): give the x file '
                             'and then the y file')
        names = header or ['t', 'x', 'y', 'id'][:table.shape[1]]
        if len(names) != table.shape[1] or len(set(names)) != len(names) or not (
                {'t', 'x', 'y'} <= set(names) <= {'t', 'x', 'y', 'id'}):
            raise TraceError(f'{paths[0]}: columns must be t, x, y and optionally id '
                             f'(got {names})')
        column = {name: table[:, names.index(name)] for name in names}
        samples = np.zeros(len(table), SAMPLE_DTYPE)
        samples['t'] = np.round(column['t'] * 1e9).astype(np.int64)
        samples['x'], samples['y'] = column['x'], column['y']
        samples['id'] = column['id'].astype(np.int64) if 'id' in column else 0
    else:
        raise TraceError(f'give one CSV (t, x, y[, id]) or an x and a y trace file, '
                         f'not {len(paths)} files')
    return samples[np.argsort(samples['t'], kind='stable')]


@dataclasses.dataclass(frozen=True)
class TrackFit:
    """One track's fit: (K, 4) plane, rest position, explained share and what it leaves."""

    id: int
    plane: np.ndarray
    rest: tuple
    quality: tuple
    residual_px: tuple
    sine_residual_px: tuple


@dataclasses.dataclass(frozen=True)
class TraceFit:
    """The fit of a set of traces; phases refer to ``t_ref_ns`` (the first sample)."""

    vibrating: bool
    reason: str
    omega: float
    t_ref_ns: int
    plane: np.ndarray
    tracks: tuple
    residual_px: tuple
    sine_residual_px: tuple
    strongest_omega: float
    strongest_residual_px: tuple
    samples: int


def _rms(chosen, omega, orders, t_ref_ns, omega_min):
    """Return (block, per-axis rms of what the fit leaves, per-axis share it explains)."""
    block, left = nufft_init.fit_track(chosen, omega, 0.0, t_ref_ns, orders, omega_min)
    share = nufft_init.explained(chosen, left, omega_min)
    return block, tuple(np.sqrt((left ** 2).mean(axis=0))), tuple(share)


def choose_orders(groups, omega, t_ref_ns, omega_min, max_orders=MAX_ORDERS):
    """Return the highest K <= ``max_orders`` whose order takes ORDER_GAIN off the rms left.

    The rms is pooled over every track and both axes; every order is tried, so a weak order
    below a strong one (a 4th harmonic over a faint 3rd) does not end the search.
    """
    left = []
    for orders in range(max_orders + 1):
        squares = [np.square(nufft_init.fit_track(chosen, omega, 0.0, t_ref_ns, orders,
                                                  omega_min)[1]).sum()
                   for chosen in groups.values()]
        left.append(math.sqrt(sum(squares)))
    gaining = [k for k in range(2, max_orders + 1) if left[k] <= (1.0 - ORDER_GAIN) * left[k - 1]]
    return max(gaining, default=1)


def fit_traces(samples, init_params, orders=None):
    """Return the TraceFit of ``samples`` (SAMPLE_DTYPE) with K = ``orders`` harmonics.

    ``orders`` None: K is chosen (:func:`choose_orders`) at the fundamental that a start with
    ``MAX_ORDERS`` finds (the start's frequency does not depend on its K, only its fit does).
    """
    params = dataclasses.replace(init_params, min_samples=min(init_params.min_samples, 16))
    groups = nufft_init.group_samples(samples, params.min_samples)
    t_ref = int(samples['t'].min()) if len(samples) else 0
    start = nufft_init.initialise(samples, params, orders=orders or MAX_ORDERS)
    if orders is None:
        orders = (choose_orders(groups, start.omega, t_ref, params.omega_min)
                  if start.vibrating else 1)
    strongest, strongest_residual = _strongest_sine(groups, params, t_ref)
    if not start.vibrating:
        empty = np.zeros((orders, harmonics.PLANE_COLUMNS))
        return TraceFit(False, start.reason, start.omega, t_ref, empty, (), (), (), strongest,
                        strongest_residual, len(samples))
    tracks, residual, sine = [], [], []
    for k, chosen in groups.items():
        block, left, share = _rms(chosen, start.omega, orders, t_ref, params.omega_min)
        _, sine_left, _ = _rms(chosen, start.omega, 1, t_ref, params.omega_min)
        plane, rest = harmonics.split_blocks(block, orders)
        tracks.append(TrackFit(k, plane[0], tuple(rest[0]), share, left, sine_left))
        residual.append(np.square(left) * len(chosen))
        sine.append(np.square(sine_left) * len(chosen))
    plane = fuse(np.array([track.plane for track in tracks]),
                 np.array([track.quality for track in tracks]))
    count = sum(len(chosen) for chosen in groups.values())
    return TraceFit(True, '', start.omega, t_ref, plane, tuple(tracks),
                    tuple(np.sqrt(np.sum(residual, axis=0) / count)),
                    tuple(np.sqrt(np.sum(sine, axis=0) / count)), strongest, strongest_residual,
                    len(samples))


def _strongest_sine(groups, params, t_ref):
    """Return (omega, per-axis rms left) of one sine at the strongest line of the band."""
    if not groups:
        return 0.0, ()
    omegas, power = nufft_init.periodogram(groups, params)
    band = np.flatnonzero((omegas >= params.omega_min) & (omegas <= params.omega_max))
    index = band[int(np.argmax(power[band]))]
    step = float(omegas[1] - omegas[0])
    t_mid = int(np.mean([int(chosen['t'][len(chosen) // 2]) for chosen in groups.values()]))
    omega = nufft_init.refine_fit(groups, float(omegas[index]), step, t_mid, [1],
                                  omega_min=params.omega_min)
    left = [np.square(_rms(chosen, omega, 1, t_ref, params.omega_min)[1]) * len(chosen)
            for chosen in groups.values()]
    count = sum(len(chosen) for chosen in groups.values())
    return omega, tuple(np.sqrt(np.sum(left, axis=0) / count))


def summary(fit):
    """Return the JSON summary of a TraceFit (the keys of ``vibes process --json``)."""
    def sine_form(plane):
        return harmonics.amplitudes(plane), harmonics.phases(plane, 0.0)

    amplitudes, phases = sine_form(fit.plane)
    out = {
        'frequency_hz': fit.omega / (2 * math.pi) if fit.vibrating else None,
        'omega_rad_s': fit.omega if fit.vibrating else None,
        'amplitude_px': amplitudes[0].tolist() if fit.vibrating else None,
        'phase_rad': phases[0].tolist() if fit.vibrating else None,
        'harmonics': [{'order': k + 1, 'amplitude_px': amplitudes[k].tolist(),
                       'phase_rad': phases[k].tolist()}
                      for k in range(1, len(fit.plane))] if fit.vibrating else [],
        'orders': len(fit.plane),
        't_ref_s': fit.t_ref_ns * 1e-9,
        'samples': fit.samples,
        'residual_px': list(fit.residual_px),
        'sine_residual_px': list(fit.sine_residual_px),
        'strongest_sine': {'frequency_hz': fit.strongest_omega / (2 * math.pi),
                           'residual_px': list(fit.strongest_residual_px)},
        'tracks': [],
    }
    if not fit.vibrating:
        out['reason'] = fit.reason
    for track in fit.tracks:
        amplitudes, phases = sine_form(track.plane)
        out['tracks'].append({'id': track.id, 'x': track.rest[0], 'y': track.rest[1],
                              'amplitude_px': amplitudes[0].tolist(),
                              'phase_rad': phases[0].tolist(), 'quality': list(track.quality),
                              'residual_px': list(track.residual_px)})
    return out
