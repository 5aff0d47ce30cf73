"""EVT 3.0 words shifted in place decode to what decoding and then compensating give."""

import numpy as np
import pytest

from naive.compensation import compensate
from vibes_ros.bench.decode import golden_payload, vibrating_scene_events
from vibes_ros.core.codecs.evt3 import Evt3Decoder, Evt3Encoder
from vibes_ros.core.compensation_evt3 import Evt3Shifter

WIDTH, HEIGHT = 1280, 720
PLANE = np.array([[3.1, -2.2, 1.7, 2.5], [0.3, 0.1, -0.2, 0.4]])
MOTION = (123_000, 0.4, 2 * np.pi * 60.0)    # t_ref ns, theta_ref, omega


def decoded_then_compensated(payload, time_base_ns=0):
    events = Evt3Decoder(WIDTH, HEIGHT, threads=1).decode(payload, time_base_ns).events
    # the numpy oracle, sin and cos for every event
    return compensate(events, *MOTION, PLANE[None, None], WIDTH, HEIGHT)[0]


def shifted_then_decoded(parts, time_base_ns=0):
    shifter = Evt3Shifter(WIDTH, HEIGHT)
    decoder = Evt3Decoder(WIDTH, HEIGHT, threads=1)
    events = [decoder.decode(shifter.shift(part, time_base_ns, *MOTION, PLANE),
                             time_base_ns).events for part in parts]
    return np.concatenate(events), shifter


@pytest.mark.parametrize('pieces', [1, 7])
def test_a_vibrating_stream_shifted_in_its_words_equals_the_event_path(pieces):
    payload = Evt3Encoder(WIDTH, HEIGHT).encode(
        vibrating_scene_events(100_000, np.random.default_rng(2)))
    cuts = np.linspace(0, payload.size // 2, pieces + 1).astype(int) * 2
    parts = [payload[a:b] for a, b in zip(cuts[:-1], cuts[1:])]
    expected = decoded_then_compensated(payload, 5_000_000)
    shifted, shifter = shifted_then_decoded(parts, 5_000_000)
    np.testing.assert_array_equal(shifted, expected)
    # vectors crossed the left, right, top and bottom borders here: their events were dropped
    assert shifter.dropped == 100_000 - len(expected) > 0


def test_the_real_recording_with_triggers_and_back_steps_equals_the_event_path():
    payload = golden_payload()
    if payload is None:
        pytest.skip('the test recording is not shipped')
    payload = payload[:payload.size - payload.size % 2]
    shifted, _ = shifted_then_decoded([payload])
    np.testing.assert_array_equal(shifted, decoded_then_compensated(payload))
    original = Evt3Decoder(WIDTH, HEIGHT, threads=1).decode(payload).triggers
    shifter = Evt3Shifter(WIDTH, HEIGHT)
    triggers = Evt3Decoder(WIDTH, HEIGHT, threads=1).decode(
        shifter.shift(payload, 0, *MOTION, PLANE)).triggers
    np.testing.assert_array_equal(triggers, original)


def test_an_odd_payload_is_a_clear_error():
    with pytest.raises(ValueError, match='16-bit words'):
        Evt3Shifter(WIDTH, HEIGHT).shift(np.zeros(3, np.uint8), 0, *MOTION, PLANE)
