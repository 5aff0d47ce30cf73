"""The streaming VibES pipeline: track, initialise, filter and compensate, packet by packet.

``VibesPipeline(params, width, height).process(events) -> (compensated, stats)`` for
time-ordered packets (``update(events) -> stats`` for a consumer of the estimate alone, without
compensating). Per packet: the HASTE trackers turn events into centroid samples; the
seed keeper (re)starts trackers; the shared-phase EKF filters the samples; the packet is
compensated with the estimate that includes its own samples. The motion model has
``ekf.harmonics`` orders (estimation/harmonics.py).

States: ``waiting`` (no estimate yet), ``still`` (no vibration: motor off or amplitude under
``init.min_amplitude_px``), ``tracking`` and ``recovering`` (the filter lost the vibration).
Outside ``tracking`` events pass through unchanged: the stream is never held back and never
compensated with a wrong frequency. A filter that has just started is on probation (its
estimate's state reads ``probation``): its output is computed and watched, the input passes,
until the first sharpness check (below) finds the output no blurrier than the input. The NUFFT
initialisation runs on a worker thread (``init.background``), so ``process`` never waits for
it; its result starts the EKF at its reference time, and the samples gathered meanwhile are
filtered to catch up. Every
``init.recheck_s`` the same initialisation runs on the latest window. While the spectrum still
shows a line at the filter's frequency, or no line at all stands out (scene motion swamping the
window), the filter goes on; otherwise a fundamental more than ``init.jump_rad_s`` away (the
motor voltage changed) restarts the filter from it, and a motion under
``init.min_amplitude_px`` switches to ``still``, as does the filter's own amplitude falling
under it.

Fast recovery: when over the last ``ekf.divergence_window_s`` of sensor time more than
``ekf.divergence_rejected`` of the filter's updates fall outside its gate, the filter has lost
the vibration (the motor changed speed): the pipeline passes events through and starts a
NUFFT on the samples since then as soon as ``init.recovery_window_s`` of them are in. The
filter restarts once the window's fit agrees within ``init.jump_rad_s`` with the fit of its
later half or with the last window's: a motor's speed ramps to its new value, and a start on
the ramp holds a frequency it has left. A window that must confirm a fit is fitted as soon as
it holds ``RECOVERY_PERIODS`` periods of that fit (half a recovery window at least).
``frequency_changed(t_ns)`` (a motor node that knows its command changed) starts the same
recovery at once.

The event rate (estimation/event_rate.py): raw-frame trackers can miss a fast swing entirely
(the events of a 3.4 px swing at 134 Hz move 2.9 px per ms), but the rate of events follows the
motion's speed, whose magnitude repeats twice a period. Where a start's or a recovery's
trackers show no vibration and the rate shows a line (at a multiple of the frequency: twice
it, at it, or higher), the plane that makes the latest events sharpest, searched from no
motion at each candidate frequency, starts the filter; its confirmation and probation are a
tracker start's. While tracking, the rate's line near twice the filter's mean frequency
witnesses it: a filter whose trackers report its own drifted model back is caught there. A
filter started from the rate reports the rate's frequency for the recording
(``recording_estimate``): its trackers hardly steer its phase.

Replays (``replay=True``: ``vibes process``, ``vibes eval``, the benchmarks): a live stream
takes a worker's result at the first packet after it finishes, so where it lands depends on
the machine's speed and load. A replay takes it at the first packet ``init.replay_delay_s``
of sensor time after the hand-off, waiting for the worker there if need be: the same
recording and parameters give the same output on every run and machine, while the worker
still runs beside the stream for that long.

Tracking in the compensated frame: while compensating, the trackers see the compensated events
(the scene at rest, so HASTE follows any amplitude and its templates are sharp) and measure the
residual motion; the displacement that was removed is added back to their samples, so the
filter still measures the whole motion. The trackers' lag and their low-pass window then act on
the residual only, which the filter drives to zero: no bias on amplitudes and harmonics. On
entering and leaving that frame every tracker restarts on the same scene point.

The output itself is watched too: over every vibration period (10 ms at least) the count
variance of the output is compared with the input's. A filter can lose the vibration without large
innovations (trackers in the compensated frame that cannot follow a wrong model report the
model back); its output then blurs. When the output's sharpness over the input's falls under
SHARPNESS_DROP of its usual value (or under SHARPNESS_FLOOR) in SHARPNESS_CHECKS checks in a
row, or under SHARPNESS_COLLAPSE of it in one, the pipeline recovers as above.

Robust fusion: every ``QUALITY_NS`` each track's fit is judged by the share of its recent
samples' variance that the model explains, per axis. The global plane is the weighted mean of
the largest group of tracks moving alike, each axis weighted by that explained share over what
is left; a track whose fit stays under ``seeding.min_quality`` (weak texture, a slipped
tracker) is released and its spot avoided when it is seeded again.

Contrast maximisation: as the filter starts (on the events that led to the start) and then
every ``init.refine_interval_s`` a second worker (no start waits behind it) searches every
coefficient of the global plane for the motion that makes the events of the last
``init.refine_window_s`` sharpest
(estimation/refine.py); a window that a gap in the stream cut short waits to fill. Where it
differs much from the trackers' plane (trackers that could not follow a fast swing, or that see
one axis only) it enters the filter as a measurement of the weighted plane (variance
``ekf.r_plane``): the events themselves bring the trackers back to the motion, which they then
follow in the compensated frame. Each track also gets its own scale and phase correction from
the events around it (tracks on other depths move by other amplitudes), and its relative depth:
the amplitude scale that makes those events sharpest.
"""

import collections
import concurrent.futures
import dataclasses
import math
import time

import numpy as np

from vibes_ros.core.compensation import (
    amplitude_grid, compensate, global_grid, interleaved_lut)
from vibes_ros.core.compensation_evt3 import unshifted
from vibes_ros.core.estimation import harmonics
from vibes_ros.core.estimation.depth import relative_to_plane
from vibes_ros.core.estimation.depth_map import track_scales
from vibes_ros.core.estimation.ekf import SharedPhaseEkf
from vibes_ros.core.estimation.event_rate import EventRate
from vibes_ros.core.estimation.fusion import fuse, fusion_weights
from vibes_ros.core.estimation.nufft_init import InitResult, fit_coefficients, initialise
from vibes_ros.core.estimation.refine import (
    PlaneCorrection, refine_tracks, sharpen_plane, SHARPEN_SCALES)
from vibes_ros.core.events import event_buffer, time_ordered
from vibes_ros.core.metrics.accumulation import RunningCountVariance
from vibes_ros.core.tracking.haste import FREE, SAMPLE_DTYPE, TRACKING, HasteTrackers
from vibes_ros.core.tracking.seeding import SeedKeeper
from vibes_ros.core.undistort import lut_from_params

#: Lost trackers, seeding of new tracks, health checks, the amplitude grid and the NUFFT
#: schedule are revisited every this many nanoseconds of sensor time, not for every packet.
HOUSEKEEPING_NS = 10_000_000
#: Track fits are judged this often (ns of sensor time).
QUALITY_NS = 50_000_000
#: A recording's frequency is the slope of the filter's phase over this much sensor time (ns)
#: since its last start: on the corpus 1 s halved the steady cases failing the 0.02 Hz floor
#: against the filter's omega averaged over 0.5 s (6 -> 3 of 52).
RECORDING_SPAN_NS = 1_000_000_000
#: A track is released after this many judgements in a row under ``seeding.min_quality``,
#: while at least MIN_CARRYING other tracks fit well.
POOR_CHECKS = 3
MIN_CARRYING = 3
#: A new recovery NUFFT is tried this often while recovering (ns of sensor time) while no
#: fit waits to be confirmed.
RECOVERY_RETRY_NS = 50_000_000
#: After a recovery fit that the next must confirm, that next window need only hold this many
#: periods of the fit's frequency (and half of ``init.recovery_window_s``): a motor's ramp is
#: over sooner than a fixed window shows it.
RECOVERY_PERIODS = 3.5
#: The output's sharpness over the input's that means the estimate went wrong: under this
#: share of its running value, or under the floor, in this many checks in a row.
SHARPNESS_DROP = 0.75
#: Where compensating sharpens little (slow vibrations under scene motion: about 1.15), the
#: output dips under its input by chance; at 0.95 two such periods diverged a sound filter.
#: The floor does not follow the running value down: a filter drifting off the motor's
#: frequency blurs the output slowly, and a running value takes that for the usual.
SHARPNESS_FLOOR = 0.85
SHARPNESS_CHECKS = 2
#: Under this share of its running value in one check the output has collapsed (the motor
#: stepped): no second check is awaited.
SHARPNESS_COLLAPSE = 0.5

#: A refinement waits until its events cover this share of ``init.refine_window_s``.
REFINE_COVER = 0.9
#: The sharpest plane overrides the trackers' beyond this change (px, and share of the motion).
RESCUE_PX = 0.3
RESCUE_SHARE = 0.25

#: A start or recovery whose trackers show no vibration starts from the event rate (module
#: docstring) where its line stands this far over its background and the sharpest plane at
#: its frequency makes the events this much sharper than none (a sparse corpus scene's true
#: plane: 1.05; static scenes under scene motion show no line at all).
RATE_PROMINENCE = 50.0
RATE_GAIN = 1.03
#: A lower candidate frequency is taken only where its plane sharpens the events this much more.
RATE_SUBHARMONIC = 1.02
#: While tracking, the rate's strongest line within WITNESS_SEARCH_HZ of twice the filter's
#: frequency is looked at this often (ns of sensor time) over the last ``init.window_s``; where
#: it stands RATE_PROMINENCE over its background and lies over WITNESS_OFF_HZ (in the
#: vibration's frequency) off the filter, the filter drifted off the motor. On the corpus's
#: runs this flagged none of 875 checks of sound filters.
WITNESS_NS = 100_000_000
WITNESS_SEARCH_HZ = 1.5
WITNESS_OFF_HZ = 0.4
#: The reason a start from the event rate gives (InitResult.reason).
RATE_REASON = 'the event rate'

NO_CORRECTION = PlaneCorrection()

WAITING = 'waiting'
STILL = 'still'
ACTIVE = 'tracking'
RECOVERING = 'recovering'
#: What the estimate reports while a new filter's output is held back (see the docstring).
PROBATION = 'probation'


@dataclasses.dataclass(frozen=True)
class Track:
    """One tracked region: rest position, fundamental amplitude and phase per axis, all orders.

    ``plane``: (K, 4) coefficients (see MotionEstimate); ``quality``: the share of the track's
    recent sample variance its fit explains, per axis (0 until first judged);
    ``relative_depth``: its amplitude over the dominant plane's (the inverse-depth ratio
    Z_plane / Z_track: 2 is twice as near) and ``relative_depth_std`` its standard deviation:
    once the events around the track showed their sharpest amplitude scale (each refinement
    and, for tracks none measured, ``settle`` at the end of a recording;
    estimation/depth_map.py ``track_scales``), that scale over the median of the dominant
    plane's tracks, with the spread of the window's two halves; before, or where the events
    do not say, the filter's amplitude ratio with its covariance (estimation/depth.py
    ``relative_to_plane``).
    """

    id: int
    x: float
    y: float
    amplitude_px: tuple
    phase_rad: tuple
    plane: np.ndarray = dataclasses.field(repr=False, default=None)
    quality: tuple = (0.0, 0.0)
    relative_depth: float = math.nan
    relative_depth_std: float = math.nan

    @property
    def harmonic_amplitude_px(self):
        """Return [(A_x, A_y)] of the orders k = 2..K."""
        return [tuple(row) for row in harmonics.amplitudes(self.plane)[1:]]


@dataclasses.dataclass(frozen=True)
class MotionEstimate:
    """Displacement of the global plane: sum over orders k of A_k sin(k omega dt + phi_k).

    ``plane`` (K, 4) rows (a_x, b_x, a_y, b_y) and ``theta`` give the same motion in the filter's
    form: d_x = sum_k a_kx sin(k theta(t)) + b_kx cos(k theta(t)), theta(t) = theta + omega
    (t - t_ns). ``coefficients`` is the fundamental's row.
    """

    t_ns: int
    omega: float
    theta: float
    plane: np.ndarray
    state: str

    @property
    def coefficients(self):
        """Return the fundamental's (a_x, b_x, a_y, b_y)."""
        return tuple(float(value) for value in self.plane[0])

    @property
    def orders(self):
        """Return K, the number of harmonic orders."""
        return len(self.plane)

    @property
    def frequency_hz(self):
        """Return omega / 2 pi."""
        return self.omega / (2.0 * math.pi)

    @property
    def amplitude_px(self):
        """Return the fundamental's (A_x, A_y)."""
        return tuple(float(value) for value in harmonics.amplitudes(self.plane)[0])

    @property
    def phase_rad(self):
        """Return the fundamental's (phase_x, phase_y) at t_ns."""
        return tuple(float(value) for value in harmonics.phases(self.plane, self.theta)[0])

    @property
    def harmonic_amplitude_px(self):
        """Return [(A_x, A_y)] of the orders k = 2..K."""
        return [tuple(float(v) for v in row) for row in harmonics.amplitudes(self.plane)[1:]]

    @property
    def harmonic_phase_rad(self):
        """Return [(phase_x, phase_y)] at t_ns of the orders k = 2..K (k omega dt + phi_k)."""
        return [tuple(float(v) for v in row)
                for row in harmonics.phases(self.plane, self.theta)[1:]]

    def displacement(self, t_ns):
        """Return (d_x, d_y) at times ``t_ns``."""
        theta = self.theta + self.omega * (np.asarray(t_ns, np.int64) - self.t_ns) * 1e-9
        return harmonics.displacement(self.plane, theta)


@dataclasses.dataclass
class PipelineStats:
    """Counters of one ``process`` call (or, summed, of a whole run)."""

    events_in: int = 0
    events_out: int = 0
    events_dropped: int = 0
    events_passed_through: int = 0
    samples: int = 0
    reinitialisations: int = 0
    divergences: int = 0
    tracks_rejected: int = 0
    #: Filter starts (first ones included) from the event rate, and the divergences it called.
    rate_starts: int = 0
    rate_divergences: int = 0

    def add(self, other):
        """Add ``other``'s counters to this one."""
        for field in dataclasses.fields(self):
            setattr(self, field.name, getattr(self, field.name) + getattr(other, field.name))


class VibesPipeline:
    """Streaming vibration estimation and compensation (see the module docstring)."""

    def __init__(self, params, width=None, height=None, replay=False):
        """Build the trackers, filter and worker for ``params`` (sensor size given or in it).

        ``replay``: a recording, not a live stream (module docstring): each worker's result is
        taken ``init.replay_delay_s`` of sensor time after its hand-off, so a run gives the
        same output every time.
        """
        if width is not None:
            params = params.with_sensor(width, height)
        params.validate()
        if params.width <= 0 or params.height <= 0:
            raise ValueError('the pipeline needs the sensor size (width, height)')
        self.params = params
        self.orders = params.ekf.harmonics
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
        self._replay_delay_ns = int(params.init.replay_delay_s * 1e9) if replay else None
        self._job = None
        self._job_due_ns = 0
        self._job_recovers = False
        self._last_check_ns = None
        self._now_ns = None
        self._next_housekeeping_ns = -1
        self._next_quality_ns = 0
        self._filter_started = False
        self._recent = []
        self._refine_job = None
        self._refine_due_ns = 0
        self._next_refine_ns = 0
        self._searched_since_start = False
        #: Per track slot and axis: the share of its recent variance the fit explains.
        self.quality = np.zeros((capacity, 2))
        self._poor = np.zeros(capacity, np.int64)
        self._filtered_since = 0
        #: (sensor time ns, updates used, updates gated) of recent filter calls.
        self._innovations = collections.deque()
        #: (sensor time ns, theta) at each filter time a compensated packet ended on, since the
        #: filter's last start, over the last RECORDING_SPAN_NS.
        self._phase_trace = collections.deque()
        self._diverged_at = None
        self._next_recovery_ns = 0
        self._recovery_omega = None
        self._rate = EventRate(max(params.init.window_s, RECORDING_SPAN_NS * 1e-9))
        #: The rate's line over the running filter's frequency (None: it started from its
        #: trackers).
        self._rate_factor = None
        self._next_witness_ns = 0
        #: Track id -> its own scale and phase PlaneCorrection from the events around it.
        self.track_corrections = {}
        #: Track id -> (sharpest amplitude scale over the global plane's, its std) of the
        #: events around it.
        self.track_depths = {}
        #: Gain in sharpness of the last contrast maximisation that entered the filter.
        self.sharpened_gain = 1.0
        self._grid_cache = None
        #: Whether the trackers see compensated events, and the compensation last applied:
        #: (t_ref ns, theta_ref, omega, grid, cell).
        self._compensated_frame = False
        self._applied = None
        #: The compensation the last output went out with (None: passed through unchanged).
        self._emitted_with = None
        self._buffer = None
        #: Count variance of the input and of the output since the last check, the usual
        #: ratio of the two and how many checks in a row fell short of it.
        self._input_sharpness = RunningCountVariance(params.width, params.height)
        self._output_sharpness = RunningCountVariance(params.width, params.height)
        self._sharpness_ratio = None
        self._blurred_checks = 0
        self._sharpness_since_ns = 0
        #: A new filter's output is held back (the input passes) until one sharpness check
        #: shows it no blurrier than the input: a start on a motor's ramp can be wrong.
        self._on_probation = False
        self._executor = (concurrent.futures.ThreadPoolExecutor(1, 'vibes-init')
                          if params.init.background else None)
        #: Refinements take a second or so: on their own worker, no (re)start waits for one.
        self._refine_executor = (concurrent.futures.ThreadPoolExecutor(1, 'vibes-refine')
                                 if params.init.background else None)
        #: A refinement's global search and depth squares run here, beside its tracks' searches.
        self._refine_helper = (concurrent.futures.ThreadPoolExecutor(2, 'vibes-refine-part')
                               if params.init.background else None)
        #: Wall seconds each of the last 100 initialisation jobs took, in the order they ended.
        self.init_seconds = collections.deque(maxlen=100)

    def close(self):
        """Stop the initialisation and refinement workers."""
        for executor in (self._executor, self._refine_executor, self._refine_helper):
            if executor is not None:
                executor.shutdown(wait=True)

    def __enter__(self):
        """Return the pipeline."""
        return self

    def __exit__(self, *exc):
        """Stop the workers."""
        self.close()

    # -- streaming ---------------------------------------------------------------------------

    def process(self, events, out=None):
        """Return (compensated events, PipelineStats) for the next time-ordered packet.

        ``out``: an EVENT_DTYPE buffer of at least ``len(events)`` that the compensated events
        are written into (a stream that consumes each result before the next call reuses one);
        the result is then a view of it.
        """
        compensated, stats = self._estimate(events, out)
        self.totals.add(stats)
        return compensated, stats

    def update(self, events):
        """Track and estimate from the next time-ordered packet without compensating it.

        For a consumer of the estimate alone (the tracker node); returns the PipelineStats.
        """
        self._buffer = event_buffer(len(events), self._buffer)
        _, stats = self._estimate(events, self._buffer)
        # the packet compensated for the trackers stays inside: nothing went out
        stats.events_out = stats.events_dropped = stats.events_passed_through = 0
        self.totals.add(stats)
        return stats

    def frequency_changed(self, t_ns=None):
        """Say that the vibration's frequency changed at ``t_ns`` (default: the latest event).

        A motor node that knows its command changed calls this: the filter stops compensating
        at once and a new start runs on the samples that follow.
        """
        if self.state == ACTIVE:
            self._diverge(self._now_ns if t_ns is None else int(t_ns))

    def _estimate(self, events, out):
        """Return (the output packet, its stats): compensate, track, filter, look after tracks.

        The packet is compensated with the estimate so far (events pass through outside
        ``tracking``); the trackers take the output, see the module docstring.
        """
        stats = PipelineStats(events_in=len(events))
        if len(events) == 0:
            return events, stats
        events = time_ordered(events)
        self._now_ns = int(events['t'][-1])
        if self.params.init.event_rate:
            self._rate.add(events['t'])
        housekeeping = self._now_ns >= self._next_housekeeping_ns
        compensating = self.state == ACTIVE
        if compensating:
            if self._grid_cache is None:
                self._grid_cache = self._grid()
            grid, cell = self._grid_cache
            self._applied = (self.ekf.t_ns, float(self.ekf.x[0]), self.ekf.omega, grid, cell)
            output, stats.events_dropped = compensate(
                events, *self._applied[:4], self.params.width, self.params.height, cell,
                self._lut, out=out)
            self._input_sharpness.add(events)
            self._output_sharpness.add(output)
        else:
            output = events
        emitted = output if self.compensating else events
        self._emitted_with = None if emitted is events else self._applied
        if emitted is events:
            stats.events_passed_through = len(events)
            stats.events_dropped = 0
        stats.events_out = len(emitted)
        if compensating != self._compensated_frame:
            self._switch_frame(compensating)
        samples = self.trackers.process(output)
        if compensating:
            samples = self._whole_motion(samples)
        stats.samples = len(samples)
        for k in self.keeper.update(self.trackers, output, self.params.width, self.params.height,
                                    check_lost=housekeeping):
            self._forget_track(k)
        self._remember(samples)
        restarted, from_rate = self._collect_job()
        stats.reinitialisations += restarted
        stats.rate_starts += from_rate
        if self.state == ACTIVE:
            used = self.ekf.filter(samples)
            stats.divergences += self._watch_innovations(used)
        if (self.state == ACTIVE and compensating
                and self._now_ns - self._sharpness_since_ns >= self._period_ns()):
            stats.divergences += self._watch_sharpness()
        if self.state == ACTIVE and housekeeping:
            called = self._witness_rate()
            stats.divergences += called
            stats.rate_divergences += called
        if self.state == ACTIVE and housekeeping:
            self._start_new_tracks()
            if self._now_ns >= self._next_quality_ns:
                stats.tracks_rejected += self._judge_tracks()
            self._check_health()
            self._grid_cache = None
        if self.params.init.refine_events:
            self._keep_recent(events)
            if housekeeping and self.state == ACTIVE:
                self._refine()
        if housekeeping:
            self._next_housekeeping_ns = self._now_ns + HOUSEKEEPING_NS
            self._schedule_job()
        if self.compensating:
            self._note_phase()
        return emitted, stats

    def _note_phase(self):
        trace = self._phase_trace
        if trace and trace[-1][0] == self.ekf.t_ns:
            return
        trace.append((self.ekf.t_ns, float(self.ekf.x[0])))
        while trace[0][0] < self.ekf.t_ns - RECORDING_SPAN_NS:
            trace.popleft()

    # -- the trackers' frame -----------------------------------------------------------------

    def _removed(self, t_ns, x, y):
        """Return (d_x, d_y) the last compensation removed at times ``t_ns``, pixels (x, y)."""
        t_ref, theta_ref, omega, grid, cell = self._applied
        theta = theta_ref + omega * (np.asarray(t_ns, np.int64) - t_ref) * 1e-9
        rows = np.minimum(np.asarray(y, np.int64) // cell, grid.shape[0] - 1)
        cols = np.minimum(np.asarray(x, np.int64) // cell, grid.shape[1] - 1)
        coefficients = grid[rows, cols]                         # (M, K, 4)
        design = harmonics.basis(theta, grid.shape[2])          # (M, 2K)
        return ((design[:, 0::2] * coefficients[:, :, 0]
                 + design[:, 1::2] * coefficients[:, :, 1]).sum(axis=1),
                (design[:, 0::2] * coefficients[:, :, 2]
                 + design[:, 1::2] * coefficients[:, :, 3]).sum(axis=1))

    def _whole_motion(self, samples):
        """Return compensated-frame samples with the removed displacement added back."""
        if len(samples):
            k = samples['id']
            dx, dy = self._removed(samples['t'], self.trackers.cx[k], self.trackers.cy[k])
            samples['x'] += dx
            samples['y'] += dy
        return samples

    def _switch_frame(self, compensated):
        """Restart every tracker on its scene point in the compensated (or the raw) frame."""
        self._compensated_frame = compensated
        started = np.flatnonzero(self.trackers.status != FREE)
        if not len(started) or self._applied is None:
            return
        x = self.trackers.cx[started].astype(np.float64)
        y = self.trackers.cy[started].astype(np.float64)
        dx, dy = self._removed(np.full(len(started), self._now_ns), x, y)
        if compensated and self._lut is not None:
            # the compensated frame is undistorted: look the pixels up before moving them
            pixel = self.trackers.cy[started] * self.params.width + self.trackers.cx[started]
            x, y = self._lut[pixel, 0].astype(np.float64), self._lut[pixel, 1].astype(np.float64)
        sign = -1.0 if compensated else 1.0
        for k, new_x, new_y in zip(started, x + sign * dx, y + sign * dy):
            k = int(k)
            if not compensated and self._lut is not None:
                self.trackers.release(k)        # no inverse table: the keeper seeds it anew
                self.keeper.origin.pop(k, None)
                continue
            new_x = min(max(int(round(new_x)), 0), self.params.width - 1)
            new_y = min(max(int(round(new_y)), 0), self.params.height - 1)
            self.trackers.seed(k, new_x, new_y, self._now_ns)
            self.keeper.origin[k] = (new_x, new_y)
            if compensated and self.ekf.active[k]:
                self.ekf.move_rest(k, new_x, new_y)
            if self._lut is not None:
                self._seeded_at[k] = self._now_ns      # older samples lie in the other frame

    def _restart_trackers(self):
        """Restart every tracker where it is: fresh templates of the now sharper frame."""
        for k in np.flatnonzero(self.trackers.status != FREE):
            k = int(k)
            x, y = int(self.trackers.cx[k]), int(self.trackers.cy[k])
            self.trackers.seed(k, x, y, self._now_ns)
            if self.ekf.active[k]:
                self.ekf.move_rest(k, x, y)

    def _forget_track(self, k):
        """Tracker ``k`` starts on a new region: drop its filter block and history."""
        self.ekf.drop_track(k)
        self.track_corrections.pop(k, None)
        self.track_depths.pop(k, None)
        self._seeded_at[k] = self._now_ns
        self.quality[k] = 0.0
        self._poor[k] = 0

    def _remember(self, samples):
        if len(samples):
            self._history.append(samples)
        horizon = self._now_ns - int(2e9 * self.params.init.window_s)
        while self._history and int(self._history[0]['t'][-1]) < horizon:
            self._history.pop(0)

    def _window(self, seconds, since_ns=None):
        if not self._history:
            return np.zeros(0, SAMPLE_DTYPE)
        # concatenating the raw bytes avoids numpy's slow structured-dtype promotion
        samples = np.concatenate([chunk.view(np.uint8) for chunk in self._history]).view(
            SAMPLE_DTYPE)
        start = self._now_ns - int(seconds * 1e9)
        if since_ns is not None:
            start = max(start, since_ns)
        # a re-seeded tracker id starts a new region: its older samples belong to another one
        recent = samples['t'] >= np.maximum(start, self._seeded_at[samples['id']])
        return samples[recent]

    # -- divergence and recovery -------------------------------------------------------------

    def _watch_innovations(self, used):
        """Return 1 when the gated share of recent updates says the filter lost the vibration."""
        ekf_params = self.params.ekf
        self._innovations.append((self._now_ns, used, self.ekf.last_gated))
        horizon = self._now_ns - int(ekf_params.divergence_window_s * 1e9)
        while self._innovations[0][0] < horizon:
            self._innovations.popleft()
        total_used = sum(entry[1] for entry in self._innovations)
        total_gated = sum(entry[2] for entry in self._innovations)
        # enough updates to judge: a few per active track and axis
        if total_used + total_gated < 4 * max(int(self.ekf.active.sum()), 1):
            return 0
        if total_gated > ekf_params.divergence_rejected * (total_used + total_gated):
            self._diverge(self._innovations[0][0])
            return 1
        return 0

    def _witness_rate(self):
        """Return 1 when the event rate says the filter's frequency is off the motor's.

        Trackers that follow the compensated frame report a wrong model back, and its output
        blurs slowly where compensating sharpens little: the rate sees neither. The rate's
        line holds the window's mean frequency, so it is held against the filter's mean over
        the same window (its phase's advance), not its latest (a motor's ramp).
        """
        window_ns = int(self.params.init.window_s * 1e9)
        trace = self._phase_trace
        if (not self.params.init.event_rate or self._now_ns < self._next_witness_ns or not trace
                or trace[-1][0] - trace[0][0] < window_ns):
            return 0
        self._next_witness_ns = self._now_ns + WITNESS_NS
        t_last, theta_last = trace[-1]
        t_first, theta_first = next(entry for entry in trace if entry[0] >= t_last - window_ns)
        # A pause in compensating leaves a gap in the trace: the phase then holds no mean
        # frequency over the window to set against the rate's.
        if t_last - t_first < window_ns // 2:
            return 0
        mean_omega = (theta_last - theta_first) / ((t_last - t_first) * 1e-9)
        line = self._line_near(t_first, 2.0 * mean_omega)
        if line is None or abs(0.5 * line.omega - mean_omega) <= 2.0 * math.pi * WITNESS_OFF_HZ:
            return 0
        self._diverge(self._now_ns)
        return 1

    def _prominent_line(self, since_ns, omega_low, omega_high):
        """Return the rate's strongest line since ``since_ns`` between the two rad/s where it
        stands RATE_PROMINENCE over its background, else None."""
        line = self._rate.line(since_ns, omega_low, omega_high)
        return line if line is not None and line.prominence >= RATE_PROMINENCE else None

    def _line_near(self, since_ns, omega):
        """Return the prominent line since ``since_ns`` within WITNESS_SEARCH_HZ of ``omega``."""
        search = 2.0 * math.pi * WITNESS_SEARCH_HZ
        return self._prominent_line(since_ns, omega - search, omega + search)

    def _period_ns(self):
        """Return how much output a sharpness check takes: one vibration period, 10 ms or more.

        A shorter stretch would be sharp or blurred by where in the swing it falls.
        """
        return max(HOUSEKEEPING_NS, int(2e9 * math.pi / max(self.ekf.omega, 1.0)))

    def _watch_sharpness(self):
        """Return 1 when the output blurred against the input: the estimate went wrong."""
        self._sharpness_since_ns = self._now_ns
        before, after = self._input_sharpness.take(), self._output_sharpness.take()
        if before <= 0.0:
            return 0
        ratio = after / before
        usual = 1.0 if self._sharpness_ratio is None else self._sharpness_ratio
        if ratio < max(SHARPNESS_FLOOR, SHARPNESS_DROP * usual):
            self._blurred_checks += 1
            if self._blurred_checks >= SHARPNESS_CHECKS or ratio < SHARPNESS_COLLAPSE * usual:
                self._diverge(self._now_ns - SHARPNESS_CHECKS * self._period_ns())
                return 1
            return 0
        self._blurred_checks = 0
        self._on_probation = False
        self._sharpness_ratio = ratio if self._sharpness_ratio is None else (
            0.8 * self._sharpness_ratio + 0.2 * ratio)
        return 0

    def _diverge(self, t_ns):
        """Stop compensating; a recovery start follows on the samples from ``t_ns``."""
        self.state = RECOVERING
        self._diverged_at = int(t_ns)
        self._next_recovery_ns = 0
        self._recovery_omega = None
        self._innovations.clear()
        self._grid_cache = None
        self._sharpness_ratio = None
        self._blurred_checks = 0

    def _schedule_recovery(self):
        init = self.params.init
        since = self._diverged_at
        needed_s = init.recovery_window_s
        if self._recovery_omega is not None:
            needed_s = max(0.5 * needed_s,
                           RECOVERY_PERIODS * 2.0 * math.pi / self._recovery_omega)
        if self._now_ns - since < needed_s * 1e9 or self._now_ns < self._next_recovery_ns:
            return
        self._next_recovery_ns = self._now_ns + RECOVERY_RETRY_NS
        window = self._window(init.window_s, since_ns=since)
        seconds = min((self._now_ns - since) * 1e-9, init.window_s)
        # fewer samples per track in a shorter window; the band's lowest period must fit
        params = _shorter_window(init, seconds / init.window_s)
        self._submit(_recovery_fits, window, params, self.orders, self._rate_start(
            max(since, self._now_ns - int(init.window_s * 1e9))))

    def _rate_start(self, since_ns):
        """Return a RateStart from the event rate since ``since_ns``, or None (no line)."""
        init = self.params.init
        if not init.event_rate or not init.refine_events or not self._recent:
            return None
        line = self._prominent_line(since_ns, init.omega_min, 2.0 * init.omega_max)
        if line is None:
            return None
        # the line lies at a multiple of the vibration's frequency: twice it (the speed's
        # magnitude), at it (harmonics break the symmetry) or higher (strong harmonics)
        omegas = tuple(line.omega / k for k in range(1, init.search_harmonics + 1)
                       if init.omega_min <= line.omega / k <= init.omega_max)
        if not omegas:
            return None
        later = self._prominent_line((since_ns + self._now_ns) // 2, 0.9 * line.omega,
                                     1.1 * line.omega)
        events = self._recent_events()
        return RateStart(line.omega, omegas, later.omega if later is not None else None,
                         line.prominence,
                         events[::max(len(events) // init.refine_events, 1)],
                         self.params.width, self.params.height)

    # -- initialisation ----------------------------------------------------------------------

    def _submit(self, function, *args):
        self._last_check_ns = self._now_ns
        self._job_due_ns = self._due_ns()
        self._job_recovers = self.state == RECOVERING
        self._job = _run_on(self._executor, self._timed, function, *args)

    def _due_ns(self):
        """Return the sensor time from which a job handed to a worker now is taken."""
        return self._now_ns + (self._replay_delay_ns or 0)

    def _ready(self, job, due_ns):
        """Return whether to take ``job``'s result now: live, once it is done; in a replay,
        from its due sensor time on, waiting for it there (the result does not depend on how
        fast the machine ran the worker)."""
        if self._replay_delay_ns is None:
            return job.done()
        return self._now_ns >= due_ns

    def _timed(self, function, *args):
        started = time.perf_counter()
        result = function(*args)
        self.init_seconds.append(time.perf_counter() - started)
        return result

    def _schedule_job(self):
        init = self.params.init
        if self._job is not None:
            return
        if self.state == RECOVERING:
            self._schedule_recovery()
            return
        recheck = self.state != WAITING
        if recheck and self._now_ns - self._last_check_ns < init.recheck_s * 1e9:
            return
        if not self._history or (self._now_ns - int(self._history[0]['t'][0])
                                 < 0.9 * init.window_s * 1e9):
            return
        if self.state == ACTIVE:
            self._submit(initialise, self._window(init.window_s), init, self.ekf.omega,
                         self.orders)
            return
        self._submit(_start_fits, self._window(init.window_s), init, self.orders,
                     self._rate_start(self._now_ns - int(init.window_s * 1e9)))

    def _collect_job(self):
        """Take a finished start or re-check; return (1 for a restart, 1 for a start from the
        event rate)."""
        if self._job is None or not self._ready(self._job, self._job_due_ns):
            return 0, 0
        result = self._job.result()
        self._job = None
        init = self.params.init
        later_omega = None
        if self._job_recovers:
            result, later_omega = result
        if self.state == RECOVERING and not self._job_recovers:
            return 0, 0        # its window began before the filter lost the vibration
        if self.state == ACTIVE and (result.reference_prominence >= init.peak_ratio
                                     or abs(result.omega - self.ekf.omega) <= init.jump_rad_s
                                     or result.peak_ratio < init.peak_ratio):
            # the filter's line is still in the spectrum, or no other line stands out (scene
            # motion swamping a window is no evidence that the motor stopped; the health check
            # catches the filter's amplitude falling under the floor): keep the filter
            return 0, 0
        if not result.vibrating:
            if self.state != RECOVERING or result.reason.startswith('amplitude'):
                self.state = STILL
            return 0, 0
        if self.state == RECOVERING and not any(
                omega is not None and abs(result.omega - omega) <= init.jump_rad_s
                for omega in (self._recovery_omega, later_omega)):
            # the speed may still be changing: the next fit drops the older half of this one
            self._recovery_omega = result.omega
            first = max(self._diverged_at, self._last_check_ns - int(init.window_s * 1e9))
            self._diverged_at = (first + self._last_check_ns) // 2
            self._next_recovery_ns = 0      # the next fit waits for its periods alone
            return 0, 0
        restarted = int(self.state in (ACTIVE, RECOVERING))
        self._start_filter(result)
        return restarted, int(result.rate_multiple > 0)

    def _start_filter(self, result):
        self._grid_cache = None
        self._filter_started = True
        # the first refinement searches the events before the start (the trackers that
        # started the filter may have missed much of a fast swing), the second the first
        # window the new filter compensated
        self._next_refine_ns = self._now_ns
        self._searched_since_start = False
        self._refine_job = None     # a running one fits the old filter's phase
        self.track_corrections = {}
        self.track_depths = {}
        self.sharpened_gain = 1.0
        self.ekf.start(result.omega, result.t_ref_ns, result.track_ids, result.coefficients)
        self._rate_factor = result.rate_multiple or None
        self._phase_trace.clear()
        # the start's own fit judges the tracks until the filter has run for a window
        self.quality[:] = 0.0
        self.quality[result.track_ids] = result.shares
        self._poor[:] = 0
        for k in result.track_ids:
            if self.trackers.status[k] != TRACKING:
                self.ekf.drop_track(int(k))
        self.state = ACTIVE
        self._filtered_since = self._now_ns
        self._innovations.clear()
        self._next_quality_ns = 0
        self._input_sharpness.take()
        self._output_sharpness.take()
        self._sharpness_since_ns = self._now_ns
        self._sharpness_ratio = None
        self._blurred_checks = 0
        self._on_probation = True
        catch_up = self._window(2.0 * self.params.init.window_s, since_ns=self._diverged_at)
        self._diverged_at = None
        self.ekf.filter(catch_up[catch_up['t'] > result.t_ref_ns])

    # -- track quality and the global plane ---------------------------------------------------

    def _judge_tracks(self):
        """Update each active track's explained share; release those that stay poor.

        A track is judged once it has been filtered for a window; it is released only while
        MIN_CARRYING other tracks fit well, so a weak scene keeps the tracks it has.
        """
        self._next_quality_ns = self._now_ns + QUALITY_NS
        ids, blocks = self.ekf.blocks()
        if not len(ids):
            return 0
        init, floor = self.params.init, self.params.seeding.min_quality
        window = self._window(init.window_s)
        coefficients, _ = harmonics.split_blocks(blocks, self.orders)
        settled = self._now_ns - int(init.window_s * 1e9)
        for k, plane in zip(ids, coefficients):
            chosen = window[window['id'] == k]
            if (len(chosen) >= init.min_samples and self._seeded_at[k] <= settled
                    and self._filtered_since <= settled):
                self.quality[k] = explained_share(chosen, self.ekf, plane)
                self._poor[k] = self._poor[k] + 1 if self.quality[k].max() < floor else 0
        rejected = 0
        for k in ids:
            carrying = int((self.quality[ids].max(axis=1) >= floor).sum())
            if self._poor[k] >= POOR_CHECKS and carrying >= MIN_CARRYING:
                self.keeper.reject(self.trackers, int(k), self._now_ns)
                self._forget_track(int(k))
                rejected += 1
        return rejected

    def _plane(self, ids, coefficients):
        """Return the uncorrected (K, 4) coefficients of the global plane."""
        if not len(ids):
            return np.zeros((self.orders, harmonics.PLANE_COLUMNS))
        return fuse(coefficients, self.quality[ids])

    def _start_new_tracks(self):
        """Fit a block of tracks seeded after the filter started once they have enough samples."""
        min_samples = self.params.init.min_samples
        pending = [k for k in range(self.ekf.capacity)
                   if not self.ekf.active[k] and self.trackers.status[k] == TRACKING]
        if not pending:
            return
        window = self._window(2.0 * self.params.init.window_s)
        for k in pending:
            chosen = window[window['id'] == k]
            if len(chosen) >= min_samples:
                values = fit_coefficients(chosen, self.ekf.omega, self.ekf.x[0], self.ekf.t_ns,
                                          self.orders)
                self.ekf.reset_track(k, values)

    def _check_health(self):
        init = self.params.init
        if not init.omega_min <= self.ekf.omega <= init.omega_max:
            self.state = WAITING
        elif (self.ekf.active.any()
              and math.sqrt((self.estimate.plane ** 2).sum()) < init.min_amplitude_px):
            self.state = STILL

    # -- refinement --------------------------------------------------------------------------

    def _keep_recent(self, events):
        self._recent.append(events)
        horizon = self._now_ns - int(self.params.init.refine_window_s * 1e9)
        while int(self._recent[0]['t'][-1]) < horizon:
            self._recent.pop(0)

    def _recent_events(self):
        """Return the events of the last ``init.refine_window_s``, oldest first."""
        return np.concatenate([chunk.view(np.uint8) for chunk in self._recent]).view(
            self._recent[0].dtype)

    def _refine(self):
        """Collect a finished sharpness refinement; start the next one when it is due."""
        if self._refine_job is not None:
            if not self._ready(self._refine_job, self._refine_due_ns):
                return
            (plane, gain), per_track, depths = self._refine_job.result()
            self._refine_job = None
            ids, blocks = self.ekf.blocks()
            coefficients, _ = harmonics.split_blocks(blocks, self.orders)
            if (gain > 1.0 and len(ids) and self.state == ACTIVE
                    and _lost_by_trackers(self._plane(ids, coefficients), plane)):
                self.ekf.update_plane(ids, fusion_weights(coefficients, self.quality[ids]),
                                      plane, self.params.ekf.r_plane)
                self._restart_lost_tracks(plane)
                self.sharpened_gain = gain
                # their templates hold the events as the missed motion smeared them
                self._restart_trackers()
            self.track_corrections = {k: value for k, value in per_track.items()
                                      if value.gain > 1.0 and value.inside
                                      and self.ekf.active[k]}
            self.track_depths = {k: value for k, value in depths.items()
                                 if self.ekf.active[k]}
            self._grid_cache = None
        window_ns = self.params.init.refine_window_s * 1e9
        # a window cut short by a gap in the stream holds too little of the swing to fit it
        if (self._now_ns < self._next_refine_ns
                or self._now_ns - int(self._recent[0]['t'][0]) < REFINE_COVER * window_ns):
            return
        # the search before the start fits the global plane only: the tracks' own blocks are
        # the start's fits, their corrections wait for the filter's first window
        before_start = not self._searched_since_start
        wait_s = (2.0 * self.params.init.refine_window_s if before_start
                  else self.params.init.refine_interval_s)
        self._next_refine_ns = self._now_ns + int(wait_s * 1e9)
        self._searched_since_start = True
        events = self._recent_events()
        stride = max(len(events) // self.params.init.refine_events, 1)
        ids, blocks = self.ekf.blocks()
        if not len(ids):
            return
        coefficients, rest = harmonics.split_blocks(blocks, self.orders)
        tracks = [] if before_start else [
            (int(k), xy[0], xy[1], plane) for k, xy, plane in zip(ids, rest, coefficients)]
        # the first search after a start may begin far from the motion: coarse images first
        scales = SHARPEN_SCALES if self.sharpened_gain == 1.0 else SHARPEN_SCALES[-1:]
        self._refine_due_ns = self._due_ns()
        self._refine_job = _run_on(
            self._refine_executor, _refinement, self._refine_helper, events, stride,
            self.ekf.t_ns, float(self.ekf.x[0]), self.ekf.omega, self._plane(ids, coefficients),
            scales, tracks, self.params.haste.patch_size // 2, self.params.width,
            self.params.height)

    def _restart_lost_tracks(self, plane):
        """Restart at ``plane`` the track blocks that missed as much of it as the trackers did.

        Outside the weighted group they took no part in the plane's update; left alone, their
        confident near-zero blocks would later outvote the rescued tracks in the fusion. In the
        compensated frame each then converges to its own plane's amplitude.
        """
        ids, blocks = self.ekf.blocks()
        coefficients, rest = harmonics.split_blocks(blocks, self.orders)
        for k, own, position in zip(ids, coefficients, rest):
            if _lost_by_trackers(own, plane):
                self.ekf.reset_track(int(k), harmonics.join_blocks(plane[None], position[None])[0])

    def _grid(self):
        ids, blocks = self.ekf.blocks()
        p = self.params.compensation
        coefficients, rest = harmonics.split_blocks(blocks, self.orders)
        if p.amplitude_mode == 'global':
            grid = global_grid(self.estimate.plane)
        else:
            corrected = np.array([self._correction_of(k).apply(plane)
                                  for k, plane in zip(ids, coefficients)])
            grid = amplitude_grid(rest, corrected, self.params.width, self.params.height,
                                  p.grid_cell, p.amplitude_mode)
        return grid, (1 if grid.shape[:2] == (1, 1) else p.grid_cell)

    # -- results -----------------------------------------------------------------------------

    @property
    def compensating(self):
        """Return whether the packets ``process`` returns are compensated (off probation)."""
        return self.state == ACTIVE and not self._on_probation

    @property
    def emitted_shift(self):
        """Return (t_ref ns, theta_ref, omega, (K, 4) plane) of the last ``process`` output.

        A zero plane where it passed through unchanged. With it, compensation_evt3.Evt3Shifter
        turns the packet's EVT 3.0 words into the output's without decoding them. None, for
        every packet of the run, where the compensation is not one integer shift per
        microsecond (an undistortion table, or a grid of planes).
        """
        if self._lut is not None or self.params.compensation.amplitude_mode != 'global':
            return None
        if self._emitted_with is None:
            return unshifted()
        t_ref, theta_ref, omega, grid, _ = self._emitted_with
        return t_ref, theta_ref, omega, grid[0, 0]

    @property
    def estimate(self):
        """Return the latest MotionEstimate (global plane), or None if no vibration was found yet.

        After the camera stopped (state ``still``) it is the last estimate, with that state.
        """
        if not self._filter_started:
            return None
        ids, blocks = self.ekf.blocks()
        coefficients, _ = harmonics.split_blocks(blocks, self.orders)
        state = PROBATION if self.state == ACTIVE and self._on_probation else self.state
        return MotionEstimate(self.ekf.t_ns, self.ekf.omega, float(self.ekf.x[0]),
                              self._plane(ids, coefficients), state)

    @property
    def recording_estimate(self):
        """Return the latest estimate with omega the slope of its phase over RECORDING_SPAN_NS.

        A recording's summary (``vibes process --json``): the least-squares slope of the
        filter's theta against sensor time since its last start, the mean rate of the phase
        the compensation removed. The filter's omega wanders by 0.01-0.05 Hz over tenths of a
        second while the motor holds its speed, and its theta takes up part of that wander;
        the live estimate, which compensation extrapolates, stays the filter's own.
        """
        estimate = self.estimate
        if estimate is None or len(self._phase_trace) < 3:
            return estimate
        t_ns = np.array([t for t, _ in self._phase_trace], np.int64)
        theta = np.array([theta for _, theta in self._phase_trace])
        slope = float(np.polyfit((t_ns - t_ns[-1]) * 1e-9, theta - theta[-1], 1)[0])
        if self._rate_factor is not None:
            # trackers blind to the motion hardly steer the filter's phase: the rate's line
            # over the same span tells the frequency instead
            line = self._line_near(int(t_ns[0]), self._rate_factor * slope)
            if line is not None:
                slope = line.omega / self._rate_factor
        return dataclasses.replace(estimate, omega=slope)

    @property
    def tracks(self):
        """Return every filtered Track: rest position, amplitude and phase per axis."""
        ids, blocks = self.ekf.blocks()
        if not len(ids):
            return []
        coefficients, rest = harmonics.split_blocks(blocks, self.orders)
        variances = harmonics.split_blocks(self.ekf.block_variances()[1], self.orders)[0][:, 0]
        theta = float(self.ekf.x[0])
        corrected = np.array([self._correction_of(k).apply(plane)
                              for k, plane in zip(ids, coefficients)])
        scales = np.array([self._correction_of(k).scale for k in ids])
        variances = variances * (scales ** 2)[:, None]
        weights = fusion_weights(corrected, self.quality[ids])
        per_column = np.repeat(weights, 2, axis=1)              # (N, 4): a_x, b_x, a_y, b_y
        reference = fuse(corrected, self.quality[ids])[0]
        ratios, stds = relative_to_plane(corrected[:, 0], variances, reference,
                                         (per_column ** 2 * variances).sum(axis=0))
        ratios, stds = self._sharpest_ratios(ids, weights, ratios, stds)
        tracks = []
        for k, plane, (x, y), ratio, std in zip(ids, corrected, rest, ratios, stds):
            tracks.append(Track(int(k), float(x), float(y),
                                tuple(float(v) for v in harmonics.amplitudes(plane)[0]),
                                tuple(float(v) for v in harmonics.phases(plane, theta)[0]),
                                plane, tuple(float(v) for v in self.quality[k]),
                                float(ratio), float(std)))
        return tracks

    def _sharpest_ratios(self, ids, weights, ratios, stds):
        """Return (ratios, stds) where the events around the tracks measured their scale.

        The sharpest scales are taken over their median on the dominant plane's tracks (those
        with fusion weight); tracks the events did not measure keep the filter's ratio.
        """
        dominant = [self.track_depths[k][0] for k, w in zip(ids, weights)
                    if k in self.track_depths and w.sum() > 0.0]
        if not dominant:
            return ratios, stds
        reference = float(np.median(dominant))
        ratios, stds = ratios.copy(), stds.copy()
        for index, k in enumerate(ids):
            if k in self.track_depths:
                scale, std = self.track_depths[k]
                ratios[index], stds[index] = scale / reference, std / reference
        return ratios, stds

    def _correction_of(self, k):
        return self.track_corrections.get(int(k), NO_CORRECTION)

    def wait_for_initialisation(self, timeout=None):
        """Block until a running initialisation finishes (tests and offline tools only)."""
        if isinstance(self._job, concurrent.futures.Future):
            concurrent.futures.wait([self._job], timeout)

    def settle(self):
        """Take a running refinement's result and give every track the events' depth scale
        (offline tools, at the end of a recording).

        A stream takes a refinement at a later packet, so a recording's last one would be lost.
        Tracks seeded since the last refinement would keep the filter's ratio, which trackers
        in the compensated frame pull towards the dominant plane's: they get their scale from
        the latest events, brought to the refinement's reference plane by the median ratio of
        the tracks measured both ways.
        """
        if self._refine_job is not None:
            if isinstance(self._refine_job, concurrent.futures.Future):
                concurrent.futures.wait([self._refine_job])
            self._refine_due_ns = min(self._refine_due_ns, self._now_ns)
            if self.state == ACTIVE:
                self._refine()
        ids, blocks = self.ekf.blocks()
        missing = [k for k in ids if int(k) not in self.track_depths]
        if self.state != ACTIVE or not self._recent or not missing:
            return
        coefficients, rest = harmonics.split_blocks(blocks, self.orders)
        latest = track_scales(
            self._recent_events(), self.ekf.t_ns, float(self.ekf.x[0]), self.ekf.omega,
            self._plane(ids, coefficients), [(int(k), x, y) for k, (x, y) in zip(ids, rest)],
            self.params.width, self.params.height)
        both = [k for k in latest if k in self.track_depths]
        factor = (float(np.median([self.track_depths[k][0] / latest[k][0] for k in both]))
                  if both else 1.0)
        for k in missing:
            if int(k) in latest:
                scale, std = latest[int(k)]
                self.track_depths[int(k)] = (factor * scale, factor * std)


def explained_share(samples, ekf, plane):
    """Return per axis the share of one track's sample variance that its fit ``plane`` explains.

    The filter's phase is extrapolated back over the samples; their rest position may drift
    (scene motion), so a straight line is removed from the samples and from the residuals.
    """
    t_s = (samples['t'] - ekf.t_ns) * 1e-9
    design = np.stack([np.ones_like(t_s), t_s], axis=1)

    def variance_about_a_line(series):
        solution, *_ = np.linalg.lstsq(design, series, rcond=None)
        return (series - design @ solution).var(axis=0)

    model = np.stack(harmonics.displacement(plane, ekf.x[0] + ekf.omega * t_s), axis=1)
    values = np.stack([samples['x'], samples['y']], axis=1)
    total = variance_about_a_line(values)
    residual = variance_about_a_line(values - model)
    return np.clip(1.0 - residual / np.maximum(total, 1e-300), 0.0, 1.0)


def _lost_by_trackers(tracked, sharpest):
    """Return whether the sharpest plane says the trackers missed much of the motion.

    The events trail a moving edge by the pixels a contrast threshold takes to cross, so the
    sharpest compensation is a little smaller and later than the motion; the trackers measure
    the motion itself while they can follow it. The sharpest plane is taken only where it
    differs by more than RESCUE_SHARE of the motion and RESCUE_PX: trackers that could not
    follow a fast swing or that sit on texture one axis does not show.
    """
    change = float(np.sqrt(((np.asarray(sharpest) - tracked) ** 2).sum()))
    return change > max(RESCUE_PX, RESCUE_SHARE * float(np.sqrt((tracked ** 2).sum())))


def _shorter_window(params, share):
    """Return InitParams for a window ``share`` as long: as many fewer samples per track."""
    return dataclasses.replace(params, min_samples=max(16, int(params.min_samples * share)))


@dataclasses.dataclass(frozen=True)
class RateStart:
    """What a start from the event rate needs: its line, candidates and the latest events."""

    line_omega: float           # rad/s of the rate's line over the window
    omegas: tuple               # the vibration's candidate frequencies: the line's over 1, 2, ...
    later_line_omega: float     # the line over the window's later half (None: none stands out)
    prominence: float
    events: np.ndarray          # the latest events, thinned to ``init.refine_events``
    width: int
    height: int


def _start_fits(window, params, orders, rate=None):
    """Return the InitResult of a start window, from the event rate where the trackers show no
    vibration and ``rate`` (a RateStart) is given."""
    return _or_from_rate(initialise(window, params, None, orders), window, params, orders,
                         rate)[0]


def _or_from_rate(result, window, params, orders, rate):
    """Return (``result``, None) where it is vibrating or no ``rate`` is given, else (the start
    from the event rate, the frequency of the rate's later half or None) or, where no plane
    sharpens the events, (``result`` saying so, None)."""
    if result.vibrating or rate is None:
        return result, None
    started = _rate_result(window, params, orders, rate)
    if started is not None:
        later = rate.later_line_omega
        return started, None if later is None else later * started.omega / rate.line_omega
    # the rate still shows the vibration: no reason to call the camera still
    return dataclasses.replace(result, reason=(
        f'the event rate has a line at {rate.line_omega:.1f} rad/s but no plane sharpens the '
        f'events yet ({result.reason})')), None


def _recovery_fits(window, params, orders, rate=None):
    """Return (the InitResult of a recovery window, the frequency of its later half or None).

    Once a motor's speed ramp is over the two agree; a half too short to show a line gives
    None, and the next window's fit is asked instead. Where the trackers show no vibration
    and ``rate`` (a RateStart) is given, the start comes from the event rate.
    """
    result = initialise(window, params, None, orders)
    if not result.vibrating:
        return _or_from_rate(result, window, params, orders, rate)
    middle = (int(window['t'].min()) + int(window['t'].max())) // 2
    later = initialise(window[window['t'] >= middle], _shorter_window(params, 0.5), None,
                       orders)
    return result, (later.omega if later.vibrating else None)


def _rate_result(window, params, orders, rate):
    """Return an InitResult at an event rate's frequency with the sharpest plane, or None.

    Trackers in the raw frame that cannot follow a fast swing show none of it, while the
    events moved back by the right motion still form a sharp image: the plane comes from a
    sharpness search from no motion (estimation/refine.py), every track starts on it at the
    mean position of its samples, and the new filter's output waits on probation as any.
    """
    if not len(window) or not len(rate.events):
        return None
    t_ref = int(rate.events['t'][-1])
    searched = [(omega, *sharpen_plane(rate.events, t_ref, 0.0, omega,
                                       np.zeros((orders, harmonics.PLANE_COLUMNS)),
                                       rate.width, rate.height)) for omega in rate.omegas]
    # the highest frequency whose plane sharpens the events about as much as the best: the
    # harmonics of a frequency's half hold its motion too, so the half is never sharper by much
    best = max(gain for _, _, gain in searched)
    omega, plane, gain = max((entry for entry in searched if entry[2] * RATE_SUBHARMONIC >= best),
                             key=lambda entry: entry[0])
    if gain < RATE_GAIN or math.sqrt((plane ** 2).sum()) < params.min_amplitude_px:
        return None
    ids = np.unique(window['id'])
    rest = np.array([[window['x'][window['id'] == k].mean(), window['y'][window['id'] == k].mean()]
                     for k in ids])
    blocks = harmonics.join_blocks(np.repeat(plane[None], len(ids), axis=0), rest)
    return InitResult(True, omega, t_ref, rate.prominence, ids.astype(np.int64), blocks,
                      RATE_REASON, orders=orders, shares=np.ones((len(ids), 2)),
                      rate_multiple=round(rate.line_omega / omega))


def _refinement(helper, events, stride, t_ref_ns, theta_ref, omega, plane, scales, tracks,
                radius, width, height):
    """Return the sharpest global plane (every stride-th event), each track's correction and
    each track's sharpest amplitude scale over the plane's (estimation/depth_map.py).

    The global search and the depth squares run on ``helper`` (an executor with two workers;
    None: in this thread) beside the tracks' searches: the three share nothing, and a replay
    waits for the slowest only.
    """
    sharpened = _run_on(helper, sharpen_plane, events[::stride], t_ref_ns, theta_ref, omega,
                        plane, width, height, scales)
    depths = _run_on(helper, track_scales, events, t_ref_ns, theta_ref, omega, plane,
                     [(k, x, y) for k, x, y, _ in tracks], width, height)
    per_track = refine_tracks(events, t_ref_ns, theta_ref, omega, tracks, radius, width, height)
    return sharpened.result(), per_track, depths.result()


def _run_on(executor, function, *args):
    """Return a future of ``function(*args)`` on ``executor`` (None: run here, a _Done)."""
    return _Done(function(*args)) if executor is None else executor.submit(function, *args)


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
