"""``vibes eval``: real bags written and read back, JSON and table output, figures, errors."""

import json
import math

import numpy as np
import pytest

from msg_adapters.bags import BagWriter
from msg_adapters.event_packet import PacketWriter
from msg_adapters.typestore import EVENT_PACKET
from vibes_ros.cli.main import main
from vibes_ros.core.events import make_events
from vibes_ros.core.metrics import METRIC_NAMES, MetricsConfig, evaluate_events

TOPIC = '/event_camera/events'
WIDTH, HEIGHT = 200, 196
MS = 1_000_000


def bar_events(amplitude_px, seconds=0.1, seed=0):
    """Events of bar edges every 16 px moving by ``amplitude_px`` at 50 Hz; times in us."""
    rng = np.random.default_rng(seed)
    parts = []
    for step in range(int(seconds * 1e4)):
        t_ns = step * 100_000
        shift = int(round(amplitude_px * np.sin(2 * np.pi * 50 * t_ns * 1e-9)))
        x = np.repeat(np.arange(8, WIDTH - 8, 16) + shift, 3)
        parts.append(make_events(x, rng.integers(0, HEIGHT, x.size), rng.integers(0, 2, x.size),
                                 t_ns))
    return np.concatenate(parts)


def write_bag(path, events, topics=(TOPIC,)):
    """Write ``events`` as 1 ms EVT 3.0 EventPackets on each of ``topics``."""
    with BagWriter(path) as writer:
        for topic in topics:
            writer.add_topic(topic, EVENT_PACKET)
        packers = {topic: PacketWriter(WIDTH, HEIGHT) for topic in topics}
        bounds = np.searchsorted(events['t'], np.arange(0, events['t'][-1] + MS, MS))
        for start, stop in zip(bounds[:-1], bounds[1:]):
            t_ns = int(events['t'][start]) if stop > start else 0
            for topic in topics:
                writer.write(topic, t_ns, packers[topic].pack(events[start:stop], t_ns,
                                                              record=True))
    return path


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    folder = tmp_path_factory.mktemp('eval')
    static, shaking = bar_events(0.0), bar_events(2.0, seed=1)
    return {'static': (write_bag(folder / 'static', static), static),
            'shaking': (write_bag(folder / 'shaking', shaking), shaking)}


def test_json_holds_mean_and_std_of_every_metric_per_bag(bags, capsys, tmp_path):
    paths = [str(bags[name][0]) for name in ('static', 'shaking')]
    assert main(['eval', *paths, '--json', '--out', str(tmp_path / 'figures')]) == 0
    result = json.loads(capsys.readouterr().out)
    assert list(result) == paths
    for name, path in zip(('static', 'shaking'), paths):
        assert list(result[path]) == list(METRIC_NAMES)
        expected = evaluate_events(bags[name][1], WIDTH, HEIGHT).summary()
        for metric in METRIC_NAMES:
            assert result[path][metric] == pytest.approx(list(expected[metric]), rel=1e-9)
    assert result[paths[1]]['variance'][0] < result[paths[0]]['variance'][0]
    for figure in ('frames_and_slices', 'entropy_niqe_over_time', 'reconstructions'):
        assert (tmp_path / 'figures' / f'{figure}.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_text_output_has_summaries_and_the_markdown_table(bags, capsys):
    path = str(bags['static'][0])
    assert main(['eval', path, '--no-niqe', '--edge-window-ms', '20']) == 0
    out = capsys.readouterr().out
    assert '| Recording | Entropy ↑ | NIQE ↓ | Variance ↑ |' in out
    row = next(line for line in out.splitlines() if line.startswith(f'| {path} |'))
    cells = [cell.strip() for cell in row.strip('|').split('|')]
    assert len(cells) == 8 and cells[2] == 'n/a'
    mean, std = evaluate_events(bags['static'][1], WIDTH, HEIGHT).summary()['entropy']
    assert cells[1] == f'{mean:.2f} ± {std:.2f}'
    assert not math.isnan(mean)


def test_errors_name_the_problem(bags, tmp_path, capsys):
    assert main(['eval', str(tmp_path / 'missing')]) == 2
    assert 'does not exist' in capsys.readouterr().err
    two = write_bag(tmp_path / 'two', bags['static'][1][:5000], topics=(TOPIC, '/other'))
    assert main(['eval', str(two)]) == 2
    assert '--topic' in capsys.readouterr().err
    assert main(['eval', str(two), '--topic', '/nope']) == 2
    assert 'no event topic /nope' in capsys.readouterr().err
    short = write_bag(tmp_path / 'short', bags['static'][1][:50])
    assert main(['eval', str(short)]) == 2
    assert 'less than one metric window' in capsys.readouterr().err
    assert main(['eval', str(bags['static'][0]), '--frame-window-ms', '0']) == 2
    assert 'windows must be positive' in capsys.readouterr().err


def test_paper_option_errors(bags, capsys):
    assert main(['eval', '--paper', str(bags['static'][0])]) == 2
    assert 'either BAG arguments or --paper' in capsys.readouterr().err
    assert main(['eval', '--paper', '--tables', 'scenes,nope']) == 2
    assert 'unknown --tables nope' in capsys.readouterr().err
    assert main(['eval', '--paper', '--size', '320']) == 2
    assert 'WIDTHxHEIGHT' in capsys.readouterr().err
    assert main(['eval', '--paper', '--frequencies', '10,x']) == 2
    assert 'must be numbers' in capsys.readouterr().err
    assert main(['eval']) == 2
    assert 'at least one BAG' in capsys.readouterr().err


@pytest.mark.slow
def test_paper_frequency_table_on_a_small_simulation(capsys):
    assert main(['eval', '--paper', '--tables', 'frequency', '--frequencies', '10,12.6',
                 '--repetitions', '2', '--size', '320x192', '--seconds', '0.4']) == 0
    out = capsys.readouterr().out
    assert '| Target (Hz) | Est. (Hz) | Avg. Abs. Error | 3σ | found |' in out
    row = next(line for line in out.splitlines() if line.startswith('| 10.0 |'))
    cells = [cell.strip() for cell in row.strip('|').split('|')]
    assert cells[4] == '2/2'
    assert abs(float(cells[1]) - 10.0) < 0.5
    assert cells[5:] == ['10.074', '0.0754', '0.177']  # the paper's row beside ours


@pytest.mark.slow
def test_paper_scene_table_has_every_scene_method_and_metric(capsys):
    assert main(['eval', '--paper', '--tables', 'scenes', '--size', '256x160',
                 '--seconds', '0.05', '--no-niqe']) == 0
    rows = [line for line in capsys.readouterr().out.splitlines()
            if line.startswith('| ') and ' | Entropy ↑ | ' in line]
    assert [row.split('|')[1:3] for row in rows] == [
        [f' {scene} ', f' {method} '] for scene in ('logo', 'checkerboard', 'pattern')
        for method in ('S-EV', 'V-EV', 'VibES')]
    assert rows[0].rstrip(' |').endswith('0.21 ± 0.09')  # the paper's logo S-EV entropy


def test_undecodable_packets_are_a_user_error(tmp_path, capsys):
    from msg_adapters.event_packet import events_to_packet
    with BagWriter(tmp_path / 'bad') as writer:
        writer.add_topic(TOPIC, EVENT_PACKET)
        packet = events_to_packet(np.zeros(8, np.uint8), encoding='nope', width=WIDTH,
                                  height=HEIGHT, stamp_ns=0, record=True)
        writer.write(TOPIC, 0, packet)
    assert main(['eval', str(tmp_path / 'bad')]) == 2
    err = capsys.readouterr().err
    assert 'nope' in err and 'Traceback' not in err


@pytest.mark.slow
def test_pipeline_output_orders_vibes_above_vev():
    """Check VibES as the real pipeline's compensated stream, not the simulator's oracle."""
    from vibes_ros.core.params import HasteParams, InitParams, SeedingParams, VibesParams
    from vibes_ros.core.pipeline import ACTIVE, VibesPipeline
    from vibes_ros.core.simulation import SimulationConfig, simulate
    width, height = 256, 160
    vev = simulate(SimulationConfig(scene='checkerboard', recording='vev', seconds=0.5,
                                    width=width, height=height, seed=1, scene_motion='static',
                                    frequency_hz=45.0, amplitude_px=(2.0, 1.5), threads=1))
    params = VibesParams(
        haste=HasteParams(rotation_deg=0.0),
        seeding=SeedingParams(num_trackers=4, seed_events=30000, min_separation=30, border=16),
        init=InitParams(window_s=0.2, omega_min=40.0, min_samples=100, background=False))
    compensated, raw = [], []
    with VibesPipeline(params, width, height) as pipeline:
        bounds = np.searchsorted(vev.events['t'], np.arange(0, vev.events['t'][-1] + MS, MS))
        for start, stop in zip(bounds[:-1], bounds[1:]):
            out, _ = pipeline.process(vev.events[start:stop])
            if pipeline.state == ACTIVE:
                compensated.append(out)
                raw.append(vev.events[start:stop])
    assert compensated, 'the pipeline never started compensating'
    config = MetricsConfig(compute_niqe=False)
    vibes = evaluate_events(np.concatenate(compensated), width, height, config).summary()
    shaking = evaluate_events(np.concatenate(raw), width, height, config).summary()
    for name in ('variance', 'gradient'):
        assert vibes[name][0] > shaking[name][0]
