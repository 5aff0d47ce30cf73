"""The codec pieces every encoding shares: counters, geometry and encodability checks, carrying
partial words across payloads, and the gate for sources of already decoded events."""

import dataclasses

import numpy as np
import pytest

from vibes_ros.core.codecs import DecoderStats, get_decoder, SUPPORTED_ENCODINGS
from vibes_ros.core.codecs.base import check_encodable, check_geometry, EventGate
from vibes_ros.core.codecs.evt2 import Evt2Decoder
from vibes_ros.core.codecs.evt3 import Evt3Decoder, Evt3Encoder
from vibes_ros.core.codecs.libcaer import LibcaerDecoder
from vibes_ros.core.events import make_events

WIDTH, HEIGHT = 640, 480


def evt2_bytes(*words):
    """Return little-endian EVT 2.0 bytes of (type, bits 27..0) words."""
    return np.array([(code << 28) | value for code, value in words], dtype='<u4').view(np.uint8)


def time_high(value):
    """Return an EVT_TIME_HIGH word: time bits 33..6 (Prophesee's EVT 2.0 format)."""
    return 0x8, value


def cd_on(time_low, x, y):
    """Return a CD_ON word: [27:22] time bits 5..0, [21:11] x, [10:0] y."""
    return 0x1, (time_low << 22) | (x << 11) | y


# TIME_HIGH 1 is 64 us: CD events 5 and 10 us later, at 69 and 74 us.
STREAM = evt2_bytes(time_high(1), cd_on(5, 3, 4), cd_on(10, 7, 8))
FIRST = make_events([3], [4], [1], [69_000])
SECOND = make_events([7], [8], [1], [74_000])


def libcaer_record(x, y, polarity, stamp_us):
    """Return one valid libcaer polarity event (libcaer's events/polarity.h layout)."""
    data = (x << 17) | (y << 2) | (polarity << 1) | 1
    return np.array([data, stamp_us], dtype='<u4').view(np.uint8)


def test_decoder_stats_start_at_zero():
    # Sources that count through a DecoderStats of their own (AEDAT files, dvs) start from it.
    assert dataclasses.asdict(DecoderStats()) == {
        'events': 0, 'triggers': 0, 'out_of_range': 0, 'skipped_before_time': 0,
        'unknown_words': 0, 'truncated_bytes': 0, 'backsteps': 0, 'wraps': 0, 'invalid': 0}


@pytest.mark.parametrize('encoding', SUPPORTED_ENCODINGS)
def test_a_fresh_or_reset_decoder_of_every_encoding_counts_nothing(encoding):
    decoder = get_decoder(encoding, WIDTH, HEIGHT)
    assert set(dataclasses.astuple(decoder.stats)) == {0}
    decoder.decode(bytes(range(7)))
    decoder.reset()
    assert set(dataclasses.astuple(decoder.stats)) == {0}


@pytest.mark.parametrize('limit', [1, 2048])
def test_geometry_takes_one_pixel_and_the_format_limit(limit):
    assert check_geometry(1, limit, limit, limit) == (1, limit)
    assert check_geometry(limit, 1, limit, limit) == (limit, 1)


@pytest.mark.parametrize('width, height, message', [
    (0, 1, r'sensor width must be an integer in 1\.\.2048, got 0'),
    (2049, 1, r'sensor width must be an integer in 1\.\.2048, got 2049'),
    (1, 0, r'sensor height must be an integer in 1\.\.2048, got 0'),
    (1, 2049, r'sensor height must be an integer in 1\.\.2048, got 2049')])
def test_geometry_refuses_zero_and_one_past_the_limit(width, height, message):
    with pytest.raises(ValueError, match=message):
        check_geometry(width, height, 2048, 2048)


def test_time_order_error_names_the_previous_event_time():
    events = make_events([1, 2, 3], [1, 1, 1], [1, 1, 1], [0, 50, 20])
    with pytest.raises(ValueError, match='event 2 at t=20 ns follows t=50 ns'):
        check_encodable(events, WIDTH, HEIGHT)


def test_evt3_vector_runs_keep_each_events_polarity():
    # Same time, same row, neighbouring columns: a vector run only while the polarity holds.
    events = make_events(np.arange(10, 18), [5] * 8, [1, 0, 1, 1, 0, 0, 1, 0], [1000] * 8)
    decoded = Evt3Decoder(WIDTH, HEIGHT).decode(Evt3Encoder(WIDTH, HEIGHT).encode(events))
    np.testing.assert_array_equal(decoded.events, events)


def test_a_word_split_over_two_payloads_is_carried_and_counted():
    decoder = Evt2Decoder(WIDTH, HEIGHT)
    assert decoder.decode(STREAM[:6]).events.size == 0
    # An empty payload in between leaves the carried half word as it is.
    assert decoder.decode(STREAM[:0]).events.size == 0
    assert decoder.stats.truncated_bytes == 2
    np.testing.assert_array_equal(decoder.decode(STREAM[6:]).events,
                                  np.concatenate((FIRST, SECOND)))
    assert decoder.stats.truncated_bytes == 2


def test_a_record_split_over_three_payloads_is_carried_and_counted():
    stream = np.concatenate((libcaer_record(1, 2, 1, 100), libcaer_record(3, 4, 0, 250)))
    decoder = LibcaerDecoder(WIDTH, HEIGHT)
    pieces = [stream[:3], stream[3:9], stream[9:]]
    outcomes = [decoder.decode_until(piece, 10**9) for piece in pieces]
    # Every byte handed over is taken: 3 carried, then 1, then none.
    assert [(reached, consumed) for _, reached, consumed in outcomes] == [
        (False, 3), (False, 6), (False, 7)]
    np.testing.assert_array_equal(np.concatenate([result.events for result, _, _ in outcomes]),
                                  make_events([1, 3], [2, 4], [1, 0], [100_000, 250_000]))
    assert decoder.stats.truncated_bytes == 3 + 1


def test_an_empty_payload_consumes_nothing():
    decoder = Evt2Decoder(WIDTH, HEIGHT)
    result, reached, consumed = decoder.decode_until(b'', 10**9)
    assert (result.events.size, reached, consumed) == (0, False, 0)
    decoder.decode(STREAM[:6])
    assert decoder.decode_until(b'', 10**9)[1:] == (False, 0)
    assert decoder.stats.truncated_bytes == 2


def test_decode_until_past_a_carried_half_word_consumes_what_followed_it():
    decoder = Evt2Decoder(WIDTH, HEIGHT)
    decoder.decode(STREAM[:6])
    # The carried 2 bytes and the payload's first 2 make the event at 69 us; 74 us is the limit.
    result, reached, consumed = decoder.decode_until(STREAM[6:], 74_000)
    np.testing.assert_array_equal(result.events, FIRST)
    assert (reached, consumed) == (True, 2)
    np.testing.assert_array_equal(decoder.decode(STREAM[6 + consumed:]).events, SECOND)
    assert decoder.stats.events == 2


def test_decode_until_stopping_on_the_carried_word_keeps_it_for_the_next_call():
    decoder = Evt2Decoder(WIDTH, HEIGHT)
    decoder.decode(STREAM[:6])
    result, reached, consumed = decoder.decode_until(STREAM[6:], 60_000)
    assert (result.events.size, reached, consumed) == (0, True, 0)
    np.testing.assert_array_equal(decoder.decode(STREAM[6 + consumed:]).events,
                                  np.concatenate((FIRST, SECOND)))


def test_decode_until_stopping_on_a_payloads_first_word_consumes_nothing():
    decoder = Evt2Decoder(WIDTH, HEIGHT)
    decoder.decode(STREAM[:8])
    result, reached, consumed = decoder.decode_until(STREAM[8:], 70_000)
    assert (result.events.size, reached, consumed) == (0, True, 0)


def test_an_event_at_time_zero_is_no_step_back():
    decoder = Evt2Decoder(WIDTH, HEIGHT)
    events = decoder.decode(evt2_bytes(time_high(0), cd_on(0, 0, 0))).events
    np.testing.assert_array_equal(events, make_events([0], [0], [1], [0]))
    assert decoder.stats.backsteps == 0


def test_gate_drops_events_on_and_past_the_sensor_edges():
    stats = DecoderStats()
    gate = EventGate(4, 3, stats)
    events = make_events([3, 4, 0, 4, 0], [2, 0, 3, 3, 0], [1, 0, 1, 0, 1], [1, 2, 3, 4, 5])
    np.testing.assert_array_equal(gate(events), events[[0, 4]])
    assert (stats.events, stats.out_of_range, stats.backsteps) == (2, 3, 0)


def test_gate_holds_back_steps_within_and_across_calls():
    stats = DecoderStats()
    gate = EventGate(WIDTH, HEIGHT, stats)
    first = gate(make_events([1, 2, 3, 4], [1] * 4, [1] * 4, [10, 30, 20, 40]))
    assert first['t'].tolist() == [10, 30, 30, 40]
    assert stats.backsteps == 1
    # The next call starts from the last delivered time, 40.
    second = gate(make_events([5, 6], [1] * 2, [1] * 2, [35, 50]))
    assert second['t'].tolist() == [40, 50]
    assert (stats.events, stats.backsteps) == (6, 2)


def test_gate_counts_a_call_whose_events_all_lie_outside():
    stats = DecoderStats()
    gate = EventGate(4, 3, stats)
    assert gate(make_events([4, 9], [0, 0], [1, 1], [5, 6])).size == 0
    assert gate(make_events([1], [1], [1], [7]))['t'].tolist() == [7]
    assert (stats.events, stats.out_of_range, stats.backsteps) == (1, 2, 0)


def test_gate_takes_a_single_event_first_call():
    stats = DecoderStats()
    gate = EventGate(WIDTH, HEIGHT, stats)
    assert gate(make_events([1], [1], [0], [90]))['t'].tolist() == [90]
    assert gate(make_events([2], [2], [0], [80]))['t'].tolist() == [90]
    assert stats.backsteps == 1
