"""Prophesee .raw files written with our encoder and read back in chunks."""

import numpy as np
import pytest

from vibes_ros.core.codecs.evt3 import PARALLEL_MIN_BYTES, Evt3Encoder
from vibes_ros.core.codecs.raw_file import (
    RawFile, RawFileError, RawFileWarning, parse_resolution, write_raw_file)
from vibes_ros.core.events import make_events


def random_events(seed, count=3000, width=1280, height=720):
    """Return time-ordered random events over two seconds."""
    rng = np.random.default_rng(seed)
    t = np.sort(rng.integers(0, 2_000_000, count)) * 1000
    return make_events(rng.integers(0, width, count), rng.integers(0, height, count),
                       rng.integers(0, 2, count), t)


@pytest.mark.parametrize('chunk_bytes', [1, 7, 1000, 1 << 20])
def test_written_file_reads_back_in_chunks(tmp_path, chunk_bytes):
    events = random_events(1)
    path = tmp_path / 'recording.raw'
    write_raw_file(path, Evt3Encoder(1280, 720).encode(events), 1280, 720)
    raw = RawFile(path)
    assert (raw.width, raw.height, raw.encoding) == (1280, 720, 'evt3')
    assert raw.header['format'] == 'EVT3;height=720;width=1280'
    chunks = list(raw.iter_chunks(chunk_bytes if chunk_bytes > 1 else 2))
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
    (b'% evt 2.1\n% geometry 640x480\n% end\n', 'not supported'),
    (b'% evt 2.0\n% format EVT3\n% geometry 640x480\n% end\n', 'not supported'),
    (b'% format EVT21;height=480;width=640\n% end\n', 'not supported'),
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


def test_stated_size_wins_over_the_named_sensor(tmp_path):
    lines = ['evt 3.0', 'format EVT3;height=512;width=640', 'plugin_name hal_plugin_imx636_evk4']
    raw = RawFile(write_with_header(tmp_path / 'crop.raw', lines, random_events(5, 10, 640, 512)))
    assert (raw.width, raw.height, raw.size_source) == (640, 512, 'header format')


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


@pytest.mark.parametrize('text', ['', '1280', '1280x', 'axb', '0x720', '1280x720x3'])
def test_bad_resolution_text_is_a_clear_error(text):
    with pytest.raises(ValueError, match='resolution|must be an integer'):
        parse_resolution(text)


def test_real_gen3_header_without_size_or_end_is_read_as_vga(shared_data):
    raw = RawFile(shared_data / 'evt2_gen3_grass' / 'evt2.raw')
    assert (raw.encoding, raw.width, raw.height) == ('evt2', 640, 480)
    assert raw.size_source == 'sensor Gen3 (plugin_name hal_plugin_gen3_fx3)'
    assert raw.header['system_ID'] == '21'
