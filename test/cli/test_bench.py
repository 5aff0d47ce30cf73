"""``vibes bench``: every benchmark reachable from the run of all, figures as a table or JSON."""

import json

import numpy as np
import pytest

from vibes_ros.bench import accuracy, corpus
from vibes_ros.bench.figures import Figure
from vibes_ros.cli import bench
from vibes_ros.cli.main import main
from vibes_ros.core.events import EVENT_DTYPE
from vibes_ros.core.params import default_config_path, load_params


def test_every_benchmark_has_quick_options_that_parse():
    assert set(bench.QUICK) == set(bench.BENCHMARKS)
    for name in bench.BENCHMARKS:
        for quick in (False, True):
            assert callable(bench.benchmark_args(name, quick).benchmark_run)


def test_json_holds_the_figures_of_a_real_run_and_reports_go_to_stderr(capsys):
    assert main(['bench', '--json', 'compensate', '--events', '20000', '--repeat', '1']) == 0
    captured = capsys.readouterr()
    figures = json.loads(captured.out)
    kernel = figures['compensation_kernel']
    assert set(kernel) == {'value', 'unit', 'peer', 'peer_value', 'ratio'}
    assert kernel['unit'] == 'Mev/s' and kernel['peer'] == 'numpy vectorised'
    assert kernel['value'] > 0 and kernel['peer_value'] > 0
    assert kernel['ratio'] == pytest.approx(kernel['value'] / kernel['peer_value'])
    assert 'compensation, 20,000 events' in captured.err


def test_table_has_a_row_per_figure_with_its_ratio():
    text = bench.table({'decode_x': Figure(150.0, 'Mev/s', 'faery', 50.0),
                        'accuracy_y': Figure(0.01, '', 'floor < 0.02', None)})
    header, first, second = text.splitlines()
    assert header.split()[:2] == ['figure', 'value']
    assert first.split()[0] == 'decode_x' and first.split()[-1] == '3.00'
    assert second.split()[0] == 'accuracy_y' and second.rstrip().endswith('0.02')


def test_quick_with_a_named_benchmark_is_an_error(capsys):
    assert main(['bench', '--quick', 'compensate']) == 2
    assert '--quick' in capsys.readouterr().err


def test_a_case_that_never_compensates_is_judged_on_the_stream_it_passed_through():
    rng = np.random.default_rng(3)
    count = 40_000
    events = np.zeros(count, EVENT_DTYPE)
    events['x'] = rng.integers(0, 320, count)
    events['y'] = rng.integers(0, 240, count)
    events['t'] = np.sort(rng.integers(0, 200_000_000, count))
    case = corpus.Case(index=0, source='noise', width=320, height=240, seconds=0.2,
                       frequency_hz=40.0, amplitude_px=(2.0, 2.0), phase_rad=(0.0, 0.0),
                       harmonics=(0.0, 0.0), harmonic_phases=(0.0, 0.0), scene_motion='static',
                       contrast=0.25, seed=0)
    windows = corpus.window_variances(events, 320, 240, 20)
    # an oracle twice as sharp as the stream: noise never starts the filter, which passes the
    # stream through, so the row holds half
    simulated = corpus.SimulatedCase(case, events, None, windows, 2.0 * windows)
    row = accuracy.evaluate_case(simulated, load_params(default_config_path()))
    assert row['error'] == 'never compensated'
    assert row['variance_ratio'] == pytest.approx(0.5, rel=1e-12)
