"""``vibes fit`` on the real rig's trace pair and on CSV traces of known harmonic motion."""

import json
import math

import numpy as np
import pytest

from vibes_ros.cli.main import main
from vibes_ros.core.estimation import traces
from vibes_ros.core.params import default_config_path, load_params
from vibes_ros.core.tracking.haste import SAMPLE_DTYPE


def run_fit(capsys, *args):
    capsys.readouterr()
    status = main(['fit', *map(str, args), '--json'])
    return status, (json.loads(capsys.readouterr().out) if status == 0 else None)


def test_the_real_trace_pair_gives_its_fundamental_and_harmonics(shared_data, capsys):
    folder = shared_data / 'vibes_centroids'
    status, result = run_fit(capsys, folder / 'centroids_x_pattern.txt',
                             folder / 'centroids_y_pattern.txt')
    assert status == 0
    # the fit chooses four orders: the 4th takes 32 % off x's rms, the 5th under 1 %
    assert result['orders'] == 4
    # the folder's README: 64.90 Hz, orders 1-4 x 2.39 / 11.58 / 2.46 / 6.19 px,
    # y 1.89 / 26.66 / 2.73 / 1.41 px; the strongest line 129.79 Hz is the second harmonic
    assert result['frequency_hz'] == pytest.approx(64.90, abs=0.01)
    np.testing.assert_allclose(result['amplitude_px'], [2.39, 1.89], atol=0.05)
    np.testing.assert_allclose([h['amplitude_px'] for h in result['harmonics']],
                               [[11.58, 26.66], [2.46, 2.73], [6.19, 1.41]], atol=0.05)
    assert result['strongest_sine']['frequency_hz'] == pytest.approx(129.79, abs=0.02)
    # the harmonic model leaves at most half of what one sine at the fundamental leaves
    assert all(h <= 0.5 * s for h, s in zip(result['residual_px'], result['sine_residual_px']))
    # and less than one sine at the strongest line does
    assert all(h < s for h, s in zip(result['residual_px'],
                                     result['strongest_sine']['residual_px']))


def write_csv(path, hz, tracks, header=True, seconds=0.5, rate=1000.0, seed=0):
    rng = np.random.default_rng(seed)
    rows = []
    for k, (scale, x0, y0) in enumerate(tracks):
        t = (np.arange(int(seconds * rate)) + rng.uniform(0, 0.3, int(seconds * rate))) / rate
        theta = 2 * math.pi * hz * t
        x = x0 + scale * (1.5 * np.sin(theta) + 0.6 * np.cos(2 * theta))
        y = y0 + scale * (1.0 * np.cos(theta) - 0.4 * np.sin(3 * theta))
        noisy_x = x + rng.normal(0, 0.05, len(t))
        noisy_y = y + rng.normal(0, 0.05, len(t))
        rows += [(ti, xi, yi, k) for ti, xi, yi in zip(t, noisy_x, noisy_y)]
    lines = (['t,x,y,id'] if header else []) + [f'{t:.7f},{x:.4f},{y:.4f},{k}'
                                                for t, x, y, k in rows]
    path.write_text('\n'.join(lines) + '\n')


def test_a_csv_of_several_tracks_gives_the_plane_and_every_track(tmp_path, capsys):
    traces = tmp_path / 'traces.csv'
    # two tracks on the plane, one at twice the distance (half the motion)
    write_csv(traces, 37.5, [(1.0, 100.0, 50.0), (1.0, 200.0, 60.0), (0.5, 150.0, 90.0)])
    status, result = run_fit(capsys, traces)
    assert status == 0
    assert result['orders'] == 3
    assert result['frequency_hz'] == pytest.approx(37.5, abs=0.005)
    np.testing.assert_allclose(result['amplitude_px'], [1.5, 1.0], atol=0.03)
    np.testing.assert_allclose([h['amplitude_px'] for h in result['harmonics']],
                               [[0.6, 0.0], [0.0, 0.4]], atol=0.03)
    assert [track['id'] for track in result['tracks']] == [0, 1, 2]
    np.testing.assert_allclose(result['tracks'][2]['amplitude_px'], [0.75, 0.5], atol=0.03)
    assert result['tracks'][0]['x'] == pytest.approx(100.0, abs=0.05)
    assert all(0.9 < q <= 1.0 for track in result['tracks'] for q in track['quality'])
    # without a header the columns are t, x, y, id in that order
    plain = tmp_path / 'plain.csv'
    write_csv(plain, 37.5, [(1.0, 100.0, 50.0)], header=False)
    status, again = run_fit(capsys, plain)
    assert status == 0 and again['frequency_hz'] == pytest.approx(37.5, abs=0.005)


def test_the_orders_chosen_reach_a_strong_order_above_a_faint_one():
    rng = np.random.default_rng(4)
    samples = np.zeros(600, SAMPLE_DTYPE)
    samples['t'] = np.sort(rng.uniform(0.0, 0.6, 600)) * 1e9
    theta = 2 * math.pi * 52.0 * samples['t'] * 1e-9
    noise = rng.normal(0.0, 0.05, (2, 600))
    samples['x'] = 3.0 * np.sin(theta) + 0.02 * np.sin(3 * theta) + 1.2 * np.cos(4 * theta)
    samples['x'] += 80.0 + noise[0]
    samples['y'] = 40.0 + 2.0 * np.cos(theta) + noise[1]
    assert traces.choose_orders({0: samples}, 2 * math.pi * 52.0, 0, 30.0) == 4
    samples['x'] = 80.0 + 3.0 * np.sin(theta) + noise[0]
    assert traces.choose_orders({0: samples}, 2 * math.pi * 52.0, 0, 30.0) == 1
    # and the command's fit follows it
    fit = traces.fit_traces(samples, load_params(default_config_path()).init)
    assert fit.plane.shape == (1, 4) and fit.omega == pytest.approx(2 * math.pi * 52.0, rel=1e-4)


def test_bad_traces_are_clear_errors(tmp_path, capsys):
    one_axis = tmp_path / 'x.txt'
    one_axis.write_text('1.0,0.001\n2.0,0.002\n')
    assert main(['fit', str(one_axis)]) == 2
    assert 'give the x file and then the y file' in capsys.readouterr().err
    other = tmp_path / 'y.txt'
    other.write_text('1.0,0.001\n2.0,0.003\n')
    assert main(['fit', str(one_axis), str(other)]) == 2
    assert 'share their times' in capsys.readouterr().err
    broken = tmp_path / 'broken.csv'
    broken.write_text('t,x,y\n0.1,2,three\n')
    assert main(['fit', str(broken)]) == 2
    assert 'numbers' in capsys.readouterr().err
    assert main(['fit', str(tmp_path / 'missing.csv')]) == 2
    assert 'cannot read' in capsys.readouterr().err
    flat = tmp_path / 'flat.csv'
    write_csv(flat, 37.5, [(0.0, 100.0, 50.0)])
    status, result = run_fit(capsys, flat)
    assert status == 0 and result['frequency_hz'] is None and result['reason']
