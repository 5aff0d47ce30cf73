"""Event codecs behind one registry keyed by the ``encoding`` string of event_camera_msgs.

Every decoder is stateful over one sensor stream and offers ``decode(payload, time_base_ns=0)``
-> :class:`DecodeResult`, ``decode_until(payload, t_limit_ns, time_base_ns=0)`` ->
``(DecodeResult, reached, consumed_bytes)``, ``reset()`` and ``stats`` (a
:class:`DecoderStats`). Every encoder offers ``encode(events) -> uint8 array`` and ``reset()``.
"""

from vibes_ros.core.codecs.base import DecodeResult, DecoderStats
from vibes_ros.core.codecs.evt2 import Evt2Decoder, Evt2Encoder
from vibes_ros.core.codecs.evt3 import Evt3Decoder, Evt3Encoder
from vibes_ros.core.codecs.libcaer import LibcaerDecoder, LibcaerEncoder
from vibes_ros.core.codecs.libcaer_cmp import LibcaerCmpDecoder
from vibes_ros.core.codecs.mono import MonoDecoder, MonoEncoder

__all__ = [
    'ENCODABLE_ENCODINGS', 'SUPPORTED_ENCODINGS', 'DecodeResult', 'DecoderStats', 'Evt2Decoder',
    'Evt2Encoder', 'Evt3Decoder', 'Evt3Encoder', 'LibcaerCmpDecoder', 'LibcaerDecoder',
    'LibcaerEncoder',
    'MonoDecoder', 'MonoEncoder', 'UnknownEncodingError', 'get_decoder', 'get_encoder']

_DECODERS = {'evt3': Evt3Decoder, 'evt2': Evt2Decoder, 'mono': MonoDecoder,
             'libcaer': LibcaerDecoder, 'libcaer_cmp': LibcaerCmpDecoder}
_ENCODERS = {'evt3': Evt3Encoder, 'evt2': Evt2Encoder, 'mono': MonoEncoder,
             'libcaer': LibcaerEncoder}

#: Encodings this package reads.
SUPPORTED_ENCODINGS = tuple(_DECODERS)
#: Encodings this package also writes.
ENCODABLE_ENCODINGS = tuple(_ENCODERS)


class UnknownEncodingError(ValueError):
    """An ``encoding`` string no codec of this package handles."""


def _codec_class(registry, encoding):
    """Return the class registered for ``encoding`` or raise UnknownEncodingError."""
    if encoding in registry:
        return registry[encoding]
    what = 'an empty encoding' if not encoding else f'unknown encoding {encoding!r}'
    if encoding in _DECODERS:
        what = f'encoding {encoding!r} is read, not written'
    message = f'{what}; supported encodings: {", ".join(registry)}'
    raise UnknownEncodingError(message)


def get_decoder(encoding, width, height):
    """Return a new decoder for ``encoding`` and a ``width`` x ``height`` sensor."""
    return _codec_class(_DECODERS, encoding)(width, height)


def get_encoder(encoding, width, height):
    """Return a new encoder for ``encoding`` and a ``width`` x ``height`` sensor."""
    return _codec_class(_ENCODERS, encoding)(width, height)
