"""The codec registry keyed by event_camera_msgs' ``encoding`` string."""

import numpy as np
import pytest

from vibes_ros.core.codecs import (
    ENCODABLE_ENCODINGS, SUPPORTED_ENCODINGS, UnknownEncodingError, get_decoder, get_encoder)
from vibes_ros.core.codecs.base import MAX_TIME_BASE_NS
from vibes_ros.core.events import make_events


def _encoded(encoding):
    """Return (events, their payload in ``encoding`` on a 16 x 8 sensor, its time base)."""
    events = make_events([1, 5, 9], [2, 2, 7], [1, 0, 1], [1000, 2000, 9000])
    encoder = get_encoder(encoding, 16, 8)
    payload = encoder.encode(events)
    return events, payload, getattr(encoder, 'time_base_ns', 0)


@pytest.mark.parametrize('encoding', ENCODABLE_ENCODINGS)
def test_every_encoding_written_round_trips(encoding):
    events, payload, time_base = _encoded(encoding)
    decoded = get_decoder(encoding, 16, 8).decode(payload, time_base).events
    np.testing.assert_array_equal(decoded, events)


@pytest.mark.parametrize('encoding, what', [
    ('', 'an empty encoding'), (None, 'an empty encoding'), ('EVT3', "unknown encoding 'EVT3'"),
    ('evt21', "unknown encoding 'evt21'"), ('aedat', "unknown encoding 'aedat'")])
def test_unknown_or_empty_encoding_names_the_supported_ones(encoding, what):
    for factory in (get_decoder, get_encoder):
        with pytest.raises(UnknownEncodingError) as raised:
            factory(encoding, 1280, 720)
        assert str(raised.value).startswith(f'{what}; supported encodings: evt3, evt2, mono')


def test_every_supported_encoding_decodes_and_the_read_only_one_says_so():
    assert set(SUPPORTED_ENCODINGS) == {'evt3', 'evt2', 'mono', 'libcaer', 'libcaer_cmp'}
    for encoding in SUPPORTED_ENCODINGS:
        assert get_decoder(encoding, 16, 8).decode(b'').events.size == 0
    with pytest.raises(UnknownEncodingError, match="'libcaer_cmp' is read, not written"):
        get_encoder('libcaer_cmp', 16, 8)


def test_unknown_encoding_is_a_value_error():
    assert issubclass(UnknownEncodingError, ValueError)


@pytest.mark.parametrize('encoding', ENCODABLE_ENCODINGS)
def test_the_largest_time_base_keeps_times_exact_and_a_larger_one_is_refused(encoding):
    # Found by vibes fuzz: a time base near 2^63 ns overflowed into negative or lost events.
    events, payload, time_base = _encoded(encoding)
    decoder = get_decoder(encoding, 16, 8)
    decoded = decoder.decode(payload, MAX_TIME_BASE_NS - time_base).events
    np.testing.assert_array_equal(decoded['t'], events['t'] + MAX_TIME_BASE_NS - 2 * time_base)
    for bad in (MAX_TIME_BASE_NS + 1, 2**63 - 1, -1, 1.5):
        with pytest.raises(ValueError, match='time base must be an integer in 0..'):
            decoder.decode(payload, bad)
        with pytest.raises(ValueError, match='time base must be an integer in 0..'):
            decoder.decode_until(payload, 0, bad)


@pytest.mark.parametrize('encoding', ['mono', 'libcaer'])
def test_the_time_base_is_zero_until_a_packet_is_encoded_and_after_a_reset(encoding):
    # the packet's time_base a writer puts beside the bytes: 0 means no packet yet
    encoder = get_encoder(encoding, 16, 8)
    assert encoder.time_base_ns == 0
    encoder.encode(make_events([1], [1], [1], [123_000]))
    assert encoder.time_base_ns == 123_000
    encoder.reset()
    assert encoder.time_base_ns == 0
