"""Every decoder against its pure-Python oracle on fuzzed streams: real bytes of the shared
recordings, random words and encoded events, mutated (vibes_ros.fuzz draws them).

The fuzz targets check properties; here the oracles check every event and every counter.
"""

from hypothesis import given, settings
import numpy as np
import pytest

from naive.codecs import (
    assert_same_decoding, decode_with_oracle, NaiveEvt2Decoder, NaiveEvt3Decoder,
    NaiveLibcaerCmpDecoder, NaiveLibcaerDecoder)
from vibes_ros import fuzz
from vibes_ros.core.codecs import get_decoder


@pytest.mark.parametrize('encoding, oracle_class', [
    ('evt3', NaiveEvt3Decoder), ('evt2', NaiveEvt2Decoder)])
def test_fuzzed_streams_decode_in_pieces_and_at_a_limit_as_the_oracle(encoding, oracle_class):
    @settings(max_examples=40)
    @given(fuzz.decoder_cases(encoding))
    def check(case):
        limit = case.time_base_ns + case.limits[0] if case.limits else None
        for pieces in (case.pieces(), [case.payload]):
            assert_same_decoding(*decode_with_oracle(
                get_decoder(encoding, case.width, case.height),
                oracle_class(case.width, case.height), pieces, limit, case.time_base_ns))

    check()


@pytest.mark.parametrize('encoding, oracle_class', [
    ('libcaer', NaiveLibcaerDecoder), ('libcaer_cmp', NaiveLibcaerCmpDecoder)])
def test_fuzzed_packets_decode_whole_and_at_a_limit_as_the_oracle(encoding, oracle_class):
    @settings(max_examples=40)
    @given(fuzz.decoder_cases(encoding))
    def check(case):
        limit = case.time_base_ns + case.limits[0] if case.limits else None
        decoder = get_decoder(encoding, case.width, case.height)
        oracle = oracle_class(case.width, case.height)
        if limit is None:
            result = decoder.decode(case.payload, time_base_ns=case.time_base_ns)
            got = (result.events, False, len(case.payload))
        else:
            result, reached, consumed = decoder.decode_until(
                case.payload, limit, time_base_ns=case.time_base_ns)
            got = (result.events, reached, consumed)
        events, *rest = oracle.decode(case.payload, time_base_ns=case.time_base_ns,
                                      t_limit_ns=limit)
        np.testing.assert_array_equal(got[0], events)
        assert tuple(got[1:]) == tuple(rest)
        for name, value in oracle.counts.items():
            assert getattr(decoder.stats, name) == value, name

    check()
