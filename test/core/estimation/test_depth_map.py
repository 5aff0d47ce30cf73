"""The dense relative-depth map on simulated scenes with known motion, and its worker."""

import math
import os
import pathlib
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from vibes_ros.core.estimation.depth_map import DepthMapper, depth_map
from vibes_ros.core.events import empty_events
from vibes_ros.core.params import DepthParams
from vibes_ros.core.simulation import SimulationConfig, Simulator, join_events

TILE = 24


def _scene(scene, seconds=0.1, amplitude=5.0):
    """Return (events, plane (1, 4) of the reference plane's true motion, simulator)."""
    simulator = Simulator(SimulationConfig(
        scene=scene, recording='vev', width=320, height=240, seconds=seconds, threads=2,
        frequency_hz=44.0, amplitude_px=(0.8 * amplitude, 0.6 * amplitude), seed=1))
    events = join_events(list(simulator.chunks()))
    truth = simulator.ground_truth
    amplitude_px = np.asarray(truth.planes[truth.reference_plane].amplitude_px)
    # A cos(omega t + phi) = -A sin(phi) sin(omega t) + A cos(phi) cos(omega t)
    phase = np.asarray(truth.phase_rad)
    plane = np.array([[-amplitude_px[0] * math.sin(phase[0]), amplitude_px[0] * math.cos(phase[0]),
                       -amplitude_px[1] * math.sin(phase[1]),
                       amplitude_px[1] * math.cos(phase[1])]])
    return events, plane, simulator


def _tile_truth(simulator, depth):
    """Return per tile the true inverse depth over the dominant plane's, and textured tiles."""
    inverse = simulator.inverse_depth_map()
    rows, cols = depth.scale.shape
    per_tile = inverse[:rows * TILE, :cols * TILE].reshape(rows, TILE, cols, TILE).mean(
        axis=(1, 3))
    reference = simulator.scene.planes[simulator.scene.reference_plane]
    gy, gx = np.gradient(simulator.render(0))
    edges = np.hypot(gx, gy) > 0.2
    textured = edges[:rows * TILE, :cols * TILE].reshape(rows, TILE, cols, TILE).mean(
        axis=(1, 3)) >= 0.02
    return per_tile * reference.depth_m, textured


def test_two_planes_side_by_side_read_their_depth_ratio():
    events, plane, simulator = _scene('side_by_side')
    depth = depth_map(events, 0, 0.0, 2 * math.pi * 44.0, plane, 320, 240, TILE)
    truth, textured = _tile_truth(simulator, depth)
    confident = depth.confident
    assert confident[textured].mean() >= 0.7
    errors = np.abs(depth.scale - truth)[confident]
    assert np.median(errors) < 0.05
    # the left half is the near plane (ratio 1), the right half the far one (0.5)
    left, right = confident[:, :6], confident[:, 7:]
    assert np.median(depth.scale[:, :6][left]) == pytest.approx(1.0, abs=0.03)
    assert np.median(depth.scale[:, 7:][right]) == pytest.approx(0.5, abs=0.05)
    assert depth.t_ns == int(events['t'][-1])
    shown = depth.shown
    assert np.isnan(shown[~confident]).all() and np.isfinite(shown[confident]).all()


def test_a_tilted_plane_reads_monotonic_along_the_tilt():
    events, plane, simulator = _scene('tilted')
    depth = depth_map(events, 0, 0.0, 2 * math.pi * 44.0, plane, 320, 240, TILE)
    columns = [np.median(depth.scale[:, c][depth.confident[:, c]])
               for c in range(depth.scale.shape[1]) if depth.confident[:, c].sum() >= 2]
    assert len(columns) >= 8
    assert np.all(np.diff(columns) < 0.0)


def test_no_motion_or_no_events_give_an_unknown_map():
    events, plane, _ = _scene('side_by_side', seconds=0.02)
    for depth in (depth_map(events[:0], 0, 0.0, 276.0, plane, 320, 240, TILE),
                  depth_map(events, 0, 0.0, 276.0, 0.0 * plane, 320, 240, TILE)):
        assert depth.scale.shape == (10, 13) and not depth.confident.any()
    with pytest.raises(ValueError, match='tile'):
        depth_map(events, 0, 0.0, 276.0, plane, 320, 240, 2)


class _Estimate:
    def __init__(self, plane):
        self.t_ns, self.theta, self.omega, self.plane = 0, 0.0, 2 * math.pi * 44.0, plane


def test_mapper_keeps_a_window_and_maps_beside_the_caller():
    events, plane, _ = _scene('side_by_side')
    mapper = DepthMapper(DepthParams(tile_px=TILE, window_s=0.05, period_s=0.04), 320, 240)
    try:
        packets = np.array_split(events, 100)
        for packet in packets[:50]:
            mapper.add(packet)
        window = mapper.window()
        assert window['t'][0] >= int(packets[49]['t'][-1]) - 50_000_000 - 2_000_000
        np.testing.assert_array_equal(window, np.concatenate(
            [p for p in packets[:50] if p['t'][-1] >= packets[49]['t'][-1] - 50_000_000]))
        assert mapper.request(_Estimate(plane))
        assert not mapper.request(_Estimate(plane))     # not due again before a period
        mapper.wait()
        depth = mapper.collect()
        assert depth is not None and mapper.collect() is None and mapper.computed == 1
        expected = depth_map(window, 0, 0.0, 2 * math.pi * 44.0, plane, 320, 240, TILE)
        np.testing.assert_array_equal(depth.scale, expected.scale)
        for packet in packets[50:]:
            mapper.add(packet)
        assert mapper.due() and not mapper.request(None)
    finally:
        mapper.close()


#: Events and an estimate that a worker maps (a map proves the worker is up).
SMALL_MAP = """
import numpy as np
from vibes_ros.core.events import empty_events
events = empty_events(64)
events['t'] = np.arange(64) * 1000
events['x'], events['y'] = np.arange(64) % 64, np.arange(64) % 48
"""

#: A parent that starts a mapper's worker, has it map once, and waits for signals.
PARENT = SMALL_MAP + """
import math, signal, time, types
from vibes_ros.core.estimation.depth_map import DepthMapper
from vibes_ros.core.params import DepthParams
if __name__ == '__main__':
    mapper = DepthMapper(DepthParams(), 64, 48)
    mapper.add(events)
    mapper.request(types.SimpleNamespace(t_ns=0, theta=0.0, omega=2 * math.pi * 44.0,
                                         plane=np.zeros((1, 4))))
    mapper.wait()
    assert mapper.collect() is not None
    signal.signal(signal.SIGINT, lambda *_: print('interrupted', flush=True))
    print('ready', flush=True)
    time.sleep(60)
"""


def _workers_of(pid):
    """Return the pids of the pool workers that multiprocessing spawned from ``pid``."""
    workers = []
    for child in pathlib.Path(f'/proc/{pid}/task/{pid}/children').read_text().split():
        try:
            if b'spawn_main' in pathlib.Path(f'/proc/{child}/cmdline').read_bytes():
                workers.append(int(child))
        except OSError:
            pass    # a child that has just ended
    return workers


def _alive(pid):
    """Return True while ``pid`` runs (a zombie counts as ended)."""
    try:
        with open(f'/proc/{pid}/stat') as stat:
            return stat.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except OSError:
        return False


def _wait_until_ended(pid, timeout=10.0):
    """Wait up to ``timeout`` s for ``pid`` to end; return whether it did."""
    deadline = time.monotonic() + timeout
    while _alive(pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    return not _alive(pid)


@pytest.mark.skipif(not sys.platform.startswith('linux'), reason='parent-death signal: Linux')
def test_worker_ignores_ctrl_c_and_ends_with_its_parent(tmp_path):
    script = tmp_path / 'parent.py'
    script.write_text(PARENT)
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True,
                              start_new_session=True)
    try:
        assert parent.stdout.readline().strip() == 'ready'
        [worker] = _workers_of(parent.pid)
        os.killpg(parent.pid, signal.SIGINT)    # Ctrl-C: the whole process group
        assert parent.stdout.readline().strip() == 'interrupted'
        time.sleep(0.5)
        assert _alive(worker)
        parent.kill()                           # no clean shutdown of the pool
        parent.wait()
        assert _wait_until_ended(worker)
    finally:
        if parent.poll() is None:
            parent.kill()
        parent.wait()


def _new_worker(before, timeout=30.0):
    """Return the pid of this process's one pool worker not in ``before``."""
    deadline = time.monotonic() + timeout
    while not set(_workers_of(os.getpid())) - before and time.monotonic() < deadline:
        time.sleep(0.05)    # a forked child shows its own command line once it has run exec
    [worker] = set(_workers_of(os.getpid())) - before
    return worker


def _map_again(mapper, events, plane, timeout=60.0):
    """Request maps of ``events`` moved on by a period each until one comes back; return it."""
    depth, deadline = None, time.monotonic() + timeout
    while depth is None and time.monotonic() < deadline:
        events['t'] += 1000    # a new period: a map is due again
        mapper.add(events.copy())
        mapper.request(_Estimate(plane))
        mapper.wait()
        depth = mapper.collect()
    return depth


def _niceness(pid):
    """Return the niceness of ``pid`` (field 19 of /proc/PID/stat)."""
    with open(f'/proc/{pid}/stat') as stat:
        return int(stat.read().rsplit(')', 1)[1].split()[16])


def test_a_dead_worker_is_replaced_and_maps_again():
    namespace = {}
    exec(SMALL_MAP, namespace)
    events = namespace['events']
    before = set(_workers_of(os.getpid()))
    mapper = DepthMapper(DepthParams(period_s=1e-6), 64, 48)
    try:
        worker = _new_worker(before)
        os.kill(worker, signal.SIGKILL)
        assert _wait_until_ended(worker)
        depth = _map_again(mapper, events, np.zeros((1, 4)))
        assert depth is not None and mapper.restarts == 1 and mapper.computed == 1
    finally:
        mapper.close()


#: The plane of the maps that keep a 64x48 worker busy.
BUSY_PLANE = np.array([[1.0, 0.5, -0.5, 1.0]])


def _busy_events():
    """Return 200,000 random 64x48 events over 2 ms: a map that keeps the worker busy."""
    rng = np.random.default_rng(5)
    events = empty_events(200_000)
    events['t'] = np.arange(len(events)) * 10
    events['x'], events['y'] = rng.integers(0, 64, len(events)), rng.integers(0, 48, len(events))
    return events


def test_a_busy_worker_skips_requests_and_one_that_dies_mid_map_is_replaced():
    events = _busy_events()
    before = set(_workers_of(os.getpid()))
    mapper = DepthMapper(DepthParams(period_s=1e-6), 64, 48)
    try:
        worker = _new_worker(before)
        mapper.add(events.copy())
        # the worker is still starting (imports, its warm-up) when the map and the next
        # request come
        assert mapper.request(_Estimate(BUSY_PLANE))
        events['t'] += 2_000_000
        mapper.add(events.copy())
        assert not mapper.request(_Estimate(BUSY_PLANE)) and mapper.skipped == 1
        os.kill(worker, signal.SIGKILL)
        assert _wait_until_ended(worker)
        mapper.wait(30.0)
        assert mapper.collect() is None and (mapper.restarts, mapper.computed) == (1, 0)
        replacement = _new_worker(before)
        assert _map_again(mapper, events, BUSY_PLANE) is not None and mapper.computed == 1
        assert _niceness(replacement) == 19
    finally:
        mapper.close()
    assert not _alive(replacement)          # closing waits for the worker to end


def test_closing_ends_a_worker_that_is_busy_at_once():
    # a map was requested while the worker still starts (imports, its warm-up: 4 s on the
    # 2-core development machine); close() waited for both, holding a node's Ctrl-C
    events = _busy_events()
    before = set(_workers_of(os.getpid()))
    mapper = DepthMapper(DepthParams(period_s=1e-6), 64, 48)
    worker = _new_worker(before)
    mapper.add(events)
    assert mapper.request(_Estimate(BUSY_PLANE))
    started = time.monotonic()
    mapper.close()
    assert time.monotonic() - started < 1.0
    assert not _alive(worker)
    mapper.close()      # a second close (a node's clean-up after an error) is harmless
