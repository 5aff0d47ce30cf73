"""Recording files read as they are (not bags): Prophesee ``.raw`` and iniVation ``.aedat4``.

:func:`open_recording` returns a reader with ``kind``, ``encoding``, ``width``, ``height``,
``size_source`` (where the size came from), ``iter_chunks(chunk_bytes)`` -> DecodeResult per
chunk and ``stats`` (the decoder's counters after a pass); ``resolution`` (width, height)
overrides the size the file states. AEDAT readers also offer ``has_imu`` and ``imu()``.
"""

import pathlib

#: File suffixes (lower case) read by :func:`open_recording`.
RECORDING_SUFFIXES = ('.raw', '.aedat4')


def is_recording_file(path):
    """Return whether ``path`` names a recording file rather than a bag."""
    return pathlib.Path(path).suffix.lower() in RECORDING_SUFFIXES


def open_recording(path, resolution=None):
    """Return the reader of the recording file ``path`` (ValueError if it cannot be read)."""
    if pathlib.Path(path).suffix.lower() == '.aedat4':
        from vibes_ros.core.codecs.aedat_file import AedatFile
        return AedatFile(path, resolution=resolution)
    from vibes_ros.core.codecs.raw_file import RawFile
    return RawFile(path, resolution=resolution)
