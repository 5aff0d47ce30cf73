"""``vibes bench``: every benchmark reachable from the run of all, figures as a table or JSON."""

import dataclasses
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


def test_a_stagger_row_gives_the_papers_ratio_and_the_tracks_relative_depth():
    # two trackers per plane, the far plane at twice the near one's depth
    row = accuracy.run_depth(load_params(default_config_path()), 320, 240, 1.5, 2, 0.5, 201)
    assert 'error' not in row and row['tracks'] == 4, row
    assert row['true_ratio'] == pytest.approx(0.5)
    for name in ('depth_ratio', 'relative_depth_ratio'):
        assert row[name] == pytest.approx(0.5, abs=0.03), row
        assert row[f'{name}_error'] == pytest.approx(abs(row[name] - 0.5))


def test_a_step_case_told_of_the_step_blurs_the_stream_less_than_one_left_to_find_it():
    from vibes_ros.core.params import (
        CompensationParams, HasteParams, InitParams, SeedingParams, VibesParams)
    checked = VibesParams(
        haste=HasteParams(rotation_deg=0.0),
        seeding=SeedingParams(num_trackers=4, seed_events=30000, min_separation=30, border=16),
        init=InitParams(window_s=0.2, omega_min=40.0, min_samples=100, recheck_s=0.2,
                        background=False))
    params = dataclasses.replace(checked, compensation=CompensationParams(checked=False))
    case = corpus.Case(index=0, source='scene:checkerboard', width=160, height=120,
                       seconds=1.3, frequency_hz=40.0, amplitude_px=(2.0, 1.5),
                       phase_rad=(0.4, 1.3), harmonics=(0.0, 0.0), harmonic_phases=(0.0, 0.0),
                       scene_motion='static', contrast=0.25, seed=5, step=(0.6, 34.0))
    simulated = corpus.simulate_case(case)
    row = accuracy.evaluate_case(simulated, params)
    row['motor_hint'] = accuracy.evaluate_case(simulated, params, motor_hint=True)
    # left to find the step, the filter follows the ramp a while and blurs a window to 0.86
    # of the raw stream; told of it, it passes the ramp through
    assert row['motor_hint']['worst_to_raw_during_step'] > row['worst_to_raw_during_step'] + 0.05
    for result in (row, row['motor_hint']):
        assert result['settled_variance_ratio'] > 0.95
    judged = accuracy.judge([row])
    assert judged['hinted_worst_to_raw'][0] == [row['motor_hint']['worst_to_raw_during_step']]
    assert judged['step_worst_to_raw'][0] == [row['worst_to_raw_during_step']]
    assert judged['hinted_settled_ratio'][1] == judged['step_settled_ratio'][1] == 0
    # the checked output (the default) sends the blurred windows out as they came
    assert accuracy.evaluate_case(simulated, checked)['worst_to_raw_during_step'] >= 0.999


def test_accuracy_at_other_replay_delays_counts_failures_per_delay(tmp_path, capsys):
    # the same schedule gives the same counts; another one is run and counted beside it
    assert main(['bench', 'accuracy', '--cases', '1', '--steps', '0', '--no-depth', '--cache',
                 str(tmp_path), '--delays', '0,0.05', '--json']) == 0
    report = json.loads(capsys.readouterr().out)
    counts = {name: failures for name, (_, failures, _, _) in accuracy.judge(
        report['rows']).items()}
    assert report['failures_by_delay']['0'] == counts
    assert set(report['failures_by_delay']['0.05']) == set(counts)
    assert main(['bench', 'accuracy', '--delays', '0.1,-1']) == 2
    assert '--delays must be finite and >= 0' in capsys.readouterr().err
