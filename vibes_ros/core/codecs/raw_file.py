"""Prophesee ``.raw`` recordings: a text header of ``%`` lines, then EVT 3.0 words.

A header looks like::

    % evt 3.0
    % format EVT3;height=720;width=1280
    % geometry 1280x720
    % end

The sensor size comes from ``format`` (``width=``/``height=``), else ``geometry``, else
``Width``/``Height`` lines of older files.
"""

import pathlib
import re

from vibes_ros.core.codecs.base import check_geometry
from vibes_ros.core.codecs.evt3 import Evt3Decoder
from vibes_ros.core.codecs.evt3_words import ADDRESS_LIMIT

#: Bytes read and decoded per chunk unless the caller asks otherwise: enough for the decoder
#: to split each chunk over its threads.
DEFAULT_CHUNK_BYTES = 1 << 22

_GEOMETRY = re.compile(r'^\s*(\d+)\s*x\s*(\d+)\s*$')


class RawFileError(ValueError):
    """A ``.raw`` file whose header is malformed or names a format this package cannot read."""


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


def _sensor_size(header, format_options, path):
    """Return (width, height) from the header, trying each way Prophesee files state it."""
    candidates = [(format_options.get('width'), format_options.get('height'))]
    geometry = _GEOMETRY.match(header.get('geometry', ''))
    if geometry:
        candidates.append(geometry.groups())
    candidates.append((header.get('Width'), header.get('Height')))
    for width, height in candidates:
        if width is not None and height is not None:
            try:
                return int(width), int(height)
            except ValueError as error:
                message = f'{path}: sensor size {width!r} x {height!r} is not two integers'
                raise RawFileError(message) from error
    message = f'{path}: the header states no sensor size (format width/height or geometry)'
    raise RawFileError(message)


def _encoding(header, format_name, path):
    """Return ``'evt3'`` if the header names EVT 3.0, else raise RawFileError."""
    stated = format_name or header.get('evt')
    if stated is None:
        message = f'{path}: the header names no event format (% format or % evt)'
        raise RawFileError(message)
    if (format_name or 'EVT3').upper() != 'EVT3' or header.get('evt', '3.0') != '3.0':
        message = f'{path}: event format {stated!r} is not supported; only EVT 3.0 is read'
        raise RawFileError(message)
    return 'evt3'


class RawFile:
    """A Prophesee ``.raw`` EVT 3.0 recording, read lazily in chunks."""

    def __init__(self, path):
        """Open ``path`` and parse its header (raise RawFileError if it is not EVT 3.0)."""
        self.path = pathlib.Path(path)
        self.header = {}
        with open(self.path, 'rb') as stream:
            while True:
                start = stream.tell()
                line = stream.readline()
                if not line.startswith(b'%'):
                    stream.seek(start)
                    break
                key, value = _parse_header_line(line, self.path)
                if key == 'end':
                    break
                self.header[key] = value
            self.data_offset = stream.tell()
        format_name, format_options = _format_fields(self.header.get('format', ''))
        self.encoding = _encoding(self.header, format_name, self.path)
        width, height = _sensor_size(self.header, format_options, self.path)
        try:
            self.width, self.height = check_geometry(width, height, ADDRESS_LIMIT, ADDRESS_LIMIT)
        except ValueError as error:
            raise RawFileError(f'{self.path}: {error}') from error
        #: Counters of the last :meth:`iter_chunks` pass (a DecoderStats), None before one.
        self.stats = None

    def iter_chunks(self, chunk_bytes=DEFAULT_CHUNK_BYTES, threads=None):
        """Yield a DecodeResult per ``chunk_bytes`` of event data, decoded with one decoder.

        ``threads`` is passed to :class:`Evt3Decoder` (None: its default; 1: one thread).
        """
        if chunk_bytes < 1:
            raise ValueError(f'chunk_bytes must be >= 1, got {chunk_bytes}')
        decoder = Evt3Decoder(self.width, self.height, threads=threads)
        with open(self.path, 'rb') as stream:
            stream.seek(self.data_offset)
            while True:
                chunk = stream.read(chunk_bytes)
                if not chunk:
                    break
                result = decoder.decode(chunk)
                self.stats = decoder.stats
                yield result


def write_raw_file(path, payload, width, height):
    """Write EVT 3.0 ``payload`` bytes with a Prophesee header for a ``width`` x ``height``."""
    header = (f'% evt 3.0\n% format EVT3;height={height};width={width}\n'
              f'% geometry {width}x{height}\n% end\n')
    with open(path, 'wb') as stream:
        stream.write(header.encode('ascii'))
        stream.write(payload)
