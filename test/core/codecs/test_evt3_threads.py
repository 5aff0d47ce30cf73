"""Threaded EVT 3.0 decoding of large payloads against one pass and the pure-Python oracle."""

import numpy as np
import pytest

from naive.codecs import NaiveEvt3Decoder, naive_evt3_state_at
from vibes_ros.core.codecs import evt3
from vibes_ros.core.codecs import evt3_words as words
from vibes_ros.core.codecs.evt3 import Evt3Decoder, Evt3Encoder
from vibes_ros.core.events import make_events

WIDTH, HEIGHT = 1280, 720
FLAG_NAMES = {'seen_high': evt3._SEEN_HIGH, 'time_known': evt3._TIME_KNOWN,
              'row_known': evt3._ROW_KNOWN, 'base_known': evt3._BASE_KNOWN}


def random_word_array(rng, count, zero_share=0.0):
    """Return random words of every code, biased towards valid event streams.

    ``zero_share`` of the values are 0 (a time, row or column of 0 is the edge of every field).
    """
    codes = rng.choice(np.arange(16), size=count,
                       p=np.array([3, 1, 4, 2, 2, 2, 3, 1, 2, 1, 1, 1, 1, 1, 1, 1]) / 27)
    values = np.where(rng.random(count) < zero_share, 0, rng.integers(0, 4096, count))
    return ((codes << words.CODE_SHIFT) | values).astype('<u2')


def state_dict(state):
    """Return the part of a decoder state array that a backward scan can recover, as a dict."""
    clock, flags = int(state[evt3._CLOCK]), int(state[evt3._FLAGS])
    found = {'high': clock >> 12 & 0xFFF, 'low': clock & 0xFFF, 'row': int(state[evt3._ROW]),
             'base_x': int(state[evt3._BASE_X]), 'polarity': int(state[evt3._POLARITY])}
    found.update((name, bool(flags & bit)) for name, bit in FLAG_NAMES.items())
    return found


def random_state(rng):
    """Return a decoder state array with random fields, wraps and last delivered time."""
    state = np.zeros(evt3._STATE_SIZE, dtype=np.int64)
    state[evt3._CLOCK] = int(rng.integers(0, 5)) << 24 | int(rng.integers(0, 1 << 24))
    state[evt3._ROW] = rng.integers(0, 2048)
    state[evt3._BASE_X] = rng.integers(0, 2100)
    state[evt3._POLARITY] = rng.integers(0, 2)
    state[evt3._FLAGS] = rng.integers(0, 16)
    state[evt3._LAST_T] = rng.integers(-1, 1 << 40)
    state[evt3._CARRY] = -1
    return state


def decode_all(decoder, payloads, time_base_ns=5):
    """Decode ``payloads`` in order; return the joined events and triggers."""
    results = [decoder.decode(payload, time_base_ns) for payload in payloads]
    return (np.concatenate([r.events for r in results]),
            np.concatenate([r.triggers for r in results]))


def assert_threaded_matches_one_pass(payloads, threads, parallel_min_bytes, oracle=True):
    """Assert a threaded decoder equals one pass (events, counters, state) and the oracle."""
    one_pass = Evt3Decoder(WIDTH, HEIGHT, threads=1)
    threaded = Evt3Decoder(WIDTH, HEIGHT, threads=threads,
                           parallel_min_bytes=parallel_min_bytes)
    for payload in payloads:
        expected, got = one_pass.decode(payload, 5), threaded.decode(payload, 5)
        np.testing.assert_array_equal(got.events, expected.events)
        np.testing.assert_array_equal(got.triggers, expected.triggers)
        assert threaded.stats == one_pass.stats
        np.testing.assert_array_equal(threaded._state, one_pass._state)
    if oracle:
        naive = NaiveEvt3Decoder(WIDTH, HEIGHT)
        events, triggers = decode_all(Evt3Decoder(WIDTH, HEIGHT, threads=threads,
                                                  parallel_min_bytes=parallel_min_bytes),
                                      payloads)
        naive_results = [naive.decode(payload, time_base_ns=5) for payload in payloads]
        np.testing.assert_array_equal(events, np.concatenate([r[0] for r in naive_results]))
        np.testing.assert_array_equal(triggers, np.concatenate([r[1] for r in naive_results]))
        for name, value in naive.counts.items():
            assert getattr(threaded.stats, name) == value, name
    return threaded.stats


def test_state_scan_matches_the_oracle_and_one_pass():
    rng = np.random.default_rng(11)
    for trial in range(1200):
        # long streams, then short ones with many zero values (fields found at word 0, and
        # found values of 0, are where a scan's edges lie)
        long = trial < 400
        data = random_word_array(rng, int(rng.integers(0, 300 if long else 12)),
                                 0.0 if long else 0.4)
        start = int(rng.integers(0, data.size + 1))
        state = random_state(rng)
        scanned = state.copy()
        evt3._state_at_kernel(data, start, scanned)
        assert state_dict(scanned) == naive_evt3_state_at(data, start, state_dict(state))
        assert scanned[evt3._CLOCK] >> 24 == state[evt3._CLOCK] >> 24
        assert scanned[evt3._LAST_T] == state[evt3._LAST_T]
        decoder = Evt3Decoder(WIDTH, HEIGHT, threads=1)
        decoder._state[:] = state
        decoder.decode(data[:start].view(np.uint8))
        assert state_dict(decoder._state) == state_dict(scanned)


def test_state_scan_of_degenerate_streams():
    empty = np.zeros(0, dtype='<u2')
    state = np.array([7, 3, 5, 1, 0, -1, -1], dtype=np.int64)
    scanned = state.copy()
    evt3._state_at_kernel(empty, 0, scanned)
    np.testing.assert_array_equal(scanned, state)
    # A TIME_LOW before the only TIME_HIGH leaves the time unknown.
    data = np.array([0x6005, 0x8001, 0x3000 | 1 << 11 | 9, 0x4FFF, 0x5001], dtype='<u2')
    scanned = np.zeros(evt3._STATE_SIZE, dtype=np.int64)
    evt3._state_at_kernel(data, data.size, scanned)
    assert state_dict(scanned) == {'high': 1, 'low': 5, 'row': 0, 'base_x': 29, 'polarity': 1,
                                   'seen_high': True, 'time_known': False, 'row_known': False,
                                   'base_known': True}
    # the time is known from a TIME_HIGH at word 0 before the TIME_LOW, though the last
    # TIME_HIGH follows it; a base of 0 found late in the scan is the base
    for data in ([0x8001, 0x6005, 0x8002, 0x0003],
                 [0x3005, 0x4FFF, 0x8001, 0x6002, 0x0003, 0x3000, 0x4FFF]):
        data = np.array(data, dtype='<u2')
        scanned = np.zeros(evt3._STATE_SIZE, dtype=np.int64)
        evt3._state_at_kernel(data, data.size, scanned)
        assert state_dict(scanned) == naive_evt3_state_at(data, data.size, state_dict(
            np.zeros(evt3._STATE_SIZE, dtype=np.int64)))
    assert state_dict(scanned)['base_x'] == 12


def test_random_words_threaded_match_one_pass_and_the_oracle():
    rng = np.random.default_rng(12)
    for _ in range(60):
        payloads = [random_word_array(rng, int(rng.integers(0, 600))).view(np.uint8)
                    for _ in range(int(rng.integers(1, 4)))]
        # Odd payloads carry a byte, so later words straddle payloads.
        payloads = [p[:p.size - int(rng.integers(0, 2))] for p in payloads]
        assert_threaded_matches_one_pass(payloads, int(rng.integers(2, 9)),
                                         int(rng.integers(4, 200)))


@pytest.mark.parametrize('code', range(16))
def test_a_piece_boundary_on_every_word_type(code):
    rng = np.random.default_rng(code)
    for _ in range(20):
        data = random_word_array(rng, 400)
        middle = evt3._piece_bounds(data.size, 2)[1]
        data[middle] = code << words.CODE_SHIFT | int(rng.integers(0, 4096))
        data[middle - 1] = int(rng.integers(0, 16)) << words.CODE_SHIFT | 0x7F
        assert_threaded_matches_one_pass([data.view(np.uint8)], 2, 400)


def test_wraps_back_steps_and_vectors_across_pieces():
    rng = np.random.default_rng(13)
    t_us = np.sort(rng.integers(0, 6 << 24, 4000))
    events = make_events(rng.integers(0, WIDTH, t_us.size), rng.integers(0, 4, t_us.size),
                         rng.integers(0, 2, t_us.size), t_us * 1000)
    encoded = Evt3Encoder(WIDTH, HEIGHT).encode(events).view('<u2').copy()
    # Pull some TIME_LOW words back, as IMX636 data does, so pieces can start held.
    time_low = np.flatnonzero(encoded >> words.CODE_SHIFT == words.TIME_LOW)
    pulled = rng.choice(time_low, 300, replace=False)
    encoded[pulled] = (words.TIME_LOW << words.CODE_SHIFT) | (encoded[pulled] & 0xFFF) // 2
    vectors = np.array([0x0005, 0x3000 | 1 << 11 | 40, 0x4ABC, 0x5081, 0x4FFF], dtype='<u2')
    stream = np.concatenate([encoded[:3000], np.tile(vectors, 200), encoded[3000:]])
    for threads in (2, 3, 7):
        stats = assert_threaded_matches_one_pass([stream.view(np.uint8)], threads, 64)
    assert stats.wraps >= 5 and stats.backsteps > 0


def test_a_piece_starting_before_the_held_time_is_clamped_and_counted():
    # The second piece starts with a TIME_LOW below the last event of the first piece.
    first = [0x8001, 0x6100, 0x0002, 0x2003, 0x2004, 0x6200, 0x2005]
    second = [0x6150, 0x2006, 0xA101, 0x2007, 0x6180, 0x2008, 0x6300, 0x2009]
    data = np.array(first + second, dtype='<u2')
    assert evt3._piece_bounds(data.size, 2)[1] == len(first)
    decoder = Evt3Decoder(WIDTH, HEIGHT, threads=2, parallel_min_bytes=2 * len(first))
    result = decoder.decode(data.view(np.uint8))
    held = ((1 << 12) + 0x200) * 1000
    assert result.events['t'].tolist()[3:] == [held, held, held, ((1 << 12) + 0x300) * 1000]
    assert result.triggers['t'].tolist() == [held]
    assert decoder.stats.backsteps == 4
    assert_threaded_matches_one_pass([data.view(np.uint8)], 2, 2 * len(first))


def test_large_vibrating_scene_payload_uses_threads_and_matches_one_pass():
    from vibes_ros.bench.decode import vibrating_scene_events
    events = vibrating_scene_events(300_000, np.random.default_rng(14))
    payload = Evt3Encoder(WIDTH, HEIGHT).encode(events)
    assert payload.size >= evt3.PARALLEL_MIN_BYTES
    decoder = Evt3Decoder(WIDTH, HEIGHT, threads=4)
    assert decoder._piece_count(payload.size) > 1
    np.testing.assert_array_equal(decoder.decode(payload).events, events)
    assert_threaded_matches_one_pass([payload[:12345], payload[12345:]], 4,
                                     evt3.PARALLEL_MIN_BYTES, oracle=False)


def test_decode_until_on_threads_stops_like_one_pass_and_the_rest_decodes_in_pieces():
    rng = np.random.default_rng(15)
    t_us = np.sort(rng.integers(0, 3 << 24, 20_000))
    events = make_events(rng.integers(0, WIDTH, t_us.size), rng.integers(0, HEIGHT, t_us.size),
                         rng.integers(0, 2, t_us.size), t_us * 1000)
    payload = Evt3Encoder(WIDTH, HEIGHT).encode(events)
    limit_ns = int(t_us[12_345]) * 1000
    outcomes = []
    for threads in (1, 4):
        decoder = Evt3Decoder(WIDTH, HEIGHT, threads=threads, parallel_min_bytes=64)
        head, reached, consumed = decoder.decode_until(payload, limit_ns)
        # a search for the limit runs in one pass: no piece has run yet
        assert reached and 0 < consumed < payload.size and not decoder._piece_buffers
        tail = decoder.decode(payload[consumed:])
        outcomes.append((head.events, tail.events, consumed, decoder.stats, decoder._state))
        np.testing.assert_array_equal(np.concatenate([head.events, tail.events]), events)
        assert head.events['t'].max() < limit_ns <= tail.events['t'][0]
    # the threaded decoder went on from decode_until's state in pieces, on threads, keeping
    # each later piece's buffer under its index for the next payload
    assert sorted(decoder._piece_buffers) == [1, 2, 3]
    (one_head, one_tail, *one_rest), (head, tail, *rest) = outcomes
    np.testing.assert_array_equal(head, one_head)
    np.testing.assert_array_equal(tail, one_tail)
    assert rest[:2] == one_rest[:2]
    np.testing.assert_array_equal(rest[2], one_rest[2])


@pytest.mark.parametrize('options, match', [
    ({'threads': 0}, 'threads'), ({'threads': 1.5}, 'threads'),
    ({'parallel_min_bytes': 0}, 'parallel_min_bytes')])
def test_bad_thread_options_are_a_clear_error(options, match):
    with pytest.raises(ValueError, match=match):
        Evt3Decoder(WIDTH, HEIGHT, **options)


@pytest.mark.parametrize('cpus, want', [(None, 1), (1, 1), (2, 2), (3, 3), (64, 4)])
def test_default_threads_follow_the_cpu_count(monkeypatch, cpus, want):
    monkeypatch.setattr(evt3.os, 'cpu_count', lambda: cpus)
    assert want <= evt3.DEFAULT_MAX_THREADS
    assert Evt3Decoder(WIDTH, HEIGHT).threads == want
    assert Evt3Decoder(WIDTH, HEIGHT, threads=7).threads == 7


def test_pieces_split_from_the_parallel_size_on_and_share_the_words_evenly():
    assert evt3._piece_bounds(10, 3) == [0, 3, 6, 10]
    assert evt3._piece_bounds(7, 1) == [0, 7]
    decoder = Evt3Decoder(WIDTH, HEIGHT, threads=4, parallel_min_bytes=64)
    # from the parallel size on, pieces of at least half of it, on up to 4 threads
    assert [decoder._piece_count(n) for n in (63, 64, 95, 96, 1000)] == [1, 2, 2, 3, 4]
    odd = Evt3Decoder(WIDTH, HEIGHT, threads=4, parallel_min_bytes=65)
    assert [odd._piece_count(n) for n in (64, 65)] == [1, 2]
    assert Evt3Decoder(WIDTH, HEIGHT, threads=1, parallel_min_bytes=64)._piece_count(1000) == 1
    # tiny parallel sizes: pieces of at least 2 bytes
    assert Evt3Decoder(WIDTH, HEIGHT, threads=4, parallel_min_bytes=1)._piece_count(1) == 1
    assert Evt3Decoder(WIDTH, HEIGHT, threads=4, parallel_min_bytes=4)._piece_count(4) == 2


def held_bytes(array):
    """Return the bytes of the memory that ``array`` keeps alive (its root buffer)."""
    while array.base is not None:
        array = array.base
    return array.nbytes


def events_and_padding(events, padding):
    """Return words of a header, ``events`` ADDR_X words (one event each), ``padding`` OTHERS."""
    return [0x8000, 0x6001, 0x0002] + [0x2000 | x for x in range(events)] + [0xE000] * padding


def test_a_result_keeps_its_decode_buffer_only_while_it_fills_half_of_it():
    # 28 words: a buffer of 28 + 12 = 40 events on a first decode
    for events, want_bytes in ((20, 40 * 16), (19, 19 * 16)):
        data = np.array(events_and_padding(events, 25 - events), dtype='<u2')
        result = Evt3Decoder(WIDTH, HEIGHT, threads=1).decode(data.view(np.uint8))
        assert result.events.size == events and held_bytes(result.events) == want_bytes


def test_joined_pieces_stay_in_the_first_buffer_only_while_they_fill_half_of_it():
    # two pieces of 43 words; the first decodes into a buffer for all 86: 98 events
    for first, second, reused in ((40, 40, True), (9, 40, True), (9, 30, False)):
        data = np.array(events_and_padding(first, 40 - first)
                        + events_and_padding(second, 40 - second), dtype='<u2')
        decoder = Evt3Decoder(WIDTH, HEIGHT, threads=2, parallel_min_bytes=data.size)
        result = decoder.decode(data.view(np.uint8))
        assert result.events.size == first + second and len(decoder._piece_buffers) == 1
        assert held_bytes(result.events) == (98 if reused else first + second) * 16
