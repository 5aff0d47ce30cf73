"""EVT 3.0 words shifted in place decode to what decoding and then compensating give."""

import numpy as np
import pytest

from naive.compensation import compensate
from vibes_ros.bench.decode import golden_payload, vibrating_scene_events
from vibes_ros.core.codecs import evt3_words as words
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


def test_a_sensor_without_a_row_off_it_is_a_clear_error():
    for height in (0, 2048):
        with pytest.raises(ValueError, match='1 to 2047 rows'):
            Evt3Shifter(WIDTH, height)
    assert [Evt3Shifter(WIDTH, height).height for height in (1, 2047)] == [1, 2047]


def stream(*pairs):
    """Return the bytes of EVT 3.0 words given as (code, value) pairs."""
    return np.array([(code << words.CODE_SHIFT) | value for code, value in pairs],
                    '<u2').view(np.uint8)


ON = 1 << words.ADDRESS_BITS       # the polarity bit of ADDR_X and VECT_BASE_X


def test_with_no_motion_a_minimal_stream_is_rewritten_word_for_word():
    # the first row (1) and the first base (1, polarity 1) are written: nothing came before
    payload = stream((words.TIME_HIGH, 5), (words.TIME_LOW, 7), (words.ADDR_Y, 1),
                     (words.VECT_BASE_X, ON | 1), (words.VECT_12, 0xFFF), (words.ADDR_X, ON | 30),
                     (words.TIME_LOW, 8), (words.ADDR_X, 31), (words.VECT_BASE_X, 40),
                     (words.VECT_8, 0x81))
    out = Evt3Shifter(64, 48).shift(payload, 0, 0, 0.0, 0.0, np.zeros((1, 4)))
    np.testing.assert_array_equal(out, payload)


@pytest.mark.parametrize('displacement, base, moved', [(3.0, 3, 0), (-3.0, 49, 52)])
def test_a_vector_shifted_exactly_onto_either_edge_stays_one_word(displacement, base, moved):
    # d = (displacement, 0) px at every time (the cosine term at omega 0): a vector of columns
    # base..base + 11 lands on 0..11 or 52..63 of a 64-column sensor
    plane = np.array([[0.0, displacement, 0.0, 0.0]])
    head = ((words.TIME_HIGH, 5), (words.TIME_LOW, 7), (words.ADDR_Y, 10))
    payload = stream(*head, (words.VECT_BASE_X, ON | base), (words.VECT_12, 0xFFF))
    out = Evt3Shifter(64, 48).shift(payload, 0, 0, 0.0, 0.0, plane)
    np.testing.assert_array_equal(out, stream(*head, (words.VECT_BASE_X, ON | moved),
                                              (words.VECT_12, 0xFFF)))


def test_a_dropped_last_event_of_a_time_gets_its_stand_in_before_the_clock_moves():
    # every event moves by -3 columns: columns 1 and 2 leave the sensor
    plane = np.array([[0.0, 3.0, 0.0, 0.0]])
    x, y, low = words.ADDR_X, words.ADDR_Y, words.TIME_LOW
    payload = stream((words.TIME_HIGH, 5), (low, 7), (y, 10), (x, 20), (low, 8), (x, 1),
                     (low, 9), (x, 2), (x, 21), (low, 6), (x, 22))
    out = Evt3Shifter(64, 48).shift(payload, 0, 0, 0.0, 0.0, plane)
    np.testing.assert_array_equal(out, stream(
        (words.TIME_HIGH, 5), (low, 7), (y, 10), (x, 17), (low, 8),
        (y, 2047), (x, 0), (low, 9),    # 1 was the last event of 8 us: its stand-in
        (y, 10), (x, 18),               # 2 was not (21 came after it): none
        (low, 6), (x, 19)))             # the clock steps back: 22 is held at 9 us
    decoder = Evt3Decoder(64, 48, threads=1)
    times = decoder.decode(out).events['t'].tolist()
    assert times == [(5 << 12 | 7) * 1000] + [(5 << 12 | 9) * 1000] * 2
    assert decoder.stats.out_of_range == 1       # the stand-in


def test_an_odd_payload_is_a_clear_error():
    with pytest.raises(ValueError, match='16-bit words'):
        Evt3Shifter(WIDTH, HEIGHT).shift(np.zeros(3, np.uint8), 0, *MOTION, PLANE)


def random_words(rng, count, width, height):
    """Return EVT 3.0 words of every type in random order, addresses near and past the edges.

    The clock steps forward, back a little (jitter, up to exactly the tolerance) and back a lot
    (a wrap of its 24 bits); the stream starts mid-way: events and triggers come before the
    row, the vector base, any time word, and between the first TIME_HIGH and a TIME_LOW.
    """
    preamble = [(words.ADDR_X, 5), (words.VECT_BASE_X, 3), (words.VECT_12, 0xFFF),
                (words.ADDR_Y, 10), (words.TIME_LOW, 100), (words.ADDR_X, 7),
                (words.VECT_12, 0x0F0), (words.EXT_TRIGGER, 0x001), (words.TIME_HIGH, 3000),
                (words.ADDR_X, 9), (words.VECT_8, 0xFF), (words.EXT_TRIGGER, 0x101),
                (words.TIME_LOW, 200)]
    codes = rng.choice([words.ADDR_Y, words.ADDR_X, words.VECT_BASE_X, words.VECT_12,
                        words.VECT_8, words.TIME_LOW, words.TIME_HIGH, words.EXT_TRIGGER,
                        words.OTHERS, words.CONTINUED_4, words.CONTINUED_12, 0x1, 0x9],
                       size=count, p=[0.12, 0.25, 0.1, 0.12, 0.08, 0.12, 0.07, 0.04, 0.03,
                                      0.02, 0.02, 0.015, 0.015])
    high = 3000
    values = np.zeros(count, np.int64)
    for index, code in enumerate(codes):
        polarity = int(rng.integers(0, 2)) << words.ADDRESS_BITS
        if code == words.ADDR_Y:
            system = polarity if rng.random() < 0.1 else 0     # bit 11: the system type
            values[index] = int(rng.integers(0, min(height + 6, words.ADDRESS_LIMIT))) | system
        elif code in (words.ADDR_X, words.VECT_BASE_X):
            values[index] = int(rng.integers(0, width + 6)) | polarity
        elif code == words.TIME_HIGH:
            step = rng.choice([1, 0, -3, -10, -11, -3000])     # on, jitter, a wrap
            high = (high + int(step)) % (1 << words.TIME_WORD_BITS)
            values[index] = high
        else:
            values[index] = int(rng.integers(0, 1 << words.TIME_WORD_BITS))
    codes = np.concatenate([[code for code, _ in preamble], codes]).astype(np.int64)
    values = np.concatenate([[value for _, value in preamble], values])
    return ((codes << words.CODE_SHIFT) | values).astype('<u2').view(np.uint8)


def events_held(payload):
    """Return how many events the CD words of ``payload`` hold (ADDR_X 1, a vector its bits)."""
    data = payload.view('<u2').astype(np.int64)
    code, value = data >> words.CODE_SHIFT, data & words.TIME_WORD_MASK
    bits = np.array([bin(mask).count('1') for mask in range(1 << words.VECT_12_WIDTH)])
    return int((code == words.ADDR_X).sum() + bits[value[code == words.VECT_12]].sum()
               + bits[value[code == words.VECT_8] & 0xFF].sum())


@pytest.mark.parametrize('seed, height', [(0, 48), (1, 48), (2, 48), (3, 2047)])
def test_random_words_of_every_type_shift_as_the_event_path_in_any_pieces(seed, height):
    # 2047 rows: the tallest sensor whose words leave a row (2047) off it for a stand-in
    rng = np.random.default_rng(seed)
    width = 64
    payload = random_words(rng, 20_000, width, height)
    decoder = Evt3Decoder(width, height, threads=1)
    decoded = decoder.decode(payload, 7_000_000)
    expected = compensate(decoded.events, *MOTION, PLANE[None, None], width, height)[0]
    assert len(expected) > 1000 and len(decoded.triggers) > 100
    cuts = np.sort(rng.choice(np.arange(1, payload.size // 2), 9, replace=False)) * 2
    parts = np.split(payload, cuts)
    shifter = Evt3Shifter(width, height)
    out = Evt3Decoder(width, height, threads=1)
    shifted = [out.decode(shifter.shift(part, 7_000_000, *MOTION, PLANE), 7_000_000)
               for part in parts]
    np.testing.assert_array_equal(np.concatenate([part.events for part in shifted]), expected)
    np.testing.assert_array_equal(np.concatenate([part.triggers for part in shifted]),
                                  decoded.triggers)
    # every event a word held was written or counted
    assert shifter.dropped == events_held(payload) - len(expected)
    # and the words written do not depend on where the payload was cut
    whole = Evt3Shifter(width, height).shift(payload, 7_000_000, *MOTION, PLANE)
    again = Evt3Shifter(width, height)
    np.testing.assert_array_equal(
        np.concatenate([again.shift(part, 7_000_000, *MOTION, PLANE) for part in parts]), whole)
