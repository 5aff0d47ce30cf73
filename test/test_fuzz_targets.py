"""Every fuzz target of vibes_ros.fuzz for a bounded number of drawn inputs (a few seconds each).

The inputs are derandomized (test/conftest.py loads that profile), so a run is repeatable;
``vibes fuzz`` runs the same targets with fresh seeds for longer.
"""

from hypothesis import given, settings
import pytest

from vibes_ros import fuzz
from vibes_ros.core.codecs import SUPPORTED_ENCODINGS
from vibes_ros.core.events import make_events


def test_every_registered_decoder_is_a_target():
    assert set(SUPPORTED_ENCODINGS) <= set(fuzz.TARGETS)


@pytest.mark.parametrize('name', sorted(fuzz.TARGETS))
def test_target_holds_its_properties_on_drawn_inputs(name):
    target = fuzz.TARGETS[name]

    @settings(max_examples=target.examples)
    @given(target.strategy())
    def check(case):
        target.check(case)

    check()


def test_mutations_flip_insert_delete_repeat_and_truncate():
    data = bytes(range(8))
    assert fuzz.mutated(data, [('flip', 0.0, 3)]) == b'\x08' + data[1:]
    assert fuzz.mutated(data, [('byte', 0.5, 0x1FF)]) == data[:4] + b'\xff' + data[5:]
    assert fuzz.mutated(data, [('insert', 0.25, 0xAABBCCDD)], 2) == (data[:2] + b'\xdd\xcc'
                                                                     + data[2:])
    assert fuzz.mutated(data, [('delete', 0.0, 2)]) == data[3:]
    assert fuzz.mutated(data, [('repeat', 0.75, 1)]) == data[:6] + data[6:8] + data[6:]
    assert fuzz.mutated(data, [('truncate', 0.5, 0)]) == data[:4]
    assert fuzz.mutated(b'', [('flip', 0.0, 1), ('insert', 0.0, 7)], 1) == b'\x07'


def test_a_decoder_that_drops_an_event_silently_fails_the_accounting():
    events = fuzz.random_events(3, 40, 64, 48, 5000)
    from vibes_ros.core.codecs import get_decoder, get_encoder
    payload = get_encoder('evt2', 64, 48).encode(events).tobytes()
    case = fuzz.DecoderCase('evt2', 64, 48, payload, 0, (), (), events)
    decoder = get_decoder('evt2', 64, 48)
    result = decoder.decode(payload)
    fuzz.check_accounting(case, result, decoder.stats)
    lossy = result._replace(events=result.events[1:])
    stats = decoder.stats
    stats.events -= 1
    with pytest.raises(fuzz.PropertyFailure, match='40 CD and 0 trigger words'):
        fuzz.check_accounting(case, lossy, stats)


def test_events_outside_the_sensor_or_back_in_time_fail_the_validity_check():
    events = make_events([0, 63, 5], [1, 2, 47], [1, 0, 1], [10, 20, 20])
    fuzz.check_events_valid(events, 64, 48, 'ok', floor_ns=0)
    with pytest.raises(fuzz.PropertyFailure, match='x=63 / y=47 outside the 63x48 sensor'):
        fuzz.check_events_valid(events, 63, 48, 'x')
    with pytest.raises(fuzz.PropertyFailure, match='polarity other than 0 or 1'):
        fuzz.check_events_valid(make_events([0], [0], [2], [0]), 64, 48, 'p')
    with pytest.raises(fuzz.PropertyFailure, match='times step back'):
        fuzz.check_events_valid(events[::-1], 64, 48, 'order')
    with pytest.raises(fuzz.PropertyFailure, match='before the time base'):
        fuzz.check_events_valid(events, 64, 48, 'floor', floor_ns=11)


def test_a_short_campaign_counts_its_inputs_and_records_a_failure():
    target = fuzz.Target('broken', 'fails on odd numbers', lambda: fuzz.st.integers(0, 10),
                         lambda value: fuzz.require(value % 2 == 0, 'odd'))
    report = fuzz.run_target(target, 0.5, rng=fuzz.random.Random(1))
    assert report.inputs > 1 and report.runs >= 1
    (key, entry), = report.failures.items()
    assert key == 'PropertyFailure: odd' and entry['count'] == report.runs
    assert 'case=1' in entry['example']
