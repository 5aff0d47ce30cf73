"""``vibes bench depth``: relative depth per track and the dense map against per-pixel truth.

Scenes (vibes_ros/core/simulation/scenes.py), static, vibrating at 44 Hz: two planes side by
side (the left half of the view at half the depth of the right), three staggered planes (0.5,
0.7 and 1.0 of the far depth) and a plane tilted about the vertical axis (inverse depth 1.25 to
0.75 of its centre's, left to right); ``--amplitude`` px on the nearest plane. Each recording
runs through the whole pipeline in 1 ms packets with ``--depth-trackers`` trackers; the truth is
``Simulator.inverse_depth_map``.

Per track: its plane is the one at its rest position (tracks whose patch covers two planes are
counted apart as ``border``); the true ratio is its pixel's inverse depth over the dominant
plane's (the median over the tracks the estimate puts on it, relative_depth within 0.15 of 1).
Per tile of the map: the true ratio is the tile's mean inverse depth over the plane the map
reads as 1 (the median over its confident tiles within 0.1 of 1);
textured tiles are those with at least 2 % of pixels on an edge (|grad log I| > 0.2 at rest).
Floors: >= 3 tracks on every plane and a median per-track ratio error < 0.03 (two scenes of
planes); median per-tile error < 0.05 over confident tiles, >= 70 % of textured tiles
confident, the tilted plane's map falling monotonically along the tilt (median of the confident
tiles of each band of BAND_COLUMNS tile columns; each single column's is printed too). Cost
against accuracy: the same recordings with ``--trackers`` trackers each (pipeline Mev/s beside
the accuracy). Throughput (live, as the tracker node runs: workers' results taken as they finish):
the pipeline with the map computed every
``--map-period`` s beside it and without, in the same run.
"""

import dataclasses
import math
import time

HELP = 'relative depth per track and the dense depth map against per-pixel ground truth'

#: The scenes of planes (floors on tracks) and the tilted scene (floor on monotony).
PLANE_SCENES = ('side_by_side', 'three_planes')
TILTED = 'tilted'
#: Trackers for relative depth: the fewest of the sweep that keep three tracks on each of three
#: staggered planes (the default seeding.num_trackers, 8, keeps the global motion of a board
#: before a far wall accurate; 16 spreads trackers onto the wall and lowers it).
DEPTH_TRACKERS = 16
#: Floors of the issue.
TRACKS_PER_PLANE = 3
TRACK_ERROR = 0.03
TILE_ERROR = 0.05
CONFIDENT_SHARE = 0.7
#: The tilted plane's monotony is judged on bands of this many tile columns: its inverse
#: depth changes by 0.019 per 24 px column, as much as a tile's texture biases its scale.
BAND_COLUMNS = 2
#: A tile is textured with this share of its pixels on an edge of the rest image.
EDGE_GRADIENT, EDGE_SHARE = 0.2, 0.02


def configure(parser):
    """Add the benchmark's options."""
    parser.add_argument('--resolution', default='320x240', help='sensor WxH (320x240)')
    parser.add_argument('--seconds', type=float, default=1.0, help='per recording (1.0)')
    parser.add_argument('--amplitude', type=float, default=5.0,
                        help='vibration amplitude on the nearest plane in px (5.0)')
    parser.add_argument('--depth-trackers', type=int, default=DEPTH_TRACKERS,
                        help=f'seeding.num_trackers of the judged runs ({DEPTH_TRACKERS})')
    parser.add_argument('--trackers', default='8,12,16,24',
                        help='tracker counts of the cost-accuracy sweep (8,12,16,24)')
    parser.add_argument('--map-period', type=float, default=0.1,
                        help='seconds of events between two maps in the throughput run (0.1)')
    parser.add_argument('--repeats', type=int, default=3,
                        help='alternated runs with and without the map (3)')
    parser.add_argument('--threads', type=int, default=2, help='simulator threads')
    parser.add_argument('--params', default=None, help='ROS parameter file')
    parser.add_argument('--json', action='store_true', help='print the rows as JSON')


def _packets(events):
    import numpy as np
    edges = np.searchsorted(events['t'], np.arange(0, int(events['t'][-1]) + 1_000_001,
                                                   1_000_000))
    return [events[a:b] for a, b in zip(edges[:-1], edges[1:]) if b > a]


def simulate_scene(scene, width, height, seconds, amplitude, threads):
    """Return (events, inverse depth map, plane map, textured-pixel mask) of one scene."""
    import numpy as np

    from vibes_ros.core.simulation import SimulationConfig, Simulator, join_events
    simulator = Simulator(SimulationConfig(
        scene=scene, recording='vev', width=width, height=height, seconds=seconds, seed=1,
        threads=threads, frequency_hz=44.0, depth_ratio=0.5,
        amplitude_px=(0.8 * amplitude, 0.6 * amplitude)))
    # the amplitude is given on the scene's reference plane: rescale it to the nearest plane
    inverse = simulator.inverse_depth_map()
    reference = 1.0 / simulator.scene.planes[simulator.scene.reference_plane].depth_m
    nearest = float(inverse.max())
    if not math.isclose(nearest, reference, rel_tol=1e-6):
        factor = reference / nearest
        simulator = Simulator(SimulationConfig(
            scene=scene, recording='vev', width=width, height=height, seconds=seconds, seed=1,
            threads=threads, frequency_hz=44.0, depth_ratio=0.5,
            amplitude_px=(0.8 * amplitude * factor, 0.6 * amplitude * factor)))
    events = join_events(list(simulator.chunks()))
    gy, gx = np.gradient(simulator.render(0))
    return events, inverse, simulator.plane_map(), np.hypot(gx, gy) > EDGE_GRADIENT


def run_pipeline(params, events, width, height, mapper=None, replay=True):
    """Return (pipeline Mev/s, final tracks, final estimate, stream CPU s) of one run.

    ``mapper``: a DepthMapper fed beside the stream, as the tracker node does; the CPU time
    is the calling thread's (the stream's own work, whatever else the machine runs).
    ``replay``: results the same on every run; False takes the workers' results as they
    finish, as the tracker node does (a replay's stream waits for its workers, whose cores
    the map's process shares).
    """
    from vibes_ros.core.events import event_buffer
    from vibes_ros.core.pipeline import ACTIVE, VibesPipeline
    packets = _packets(events)
    buffer = event_buffer(max(len(packet) for packet in packets))
    with VibesPipeline(params, width, height, replay=replay) as pipeline:
        start, cpu = time.perf_counter(), time.thread_time()
        for packet in packets:
            pipeline.process(packet, buffer)
            if mapper is not None:
                mapper.add(packet)
                if pipeline.state == ACTIVE and mapper.due():
                    mapper.request(pipeline.estimate)
                mapper.collect()
        seconds, cpu = time.perf_counter() - start, time.thread_time() - cpu
        pipeline.settle()
        return len(events) / seconds / 1e6, pipeline.tracks, pipeline.estimate, cpu


def judge_tracks(tracks, inverse, plane_map, patch):
    """Return the per-track row: tracks per plane, errors, the reference inverse depth."""
    import numpy as np
    half = patch // 2
    planes = np.unique(plane_map[plane_map >= 0])
    rows = []
    for track in tracks:
        x, y = int(round(track.x)), int(round(track.y))
        window = plane_map[max(y - half, 0):y + half + 1, max(x - half, 0):x + half + 1]
        border = bool(np.any(window != plane_map[y, x]))
        rows.append((track, float(inverse[y, x]), int(plane_map[y, x]), border))
    dominant = [truth for track, truth, _, border in rows
                if abs(track.relative_depth - 1.0) <= 0.15 and not border]
    if not dominant:
        return {'error': 'no track on the dominant plane'}
    reference = float(np.median(dominant))
    errors = [abs(track.relative_depth - truth / reference)
              for track, truth, _, border in rows if not border]
    per_plane = [sum(1 for _, _, index, border in rows if not border and index == plane)
                 for plane in planes]
    return {'tracks': len(rows), 'border_tracks': sum(border for _, _, _, border in rows),
            'tracks_per_plane': per_plane, 'median_track_error': float(np.median(errors)),
            'max_track_error': float(np.max(errors)), 'reference_inverse_depth': reference}


def judge_map(depth, inverse, edges):
    """Return the map's row: per-tile error over confident tiles, confident textured share.

    The true ratios refer to the plane the map calls 1: the median true inverse depth of the
    confident tiles within 0.1 of 1.
    """
    import numpy as np
    tile = depth.tile
    rows, cols = depth.scale.shape
    truth = inverse[:rows * tile, :cols * tile].reshape(rows, tile, cols, tile).mean(
        axis=(1, 3))
    reference = depth.confident & (np.abs(depth.scale - 1.0) <= 0.1)
    if not reference.any():
        return {'map_error': 'no confident tile reads 1'}
    truth = truth / np.median(truth[reference])
    textured = edges[:rows * tile, :cols * tile].reshape(rows, tile, cols, tile).mean(
        axis=(1, 3)) >= EDGE_SHARE
    confident = depth.confident
    errors = np.abs(depth.scale - truth)[confident]
    columns = [float(np.median(depth.scale[:, c][confident[:, c]])) for c in range(cols)
               if confident[:, c].any()]
    bands = [float(np.median(depth.scale[:, c:c + BAND_COLUMNS][confident[:, c:c + BAND_COLUMNS]]))
             for c in range(0, cols, BAND_COLUMNS) if confident[:, c:c + BAND_COLUMNS].any()]
    return {'tiles': int(depth.scale.size), 'textured_tiles': int(textured.sum()),
            'confident_tiles': int(confident.sum()),
            'confident_textured_share': float(confident[textured].mean()) if textured.any()
            else 0.0,
            'median_tile_error': float(np.median(errors)) if errors.size else math.inf,
            'column_medians': columns,
            'monotonic_columns': bool(len(columns) >= 2 and np.all(np.diff(columns) < 0.0)),
            'band_medians': bands,
            'monotonic_falling': bool(len(bands) >= 2 and np.all(np.diff(bands) < 0.0))}


def run(args):
    """Simulate the scenes, run the sweep and the map, print the figures against the floors."""
    import json

    import numpy as np

    from vibes_ros.core.estimation.depth_map import depth_map, DepthMapper
    from vibes_ros.core.params import default_config_path, load_params

    width, height = (int(v) for v in args.resolution.split('x'))
    params = load_params(args.params or default_config_path()).with_sensor(width, height)
    params = dataclasses.replace(params, seeding=dataclasses.replace(
        params.seeding, num_trackers=args.depth_trackers))
    counts = [int(value) for value in args.trackers.split(',')]
    patch = params.haste.patch_size
    results = {'resolution': args.resolution, 'amplitude_px': args.amplitude, 'sweep': [],
               'scenes': {}}
    failures = []
    for scene in PLANE_SCENES + (TILTED,):
        started = time.perf_counter()
        events, inverse, plane_map, edges = simulate_scene(scene, width, height, args.seconds,
                                                           args.amplitude, args.threads)
        simulated = time.perf_counter() - started
        for count in (counts if scene != TILTED else [params.seeding.num_trackers]):
            chosen = dataclasses.replace(params, seeding=dataclasses.replace(
                params.seeding, num_trackers=count))
            rate, tracks, estimate, _ = run_pipeline(chosen, events, width, height)
            row = {'scene': scene, 'trackers': count, 'mev_per_s': rate,
                   **judge_tracks(tracks, inverse, plane_map, patch)}
            results['sweep'].append(row)
            if count != params.seeding.num_trackers:
                continue
            window = events[events['t'] >= int(events['t'][-1]) - int(
                params.depth.window_s * 1e9)]
            started = time.perf_counter()
            depth = depth_map(window, estimate.t_ns, estimate.theta, estimate.omega,
                              estimate.plane, width, height, params.depth.tile_px)
            map_seconds = time.perf_counter() - started
            summary = dict(row, simulated_s=simulated, map_s=map_seconds, events=len(events))
            summary.update(judge_map(depth, inverse, edges))
            results['scenes'][scene] = summary
    # throughput with the map beside the stream and without, on the side-by-side recording
    events = simulate_scene(PLANE_SCENES[0], width, height, args.seconds, args.amplitude,
                            args.threads)[0]
    run_pipeline(params, events[:len(events) // 4], width, height, replay=False)  # warm-up
    # best of alternated runs: the machine's other load varies; the stream thread's CPU time
    # is the stream's own work
    off = on = 0.0
    cpu_off, cpu_on = math.inf, math.inf
    computed = skipped = 0
    for _ in range(args.repeats):
        rate, _, _, cpu = run_pipeline(params, events, width, height, replay=False)
        off, cpu_off = max(off, rate), min(cpu_off, cpu)
        mapper = DepthMapper(dataclasses.replace(params.depth, period_s=args.map_period),
                             width, height)
        try:
            rate, _, _, cpu = run_pipeline(params, events, width, height, mapper,
                                           replay=False)
            on, cpu_on = max(on, rate), min(cpu_on, cpu)
            mapper.wait()
            mapper.collect()
            computed, skipped = computed + mapper.computed, skipped + mapper.skipped
        finally:
            mapper.close()
    results['throughput'] = {'off_mev_per_s': off, 'on_mev_per_s': on, 'ratio': on / off,
                             'stream_cpu_off_s': cpu_off, 'stream_cpu_on_s': cpu_on,
                             'cpu_ratio': cpu_off / cpu_on, 'maps': computed,
                             'skipped': skipped}
    for scene, row in results['scenes'].items():
        for key in ('error', 'map_error'):
            if key in row:
                failures.append(f'{scene}: {row[key]}')
        if 'error' in row or 'map_error' in row:
            continue
        if scene in PLANE_SCENES:
            if min(row['tracks_per_plane']) < TRACKS_PER_PLANE:
                failures.append(f'{scene}: tracks per plane {row["tracks_per_plane"]}')
            if not row['median_track_error'] < TRACK_ERROR:
                failures.append(f'{scene}: median track error {row["median_track_error"]:.3f}')
        if not row['median_tile_error'] < TILE_ERROR:
            failures.append(f'{scene}: median tile error {row["median_tile_error"]:.3f}')
        if not row['confident_textured_share'] >= CONFIDENT_SHARE:
            failures.append(f'{scene}: confident textured share '
                            f'{row["confident_textured_share"]:.2f}')
        if scene == TILTED and not row['monotonic_falling']:
            failures.append(f'{scene}: map not monotonic along the tilt')
    results['failures'] = failures
    if args.json:
        print(json.dumps(results, indent=2))
        return _figures(results)
    print(f'relative depth, {args.resolution}, {args.seconds} s per scene, 44 Hz, '
          f'{args.amplitude} px on the nearest plane; {params.seeding.num_trackers} trackers '
          f'(--depth-trackers), {params.depth.tile_px} px tiles')
    print('cost against accuracy (trackers: min tracks per plane, median / max ratio error, '
          'pipeline Mev/s):')
    for row in results['sweep']:
        if row['scene'] == TILTED or 'error' in row:
            continue
        print(f'  {row["scene"]:<13} {row["trackers"]:3d} trackers: per plane '
              f'{row["tracks_per_plane"]}, border {row["border_tracks"]}, error '
              f'{row["median_track_error"]:.3f} / {row["max_track_error"]:.3f}, '
              f'{row["mev_per_s"]:.2f} Mev/s')
    for scene, row in results['scenes'].items():
        if 'error' in row or 'map_error' in row:
            print(f'  {scene}: {row.get("error", row.get("map_error"))}')
            continue
        print(f'{scene}: {row["tracks"]} tracks, per plane {row["tracks_per_plane"]}, median '
              f'ratio error {row["median_track_error"]:.3f}; map: {row["confident_tiles"]} of '
              f'{row["tiles"]} tiles confident ({row["confident_textured_share"]:.0%} of '
              f'{row["textured_tiles"]} textured), median tile error '
              f'{row["median_tile_error"]:.3f}, {row["map_s"]:.2f} s per map')
        if scene == TILTED:
            print(f'  column medians {np.round(row["column_medians"], 3).tolist()}: '
                  f'{"falling" if row["monotonic_columns"] else "not strictly falling"}')
            print(f'  {BAND_COLUMNS}-column band medians '
                  f'{np.round(row["band_medians"], 3).tolist()}: '
                  f'{"falling" if row["monotonic_falling"] else "NOT monotonic"}')
    throughput = results['throughput']
    print(f'throughput (side_by_side): {throughput["off_mev_per_s"]:.2f} Mev/s without the map, '
          f'{throughput["on_mev_per_s"]:.2f} Mev/s with a map every {args.map_period} s '
          f'({throughput["maps"]} maps, {throughput["skipped"]} skipped while busy): ratio '
          f'{throughput["ratio"]:.3f} (best of {args.repeats}); stream thread CPU '
          f'{throughput["stream_cpu_off_s"]:.2f} s without, {throughput["stream_cpu_on_s"]:.2f}'
          f' s with: ratio {throughput["cpu_ratio"]:.3f}')
    print('floors: ' + ('all met' if not failures else 'MISSED: ' + '; '.join(failures)))
    return _figures(results)


def _figures(results):
    """Return the run's figures for ``vibes bench``: the stream with the map beside it."""
    from vibes_ros.bench.figures import Figure
    throughput = results['throughput']
    return {'depth map: stream with the map': Figure(
        throughput['on_mev_per_s'], 'Mev/s', 'the stream without the map',
        throughput['off_mev_per_s'])}
