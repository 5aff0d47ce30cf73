"""iniVation AEDAT 4.0 recordings (DAVIS, DVXplorer cameras; DV software), read with ``aedat``.

The ``aedat`` package (PyPI, a Rust decoder) parses the container, its LZ4/Zstd compression and
the flatbuffers inside; this module turns its packets into the package's event model. The
sensor size is the events stream's (``resolution`` overrides it). Events outside the sensor are
dropped and back-stepping times held, counted in ``stats`` like the decoders do; IMU samples
come apart as :data:`IMU_DTYPE` (SI units). Frames and triggers are not read.
"""

import math
import pathlib

import numpy as np

from vibes_ros.core.codecs.base import DecodeResult, DecoderStats, EventGate, check_geometry
from vibes_ros.core.codecs.raw_file import DEFAULT_CHUNK_BYTES
from vibes_ros.core.events import EVENT_DTYPE, NS_PER_US, empty_triggers

#: Standard gravity: AEDAT stores acceleration in g.
GRAVITY_M_S2 = 9.80665

#: One IMU sample: time in ns, acceleration in m/s^2, angular rate in rad/s, temperature in C.
IMU_DTYPE = np.dtype([('t', '<i8'), ('ax', '<f8'), ('ay', '<f8'), ('az', '<f8'),
                      ('gx', '<f8'), ('gy', '<f8'), ('gz', '<f8'), ('temperature', '<f8')])


class AedatFileError(ValueError):
    """An AEDAT 4.0 file that cannot be read or holds no events stream."""


def _is_reader_failure(error):
    """Return whether ``error`` is the reader failing on the file, not the user interrupting.

    The Rust decoder raises plain exceptions, and for some malformed files a PanicException,
    which derives from BaseException.
    """
    return not isinstance(error, (KeyboardInterrupt, SystemExit, GeneratorExit))


def _decoder(path):
    """Return an ``aedat.Decoder`` of ``path``, its failures as AedatFileError."""
    import aedat
    try:
        return aedat.Decoder(str(path))
    except BaseException as error:
        if not _is_reader_failure(error):
            raise
        raise AedatFileError(f'{path}: not a readable AEDAT 4.0 file: {error}') from error


def _imu_samples(samples):
    """Return AEDAT IMU records (g, deg/s, us) as an IMU_DTYPE array."""
    imu = np.empty(samples.size, dtype=IMU_DTYPE)
    imu['t'] = samples['t'].astype(np.int64) * NS_PER_US
    # the records are float32: convert in float64, the IMU fields' precision
    for axis in 'xyz':
        imu[f'a{axis}'] = samples[f'accelerometer_{axis}'].astype(np.float64) * GRAVITY_M_S2
        imu[f'g{axis}'] = np.radians(samples[f'gyroscope_{axis}'].astype(np.float64))
    imu['temperature'] = samples['temperature']
    return imu


class AedatFile:
    """An AEDAT 4.0 recording with the interface of RawFile (``iter_chunks``, ``stats``)."""

    kind = 'aedat4'
    encoding = 'aedat4'

    def __init__(self, path, resolution=None):
        """Open ``path`` and find its events stream (raise AedatFileError if it has none)."""
        self.path = pathlib.Path(path)
        streams = _decoder(self.path).id_to_stream()
        events = [stream for stream in streams.values() if stream.get('type') == 'events']
        if not events:
            kinds = sorted({stream.get('type', '?') for stream in streams.values()})
            message = f'{self.path}: no events stream in the file (streams: {", ".join(kinds)})'
            raise AedatFileError(message)
        #: Whether the file has an IMU stream.
        self.has_imu = any(stream.get('type') == 'imus' for stream in streams.values())
        if resolution is not None:
            size, self.size_source = tuple(resolution), 'resolution given'
        else:
            size, self.size_source = (events[0]['width'], events[0]['height']), 'events stream'
        try:
            self.width, self.height = check_geometry(*size, 1 << 16, 1 << 16)
        except ValueError as error:
            raise AedatFileError(f'{self.path}: {error}') from error
        #: Counters of the last :meth:`iter_chunks` pass (a DecoderStats), None before one.
        self.stats = None

    def _packets(self):
        """Yield the decoder's packets; a failure in mid-file becomes AedatFileError."""
        packets = iter(_decoder(self.path))
        while True:
            try:
                packet = next(packets)
            except StopIteration:
                return
            except BaseException as error:
                if not _is_reader_failure(error):
                    raise
                raise AedatFileError(f'{self.path}: {error}') from error
            yield packet

    def iter_chunks(self, chunk_bytes=DEFAULT_CHUNK_BYTES):
        """Yield a DecodeResult per ``chunk_bytes`` (at least) of events, in file order."""
        self.stats = DecoderStats()
        gate = EventGate(self.width, self.height, self.stats)
        pending, pending_count = [], 0
        for packet in self._packets():
            if 'events' not in packet:
                continue
            pending.append(packet['events'])
            pending_count += packet['events'].size
            if pending_count * EVENT_DTYPE.itemsize >= chunk_bytes:
                yield DecodeResult(gate(self._events(pending)), empty_triggers())
                pending, pending_count = [], 0
        if pending:
            yield DecodeResult(gate(self._events(pending)), empty_triggers())

    @staticmethod
    def _events(packets):
        """Return AEDAT event packets (t us, x, y, on) joined as one EVENT_DTYPE array."""
        joined = np.concatenate(packets)
        events = np.empty(joined.size, dtype=EVENT_DTYPE)
        events['x'] = joined['x']
        events['y'] = joined['y']
        events['p'] = joined['on']
        events['t'] = joined['t'].astype(np.int64) * NS_PER_US
        return events

    def imu(self):
        """Return every IMU sample of the file (IMU_DTYPE, time order as stored; may be empty)."""
        parts = [_imu_samples(packet['imus']) for packet in self._packets() if 'imus' in packet]
        return np.concatenate(parts) if parts else np.zeros(0, dtype=IMU_DTYPE)


def imu_rate_hz(imu):
    """Return the mean IMU sample rate of ``imu`` (nan with fewer than two samples)."""
    if imu.size < 2 or imu['t'][-1] == imu['t'][0]:
        return math.nan
    return (imu.size - 1) / ((int(imu['t'][-1]) - int(imu['t'][0])) * 1e-9)
