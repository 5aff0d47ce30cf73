"""Golden test: the real IMX636 recording decodes to the checksums its source project checks.

event_camera_codecs' own decoder test (test/decoder_test.cpp) checks the sums of t, x, y and
polarity of the CD events and of t, edge and id of the triggers; it does not check how many
events there are. The counts below are this decoder's, which the independent pure-Python
decoder in test/naive/codecs.py reproduces (last test).
"""

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from msg_adapters.typestore import EVENT_PACKET, get_typestore
from naive.codecs import NaiveEvt3Decoder
from vibes_ros.core.codecs import get_decoder
from vibes_ros.core.codecs.evt3 import PARALLEL_MIN_BYTES, Evt3Decoder

# The sums event_camera_codecs' decoder test checks on this recording (see test/data).
CD_SUM_T_NS = 1_222_326_831_810_000
CD_SUM_X = 42_078_718
CD_SUM_Y = 31_656_267
CD_SUM_P = 41_439
TRIGGER_SUM_T_NS = 29_096_982_000
TRIGGER_SUM_EDGE = 1
TRIGGER_SUM_ID = 0
# Counts measured here, by this decoder and the naive one alike (not published upstream).
CD_COUNT = 82_469
TRIGGER_COUNT = 2


@pytest.fixture(scope='module')
def packets(evt3_trigger_bag):
    """Return the bag's EventPackets in order as (width, height, time_base, payload)."""
    typestore = get_typestore()
    packets = []
    with Reader(evt3_trigger_bag) as reader:
        for connection, _, raw in reader.messages():
            assert connection.msgtype == EVENT_PACKET
            message = typestore.deserialize_cdr(raw, connection.msgtype)
            assert message.encoding == 'evt3'
            packets.append((message.width, message.height, message.time_base,
                            np.array(message.events)))
    return packets


def assert_golden(events, triggers):
    """Check the upstream sums, the counts measured here and that time never goes back."""
    assert events.size == CD_COUNT
    assert int(events['t'].sum()) == CD_SUM_T_NS
    assert int(events['x'].astype(np.int64).sum()) == CD_SUM_X
    assert int(events['y'].astype(np.int64).sum()) == CD_SUM_Y
    assert int(events['p'].astype(np.int64).sum()) == CD_SUM_P
    assert np.all(np.diff(events['t']) >= 0)
    assert triggers.size == TRIGGER_COUNT
    assert int(triggers['t'].sum()) == TRIGGER_SUM_T_NS
    assert int(triggers['p'].astype(np.int64).sum()) == TRIGGER_SUM_EDGE
    assert int(triggers['id'].astype(np.int64).sum()) == TRIGGER_SUM_ID


def test_packets_in_order_give_the_upstream_sums(packets):
    width, height, _, _ = packets[0]
    decoder = get_decoder('evt3', width, height)
    results = [decoder.decode(payload, time_base) for _, _, time_base, payload in packets]
    assert_golden(np.concatenate([r.events for r in results]),
                  np.concatenate([r.triggers for r in results]))
    stats = decoder.stats
    assert (stats.events, stats.triggers) == (CD_COUNT, TRIGGER_COUNT)
    assert stats.unknown_words == stats.out_of_range == stats.truncated_bytes == 0


def test_random_splits_including_odd_bytes_give_the_same_events(packets):
    stream = np.concatenate([payload for _, _, _, payload in packets])
    whole = get_decoder('evt3', 1280, 720).decode(stream)
    rng = np.random.default_rng(7)
    for _ in range(3):
        cuts = np.sort(rng.choice(np.arange(1, stream.size), size=500, replace=False))
        assert np.any(cuts % 2 == 1)
        decoder = get_decoder('evt3', 1280, 720)
        results = [decoder.decode(piece) for piece in np.split(stream, cuts)]
        events = np.concatenate([r.events for r in results])
        triggers = np.concatenate([r.triggers for r in results])
        assert_golden(events, triggers)
        np.testing.assert_array_equal(events, whole.events)
        np.testing.assert_array_equal(triggers, whole.triggers)


@pytest.mark.parametrize('threads, parallel_min_bytes', [
    (2, PARALLEL_MIN_BYTES), (4, PARALLEL_MIN_BYTES), (4, 1000), (7, 64)])
def test_whole_recording_decoded_on_threads_gives_the_one_pass_result(packets, threads,
                                                                      parallel_min_bytes):
    stream = np.concatenate([payload for _, _, _, payload in packets])
    one_pass = Evt3Decoder(1280, 720, threads=1)
    threaded = Evt3Decoder(1280, 720, threads=threads, parallel_min_bytes=parallel_min_bytes)
    assert threaded._piece_count(stream.size) > 1
    expected, got = one_pass.decode(stream), threaded.decode(stream)
    assert_golden(got.events, got.triggers)
    np.testing.assert_array_equal(got.events, expected.events)
    np.testing.assert_array_equal(got.triggers, expected.triggers)
    assert threaded.stats == one_pass.stats
    np.testing.assert_array_equal(threaded._state, one_pass._state)


def test_random_splits_decoded_on_threads_give_the_same_events(packets):
    stream = np.concatenate([payload for _, _, _, payload in packets])
    rng = np.random.default_rng(8)
    for _ in range(3):
        cuts = np.sort(rng.choice(np.arange(1, stream.size), size=20, replace=False))
        one_pass = Evt3Decoder(1280, 720, threads=1)
        threaded = Evt3Decoder(1280, 720, threads=3, parallel_min_bytes=4096)
        for piece in np.split(stream, cuts):
            expected, got = one_pass.decode(piece), threaded.decode(piece)
            np.testing.assert_array_equal(got.events, expected.events)
            np.testing.assert_array_equal(got.triggers, expected.triggers)
        assert threaded.stats == one_pass.stats
        np.testing.assert_array_equal(threaded._state, one_pass._state)


def test_decode_until_in_steps_gives_the_same_events(packets):
    stream = np.concatenate([payload for _, _, _, payload in packets])
    decoder = get_decoder('evt3', 1280, 720)
    pieces, triggers = [], []
    limit = 0
    remainder = stream
    while remainder.size:
        limit += 20_000_000
        result, reached, consumed = decoder.decode_until(remainder, limit)
        assert np.all(result.events['t'] < limit)
        assert reached == (consumed < remainder.size)
        pieces.append(result.events)
        triggers.append(result.triggers)
        remainder = remainder[consumed:]
    assert_golden(np.concatenate(pieces), np.concatenate(triggers))


def test_naive_oracle_agrees_on_the_recording(packets):
    stream = np.concatenate([payload for _, _, _, payload in packets])
    events, triggers, _, _ = NaiveEvt3Decoder(1280, 720).decode(stream)
    assert_golden(events, triggers)
