"""EVT 3.0 kernels against the pure-Python oracle, round trips, and bad input."""

import numpy as np
import pytest

from naive.codecs import (
    assert_same_decoding, decode_with_oracle, naive_first_unencodable, NaiveEvt3Decoder,
    naive_evt3_encode)
from vibes_ros.bench.decode import vibrating_scene_events
from vibes_ros.core.codecs import evt3, evt3_words as words
from vibes_ros.core.codecs.base import first_unencodable, new_stat_counters, packed_events
from vibes_ros.core.codecs.evt3 import Evt3Decoder, Evt3Encoder
from vibes_ros.core.events import empty_events, EVENT_DTYPE, make_events, TRIGGER_DTYPE

WIDTH, HEIGHT = 1280, 720
CLOCK_US = 1 << 24


def word_bytes(*items):
    """Return little-endian EVT 3.0 bytes for (code, value) pairs."""
    return np.array([(code << 12) | value for code, value in items], dtype='<u2').view(np.uint8)


def random_events(rng, count, duration_us, width=WIDTH, height=HEIGHT):
    """Return time-ordered random events over ``duration_us`` microseconds."""
    t = np.sort(rng.integers(0, duration_us, count)) * 1000
    return make_events(rng.integers(0, width, count), rng.integers(0, height, count),
                       rng.integers(0, 2, count), t)


def burst_events(rng, bursts, duration_us):
    """Return events in same-row, same-time runs of nearby columns, as a sensor reads them out."""
    rows = []
    for t in np.sort(rng.integers(0, duration_us, bursts)):
        y, p = rng.integers(0, HEIGHT), rng.integers(0, 2)
        start = rng.integers(0, WIDTH - 40)
        columns = start + np.flatnonzero(rng.random(40) < rng.uniform(0.05, 0.9))
        rows.extend((x, y, p, t * 1000) for x in columns)
    x, y, p, t = zip(*rows)
    return make_events(x, y, p, t)


def random_words(rng, count):
    """Return random words of every code, biased towards valid event streams."""
    codes = rng.choice(np.arange(16), size=count,
                       p=np.array([3, 1, 4, 2, 2, 2, 3, 1, 2, 1, 1, 1, 1, 1, 1, 1]) / 27)
    values = rng.integers(0, 4096, count)
    return word_bytes(*zip(codes.tolist(), values.tolist()))


def decode_both(pieces, width=WIDTH, height=HEIGHT, limit=None):
    """Decode ``pieces`` in order with the kernel and the oracle; return both outcomes."""
    return decode_with_oracle(Evt3Decoder(width, height), NaiveEvt3Decoder(width, height),
                              pieces, limit)


def test_fixed_stream_of_every_word_type():
    data = word_bytes(
        (words.ADDR_X, 5),                      # before any time: skipped
        (words.TIME_HIGH, 1), (words.TIME_LOW, 100),
        (words.ADDR_X, 7),                      # no row yet: skipped
        (words.ADDR_Y, 10), (words.ADDR_X, 7 | 1 << 11),
        (words.VECT_BASE_X, 20), (words.VECT_12, 0b100000000101), (words.VECT_8, 0b11),
        (words.EXT_TRIGGER, 3 << 8 | 1), (words.OTHERS, 0), (words.CONTINUED_4, 1),
        (words.CONTINUED_12, 2), (0x1, 0), (0x9, 0), (0xB, 0), (0xC, 0), (0xD, 0),
        (words.ADDR_X, 2000), (words.ADDR_Y, 900), (words.ADDR_X, 3))
    decoder = Evt3Decoder(WIDTH, HEIGHT)
    result = decoder.decode(data)
    t = ((1 << 12) | 100) * 1000
    expected = make_events([7, 20, 22, 31, 32, 33], 10, [1, 0, 0, 0, 0, 0], t)
    np.testing.assert_array_equal(result.events, expected)
    assert result.triggers.tolist() == [(t, 3, 1)]
    stats = decoder.stats
    assert (stats.skipped_before_time, stats.unknown_words, stats.out_of_range) == (2, 5, 2)
    assert_same_decoding(*decode_both([data]))


def test_24_bit_wrap_and_jitter_in_time_high():
    data = word_bytes(
        (words.TIME_HIGH, 4095), (words.TIME_LOW, 10), (words.ADDR_Y, 1), (words.ADDR_X, 1),
        (words.TIME_HIGH, 4090), (words.ADDR_X, 2),   # 5 below: jitter, held at last time
        (words.TIME_HIGH, 2), (words.TIME_LOW, 0), (words.ADDR_X, 3))  # far below: a wrap
    decoder = Evt3Decoder(WIDTH, HEIGHT)
    t = decoder.decode(data).events['t']
    assert t.tolist() == [(4095 << 12 | 10) * 1000] * 2 + [(CLOCK_US + (2 << 12)) * 1000]
    assert (decoder.stats.wraps, decoder.stats.backsteps) == (1, 1)
    assert_same_decoding(*decode_both([data]))


def test_time_low_back_step_is_held_monotonic():
    data = word_bytes((words.TIME_HIGH, 3), (words.TIME_LOW, 811), (words.ADDR_Y, 4),
                      (words.ADDR_X, 1), (words.TIME_LOW, 800), (words.ADDR_X, 2),
                      (words.TIME_LOW, 812), (words.ADDR_X, 3))
    decoder = Evt3Decoder(WIDTH, HEIGHT)
    t = decoder.decode(data).events['t'] // 1000 - (3 << 12)
    assert t.tolist() == [811, 811, 812]
    assert decoder.stats.backsteps == 1
    assert_same_decoding(*decode_both([data]))


def test_random_words_match_the_oracle_whole_and_split():
    rng = np.random.default_rng(11)
    for trial in range(20):
        data = random_words(rng, int(rng.integers(1, 3000)))
        cuts = np.sort(rng.integers(0, data.size + 1, int(rng.integers(0, 12))))
        assert_same_decoding(*decode_both(np.split(data, cuts)))


def test_random_words_decode_until_matches_the_oracle():
    rng = np.random.default_rng(12)
    for trial in range(20):
        data = random_words(rng, 2000)
        limit = int(rng.integers(0, 1 << 24)) * 1000
        pieces = np.split(data, [int(rng.integers(0, data.size))])
        assert_same_decoding(*decode_both(pieces, limit=limit))


@pytest.mark.parametrize('data', [b'', b'\x01', word_bytes((words.TIME_HIGH, 7)),
                                  word_bytes((words.ADDR_X, 7)), bytes([0x12, 0x34, 0x56])])
def test_degenerate_payloads_match_the_oracle(data):
    assert_same_decoding(*decode_both([data, data]))


def test_odd_trailing_byte_is_carried_to_the_next_packet():
    events = random_events(np.random.default_rng(2), 300, 50_000)
    data = Evt3Encoder(WIDTH, HEIGHT).encode(events)
    decoder = Evt3Decoder(WIDTH, HEIGHT)
    first = decoder.decode(data[:101])
    assert decoder.stats.truncated_bytes == 1
    second = decoder.decode(data[101:])
    np.testing.assert_array_equal(np.concatenate([first.events, second.events]), events)


def test_decode_until_stops_before_the_limit_and_resumes():
    events = random_events(np.random.default_rng(3), 2000, 100_000)
    data = Evt3Encoder(WIDTH, HEIGHT).encode(events)
    limit = int(events['t'][1000])
    decoder = Evt3Decoder(WIDTH, HEIGHT)
    head, reached, consumed = decoder.decode_until(data, limit)
    assert reached and 0 < consumed < data.size
    np.testing.assert_array_equal(head.events, events[events['t'] < limit])
    tail = decoder.decode(data[consumed:])
    np.testing.assert_array_equal(np.concatenate([head.events, tail.events]), events)
    _, reached, consumed = Evt3Decoder(WIDTH, HEIGHT).decode_until(data, 1 << 62)
    assert (reached, consumed) == (False, data.size)


def test_decode_until_resumes_across_a_carried_odd_byte():
    events = random_events(np.random.default_rng(4), 500, 100_000)
    data = Evt3Encoder(WIDTH, HEIGHT).encode(events)
    decoder = Evt3Decoder(WIDTH, HEIGHT)
    first = decoder.decode(data[:51])
    rest = data[51:]
    head, reached, consumed = decoder.decode_until(rest, int(events['t'][250]))
    assert reached
    tail = decoder.decode(rest[consumed:])
    np.testing.assert_array_equal(
        np.concatenate([first.events, head.events, tail.events]), events)


def test_time_base_is_added_and_the_limit_is_in_stream_time():
    events = random_events(np.random.default_rng(5), 100, 10_000)
    data = Evt3Encoder(WIDTH, HEIGHT).encode(events)
    decoded = Evt3Decoder(WIDTH, HEIGHT).decode(data, time_base_ns=10**15).events
    np.testing.assert_array_equal(decoded['t'], events['t'] + 10**15)
    result, reached, _ = Evt3Decoder(WIDTH, HEIGHT).decode_until(data, 10**15, 10**15)
    assert reached and result.events.size == 0


def test_round_trip_random_streams_in_packets():
    rng = np.random.default_rng(6)
    for duration_us in (1_000, 3_000_000, 40 * CLOCK_US):
        events = random_events(rng, 5000, duration_us)
        encoder, decoder = Evt3Encoder(WIDTH, HEIGHT), Evt3Decoder(WIDTH, HEIGHT)
        bounds = np.sort(rng.integers(0, events.size, 30))
        decoded = [decoder.decode(encoder.encode(part)).events
                   for part in np.split(events, bounds)]
        np.testing.assert_array_equal(np.concatenate(decoded), events)
        assert decoder.stats.wraps == int(events['t'][-1]) // 1000 // CLOCK_US


def test_round_trip_survives_long_gaps_and_late_starts():
    t_us = np.array([5 * CLOCK_US + 17, 5 * CLOCK_US + 17, 90 * CLOCK_US + 3,
                     90 * CLOCK_US + CLOCK_US - 1, 300 * CLOCK_US])
    events = make_events([1, 2, 3, 4, 5], [0, 0, 1, 1, 2], [1, 0, 1, 0, 1], t_us * 1000)
    decoded = Evt3Decoder(WIDTH, HEIGHT).decode(Evt3Encoder(WIDTH, HEIGHT).encode(events))
    np.testing.assert_array_equal(decoded.events, events)


def test_vectors_are_written_for_runs_and_decode_back_exactly():
    rng = np.random.default_rng(8)
    events = burst_events(rng, 400, 2_000_000)
    data = Evt3Encoder(WIDTH, HEIGHT).encode(events)
    codes = np.bincount(data.view('<u2') >> 12, minlength=16)
    assert codes[words.VECT_BASE_X] > 0 and codes[words.VECT_12] > 0 and codes[words.VECT_8] > 0
    assert data.size // 2 < events.size
    decoder = Evt3Decoder(WIDTH, HEIGHT)
    np.testing.assert_array_equal(decoder.decode(data).events, events)
    naive_events = NaiveEvt3Decoder(WIDTH, HEIGHT).decode(data)[0]
    np.testing.assert_array_equal(naive_events, events)


def test_vibrating_scene_stream_matches_the_oracle_in_packets_and_at_a_limit():
    rng = np.random.default_rng(13)
    events = vibrating_scene_events(6000, rng)
    assert events.size == 6000 and np.all(np.diff(events['t']) >= 0)
    data = Evt3Encoder(WIDTH, HEIGHT).encode(events)
    codes = np.bincount(data.view('<u2') >> 12, minlength=16)
    # Many events share a microsecond: rows and vectors outnumber time words.
    assert codes[words.VECT_BASE_X] > 0 and codes[words.ADDR_Y] > 4 * codes[words.TIME_LOW]
    cuts = np.sort(rng.integers(0, data.size + 1, 9))
    assert_same_decoding(*decode_both(np.split(data, cuts)))
    # A smaller sensor drops (and counts) events; a limit stops mid-stream.
    assert_same_decoding(*decode_both(np.split(data, cuts), width=1000, height=600))
    limit = int(events['t'][events.size // 2]) + 5
    assert_same_decoding(*decode_both(np.split(data, cuts), limit=limit))


def test_two_close_events_stay_addr_x_words():
    events = make_events([10, 11], [3, 3], [1, 1], [5000, 5000])
    codes = Evt3Encoder(WIDTH, HEIGHT).encode(events).view('<u2') >> 12
    assert codes.tolist() == [words.TIME_HIGH, words.TIME_LOW, words.ADDR_Y, words.ADDR_X,
                              words.ADDR_X]


def test_a_run_whose_third_event_lies_two_windows_on_still_takes_vectors():
    # One event in the first window, one in the second, three in the third: five events in
    # four words, though the third event is 24 columns past the first.
    events = make_events([97, 120, 121, 122, 123], [3] * 5, [1] * 5, [5000] * 5)
    data = Evt3Encoder(WIDTH, HEIGHT).encode(events)
    assert (data.view('<u2') >> 12).tolist()[3:] == [words.VECT_BASE_X, words.VECT_12,
                                                     words.VECT_12, words.VECT_8]
    np.testing.assert_array_equal(data, naive_evt3_encode(events, None)[0])
    np.testing.assert_array_equal(Evt3Decoder(WIDTH, HEIGHT).decode(data).events, events)


def test_encoder_matches_the_oracle_across_calls():
    rng = np.random.default_rng(9)
    events = np.concatenate([burst_events(rng, 200, 30 * CLOCK_US),
                             random_events(rng, 500, 1000)])
    events = events[np.argsort(events['t'], kind='stable')]
    encoder, state = Evt3Encoder(WIDTH, HEIGHT), None
    for part in np.array_split(events, 7):
        expected, state = naive_evt3_encode(part, state)
        np.testing.assert_array_equal(encoder.encode(part), expected)


def test_encoder_writes_time_high_only_on_change():
    encoder = Evt3Encoder(WIDTH, HEIGHT)
    first = encoder.encode(make_events([1], [1], [1], [1_000_000]))
    second = encoder.encode(make_events([2], [1], [1], [1_001_000]))
    assert (first.view('<u2') >> 12).tolist() == [words.TIME_HIGH, words.TIME_LOW,
                                                  words.ADDR_Y, words.ADDR_X]
    assert (second.view('<u2') >> 12).tolist() == [words.TIME_LOW, words.ADDR_X]
    encoder.reset()
    assert encoder.encode(make_events([2], [1], [1], [1_001_000])).size == first.size


def test_encoder_empty_input_gives_no_bytes():
    assert Evt3Encoder(WIDTH, HEIGHT).encode(empty_events()).size == 0


@pytest.mark.parametrize('x, y, p, t, match', [
    (1280, 0, 0, 0, 'outside'), (0, 720, 0, 0, 'outside'), (0, 0, 2, 0, 'polarity'),
    (0, 0, 0, -1000, '>= 0')])
def test_encoder_rejects_bad_events(x, y, p, t, match):
    with pytest.raises(ValueError, match=match):
        Evt3Encoder(WIDTH, HEIGHT).encode(make_events([x], [y], [p], [t]))


def test_encoder_rejects_time_going_backwards_within_and_across_calls():
    encoder = Evt3Encoder(WIDTH, HEIGHT)
    with pytest.raises(ValueError, match='time order'):
        encoder.encode(make_events([1, 2], [1, 1], [1, 1], [5000, 4000]))
    with pytest.raises(ValueError, match='time order'):
        encoder.encode(make_events([1, 2, 3], [1, 2, 3], [1, 1, 1], [5000, 4000, 6000]))
    encoder.encode(make_events([1], [1], [1], [9000]))
    with pytest.raises(ValueError, match='time order'):
        encoder.encode(make_events([1], [1], [1], [8000]))


def edge_run(start_ns, count=20):
    """Return ``count`` events of one row and microsecond up to the sensor's right edge."""
    return make_events(np.arange(WIDTH - count, WIDTH), 7, 1, start_ns + np.arange(count))


@pytest.mark.parametrize('fault, match', [
    ('past_the_edge', 'outside'), ('past_the_edge_in_the_first_window', 'outside'),
    ('polarity', 'polarity'), ('backwards', 'time order'),
    ('far_ahead', 'time order'), ('before_the_stream', 'continue the stream')])
def test_a_bad_event_inside_a_vector_run_is_rejected_and_the_stream_goes_on(fault, match):
    encoder = Evt3Encoder(WIDTH, HEIGHT)
    prefix = make_events([1], [1], [1], [9000])
    expected, state = naive_evt3_encode(prefix)
    np.testing.assert_array_equal(encoder.encode(prefix), expected)
    count = 8 if fault == 'past_the_edge_in_the_first_window' else 20
    bad = edge_run(8000 if fault == 'before_the_stream' else 20_000, count)
    if fault.startswith('past_the_edge'):
        bad['x'][-1] = WIDTH
    elif fault == 'polarity':
        bad['p'][10] = 2
    elif fault == 'backwards':
        bad['t'][10] = bad['t'][9] - 1
    elif fault == 'far_ahead':
        bad['t'][10] = 10**15
    with pytest.raises(ValueError, match=match):
        encoder.encode(bad)
    # nothing of the rejected call is kept: the stream continues from the prefix
    good = edge_run(20_000, count)
    expected, _ = naive_evt3_encode(good, state)
    np.testing.assert_array_equal(encoder.encode(good), expected)
    assert (expected.view('<u2') >> 12).tolist().count(words.VECT_BASE_X) == 1


def test_three_events_over_two_vector_windows_stay_addr_x_words_with_their_times():
    # a vector would take as many words (VECT_BASE_X and two masks)
    events = make_events([10, 23, 24], 3, 1, [5000, 5001, 5002])
    expected, _ = naive_evt3_encode(events)
    np.testing.assert_array_equal(Evt3Encoder(WIDTH, HEIGHT).encode(events), expected)
    assert (expected.view('<u2') >> 12).tolist().count(words.ADDR_X) == 3


def test_encoder_rejects_arrays_without_event_fields():
    with pytest.raises(ValueError, match='lacks fields'):
        Evt3Encoder(WIDTH, HEIGHT).encode(np.zeros(3, dtype=np.int64))


@pytest.mark.parametrize('width, height', [(0, 720), (1280, 0), (4096, 720), (-1, 5),
                                           (12.5, 720), (None, 720)])
def test_bad_geometry_is_a_clear_error(width, height):
    for codec in (Evt3Decoder, Evt3Encoder):
        with pytest.raises(ValueError, match='sensor (width|height)'):
            codec(width, height)


def test_out_of_range_events_are_dropped_and_counted():
    events = make_events([0, 639, 640, 100], [0, 10, 10, 480], 1, [1000, 2000, 3000, 4000])
    data = Evt3Encoder(WIDTH, HEIGHT).encode(events)
    decoder = Evt3Decoder(640, 480)
    np.testing.assert_array_equal(decoder.decode(data).events, events[:2])
    assert decoder.stats.out_of_range == 2


def test_payload_types_are_accepted_or_rejected_clearly():
    data = Evt3Encoder(WIDTH, HEIGHT).encode(make_events([3], [4], [1], [1000]))
    read_only = data.copy()
    read_only.flags.writeable = False
    unaligned = np.frombuffer(b'\x00' + data.tobytes(), np.uint8)[1:]
    for payload in (data, data.tobytes(), bytearray(data.tobytes()), memoryview(data.tobytes()),
                    read_only, unaligned):
        assert Evt3Decoder(WIDTH, HEIGHT).decode(payload).events.size == 1
    with pytest.raises(TypeError, match='uint8'):
        Evt3Decoder(WIDTH, HEIGHT).decode(data.view('<u2'))
    with pytest.raises(TypeError, match='bytes-like'):
        Evt3Decoder(WIDTH, HEIGHT).decode([1, 2, 3])


def test_reset_forgets_state_and_counters():
    decoder = Evt3Decoder(WIDTH, HEIGHT)
    data = word_bytes((words.TIME_HIGH, 1), (words.TIME_LOW, 1), (words.ADDR_Y, 1), (0x1, 0))
    decoder.decode(np.append(data, np.uint8(7)))
    decoder.reset()
    assert decoder.stats.unknown_words == 0 and decoder.stats.truncated_bytes == 0
    assert decoder.decode(word_bytes((words.ADDR_X, 1))).events.size == 0
    assert decoder.stats.skipped_before_time == 1


def test_large_output_grows_beyond_the_first_estimate():
    full_rows = [(words.VECT_12, 0xFFF)] * 107
    data = word_bytes((words.TIME_HIGH, 0), (words.TIME_LOW, 1), (words.ADDR_Y, 2),
                      (words.VECT_BASE_X, 0), *full_rows)
    decoder = Evt3Decoder(WIDTH, HEIGHT)
    events = decoder.decode(data).events
    assert events['x'].tolist() == list(range(WIDTH))
    assert decoder.stats.out_of_range == 107 * 12 - WIDTH


def test_strided_payload_and_a_limit_beyond_int64_are_handled():
    events = random_events(np.random.default_rng(10), 50, 10_000)
    data = Evt3Encoder(WIDTH, HEIGHT).encode(events)
    strided = np.repeat(data, 2)[::2]
    result, reached, consumed = Evt3Decoder(WIDTH, HEIGHT).decode_until(strided, 1 << 70)
    assert (reached, consumed) == (False, data.size)
    np.testing.assert_array_equal(result.events, events)


@pytest.mark.parametrize('fault', ['none', 'x', 'y', 'p', 'negative', 'backwards'])
def test_the_encodable_check_matches_the_oracle_whatever_the_padding(fault):
    rng = np.random.default_rng(len(fault))
    events = np.empty(300, EVENT_DTYPE)
    events.view(np.uint8)[:] = rng.integers(0, 256, events.nbytes)   # padding is garbage
    events['x'], events['y'] = rng.integers(0, WIDTH, 300), rng.integers(0, HEIGHT, 300)
    events['p'] = rng.integers(0, 2, 300)
    events['t'] = np.sort(rng.integers(0, 10**9, 300))
    at = int(rng.integers(1, 300))
    if fault == 'x':
        events['x'][at] = WIDTH
    elif fault == 'y':
        events['y'][at] = HEIGHT + 5
    elif fault == 'p':
        events['p'][at] = -1
    elif fault == 'negative':
        events['t'][0] = -1
    elif fault == 'backwards':
        events['t'][at] = events['t'][at - 1] - 1
    expected = naive_first_unencodable(events, WIDTH, HEIGHT)
    assert first_unencodable(packed_events(events), WIDTH, HEIGHT) == expected
    assert (expected[0] < 0) == (fault == 'none')


@pytest.mark.parametrize('fault', ['x', 'y', 'p', 'negative', 'backwards', 'far_ahead'])
def test_the_encoder_refuses_the_event_the_oracle_names_and_keeps_its_stream(fault):
    # faults anywhere in a stream of vector runs: heads, run members, the last event
    rng = np.random.default_rng(7 + len(fault))
    prefix = burst_events(rng, 50, 2_000)
    events = burst_events(rng, 400, 50_000)
    events['t'] += 3_000_000
    encoder = Evt3Encoder(WIDTH, HEIGHT)
    expected_prefix, state = naive_evt3_encode(prefix)
    np.testing.assert_array_equal(encoder.encode(prefix), expected_prefix)
    for at in (1, *rng.integers(1, events.size - 1, 12).tolist(), events.size - 1):
        bad = events.copy()
        if fault == 'x':
            bad['x'][at] = WIDTH + int(rng.integers(0, 3))
        elif fault == 'y':
            bad['y'][at] = HEIGHT
        elif fault == 'p':
            bad['p'][at] = 2
        elif fault == 'negative':
            at = 0
            bad['t'][0] = -1
        elif fault == 'backwards':
            bad['t'][at] = bad['t'][at - 1] - 1
        else:
            # far ahead of the events after it (the last event may lie anywhere ahead)
            at = min(at, events.size - 2)
            bad['t'][at] = 10**15
        index, _ = naive_first_unencodable(bad, WIDTH, HEIGHT)
        assert index >= 0
        with pytest.raises(ValueError, match=f'event {index}[ :]|>= 0'):
            encoder.encode(bad)
    # every refused call left the stream where the prefix ended
    expected, _ = naive_evt3_encode(events, state)
    np.testing.assert_array_equal(encoder.encode(events), expected)


def test_the_encoder_ignores_what_the_padding_bytes_hold():
    events = vibrating_scene_events(20_000, np.random.default_rng(8))
    dirty = events.copy()
    dirty.view(np.uint8).reshape(-1, 16)[:, 5:8] = 0xA5
    expected, _ = naive_evt3_encode(events)
    np.testing.assert_array_equal(Evt3Encoder(WIDTH, HEIGHT).encode(dirty), expected)


def kernel_run(data, event_slots, trigger_slots, limit_ns=np.iinfo(np.int64).max):
    """Run the decoding kernel once over ``data`` into outputs of the given record counts.

    Return (events, triggers, next position, status).
    """
    state = Evt3Decoder(WIDTH, HEIGHT)._state.copy()
    out_events = np.empty(event_slots, EVENT_DTYPE)
    out_triggers = np.empty(trigger_slots, TRIGGER_DTYPE)
    return evt3._decode_evt3_kernel(data.view('<u2'), 0, state, new_stat_counters(), WIDTH,
                                    HEIGHT, 0, limit_ns, out_events.view(np.int64),
                                    out_triggers.view(np.int64), 0, 0)


HEADER = ((words.TIME_HIGH, 0), (words.TIME_LOW, 1), (words.ADDR_Y, 0))


def test_the_kernel_fills_its_output_to_the_vector_slack_and_then_stops():
    slack = words.VECT_12_WIDTH
    # 40 + 12 slots: a word starts while at most 40 events are out, so 41 single events fit
    singles = HEADER + tuple((words.ADDR_X, x) for x in range(42))
    data = word_bytes(*singles[:-1])
    assert kernel_run(data, 40 + slack, 1) == (41, 0, data.size // 2, evt3._DONE)
    assert kernel_run(word_bytes(*singles), 40 + slack, 1) == (
        41, 0, len(singles) - 1, evt3._EVENTS_FULL)
    # 36 + 12 slots: three full vectors, then a fourth still fits, a fifth does not
    vectors = HEADER + ((words.VECT_BASE_X, 0),) + ((words.VECT_12, 0xFFF),) * 5
    data = word_bytes(*vectors[:-1])
    assert kernel_run(data, 36 + slack, 1) == (48, 0, data.size // 2, evt3._DONE)
    assert kernel_run(word_bytes(*vectors), 36 + slack, 1) == (
        48, 0, len(vectors) - 1, evt3._EVENTS_FULL)
    # triggers fill their output exactly
    triggers = HEADER + ((words.EXT_TRIGGER, 1),) * 4
    data = word_bytes(*triggers[:-1])
    assert kernel_run(data, slack, 3) == (0, 3, data.size // 2, evt3._DONE)
    assert kernel_run(word_bytes(*triggers), slack, 3) == (
        0, 3, len(triggers) - 1, evt3._TRIGGERS_FULL)


def test_a_trigger_at_the_limit_waits_for_the_next_call():
    data = word_bytes(*HEADER, (words.EXT_TRIGGER, 2 << 8 | 1), (words.ADDR_X, 4))
    decoder = Evt3Decoder(WIDTH, HEIGHT)
    result, reached, consumed = decoder.decode_until(data, 1000)
    assert reached and result.triggers.size == 0 and consumed == 6
    rest = decoder.decode(data[consumed:])
    assert rest.triggers.tolist() == [(1000, 2, 1)] and rest.events['x'].tolist() == [4]
    assert_same_decoding(*decode_both([data], limit=1000))
    assert Evt3Decoder(WIDTH, HEIGHT).decode_until(data, 1001)[0].triggers.size == 1


def test_a_monitoring_run_at_the_end_of_the_data_stops_there():
    # the payload is a view whose memory goes on with more monitoring words
    memory = word_bytes(*HEADER, (words.OTHERS, 0), (words.CONTINUED_12, 1),
                        (words.CONTINUED_4, 2), (words.CONTINUED_12, 3))
    data = memory[:-4]
    assert kernel_run(data, 12, 1) == (0, 0, data.size // 2, evt3._DONE)


def test_an_empty_payload_keeps_a_carried_byte_once():
    data = word_bytes(*HEADER, (words.ADDR_X, 5), (words.ADDR_X, 6))
    decoder = Evt3Decoder(WIDTH, HEIGHT)
    decoder.decode(data[:7])
    assert decoder.decode(data[:0]).events.size == 0
    assert decoder.stats.truncated_bytes == 1
    assert decoder.decode(data[7:]).events['x'].tolist() == [5, 6]


@pytest.mark.parametrize('limit_ns, held_words', [(1000, 0), (2000, 1)])
def test_a_limit_at_the_first_words_after_a_carried_byte(limit_ns, held_words):
    # the payload's first word is the carried byte and the next one: an event at 1 us, or a
    # time word (2 us) before an event
    last = (words.ADDR_X, 5) if held_words == 0 else (words.TIME_LOW, 2)
    data = word_bytes(*HEADER, last, (words.ADDR_X, 6))
    decoder = Evt3Decoder(WIDTH, HEIGHT)
    decoder.decode(data[:7])
    result, reached, consumed = decoder.decode_until(data[7:], limit_ns)
    assert reached and result.events.size == 0
    assert consumed == max(2 * held_words - 1, 0)
    rest = decoder.decode(data[7 + consumed:])
    assert rest.events['x'].tolist() == ([5, 6] if held_words == 0 else [6])
    assert decoder.stats.truncated_bytes == 1
