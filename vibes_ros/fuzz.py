"""Fuzz targets: input strategies and the properties every decoder and reader must keep.

One :class:`Target` per input the package reads from outside: each codec decoder of the
registry, the Prophesee ``.raw`` header reader, EventPacket streams, dvs EventArray streams,
serialized PointCloud2 clouds, bag files and parameter files. A target's ``strategy()`` draws
inputs of three kinds: structured valid ones (random events encoded), real bytes (the
recordings in ``test/data`` and ``../shared/data`` where present) and either of those mutated
(bit flips, overwritten bytes, inserted random words, deleted or repeated ranges, truncation).
Its ``check(case)`` raises :class:`PropertyFailure` when a property does not hold; any other
exception than the ones the module under test documents is a failure too.

The test suite runs every target for a bounded number of examples (test/test_fuzz_targets.py) and
``vibes fuzz`` runs them for minutes (:func:`run_campaign`), both through hypothesis. With
atheris installed, ``vibes fuzz --engine atheris`` drives the same strategies by libFuzzer's
coverage-guided byte mutation instead (:func:`run_atheris_target`: hypothesis turns each byte
string into an input, one child process per target).
"""

import dataclasses
import faulthandler
import functools
import math
import os
import pathlib
import random
import re
import subprocess
import sys
import tempfile
import threading
import time
import warnings

import hypothesis
from hypothesis import strategies as st
import numpy as np

from vibes_ros.core.codecs.base import MAX_TIME_BASE_NS
from vibes_ros.core.events import EVENT_DTYPE, NS_PER_US

#: The source tree's root (test/data and ../shared/data hold the real recordings).
ROOT = pathlib.Path(__file__).resolve().parents[1]
#: Real recordings: the copy in the repository and the shared folder beside the clone.
REAL_BAG_EVT3 = ROOT / 'test' / 'data' / 'test_data_evt3_trigger'
SHARED_DATA = ROOT.parent / 'shared' / 'data'
#: Most bytes of real payload kept per encoding (a slice of it seeds each input).
CORPUS_BYTES = 1 << 18
#: Largest structured or sliced payload before mutation (bytes).
MAX_PAYLOAD_BYTES = 4096


class PropertyFailure(AssertionError):
    """A property of a fuzz target that did not hold for an input."""


def require(condition, message):
    """Raise :class:`PropertyFailure` with ``message`` unless ``condition`` holds."""
    if not condition:
        raise PropertyFailure(message)


# ----------------------------------------------------------------------------- mutations

#: Kinds of byte-level mutation applied to a seed payload.
MUTATIONS = ('flip', 'byte', 'insert', 'delete', 'repeat', 'truncate')


@st.composite
def mutations(draw, max_count=4):
    """Draw a list of (kind, position in [0, 1), value) mutations."""
    count = draw(st.integers(0, max_count))
    return [(draw(st.sampled_from(MUTATIONS)), draw(st.floats(0.0, 1.0, exclude_max=True)),
             draw(st.integers(0, (1 << 32) - 1))) for _ in range(count)]


def mutated(data, edits, word_bytes=2):
    """Return ``data`` (bytes) with ``edits`` (from :func:`mutations`) applied in order."""
    data = bytearray(data)
    for kind, where, value in edits:
        at = int(where * len(data))
        if kind == 'insert':
            data[at:at] = value.to_bytes(4, 'little')[:word_bytes]
            continue
        if not data:
            continue
        if kind == 'flip':
            data[at] ^= 1 << (value % 8)
        elif kind == 'byte':
            data[at] = value & 0xFF
        elif kind == 'delete':
            del data[at:at + 1 + value % 16]
        elif kind == 'repeat':
            data[at:at] = data[at:at + 1 + value % 64]
        else:
            del data[at:]
    return bytes(data)


# ----------------------------------------------------------------------------- real bytes

def _bag_payloads(path, limit=CORPUS_BYTES):
    """Return the EventPacket payloads (bytes) of the bag at ``path``, up to ``limit`` bytes."""
    from msg_adapters.bags import iter_messages
    from msg_adapters.typestore import EVENT_PACKET
    payloads, total = [], 0
    for _, msgtype, _, record in iter_messages(path):
        if msgtype != EVENT_PACKET:
            continue
        payloads.append(bytes(record.events))
        total += len(payloads[-1])
        if total >= limit:
            break
    return payloads


def _raw_payload(path, limit=CORPUS_BYTES):
    """Return the first ``limit`` event bytes of a ``.raw`` file after its header."""
    from vibes_ros.core.codecs.raw_file import RawFile
    raw = RawFile(path)
    with open(path, 'rb') as stream:
        stream.seek(raw.data_offset)
        return [stream.read(limit)]


#: Where the real bytes of each encoding come from.
_REAL_SOURCES = {
    'evt3': (REAL_BAG_EVT3, _bag_payloads),
    'evt2': (SHARED_DATA / 'evt2_gen3_grass' / 'evt2.raw', _raw_payload),
    'libcaer': (SHARED_DATA / 'libcaer_rollover', _bag_payloads),
    'libcaer_cmp': (SHARED_DATA / 'libcaer_cmp_davis346', _bag_payloads),
}


@functools.lru_cache(maxsize=None)
def real_payloads(encoding):
    """Return the real payloads (tuple of bytes) of ``encoding``; empty where none is present."""
    path, reader = _REAL_SOURCES.get(encoding, (None, None))
    if path is None or not path.exists():
        return ()
    return tuple(payload for payload in reader(path) if payload)


@functools.lru_cache(maxsize=None)
def real_header():
    """Return the header bytes of the real EVT 2.0 ``.raw`` file (empty where absent)."""
    path = _REAL_SOURCES['evt2'][0]
    if not path.exists():
        return b''
    from vibes_ros.core.codecs.raw_file import RawFile
    with open(path, 'rb') as stream:
        return stream.read(RawFile(path).data_offset)


# ----------------------------------------------------------------------------- events

def random_events(seed, count, width, height, span_us, whole_us=True):
    """Return ``count`` time-ordered random events of a ``width`` x ``height`` sensor.

    Times spread over ``span_us`` microseconds, whole microseconds when ``whole_us``; runs of
    same-time neighbours in a row appear too, so EVT 3.0 vector words are exercised.
    """
    rng = np.random.default_rng(seed)
    events = np.zeros(count, dtype=EVENT_DTYPE)
    events['x'] = rng.integers(0, width, count)
    events['y'] = rng.integers(0, height, count)
    events['p'] = rng.integers(0, 2, count)
    t = np.sort(rng.integers(0, span_us + 1, count)) * NS_PER_US
    if not whole_us:
        t += rng.integers(0, NS_PER_US, count)
    events['t'] = np.sort(t)
    runs = rng.random(count) < 0.3
    for index in np.flatnonzero(runs[1:]) + 1:
        # Repeat the previous event one column on: same time, row and polarity.
        if events['x'][index - 1] + 1 < width:
            events[index] = events[index - 1]
            events['x'][index] += 1
    return events


def _word_bytes(encoding):
    """Return the size of one word of ``encoding``."""
    return {'evt3': 2, 'evt2': 4, 'mono': 8, 'libcaer': 8, 'libcaer_cmp': 2}[encoding]


def _cmp_words(seed, count):
    """Return random libcaer_cmp bytes, mostly of the six defined codes."""
    rng = np.random.default_rng(seed)
    codes = rng.choice(np.arange(16), count, p=np.r_[np.full(6, 0.16), np.full(10, 0.004)])
    values = rng.integers(0, 1 << 12, count)
    # Small coordinates, so that most events land inside the sensor.
    small = (codes >= 2) & (codes <= 4)
    values[small] = (values[small] & 0x800) | rng.integers(0, 300, int(small.sum()))
    return ((codes << 12) | values).astype('<u2').tobytes()


# ----------------------------------------------------------------------------- decoders

@dataclasses.dataclass(frozen=True)
class DecoderCase:
    """One decoder input: a payload, where to cut it and where to stop decode_until."""

    encoding: str
    width: int
    height: int
    payload: bytes
    time_base_ns: int
    #: Byte positions (fractions of the length) where the payload is split into pieces.
    cuts: tuple
    #: Time limits (ns after the time base) of successive decode_until calls.
    limits: tuple
    #: The events encoded into the payload when it is an unmutated encoding, else None.
    encoded: np.ndarray = None

    def pieces(self):
        """Return the payload split at :attr:`cuts`."""
        bounds = [0, *(int(cut * len(self.payload)) for cut in self.cuts), len(self.payload)]
        return [self.payload[start:end] for start, end in zip(bounds, bounds[1:])]

    def __repr__(self):
        """Show the case compactly (hypothesis prints failing inputs)."""
        return (f'DecoderCase({self.encoding!r}, {self.width}x{self.height}, '
                f'payload={self.payload.hex()!r}, time_base_ns={self.time_base_ns}, '
                f'cuts={self.cuts}, limits={self.limits}, encoded={self.encoded is not None})')


@st.composite
def decoder_cases(draw, encoding):
    """Draw a :class:`DecoderCase` for ``encoding``: encoded events, real or random bytes."""
    from vibes_ros.core.codecs import ENCODABLE_ENCODINGS, get_encoder
    width = draw(st.sampled_from((1, 7, 64, 346, 640, 1280, 2048)))
    height = draw(st.sampled_from((1, 5, 64, 260, 480, 720, 2048)))
    sources = ['random'] + (['events'] if encoding in ENCODABLE_ENCODINGS else ['words'])
    if real_payloads(encoding):
        sources.append('real')
    source = draw(st.sampled_from(sources))
    encoded = None
    time_base_ns = draw(st.sampled_from((0, 5, 1_700_000_000_123_456_789, MAX_TIME_BASE_NS)))
    if source == 'events':
        count = draw(st.integers(0, 300))
        span_us = draw(st.sampled_from((0, 10, 5000, 1 << 24, 1 << 30)))
        if encoding == 'mono':
            # A mono packet spans at most 2^32 ns.
            span_us = min(span_us, 4_000_000)
        events = random_events(draw(st.integers(0, 2**32)), count, width, height, span_us)
        encoder = get_encoder(encoding, width, height)
        payload = encoder.encode(events).tobytes()
        # Per-packet encoders (mono, libcaer) state the time base of their packet.
        time_base_ns = getattr(encoder, 'time_base_ns', 0)
        events['t'] += 0 if hasattr(encoder, 'time_base_ns') else time_base_ns
        encoded = events
    elif source == 'words':
        payload = _cmp_words(draw(st.integers(0, 2**32)), draw(st.integers(0, 1000)))
    elif source == 'real':
        chosen = draw(st.sampled_from(real_payloads(encoding)))
        start = draw(st.integers(0, max(len(chosen) - 1, 0)))
        payload = chosen[start:start + draw(st.integers(1, MAX_PAYLOAD_BYTES))]
    else:
        payload = draw(st.binary(max_size=512))
    edits = draw(mutations())
    if edits:
        payload = mutated(payload, edits, _word_bytes(encoding))
        encoded = None
    cuts = tuple(sorted(draw(st.lists(st.floats(0.0, 1.0), max_size=5))))
    limits = tuple(sorted(draw(st.lists(st.integers(0, 1 << 40), max_size=4))))
    return DecoderCase(encoding, width, height, payload, time_base_ns, cuts, limits, encoded)


def _joined(results):
    """Return (events, triggers) of DecodeResults joined in order."""
    from vibes_ros.core.codecs.base import DecodeResult
    from vibes_ros.core.events import empty_triggers, join_events
    events = join_events([result.events for result in results])
    triggers = [result.triggers for result in results if result.triggers.size]
    triggers = np.concatenate(triggers) if triggers else empty_triggers()
    return DecodeResult(events, triggers)


def _same_results(got, expected, what):
    """Require two DecodeResults to hold the same events and triggers."""
    require(np.array_equal(got.events, expected.events),
            f'{what}: {got.events.size} events differ from the {expected.events.size} of one '
            f'whole decode')
    require(np.array_equal(got.triggers, expected.triggers),
            f'{what}: triggers differ from one whole decode')


def _same_stats(got, expected, what, ignore=('truncated_bytes',)):
    """Require two DecoderStats to agree (carried partial words are counted per call)."""
    for field in dataclasses.fields(got):
        if field.name not in ignore:
            require(getattr(got, field.name) == getattr(expected, field.name),
                    f'{what}: counter {field.name} {getattr(got, field.name)} != '
                    f'{getattr(expected, field.name)} of one whole decode')


def _word_counts(encoding, payload):
    """Return {code: number of whole words} of ``payload`` for the word-coded encodings."""
    size = _word_bytes(encoding)
    whole = len(payload) - len(payload) % size
    dtype = {2: '<u2', 4: '<u4'}[size]
    words = np.frombuffer(payload[:whole], dtype=dtype).astype(np.int64)
    return words, words >> (8 * size - 4)


def _bit_count(values):
    """Return the total number of set bits of the int64 array ``values``."""
    return int(np.unpackbits(values.astype('<u8').view(np.uint8)).sum())


def check_accounting(case, result, stats):
    """Require every event-carrying word to be delivered or counted as a drop."""
    from vibes_ros.core.codecs import evt3_words as ew
    payload, encoding = case.payload, case.encoding
    size = _word_bytes(encoding)
    require(stats.events == result.events.size and stats.triggers == result.triggers.size,
            f'counters events={stats.events} triggers={stats.triggers} but '
            f'{result.events.size} / {result.triggers.size} delivered')
    require(stats.truncated_bytes == len(payload) % size,
            f'{len(payload) % size} trailing bytes, truncated_bytes={stats.truncated_bytes}')
    delivered = stats.events + stats.out_of_range
    if encoding in ('mono', 'libcaer'):
        records = len(payload) // size
        require(delivered + stats.invalid == records,
                f'{records} records, but events + out_of_range + invalid = '
                f'{delivered + stats.invalid}')
        return
    words, codes = _word_counts(encoding, payload)
    if encoding == 'evt2':
        carrying = int(np.count_nonzero(codes <= 1))
        triggers = int(np.count_nonzero(codes == 0xA))
        require(delivered + stats.skipped_before_time == carrying + triggers - stats.triggers,
                f'{carrying} CD and {triggers} trigger words, but events + out_of_range + '
                f'skipped = {delivered + stats.skipped_before_time} beside '
                f'{stats.triggers} triggers')
        unknown = int(np.count_nonzero(~np.isin(codes, (0, 1, 8, 0xA, 0xE, 0xF))))
        require(stats.unknown_words == unknown, f'{unknown} unknown words, counted '
                f'{stats.unknown_words}')
        return
    if encoding == 'evt3':
        vectors = words[(codes == ew.VECT_12) | (codes == ew.VECT_8)]
        spans = np.where((vectors >> 12) == ew.VECT_12, 0xFFF, 0xFF)
        most = int(np.count_nonzero(codes == ew.ADDR_X)) + _bit_count(vectors & spans)
        widest, trigger_words = ew.VECT_12_WIDTH, int(np.count_nonzero(codes == ew.EXT_TRIGGER))
        defined = (ew.ADDR_Y, ew.ADDR_X, ew.VECT_BASE_X, ew.VECT_12, ew.VECT_8, ew.TIME_LOW,
                   ew.CONTINUED_4, ew.TIME_HIGH, ew.EXT_TRIGGER, ew.OTHERS, ew.CONTINUED_12)
    else:
        from vibes_ros.core.codecs import libcaer_cmp as cmp
        vectors = words[codes == cmp.VECT_8]
        most = int(np.count_nonzero(codes == cmp.ADDR_Y)) + _bit_count(vectors & 0xFF)
        widest, trigger_words = cmp.VECT_8_WIDTH, 0
        defined = range(6)
    # A skipped word carries at most one vector's events.
    require(delivered <= most <= delivered + widest * stats.skipped_before_time,
            f'{most} events in the words, {delivered} delivered or out of range and '
            f'{stats.skipped_before_time} words skipped')
    require(stats.triggers <= trigger_words, f'{stats.triggers} triggers from {trigger_words} '
            'trigger words')
    unknown = int(np.count_nonzero(~np.isin(codes, defined)))
    require(stats.unknown_words == unknown, f'{unknown} unknown words, counted '
            f'{stats.unknown_words}')


def check_events_valid(events, width, height, what, floor_ns=None):
    """Require events inside the sensor, polarities 0/1 and times in order (and >= floor)."""
    require(events.dtype == EVENT_DTYPE, f'{what}: dtype {events.dtype}')
    if not events.size:
        return
    require(int(events['x'].max()) < width and int(events['y'].max()) < height,
            f'{what}: an event at x={int(events["x"].max())} / y={int(events["y"].max())} '
            f'outside the {width}x{height} sensor')
    require(np.isin(events['p'], (0, 1)).all(), f'{what}: polarity other than 0 or 1')
    require(np.all(np.diff(events['t']) >= 0), f'{what}: times step back')
    if floor_ns is not None:
        require(int(events['t'][0]) >= floor_ns,
                f'{what}: time {int(events["t"][0])} ns before the time base {floor_ns}')


def _decode_stepwise(decoder, payload, limits, time_base_ns):
    """Decode ``payload`` by decode_until at each limit, then the rest; return the results."""
    results = []
    rest = payload
    for limit in limits:
        result, reached, consumed = decoder.decode_until(rest, time_base_ns + limit,
                                                         time_base_ns=time_base_ns)
        results.append(result)
        require(0 <= consumed <= len(rest), f'decode_until consumed {consumed} of {len(rest)}')
        if not reached:
            return results
        require(result.events.size == 0 or int(result.events['t'][-1]) < time_base_ns + limit,
                'decode_until delivered an event at or after its limit')
        rest = rest[consumed:]
    results.append(decoder.decode(rest, time_base_ns=time_base_ns))
    return results


#: Decoders that are streaming ones: any split of a stream decodes like the whole.
STREAMING = ('evt3', 'evt2')


def check_decoder(case):
    """Check one decoder input: valid output, drops counted, splits and limits agree."""
    from vibes_ros.core.codecs import Evt3Decoder, get_decoder
    width, height, base = case.width, case.height, case.time_base_ns
    decoder = get_decoder(case.encoding, width, height)
    whole = decoder.decode(case.payload, time_base_ns=base)
    stats = decoder.stats
    # libcaer timestamps are signed 32-bit: a corrupt one may lie before the time base.
    floor = None if case.encoding == 'libcaer' else base
    check_events_valid(whole.events, width, height, 'events', floor)
    require(np.all(np.diff(whole.triggers['t']) >= 0), 'trigger times step back')
    check_accounting(case, whole, stats)
    if case.encoded is not None:
        require(np.array_equal(whole.events, case.encoded),
                f'{case.encoded.size} encoded events decode to {whole.events.size} others')
    stepped = get_decoder(case.encoding, width, height)
    _same_results(_joined(_decode_stepwise(stepped, case.payload, case.limits, base)), whole,
                  f'decode_until at {case.limits}')
    _same_stats(stepped.stats, stats, 'decode_until')
    if case.encoding not in STREAMING:
        return
    pieces = case.pieces()
    splits = [(get_decoder(case.encoding, width, height), 'pieces')]
    if case.encoding == 'evt3':
        threaded = Evt3Decoder(width, height, threads=3, parallel_min_bytes=16)
        _same_results(threaded.decode(case.payload, time_base_ns=base), whole, 'three threads')
        _same_stats(threaded.stats, stats, 'three threads', ignore=())
        # Pieces after the first start from the state the earlier ones left.
        splits.append((Evt3Decoder(width, height, threads=3, parallel_min_bytes=16),
                       'pieces on three threads'))
    for split, what in splits:
        _same_results(_joined([split.decode(piece, time_base_ns=base) for piece in pieces]),
                      whole, f'{what} of {[len(piece) for piece in pieces]} bytes')
        _same_stats(split.stats, stats, what)


# ----------------------------------------------------------------------------- .raw headers

#: Header lines a ``.raw`` file may hold ({} is filled with a drawn value).
HEADER_LINES = ('% evt {}', '% format {};height={};width={}', '% format {}', '% geometry {}x{}',
                '% geometry {}', '% Width {}', '% Height {}', '% plugin_name {}',
                '% system_ID {}', '% generation {}', '% sensor_generation {}', '% end', '%',
                '% date 2020-01-01 10:00:00', '% {} {}')
HEADER_VALUES = ('2.0', '3.0', '2.1', '4.0', 'EVT2', 'EVT3', 'evt3', 'EVT21', '640', '480',
                 '1280', '720', '0', '-5', '2049', '99999999999999999999', '1e3', ' 7 ', '',
                 'x', 'hal_plugin_gen3_fx3', 'hal_plugin_imx636_evk4', 'gen41', '21', '49',
                 '4.2', '320.0', '\u0663', 'caf\u00e9')


@dataclasses.dataclass(frozen=True)
class RawCase:
    """One ``.raw`` file: header bytes, event bytes, an optional resolution and chunk size."""

    header: bytes
    payload: bytes
    resolution: tuple
    chunk_bytes: int


@st.composite
def raw_cases(draw):
    """Draw a :class:`RawCase` from header templates, or the real header mutated."""
    if real_header() and draw(st.booleans()):
        header = mutated(real_header(), draw(mutations(6)), 1)
    else:
        lines = []
        for _ in range(draw(st.integers(0, 8))):
            template = draw(st.sampled_from(HEADER_LINES))
            values = [draw(st.sampled_from(HEADER_VALUES)) for _ in range(template.count('{}'))]
            lines.append(template.format(*values).encode('utf-8'))
        if draw(st.booleans()):
            lines.append(b'%' + draw(st.binary(max_size=40)).replace(b'\n', b''))
        header = b''.join(line + b'\n' for line in lines)
    encoding = draw(st.sampled_from(('evt3', 'evt2')))
    payload = mutated(draw(decoder_cases(encoding)).payload, draw(mutations()),
                      _word_bytes(encoding))
    resolution = draw(st.one_of(st.none(), st.tuples(st.integers(1, 2048),
                                                     st.integers(1, 2048))))
    return RawCase(header, payload, resolution, draw(st.sampled_from((1, 3, 64, 1 << 20))))


def check_raw_file(case):
    """Open and read a ``.raw`` file: a RawFileError or valid events, never another error."""
    from vibes_ros.core.codecs.raw_file import RawFile, RawFileError, RawFileWarning
    with tempfile.TemporaryDirectory() as folder:
        path = pathlib.Path(folder) / 'case.raw'
        path.write_bytes(case.header + case.payload)
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', RawFileWarning)
            try:
                raw = RawFile(path, resolution=case.resolution)
            except RawFileError:
                return
            require(raw.encoding in ('evt3', 'evt2'), f'encoding {raw.encoding!r}')
            require(1 <= raw.width <= 2048 and 1 <= raw.height <= 2048,
                    f'sensor {raw.width}x{raw.height}')
            if case.resolution is not None:
                require((raw.width, raw.height) == case.resolution, 'resolution not applied')
            require(raw.data_offset <= len(case.header) + len(case.payload), 'data offset')
            last_t = None
            for result in raw.iter_chunks(case.chunk_bytes, threads=1):
                check_events_valid(result.events, raw.width, raw.height, 'raw events')
                if result.events.size:
                    require(last_t is None or int(result.events['t'][0]) >= last_t,
                            'times step back across chunks')
                    last_t = int(result.events['t'][-1])


#: The real AEDAT 4.0 recording whose bytes seed the aedat target (where present).
REAL_AEDAT = SHARED_DATA / 'aedat4_dvxplorer' / 'sample.aedat4'
#: Most bytes of it one input keeps (its header and first packets).
AEDAT_PREFIX_BYTES = 1 << 16


@functools.lru_cache(maxsize=None)
def real_aedat():
    """Return the first AEDAT_PREFIX_BYTES of the real AEDAT 4.0 file (empty where absent)."""
    if not REAL_AEDAT.exists():
        return b''
    with open(REAL_AEDAT, 'rb') as stream:
        return stream.read(AEDAT_PREFIX_BYTES)


@st.composite
def aedat_cases(draw):
    """Draw AEDAT 4.0 file bytes: the real file cut short and mutated, or random bytes."""
    real = real_aedat()
    if real and draw(st.integers(0, 9)):
        data = real[:draw(st.integers(0, len(real)))]
        return mutated(data, draw(mutations(6)), 1)
    return draw(st.sampled_from((b'', b'#!AER-DAT4.0\r\n'))) + draw(st.binary(max_size=512))


def check_aedat_file(data):
    """Open and read an AEDAT 4.0 file: an AedatFileError or valid events, never another."""
    from vibes_ros.core.codecs.aedat_file import AedatFile, AedatFileError
    with tempfile.TemporaryDirectory() as folder:
        path = pathlib.Path(folder) / 'case.aedat4'
        path.write_bytes(data)
        try:
            recording = AedatFile(path)
            for result in recording.iter_chunks(1 << 12):
                check_events_valid(result.events, recording.width, recording.height,
                                   'aedat events')
        except AedatFileError:
            return


# ----------------------------------------------------------------------------- messages

@dataclasses.dataclass(frozen=True)
class PacketCase:
    """A stream of EventPacket fields: (encoding, width, height, bigendian, time base, bytes)."""

    packets: tuple


#: Encodings an EventPacket may name in a fuzzed stream (the registry's and others).
PACKET_ENCODINGS = ('evt3', 'evt2', 'mono', 'libcaer', 'libcaer_cmp', '', 'EVT3', 'evt4')


@st.composite
def packet_cases(draw):
    """Draw a stream of 1-4 EventPackets, mostly consistent, some fields out of range."""
    from vibes_ros.core.codecs import SUPPORTED_ENCODINGS
    codec = draw(st.sampled_from(SUPPORTED_ENCODINGS))
    encoding = codec
    first = draw(decoder_cases(codec))
    packets = []
    time_base = first.time_base_ns
    for _ in range(draw(st.integers(1, 4))):
        case = draw(decoder_cases(codec))
        width, height = first.width, first.height
        odd = draw(st.integers(0, 9))
        if odd == 0:
            encoding = draw(st.sampled_from(PACKET_ENCODINGS))
        elif odd == 1:
            width, height = draw(st.sampled_from(((0, 5), (5, 0), (4096, 10), (2**32 - 1, 1))))
        time_base = draw(st.sampled_from(
            (time_base, time_base + 1_000_000, MAX_TIME_BASE_NS, MAX_TIME_BASE_NS + 1,
             2**63 - 1, 2**64 - 1)))
        packets.append((encoding, width, height, odd == 2, time_base, case.payload))
    return PacketCase(tuple(packets))


def check_packet_stream(case):
    """Decode a packet stream: PacketError-like ValueErrors or valid, monotonic events."""
    from msg_adapters.event_packet import events_to_packet, PacketStream
    stream = PacketStream()
    for encoding, width, height, bigendian, time_base, payload in case.packets:
        packet = events_to_packet(np.frombuffer(payload, np.uint8), encoding=encoding,
                                  width=width, height=height, stamp_ns=0, time_base_ns=time_base,
                                  record=True)
        packet.is_bigendian = bigendian
        try:
            result = stream.decode(packet)
        except ValueError:  # PacketError, UnknownEncodingError, a size no codec addresses
            continue
        floor = None if encoding == 'libcaer' else time_base
        check_events_valid(result.events, stream.width, stream.height, 'packet events', floor)


@dataclasses.dataclass(frozen=True)
class DvsCase:
    """A stream of dvs EventArrays: per message (width, height, [(x, y, sec, nanosec, p)])."""

    messages: tuple


@st.composite
def dvs_cases(draw):
    """Draw 1-3 EventArray messages of random events, sizes and stamps."""
    width = draw(st.sampled_from((0, 1, 64, 640, 65535, 2**32 - 1)))
    height = draw(st.sampled_from((0, 1, 48, 480, 65535)))
    event = st.tuples(st.integers(0, 65535), st.integers(0, 65535),
                      st.integers(-(2**31), 2**31 - 1), st.integers(0, 2**32 - 1),
                      st.booleans())
    messages = []
    for _ in range(draw(st.integers(1, 3))):
        size = (width, height) if draw(st.integers(0, 5)) else (width + 1, height)
        messages.append((*size, tuple(draw(st.lists(event, max_size=20)))))
    return DvsCase(tuple(messages))


def check_dvs_stream(case):
    """Decode a dvs stream: a PacketError, or in-range monotonic events with drops counted."""
    from msg_adapters.dvs import DvsStream
    from msg_adapters.event_packet import PacketError
    from msg_adapters.typestore import record_type, DVS_EVENT, DVS_EVENT_ARRAY, make_header
    event_type, time_type = record_type(DVS_EVENT), record_type('builtin_interfaces/msg/Time')
    stream = DvsStream()
    last_t, total = None, 0
    for width, height, items in case.messages:
        events = [event_type(x=x, y=y, ts=time_type(sec=sec, nanosec=nanosec), polarity=p)
                  for x, y, sec, nanosec, p in items]
        message = record_type(DVS_EVENT_ARRAY)(header=make_header(0, '', True), height=height,
                                               width=width, events=events)
        try:
            result = stream.decode(message)
        except PacketError:
            continue
        total += len(items)
        check_events_valid(result.events, stream.width, stream.height, 'dvs events', last_t)
        if result.events.size:
            last_t = int(result.events['t'][-1])
    require(stream.stats.events + stream.stats.out_of_range == total,
            f'{total} dvs events, {stream.stats.events} delivered and '
            f'{stream.stats.out_of_range} counted out of range')


@dataclasses.dataclass(frozen=True)
class CloudCase:
    """Events sent as a serialized PointCloud2, then mutated (no edits: the exact cloud)."""

    events: np.ndarray
    stamp_ns: int
    frame_id: str
    edits: tuple

    def __repr__(self):
        """Show the case compactly."""
        return (f'CloudCase({self.events.size} events, stamp_ns={self.stamp_ns}, '
                f'frame_id={self.frame_id!r}, edits={self.edits})')


@st.composite
def cloud_cases(draw):
    """Draw events, a stamp and a frame, and mutations of their serialized cloud."""
    events = random_events(draw(st.integers(0, 2**32)), draw(st.integers(0, 50)), 1280, 720,
                           1 << 20, whole_us=False)
    stamp = draw(st.integers(-(2**31) * 10**9, (2**31 - 1) * 10**9))
    return CloudCase(events, stamp, draw(st.text(max_size=12)), tuple(draw(mutations(4))))


def check_cloud(case):
    """Round-trip a cloud exactly, or reject its mutation with PointCloudLayoutError."""
    from msg_adapters.bags import BagError, deserialize
    from msg_adapters.pointcloud import (
        cdr_to_events, events_to_cdr, PointCloudLayoutError, pointcloud_to_events)
    from msg_adapters.typestore import POINTCLOUD2
    data = mutated(events_to_cdr(case.events, case.stamp_ns, case.frame_id), case.edits, 1)
    try:
        cloud = cdr_to_events(data)
    except PointCloudLayoutError:
        cloud = None
    if not case.edits:
        require(cloud is not None, 'an unmutated cloud was rejected')
        require(np.array_equal(cloud.events, case.events), 'events changed in the round trip')
        require((cloud.stamp_ns, cloud.frame_id) == (case.stamp_ns, case.frame_id),
                'stamp or frame changed in the round trip')
    try:
        record = deserialize(data, POINTCLOUD2)
        from_record = pointcloud_to_events(record)
    except (BagError, PointCloudLayoutError):
        return
    if cloud is not None:
        require(np.array_equal(from_record, cloud.events),
                'the raw CDR reader and the deserialized record disagree')


# ----------------------------------------------------------------------------- bags

@functools.lru_cache(maxsize=None)
def _seed_bags():
    """Return {name: {file name: bytes}} of the bags mutated: one written here, one real."""
    from msg_adapters.bags import BagWriter
    from msg_adapters.dvs import events_to_dvs
    from msg_adapters.event_packet import PacketWriter
    from msg_adapters.typestore import DVS_EVENT_ARRAY, EVENT_PACKET
    bags = {}
    with tempfile.TemporaryDirectory() as folder:
        path = pathlib.Path(folder) / 'written'
        events = random_events(1, 600, 64, 48, 30_000)
        with BagWriter(path) as writer:
            writer.add_topic('/events', EVENT_PACKET)
            writer.add_topic('/dvs', DVS_EVENT_ARRAY)
            packets = PacketWriter(64, 48)
            for chunk in np.array_split(events, 6):
                stamp = int(chunk['t'][-1])
                writer.write('/events', stamp, packets.pack(chunk, stamp, record=True))
                writer.write('/dvs', stamp, events_to_dvs(chunk[:20], 64, 48, stamp,
                                                          record=True))
        bags['written'] = {item.name: item.read_bytes() for item in path.iterdir()}
    if REAL_BAG_EVT3.is_dir():
        bags['real'] = {item.name: item.read_bytes() for item in REAL_BAG_EVT3.iterdir()}
    return bags


@dataclasses.dataclass(frozen=True)
class BagCase:
    """A seed bag with one of its files mutated, opened as a folder or as the bare file."""

    bag: str
    file: str
    edits: tuple
    as_folder: bool


@st.composite
def bag_cases(draw):
    """Draw a seed bag, one of its files and the mutations of it."""
    bags = _seed_bags()
    name = draw(st.sampled_from(sorted(bags)))
    file = draw(st.sampled_from(sorted(bags[name])))
    edits = draw(mutations(3))
    # Truncation is the common damage (a recorder killed mid-write).
    if draw(st.booleans()):
        edits.append(('truncate', draw(st.floats(0.0, 1.0, exclude_max=True)), 0))
    return BagCase(name, file, tuple(edits), draw(st.booleans()))


def check_bag(case):
    """Read every event message of a damaged bag: BagError or valid events, nothing else."""
    from msg_adapters.bags import BagError, EventBagReader, topic_types
    with tempfile.TemporaryDirectory() as folder:
        path = pathlib.Path(folder) / 'bag'
        path.mkdir()
        for name, data in _seed_bags()[case.bag].items():
            (path / name).write_bytes(mutated(data, case.edits, 1) if name == case.file
                                      else data)
        target = path if case.as_folder else next(
            item for item in sorted(path.iterdir()) if item.suffix in ('.mcap', '.db3'))
        try:
            topic_types(target)
            reader = EventBagReader(target)
            for chunk in reader:
                check_events_valid(chunk.result.events, chunk.width, chunk.height,
                                   f'bag topic {chunk.topic}')
        except BagError:
            return


# ----------------------------------------------------------------------------- parameter files

@functools.lru_cache(maxsize=None)
def _shipped_config():
    """Return the text of the shipped config/vibes.yaml (empty where absent)."""
    from vibes_ros.core.params import default_config_path
    path = default_config_path()
    return path.read_text() if path is not None else ''


#: YAML values a fuzzed parameter may take.
PARAMETER_VALUES = st.one_of(
    st.integers(-(2**40), 2**40), st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(), st.none(), st.text(max_size=8), st.lists(st.integers(-5, 5), max_size=4),
    st.lists(st.lists(st.integers(-5, 500), max_size=3), max_size=3),
    st.dictionaries(st.text(max_size=4), st.integers(), max_size=2))


@st.composite
def parameter_files(draw):
    """Draw parameter-file text: shipped keys set to drawn values, or the shipped file mutated."""
    import yaml

    from vibes_ros.core.params import params_to_dict, SECTION, VibesParams
    kind = draw(st.sampled_from(('values', 'mutated', 'shape')))
    if kind == 'mutated' and _shipped_config():
        return mutated(_shipped_config().encode(), draw(mutations(6)), 1).decode('utf-8',
                                                                                 'replace')
    if kind == 'shape':
        document = draw(st.sampled_from(([], 'text', 5, {SECTION: []}, {SECTION: 'x'},
                                         {SECTION: {'ros__parameters': [1]}},
                                         {SECTION: {'ros__parameters': {'haste': 3}}},
                                         {f'/{SECTION}': {'ros__parameters': None}})))
        return yaml.safe_dump(document)
    names = sorted(params_to_dict(VibesParams()))
    chosen = draw(st.lists(st.sampled_from(names), max_size=4, unique=True))
    values = {name: draw(PARAMETER_VALUES) for name in chosen}
    if draw(st.booleans()):
        values[draw(st.text(max_size=10))] = 1
    return yaml.safe_dump({SECTION: {'ros__parameters': values}})


def check_parameter_file(text):
    """Load a parameter file: ParameterError, or parameters exactly as written and valid."""
    import yaml

    from vibes_ros.core.params import load_params, ParameterError, params_to_dict
    with tempfile.TemporaryDirectory() as folder:
        path = pathlib.Path(folder) / 'params.yaml'
        path.write_text(text, encoding='utf-8')
        try:
            params = load_params(path)
        except ParameterError:
            return
    flat = params_to_dict(params)
    numbers = [value for value in flat.values() if not isinstance(value, (str, bool))]
    require(all(np.isfinite(np.asarray(value, dtype=float)).all() for value in numbers),
            f'a non-finite value in {flat}')
    section = (yaml.safe_load(text) or {}).get('vibes_tracker') or {}
    for name, value in (section.get('ros__parameters') or {}).items():
        if name in flat and not isinstance(value, dict):
            written = flat[name]
            require(isinstance(value, bool) == isinstance(written, bool),
                    f'{name}: the file says {value!r}, the parameters hold {written!r}')
            require(value == written or (isinstance(value, list)
                                         and [list(item) for item in value] == written),
                    f'{name}: the file says {value!r}, the parameters hold {written!r}')


# ----------------------------------------------------------------------------- targets

@dataclasses.dataclass(frozen=True)
class Target:
    """A fuzz target: what it reads, how inputs are drawn, what must hold for each."""

    name: str
    description: str
    strategy: object
    check: object
    #: Examples a suite run tries (a few seconds on a loaded 2-core machine).
    examples: int = 60


def _decoder_target(encoding, description):
    """Return the Target of the ``encoding`` decoder."""
    return Target(encoding, description, functools.partial(decoder_cases, encoding),
                  check_decoder, examples=100)


#: Every fuzz target, by name.
TARGETS = {target.name: target for target in (
    _decoder_target('evt3', 'EVT 3.0 decoder: whole, in pieces, at limits, on three threads'),
    _decoder_target('evt2', 'EVT 2.0 decoder: whole, in pieces, at limits'),
    _decoder_target('mono', 'mono decoder: whole and at limits'),
    _decoder_target('libcaer', 'libcaer decoder: whole and at limits'),
    _decoder_target('libcaer_cmp', 'libcaer_cmp decoder: whole and at limits'),
    Target('raw_file', 'Prophesee .raw header reader and its chunked decoding', raw_cases,
           check_raw_file, examples=40),
    Target('aedat', 'AEDAT 4.0 files (core.codecs.aedat_file)', aedat_cases, check_aedat_file,
           examples=40),
    Target('event_packet', 'EventPacket streams (msg_adapters.event_packet)', packet_cases,
           check_packet_stream, examples=40),
    Target('dvs', 'dvs EventArray streams (msg_adapters.dvs)', dvs_cases, check_dvs_stream,
           examples=40),
    Target('pointcloud', 'serialized PointCloud2 event clouds (msg_adapters.pointcloud)',
           cloud_cases, check_cloud),
    Target('bag', 'damaged rosbag2 folders and bare .mcap / .db3 files (msg_adapters.bags)',
           bag_cases, check_bag, examples=25),
    Target('param_file', 'ROS parameter files (core.params.load_params)', parameter_files,
           check_parameter_file),
)}


# ----------------------------------------------------------------------------- campaign

#: Examples per hypothesis run of a campaign (each run draws from a fresh seed).
CAMPAIGN_BATCH = 100
#: Seconds one input may take before the campaign counts it as a hang (default).
INPUT_TIMEOUT_S = 30.0
#: Exit status of a campaign stopped by a hang.
HANG_EXIT = 3


class HangWatchdog:
    """Ends the process when one input runs past its timeout, naming the input.

    A hang never returns to hypothesis, so it is caught from a thread of its own: it prints
    the target, the input and every thread's stack to stderr and exits with HANG_EXIT.
    faulthandler backs it up at twice the timeout for a hang that holds the interpreter.
    """

    def __init__(self, timeout_s):
        """Watch inputs for ``timeout_s`` each."""
        self.timeout_s = timeout_s
        self._input = None
        self._wake = threading.Event()
        self._lock = threading.Lock()
        threading.Thread(target=self._watch, name='fuzz-watchdog', daemon=True).start()

    def begin(self, target, case):
        """Start timing ``case`` of ``target``."""
        with self._lock:
            self._input = (target, case, time.monotonic() + self.timeout_s)
        faulthandler.dump_traceback_later(2.0 * self.timeout_s, exit=True, file=_stderr_file())
        self._wake.set()

    def end(self):
        """Stop timing the current input."""
        faulthandler.cancel_dump_traceback_later()
        with self._lock:
            self._input = None

    def _watch(self):
        while True:
            with self._lock:
                current = self._input
            if current is None:
                self._wake.wait()
                self._wake.clear()
                continue
            target, case, deadline = current
            if time.monotonic() < deadline:
                time.sleep(min(0.1, self.timeout_s))
                continue
            with self._lock:
                hung = self._input is current
            if hung:
                print(f'[fuzz] {target}: an input ran past {self.timeout_s:g} s (a hang): '
                      f'{case!r}', file=sys.stderr, flush=True)
                faulthandler.dump_traceback(_stderr_file(), all_threads=True)
                os._exit(HANG_EXIT)


def _stderr_file():
    """Return stderr, or the process's own where it was replaced by one without a descriptor.

    faulthandler writes to a file descriptor, which a captured stderr (pytest) lacks.
    """
    try:
        sys.stderr.fileno()
        return sys.stderr
    except (AttributeError, OSError, ValueError):
        return sys.__stderr__


@dataclasses.dataclass
class TargetReport:
    """What a campaign tried on one target and what failed."""

    name: str
    inputs: int = 0
    runs: int = 0
    seconds: float = 0.0
    slowest_input_s: float = 0.0
    #: Distinct failures: '<error type>: <first line>' -> {'count', 'example'}.
    failures: dict = dataclasses.field(default_factory=dict)


def _failure_key(error):
    """Return the one-line identity of a failure."""
    first = str(error).strip().splitlines()[0] if str(error).strip() else ''
    return f'{type(error).__name__}: {first[:200]}'


def run_target(target, seconds, progress=None, rng=None, watchdog=None):
    """Run ``target`` through hypothesis for ``seconds``; return its :class:`TargetReport`.

    Each run draws :data:`CAMPAIGN_BATCH` examples from a fresh seed and stops at the first
    failure (shrunk to a small example); the next run starts anew. ``watchdog``: a
    :class:`HangWatchdog` that times every input.
    """
    rng = rng or random.Random()
    report = TargetReport(target.name)
    strategy = target.strategy()
    start = time.monotonic()
    end = start + seconds

    def probe(case):
        began = time.perf_counter()
        report.inputs += 1
        if watchdog is not None:
            watchdog.begin(target.name, case)
        try:
            target.check(case)
        finally:
            if watchdog is not None:
                watchdog.end()
            report.slowest_input_s = max(report.slowest_input_s, time.perf_counter() - began)

    while time.monotonic() < end:
        runner = hypothesis.seed(rng.getrandbits(64))(hypothesis.settings(
            max_examples=CAMPAIGN_BATCH, deadline=None, database=None, derandomize=False,
            suppress_health_check=list(hypothesis.HealthCheck), report_multiple_bugs=False,
            verbosity=hypothesis.Verbosity.normal)(hypothesis.given(strategy)(probe)))
        report.runs += 1
        try:
            runner()
        except Exception as error:  # every failure is recorded, then the campaign goes on
            entry = report.failures.setdefault(_failure_key(error), {'count': 0, 'example': ''})
            entry['count'] += 1
            notes = [note for note in getattr(error, '__notes__', ()) if 'case=' in note]
            entry['example'] = entry['example'] or (notes[0][:2000] if notes else '')
        if progress is not None:
            progress(report, time.monotonic() - start, seconds)
    report.seconds = time.monotonic() - start
    return report


def run_campaign(names, seconds, progress=None, seed=None, input_timeout_s=INPUT_TIMEOUT_S):
    """Run the targets ``names`` for ``seconds`` in all, shared equally; return their reports.

    An input that runs past ``input_timeout_s`` ends the process (see :class:`HangWatchdog`).
    """
    rng = random.Random(seed)
    share = seconds / max(len(names), 1)
    watchdog = HangWatchdog(input_timeout_s)
    return [run_target(TARGETS[name], share, progress, rng, watchdog) for name in names]


# ----------------------------------------------------------------------------- atheris

#: Exit status of a child that found a failing input (libFuzzer's -error_exitcode).
ATHERIS_FAILED = 77
#: Exit status of a child stopped by an input past its timeout (libFuzzer's -timeout_exitcode).
ATHERIS_HANG = 70
#: Lines of the uncaught exception kept as the failure's example.
ATHERIS_EXAMPLE_LINES = 40


def atheris_child(target, seconds, timeout_s, folder):
    """Fuzz ``target`` with atheris in this process for ``seconds``; never returns.

    hypothesis maps each libFuzzer byte string onto the target's strategy
    (``fuzz_one_input``), so coverage-guided mutation explores the same inputs; a failing
    input is written to ``folder`` and ends the process with ATHERIS_FAILED, one past
    ``timeout_s`` with ATHERIS_HANG.
    """
    import atheris

    @hypothesis.settings(database=None, deadline=None,
                         suppress_health_check=list(hypothesis.HealthCheck))
    @hypothesis.given(target.strategy())
    def probe(case):
        target.check(case)

    _instrument(atheris)
    atheris.Setup([sys.argv[0], f'-max_total_time={max(int(seconds), 1)}',
                   f'-timeout={max(math.ceil(timeout_s), 1)}', '-print_final_stats=1',
                   f'-error_exitcode={ATHERIS_FAILED}', f'-timeout_exitcode={ATHERIS_HANG}',
                   f'-artifact_prefix={folder}{os.sep}', '-rss_limit_mb=8192'],
                  probe.hypothesis.fuzz_one_input)
    atheris.Fuzz()


#: Packages whose Python code atheris instruments for coverage (the readers and their libraries).
INSTRUMENTED = ('vibes_ros', 'msg_adapters', 'rosbags', 'mcap', 'mcap_ros2', 'ruamel', 'yaml')


def _instrument(atheris):
    """Instrument the Python functions of INSTRUMENTED for coverage, Numba kernels excepted.

    Numba compiles a kernel from its Python function's bytecode, which instrumentation would
    change into calls Numba cannot compile; the kernels run compiled, as they do in use.
    """
    import gc
    import types

    from numba.core.dispatcher import Dispatcher
    objects = gc.get_objects()
    kernels = {id(obj.py_func) for obj in objects if isinstance(obj, Dispatcher)}
    for obj in objects:
        if (isinstance(obj, types.FunctionType) and id(obj) not in kernels
                and (obj.__module__ or '').split('.')[0] in INSTRUMENTED):
            atheris.instrument_func(obj)


def atheris_report(name, returncode, output, seconds):
    """Return the TargetReport of an atheris child's exit status and output."""
    report = TargetReport(name, runs=1, seconds=seconds)
    executed = re.search(r'stat::number_of_executed_units: *(\d+)', output)
    slowest = re.search(r'stat::slowest_unit_time_sec: *(\d+)', output)
    report.inputs = int(executed.group(1)) if executed else 0
    report.slowest_input_s = float(slowest.group(1)) if slowest else 0.0
    if returncode == 0:
        return report
    if returncode == ATHERIS_HANG:
        key = f'hang: an input ran past its timeout ({name})'
    else:
        traceback = _first_traceback(output.splitlines())
        key = traceback[-1][:200] if traceback else f'exit status {returncode}'
        if traceback:
            output = '\n'.join(traceback[-ATHERIS_EXAMPLE_LINES:])
    report.failures[key] = {'count': 1, 'example': output[-4000:]}
    return report


def _first_traceback(lines):
    """Return the lines of the first Python traceback in ``lines``, up to its exception line
    (the first unindented one), or [] when there is none."""
    for start, line in enumerate(lines):
        if line.startswith('Traceback (most recent call last):'):
            for end in range(start + 1, len(lines)):
                if lines[end] and not lines[end].startswith(' '):
                    return lines[start:end + 1]
            return []
    return []


def run_atheris_target(name, seconds, input_timeout_s=INPUT_TIMEOUT_S, limit_s=None):
    """Run the registered target ``name`` under atheris in a child process; return its report.

    A child still running after ``limit_s`` (default: the campaign's seconds, four input
    timeouts and two minutes to start) is stopped and reported as a failure of the target.
    """
    limit_s = seconds + 4 * input_timeout_s + 120 if limit_s is None else limit_s
    with tempfile.TemporaryDirectory(prefix='vibes-atheris-') as folder:
        started = time.monotonic()
        try:
            done = subprocess.run(
                [sys.executable, '-m', 'vibes_ros.fuzz', name, str(seconds),
                 str(input_timeout_s), folder], capture_output=True, text=True,
                errors='replace', timeout=limit_s)
        except subprocess.TimeoutExpired as expired:
            report = TargetReport(name, runs=1, seconds=time.monotonic() - started)
            output = ''.join(part if isinstance(part, str) else part.decode(errors='replace')
                             for part in (expired.stdout, expired.stderr) if part)
            report.failures[f'the atheris child ran past {limit_s:g} s ({name})'] = {
                'count': 1, 'example': output[-4000:]}
            return report
        report = atheris_report(name, done.returncode, done.stdout + done.stderr,
                                time.monotonic() - started)
        for artifact in pathlib.Path(folder).iterdir():
            # the failing byte string itself is gone with the folder: keep its bytes in the report
            for entry in report.failures.values():
                entry['example'] += f'\n{artifact.name}: {artifact.read_bytes()[:512]!r}'
    return report


if __name__ == '__main__':
    atheris_child(TARGETS[sys.argv[1]], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4])
