"""Prophesee ``.raw`` recordings: a text header of ``%`` lines, then EVT 3.0 or EVT 2.0 words.

Every Metavision version writes the header differently. Metavision 3 and later::

    % evt 3.0
    % format EVT3;height=720;width=1280
    % geometry 1280x720
    % plugin_name hal_plugin_imx636_evk4
    % end

Metavision 2 (and older) wrote no size at all, only the camera: ``% evt 3.0``,
``% plugin_name hal_plugin_imx636_evk4``, ``% system_ID 49``, sometimes no ``% end``.

The sensor size comes from, in order: a size the caller gives (``resolution``); the header's
``format`` (``width=``/``height=``), ``geometry`` or ``Width``/``Height`` lines; the sensor that
``plugin_name``, ``system_ID`` or ``generation`` name (:data:`SENSORS`); else the largest
coordinates in the file, with a :class:`RawFileWarning`.
"""

import pathlib
import re
import warnings

import numpy as np

from vibes_ros.core.codecs import get_decoder
from vibes_ros.core.codecs.base import check_geometry
from vibes_ros.core.codecs.evt3 import Evt3Decoder
from vibes_ros.core.codecs.evt3_words import ADDRESS_LIMIT

#: Bytes read and decoded per chunk unless the caller asks otherwise: enough for the decoder
#: to split each chunk over its threads, and few enough that a chunk's events (about 5 bytes
#: to 16) are written while still in cache: 2 MiB decoded faster than 4 on one thread and two.
DEFAULT_CHUNK_BYTES = 1 << 21

_GEOMETRY = re.compile(r'^\s*(\d+)\s*x\s*(\d+)\s*$')

#: Sensors a header can name: (width, height, where that size is stated). The names and
#: generations are those of openeb's hal_psee_plugins/include/devices/utils/device_system_id.h
#: (SYSTEMS_NAME, systemid2version); the sizes are the sensors' data-sheet resolutions.
SENSORS = {
    'Gen2': (640, 480, 'Prophesee Gen2 "GEN 2 VGA CD" (VGA)'),
    'Gen3': (640, 480, 'Prophesee Gen3 VGA (PPS3MVCD, "GEN 3 EVK" ... " VGA CD")'),
    'Gen3.1': (640, 480, 'Prophesee Gen3.1 VGA (PPS3MVCD, "GEN 3.1 VGA EVK3")'),
    'Gen4': (1280, 720, 'Prophesee Gen4 HD ("GEN 4 HD")'),
    'Gen4.1': (1280, 720, 'Prophesee Gen4.1 HD ("GEN 4.1 HD EVK3")'),
    'IMX636': (1280, 720, 'Sony IMX636 HD ("IMX636 HD EVK3", EVK4 HD)'),
    'IMX637': (640, 512, 'Sony IMX637 VGA 640x512 ("IMX637 VGA EVK3")'),
    'IMX646': (1280, 720, 'Sony IMX646 HD ("IMX646 HD EVK3")'),
    'IMX647': (640, 512, 'Sony IMX647 VGA 640x512 ("IMX647 VGA EVK3")'),
    'GenX320': (320, 320, 'Prophesee GenX320 320x320 ("GenX320 ES EVK3")'),
}

#: ``% system_ID`` (decimal, as Metavision writes it) -> sensor, from openeb's SystemId enum.
SYSTEM_IDS = {
    0x14: 'Gen2',
    0x15: 'Gen3', 0x17: 'Gen3', 0x97: 'Gen3', 0x19: 'Gen3', 0x99: 'Gen3', 0x1D: 'Gen3',
    0x21: 'Gen3', 0xA1: 'Gen3',
    0x1C: 'Gen3.1', 0x22: 'Gen3.1', 0xA2: 'Gen3.1', 0x23: 'Gen3.1', 0x28: 'Gen3.1',
    0x29: 'Gen3.1',
    0x1A: 'Gen4', 0x9A: 'Gen4', 0x1E: 'Gen4', 0x1F: 'Gen4', 0x20: 'Gen4',
    0x27: 'Gen4.1', 0x30: 'Gen4.1',
    0x31: 'IMX636', 0x32: 'IMX636', 0x3A: 'IMX636', 0x34: 'IMX637', 0x35: 'IMX646',
    0x36: 'IMX647', 0x40: 'GenX320',
}

#: The sensor part of a ``plugin_name`` (``hal_plugin_imx636_evk4``, ``hal_plugin_gen31_fx3``).
_PLUGIN_SENSOR = re.compile(r'(?:^|_)(imx63[67]|imx64[67]|genx320|gen41|gen4|gen31|gen3)(?:_|$)')
_PLUGIN_SENSORS = {'imx636': 'IMX636', 'imx637': 'IMX637', 'imx646': 'IMX646',
                   'imx647': 'IMX647', 'genx320': 'GenX320', 'gen41': 'Gen4.1', 'gen4': 'Gen4',
                   'gen31': 'Gen3.1', 'gen3': 'Gen3'}

#: ``% generation`` / ``% sensor_generation`` -> sensor; 4.2 names the IMX636, IMX637, IMX646
#: and IMX647 alike (two sizes), so it decides nothing.
_GENERATIONS = {'2.0': 'Gen2', '3.0': 'Gen3', '3.1': 'Gen3.1', '4.0': 'Gen4', '4.1': 'Gen4.1',
                '320.0': 'GenX320'}


class RawFileError(ValueError):
    """A ``.raw`` file whose header is malformed or names a format this package cannot read."""


class RawFileWarning(UserWarning):
    """A ``.raw`` file read on a guess (its size taken from the largest coordinates)."""


def parse_resolution(text):
    """Return ``(width, height)`` of a ``WxH`` string such as ``1280x720``; raise ValueError."""
    match = _GEOMETRY.match(text or '')
    if not match:
        raise ValueError(f'resolution {text!r} is not WIDTHxHEIGHT (such as 1280x720)')
    return check_geometry(int(match.group(1)), int(match.group(2)), 1 << 16, 1 << 16)


def _parse_header_line(line, path):
    """Return (key, value) of one ``%`` header line."""
    try:
        text = line.decode('ascii')
    except UnicodeDecodeError as error:
        message = f'{path}: header line {line[:40]!r} is not ASCII text'
        raise RawFileError(message) from error
    key, _, value = text[1:].strip().partition(' ')
    return key, value.strip()


def _format_fields(value):
    """Split ``EVT3;height=720;width=1280`` into its name and a dict of its fields."""
    name, *fields = value.split(';')
    options = dict(field.partition('=')[::2] for field in fields)
    return name.strip(), {key.strip(): option.strip() for key, option in options.items()}


def _stated_size(header, format_options, path):
    """Return ((width, height), source) from the header's size lines, or None."""
    geometry = _GEOMETRY.match(header.get('geometry', ''))
    candidates = [((format_options.get('width'), format_options.get('height')), 'format'),
                  (geometry.groups() if geometry else (None, None), 'geometry'),
                  ((header.get('Width'), header.get('Height')), 'Width/Height')]
    for (width, height), source in candidates:
        if width is not None and height is not None:
            try:
                return (int(width), int(height)), f'header {source}'
            except ValueError as error:
                message = f'{path}: sensor size {width!r} x {height!r} is not two integers'
                raise RawFileError(message) from error
    return None


def sensor_of_header(header):
    """Return (sensor name, the header line naming it) from plugin_name / system_ID / generation.

    Return (None, None) when no line names a sensor of :data:`SENSORS`.
    """
    plugin = _PLUGIN_SENSOR.search(header.get('plugin_name', ''))
    if plugin:
        return _PLUGIN_SENSORS[plugin.group(1)], f'plugin_name {header["plugin_name"]}'
    system_id = header.get('system_ID', '').strip()
    if system_id.isdigit() and int(system_id) in SYSTEM_IDS:
        return SYSTEM_IDS[int(system_id)], f'system_ID {system_id}'
    for key in ('generation', 'sensor_generation'):
        generation = header.get(key, '').strip()
        if generation in _GENERATIONS:
            return _GENERATIONS[generation], f'{key} {generation}'
    return None, None


def _named_sensor_size(header):
    """Return ((width, height), source) of the sensor the header names, or None."""
    sensor, line = sensor_of_header(header)
    if sensor is None:
        return None
    width, height, _ = SENSORS[sensor]
    return (width, height), f'sensor {sensor} ({line})'


#: ``% evt`` versions and ``% format`` names -> the encoding of the words after the header.
_EVT_VERSIONS = {'2.0': 'evt2', '3.0': 'evt3'}
_FORMAT_NAMES = {'EVT2': 'evt2', 'EVT3': 'evt3'}


def _encoding(header, format_name, path):
    """Return ``'evt3'`` or ``'evt2'`` as the header names it, else raise RawFileError."""
    version = header.get('evt')
    if not format_name and version is None:
        message = f'{path}: the header names no event format (% format or % evt)'
        raise RawFileError(message)
    by_format = _FORMAT_NAMES.get(format_name.upper()) if format_name else None
    by_version = _EVT_VERSIONS.get(version) if version is not None else None
    encoding = by_format or by_version
    if (encoding is None or (format_name and by_format is None)
            or (version is not None and by_version != encoding)):
        stated = ' / '.join(text for text in (format_name, version and f'evt {version}') if text)
        message = (f'{path}: event format {stated!r} is not supported; EVT 3.0 and EVT 2.0 '
                   'are read')
        raise RawFileError(message)
    return encoding


class RawFile:
    """A Prophesee ``.raw`` recording, read lazily in chunks.

    ``width``, ``height`` and ``size_source`` (where the size came from) are known after
    construction; ``resolution`` (width, height) overrides whatever the file says.
    """

    kind = 'prophesee raw'

    def __init__(self, path, resolution=None):
        """Open ``path`` and parse its header (raise RawFileError if it cannot be read)."""
        self.path = pathlib.Path(path)
        self.header = {}
        with open(self.path, 'rb') as stream:
            while True:
                start = stream.tell()
                line = stream.readline()
                # a header line is '% ' and text (OpenEB's rule): without an end line the
                # events may begin with the byte '%'
                if not line.startswith(b'% '):
                    stream.seek(start)
                    break
                key, value = _parse_header_line(line, self.path)
                if key == 'end':
                    break
                self.header[key] = value
            self.data_offset = stream.tell()
        format_name, format_options = _format_fields(self.header.get('format', ''))
        self.encoding = _encoding(self.header, format_name, self.path)
        if resolution is not None:
            found = tuple(resolution), 'resolution given'
        else:
            found = (_stated_size(self.header, format_options, self.path)
                     or _named_sensor_size(self.header))
        if found is None:
            found = self._largest_coordinates(), 'largest coordinates'
            width, height = found[0]
            warnings.warn(f'{self.path}: the header states no sensor size and names no known '
                          f'sensor; taking {width}x{height} from the largest coordinates (give '
                          f'--resolution WxH to override)', RawFileWarning, stacklevel=2)
        (width, height), self.size_source = found
        try:
            self.width, self.height = check_geometry(width, height, ADDRESS_LIMIT, ADDRESS_LIMIT)
        except ValueError as error:
            raise RawFileError(f'{self.path}: {error}') from error
        #: Counters of the last :meth:`iter_chunks` pass (a DecoderStats), None before one.
        self.stats = None

    def _largest_coordinates(self):
        """Return (largest x + 1, largest y + 1) over the whole file, decoded at full range."""
        width = height = 0
        for _, result in self._decoded_chunks(ADDRESS_LIMIT, ADDRESS_LIMIT,
                                              DEFAULT_CHUNK_BYTES, None):
            if result.events.size:
                width = max(width, int(np.max(result.events['x'])) + 1)
                height = max(height, int(np.max(result.events['y'])) + 1)
        if not width:
            message = (f'{self.path}: the header states no sensor size, names no known sensor '
                       'and the file holds no events to take one from; give the resolution')
            raise RawFileError(message)
        return width, height

    def _decoded_chunks(self, width, height, chunk_bytes, threads):
        """Yield (bytes, DecodeResult) per ``chunk_bytes`` of event data, with one decoder."""
        decoder = (Evt3Decoder(width, height, threads=threads) if self.encoding == 'evt3'
                   else get_decoder(self.encoding, width, height))
        with open(self.path, 'rb') as stream:
            stream.seek(self.data_offset)
            while True:
                chunk = stream.read(chunk_bytes)
                if not chunk:
                    break
                result = decoder.decode(chunk)
                self.stats = decoder.stats
                yield chunk, result

    def iter_chunks(self, chunk_bytes=DEFAULT_CHUNK_BYTES, threads=None):
        """Yield a DecodeResult per ``chunk_bytes`` of event data, decoded with one decoder.

        ``threads`` is passed to :class:`Evt3Decoder` (None: its default; 1: one thread); the
        EVT 2.0 decoder runs on one.
        """
        for _, result in self.iter_payload_chunks(chunk_bytes, threads):
            yield result

    def iter_payload_chunks(self, chunk_bytes=DEFAULT_CHUNK_BYTES, threads=None):
        """Yield ``(payload, DecodeResult)`` per ``chunk_bytes``: the file's bytes as they are
        beside what they decode to (a forwarder passes the bytes on without encoding again)."""
        if chunk_bytes < 1:
            raise ValueError(f'chunk_bytes must be >= 1, got {chunk_bytes}')
        yield from self._decoded_chunks(self.width, self.height, chunk_bytes, threads)


def write_raw_file(path, payload, width, height):
    """Write EVT 3.0 ``payload`` bytes with a Prophesee header for a ``width`` x ``height``."""
    header = (f'% evt 3.0\n% format EVT3;height={height};width={width}\n'
              f'% geometry {width}x{height}\n% end\n')
    with open(path, 'wb') as stream:
        stream.write(header.encode('ascii'))
        stream.write(payload)
