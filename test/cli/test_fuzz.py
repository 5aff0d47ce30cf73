"""``vibes fuzz``: a short campaign's report, target selection and its errors."""

import json
import re
import subprocess
import sys

import pytest

import vibes_ros
from vibes_ros.cli.main import main


def test_a_short_campaign_reports_the_inputs_of_each_target_as_json(capsys):
    status = main(['fuzz', '--minutes', '0.05', '--target', 'mono', 'dvs', '--seed', '3',
                   '--json'])
    captured = capsys.readouterr()
    reports = json.loads(captured.out)
    assert status == 0 and set(reports) == {'mono', 'dvs'}
    for report in reports.values():
        assert report['inputs'] > 0 and report['runs'] >= 1 and report['failures'] == {}
        assert report['seconds'] >= 1.5  # its share of the 3 s
    assert '[fuzz] mono: ' in captured.err and '[fuzz] dvs: ' in captured.err


def test_the_table_names_every_target_and_says_nothing_failed(capsys):
    assert main(['fuzz', '--minutes', '0.01', '--target', 'pointcloud']) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].split() == ['target', 'inputs', 'runs', 'slowest', 's',
                                           'failures']
    assert out.splitlines()[1].startswith('pointcloud') and out.splitlines()[1].endswith('none')
    assert 'nothing failed' in out


@pytest.mark.parametrize('args, match', [
    (['--target', 'evt9'], "unknown targets \\['evt9'\\]; choose from evt3, evt2"),
    (['--minutes', '0'], '--minutes must be > 0'),
    (['--input-timeout', '0'], '--input-timeout must be > 0'),
])
def test_bad_arguments_are_clear_errors(capsys, args, match):
    assert main(['fuzz', *args]) == 2
    assert re.search(match, capsys.readouterr().err)


def test_without_hypothesis_the_command_says_how_to_install_it(
        capsys, monkeypatch, hide_package):
    hide_package('hypothesis')
    # Import the fuzz module afresh, as in a process where hypothesis is not installed.
    monkeypatch.delitem(sys.modules, 'vibes_ros.fuzz', raising=False)
    monkeypatch.delattr(vibes_ros, 'fuzz', raising=False)
    assert main(['fuzz', '--minutes', '0.01']) == 2
    assert 'vibes fuzz needs hypothesis: pip install hypothesis==6.170.15' in \
        capsys.readouterr().err


HANGING_CAMPAIGN = """
import sys
from hypothesis import strategies as st
from vibes_ros import fuzz

def check(case):
    while case >= 5:   # a hang that keeps the interpreter busy
        pass

target = fuzz.Target('spin', 'hangs on 5 and above', lambda: st.integers(5, 9), check)
fuzz.run_target(target, 60.0, watchdog=fuzz.HangWatchdog(0.5))
print('the campaign ended', file=sys.stderr)
"""


def test_an_input_that_hangs_ends_the_campaign_naming_the_input_and_its_stack():
    done = subprocess.run([sys.executable, '-c', HANGING_CAMPAIGN], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 3, done.stderr
    assert re.search(r'\[fuzz\] spin: an input ran past 0.5 s \(a hang\): [5-9]\n',
                     done.stderr), done.stderr
    # every thread's stack, the hung one inside the check
    assert 'in check' in done.stderr and 'the campaign ended' not in done.stderr


def test_atheris_drives_a_target_and_counts_its_inputs(capsys):
    pytest.importorskip('atheris', reason='atheris installs on x86-64 only (requirements.txt)')
    status = main(['fuzz', '--engine', 'atheris', '--minutes', '0.05', '--target', 'pointcloud',
                   '--json'])
    captured = capsys.readouterr()
    report = json.loads(captured.out)['pointcloud']
    assert status == 0 and report['runs'] == 1 and report['failures'] == {}
    assert report['inputs'] > 100
    assert '[fuzz] pointcloud: atheris for 3 s' in captured.err


ATHERIS_CHILD = """
import sys
from hypothesis import strategies as st
from vibes_ros import fuzz

def check(case):
    if case[:2] == b'ok' and len(case) > 3:
        raise fuzz.PropertyFailure(f'a long ok: {case!r}')
    while case[:2] == b'no' and len(case) > 3:   # a hang that keeps the interpreter busy
        pass

wanted = sys.argv[1]
target = fuzz.Target('bytes', 'fails on long ok, hangs on long no',
                     lambda: st.binary().map(lambda b: wanted.encode() + b), check)
fuzz.atheris_child(target, 30.0, 1.0, sys.argv[2])
"""


def test_an_atheris_child_past_its_time_limit_is_a_reported_failure():
    pytest.importorskip('atheris', reason='atheris installs on x86-64 only (requirements.txt)')
    from vibes_ros import fuzz
    report = fuzz.run_atheris_target('raw_file', 30.0, limit_s=0.5)
    assert list(report.failures) == ['the atheris child ran past 0.5 s (raw_file)']
    assert report.seconds < 30.0


@pytest.mark.parametrize('prefix, status', [('ok', 'failed'), ('no', 'hang')])
def test_atheris_reports_a_failing_or_hanging_input(tmp_path, prefix, status):
    pytest.importorskip('atheris', reason='atheris installs on x86-64 only (requirements.txt)')
    from vibes_ros import fuzz
    done = subprocess.run([sys.executable, '-c', ATHERIS_CHILD, prefix, str(tmp_path)],
                          capture_output=True, text=True, timeout=120)
    report = fuzz.atheris_report('bytes', done.returncode, done.stdout + done.stderr, 1.0)
    assert report.inputs >= 1 and len(report.failures) == 1, done.stderr[-2000:]
    (failure, entry), = report.failures.items()
    if status == 'failed':
        assert done.returncode == fuzz.ATHERIS_FAILED
        assert re.match(r"(vibes_ros\.fuzz\.)?PropertyFailure: a long ok: b'ok..", failure), \
            failure
        assert 'in check' in entry['example']
    else:
        assert done.returncode == fuzz.ATHERIS_HANG
        assert failure == 'hang: an input ran past its timeout (bytes)'
    # the input that failed is kept as libFuzzer's artifact
    assert len(list(tmp_path.iterdir())) == 1
