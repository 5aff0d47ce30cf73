"""``vibes bench compensate``: the compensation kernel's speed on one core at 1280x720.

Synthetic time-ordered events with microsecond stamps (EVT 3.0 resolution) at a given event
rate; the kernel (displacement once per distinct timestamp) runs beside, in the same run, the
same kernel recomputing sin/cos for every event and the same maths vectorised in numpy. The
same events as EVT 3.0 bytes are then compensated both ways a node can: decoded, compensated
and encoded again, or shifted in their words (compensation_evt3). Figures are the best of
``--repeat`` runs, in millions of events per second.
"""

import time

HELP = 'compensation kernel speed (Mev/s, one core, 1280x720) beside per-event and numpy baselines'


def configure(parser):
    """Add the benchmark's options."""
    parser.add_argument('--events', type=int, default=20_000_000, help='events per run')
    parser.add_argument('--rate-mev', type=float, default=20.0,
                        help='event rate of the synthetic stream (Mev/s of sensor time)')
    parser.add_argument('--resolution', default='1280x720', help='sensor WxH')
    parser.add_argument('--repeat', type=int, default=3, help='runs per variant (best is kept)')
    parser.add_argument('--undistort', action='store_true', help='also time the LUT variant')


def synthetic_events(count, width, height, rate_mev, seed=0):
    """Return ``count`` uniform random events, time-ordered, stamped in whole microseconds."""
    import numpy as np

    from vibes_ros.core.events import make_events
    rng = np.random.default_rng(seed)
    span_us = max(int(count / rate_mev), 1)
    t_ns = np.sort(rng.integers(0, span_us, count)) * 1000
    return make_events(rng.integers(0, width, count), rng.integers(0, height, count),
                       rng.integers(0, 2, count), t_ns)


def numpy_compensate(events, t_ref_ns, theta_ref, omega, coefficients, width, height):
    """Return the compensated events by vectorised numpy (the baseline)."""
    import numpy as np
    a_x, b_x, a_y, b_y = coefficients
    theta = theta_ref + omega * (events['t'] - t_ref_ns) * 1e-9
    s, c = np.sin(theta), np.cos(theta)
    x = np.floor(events['x'] - (a_x * s + b_x * c) + 0.5)
    y = np.floor(events['y'] - (a_y * s + b_y * c) + 0.5)
    keep = (x >= 0) & (y >= 0) & (x < width) & (y < height)
    out = events[keep].copy()
    out['x'], out['y'] = x[keep], y[keep]
    return out


def best_of(repeat, function):
    """Return the shortest wall time of ``repeat`` calls of ``function``."""
    best = float('inf')
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - start)
    return best


def run(args):
    """Run the benchmark and print Mev/s per variant with the ratios."""
    import numba
    import numpy as np

    from vibes_ros.core.compensation import compensate, global_grid, interleaved_lut
    from vibes_ros.core.undistort import undistortion_lut

    numba.set_num_threads(1)
    width, height = (int(v) for v in args.resolution.split('x'))
    events = synthetic_events(args.events, width, height, args.rate_mev)
    coefficients = (2.1, -0.8, 1.3, 0.9)
    grid = global_grid(*coefficients)
    call = (0, 0.3, 2 * 3.141592653589793 * 50.0, grid, width, height)
    compensate(events[:1000], *call)
    compensate(events[:1000], *call, share_timestamps=False)
    reused = np.empty_like(events)
    rows = [('kernel, per distinct timestamp, output reused',
             best_of(args.repeat, lambda: compensate(events, *call, out=reused)))]
    rows.append(('kernel, per distinct timestamp, fresh output',
                 best_of(args.repeat, lambda: compensate(events, *call))))
    rows.append(('kernel, sin/cos for every event',
                 best_of(args.repeat, lambda: compensate(events, *call,
                                                         share_timestamps=False))))
    rows.append(('numpy vectorised', best_of(
        1, lambda: numpy_compensate(events, 0, 0.3, call[2], coefficients, width, height))))
    if args.undistort:
        lut = interleaved_lut(undistortion_lut(width, height, 1047.56, 1047.56, 641.74, 366.11,
                                               (-0.4353, 0.1981, 0.00103, -0.00042, 0.0)))
        compensate(events[:1000], *call, undistort_lut=lut)
        rows.insert(2, ('kernel + undistortion LUT, output reused', best_of(
            args.repeat, lambda: compensate(events, *call, undistort_lut=lut, out=reused))))
    from vibes_ros.core.codecs.evt3 import Evt3Decoder, Evt3Encoder
    from vibes_ros.core.compensation_evt3 import Evt3Shifter
    payload = Evt3Encoder(width, height).encode(events)

    def through_events():
        decoded = Evt3Decoder(width, height, threads=1).decode(payload).events
        Evt3Encoder(width, height).encode(compensate(decoded, *call, out=reused)[0])

    def in_words():
        Evt3Shifter(width, height).shift(payload, 0, 0, 0.3, call[2], grid[0, 0])
    through_events()
    in_words()
    evt3_rows = [('evt3 bytes: words shifted in place', best_of(args.repeat, in_words)),
                 ('evt3 bytes: decode, compensate, encode', best_of(args.repeat, through_events))]
    rows.extend(evt3_rows)
    distinct = len(np.unique(events['t'][:100_000]))
    print(f'compensation, {args.events:,} events at {width}x{height}, '
          f'{args.rate_mev:g} Mev/s of sensor time (~{distinct} distinct stamps per 100k), '
          f'one core, best of {args.repeat}:')
    fastest = rows[0][1]
    for label, seconds in rows:
        print(f'  {label:<46} {args.events / seconds / 1e6:8.1f} Mev/s   '
              f'x{seconds / fastest:6.2f} the time of the kernel')
    from vibes_ros.bench.figures import Figure
    rates = {label: args.events / seconds / 1e6 for label, seconds in rows}
    return {'compensation_kernel': Figure(rates[rows[0][0]], 'Mev/s', 'numpy vectorised',
                                          rates['numpy vectorised']),
            'compensation_evt3_words': Figure(rates[evt3_rows[0][0]], 'Mev/s',
                                              'evt3 decode, compensate, encode',
                                              rates[evt3_rows[1][0]])}
