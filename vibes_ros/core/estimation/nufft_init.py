"""Initial frequency, phase and amplitudes of the vibration from tracker centroid samples.

Steps (paper Section 3.2.2): remove each track's mean (DC) and slow drift (a line), rescale
times to [-pi, pi], one finufft type-1 transform of x and y jointly per track, sum the power
over tracks and axes, take the dominant peak in the omega band (the one of the acceleration
spectrum standing highest above its running median, so the broad low-frequency spectrum of
scene motion does not win), refine it
below the bin width 2 pi / T by zooming with finufft type-3 transforms and a parabola through
the three best points, then least squares for (a, b, c) of every track and axis at that omega
with theta = omega (t - t_ref).
"""

import dataclasses
import math

import numpy as np

#: Half-width, in bins of 2 pi / T, of the running median that a peak must stand above.
LOCAL_BINS = 8
#: Zoom points per refinement pass and passes; each pass narrows the search to one grid step.
ZOOM_POINTS = 9
ZOOM_PASSES = 3


@dataclasses.dataclass(frozen=True)
class InitResult:
    """Vibration found in a window of samples; theta = omega (t - t_ref_ns) at the fit."""

    vibrating: bool
    omega: float
    t_ref_ns: int
    peak_ratio: float
    track_ids: np.ndarray          # (N,) tracker ids with a fit
    coefficients: np.ndarray       # (N, 6): a_x, b_x, c_x, a_y, b_y, c_y per track
    reason: str = ''
    reference_prominence: float = 0.0   # the spectrum at reference_omega over its local median

    @property
    def amplitude_px(self):
        """Return the mean (A_x, A_y) over tracks."""
        if len(self.coefficients) == 0:
            return np.zeros(2)
        ax = np.hypot(self.coefficients[:, 0], self.coefficients[:, 1])
        ay = np.hypot(self.coefficients[:, 3], self.coefficients[:, 4])
        return np.array([ax.mean(), ay.mean()])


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


def band_power(groups, omegas, t_mid_ns, per_axis=False):
    """Return the summed |F(omega)|^2 / M^2 of every group's x and y at ``omegas`` (type 3).

    With ``per_axis`` the (2, len(omegas)) sums of x and of y instead.
    """
    import finufft
    power = np.zeros((2, len(omegas)))
    for chosen in groups.values():
        t_s = np.ascontiguousarray((chosen['t'] - t_mid_ns) * 1e-9)
        values = detrended(chosen)
        spectrum = finufft.nufft1d3(t_s, values, np.asarray(omegas, np.float64), isign=-1,
                                    eps=1e-12, nthreads=1)
        power += np.abs(spectrum) ** 2 / len(chosen) ** 2
    return power if per_axis else power.sum(axis=0)


def periodogram(groups, params, per_axis=False):
    """Return (omegas, power) on the NUFFT grid covering the band, oversampled modes_per_bin.

    With ``per_axis`` power is (2, n): the x and the y sums apart.
    """
    import finufft
    t_all = np.concatenate([chosen['t'] for chosen in groups.values()])
    t0, t1 = int(t_all.min()), int(t_all.max())
    span_s = max((t1 - t0) * 1e-9, 1e-6)
    oversample = params.modes_per_bin
    step = 2.0 * math.pi / (span_s * oversample)
    k_max = int(math.ceil(params.omega_max / step)) + 2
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


def refine_peak(groups, omega, step, t_mid_ns, axis=None):
    """Return omega at the maximum of the band power near ``omega`` (zoom, then a parabola).

    ``axis`` 0 or 1 zooms on the power of x or y alone; None on their sum.
    """
    for _ in range(ZOOM_PASSES):
        grid = omega + step * np.linspace(-1.0, 1.0, ZOOM_POINTS)
        power = band_power(groups, grid, t_mid_ns, per_axis=True)
        power = power.sum(axis=0) if axis is None else power[axis]
        best = int(np.argmax(power))
        omega = grid[best]
        step = grid[1] - grid[0]
        if 0 < best < ZOOM_POINTS - 1:
            left, centre, right = power[best - 1:best + 2]
            denominator = left - 2.0 * centre + right
            if denominator < 0.0:
                omega += 0.5 * step * (left - right) / denominator
    return float(omega)


def fit_coefficients(chosen, omega, theta_ref, t_ref_ns):
    """Return (a_x, b_x, c_x, a_y, b_y, c_y) of one track by least squares at fixed omega.

    The rest position may drift (scene motion): a straight line is fitted with the sinusoid
    and c is its value at ``t_ref_ns``.
    """
    t_s = (chosen['t'] - t_ref_ns) * 1e-9
    theta = theta_ref + omega * t_s
    design = np.stack([np.sin(theta), np.cos(theta), np.ones_like(theta), t_s], axis=1)
    solution, *_ = np.linalg.lstsq(design, np.stack([chosen['x'], chosen['y']], axis=1),
                                   rcond=None)
    return np.concatenate([solution[:3, 0], solution[:3, 1]])


def initialise(samples, params, reference_omega=None):
    """Return the InitResult of a window of centroid samples (SAMPLE_DTYPE), InitParams.

    With ``reference_omega`` (the running filter's frequency) the result also says how far the
    spectrum there stands above its local median: a re-check keeps a filter whose line is
    still there instead of jumping to another peak.
    """
    groups = group_samples(samples, params.min_samples)
    empty = np.zeros((0, 6))
    if not groups:
        return InitResult(False, 0.0, 0, 0.0, np.zeros(0, np.int64), empty,
                          f'no track has {params.min_samples} samples')
    omegas, axis_power = periodogram(groups, params, per_axis=True)
    band = (omegas >= params.omega_min) & (omegas <= params.omega_max)
    # a vibration is a narrow line; scene motion is a broad red spectrum: pick the peak of the
    # acceleration spectrum (omega^2 |X|^2, where slow motion weighs little) that stands highest
    # above its local median, not simply the highest one; where the sum of both axes shows no
    # such line, x and y are judged apart, so a line on one axis is not drowned by the other
    # axis's noise (trackers sliding along the edges of a one-axis vibration)
    from scipy.ndimage import median_filter
    spectra = np.vstack([axis_power, axis_power.sum(axis=0)]) * omegas ** 2
    background = median_filter(spectra, size=(1, 2 * LOCAL_BINS * params.modes_per_bin + 1),
                               mode='nearest')
    prominence = spectra[:, band] / np.maximum(background[:, band], 1e-300)
    # the sum of both axes when a line stands out there; else the axis with the best line
    row, best = 2, int(np.argmax(prominence[2]))
    if prominence[row, best] < params.peak_ratio:
        row, best = np.unravel_index(int(np.argmax(prominence)), prominence.shape)
    peak_ratio = float(prominence[row, best])
    reference = 0.0
    if reference_omega is not None:
        nearest = int(np.argmin(np.abs(omegas - reference_omega)))
        t_mid_ref = int(np.mean([int(chosen['t'][len(chosen) // 2])
                                 for chosen in groups.values()]))
        exact = band_power(groups, [reference_omega], t_mid_ref, per_axis=True)[:, 0]
        exact = np.append(exact, exact.sum()) * reference_omega ** 2
        reference = float((exact / np.maximum(background[:, nearest], 1e-300)).max())
    t_ref = int(max(int(chosen['t'][-1]) for chosen in groups.values()))
    t_mid = int(np.mean([int(chosen['t'][len(chosen) // 2]) for chosen in groups.values()]))
    omega = refine_peak(groups, float(omegas[band][best]), float(omegas[1] - omegas[0]), t_mid,
                        None if row == 2 else int(row))
    ids = np.array(sorted(groups), np.int64)
    coefficients = np.array([fit_coefficients(groups[k], omega, 0.0, t_ref) for k in ids])
    result = InitResult(True, omega, t_ref, peak_ratio, ids, coefficients,
                        reference_prominence=reference)
    if peak_ratio < params.peak_ratio:
        return dataclasses.replace(result, vibrating=False,
                                   reason=f'no dominant peak (ratio {peak_ratio:.1f})')
    if math.hypot(*result.amplitude_px) < params.min_amplitude_px:   # total, both axes
        return dataclasses.replace(result, vibrating=False,
                                   reason=f'amplitude below {params.min_amplitude_px} px')
    return result
