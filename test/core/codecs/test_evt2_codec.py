"""EVT 2.0 kernels against the pure-Python oracle, round trips, bad input and the real file."""

import numpy as np
import pytest

from naive.codecs import (
    assert_same_decoding, decode_with_oracle, NaiveEvt2Decoder, naive_evt2_encode)
from vibes_ros.core.codecs.evt2 import CLOCK_BITS, Evt2Decoder, Evt2Encoder
from vibes_ros.core.codecs.raw_file import RawFile
from vibes_ros.core.events import make_events

WIDTH, HEIGHT = 640, 480
CLOCK_US = 1 << 34
#: One step of the encoder's TIME_HIGH walk: half the 28-bit TIME_HIGH range.
WRAP_DISTANCE = 1 << 27
#: The encoder's largest TIME_HIGH step: one less, so a step across the wrap reads as one.
STRIDE = WRAP_DISTANCE - 1


def word_bytes(*items):
    """Return little-endian EVT 2.0 bytes for (code, value) pairs (value: bits 27..0)."""
    return np.array([(code << 28) | value for code, value in items], dtype='<u4').view(np.uint8)


def cd(polarity, low, x, y):
    """Return the (code, value) of a CD word."""
    return polarity, (low << 22) | (x << 11) | y


def random_events(rng, count, duration_us, width=WIDTH, height=HEIGHT):
    """Return time-ordered random events over ``duration_us`` microseconds."""
    t = np.sort(rng.integers(0, duration_us, count)) * 1000
    return make_events(rng.integers(0, width, count), rng.integers(0, height, count),
                       rng.integers(0, 2, count), t)


def random_words(rng, count):
    """Return random words of every type, biased towards CD and time words."""
    codes = rng.choice(np.arange(16), size=count,
                       p=np.array([6, 6, 1, 1, 1, 1, 1, 1, 4, 1, 2, 1, 1, 1, 1, 1]) / 30)
    values = rng.integers(0, 1 << 28, count)
    # Keep x and y mostly inside the sensor so most CD words are events.
    values = np.where(rng.random(count) < 0.8, values & ~((0x7FF << 11) | 0x7FF)
                      | (rng.integers(0, 700, count) << 11) | rng.integers(0, 500, count),
                      values)
    return word_bytes(*zip(codes.tolist(), values.tolist()))


def decode_both(pieces, limit=None):
    """Decode ``pieces`` in order with the kernel and the oracle; return both outcomes."""
    return decode_with_oracle(Evt2Decoder(WIDTH, HEIGHT), NaiveEvt2Decoder(WIDTH, HEIGHT),
                              pieces, limit)


def test_fixed_stream_of_every_word_type():
    data = word_bytes(
        cd(1, 3, 5, 6),                          # before any time: skipped
        (0x8, 10), cd(1, 3, 5, 6), cd(0, 4, 639, 479),
        (0xA, (7 << 22) | (3 << 8) | 1),        # trigger on channel 3, rising
        (0xE, 1), (0xF, 2), (0x2, 0), (0xC, 0),  # OTHERS, CONTINUED, two unknown
        cd(1, 5, 640, 1), cd(0, 5, 1, 480))     # outside the sensor
    decoder = Evt2Decoder(WIDTH, HEIGHT)
    result = decoder.decode(data)
    expected = make_events([5, 639], [6, 479], [1, 0], [(640 + 3) * 1000, (640 + 4) * 1000])
    np.testing.assert_array_equal(result.events, expected)
    assert result.triggers.tolist() == [((640 + 7) * 1000, 3, 1)]
    stats = decoder.stats
    assert (stats.skipped_before_time, stats.unknown_words, stats.out_of_range) == (1, 2, 2)
    assert_same_decoding(*decode_both([data]))


def test_clock_wrap_and_a_back_step_held_monotonic():
    top = (1 << 28) - 1
    data = word_bytes((0x8, top), cd(1, 60, 1, 1), cd(1, 50, 2, 1),   # 10 us back: held
                      (0x8, 2), cd(0, 0, 3, 1))                        # far below: a wrap
    decoder = Evt2Decoder(WIDTH, HEIGHT)
    t = decoder.decode(data).events['t']
    assert t.tolist() == [(top * 64 + 60) * 1000] * 2 + [(CLOCK_US + 128) * 1000]
    assert (decoder.stats.wraps, decoder.stats.backsteps) == (1, 1)
    assert_same_decoding(*decode_both([data]))


def test_random_words_match_the_oracle_whole_split_and_at_limits():
    rng = np.random.default_rng(21)
    for _ in range(12):
        data = random_words(rng, int(rng.integers(1, 2000)))
        cuts = np.sort(rng.integers(0, data.size, 5))
        pieces = np.split(data, cuts)
        assert_same_decoding(*decode_both([data]))
        assert_same_decoding(*decode_both(pieces))
        limit = int(rng.integers(0, 1 << 40)) * 1000
        assert_same_decoding(*decode_both(pieces, limit=limit))


@pytest.mark.parametrize('data', [b'', b'\x01', b'\x01\x02\x03', bytes(4), bytes(7)])
def test_degenerate_payloads_match_the_oracle(data):
    assert_same_decoding(*decode_both([data, data]))


def test_partial_word_is_carried_to_the_next_packet():
    data = word_bytes((0x8, 1), cd(1, 2, 3, 4)).tobytes()
    decoder = Evt2Decoder(WIDTH, HEIGHT)
    assert decoder.decode(data[:6]).events.size == 0
    events = decoder.decode(data[6:]).events
    assert events.tolist() == [(3, 4, 1, 66_000)]
    assert decoder.stats.truncated_bytes == 2


def test_decode_until_stops_before_the_limit_and_resumes():
    events = random_events(np.random.default_rng(3), 500, 10_000)
    data = Evt2Encoder(WIDTH, HEIGHT).encode(events)
    decoder = Evt2Decoder(WIDTH, HEIGHT)
    limit = int(events['t'][250])
    first, reached, consumed = decoder.decode_until(data, limit)
    assert reached and np.all(first.events['t'] < limit)
    rest = decoder.decode(data[consumed:])
    np.testing.assert_array_equal(np.concatenate((first.events, rest.events)), events)


def test_round_trip_in_packets_and_the_encoder_matches_the_oracle():
    rng = np.random.default_rng(5)
    events = random_events(rng, 5000, 3 * CLOCK_US)  # spans two wraps of the 34-bit clock
    np.testing.assert_array_equal(Evt2Encoder(WIDTH, HEIGHT).encode(events),
                                  naive_evt2_encode(events))
    encoder, decoder = Evt2Encoder(WIDTH, HEIGHT), Evt2Decoder(WIDTH, HEIGHT)
    decoded = [decoder.decode(encoder.encode(part)).events
               for part in np.array_split(events, 7)]
    np.testing.assert_array_equal(np.concatenate(decoded), events)
    assert decoder.stats.wraps == 2


def test_clock_is_34_bits_as_published():
    # docs.prophesee.ai "EVT 2.0 Format", Event Time Encoding: timestamps are encoded with 34
    # bits (6 in the event word, 28 in EVT_TIME_HIGH), rolling over after 2^34 us.
    assert CLOCK_BITS == 34
    assert 1 << CLOCK_BITS == CLOCK_US


def test_a_time_high_exactly_half_the_range_below_is_a_back_step_not_a_wrap():
    # The module's rule: only a TIME_HIGH *more* than 2^27 below the last one is a wrap.
    jitter = word_bytes((0x8, WRAP_DISTANCE + 5), cd(1, 0, 1, 1), (0x8, 5), cd(1, 0, 2, 1))
    decoder = Evt2Decoder(WIDTH, HEIGHT)
    t = decoder.decode(jitter).events['t']
    assert t.tolist() == [(WRAP_DISTANCE + 5) * 64 * 1000] * 2
    assert (decoder.stats.wraps, decoder.stats.backsteps) == (0, 1)
    wrap = word_bytes((0x8, WRAP_DISTANCE + 6), cd(1, 0, 1, 1), (0x8, 5), cd(1, 0, 2, 1))
    decoder = Evt2Decoder(WIDTH, HEIGHT)
    t = decoder.decode(wrap).events['t']
    assert t.tolist() == [(WRAP_DISTANCE + 6) * 64 * 1000, ((1 << 28) + 5) * 64 * 1000]
    assert (decoder.stats.wraps, decoder.stats.backsteps) == (1, 0)


def test_decoded_arrays_keep_no_more_slots_than_the_payload_has_words():
    # Mostly triggers, then mostly CD events: neither output may hold a buffer beyond the words.
    for data in (word_bytes((0x8, 1), cd(1, 2, 3, 4), *[(0xA, (k << 22) | 1) for k in range(50)]),
                 word_bytes((0x8, 1), (0xA, 0), *[cd(0, k, k, 1) for k in range(50)])):
        result = Evt2Decoder(WIDTH, HEIGHT).decode(data)
        for decoded in result:
            assert decoded.base.size <= data.size // 4


@pytest.mark.parametrize('x, y, p, t_us, words', [
    (3, 4, 1, 100, [0x80000001, (1 << 28) | (36 << 22) | (3 << 11) | 4]),
    (0, 0, 0, 0, [0x80000000, 0]),
    (639, 479, 0, 64 * 5 + 63, [0x80000005, (63 << 22) | (639 << 11) | 479])])
def test_a_new_stream_opens_with_its_time_high_word(x, y, p, t_us, words):
    # Hand-computed words: TIME_HIGH (0x8) carries t >> 6, the CD word t & 63, x and y.
    data = Evt2Encoder(WIDTH, HEIGHT).encode(make_events([x], [y], [p], [t_us * 1000]))
    assert data.view('<u4').tolist() == words


def test_reset_starts_a_new_stream_at_any_time():
    events = make_events([3, 4], [4, 5], [1, 0], [100_000, 130_000])
    encoder = Evt2Encoder(WIDTH, HEIGHT)
    first = encoder.encode(events)
    encoder.reset()
    np.testing.assert_array_equal(encoder.encode(events), first)
    encoder.reset()
    assert encoder.encode(make_events([1], [1], [1], [0])).view('<u4').tolist()[0] == 0x80000000


def test_empty_encode_gives_no_bytes_and_leaves_the_stream_as_it_was():
    encoder = Evt2Encoder(WIDTH, HEIGHT)
    assert encoder.encode(make_events([], [], [], [])).size == 0
    events = make_events([3], [4], [1], [100_000])
    first = encoder.encode(events)
    assert encoder.encode(make_events([], [], [], [])).size == 0
    np.testing.assert_array_equal(first, Evt2Encoder(WIDTH, HEIGHT).encode(events))


def test_a_call_may_continue_in_the_microsecond_the_last_one_ended():
    encoder = Evt2Encoder(WIDTH, HEIGHT)
    data = np.concatenate((encoder.encode(make_events([1], [2], [1], [5_000_400])),
                           encoder.encode(make_events([3], [4], [0], [5_000_900]))))
    events = Evt2Decoder(WIDTH, HEIGHT).decode(data).events
    assert events.tolist() == [(1, 2, 1, 5_000_000), (3, 4, 0, 5_000_000)]


def test_encoding_in_pieces_gives_the_bytes_of_encoding_whole():
    rng = np.random.default_rng(8)
    events = random_events(rng, 3000, 3 * CLOCK_US)
    whole = Evt2Encoder(WIDTH, HEIGHT).encode(events)
    encoder = Evt2Encoder(WIDTH, HEIGHT)
    cuts = np.sort(rng.integers(0, events.size, 20))
    pieces = [encoder.encode(part) for part in np.split(events, cuts)]
    np.testing.assert_array_equal(np.concatenate(pieces), whole)


def test_long_gaps_walk_the_time_high_words_like_the_oracle():
    # The first event walks up from 0; then gaps of exactly one stride, of one stride and a
    # bit, and of several strides; each in one call and spread over calls.
    highs = np.cumsum([STRIDE + 2, STRIDE, STRIDE + 1, 2 * STRIDE, 3 * STRIDE + 7, 1, 0])
    t = (highs * 64 + np.arange(highs.size)) * 1000
    events = make_events(np.arange(t.size), np.full(t.size, 2), np.arange(t.size) % 2, t)
    np.testing.assert_array_equal(Evt2Encoder(WIDTH, HEIGHT).encode(events),
                                  naive_evt2_encode(events))
    encoder = Evt2Encoder(WIDTH, HEIGHT)
    pieces = np.concatenate([encoder.encode(events[i:i + 1]) for i in range(events.size)])
    np.testing.assert_array_equal(pieces, naive_evt2_encode(events))


def test_encoded_bytes_keep_at_most_two_words_per_event_of_buffer():
    # Without gaps beyond a stride an event needs a TIME_HIGH and a CD word at most; the
    # buffer behind the returned bytes may add one spare word, no more.
    rng = np.random.default_rng(9)
    encoder = Evt2Encoder(WIDTH, HEIGHT)
    # Ten seconds, then two calls from 5000 s on: later walks start from the last TIME_HIGH.
    for start_us in (0, 5_000_000_000, 5_010_000_000):
        events = random_events(rng, 1000, 10_000_000)
        events['t'] += start_us * 1000
        data = encoder.encode(events)
        assert data.base.nbytes <= 4 * (2 * events.size + 1)


@pytest.mark.parametrize('x, y, p, t, match', [
    (640, 0, 0, 0, 'outside'), (0, 480, 0, 0, 'outside'), (0, 0, 2, 0, 'polarity'),
    (0, 0, 0, -1, '>= 0')])
def test_encoder_rejects_bad_events(x, y, p, t, match):
    with pytest.raises(ValueError, match=match):
        Evt2Encoder(WIDTH, HEIGHT).encode(make_events([x], [y], [p], [t]))


def test_encoder_rejects_time_going_back_across_calls():
    encoder = Evt2Encoder(WIDTH, HEIGHT)
    encoder.encode(make_events([1], [1], [1], [5_000_000]))
    with pytest.raises(ValueError, match='continue the stream'):
        encoder.encode(make_events([1], [1], [1], [1_000_000]))


@pytest.mark.parametrize('width, height', [(0, 480), (640, 4096)])
def test_bad_geometry_is_a_clear_error(width, height):
    with pytest.raises(ValueError, match='must be an integer'):
        Evt2Decoder(width, height)


# ../shared/data/README.md: evt2_gen3_grass/evt2.raw, checked by two independent decoders.
GRASS_EVENTS = 521_252
GRASS_ON = 185_861
GRASS_SUM_T_US = 476_298_094_656_969
GRASS_SUM_X = 128_979_953
GRASS_SUM_Y = 216_346_680
GRASS_T_US = (913_716_224, 913_812_095)


def test_real_gen3_file_decodes_to_the_readme_checksums_and_the_oracle(shared_data):
    raw = RawFile(shared_data / 'evt2_gen3_grass' / 'evt2.raw')
    assert (raw.encoding, raw.width, raw.height) == ('evt2', 640, 480)
    events = np.concatenate([result.events for result in raw.iter_chunks(1 << 16)])
    assert (events.size, int(np.count_nonzero(events['p'] == 1))) == (GRASS_EVENTS, GRASS_ON)
    assert int(events['t'].sum()) == GRASS_SUM_T_US * 1000
    assert int(events['x'].astype(np.int64).sum()) == GRASS_SUM_X
    assert int(events['y'].astype(np.int64).sum()) == GRASS_SUM_Y
    assert (events['t'][0] // 1000, events['t'][-1] // 1000) == GRASS_T_US
    payload = raw.path.read_bytes()[raw.data_offset:raw.data_offset + 200_000]
    naive_events = NaiveEvt2Decoder(640, 480).decode(payload)[0]
    np.testing.assert_array_equal(naive_events, events[:naive_events.size])


@pytest.mark.parametrize('t_us', [(1 << 28) * 64 + 5 * 64, (1 << 34) + 100, 3 * (1 << 33) + 7,
                                  (1 << 27) * 64 * 3])
def test_a_gap_of_many_clock_wraps_decodes_to_its_time(t_us):
    # TIME_HIGH steps of 2^27 across the 28-bit wrap read as back steps: the walk steps less
    events = make_events([1, 2], [1, 1], [1, 0], [0, t_us * 1000])
    payload = Evt2Encoder(WIDTH, HEIGHT).encode(events)
    np.testing.assert_array_equal(Evt2Decoder(WIDTH, HEIGHT).decode(payload).events, events)
