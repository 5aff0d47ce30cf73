"""``vibes bench``: every benchmark reachable from the run of all, figures as a table or JSON."""

import json

import pytest

from vibes_ros.bench.figures import Figure
from vibes_ros.cli import bench
from vibes_ros.cli.main import main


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
