"""Prophesee .raw files written with our encoder and read back in chunks."""

import re

import numpy as np
import pytest

from vibes_ros.core.codecs.evt2 import Evt2Encoder
from vibes_ros.core.codecs.evt3 import PARALLEL_MIN_BYTES, Evt3Encoder
from vibes_ros.core.codecs.raw_file import (
    RawFile, RawFileError, RawFileWarning, parse_resolution, sensor_of_header, write_raw_file)
from vibes_ros.core.events import EVENT_DTYPE, make_events


def random_events(seed, count=3000, width=1280, height=720):
    """Return time-ordered random events over two seconds."""
    rng = np.random.default_rng(seed)
    t = np.sort(rng.integers(0, 2_000_000, count)) * 1000
    return make_events(rng.integers(0, width, count), rng.integers(0, height, count),
                       rng.integers(0, 2, count), t)


@pytest.mark.parametrize('chunk_bytes', [2, 7, 1000, 1 << 20])
def test_written_file_reads_back_in_chunks(tmp_path, chunk_bytes):
    events = random_events(1)
    path = tmp_path / 'recording.raw'
    write_raw_file(path, Evt3Encoder(1280, 720).encode(events), 1280, 720)
    raw = RawFile(path)
    assert (raw.width, raw.height, raw.encoding) == (1280, 720, 'evt3')
    assert raw.header['format'] == 'EVT3;height=720;width=1280'
    chunks = list(raw.iter_chunks(chunk_bytes))
    np.testing.assert_array_equal(np.concatenate([c.events for c in chunks]), events)
    assert raw.stats.events == events.size


def test_header_of_a_camera_recording_is_parsed(tmp_path):
    events = random_events(2, width=640, height=480)
    header = ('% camera_integrator_name Prophesee\n% date 2023-03-29 16:37:46\n% evt 3.0\n'
              '% format EVT3;height=480;width=640\n% geometry 640x480\n'
              '% plugin_name hal_plugin_imx636_evk4\n% end\n')
    path = tmp_path / 'camera.raw'
    path.write_bytes(header.encode() + Evt3Encoder(640, 480).encode(events).tobytes())
    raw = RawFile(path)
    assert (raw.width, raw.height) == (640, 480)
    assert raw.header['date'] == '2023-03-29 16:37:46'
    np.testing.assert_array_equal(np.concatenate([c.events for c in raw.iter_chunks()]),
                                  events)


def test_geometry_alone_and_no_end_line_are_enough(tmp_path):
    events = random_events(3, count=50)
    path = tmp_path / 'old.raw'
    path.write_bytes(b'% evt 3.0\n% geometry 1280x720\n'
                     + Evt3Encoder(1280, 720).encode(events).tobytes())
    raw = RawFile(path)
    assert (raw.width, raw.height) == (1280, 720)
    np.testing.assert_array_equal(np.concatenate([c.events for c in raw.iter_chunks()]),
                                  events)


@pytest.mark.parametrize('header, match', [
    # the message quotes what the header states: the evt line as 'evt V', the format's name
    (b'% evt 2.1\n% geometry 640x480\n% end\n', "'evt 2.1' is not supported"),
    (b'% evt 2.0\n% format EVT3\n% geometry 640x480\n% end\n',
     "'EVT3 / evt 2.0' is not supported"),
    (b'% format EVT21;height=480;width=640\n% end\n', "'EVT21' is not supported"),
    (b'% geometry 640x480\n% end\n', 'names no event format'),
    (b'% evt 3.0\n% end\n', 'holds no events'),
    (b'% evt 3.0\n% format EVT3;height=abc;width=640\n% end\n', 'not two integers'),
    (b'% evt 3.0\n% geometry 0x480\n% end\n', 'sensor width'),
    (b'% evt 3.0\n% geometry 64\xff0x480\n% end\n', 'not ASCII'),
])
def test_malformed_or_unsupported_headers_are_clear_errors(tmp_path, header, match):
    path = tmp_path / 'bad.raw'
    path.write_bytes(header + b'\x00\x80')
    with pytest.raises(RawFileError, match=match):
        RawFile(path)


def test_long_non_ascii_header_line_is_quoted_in_the_error_up_to_40_bytes(tmp_path):
    line = b'% plugin_name hal_plugin_\xe9' + b'x' * 60 + b'\n'
    path = tmp_path / 'bad.raw'
    path.write_bytes(b'% evt 3.0\n' + line + b'% end\n')
    # a binary line is cut, not dumped whole into the message
    with pytest.raises(RawFileError, match=re.escape(f'{line[:40]!r} is not ASCII text')):
        RawFile(path)


def test_event_data_starting_with_a_percent_byte_after_the_end_line_is_data(tmp_path):
    # TIME_HIGH 0x025 is the word 0x8025: its first byte on disk is 0x25, b'%'
    t0 = (0x25 << 12) * 1000
    events = make_events([5, 6, 7], [6, 7, 8], [1, 0, 1], [t0, t0 + 1000, t0 + 2000])
    payload = Evt3Encoder(1280, 720).encode(events).tobytes()
    assert payload[:1] == b'%'
    path = tmp_path / 'percent.raw'
    write_raw_file(path, payload, 1280, 720)
    raw = RawFile(path)
    assert path.read_bytes()[raw.data_offset:] == payload
    np.testing.assert_array_equal(np.concatenate([c.events for c in raw.iter_chunks()]),
                                  events)


def test_event_data_starting_with_a_percent_byte_without_an_end_line_is_data(tmp_path):
    # Metavision 2 wrote no end line: a header line is '% ' and text, the byte '%' alone is data
    t0 = (0x25 << 12) * 1000
    events = make_events([5, 6, 7], [6, 7, 8], [1, 0, 1], [t0, t0 + 1000, t0 + 2000])
    payload = Evt3Encoder(1280, 720).encode(events).tobytes()
    header = b'% evt 3.0\n% geometry 1280x720\n'
    path = tmp_path / 'percent_no_end.raw'
    path.write_bytes(header + payload)
    raw = RawFile(path)
    assert raw.data_offset == len(header) and (raw.width, raw.height) == (1280, 720)
    np.testing.assert_array_equal(np.concatenate([c.events for c in raw.iter_chunks()]),
                                  events)


def test_evt2_file_is_decoded_as_evt2(tmp_path):
    events = random_events(8, count=500, width=640, height=480)
    path = tmp_path / 'evt2.raw'
    path.write_bytes(b'% evt 2.0\n% geometry 640x480\n% end\n'
                     + Evt2Encoder(640, 480).encode(events).tobytes())
    raw = RawFile(path)
    assert raw.encoding == 'evt2'
    np.testing.assert_array_equal(np.concatenate([c.events for c in raw.iter_chunks(1000)]),
                                  events)


def test_one_byte_chunks_are_allowed_and_pass_the_file_bytes_on(tmp_path):
    # 1 is the smallest chunk the reader accepts ('chunk_bytes must be >= 1')
    events = random_events(9, count=20)
    payload = Evt3Encoder(1280, 720).encode(events).tobytes()
    path = tmp_path / 'bytes.raw'
    write_raw_file(path, payload, 1280, 720)
    pieces = list(RawFile(path).iter_payload_chunks(1))
    assert [len(chunk) for chunk, _ in pieces] == [1] * len(payload)
    assert b''.join(chunk for chunk, _ in pieces) == payload
    np.testing.assert_array_equal(np.concatenate([r.events for _, r in pieces]), events)


def test_empty_data_section_yields_nothing(tmp_path):
    path = tmp_path / 'empty.raw'
    write_raw_file(path, b'', 1280, 720)
    assert list(RawFile(path).iter_chunks()) == []


def test_bad_chunk_size_is_rejected(tmp_path):
    path = tmp_path / 'empty.raw'
    write_raw_file(path, b'', 1280, 720)
    with pytest.raises(ValueError, match='chunk_bytes'):
        next(RawFile(path).iter_chunks(0))


def test_large_file_decoded_on_threads_gives_the_one_thread_result(tmp_path):
    events = random_events(5, count=200_000)
    path = tmp_path / 'large.raw'
    write_raw_file(path, Evt3Encoder(1280, 720).encode(events), 1280, 720)
    assert path.stat().st_size > 2 * PARALLEL_MIN_BYTES
    raw = RawFile(path)
    threaded = np.concatenate([c.events for c in raw.iter_chunks(threads=3)])
    threaded_stats = raw.stats
    one_thread = np.concatenate([c.events for c in raw.iter_chunks(threads=1)])
    np.testing.assert_array_equal(threaded, events)
    np.testing.assert_array_equal(one_thread, events)
    assert threaded_stats == raw.stats


def write_with_header(path, header_lines, events, width=1280, height=720):
    """Write ``events`` as EVT 3.0 after the ``%`` lines given (no size line unless given)."""
    header = ''.join(f'% {line}\n' for line in header_lines)
    path.write_bytes(header.encode() + Evt3Encoder(width, height).encode(events).tobytes())
    return path


@pytest.mark.parametrize('lines, size, sensor', [
    # Metavision 2.x, an IMX636 EVK4: no format and no geometry line.
    (['Date 2021-03-02 10:11:12', 'evt 3.0', 'integrator_name Prophesee',
      'plugin_name hal_plugin_imx636_evk4', 'serial_number 00050xyz', 'system_ID 49'],
     (1280, 720), 'IMX636'),
    (['evt 3.0', 'plugin_name hal_plugin_gen31_evk3'], (640, 480), 'Gen3.1'),
    (['evt 3.0', 'plugin_name hal_plugin_gen41_evk3'], (1280, 720), 'Gen4.1'),
    (['evt 3.0', 'plugin_name hal_plugin_gen4_fx3'], (1280, 720), 'Gen4'),
    (['evt 3.0', 'plugin_name hal_plugin_sony_imx637'], (640, 512), 'IMX637'),
    (['evt 3.0', 'system_ID 53'], (1280, 720), 'IMX646'),
    (['evt 3.0', 'system_ID 54'], (640, 512), 'IMX647'),
    (['evt 3.0', 'system_ID 64'], (320, 320), 'GenX320'),
    (['evt 3.0', 'system_ID 21'], (640, 480), 'Gen3'),
    # SYSTEMS_NAME "GEN 2 VGA CD EVK": VGA is 640x480
    (['evt 3.0', 'system_ID 20'], (640, 480), 'Gen2'),
    (['evt 3.0', 'generation 4.1'], (1280, 720), 'Gen4.1'),
    (['evt 3.0', 'sensor_generation 3.1'], (640, 480), 'Gen3.1'),
])
def test_size_from_the_sensor_the_header_names(tmp_path, lines, size, sensor):
    events = random_events(4, count=200, width=320, height=320)
    raw = RawFile(write_with_header(tmp_path / 'old.raw', lines + ['end'], events))
    assert (raw.width, raw.height) == size
    assert raw.size_source.startswith(f'sensor {sensor} (')
    np.testing.assert_array_equal(np.concatenate([c.events for c in raw.iter_chunks()]),
                                  events)


# openeb hal_psee_plugins/include/devices/utils/device_system_id.h (prophesee-ai/openeb):
# the SystemId values (0x80 is SYSTEM_FLAG_EVK_PROXY) grouped by systemid2version (2.0, 3.0,
# 3.1, 4.0, 4.1; 4.2 split by SYSTEMS_NAME into the IMX sensors; 320.0). EVK3D_SL (0x41, 4.1)
# is a structured-light kit and left out.
OPENEB_SYSTEM_IDS = {
    'Gen2': [0x14],
    'Gen3': [0x15, 0x17, 0x80 | 0x17, 0x19, 0x80 | 0x19, 0x1D, 0x21, 0x80 | 0x21],
    'Gen3.1': [0x1C, 0x22, 0x80 | 0x22, 0x29, 0x23, 0x28],
    'Gen4': [0x1A, 0x80 | 0x1A, 0x20, 0x1E, 0x1F],
    'Gen4.1': [0x27, 0x30],
    'IMX636': [0x31, 0x32, 0x3A], 'IMX637': [0x34], 'IMX646': [0x35], 'IMX647': [0x36],
    'GenX320': [0x40],
}


@pytest.mark.parametrize('system_id, sensor', [
    (system_id, sensor) for sensor, ids in OPENEB_SYSTEM_IDS.items() for system_id in ids])
def test_system_id_names_the_sensor_openeb_gives_it(system_id, sensor):
    # Metavision writes the id in decimal
    header = {'evt': '3.0', 'system_ID': str(system_id)}
    assert sensor_of_header(header) == (sensor, f'system_ID {system_id}')


def test_stated_size_wins_over_the_named_sensor(tmp_path):
    lines = ['evt 3.0', 'format EVT3;height=512;width=640', 'plugin_name hal_plugin_imx636_evk4']
    raw = RawFile(write_with_header(tmp_path / 'crop.raw', lines, random_events(5, 10, 640, 512)))
    assert (raw.width, raw.height, raw.size_source) == (640, 512, 'header format')


def test_size_line_without_a_height_gives_way_to_the_next_size_line(tmp_path):
    lines = ['evt 3.0', 'format EVT3;width=1280', 'geometry 640x512']
    raw = RawFile(write_with_header(tmp_path / 'half.raw', lines, random_events(5, 10, 640, 512)))
    assert (raw.width, raw.height, raw.size_source) == (640, 512, 'header geometry')


def test_unknown_sensor_takes_the_largest_coordinates_with_a_warning(tmp_path):
    events = random_events(6, count=400, width=100, height=50)
    lines = ['evt 3.0', 'plugin_name hal_plugin_prophesee', 'generation 4.2']
    path = write_with_header(tmp_path / 'guess.raw', lines, events)
    with pytest.warns(RawFileWarning, match='largest coordinates'):
        raw = RawFile(path)
    expected = (int(events['x'].max()) + 1, int(events['y'].max()) + 1)
    assert (raw.width, raw.height, raw.size_source) == (*expected, 'largest coordinates')
    np.testing.assert_array_equal(np.concatenate([c.events for c in raw.iter_chunks()]),
                                  events)


def test_size_guess_warning_points_at_the_code_that_opened_the_file(tmp_path):
    lines = ['evt 3.0', 'plugin_name hal_plugin_prophesee']
    path = write_with_header(tmp_path / 'guess.raw', lines, random_events(6, 20, 100, 50))
    with pytest.warns(RawFileWarning) as record:
        RawFile(path)
    assert record[0].filename == __file__


def test_given_resolution_overrides_the_header_and_drops_what_lies_outside(tmp_path):
    events = random_events(7, count=300)
    path = tmp_path / 'recording.raw'
    write_raw_file(path, Evt3Encoder(1280, 720).encode(events), 1280, 720)
    raw = RawFile(path, resolution=(640, 480))
    assert (raw.width, raw.height, raw.size_source) == (640, 480, 'resolution given')
    decoded = np.concatenate([c.events for c in raw.iter_chunks()])
    inside = (events['x'] < 640) & (events['y'] < 480)
    np.testing.assert_array_equal(decoded, events[inside])
    assert raw.stats.out_of_range == int(np.count_nonzero(~inside))


@pytest.mark.parametrize('text, expected', [
    ('1280x720', (1280, 720)), (' 640 x 480 ', (640, 480))])
def test_resolution_text_is_parsed(text, expected):
    assert parse_resolution(text) == expected


def test_resolution_up_to_what_uint16_addresses_reach_is_accepted():
    # x and y of an event are uint16: 65536 columns and rows are the most they can address
    largest = int(np.iinfo(EVENT_DTYPE['x']).max) + 1
    assert largest == int(np.iinfo(EVENT_DTYPE['y']).max) + 1 == 65536
    assert parse_resolution(f'{largest}x{largest}') == (largest, largest)
    for text in (f'{largest + 1}x720', f'1280x{largest + 1}'):
        with pytest.raises(ValueError, match='must be an integer in 1..65536'):
            parse_resolution(text)


@pytest.mark.parametrize('text', ['', '1280', '1280x', 'axb', '0x720', '1280x720x3'])
def test_bad_resolution_text_is_a_clear_error(text):
    with pytest.raises(ValueError, match='resolution|must be an integer'):
        parse_resolution(text)


def test_real_gen3_header_without_size_or_end_is_read_as_vga(shared_data):
    raw = RawFile(shared_data / 'evt2_gen3_grass' / 'evt2.raw')
    assert (raw.encoding, raw.width, raw.height) == ('evt2', 640, 480)
    assert raw.size_source == 'sensor Gen3 (plugin_name hal_plugin_gen3_fx3)'
    assert raw.header['system_ID'] == '21'
