"""The mono codec against its pure-Python oracle, round trips, and bad input."""

import numpy as np
import pytest

from naive.codecs import naive_mono_decode, naive_mono_encode
from vibes_ros.core.codecs.mono import MonoDecoder, MonoEncoder
from vibes_ros.core.events import empty_events, make_events

WIDTH, HEIGHT = 1280, 720


def random_events(rng, count, span_ns):
    """Return time-ordered random events spanning ``span_ns``."""
    t = np.sort(rng.integers(0, span_ns, count)) + 10**15
    return make_events(rng.integers(0, WIDTH, count), rng.integers(0, HEIGHT, count),
                       rng.integers(0, 2, count), t)


def test_encoder_and_decoder_match_the_oracle():
    rng = np.random.default_rng(21)
    for count in (1, 2, 1000):
        events = random_events(rng, count, 4_000_000_000)
        encoder = MonoEncoder(WIDTH, HEIGHT)
        payload = encoder.encode(events)
        expected, base = naive_mono_encode(events)
        np.testing.assert_array_equal(payload, expected)
        assert encoder.time_base_ns == base == events['t'][0]
        decoded = MonoDecoder(WIDTH, HEIGHT).decode(payload, encoder.time_base_ns).events
        np.testing.assert_array_equal(decoded, naive_mono_decode(payload, base, WIDTH, HEIGHT))
        np.testing.assert_array_equal(decoded, events)


def test_bit_layout_of_one_event():
    payload = MonoEncoder(WIDTH, HEIGHT).encode(make_events([0x123], [0x2BC], [1], [77]))
    word = int.from_bytes(payload.tobytes(), 'little')
    assert word == (1 << 63) | (0x2BC << 48) | (0x123 << 32) | 0


def test_packet_spanning_more_than_32_bits_of_ns_is_rejected():
    events = make_events([1, 2, 3], [1, 1, 1], [0, 1, 1], [0, 7, 1 << 32])
    with pytest.raises(ValueError, match=f'these events span {1 << 32} ns'):
        MonoEncoder(WIDTH, HEIGHT).encode(events)


def test_a_packet_spanning_exactly_32_bits_of_ns_round_trips():
    events = make_events([1, 2], [1, 1], [0, 1], [5, 5 + (1 << 32) - 1])
    encoder = MonoEncoder(WIDTH, HEIGHT)
    payload = encoder.encode(events)
    decoded = MonoDecoder(WIDTH, HEIGHT).decode(payload, encoder.time_base_ns).events
    np.testing.assert_array_equal(decoded, events)


def test_decode_until_stops_before_the_limit():
    events = random_events(np.random.default_rng(22), 100, 1_000_000)
    encoder = MonoEncoder(WIDTH, HEIGHT)
    payload = encoder.encode(events)
    limit = int(events['t'][40])
    decoder = MonoDecoder(WIDTH, HEIGHT)
    head, reached, consumed = decoder.decode_until(payload, limit, encoder.time_base_ns)
    assert reached and consumed == 8 * int(np.searchsorted(events['t'], limit))
    tail = decoder.decode(payload[consumed:], encoder.time_base_ns)
    np.testing.assert_array_equal(np.concatenate([head.events, tail.events]), events)


def test_decode_until_a_limit_past_the_packet_takes_it_all():
    events = random_events(np.random.default_rng(23), 50, 1_000_000)
    encoder = MonoEncoder(WIDTH, HEIGHT)
    payload = encoder.encode(events)
    result, reached, consumed = MonoDecoder(WIDTH, HEIGHT).decode_until(
        payload, int(events['t'][-1]) + 1, encoder.time_base_ns)
    assert not reached and consumed == payload.size
    np.testing.assert_array_equal(result.events, events)


def test_backwards_time_is_held_and_counted():
    events = make_events([1, 2, 3, 4], [1, 1, 1, 1], [1, 1, 1, 1], [100, 300, 200, 400])
    payload, time_base = naive_mono_encode(events)
    decoder = MonoDecoder(WIDTH, HEIGHT)
    assert decoder.decode(payload, time_base).events['t'].tolist() == [100, 300, 300, 400]
    assert decoder.stats.backsteps == 1
    # the next packet continues the stream: every event before its last delivered time is held
    assert decoder.decode(payload, time_base).events['t'].tolist() == [400, 400, 400, 400]
    assert decoder.stats.backsteps == 4


def test_truncated_payload_and_out_of_range_are_counted():
    # the first column and row outside a 640x480 sensor, and the last ones inside it
    events = make_events([639, 640, 1, 700], [479, 1, 480, 1], [1, 1, 1, 1], [0, 5, 6, 7])
    payload = MonoEncoder(WIDTH, HEIGHT).encode(events)
    decoder = MonoDecoder(640, 480)
    result = decoder.decode(np.append(payload, np.uint8(9)))
    np.testing.assert_array_equal(result.events, events[:1])
    stats = decoder.stats
    assert (stats.events, stats.out_of_range, stats.truncated_bytes) == (1, 3, 1)
    assert result.triggers.size == 0


def test_empty_inputs():
    assert MonoEncoder(WIDTH, HEIGHT).encode(empty_events()).size == 0
    assert MonoDecoder(WIDTH, HEIGHT).decode(b'').events.size == 0
    assert MonoDecoder(WIDTH, HEIGHT).decode(b'\x01\x02').events.size == 0


@pytest.mark.parametrize('width, height', [(0, 10), (10, 0), (65537, 10), (10, 32769)])
def test_bad_geometry_is_a_clear_error(width, height):
    for codec in (MonoDecoder, MonoEncoder):
        with pytest.raises(ValueError, match='sensor'):
            codec(width, height)


def test_the_largest_sensor_the_layout_addresses_round_trips_its_corner():
    # 16 bits of x and 15 of y: 65536 x 32768
    events = make_events([65535], [32767], [1], [9])
    encoder = MonoEncoder(65536, 32768)
    payload = encoder.encode(events)
    decoded = MonoDecoder(65536, 32768).decode(payload, encoder.time_base_ns).events
    np.testing.assert_array_equal(decoded, events)


def test_encoder_rejects_events_outside_the_sensor():
    with pytest.raises(ValueError, match='outside'):
        MonoEncoder(640, 480).encode(make_events([640], [0], [1], [0]))
