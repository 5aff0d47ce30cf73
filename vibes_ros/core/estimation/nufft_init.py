"""Initial frequency, phase and harmonic amplitudes of the vibration from tracker centroid samples.

Steps (paper Section 3.2.2, with a harmonic-aware choice of the fundamental): remove each
track's mean (DC) and slow drift (a line, and the running mean over one period of the band's
lowest frequency), rescale times to [-pi, pi], one finufft type-1 transform of x and y jointly per
track, sum the power over tracks (x, y and both). Real vibration is not a pure sine: the
strongest line of an eccentric-mass mount is often a harmonic. So every line in the band is a
candidate fundamental, scored by subharmonic summation (Hermes 1988) of how far each of its
first ``init.search_harmonics`` multiples stands above the spectrum's running median; the
fundamental is the candidate whose harmonic series explains the spectrum, never one of its
harmonics. Prominence over the local median, not power, keeps the broad spectrum of slow scene
motion out without rewarding high frequencies. A line counts once it spans MIN_PERIODS periods
of the samples; while a younger line could be the winner's fundamental, the start waits. The
winner is refined below the bin width 2 pi / T by zooming with finufft type-3 transforms on the
power of its harmonic series and a parabola through the three best points; then least squares
for every track and axis of (a_k, b_k) of orders 1..K, a rest position and a drift, with
theta = omega (t - t_ref).
"""

import dataclasses
import math

import numpy as np

from vibes_ros.core.estimation import harmonics

#: Half-width, in bins of 2 pi / T, of the running median that a line must stand above.
LOCAL_BINS = 8
#: Zoom points per refinement pass and passes; each pass narrows the search to one grid step.
ZOOM_POINTS = 9
ZOOM_PASSES = 3
#: Weight ratio of successive harmonics in the subharmonic summation (Hermes 1988).
HARMONIC_WEIGHT = 0.84
#: Candidate fundamentals scored: the most prominent lines of the band.
CANDIDATES = 16
#: Periods a line must span over the samples to count as a vibration, not drift.
MIN_PERIODS = 3
#: Share of the peak ratio down to which a line under a winning candidate may be its
#: fundamental, hidden by the background that slow scene motion raises at low frequencies.
HIDDEN_SHARE = 0.5


@dataclasses.dataclass(frozen=True)
class InitResult:
    """Vibration found in a window of samples; theta = omega (t - t_ref_ns) at the fit.

    ``coefficients`` holds one filter block per track (estimation/harmonics.py layout: per axis
    a_1, b_1, ..., a_K, b_K, c); ``orders`` is K.
    """

    vibrating: bool
    omega: float
    t_ref_ns: int
    peak_ratio: float
    track_ids: np.ndarray          # (N,) tracker ids with a fit
    coefficients: np.ndarray       # (N, block_size(orders))
    reason: str = ''
    reference_prominence: float = 0.0   # the spectrum at reference_omega over its local median
    orders: int = 1
    harmonic_score: float = 0.0    # the subharmonic sum of the chosen fundamental
    #: (N, 2) per track and axis: the share of its motion (beside slow drift) the fit explains
    shares: np.ndarray = None
    #: For a start from the event rate (pipeline.py): the rate's line over omega; 0 otherwise
    rate_multiple: int = 0

    def plane(self):
        """Return the (N, K, 4) coefficients and (N, 2) rest positions of the tracks."""
        return harmonics.split_blocks(self.coefficients, self.orders)

    @property
    def amplitude_px(self):
        """Return the mean fundamental (A_x, A_y) over tracks."""
        if len(self.coefficients) == 0:
            return np.zeros(2)
        coefficients, _ = self.plane()
        return np.array([harmonics.amplitudes(row)[0] for row in coefficients]).mean(axis=0)

    @property
    def motion_px(self):
        """Return the mean over tracks of the whole motion's size: all orders, both axes."""
        if len(self.coefficients) == 0:
            return 0.0
        coefficients, _ = self.plane()
        return float(np.sqrt((coefficients ** 2).sum(axis=(1, 2))).mean())


def group_samples(samples, min_samples):
    """Return {tracker id: samples of that id, time-ordered} for ids with enough samples."""
    groups = {}
    for k in np.unique(samples['id']):
        chosen = samples[samples['id'] == k]
        if len(chosen) >= min_samples:
            groups[int(k)] = chosen[np.argsort(chosen['t'], kind='stable')]
    return groups


def detrended(chosen, omega_min=None):
    """Return the (2, M) complex x and y of one track minus their straight-line fit.

    With ``omega_min`` the running mean over one period 2 pi / omega_min is removed as well:
    scene motion slower than the band leaves the spectrum, a vibration in the band averages to
    about zero over that period and stays.
    """
    t_s = (chosen['t'] - chosen['t'][0]) * 1e-9
    design = np.stack([np.ones_like(t_s), t_s - t_s.mean()], axis=1)
    values = np.stack([chosen['x'], chosen['y']], axis=1)
    solution, *_ = np.linalg.lstsq(design, values, rcond=None)
    values = values - design @ solution
    if omega_min is not None:
        half = math.pi / omega_min
        low = np.searchsorted(t_s, t_s - half)
        high = np.searchsorted(t_s, t_s + half, side='right')
        sums = np.concatenate([np.zeros((1, 2)), np.cumsum(values, axis=0)])
        values = values - (sums[high] - sums[low]) / (high - low)[:, None]
    return np.ascontiguousarray(values.T, np.complex128)


def band_power(groups, omegas, t_mid_ns, per_axis=False, omega_min=None):
    """Return the summed |F(omega)|^2 / M^2 of every group's x and y at ``omegas`` (type 3).

    With ``per_axis`` the (2, len(omegas)) sums of x and of y instead; ``omega_min`` detrends
    as :func:`detrended` does.
    """
    import finufft
    power = np.zeros((2, len(omegas)))
    for chosen in groups.values():
        t_s = np.ascontiguousarray((chosen['t'] - t_mid_ns) * 1e-9)
        values = detrended(chosen, omega_min)
        spectrum = finufft.nufft1d3(t_s, values, np.asarray(omegas, np.float64), isign=-1,
                                    eps=1e-12, nthreads=1)
        power += np.abs(spectrum) ** 2 / len(chosen) ** 2
    return power if per_axis else power.sum(axis=0)


def periodogram(groups, params, per_axis=False, omega_top=None):
    """Return (omegas, power) on the NUFFT grid up to ``omega_top``, oversampled modes_per_bin.

    ``omega_top`` defaults to the band's top; with ``per_axis`` power is (2, n): the x and the
    y sums apart.
    """
    import finufft
    t_all = np.concatenate([chosen['t'] for chosen in groups.values()])
    t0, t1 = int(t_all.min()), int(t_all.max())
    span_s = max((t1 - t0) * 1e-9, 1e-6)
    oversample = params.modes_per_bin
    step = 2.0 * math.pi / (span_s * oversample)
    k_max = int(math.ceil((omega_top or params.omega_max) / step)) + 2
    n_modes = 2 * k_max + 2
    power = np.zeros((2, n_modes))
    for chosen in groups.values():
        # t' in [-pi, pi], squeezed by the oversampling so mode k is omega = k * step
        scaled = (2.0 * math.pi * (chosen['t'] - t0) * 1e-9 / span_s - math.pi) / oversample
        values = detrended(chosen, params.omega_min)
        spectrum = finufft.nufft1d1(scaled, values, n_modes, isign=-1, eps=params.eps, nthreads=1)
        power += np.abs(spectrum) ** 2 / len(chosen) ** 2
    modes = np.arange(-(n_modes // 2), n_modes - n_modes // 2)
    return modes * step, (power if per_axis else power.sum(axis=0))


def prominence(spectra, modes_per_bin):
    """Return rows of ``spectra`` over their running median (2 LOCAL_BINS bins wide)."""
    from scipy.ndimage import median_filter
    background = median_filter(spectra, size=(1, 2 * LOCAL_BINS * modes_per_bin + 1),
                               mode='nearest')
    return spectra / np.maximum(background, 1e-300), background


def series_scores(line, candidates, orders, peak_ratio):
    """Return the subharmonic sum and the significant orders of each candidate grid index.

    ``line`` (n,): the best prominence over the spectra at each grid index (index = omega /
    step). Order k of candidate i counts ln(prominence / peak_ratio) of the strongest line
    within (k + 1) / 2 grid steps of k i (the error of k times a grid estimate), when positive,
    weighted HARMONIC_WEIGHT^(k - 1): a subharmonic only wins with lines of its own.
    """
    excess = np.log(np.maximum(line, 1e-300) / peak_ratio)
    scores = np.zeros(len(candidates))
    significant = np.zeros((len(candidates), orders), bool)
    for i, index in enumerate(candidates):
        for k in range(1, orders + 1):
            centre = k * int(index)
            reach = (k + 2) // 2
            if centre - reach >= len(line):
                break
            best = float(excess[max(centre - reach, 0):centre + reach + 1].max())
            if best > 0.0:
                scores[i] += HARMONIC_WEIGHT ** (k - 1) * best
                significant[i, k - 1] = True
    return scores, significant


def refine_peak(groups, omega, step, t_mid_ns, orders=(1,), axis=None, omega_min=None):
    """Return omega at the maximum of the summed power of ``orders`` x omega near ``omega``.

    A zoom on the power of the harmonic series (of x or y alone for ``axis`` 0 or 1, of both
    for None), then a parabola through the best points.
    """
    multiples = np.asarray(orders, np.float64)
    for _ in range(ZOOM_PASSES):
        grid = omega + step * np.linspace(-1.0, 1.0, ZOOM_POINTS)
        power = band_power(groups, np.outer(multiples, grid).ravel(), t_mid_ns, per_axis=True,
                           omega_min=omega_min)
        power = power.sum(axis=0) if axis is None else power[axis]
        power = power.reshape(len(multiples), ZOOM_POINTS).sum(axis=0)
        best = int(np.argmax(power))
        omega = grid[best]
        step = grid[1] - grid[0]
        if 0 < best < ZOOM_POINTS - 1:
            left, centre, right = power[best - 1:best + 2]
            denominator = left - 2.0 * centre + right
            if denominator < 0.0:
                omega += 0.5 * step * (left - right) / denominator
    return float(omega)


def slow_motion(t_ns, omega_min=None, at_ns=None):
    """Return the columns that model a track's slow rest-position drift (scene motion).

    A line, and with ``omega_min`` the cosines and sines of pi j tau (tau = 0..1 over the
    samples) up to omega_min: everything slower than the band, without bending the vibration
    as a running mean does at the window's ends. ``at_ns`` evaluates the columns there.
    """
    t0, t1 = int(t_ns[0]), int(t_ns[-1])
    span = max((t1 - t0) * 1e-9, 1e-9)
    tau = ((np.asarray(t_ns if at_ns is None else [at_ns]) - t0) * 1e-9 / span)[:, None]
    count = 0 if omega_min is None else int(omega_min * span / math.pi)
    angles = math.pi * tau * np.arange(1, count + 1)
    return np.hstack([np.ones_like(tau), tau, np.cos(angles), np.sin(angles)])


def residual(groups, omega, orders, t_mid_ns, axis=None, omega_min=None):
    """Return the sum of squares the harmonic series ``orders`` of omega leaves (per track fit).

    Of x or y alone for ``axis`` 0 or 1, of both for None, beside each track's slow motion.
    """
    total = 0.0
    for chosen in groups.values():
        theta = omega * (chosen['t'] - t_mid_ns) * 1e-9
        design = np.hstack([slow_motion(chosen['t'], omega_min)]
                           + [harmonics.basis(k * theta, 1) for k in orders])
        values = np.stack([chosen['x'], chosen['y']], axis=1)
        if axis is not None:
            values = values[:, axis:axis + 1]
        solution, *_ = np.linalg.lstsq(design, values, rcond=None)
        total += float(((values - design @ solution) ** 2).sum())
    return total


def refine_fit(groups, omega, step, t_mid_ns, orders, axis=None, omega_min=None, passes=6):
    """Return omega at the least residual of the harmonic series near ``omega`` (parabolas).

    Least squares is not biased by the leakage of one line into another, nor of slow motion,
    as the power is. Each pass narrows the step fourfold.
    """
    for _ in range(passes):
        values = [residual(groups, omega + d, orders, t_mid_ns, axis, omega_min)
                  for d in (-step, 0.0, step)]
        denominator = values[0] - 2.0 * values[1] + values[2]
        if denominator <= 0.0:
            omega += step if values[2] < values[0] else -step
            continue
        omega += float(np.clip(0.5 * step * (values[0] - values[2]) / denominator,
                               -step, step))
        step /= 4.0
    return float(omega)


def fit_coefficients(chosen, omega, theta_ref, t_ref_ns, orders=1, omega_min=None):
    """Return one track's filter block by least squares at fixed omega (harmonics layout).

    Per axis a_1, b_1, ..., a_K, b_K of sin(k theta), cos(k theta) and c; the rest position
    may drift (scene motion): its slow motion (:func:`slow_motion`) is fitted with the
    harmonics and c is its value at ``t_ref_ns``.
    """
    return fit_track(chosen, omega, theta_ref, t_ref_ns, orders, omega_min)[0]


def fit_track(chosen, omega, theta_ref, t_ref_ns, orders=1, omega_min=None):
    """Return (filter block, (M, 2) residuals) of :func:`fit_coefficients`'s least squares."""
    t_s = (chosen['t'] - t_ref_ns) * 1e-9
    drift = slow_motion(chosen['t'], omega_min)
    design = np.hstack([harmonics.basis(theta_ref + omega * t_s, orders), drift])
    values = np.stack([chosen['x'], chosen['y']], axis=1)
    solution, *_ = np.linalg.lstsq(design, values, rcond=None)
    size = 2 * orders
    rest = slow_motion(chosen['t'], omega_min, t_ref_ns) @ solution[size:]
    block = np.concatenate([solution[:size, 0], rest[:, 0], solution[:size, 1], rest[:, 1]])
    return block, values - design @ solution


def explained(chosen, left, omega_min=None):
    """Return per axis the share of a track's motion beside its slow drift a fit explains.

    ``left``: the (M, 2) residuals of the fit (:func:`fit_track`).
    """
    _, drift_only = fit_track(chosen, 0.0, 0.0, int(chosen['t'][0]), 0, omega_min)
    total = drift_only.var(axis=0)
    return np.clip(1.0 - left.var(axis=0) / np.maximum(total, 1e-300), 0.0, 1.0)


def _peaks(line, indices, peak_ratio):
    """Return the ``indices`` of ``line`` that are local maxima of at least ``peak_ratio``."""
    return indices[(line[indices] >= line[np.maximum(indices - 1, 0)])
                   & (line[indices] >= line[np.minimum(indices + 1, len(line) - 1)])
                   & (line[indices] >= peak_ratio)]


def _is_multiple(index, base, orders):
    """Return whether grid index ``index`` is order 2..``orders`` of ``base`` (as
    series_scores matches orders: within (k + 2) // 2 grid steps of k base)."""
    return any(abs(index - k * base) <= (k + 2) // 2 for k in range(2, orders + 1))


def _hidden_fundamental(index, line, power, first, orders, peak_ratio):
    """Return the grid index of the line that ``index`` is order 2..``orders`` of, where that
    line holds more power than ``index`` and stands above HIDDEN_SHARE of the peak ratio, or
    None. The lowest such line (highest order) is the fundamental.

    ``line`` and ``power`` (n,) from omega = 0 up; ``first`` the band's lowest grid index.
    """
    for k in range(orders, 1, -1):
        centre = int(round(index / k))
        window = np.arange(max(centre - 1, first), centre + 2)
        if not len(window):
            continue
        below = int(window[np.argmax(line[window])])
        if line[below] >= HIDDEN_SHARE * peak_ratio and power[below] > power[index]:
            return below
    return None


def initialise(samples, params, reference_omega=None, orders=1):
    """Return the InitResult of a window of centroid samples (SAMPLE_DTYPE), InitParams.

    ``orders``: harmonics K of the fitted model. With ``reference_omega`` (the running filter's
    frequency) the result also says how far the spectrum there stands above its local median:
    a re-check keeps a filter whose line is still there instead of jumping to another peak.
    """
    groups = group_samples(samples, params.min_samples)
    empty = np.zeros((0, harmonics.block_size(orders)))
    if not groups:
        return InitResult(False, 0.0, 0, 0.0, np.zeros(0, np.int64), empty,
                          f'no track has {params.min_samples} samples', orders=orders)
    search = params.search_harmonics
    omegas, axis_power = periodogram(groups, params, per_axis=True,
                                     omega_top=search * params.omega_max)
    spectra = np.vstack([axis_power, axis_power.sum(axis=0)])
    prominent, background = prominence(spectra, params.modes_per_bin)
    step = float(omegas[1] - omegas[0])
    zero = int(np.argmin(np.abs(omegas)))
    # the spectrum from omega = 0 upwards: grid index i is omega = i step
    line = prominent[:, zero:].max(axis=0)
    # a line of fewer than MIN_PERIODS periods over the samples cannot be told from drift (a
    # short window would otherwise lock onto the scene's slow motion or a motor's ramp)
    span_s = 1e-9 * (max(int(c['t'][-1]) for c in groups.values())
                     - min(int(c['t'][0]) for c in groups.values()))
    period_omega = 2.0 * math.pi / max(span_s, 1e-9)
    lowest = max(params.omega_min, MIN_PERIODS * period_omega)
    band = np.flatnonzero((omegas[zero:] >= lowest) & (omegas[zero:] <= params.omega_max))
    peaks = _peaks(line, band, params.peak_ratio)
    # lines of one to MIN_PERIODS periods: seen, not yet counted (a fundamental the window
    # is still too short for, whose harmonics must not win meanwhile)
    young = _peaks(line, np.flatnonzero((omegas[zero:] >= max(params.omega_min, period_omega))
                                        & (omegas[zero:] < lowest)), params.peak_ratio)
    reference = 0.0
    t_mid = int(np.mean([int(chosen['t'][len(chosen) // 2]) for chosen in groups.values()]))
    if reference_omega is not None:
        nearest = zero + int(round(reference_omega / step))
        exact = band_power(groups, [reference_omega], t_mid, per_axis=True,
                           omega_min=params.omega_min)[:, 0]
        exact = np.append(exact, exact.sum())
        local = background[:, min(nearest, len(omegas) - 1)]
        reference = float((exact / np.maximum(local, 1e-300)).max())
    t_ref = int(max(int(chosen['t'][-1]) for chosen in groups.values()))
    ids = np.array(sorted(groups), np.int64)
    if not len(peaks):
        best = band[int(np.argmax(line[band]))] if len(band) else 0
        ratio = float(line[best]) if len(band) else 0.0
        return InitResult(False, float(best * step), t_ref, ratio, ids,
                          np.zeros((len(ids), harmonics.block_size(orders))),
                          f'no dominant peak (ratio {ratio:.1f})', reference, orders)
    peaks = peaks[np.argsort(line[peaks])[::-1][:CANDIDATES]]
    scores, significant = series_scores(line, peaks, search, params.peak_ratio)
    winner = int(np.argmax(scores))
    index, score, seen = int(peaks[winner]), float(scores[winner]), significant[winner]
    hidden = _hidden_fundamental(index, line, spectra[2, zero:], int(band[0]), search,
                                 params.peak_ratio)
    if hidden is not None:
        index = hidden
        (score,), (seen,) = series_scores(line, [hidden], search, params.peak_ratio)
        seen[0] = True      # the fundamental under the ratio, its harmonic above it
    below = [int(j) for j in young if _is_multiple(index, int(j), search)]
    if below:
        return InitResult(False, float(below[0] * step), t_ref, float(line[below[0]]), ids,
                          np.zeros((len(ids), harmonics.block_size(orders))),
                          f'the line at {index * step:.1f} rad/s may be a harmonic of one at '
                          f'{below[0] * step:.1f} rad/s that spans under {MIN_PERIODS} periods',
                          reference, orders)
    series = [k for k in range(1, search + 1) if seen[k - 1]
              and k * index * step <= omegas[-1]]
    # zoom on both axes where the fundamental stands out there, else on the axis where it
    # does: a line on one axis is not drowned by the other axis's noise
    row = 2 if prominent[2, zero + index] >= params.peak_ratio else int(
        np.argmax(prominent[:2, zero + index]))
    axis = None if row == 2 else row
    omega = refine_peak(groups, index * step, step, t_mid, series, axis)
    omega = refine_fit(groups, omega, step, t_mid, series, axis, params.omega_min)
    if not lowest <= omega <= params.omega_max:
        return InitResult(False, omega, t_ref, float(line[index]), ids,
                          np.zeros((len(ids), harmonics.block_size(orders))),
                          f'the line refined out of the band to {omega:.1f} rad/s', reference,
                          orders)
    fits = [fit_track(groups[k], omega, 0.0, t_ref, orders, params.omega_min) for k in ids]
    coefficients = np.array([block for block, _ in fits])
    shares = np.array([explained(groups[k], left, params.omega_min)
                       for k, (_, left) in zip(ids, fits)])
    result = InitResult(True, omega, t_ref, float(line[index]), ids, coefficients,
                        reference_prominence=reference, orders=orders,
                        harmonic_score=score, shares=shares)
    if result.motion_px < params.min_amplitude_px:
        return dataclasses.replace(result, vibrating=False,
                                   reason=f'amplitude below {params.min_amplitude_px} px')
    return result
