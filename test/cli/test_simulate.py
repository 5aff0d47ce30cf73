"""``vibes simulate``: real bags written, read back and compared with the in-memory simulation."""

import json

import numpy as np
import pytest

from msg_adapters.bags import iter_event_packets, iter_messages
from vibes_ros.cli.main import main
from vibes_ros.core.simulation import SimulationConfig, load_ground_truth, simulate

ARGS = ['--scene', 'checkerboard', '--seconds', '0.05', '--resolution', '64x48',
        '--frequency', '50', '--amplitude', '1.5', '1.0', '--scene-motion', 'robot',
        '--threads', '1']


def _simulate(tmp_path, name, *extra):
    out = tmp_path / name
    assert main(['simulate', *ARGS, *extra, str(out)]) == 0
    return out


def test_bag_events_equal_the_in_memory_simulation(tmp_path):
    out = _simulate(tmp_path, 'run')
    packets = list(iter_event_packets(out, '/event_camera/events'))
    assert {(width, height) for _, width, height, _ in packets} == {(64, 48)}
    decoded = np.concatenate([result.events for _, _, _, result in packets])
    expected = simulate(SimulationConfig(
        scene='checkerboard', seconds=0.05, width=64, height=48, frequency_hz=50.0,
        amplitude_px=(1.5, 1.0), scene_motion='robot', threads=1)).events
    assert decoded.size == expected.size > 1000
    for field in ('x', 'y', 'p'):
        np.testing.assert_array_equal(decoded[field], expected[field])
    # EVT 3.0 carries microseconds.
    np.testing.assert_array_equal(decoded['t'], expected['t'] // 1000 * 1000)
    bag_times = [t_ns for t_ns, _, _, _ in packets]
    assert np.all(np.diff(bag_times) > 0) and len(bag_times) <= 50


def test_ground_truth_in_the_bag_equals_the_json(tmp_path):
    out = _simulate(tmp_path, 'run')
    truth = load_ground_truth(out)
    messages = {}
    for topic, _, t_ns, record in iter_messages(out):
        messages.setdefault(topic, []).append((t_ns, record))
    (_, text), = messages['/vibes/ground_truth/json']
    assert text.data == (out / 'ground_truth.json').read_text()
    start = messages['/event_camera/camera_info'][0][0]
    displacement = messages['/vibes/ground_truth/displacement']
    np.testing.assert_array_equal([t - start for t, _ in displacement], truth.sample_t_ns)
    np.testing.assert_array_equal([[r.vector.x, r.vector.y] for _, r in displacement],
                                  truth.sample_displacement_m)
    velocity = [[r.vector.x, r.vector.y] for _, r in messages['/vibes/ground_truth/velocity']]
    np.testing.assert_array_equal(velocity, truth.sample_velocity_m_s)
    omega = [r.data for _, r in messages['/vibes/ground_truth/omega']]
    np.testing.assert_array_equal(omega, truth.sample_omega_rad_s)
    (_, amplitude), = messages['/vibes/ground_truth/amplitude_px']
    np.testing.assert_array_equal(amplitude.data.reshape(-1, 2),
                                  [plane.amplitude_px for plane in truth.planes])
    image = [[r.vector.x, r.vector.y] for _, r in
             messages['/vibes/ground_truth/image_displacement']]
    np.testing.assert_allclose(image, truth.pixel_displacement(truth.sample_t_ns), atol=1e-12)
    assert np.abs(image).max() == pytest.approx(1.5, abs=0.01)
    (_, info), = messages['/event_camera/camera_info']
    assert (info.width, info.height) == (64, 48) and info.k[0] == truth.camera['fx']


def test_same_seed_gives_the_same_bytes(tmp_path):
    # rosbag2 records the bag's own file name inside it: compare bags of the same name.
    runs = []
    for folder, extra in (('a', ()), ('b', ()), ('c', ('--seed', '1'))):
        (tmp_path / folder).mkdir()
        runs.append(_simulate(tmp_path / folder, 'run', *extra))
    files = [sorted(path.iterdir()) for path in runs]
    assert [f.name for f in files[0]] == ['ground_truth.json', 'metadata.yaml', 'run.mcap']
    for first, second in zip(files[0], files[1]):
        assert first.read_bytes() == second.read_bytes()
    assert (runs[0] / 'run.mcap').read_bytes() != (runs[2] / 'run.mcap').read_bytes()


def test_json_output_and_application_scene(tmp_path, capsys):
    out = tmp_path / 'circle'
    assert main(['simulate', '--scene', 'circle', '--recording', 'sev', '--seconds', '0.02',
                 '--resolution', '64x48', '--scene-frequency', '12.5', '--json', str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed['scene_frequency_hz'] == 12.5 and printed['vibrating'] is False
    assert printed['stats']['events'] > 0 and 'sample_displacement_m' not in printed


def test_user_errors(tmp_path, capsys):
    out = _simulate(tmp_path, 'run')
    assert main(['simulate', *ARGS, str(out)]) == 2
    assert 'exists already' in capsys.readouterr().err
    assert main(['simulate', *ARGS, '--seconds', '-1', str(tmp_path / 'bad')]) == 2
    assert 'seconds must be positive' in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(['simulate', '--scene', 'checkerboard', '--resolution', '64by48',
              str(tmp_path / 'bad')])


def test_a_photograph_as_the_scene_with_harmonics_and_a_motor_step(tmp_path, capsys):
    from skimage import data, io
    picture = tmp_path / 'coins.png'
    io.imsave(picture, data.coins())
    out = tmp_path / 'photo'
    assert main(['simulate', '--image', str(picture), '--seconds', '0.05', '--resolution',
                 '64x48', '--frequency', '50', '--amplitude', '1.5', '1.0', '--harmonics',
                 '0.3', '0.2', '--harmonic-phases', '0.5', '-1.0', '--threads', '1', '--json',
                 str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed['scene'] == 'coins' and printed['stats']['events'] > 1000
    assert printed['harmonics'] == [0.3, 0.2] and printed['harmonic_phase_rad'] == [0.5, -1.0]
    truth = load_ground_truth(out)
    # the truth holds the harmonics with their phase offsets: order 2 at its own phase
    t_s = truth.sample_t_ns * 1e-9
    angle = truth.omega_rad_s * t_s + truth.phase_rad[0]
    want = truth.amplitude_m[0] * (np.cos(angle) + 0.3 * np.cos(2 * angle + 0.5)
                                   + 0.2 * np.cos(3 * angle - 1.0))
    np.testing.assert_allclose(truth.sample_displacement_m[:, 0], want, atol=1e-12)
    stepped = tmp_path / 'step'
    assert main(['simulate', '--image', 'skimage:camera', '--seconds', '0.3', '--resolution',
                 '64x48', '--frequency', '40', '--frequency-step', '0.1', '55', '--threads', '1',
                 str(stepped)]) == 0
    omega = load_ground_truth(stepped).sample_omega_rad_s / (2 * np.pi)
    assert omega[50] == pytest.approx(40.0, abs=0.05) and omega[-1] == pytest.approx(55, abs=0.5)
    assert main(['simulate', '--image', str(tmp_path / 'missing.png'), str(tmp_path / 'x')]) == 2
    assert 'cannot read the image' in capsys.readouterr().err


def test_a_motor_at_zero_volts_leaves_the_camera_still(tmp_path, capsys):
    out = tmp_path / 'still'
    assert main(['simulate', '--scene', 'checkerboard', '--seconds', '0.02', '--resolution',
                 '64x48', '--voltage', '0', '--json', str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed['vibrating'] is False and printed['omega_rad_s'] == 0.0
    assert not np.any(load_ground_truth(out).sample_displacement_m)
