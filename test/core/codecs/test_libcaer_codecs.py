"""libcaer and libcaer_cmp (libcaer_driver's EventPacket encodings): kernels against the
pure-Python oracles, the libcaer round trip, and the real bags' golden figures."""

import numpy as np
import pytest

from msg_adapters.bags import iter_messages
from naive.codecs import NaiveLibcaerCmpDecoder, NaiveLibcaerDecoder
from vibes_ros.core.codecs import get_encoder
from vibes_ros.core.codecs.libcaer import LibcaerDecoder, LibcaerEncoder
from vibes_ros.core.codecs.libcaer_cmp import LibcaerCmpDecoder
from vibes_ros.core.events import make_events

WIDTH, HEIGHT = 346, 260
WRAP_NS = (1 << 31) * 1000


def records(*items):
    """Return libcaer bytes of (x, y, polarity, timestamp us[, valid]) tuples."""
    out = np.zeros((len(items), 2), dtype='<u4')
    for row, (x, y, p, stamp, *valid) in enumerate(items):
        out[row] = ((x << 17) | (y << 2) | (p << 1) | (valid[0] if valid else 1),
                    np.uint32(np.int64(stamp) & 0xFFFFFFFF))
    return out.view(np.uint8).reshape(-1)


def cmp_words(*items):
    """Return libcaer_cmp bytes of (code, value) pairs."""
    return np.array([(code << 12) | value for code, value in items], dtype='<u2').view(np.uint8)


def decode_both(decoder_class, oracle_class, pieces, time_bases, limit=None):
    """Decode ``pieces`` (one per packet) with the kernel and the oracle; return both."""
    kernel, naive = decoder_class(WIDTH, HEIGHT), oracle_class(WIDTH, HEIGHT)
    outcomes = []
    for piece, base in zip(pieces, time_bases):
        if limit is None:
            result = kernel.decode(piece, time_base_ns=base)
            got = (result.events, False, len(piece))
        else:
            result, reached, consumed = kernel.decode_until(piece, limit, time_base_ns=base)
            got = (result.events, reached, consumed)
            assert result.triggers.size == 0
        outcomes.append((got, naive.decode(piece, time_base_ns=base, t_limit_ns=limit)))
    return outcomes, kernel.stats, naive.counts


def assert_same(outcomes, stats, counts):
    """Assert the kernel and the oracle gave identical results and counters."""
    for (events, reached, consumed), expected in outcomes:
        np.testing.assert_array_equal(events, expected[0])
        assert (reached, consumed) == expected[1:]
    for name, value in counts.items():
        assert getattr(stats, name) == value, name


def test_libcaer_fixed_packet_with_a_wrap_invalid_and_outside_events():
    data = records((1, 2, 1, 100), (3, 4, 0, 90), (5, 6, 1, 200, 0), (346, 1, 1, 300),
                   (7, 8, 0, (1 << 31) - 1), (9, 10, 1, 5))   # 5 after 2^31 - 1: a wrap
    decoder = LibcaerDecoder(WIDTH, HEIGHT)
    events = decoder.decode(data, time_base_ns=1_000).events
    expected_t = [101_000, 101_000, 1_000 + ((1 << 31) - 1) * 1000, 1_000 + WRAP_NS + 5_000]
    np.testing.assert_array_equal(events, make_events([1, 3, 7, 9], [2, 4, 8, 10],
                                                      [1, 0, 0, 1], expected_t))
    stats = decoder.stats
    assert (stats.invalid, stats.out_of_range, stats.backsteps) == (1, 1, 1)
    assert_same(*decode_both(LibcaerDecoder, NaiveLibcaerDecoder, [data], [1_000]))


def test_libcaer_negative_timestamps_are_counted_invalid_never_delivered():
    # libcaer writes no negative timestamp: such a record is damaged, not an event before zero
    data = records((1, 2, 1, -1), (3, 4, 0, 50), (5, 6, 1, -(1 << 31)), (7, 8, 0, 60))
    decoder = LibcaerDecoder(WIDTH, HEIGHT)
    events = decoder.decode(data, time_base_ns=0).events
    np.testing.assert_array_equal(events, make_events([3, 7], [4, 8], [0, 0], [50_000, 60_000]))
    assert (decoder.stats.invalid, decoder.stats.wraps, decoder.stats.backsteps) == (2, 0, 0)
    assert_same(*decode_both(LibcaerDecoder, NaiveLibcaerDecoder, [data], [0]))


def random_records(rng, count):
    """Return random libcaer records: mostly valid, mostly rising times, some wraps."""
    stamps = np.cumsum(rng.integers(-20, 400, count)) + rng.integers(0, 1 << 31)
    stamps = np.where(rng.random(count) < 0.01, rng.integers(0, 1000, count), stamps)
    return records(*zip(rng.integers(0, 400, count).tolist(), rng.integers(0, 300, count).tolist(),
                        rng.integers(0, 2, count).tolist(), (stamps % (1 << 31)).tolist(),
                        (rng.random(count) < 0.95).astype(int).tolist()))


def test_libcaer_random_packets_match_the_oracle_whole_split_and_at_limits():
    rng = np.random.default_rng(31)
    for _ in range(8):
        packets = [random_records(rng, int(rng.integers(0, 300))) for _ in range(5)]
        bases = np.cumsum(rng.integers(0, 10**9, 5)).tolist()
        assert_same(*decode_both(LibcaerDecoder, NaiveLibcaerDecoder, packets, bases))
        joined = np.concatenate(packets)
        cuts = np.split(joined, np.sort(rng.integers(0, joined.size, 4)))
        assert_same(*decode_both(LibcaerDecoder, NaiveLibcaerDecoder, cuts, [bases[0]] * 5))
        limit = int(bases[2] + rng.integers(0, 1 << 31) * 1000)
        assert_same(*decode_both(LibcaerDecoder, NaiveLibcaerDecoder, packets, bases, limit))


def test_libcaer_decode_until_resumes_inside_a_packet_after_a_wrap():
    data = records((1, 1, 1, (1 << 31) - 10), (2, 1, 1, 20), (3, 1, 1, 30))
    decoder = LibcaerDecoder(WIDTH, HEIGHT)
    first, reached, consumed = decoder.decode_until(data, WRAP_NS + 25_000)
    assert reached and first.events.size == 2 and consumed == 16
    rest = decoder.decode(data[consumed:])
    assert rest.events['t'].tolist() == [WRAP_NS + 30_000]


def test_libcaer_round_trip_in_packets_through_the_registry():
    rng = np.random.default_rng(2)
    t = 1_702_306_974_272_224_000 + np.sort(rng.integers(0, 3_000_000, 4000)) * 1000
    events = make_events(rng.integers(0, 640, t.size), rng.integers(0, 480, t.size),
                         rng.integers(0, 2, t.size), t)
    encoder, decoder = get_encoder('libcaer', 640, 480), LibcaerDecoder(640, 480)
    decoded = []
    for part in np.array_split(events, 6):
        payload = encoder.encode(part)
        decoded.append(decoder.decode(payload, encoder.time_base_ns).events)
    np.testing.assert_array_equal(np.concatenate(decoded), events)


def test_libcaer_encoder_rejects_packets_spanning_the_clock():
    events = make_events([0, 1], [0, 0], [1, 1], [0, (1 << 31) * 1000])
    with pytest.raises(ValueError, match='2\\^31'):
        LibcaerEncoder(WIDTH, HEIGHT).encode(events)


# --- libcaer: the published record layout, the sensor limit and the boundaries of the rules ---


def test_libcaer_encoder_writes_the_published_polarity_record():
    # libcaer polarity.h: uint32 data (bit 0 valid, 1 polarity, y << 2, x << 17), int32 us.
    encoder = LibcaerEncoder(WIDTH, HEIGHT)
    one = encoder.encode(make_events([3], [5], [1], [7_000_000]))
    assert one.tobytes() == bytes.fromhex('17000600' '00000000')
    assert encoder.time_base_ns == 7_000_000
    # 2999 ns after the base is timestamp 2 us: times are floored to microseconds.
    two = encoder.encode(make_events([3, 0], [5, 1], [1, 0], [7_000_000, 7_002_999]))
    assert two.tobytes() == bytes.fromhex('17000600' '00000000' '05000000' '02000000')
    empty = encoder.encode(make_events([], [], [], []))
    assert empty.dtype == np.uint8 and empty.size == 0


def test_libcaer_addresses_reach_15_bits_and_no_further():
    # libcaer polarity.h: "Addresses up to 15 bit are supported" (X/Y_ADDR_MASK 0x7FFF).
    side = 1 << 15
    payload = LibcaerEncoder(side, side).encode(make_events([side - 1], [side - 1], [1], [0]))
    assert payload.tobytes() == bytes.fromhex('ffffffff' '00000000')
    decoded = LibcaerDecoder(side, side).decode(payload).events
    np.testing.assert_array_equal(decoded, make_events([side - 1], [side - 1], [1], [0]))
    for width, height in ((side + 1, 1), (1, side + 1)):
        for codec_class in (LibcaerEncoder, LibcaerDecoder):
            with pytest.raises(ValueError, match='32768'):
                codec_class(width, height)


def test_libcaer_a_wrap_needs_a_step_back_of_more_than_2_30_us():
    # Exactly 2^30 us back is jitter, held at the last time; one microsecond more is a wrap.
    held = LibcaerDecoder(WIDTH, HEIGHT)
    events = held.decode(records((1, 1, 1, 1 << 30), (2, 1, 1, 0))).events
    assert events['t'].tolist() == [(1 << 30) * 1000] * 2
    assert (held.stats.wraps, held.stats.backsteps) == (0, 1)
    wrapped = LibcaerDecoder(WIDTH, HEIGHT)
    events = wrapped.decode(records((1, 1, 1, (1 << 30) + 1), (2, 1, 1, 0))).events
    assert events['t'].tolist() == [((1 << 30) + 1) * 1000, WRAP_NS]
    assert (wrapped.stats.wraps, wrapped.stats.backsteps) == (1, 0)


@pytest.mark.parametrize('decoder_class, data, limit, consumed, head_t, tail_t', [
    (LibcaerDecoder, records((1, 1, 1, 10), (2, 1, 0, 20), (3, 1, 1, 30)), 20_000, 8,
     [10_000], [20_000, 30_000]),
    # libcaer_cmp: t = 0, 10, 20 us; the rest of the packet keeps its TIME_LOW
    (LibcaerCmpDecoder, cmp_words((2, 1), (3, 1), (1, 10), (3, 2), (1, 20), (3, 3)), 10_000, 6,
     [0], [10_000, 20_000])])
def test_decode_until_stops_at_an_event_exactly_at_the_limit(decoder_class, data, limit,
                                                             consumed, head_t, tail_t):
    decoder = decoder_class(WIDTH, HEIGHT)
    head, reached, used = decoder.decode_until(data, limit)
    assert reached and used == consumed and head.events['t'].tolist() == head_t
    tail = decoder.decode(data[used:])
    assert tail.events['t'].tolist() == tail_t
    # Polarity packets carry no triggers.
    assert head.triggers.size == tail.triggers.size == 0
    assert (decoder.stats.events, decoder.stats.triggers) == (3, 0)


@pytest.mark.parametrize('span_us', [(1 << 31) + 7, (1 << 45) + 3])
def test_libcaer_encoder_error_names_the_whole_span_in_microseconds(span_us):
    # The last event sets the span, floored to whole microseconds (999 ns are dropped).
    events = make_events([0, 1, 2], [0, 0, 0], [1, 1, 1], [0, 1_000, span_us * 1000 + 999])
    with pytest.raises(ValueError, match=f'span {span_us} us'):
        LibcaerEncoder(WIDTH, HEIGHT).encode(events)


def test_libcaer_cmp_fixed_packets_of_every_code():
    first = cmp_words((3, 5),                       # no column yet: skipped
                      (2, 10), (3, 20 | 1 << 11),   # ON at (10, 20), t = base
                      (1, 7), (3, 21),              # OFF at (10, 21), t = base + 7 us
                      (0, 1), (3, 22),              # TIME_HIGH: t = base + 4096 + 7 us
                      (4, 30 | 1 << 11), (5, 0b101), (5, 0b1),  # ON at y 30, 32, then 38
                      (2, 346), (3, 1),             # outside the sensor
                      (6, 0), (9, 0))               # VECT_12 and others: unknown
    # The column (346, outside) carries into the next packet, whose time restarts at its base.
    second = cmp_words((3, 23), (2, 11), (3, 24))
    decoder = LibcaerCmpDecoder(WIDTH, HEIGHT)
    events = np.concatenate([decoder.decode(first, 10_000).events,
                             decoder.decode(second, 20_000_000).events])
    t_high = 10_000 + (4096 + 7) * 1000
    expected = make_events([10] * 6 + [11], [20, 21, 22, 30, 32, 38, 24], [1, 0, 0, 1, 1, 1, 0],
                           [10_000, 17_000, t_high, t_high, t_high, t_high, 20_000_000])
    np.testing.assert_array_equal(events, expected)
    stats = decoder.stats
    assert (stats.skipped_before_time, stats.out_of_range, stats.unknown_words) == (1, 2, 2)
    assert_same(*decode_both(LibcaerCmpDecoder, NaiveLibcaerCmpDecoder, [first, second],
                             [10_000, 20_000_000]))


def random_cmp_words(rng, count):
    """Return random libcaer_cmp words, biased towards valid streams."""
    codes = rng.choice(np.arange(16), size=count,
                       p=np.array([2, 6, 6, 10, 2, 2, 1] + [0.1] * 9) / 29.9)
    values = rng.integers(0, 4096, count)
    values = np.where((codes == 2) | (codes == 3), values & ~0x700, values)  # mostly inside
    return cmp_words(*zip(codes.tolist(), values.tolist()))


def test_libcaer_cmp_random_packets_match_the_oracle_whole_split_and_at_limits():
    rng = np.random.default_rng(41)
    for _ in range(8):
        packets = [random_cmp_words(rng, int(rng.integers(0, 400))) for _ in range(5)]
        bases = np.cumsum(rng.integers(0, 10**10, 5)).tolist()
        assert_same(*decode_both(LibcaerCmpDecoder, NaiveLibcaerCmpDecoder, packets, bases))
        joined = np.concatenate(packets)
        cuts = np.split(joined, np.sort(rng.integers(0, joined.size, 4)))
        assert_same(*decode_both(LibcaerCmpDecoder, NaiveLibcaerCmpDecoder, cuts,
                                 [bases[0]] * 5))
        limit = int(bases[2] + rng.integers(0, 1 << 24) * 1000)
        assert_same(*decode_both(LibcaerCmpDecoder, NaiveLibcaerCmpDecoder, packets, bases,
                                 limit))


# --- libcaer_cmp: the published word layout (event_camera_codecs' libcaer_cmp_types.h) ---


def test_libcaer_cmp_vector_from_row_zero_sets_rows_zero_and_up():
    # Vect8: an event at (x, base + i) per set bit i; a base of 0 is a valid row.
    data = cmp_words((2, 5), (4, 0 | 1 << 11), (5, 0b1001), (5, 0b1))
    events = LibcaerCmpDecoder(WIDTH, HEIGHT).decode(data, 3_000).events
    np.testing.assert_array_equal(events, make_events([5] * 3, [0, 3, 8], [1] * 3, [3_000] * 3))


def test_libcaer_cmp_last_row_and_column_are_inside_the_next_are_dropped():
    # As upstream's decoder: x < width and y < height, for single rows and vectors alike.
    data = cmp_words((2, WIDTH - 1), (3, HEIGHT - 1), (3, HEIGHT),
                     (4, HEIGHT - 2), (5, 0b111),              # rows 258, 259 in; 260 out
                     (2, WIDTH), (3, 0), (4, 0), (5, 0b1))     # column 346: both out
    decoder = LibcaerCmpDecoder(WIDTH, HEIGHT)
    events = decoder.decode(data).events
    np.testing.assert_array_equal(events, make_events([WIDTH - 1] * 3, [259, 258, 259], [0] * 3,
                                                      [0] * 3))
    assert (decoder.stats.out_of_range, decoder.stats.events) == (4, 3)


def test_libcaer_cmp_addresses_reach_11_bits_and_no_further():
    # AddrX, AddrY and VectBaseY hold 11-bit addresses: sensors up to 2048 pixels a side.
    side = 1 << 11
    data = cmp_words((2, side - 1), (3, side - 1), (4, side - 8), (5, 0b10000000))
    events = LibcaerCmpDecoder(side, side).decode(data).events
    np.testing.assert_array_equal(events, make_events([side - 1] * 2, [side - 1] * 2, [0, 0],
                                                      [0, 0]))
    for width, height in ((side + 1, 1), (1, side + 1)):
        with pytest.raises(ValueError, match='2048'):
            LibcaerCmpDecoder(width, height)


def test_libcaer_cmp_packets_of_only_rows_or_only_full_vectors_keep_every_event():
    # Each ADDR_Y word is one event and each VECT_8 word up to eight: none may be lost.
    rows = cmp_words((2, 7), *[(3, y) for y in range(5)])
    full = cmp_words((2, 7), (4, 100), *[(5, 0xFF)] * 4)
    decoder = LibcaerCmpDecoder(WIDTH, HEIGHT)
    assert decoder.decode(rows).events['y'].tolist() == list(range(5))
    assert decoder.decode(full).events['y'].tolist() == list(range(100, 132))
    assert decoder.stats.events == 37


@pytest.mark.parametrize('decoder_class, oracle_class', [
    (LibcaerDecoder, NaiveLibcaerDecoder), (LibcaerCmpDecoder, NaiveLibcaerCmpDecoder)])
@pytest.mark.parametrize('data', [b'', b'\x01', bytes(3), bytes(9)])
def test_degenerate_payloads_match_the_oracle(decoder_class, oracle_class, data):
    assert_same(*decode_both(decoder_class, oracle_class, [data, data], [0, 0]))


def real_packets(path):
    """Return the EventPackets of a real bag as (encoding, width, height, time_base, bytes)."""
    return [(r.encoding, r.width, r.height, int(r.time_base), np.array(r.events))
            for _, _, _, r in iter_messages(path)]


def decode_real(packets, decoder_class):
    """Decode real packets with the package decoder; return the events and the decoder."""
    encoding, width, height = packets[0][:3]
    decoder = decoder_class(width, height)
    events = np.concatenate([decoder.decode(payload, base).events
                             for *_, base, payload in packets])
    return events, decoder


def test_real_libcaer_rollover_bag_gives_the_upstream_sums(shared_data):
    packets = real_packets(shared_data / 'libcaer_rollover')
    assert {p[:3] for p in packets} == {('libcaer', 640, 480)}
    events, decoder = decode_real(packets, LibcaerDecoder)
    # ../shared/data/README.md: event_camera_codecs' golden test, sums as unsigned 64-bit.
    assert sum(events['t'].tolist()) % 2**64 == 15_762_826_572_202_229_126
    assert int(events['x'].astype(np.int64).sum()) == 111_651_612
    assert int(events['y'].astype(np.int64).sum()) == 82_801_007
    assert int(events['p'].astype(np.int64).sum()) == 181_908
    assert events.size == 334_331 and np.all(np.diff(events['t']) >= 0)
    # The rollover lies between packets: the driver's time_base carries it.
    assert len({p[3] for p in packets}) == 2 and decoder.stats.backsteps == 0
    oracle = NaiveLibcaerDecoder(640, 480)
    naive = np.concatenate([oracle.decode(payload, base)[0] for *_, base, payload in packets])
    np.testing.assert_array_equal(naive, events)


def test_real_libcaer_cmp_davis346_bag_gives_the_upstream_counts(shared_data):
    packets = real_packets(shared_data / 'libcaer_cmp_davis346')
    assert {p[:3] for p in packets} == {('libcaer_cmp', 346, 260)}
    events, decoder = decode_real(packets, LibcaerCmpDecoder)
    # ../shared/data/README.md: event_camera_py's test expects these counts and first time.
    assert (int(np.count_nonzero(events['p'] == 0)), int(np.count_nonzero(events['p'] == 1))) \
        == (360_223, 211_043)
    assert events['t'][0] == 1_744_227_144_732_712 * 1000
    assert np.all(np.diff(events['t']) >= 0) and decoder.stats.backsteps == 0
    oracle = NaiveLibcaerCmpDecoder(346, 260)
    naive = np.concatenate([oracle.decode(payload, base)[0] for *_, base, payload in packets])
    np.testing.assert_array_equal(naive, events)
