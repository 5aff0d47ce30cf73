"""The streaming pipeline on simulated recordings with ground truth."""

import dataclasses
import math

import numpy as np
import pytest

from vibes_ros.core.events import empty_events
from vibes_ros.core.params import HasteParams, InitParams, SeedingParams, VibesParams
from vibes_ros.core.pipeline import ACTIVE, WAITING, VibesPipeline

WIDTH, HEIGHT = 160, 120
PARAMS = VibesParams(
    haste=HasteParams(rotation_deg=0.0),
    seeding=SeedingParams(num_trackers=4, seed_events=30000, min_separation=30, border=16),
    init=InitParams(window_s=0.2, omega_min=40.0, min_samples=100, recheck_s=0.2))
#: the same with the start run in the calling thread: results land at the packet they are due
INLINE = dataclasses.replace(PARAMS, init=dataclasses.replace(PARAMS.init, background=False))


def simulate(recording='vev', frequency_hz=40.0, seconds=0.8):
    from vibes_ros.core.simulation import SimulationConfig, simulate as run
    config = SimulationConfig(scene='checkerboard', recording=recording, seconds=seconds,
                              width=WIDTH, height=HEIGHT, seed=5, scene_motion='static',
                              frequency_hz=frequency_hz, amplitude_px=(2.0, 1.5),
                              phase_rad=(0.4, 1.3))
    return run(config)


@pytest.fixture(scope='module')
def vev():
    return simulate('vev')


def packets(events, step_ns=1_000_000):
    edges = np.searchsorted(events['t'], np.arange(0, int(events['t'][-1]) + step_ns, step_ns))
    return [events[a:b] for a, b in zip(edges[:-1], edges[1:]) if b > a]


def run(pipeline, events, wait_at_ns=None):
    outputs = []
    for packet in packets(events):
        if wait_at_ns is not None and packet['t'][0] >= wait_at_ns:
            # a loaded test machine may not finish the background NUFFT before the data ends
            pipeline.wait_for_initialisation()
            wait_at_ns = None
        out, stats = pipeline.process(packet)
        assert stats.events_in == len(packet) == stats.events_out + stats.events_dropped
        outputs.append((packet, out, pipeline.state))
    return outputs


def count_variance(events, t0, t1, width=WIDTH, height=HEIGHT):
    """Mean variance of 10 ms event-count images between t0 and t1."""
    values = []
    for start in range(int(t0), int(t1) - 10_000_000, 10_000_000):
        chosen = events[(events['t'] >= start) & (events['t'] < start + 10_000_000)]
        image = np.bincount(chosen['y'].astype(np.int64) * width + chosen['x'],
                            minlength=width * height)
        values.append(image.var())
    return float(np.mean(values))


@pytest.mark.parametrize('background', [False, True])
def test_estimate_matches_truth_and_stream_passes_until_initialised(vev, background):
    params = dataclasses.replace(PARAMS, init=dataclasses.replace(PARAMS.init,
                                                                  background=background))
    truth = vev.ground_truth
    with VibesPipeline(params, WIDTH, HEIGHT) as pipeline:
        outputs = run(pipeline, vev.events, wait_at_ns=400_000_000 if background else None)
        estimate = pipeline.estimate
        tracks = pipeline.tracks
    states = [state for _, _, state in outputs]
    assert states[0] == WAITING and states[-1] == ACTIVE
    for packet, out, state in outputs:
        if state != ACTIVE:
            assert out is packet
    assert estimate.frequency_hz == pytest.approx(truth.frequency_hz, abs=0.05)
    plane = truth.planes[truth.reference_plane]
    np.testing.assert_allclose(estimate.amplitude_px, plane.amplitude_px, atol=0.2)
    # truth d = A cos(w t + phi) = A sin(w (t - t_ns) + w t_ns + phi + pi/2)
    for axis in range(2):
        want = truth.omega_rad_s * estimate.t_ns * 1e-9 + truth.phase_rad[axis] + math.pi / 2
        assert abs(math.remainder(estimate.phase_rad[axis] - want, 2 * math.pi)) < 0.2
    assert len(tracks) >= 2
    compensated = np.concatenate([out for _, out, state in outputs if state == ACTIVE])
    start = int(compensated['t'][0])
    assert (count_variance(compensated, start, vev.events['t'][-1])
            > 1.5 * count_variance(vev.events, start, vev.events['t'][-1]))
    assert pipeline.totals.events_in == len(vev.events)


def test_still_camera_passes_every_event_through_unchanged():
    sev = simulate('sev', seconds=0.5)
    with VibesPipeline(INLINE, WIDTH, HEIGHT) as pipeline:
        outputs = run(pipeline, sev.events)
    assert all(state != ACTIVE for _, _, state in outputs)
    assert all(out is packet for packet, out, _ in outputs)
    assert pipeline.totals.events_passed_through == len(sev.events)
    assert pipeline.estimate is None and pipeline.tracks == []


def test_frequency_jump_restarts_the_filter(vev):
    faster = simulate('vev', frequency_hz=55.0, seconds=0.8).events.copy()
    faster['t'] += int(vev.events['t'][-1]) + 1000
    events = np.concatenate([vev.events, faster])
    params = INLINE
    with VibesPipeline(params, WIDTH, HEIGHT) as pipeline:
        run(pipeline, events)
    assert pipeline.totals.reinitialisations >= 1
    assert pipeline.estimate.frequency_hz == pytest.approx(55.0, abs=0.1)


def phase_slope(trace):
    """Return the least-squares slope (rad/s) of (t ns, theta) pairs over the last 1 s."""
    t_ns, theta = np.array(trace).T
    kept = t_ns >= t_ns[-1] - 1_000_000_000
    return np.polyfit((t_ns[kept] - t_ns[-1]) * 1e-9, theta[kept], 1)[0]


def test_a_recordings_frequency_is_the_slope_of_the_filters_phase_since_its_start():
    longer = simulate('vev', seconds=1.8)
    params = INLINE
    trace, restarts, before_the_hint = [], 0, None
    with VibesPipeline(params, WIDTH, HEIGHT) as pipeline:
        for packet in packets(longer.events):
            if packet['t'][0] >= 1_400_000_000 and before_the_hint is None:
                # more than a second compensated: the slope's span shows
                assert trace[-1][0] - trace[0][0] > 1_050_000_000
                before_the_hint = pipeline.recording_estimate.omega, phase_slope(trace)
                pipeline.frequency_changed()    # the motor's hint: a restart at the same speed
            pipeline.process(packet)
            if pipeline.totals.reinitialisations > restarts:
                trace, restarts = [], pipeline.totals.reinitialisations
            if pipeline.compensating and (not trace or trace[-1][0] != pipeline.ekf.t_ns):
                trace.append((pipeline.ekf.t_ns, pipeline.ekf.x[0]))
        live, recording = pipeline.estimate, pipeline.recording_estimate
    assert before_the_hint[0] == pytest.approx(before_the_hint[1], rel=1e-9)
    # after the restart only the new filter's phase counts
    assert restarts == 1 and len(trace) > 10
    assert recording.omega == pytest.approx(phase_slope(trace), rel=1e-9)
    assert recording.omega != live.omega
    assert recording.frequency_hz == pytest.approx(longer.ground_truth.frequency_hz, abs=0.05)
    assert (recording.t_ns, recording.theta, recording.state) == (live.t_ns, live.theta,
                                                                  live.state)
    np.testing.assert_array_equal(recording.plane, live.plane)


def test_unsorted_and_empty_packets(vev):
    with VibesPipeline(PARAMS, WIDTH, HEIGHT) as pipeline:
        empty, stats = pipeline.process(vev.events[:0])
        assert len(empty) == 0 and stats.events_in == 0
        shuffled = vev.events[:2000][::-1]
        out, stats = pipeline.process(shuffled)
        assert stats.events_in == 2000 and np.all(np.diff(out['t']) >= 0)
    with pytest.raises(ValueError, match='sensor size'):
        VibesPipeline(PARAMS)


def test_update_estimates_like_process_and_process_writes_into_the_given_buffer(vev):
    params = INLINE
    buffer = empty_events(100_000)
    compensated = 0
    with VibesPipeline(params, WIDTH, HEIGHT) as compensating, \
            VibesPipeline(params, WIDTH, HEIGHT) as estimating, \
            VibesPipeline(params, WIDTH, HEIGHT) as fresh:
        for packet in packets(vev.events[:len(vev.events) * 3 // 4]):
            out, stats = compensating.process(packet, buffer)
            estimating.update(packet)
            want, _ = fresh.process(packet)
            np.testing.assert_array_equal(out, want)
            # a packet is compensated (into the buffer) when the filter ran before it came
            if out is not packet:
                assert np.shares_memory(out, buffer)
                compensated += 1
        assert compensating.state == estimating.state == ACTIVE and compensated > 100
        same, other = estimating.estimate, compensating.estimate
        assert (same.t_ns, same.omega, same.theta, same.state) == (
            other.t_ns, other.omega, other.theta, other.state)
        np.testing.assert_array_equal(same.plane, other.plane)
        assert estimating.totals.events_in == compensating.totals.events_in
        assert estimating.totals.events_out == 0


def run_default_pipeline(seconds, amplitude_px, frequency_hz=None):
    """Run the configured pipeline on a 346x260 static checkerboard; return it and the truth."""
    from vibes_ros.core.params import default_config_path, load_params
    from vibes_ros.core.simulation import SimulationConfig, simulate as run_simulator
    recording = run_simulator(SimulationConfig(
        scene='checkerboard', recording='vev', seconds=seconds, width=346, height=260, seed=0,
        scene_motion='static', frequency_hz=frequency_hz, amplitude_px=amplitude_px))
    params = load_params(default_config_path())
    params = dataclasses.replace(params, init=dataclasses.replace(params.init, background=False))
    with VibesPipeline(params, 346, 260) as pipeline:
        run(pipeline, recording.events)
    return pipeline, recording.ground_truth


@pytest.mark.parametrize('amplitude_px', [(0.0, 2.0), (2.0, 0.0)])
def test_vibration_on_one_axis_is_tracked_not_declared_still(amplitude_px):
    pipeline, truth = run_default_pipeline(0.7, amplitude_px, frequency_hz=60.0)
    assert pipeline.state == ACTIVE
    assert pipeline.estimate.frequency_hz == pytest.approx(60.0, abs=0.05)
    np.testing.assert_allclose(pipeline.estimate.amplitude_px, amplitude_px, atol=0.25)


@pytest.mark.slow
def test_demo_setting_estimates_both_axes():
    """Check the node-graph demo's recording: neither axis' amplitude collapses."""
    pipeline, truth = run_default_pipeline(1.2, (1.5, 1.5))
    assert pipeline.state == ACTIVE
    assert pipeline.estimate.frequency_hz == pytest.approx(truth.frequency_hz, abs=0.05)
    np.testing.assert_allclose(pipeline.estimate.amplitude_px, (1.5, 1.5), atol=0.3)


def window_variance_ratio(output, reference, t0, t1):
    """Mean 10 ms count variance of ``output`` over that of ``reference`` in [t0, t1)."""
    return count_variance(output, t0, t1) / count_variance(reference, t0, t1)


def simulate_with_truth(**overrides):
    from vibes_ros.core.simulation import SimulationConfig, simulate_with_oracle
    config = dict(scene='checkerboard', recording='vev', seconds=1.2, width=WIDTH,
                  height=HEIGHT, seed=7, scene_motion='static', frequency_hz=45.0,
                  amplitude_px=(2.5, 2.0))
    config.update(overrides)
    return simulate_with_oracle(SimulationConfig(**config))


def test_harmonics_are_estimated_and_removed_with_the_fundamental():
    recording, oracle = simulate_with_truth(harmonics=(0.5, 0.3), harmonic_phases=(1.0, -0.5),
                                            phase_rad=(0.3, 1.2))
    truth = recording.ground_truth
    params = INLINE
    with VibesPipeline(params, WIDTH, HEIGHT) as pipeline:
        outputs = run(pipeline, recording.events)
        estimate = pipeline.estimate
    assert estimate.orders == 3 and estimate.frequency_hz == pytest.approx(45.0, abs=0.02)
    from vibes_ros.bench.accuracy import true_plane
    from vibes_ros.core.estimation import harmonics
    want = harmonics.amplitudes(true_plane(truth, 3))
    got = harmonics.amplitudes(estimate.plane)
    # a pure-sine model would report no harmonics at all: these are the second (1.25 / 1.0 px)
    # and third (0.75 / 0.6 px) orders of the truth
    np.testing.assert_allclose(got, want, atol=0.25)
    compensated = np.concatenate([out for _, out, _ in outputs])
    start = next(int(packet['t'][0]) for packet, out, _ in outputs if out is not packet)
    end = int(recording.events['t'][-1])
    assert window_variance_ratio(compensated, oracle, start + 200_000_000, end) > 0.95
    assert window_variance_ratio(recording.events, oracle, start, end) < 0.7


def test_a_motor_step_is_recovered_without_blurring_the_stream():
    recording, oracle = simulate_with_truth(frequency_step=(0.6, 58.0), seconds=1.3)
    params = INLINE
    states = []
    with VibesPipeline(params, WIDTH, HEIGHT) as pipeline:
        outputs = run(pipeline, recording.events)
        estimate = pipeline.estimate
        totals = pipeline.totals
    assert totals.divergences >= 1 and totals.reinitialisations >= 1
    true_hz = recording.ground_truth.sample_omega_rad_s[-1] / (2 * math.pi)
    assert estimate.frequency_hz == pytest.approx(true_hz, abs=0.05)
    compensated = np.concatenate([out for _, out, _ in outputs])
    end = int(recording.events['t'][-1])
    # settled again 0.3 s after the step, and never blurred against the raw stream meanwhile
    assert window_variance_ratio(compensated, oracle, 900_000_000, end) > 0.9
    for start in range(600_000_000, 900_000_000, 10_000_000):
        assert window_variance_ratio(compensated, recording.events, start,
                                     start + 20_000_000) > 0.9
    states = [state for _, _, state in outputs]
    assert 'recovering' in states


def test_a_lost_vibration_is_caught_within_a_few_periods_of_output():
    # the output's sharpness is checked after each vibration period of it (22 ms at 45 Hz),
    # not at the first 10 ms housekeeping after one (30 ms apart): this step was caught 67 ms
    # after it, now 52 ms
    recording, _ = simulate_with_truth(frequency_step=(0.6, 34.0), seconds=0.9)
    params = INLINE
    caught_ns = None
    with VibesPipeline(params, WIDTH, HEIGHT) as pipeline:
        for packet in packets(recording.events):
            pipeline.process(packet)
            if packet['t'][0] >= 600_000_000 and pipeline.state == 'recovering':
                caught_ns = int(packet['t'][-1])
                break
    assert caught_ns is not None and caught_ns - 600_000_000 <= 60_000_000, caught_ns


def test_a_motor_hint_stops_the_compensation_at_once(vev):
    params = INLINE
    with VibesPipeline(params, WIDTH, HEIGHT) as pipeline:
        chunks = packets(vev.events)
        for index, packet in enumerate(chunks):
            pipeline.process(packet)
            if pipeline.state == ACTIVE:
                break
        pipeline.frequency_changed()
        assert pipeline.state == 'recovering'
        following = chunks[index + 1]
        out, stats = pipeline.process(following)
        assert out is following and stats.events_passed_through == len(following)


@pytest.mark.parametrize('new_hz, restart_s', [(34.0, 0.3), (48.0, 0.23)])
def test_after_a_motor_hint_the_filter_restarts_once_the_speed_has_settled(new_hz, restart_s):
    # the motor ramps from 40 to 34 Hz over about 0.1 s: a start on the ramp would hold a
    # frequency the motor has left (36.3 Hz, 10 rad/s off) and blur the stream until it fails;
    # a fit that the next must confirm is confirmed once that window holds its periods (a
    # fixed recovery window and retry interval restarted 0.31 and 0.25 s after the step)
    recording, oracle = simulate_with_truth(frequency_hz=40.0, frequency_step=(0.6, new_hz),
                                            amplitude_px=(2.0, 1.5), seed=5, seconds=1.3)
    truth = recording.ground_truth
    params = INLINE
    restart, hinted, outputs = None, False, []
    with VibesPipeline(params, WIDTH, HEIGHT) as pipeline:
        for packet in packets(recording.events):
            if not hinted and packet['t'][0] >= 600_000_000:
                assert pipeline.state == ACTIVE
                pipeline.frequency_changed(600_000_000)
                hinted = True
            outputs.append(pipeline.process(packet)[0])
            if hinted and restart is None and pipeline.state == ACTIVE:
                restart = int(packet['t'][-1]), pipeline.ekf.omega
    at = np.searchsorted(truth.sample_t_ns, restart[0])
    assert abs(restart[1] - truth.sample_omega_rad_s[at]) < params.init.jump_rad_s
    assert restart[0] - 600_000_000 <= restart_s * 1e9
    compensated = np.concatenate(outputs)
    for start in range(600_000_000, 1_000_000_000, 10_000_000):
        assert window_variance_ratio(compensated, recording.events, start,
                                     start + 20_000_000) > 0.9
    assert window_variance_ratio(compensated, oracle, 900_000_000,
                                 int(recording.events['t'][-1])) > 0.95


def test_at_a_steady_speed_the_filter_restarts_on_the_first_recovery_window():
    # 90 Hz: half a recovery window holds 4.5 periods, and its fit agrees with the window's
    recording = simulate(frequency_hz=90.0, seconds=0.9)
    params = INLINE
    hinted_ns, restart_ns = None, None
    with VibesPipeline(params, WIDTH, HEIGHT) as pipeline:
        for packet in packets(recording.events):
            if hinted_ns is None and pipeline.state == ACTIVE and packet['t'][0] >= 500_000_000:
                hinted_ns = int(packet['t'][0])
                pipeline.frequency_changed(hinted_ns)
            pipeline.process(packet)
            if hinted_ns is not None and restart_ns is None and pipeline.state == ACTIVE:
                restart_ns = int(packet['t'][-1])
        assert pipeline.estimate.frequency_hz == pytest.approx(90.0, abs=0.05)
    recovery_ns = params.init.recovery_window_s * 1e9
    assert recovery_ns <= restart_ns - hinted_ns < recovery_ns + 5_000_000


def test_a_gap_in_the_stream_is_bridged_without_a_false_divergence():
    # 0.3 s without events: the refinement due at the resume waits for a full window
    recording, oracle = simulate_with_truth(seconds=1.4)
    kept = (recording.events['t'] < 600_000_000) | (recording.events['t'] >= 900_000_000)
    params = INLINE
    with VibesPipeline(params, WIDTH, HEIGHT) as pipeline:
        outputs = run(pipeline, recording.events[kept])
    assert pipeline.totals.divergences == 0 and pipeline.state == ACTIVE
    compensated = np.concatenate([out for _, out, _ in outputs])
    assert window_variance_ratio(compensated, oracle[(oracle['t'] < 600_000_000)
                                                     | (oracle['t'] >= 900_000_000)],
                                 950_000_000, int(recording.events['t'][-1])) > 0.9


def test_the_first_refinement_searches_the_events_before_the_start(vev, monkeypatch):
    # the trackers that started the filter may have missed much of a fast swing: the sharpest
    # plane is searched at once, on the raw events that led to the start
    from vibes_ros.core import pipeline as module
    refine, windows = module._refinement, []

    def recorded(helper, events, *args):
        windows.append((int(events['t'][0]), int(events['t'][-1]), len(args[6])))
        return refine(helper, events, *args)
    monkeypatch.setattr(module, '_refinement', recorded)
    params = INLINE
    started_ns = None
    with VibesPipeline(params, WIDTH, HEIGHT) as pipeline:
        for packet in packets(vev.events):
            pipeline.process(packet)
            if started_ns is None and pipeline.state == ACTIVE:
                started_ns = int(packet['t'][-1])
    window_ns = params.init.refine_window_s * 1e9
    first, last, tracks = windows[0]
    assert started_ns - module.HOUSEKEEPING_NS <= last <= started_ns + module.HOUSEKEEPING_NS
    assert started_ns - first >= module.REFINE_COVER * window_ns - module.HOUSEKEEPING_NS
    # that search fits the global plane only; the tracks' corrections come from the next one,
    # two windows on, on events the new filter compensated
    assert tracks == 0
    _, following_last, following_tracks = windows[1]
    assert following_tracks > 0
    assert abs(following_last - last - 2 * window_ns) <= module.HOUSEKEEPING_NS


def test_a_running_refinement_does_not_hold_back_the_recovery(monkeypatch):
    import threading

    from vibes_ros.core import pipeline as module
    refine = module._refinement
    held, began = threading.Event(), threading.Event()

    def held_refinement(*args):
        began.set()
        held.wait(30)
        return refine(*args)
    monkeypatch.setattr(module, '_refinement', held_refinement)
    recording, _ = simulate_with_truth(frequency_step=(0.6, 58.0), seconds=1.3)
    params = dataclasses.replace(PARAMS, init=dataclasses.replace(PARAMS.init, background=True))
    pipeline = VibesPipeline(params, WIDTH, HEIGHT)
    try:
        for packet in packets(recording.events):
            # the first refinement started before the step, and is held through the recovery
            assert began.is_set() or packet['t'][0] < 600_000_000
            pipeline.process(packet)
            # every start runs to its end before the next packet, as on an idle machine
            pipeline.wait_for_initialisation(timeout=10)
            assert pipeline._job is None or pipeline._job.done(), 'a start waited'
        assert pipeline.totals.divergences >= 1 and pipeline.totals.reinitialisations >= 1
        assert pipeline.state == ACTIVE
        assert pipeline.estimate.frequency_hz == pytest.approx(58.0, abs=0.05)
    finally:
        held.set()
        pipeline.close()


def test_a_replay_gives_the_same_output_however_fast_its_workers_run(vev, monkeypatch):
    # a replay takes each worker's result init.replay_delay_s of sensor time after handing it
    # over, so neither a slow worker nor one run inline changes what comes out
    import time

    from vibes_ros.core import pipeline as module
    initialise, refine = module.initialise, module._refinement
    delays = iter(np.random.default_rng(3).uniform(0.0, 0.05, 1000))

    def slowly(function):
        def run_late(*args):
            time.sleep(next(delays))
            return function(*args)
        return run_late

    def replayed(background, slow):
        monkeypatch.setattr(module, 'initialise', slowly(initialise) if slow else initialise)
        monkeypatch.setattr(module, '_refinement', slowly(refine) if slow else refine)
        params = dataclasses.replace(PARAMS, init=dataclasses.replace(
            PARAMS.init, background=background, replay_delay_s=0.03))
        with VibesPipeline(params, WIDTH, HEIGHT, replay=True) as pipeline:
            outputs = [(out.copy(), state) for _, out, state in run(pipeline, vev.events)]
            pipeline.settle()
            return outputs, pipeline.estimate, pipeline.totals

    inline, estimate, totals = replayed(background=False, slow=False)
    assert inline[-1][1] == ACTIVE and estimate.frequency_hz == pytest.approx(40.0, abs=0.05)
    for background in (True, False):
        outputs, other_estimate, other_totals = replayed(background, slow=True)
        assert [state for _, state in outputs] == [state for _, state in inline]
        for (out, _), (want, _) in zip(outputs, inline):
            np.testing.assert_array_equal(out, want)
        assert other_totals == totals
        assert (other_estimate.t_ns, other_estimate.omega, other_estimate.theta) == (
            estimate.t_ns, estimate.omega, estimate.theta)
        np.testing.assert_array_equal(other_estimate.plane, estimate.plane)


def test_at_the_end_of_a_recording_every_track_takes_the_events_depth_scale():
    # a recording that ends before the first refinement of the tracks' own scales: settle()
    # measures each track on the latest events, as a refinement's track_scales would
    from vibes_ros.core.estimation.depth_map import track_scales
    from vibes_ros.core.simulation import SimulationConfig, simulate as run_simulation
    recording = run_simulation(SimulationConfig(
        scene='side_by_side', recording='vev', width=320, height=240, seconds=0.6, seed=1,
        frequency_hz=44.0, amplitude_px=(2.4, 1.8), threads=2))
    params = dataclasses.replace(PARAMS, seeding=dataclasses.replace(PARAMS.seeding,
                                                                     num_trackers=12))

    def replayed(until_ns):
        with VibesPipeline(params, 320, 240, replay=True) as pipeline:
            started, seen = None, []
            for packet in packets(recording.events):
                if packet['t'][0] >= until_ns:
                    break
                pipeline.process(packet)
                seen.append(packet)
                if started is None and pipeline.state == ACTIVE:
                    started = int(packet['t'][-1])
            measured = dict(pipeline.track_depths)
            estimate, tracks = pipeline.estimate, pipeline.tracks
            pipeline.settle()
            return started, seen, measured, estimate, tracks, pipeline

    started, *_ = replayed(math.inf)
    _, seen, measured, estimate, tracks, pipeline = replayed(started + 60_000_000)
    assert measured == {}
    # the pipeline keeps the packets of the last init.refine_window_s
    horizon = int(seen[-1]['t'][-1]) - int(params.init.refine_window_s * 1e9)
    recent = np.concatenate([packet for packet in seen if int(packet['t'][-1]) >= horizon])
    want = track_scales(recent, estimate.t_ns, estimate.theta, estimate.omega, estimate.plane,
                        [(t.id, t.x, t.y) for t in tracks], 320, 240)
    assert len(want) >= 6 and pipeline.track_depths == want
    # the left half lies at half the depth of the right
    by_side = [[t.relative_depth for t in pipeline.tracks if t.id in want and (
        t.x < 140 if near else t.x >= 180)] for near in (True, False)]
    assert np.median(by_side[1]) / np.median(by_side[0]) == pytest.approx(0.5, abs=0.07)


@pytest.fixture(scope='module')
def slow_robot():
    # where compensating sharpens little: a small vibration under scene motion
    return simulate_with_truth(seconds=1.6, amplitude_px=(1.0, 0.8), scene_motion='robot')[0]


def time_to_catch_a_drift(recording, event_rate=True):
    """Return (how long after its omega is pulled 2 Hz/s off the motor's the filter diverges,
    the divergences the event rate called)."""
    pulled_from = None
    params = dataclasses.replace(INLINE, init=dataclasses.replace(INLINE.init,
                                                                  event_rate=event_rate))
    with VibesPipeline(params, WIDTH, HEIGHT) as pipeline:
        for packet in packets(recording.events):
            t = int(packet['t'][0])
            if pulled_from is None and pipeline.state == ACTIVE and t >= 400_000_000:
                pulled_from = (t, pipeline.ekf.omega)
            if pulled_from is not None and pipeline.state == ACTIVE:
                pipeline.ekf.x[1] = pulled_from[1] - 2 * np.pi * 2.0 * (t - pulled_from[0]) * 1e-9
            pipeline.process(packet)
            if pulled_from is not None and pipeline.state == 'recovering':
                return (t - pulled_from[0]) * 1e-9, pipeline.totals.rate_divergences
    return math.inf, 0


def test_a_filter_drifting_off_the_motors_frequency_is_caught_once_the_output_blurs(
        slow_robot):
    # a corpus case under scene motion drifted about so: the output blurs slowly, its running
    # sharpness followed it down to 0.79 of the input's, and the floor under it fell too, so
    # the blurred output ran on to the end; the sharpness floor catches it 0.7 s after the
    # pull began, the event rate's line (which stays at twice the motor's frequency) sooner
    with_rate, called = time_to_catch_a_drift(slow_robot)
    assert called == 1
    by_sharpness, called = time_to_catch_a_drift(slow_robot, event_rate=False)
    assert by_sharpness <= 0.9 and called == 0
    assert with_rate <= by_sharpness - 0.1, (with_rate, by_sharpness)


def test_a_recovery_whose_trackers_see_no_motion_starts_from_the_event_rate():
    # raw-frame trackers that cannot follow a fast swing report none of it (a 3.4 px swing at
    # 134 Hz read under 0.2 px), while the event rate and the events' sharpness still show it
    from vibes_ros.core.estimation import harmonics
    from vibes_ros.core.estimation.event_rate import EventRate
    from vibes_ros.core.pipeline import RateStart, _recovery_fits
    from vibes_ros.core.tracking.haste import SAMPLE_DTYPE
    from vibes_ros.bench.accuracy import true_plane
    recording, _ = simulate_with_truth(frequency_hz=134.0, seconds=0.25)
    events = recording.events
    rate = EventRate(0.25)
    for packet in packets(events):
        rate.add(packet['t'])
    line = rate.line(100_000_000, PARAMS.init.omega_min, 2.0 * PARAMS.init.omega_max)
    assert line.omega / (4 * math.pi) == pytest.approx(134.0, abs=0.3)
    latest = events[events['t'] >= events['t'][-1] - 50_000_000]
    # the line at a multiple of the frequency: twice it here (the speed's magnitude)
    start = RateStart(line.omega, tuple(line.omega / k for k in range(1, 5)), None,
                      line.prominence, latest, WIDTH, HEIGHT)
    # four trackers that stood still at their spots over the window
    rng = np.random.default_rng(2)
    window = np.zeros(400, SAMPLE_DTYPE)
    window['id'] = np.repeat(np.arange(4), 100)
    window['t'] = np.tile(np.linspace(100_000_000, 249_000_000, 100).astype(np.int64), 4)
    window['x'] = np.repeat([40.0, 120.0, 40.0, 120.0], 100) + rng.normal(0, 0.05, 400)
    window['y'] = np.repeat([30.0, 30.0, 90.0, 90.0], 100) + rng.normal(0, 0.05, 400)
    alone, _ = _recovery_fits(window, PARAMS.init, 3)
    assert not alone.vibrating
    result, _ = _recovery_fits(window, PARAMS.init, 3, start)
    # not its quarter either, whose second harmonic could hold the same motion
    assert result.vibrating and result.omega == 0.5 * line.omega
    assert list(result.track_ids) == [0, 1, 2, 3]
    coefficients, rest = result.plane()
    np.testing.assert_allclose(rest, [[40, 30], [120, 30], [40, 90], [120, 90]], atol=0.1)
    # every track starts on the plane that sharpens the events: the motion, within a quarter
    truth = harmonics.amplitudes(true_plane(recording.ground_truth, 3))[0]
    np.testing.assert_allclose(harmonics.amplitudes(coefficients[0])[0], truth, rtol=0.25)
    # a stream with no vibration in it sharpens under no plane: the start waits
    still = dataclasses.replace(start, events=simulate_with_truth(
        frequency_hz=134.0, amplitude_px=(0.0, 0.0), seconds=0.1)[0].events)
    waiting, _ = _recovery_fits(window, PARAMS.init, 3, still)
    assert not waiting.vibrating and 'event rate' in waiting.reason


def test_a_camera_whose_trackers_never_see_its_vibration_is_compensated_from_the_event_rate():
    # a clock face shaken at 100 Hz by 3.4 px: its trackers' samples show no line, so a start
    # from them alone calls the camera still and passes the blurred stream on
    from vibes_ros.bench.corpus import Case, config_of
    from vibes_ros.core.params import default_config_path, load_params
    from vibes_ros.core.simulation import simulate_with_oracle
    case = Case(index=0, source='clock', width=240, height=180, seconds=0.6, frequency_hz=100.0,
                amplitude_px=(1.2, 3.4), phase_rad=(0.0, 0.0), harmonics=(0.1, 0.0),
                harmonic_phases=(0.0, 0.0), scene_motion='static', contrast=0.3, seed=12)
    recording, oracle = simulate_with_oracle(config_of(case))
    defaults = load_params(default_config_path())
    params = dataclasses.replace(defaults, init=dataclasses.replace(defaults.init,
                                                                    background=False))

    def replay(params):
        with VibesPipeline(params, case.width, case.height) as pipeline:
            outputs = [pipeline.process(packet)[0] for packet in packets(recording.events)]
            return pipeline, np.concatenate(outputs)

    pipeline, compensated = replay(params)
    assert pipeline.state == ACTIVE and pipeline.totals.rate_starts == 1
    assert pipeline.estimate.frequency_hz == pytest.approx(100.0, abs=0.1)
    sharpness = (count_variance(compensated, 0.4e9, 0.6e9, case.width, case.height)
                 / count_variance(oracle, 0.4e9, 0.6e9, case.width, case.height))
    raw = (count_variance(recording.events, 0.4e9, 0.6e9, case.width, case.height)
           / count_variance(oracle, 0.4e9, 0.6e9, case.width, case.height))
    assert sharpness > 0.95 and raw < 0.85, (sharpness, raw)
    without = dataclasses.replace(params, init=dataclasses.replace(params.init, event_rate=False))
    assert replay(without)[0].state == 'still'
    # trackers blind to the motion hardly steer the filter's phase: a filter pulled 0.2 Hz off
    # the motor (under the witness's 0.4 Hz) reports the rate's frequency for the recording
    with VibesPipeline(params, case.width, case.height) as pipeline:
        for packet in packets(recording.events):
            if pipeline.state == ACTIVE:
                pipeline.ekf.x[1] = 2 * np.pi * 100.2
            pipeline.process(packet)
        trace = np.array(pipeline._phase_trace)
        assert np.polyfit(trace[:, 0] * 1e-9, trace[:, 1], 1)[0] / (2 * np.pi) > 100.05
        assert pipeline.recording_estimate.frequency_hz == pytest.approx(100.0, abs=0.02)


def test_the_witness_skips_a_window_whose_phase_trace_has_a_gap():
    # compensating paused for longer than the rate's window: one phase entry lies inside it
    with VibesPipeline(INLINE, WIDTH, HEIGHT) as pipeline:
        window_ns = int(INLINE.init.window_s * 1e9)
        pipeline._phase_trace.extend([(0, 0.0), (10_000_000, 2.5), (3 * window_ns, 60.0)])
        pipeline._now_ns = 3 * window_ns
        pipeline._next_witness_ns = 0
        assert pipeline._witness_rate() == 0
        assert pipeline.totals.divergences == 0
