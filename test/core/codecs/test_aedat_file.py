"""AEDAT 4.0 files through the aedat package: the real DVXplorer recording, IMU, bad input."""

import numpy as np
import pytest

from vibes_ros.core.codecs.aedat_file import AedatFile, AedatFileError, GRAVITY_M_S2, imu_rate_hz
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
