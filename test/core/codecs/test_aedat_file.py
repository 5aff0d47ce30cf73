"""AEDAT 4.0 files through the aedat package: the real DVXplorer recording, IMU, bad input."""

import struct

import aedat
import numpy as np
import pytest
import scipy.constants

from vibes_ros.core.codecs.aedat_file import (AedatFile, AedatFileError, GRAVITY_M_S2, IMU_DTYPE,
                                              imu_rate_hz)
from vibes_ros.core.codecs.raw_file import DEFAULT_CHUNK_BYTES
from vibes_ros.core.events import EVENT_DTYPE
from vibes_ros.core.recordings import open_recording

# ../shared/data/README.md: aedat4_dvxplorer/sample.aedat4, checked by two independent decoders.
EVENTS = 111_954
ON = 55_023
T_US = (1_605_537_493_718_345, 1_605_537_494_308_262)
SUM_T_US = 179_746_344_603_429_281_628
SUM_X = 18_342_405
SUM_Y = 15_105_898


@pytest.fixture(scope='module')
def sample(shared_data):
    return shared_data / 'aedat4_dvxplorer' / 'sample.aedat4'


MAGIC = b'#!AER-DAT4.0\r\n'


def _rebuild(sample, path, *, keep_imu=True, copies=1):
    """Write ``sample`` again to ``path``: its packets ``copies`` times, without the data table.

    AEDAT 4.0 (iniVation's format; the aedat package's flatbuffers/ioheader.fbs): the magic line,
    a u32 size, the IOHeader flatbuffer (compression, file_data_position, description XML), then
    packets of i32 stream id, u32 size and the compressed flatbuffer; file_data_position -1 says
    there is no data table, so a reader reads packets to the end. ``keep_imu=False`` drops the IMU
    stream: its node of the description becomes an XML comment and its packets go.
    """
    data = sample.read_bytes()
    assert data.startswith(MAGIC)
    size = struct.unpack_from('<I', data, len(MAGIC))[0]
    header = bytearray(data[len(MAGIC) + 4:len(MAGIC) + 4 + size])
    table = struct.unpack_from('<I', header, 0)[0]
    vtable = table - struct.unpack_from('<i', header, table)[0]
    position_field, description_field = struct.unpack_from('<HH', header, vtable + 6)
    table_position = struct.unpack_from('<q', header, table + position_field)[0]
    struct.pack_into('<q', header, table + position_field, -1)
    text = table + description_field
    text += struct.unpack_from('<I', header, text)[0]
    start = text + 4
    end = start + struct.unpack_from('<I', header, text)[0]
    description = header[start:end].decode()
    imu_stream = None
    if not keep_imu:
        node = description.index('IMUS')
        node_start = description.rindex('<node name="', 0, node)
        imu_stream = int(description[node_start + 12:description.index('"', node_start + 12)])
        node_end = description.index('</node>', description.index('</node>', node) + 7) + 7
        block = '<!--' + ' ' * (node_end - node_start - 7) + '-->'
        header[start:end] = (description[:node_start] + block + description[node_end:]).encode()
    packets, at = [], len(MAGIC) + 4 + size
    while at < table_position:
        stream, length = struct.unpack_from('<iI', data, at)
        if stream != imu_stream:
            packets.append(data[at:at + 8 + length])
        at += 8 + length
    assert at == table_position
    path.write_bytes(MAGIC + struct.pack('<I', size) + bytes(header) + b''.join(packets) * copies)
    return path


def _event_packet_sizes(path):
    """Return the number of events of each events packet, read with the aedat package alone."""
    return [packet['events'].size for packet in aedat.Decoder(str(path)) if 'events' in packet]


def _expected_chunk_sizes(packet_sizes, chunk_bytes):
    """Chunk sizes by the documented rule: packets join a chunk until it holds chunk_bytes."""
    sizes, count = [], 0
    for size in packet_sizes:
        count += size
        if count * EVENT_DTYPE.itemsize >= chunk_bytes:
            sizes.append(count)
            count = 0
    return sizes + [count] if count else sizes


@pytest.mark.parametrize('chunk_bytes', [1, 1 << 16, 1 << 30])
def test_real_dvxplorer_file_gives_the_readme_checksums(sample, chunk_bytes):
    recording = open_recording(sample)
    assert isinstance(recording, AedatFile)
    size = (recording.width, recording.height, recording.size_source)
    assert size == (320, 240, 'events stream')
    chunks = list(recording.iter_chunks(chunk_bytes))
    events = np.concatenate([chunk.events for chunk in chunks])
    assert (events.size, int(np.count_nonzero(events['p'] == 1))) == (EVENTS, ON)
    assert sum(events['t'].tolist()) == SUM_T_US * 1000
    assert (int(events['x'].astype(np.int64).sum()), int(events['y'].astype(np.int64).sum())) \
        == (SUM_X, SUM_Y)
    assert (events['t'][0] // 1000, events['t'][-1] // 1000) == T_US
    assert np.all(np.diff(events['t']) >= 0)
    assert recording.stats.events == EVENTS and recording.stats.backsteps == 0
    assert (len(chunks) == 1) == (chunk_bytes > EVENTS * 16)
    assert all(chunk.triggers.size == 0 for chunk in chunks)


def test_imu_samples_in_si_units(sample):
    recording = AedatFile(sample)
    imu = recording.imu()
    assert recording.has_imu and imu.size == 475
    assert np.all(np.diff(imu['t']) > 0)
    assert T_US[0] * 1000 < imu['t'][0] < imu['t'][-1] < T_US[1] * 1000
    assert 780 < imu_rate_hz(imu) < 830  # the README's "about 800 Hz"
    # A still camera: the accelerometer reads about 1 g, the gyroscope almost nothing.
    gravity = np.linalg.norm(np.stack([imu['ax'], imu['ay'], imu['az']]), axis=0)
    assert np.median(gravity) == pytest.approx(GRAVITY_M_S2, rel=0.1)
    assert np.all(np.abs(imu[['gx', 'gy', 'gz']].tolist()) < 0.5)


def test_given_resolution_drops_and_counts_what_lies_outside(sample):
    recording = AedatFile(sample, resolution=(160, 120))
    events = np.concatenate([chunk.events for chunk in recording.iter_chunks()])
    assert events['x'].max() < 160 and events['y'].max() < 120
    assert recording.stats.events + recording.stats.out_of_range == EVENTS
    assert recording.size_source == 'resolution given'


@pytest.mark.parametrize('content', [b'', b'#!AER-DAT4.0\r\n' + bytes(30), b'not aedat at all'])
def test_broken_files_are_clear_errors(tmp_path, content):
    path = tmp_path / 'broken.aedat4'
    path.write_bytes(content)
    with pytest.raises(AedatFileError, match='broken.aedat4'):
        recording = AedatFile(path)
        list(recording.iter_chunks())


def test_truncated_real_file_fails_clearly_or_yields_what_it_holds(sample, tmp_path):
    path = tmp_path / 'cut.aedat4'
    path.write_bytes(sample.read_bytes()[:400_000])
    try:
        recording = AedatFile(path)
        events = np.concatenate([chunk.events for chunk in recording.iter_chunks()])
    except AedatFileError as error:
        assert 'cut.aedat4' in str(error)
    else:
        assert 0 < events.size < EVENTS


def test_standard_gravity_is_the_defined_value():
    # 9.80665 m/s^2 exactly, by definition (3rd CGPM, 1901), as scipy.constants.g holds it
    assert GRAVITY_M_S2 == scipy.constants.g == 9.80665


def test_imu_samples_are_the_stored_records_in_si_units(sample):
    # dv-processing documents AEDAT 4 IMU records as Unix us, g (9.81 m/s^2), deg/s and deg C
    stored = np.concatenate([packet['imus'] for packet in aedat.Decoder(str(sample))
                             if 'imus' in packet])
    imu = AedatFile(sample).imu()
    # float32 records, converted in float64: exact to float64 rounding
    assert imu.dtype == IMU_DTYPE and imu.size == stored.size
    assert np.array_equal(imu['t'], stored['t'].astype(np.int64) * 1000)
    for axis in 'xyz':
        accelerometer = stored[f'accelerometer_{axis}'].astype(np.float64)
        gyroscope = stored[f'gyroscope_{axis}'].astype(np.float64)
        np.testing.assert_allclose(imu[f'a{axis}'], accelerometer * 9.80665, rtol=1e-15)
        np.testing.assert_allclose(imu[f'g{axis}'], gyroscope * np.pi / 180, rtol=1e-15)
    np.testing.assert_array_equal(imu['temperature'], stored['temperature'])


def test_file_without_imu_stream_has_no_imu_samples(sample, tmp_path):
    path = _rebuild(sample, tmp_path / 'no_imu.aedat4', keep_imu=False)
    streams = sorted(stream['type'] for stream in aedat.Decoder(str(path)).id_to_stream().values())
    assert streams == ['events', 'triggers']
    recording = AedatFile(path)
    assert recording.has_imu is False
    imu = recording.imu()
    assert imu.dtype == IMU_DTYPE and imu.size == 0
    events = np.concatenate([chunk.events for chunk in recording.iter_chunks()])
    assert events.size == EVENTS


def test_sensor_size_limit_is_the_event_coordinate_range(sample):
    # x and y are uint16 in the event model: a sensor has at most 65536 columns and rows
    limit = int(np.iinfo(EVENT_DTYPE['x']).max) + 1
    assert limit == int(np.iinfo(EVENT_DTYPE['y']).max) + 1 == 65536
    recording = AedatFile(sample, resolution=(limit, limit))
    assert (recording.width, recording.height) == (limit, limit)
    for resolution in [(limit + 1, 240), (320, limit + 1), (0, 240), (320, 0)]:
        with pytest.raises(AedatFileError, match='sample.aedat4: sensor'):
            AedatFile(sample, resolution=resolution)


def test_chunks_close_as_soon_as_they_hold_chunk_bytes(sample):
    packet_sizes = _event_packet_sizes(sample)
    assert sum(packet_sizes) == EVENTS
    recording = AedatFile(sample)
    # chunk_bytes exactly one packet's events, and one event more, for the first packets
    for size in packet_sizes[:4]:
        for chunk_bytes in (size * EVENT_DTYPE.itemsize, (size + 1) * EVENT_DTYPE.itemsize):
            sizes = [chunk.events.size for chunk in recording.iter_chunks(chunk_bytes)]
            assert sizes == _expected_chunk_sizes(packet_sizes, chunk_bytes), chunk_bytes


def test_default_chunk_size_is_the_raw_file_default(sample, tmp_path):
    # three copies of the recording's packets: 335,862 events, 5.4 MB, over two 2 MiB chunks
    path = _rebuild(sample, tmp_path / 'three.aedat4', copies=3)
    packet_sizes = _event_packet_sizes(path)
    assert sum(packet_sizes) == 3 * EVENTS and DEFAULT_CHUNK_BYTES == 1 << 21
    sizes = [chunk.events.size for chunk in AedatFile(path).iter_chunks()]
    assert sizes == _expected_chunk_sizes(packet_sizes, DEFAULT_CHUNK_BYTES)
    assert len(sizes) == 3 and sizes[0] * EVENT_DTYPE.itemsize >= DEFAULT_CHUNK_BYTES


def _imu_at(times_ns):
    imu = np.zeros(len(times_ns), dtype=IMU_DTYPE)
    imu['t'] = times_ns
    return imu


@pytest.mark.parametrize('times_ns, rate', [
    ([0, 1_000_000], 1000.0),                      # two samples: one interval of 1 ms
    ([0, 1_000_000, 2_000_000], 1000.0),           # n - 1 intervals over the whole span
    ([0, 0, 1_000_000], 2000.0),                   # a repeated first time still spans 1 ms
    ([0, 1_000_000, 1_000_000], 2000.0),           # a repeated last time too
    ([5, 250_005, 500_005, 2_000_005], 1500.0),    # uneven steps: 3 intervals in 2 ms
])
def test_imu_rate_is_intervals_over_the_span(times_ns, rate):
    assert imu_rate_hz(_imu_at(times_ns)) == pytest.approx(rate, rel=1e-12)


@pytest.mark.parametrize('times_ns', [[], [7], [7, 7], [7, 7, 7]])
def test_imu_rate_is_nan_without_a_time_span(times_ns):
    assert np.isnan(imu_rate_hz(_imu_at(times_ns)))
