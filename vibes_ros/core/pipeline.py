"""The streaming VibES pipeline: track, initialise, filter and compensate, packet by packet.

``VibesPipeline(params, width, height).process(events) -> (compensated, stats)`` for
time-ordered packets (``update(events) -> stats`` for a consumer of the estimate alone, without
compensating). Per packet: the HASTE trackers turn events into centroid samples; the
seed keeper (re)starts trackers; the shared-phase EKF filters the samples; the packet is
compensated with the estimate that includes its own samples.

States: ``waiting`` (no estimate yet), ``still`` (no vibration: motor off or amplitude under
``init.min_amplitude_px``) and ``tracking``. Outside ``tracking`` events pass through
unchanged: the stream is never held back. The NUFFT initialisation runs on a worker thread
(``init.background``), so ``process`` never waits for it; its result starts the EKF at its
reference time, and the samples gathered meanwhile are filtered to catch up. Every
``init.recheck_s`` the same initialisation runs on the latest window. While the spectrum still
shows a line at the filter's frequency, or no line at all stands out (scene motion swamping the
window), the filter goes on; otherwise a peak more than ``init.jump_rad_s`` away (the motor
voltage changed) restarts the filter from it, and a line under ``init.min_amplitude_px`` (total
of both axes) switches to ``still``, as does the filter's own amplitude falling under it.

While tracking, every ``init.refine_interval_s`` the worker also refines the global plane from the
events of the last ``init.refine_window_s`` (estimation/refine.py: the scale and phase offset
that make the compensated events sharpest); the correction applies to the estimate and the
compensation until the next refinement. Each track gets its own correction the same way from the
events around it (tracks on other depths move by other amplitudes), else the global one.
"""

import concurrent.futures
import dataclasses
import math

import numpy as np

from vibes_ros.core.compensation import amplitude_grid, compensate, interleaved_lut
from vibes_ros.core.estimation.depth import dominant_plane
from vibes_ros.core.estimation.ekf import SharedPhaseEkf
from vibes_ros.core.estimation.nufft_init import fit_coefficients, initialise
from vibes_ros.core.estimation.refine import PlaneCorrection, refine_plane, refine_tracks
from vibes_ros.core.events import first_backwards
from vibes_ros.core.tracking.haste import SAMPLE_DTYPE, TRACKING, HasteTrackers
from vibes_ros.core.tracking.seeding import SeedKeeper
from vibes_ros.core.undistort import lut_from_params

#: Lost trackers, seeding of new tracks, health checks, the amplitude grid and the NUFFT
#: schedule are revisited every this many nanoseconds of sensor time, not for every packet.
HOUSEKEEPING_NS = 10_000_000

WAITING = 'waiting'
STILL = 'still'
ACTIVE = 'tracking'


def _phase(a, b, theta):
    """Return phi with a sin(theta + s) + b cos(theta + s) = A sin(s + phi), wrapped."""
    return float(math.remainder(theta + math.atan2(b, a), 2.0 * math.pi))


@dataclasses.dataclass(frozen=True)
class Track:
    """One tracked region: rest position, amplitude and phase per axis (see MotionEstimate)."""

    id: int
    x: float
    y: float
    amplitude_px: tuple
    phase_rad: tuple


@dataclasses.dataclass(frozen=True)
class MotionEstimate:
    """Displacement d_axis(t) = A_axis sin(omega (t - t_ns) + phase_axis) of the global plane.

    ``coefficients`` (a_x, b_x, a_y, b_y) and ``theta`` give the same motion in the filter's
    form: d_x = a_x sin(theta(t)) + b_x cos(theta(t)), theta(t) = theta + omega (t - t_ns).
    """

    t_ns: int
    omega: float
    theta: float
    coefficients: tuple
    state: str

    @property
    def frequency_hz(self):
        """Return omega / 2 pi."""
        return self.omega / (2.0 * math.pi)

    @property
    def amplitude_px(self):
        """Return (A_x, A_y)."""
        a_x, b_x, a_y, b_y = self.coefficients
        return (math.hypot(a_x, b_x), math.hypot(a_y, b_y))

    @property
    def phase_rad(self):
        """Return (phase_x, phase_y) at t_ns."""
        a_x, b_x, a_y, b_y = self.coefficients
        return (_phase(a_x, b_x, self.theta), _phase(a_y, b_y, self.theta))

    def displacement(self, t_ns):
        """Return (d_x, d_y) at times ``t_ns``."""
        a_x, b_x, a_y, b_y = self.coefficients
        theta = self.theta + self.omega * (np.asarray(t_ns, np.int64) - self.t_ns) * 1e-9
        s, c = np.sin(theta), np.cos(theta)
        return a_x * s + b_x * c, a_y * s + b_y * c


@dataclasses.dataclass
class PipelineStats:
    """Counters of one ``process`` call (or, summed, of a whole run)."""

    events_in: int = 0
    events_out: int = 0
    events_dropped: int = 0
    events_passed_through: int = 0
    samples: int = 0
    reinitialisations: int = 0

    def add(self, other):
        """Add ``other``'s counters to this one."""
        for field in dataclasses.fields(self):
            setattr(self, field.name, getattr(self, field.name) + getattr(other, field.name))


class VibesPipeline:
    """Streaming vibration estimation and compensation (see the module docstring)."""

    def __init__(self, params, width=None, height=None):
        """Build the trackers, filter and worker for ``params`` (sensor size given or in it)."""
        if width is not None:
            params = params.with_sensor(width, height)
        params.validate()
        if params.width <= 0 or params.height <= 0:
            raise ValueError('the pipeline needs the sensor size (width, height)')
        self.params = params
        capacity = (len(params.seeding.seeds) if params.seeding.seeds
                    else params.seeding.num_trackers)
        self.trackers = HasteTrackers(capacity, params.haste, params.width, params.height)
        self.keeper = SeedKeeper(params.seeding, params.haste.patch_size)
        self.ekf = SharedPhaseEkf(capacity, params.ekf)
        self.state = WAITING
        self.totals = PipelineStats()
        lut = lut_from_params(params.compensation, params.width, params.height)
        self._lut = None if lut is None else interleaved_lut(lut)
        self._history = []
        self._seeded_at = np.zeros(capacity, np.int64)
        self._job = None
        self._job_is_recheck = False
        self._last_check_ns = None
        self._now_ns = None
        self._next_housekeeping_ns = -1
        self._filter_started = False
        self._recent = []
        self._refine_job = None
        self._next_refine_ns = 0
        self.correction = PlaneCorrection()
        #: Track id -> its own PlaneCorrection (tracks without one take ``correction``).
        self.track_corrections = {}
        self._grid_cache = None
        self._executor = (concurrent.futures.ThreadPoolExecutor(1, 'vibes-init')
                          if params.init.background else None)

    def close(self):
        """Stop the initialisation worker."""
        if self._executor is not None:
            self._executor.shutdown(wait=True)

    def __enter__(self):
        """Return the pipeline."""
        return self

    def __exit__(self, *exc):
        """Stop the initialisation worker."""
        self.close()

    # -- streaming ---------------------------------------------------------------------------

    def process(self, events, out=None):
        """Return (compensated events, PipelineStats) for the next time-ordered packet.

        ``out``: an EVENT_DTYPE buffer of at least ``len(events)`` that the compensated events
        are written into (a stream that consumes each result before the next call reuses one);
        the result is then a view of it.
        """
        events, stats = self._estimate(events)
        if len(events) and self.state == ACTIVE:
            if self._grid_cache is None:
                self._grid_cache = self._grid()
            grid, cell = self._grid_cache
            compensated, stats.events_dropped = compensate(
                events, self.ekf.t_ns, self.ekf.x[0], self.ekf.omega, grid, self.params.width,
                self.params.height, cell, self._lut, out=out)
        else:
            compensated = events
            stats.events_passed_through = len(events)
        stats.events_out = len(compensated)
        self.totals.add(stats)
        return compensated, stats

    def update(self, events):
        """Track and estimate from the next time-ordered packet without compensating it.

        For a consumer of the estimate alone (the tracker node); returns the PipelineStats.
        """
        _, stats = self._estimate(events)
        self.totals.add(stats)
        return stats

    def _estimate(self, events):
        """Return (the packet in time order, its stats so far) after tracking and filtering."""
        stats = PipelineStats(events_in=len(events))
        if len(events) == 0:
            return events, stats
        if first_backwards(events['t']) >= 0:
            events = events[np.argsort(events['t'], kind='stable')]
        self._now_ns = int(events['t'][-1])
        housekeeping = self._now_ns >= self._next_housekeeping_ns
        samples = self.trackers.process(events)
        stats.samples = len(samples)
        for k in self.keeper.update(self.trackers, events, self.params.width, self.params.height,
                                    check_lost=housekeeping):
            self.ekf.drop_track(k)
            self.track_corrections.pop(k, None)
            self._seeded_at[k] = self._now_ns
        self._remember(samples)
        stats.reinitialisations += self._collect_job()
        if self.state == ACTIVE:
            self.ekf.filter(samples)
            if housekeeping:
                self._start_new_tracks()
                self._check_health()
                self._grid_cache = None
        if self.state == ACTIVE and self.params.init.refine_events:
            self._keep_recent(events)
            if housekeeping:
                self._refine()
        if housekeeping:
            self._next_housekeeping_ns = self._now_ns + HOUSEKEEPING_NS
            self._schedule_job()
        return events, stats

    def _remember(self, samples):
        if len(samples):
            self._history.append(samples)
        horizon = self._now_ns - int(2e9 * self.params.init.window_s)
        while self._history and int(self._history[0]['t'][-1]) < horizon:
            self._history.pop(0)

    def _window(self, seconds):
        if not self._history:
            return np.zeros(0, SAMPLE_DTYPE)
        # concatenating the raw bytes avoids numpy's slow structured-dtype promotion
        samples = np.concatenate([chunk.view(np.uint8) for chunk in self._history]).view(
            SAMPLE_DTYPE)
        # a re-seeded tracker id starts a new region: its older samples belong to another one
        recent = samples['t'] >= np.maximum(self._now_ns - int(seconds * 1e9),
                                            self._seeded_at[samples['id']])
        return samples[recent]

    # -- initialisation ----------------------------------------------------------------------

    def _schedule_job(self):
        init = self.params.init
        if self._job is not None:
            return
        recheck = self.state != WAITING
        if recheck and self._now_ns - self._last_check_ns < init.recheck_s * 1e9:
            return
        if not self._history or (self._now_ns - int(self._history[0]['t'][0])
                                 < 0.9 * init.window_s * 1e9):
            return
        window = self._window(init.window_s)
        self._last_check_ns = self._now_ns
        self._job_is_recheck = recheck
        reference = self.ekf.omega if self.state == ACTIVE else None
        if self._executor is None:
            self._job = _Done(initialise(window, init, reference))
        else:
            self._job = self._executor.submit(initialise, window, init, reference)

    def _collect_job(self):
        if self._job is None or not self._job.done():
            return 0
        result = self._job.result()
        self._job = None
        init = self.params.init
        if self.state == ACTIVE and (result.reference_prominence >= init.peak_ratio
                                     or abs(result.omega - self.ekf.omega) <= init.jump_rad_s
                                     or result.peak_ratio < init.peak_ratio):
            # the filter's line is still in the spectrum, or no other line stands out (scene
            # motion swamping a window is no evidence that the motor stopped; the health check
            # catches the filter's amplitude falling under the floor): keep the filter
            return 0
        if not result.vibrating:
            self.state = STILL
            return 0
        restarted = int(self.state == ACTIVE)
        self._start_filter(result)
        return restarted

    def _start_filter(self, result):
        self._grid_cache = None
        self._filter_started = True
        # the first refinement waits for the filter to settle: the correction is relative to it
        self._next_refine_ns = self._now_ns + int(self.params.init.recheck_s * 1e9)
        self.track_corrections = {}
        self.ekf.start(result.omega, result.t_ref_ns, result.track_ids, result.coefficients)
        for k in result.track_ids:
            if self.trackers.status[k] != TRACKING:
                self.ekf.drop_track(int(k))
        self.state = ACTIVE
        catch_up = self._window(2.0 * self.params.init.window_s)
        self.ekf.filter(catch_up[catch_up['t'] > result.t_ref_ns])

    def _keep_recent(self, events):
        self._recent.append(events)
        horizon = self._now_ns - int(self.params.init.refine_window_s * 1e9)
        while int(self._recent[0]['t'][-1]) < horizon:
            self._recent.pop(0)

    def _refine(self):
        """Collect a finished sharpness refinement; start the next one when it is due."""
        if self._refine_job is not None:
            if not self._refine_job.done():
                return
            correction, per_track = self._refine_job.result()
            self._refine_job = None
            if correction.gain >= 1.0 and correction.inside:
                self.correction = correction
            self.track_corrections = {k: value for k, value in per_track.items()
                                      if value.gain > 1.0 and value.inside
                                      and self.ekf.active[k]}
            self._grid_cache = None
        if self._now_ns < self._next_refine_ns:
            return
        self._next_refine_ns = self._now_ns + int(self.params.init.refine_interval_s * 1e9)
        events = np.concatenate([chunk.view(np.uint8) for chunk in self._recent]).view(
            self._recent[0].dtype)
        stride = max(len(events) // self.params.init.refine_events, 1)
        ids, blocks = self.ekf.coefficients()
        if not len(ids):
            return
        tracks = [(int(k), block[2], block[5], tuple(block[[0, 1, 3, 4]]))
                  for k, block in zip(ids, blocks)]
        job = (_refinement, events, stride, self.ekf.t_ns, float(self.ekf.x[0]),
               self.ekf.omega, self._plane(blocks), tracks, self.params.haste.patch_size // 2,
               self.params.width, self.params.height)
        self._refine_job = (_Done(job[0](*job[1:])) if self._executor is None
                            else self._executor.submit(*job))

    def _plane(self, blocks):
        """Return the uncorrected (a_x, b_x, a_y, b_y) of the global plane."""
        if not len(blocks):
            return (0.0, 0.0, 0.0, 0.0)
        # the median of the largest group of tracks moving alike, so tracks on other depths or
        # slid off their feature do not skew it
        plane = np.median(blocks[dominant_plane(blocks[:, [0, 1, 3, 4]])], axis=0)
        return tuple(float(plane[i]) for i in (0, 1, 3, 4))

    def _start_new_tracks(self):
        """Fit a,b,c of tracks seeded after the filter started once they have enough samples."""
        min_samples = self.params.init.min_samples
        pending = [k for k in range(self.ekf.capacity)
                   if not self.ekf.active[k] and self.trackers.status[k] == TRACKING]
        if not pending:
            return
        window = self._window(2.0 * self.params.init.window_s)
        for k in pending:
            chosen = window[window['id'] == k]
            if len(chosen) >= min_samples:
                values = fit_coefficients(chosen, self.ekf.omega, self.ekf.x[0], self.ekf.t_ns)
                self.ekf.reset_track(k, values)

    def _check_health(self):
        init = self.params.init
        if not init.omega_min <= self.ekf.omega <= init.omega_max:
            self.state = WAITING
        elif (self.ekf.active.any()
              and math.hypot(*self.estimate.amplitude_px) < init.min_amplitude_px):
            self.state = STILL

    def _grid(self):
        ids, blocks = self.ekf.coefficients()
        p = self.params.compensation
        coefficients = np.array([self._correction_of(k).apply(row)
                                 for k, row in zip(ids, blocks[:, [0, 1, 3, 4]])])
        grid = amplitude_grid(blocks[:, [2, 5]], coefficients, self.params.width,
                              self.params.height, p.grid_cell, p.amplitude_mode)
        return grid, (1 if grid.shape[:2] == (1, 1) else p.grid_cell)

    # -- results -----------------------------------------------------------------------------

    @property
    def estimate(self):
        """Return the latest MotionEstimate (global plane), or None if no vibration was found yet.

        After the camera stopped (state ``still``) it is the last estimate, with that state.
        """
        if not self._filter_started:
            return None
        ids, blocks = self.ekf.coefficients()
        return MotionEstimate(self.ekf.t_ns, self.ekf.omega, float(self.ekf.x[0]),
                              self.correction.apply(self._plane(blocks)), self.state)

    @property
    def tracks(self):
        """Return every filtered Track: rest position, amplitude and phase per axis."""
        ids, blocks = self.ekf.coefficients()
        theta = float(self.ekf.x[0])
        tracks = []
        for k, block in zip(ids, blocks):
            a_x, b_x, a_y, b_y = self._correction_of(k).apply(block[[0, 1, 3, 4]])
            tracks.append(Track(int(k), float(block[2]), float(block[5]),
                                (math.hypot(a_x, b_x), math.hypot(a_y, b_y)),
                                (_phase(a_x, b_x, theta), _phase(a_y, b_y, theta))))
        return tracks

    def _correction_of(self, k):
        return self.track_corrections.get(int(k), self.correction)

    def wait_for_initialisation(self, timeout=None):
        """Block until a running initialisation finishes (tests and offline tools only)."""
        if isinstance(self._job, concurrent.futures.Future):
            concurrent.futures.wait([self._job], timeout)


def _refinement(events, stride, t_ref_ns, theta_ref, omega, plane, tracks, radius, width,
                height):
    """Return the global plane's correction (every stride-th event) and each track's own."""
    return (refine_plane(events[::stride], t_ref_ns, theta_ref, omega, plane, width, height),
            refine_tracks(events, t_ref_ns, theta_ref, omega, tracks, radius, width, height))


class _Done:
    """A finished job, for initialisation run in the calling thread."""

    def __init__(self, value):
        """Hold ``value``."""
        self._value = value

    def done(self):
        """Return True."""
        return True

    def result(self):
        """Return the value."""
        return self._value
