"""``vibes info PATH [--json]``: what a bag, a Prophesee .raw or an AEDAT 4.0 file holds.

Per topic: type and message count; for event topics also sensor size, CD event count, ON / OFF
counts, first and last event time, sums of t (us, and exact in ns), x, y and p over the CD events,
the trigger count and the counted drops of the decoder (on EventPacket topics also
``missing_messages``: the gaps in the publisher's ``seq``). Sums are exact (Python integers); times
are microseconds (a float where a source has sub-microsecond times).
"""

import dataclasses
import json
import pathlib

import numpy as np

from vibes_ros.cli.main import CommandError

HELP = 'summarise the topics of a rosbag2 folder, an .mcap file, a .raw or an .aedat4 file'

#: Messages (bags) or bytes (.raw files) from which a progress bar is shown on stderr.
PROGRESS_MIN_MESSAGES = 2000
PROGRESS_MIN_BYTES = 64 * 2**20

#: Bytes read per step from a .raw file.
RAW_CHUNK_BYTES = 4 * 2**20


def resolution_argument(text):
    """Parse ``--resolution WxH`` for argparse."""
    import argparse

    from vibes_ros.core.codecs.raw_file import parse_resolution
    try:
        return parse_resolution(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from error


def add_resolution_option(parser):
    """Add ``--resolution WxH``, the sensor size that overrides what a file states."""
    parser.add_argument('--resolution', type=resolution_argument, default=None, metavar='WxH',
                        help='sensor size to read the input with, overriding what the file '
                             'states (such as 640x480)')


def configure(parser):
    """Add the PATH argument, --resolution and --json."""
    parser.add_argument('path', type=pathlib.Path,
                        help='rosbag2 folder, .mcap file, Prophesee .raw or iniVation .aedat4 '
                             'file')
    add_resolution_option(parser)
    parser.add_argument('--json', action='store_true', help='print one JSON object')


def _us(time_ns):
    """Return nanoseconds as microseconds: an int when exact, else a float."""
    whole, rest = divmod(time_ns, 1000)
    return whole if rest == 0 else time_ns / 1000


def _exact_sum(values):
    """Return the exact sum of an int64 array (split in 32-bit halves so nothing overflows)."""
    values = np.asarray(values, dtype=np.int64)
    high = int(np.sum(values >> 32, dtype=np.int64))
    low = int(np.sum(values & 0xFFFFFFFF, dtype=np.int64))
    return (high << 32) + low


@dataclasses.dataclass
class EventSummary:
    """Running totals over the events of one topic."""

    events: int = 0
    on: int = 0
    off: int = 0
    sum_t_ns: int = 0
    sum_x: int = 0
    sum_y: int = 0
    sum_p: int = 0
    triggers: int = 0
    t_first_ns: int = None
    t_last_ns: int = None

    def add(self, result):
        """Add one DecodeResult's events and triggers."""
        events = result.events
        self.triggers += int(result.triggers.size)
        if events.size == 0:
            return
        on = int(np.count_nonzero(events['p'] == 1))
        self.events += int(events.size)
        self.on += on
        self.off += int(np.count_nonzero(events['p'] == 0))
        self.sum_t_ns += _exact_sum(events['t'])
        self.sum_x += int(np.sum(events['x'], dtype=np.int64))
        self.sum_y += int(np.sum(events['y'], dtype=np.int64))
        self.sum_p += int(np.sum(events['p'], dtype=np.int64))
        if self.t_first_ns is None:
            self.t_first_ns = int(events['t'][0])
        self.t_last_ns = int(events['t'][-1])

    def report(self, width, height, stats):
        """Return the JSON fields of this summary."""
        return {
            'width': width, 'height': height, 'events': self.events, 'on': self.on,
            'off': self.off,
            't_first_us': None if self.t_first_ns is None else _us(self.t_first_ns),
            't_last_us': None if self.t_last_ns is None else _us(self.t_last_ns),
            'sum_t_us': _us(self.sum_t_ns), 'sum_t_ns': self.sum_t_ns, 'sum_x': self.sum_x,
            'sum_y': self.sum_y,
            'sum_p': self.sum_p, 'triggers': self.triggers,
            'dropped': {} if stats is None else _drops(stats),
        }


def _drops(stats):
    """Return the decoder's drop and repair counters (all but the delivered counts)."""
    counters = dataclasses.asdict(stats)
    return {name: value for name, value in counters.items()
            if name not in ('events', 'triggers')}


def _progress(total, unit, minimum):
    """Return a progress bar on stderr, shown only for long inputs."""
    from vibes_ros.cli.progress import progress_bar
    return progress_bar(total=total, unit=unit, unit_scale=unit == 'B', leave=False,
                        disable=total < minimum)


def summarize_bag(path, resolution=None):
    """Return ``{topic: fields}`` for every topic of the bag at ``path``."""
    from msg_adapters.bags import EVENT_MSGTYPES, EventBagReader, open_reader
    from msg_adapters.event_packet import SequenceGaps
    from msg_adapters.typestore import EVENT_PACKET
    with open_reader(path) as reader:
        topics = {}
        for connection in reader.connections:
            entry = topics.setdefault(connection.topic,
                                      {'type': connection.msgtype, 'messages': 0})
            entry['messages'] += connection.msgcount
    summaries = {topic: EventSummary() for topic, entry in topics.items()
                 if entry['type'] in EVENT_MSGTYPES}
    bag = EventBagReader(path, resolution=resolution)
    total = sum(topics[topic]['messages'] for topic in summaries)
    # messages the publisher's seq counted that the bag lacks (EventPacket topics)
    gaps = {topic: SequenceGaps() for topic in summaries}
    with _progress(total, 'msg', PROGRESS_MIN_MESSAGES) as bar:
        for chunk in bag:
            summaries[chunk.topic].add(chunk.result)
            if hasattr(chunk.record, 'seq'):
                gaps[chunk.topic].see(chunk.record.seq)
            bar.update()
    for topic, summary in summaries.items():
        stream = bag.streams[topic]
        topics[topic].update(summary.report(stream.width, stream.height, stream.stats))
        if topics[topic]['type'] == EVENT_PACKET:
            topics[topic]['dropped']['missing_messages'] = gaps[topic].missing
        topics[topic]['messages'] = stream.messages
        if stream.encoding is not None:
            topics[topic]['encoding'] = stream.encoding
    return topics


def summarize_file(path, resolution=None):
    """Return ``{'events': fields}`` for the recording file (.raw, .aedat4) at ``path``.

    A file with IMU samples adds ``'imu'``: samples (as messages), first and last time, rate.
    """
    from vibes_ros.core.recordings import open_recording
    recording = open_recording(path, resolution)
    summary = EventSummary()
    chunks = 0
    with _progress(path.stat().st_size, 'B', PROGRESS_MIN_BYTES) as bar:
        for result in recording.iter_chunks(RAW_CHUNK_BYTES):
            summary.add(result)
            chunks += 1
            bar.update(RAW_CHUNK_BYTES)
    entry = {'type': recording.kind, 'encoding': recording.encoding, 'messages': chunks,
             'size_from': recording.size_source}
    entry.update(summary.report(recording.width, recording.height, recording.stats))
    topics = {'events': entry}
    if getattr(recording, 'has_imu', False):
        from vibes_ros.core.codecs.aedat_file import imu_rate_hz
        imu = recording.imu()
        topics['imu'] = {
            'type': f'{recording.kind} imu', 'messages': int(imu.size),
            't_first_us': _us(int(imu['t'][0])) if imu.size else None,
            't_last_us': _us(int(imu['t'][-1])) if imu.size else None,
            'rate_hz': imu_rate_hz(imu) if imu.size > 1 else None}
    return topics


def format_text(path, topics):
    """Return the human-readable report."""
    lines = [f'{path}']
    for topic, entry in topics.items():
        lines.append(f'{topic}  {entry["type"]}  {entry["messages"]} messages')
        if 'rate_hz' in entry and entry['messages']:
            lines.append(f'  t {entry["t_first_us"]} .. {entry["t_last_us"]} us, '
                         f'{entry["rate_hz"] or 0:.1f} Hz')
        if 'events' not in entry:
            continue
        size = f'{entry["width"]}x{entry["height"]}' if entry['width'] else 'size unknown'
        if 'size_from' in entry:
            size += f' (from {entry["size_from"]})'
        lines.append(f'  {entry.get("encoding", "")} {size}  events {entry["events"]} '
                     f'(on {entry["on"]}, off {entry["off"]})  triggers {entry["triggers"]}')
        lines.append(f'  t {entry["t_first_us"]} .. {entry["t_last_us"]} us')
        lines.append(f'  sums: t {entry["sum_t_us"]} us, x {entry["sum_x"]}, '
                     f'y {entry["sum_y"]}, p {entry["sum_p"]}')
        drops = {name: value for name, value in entry['dropped'].items() if value}
        if drops:
            lines.append('  dropped/repaired: '
                         + ', '.join(f'{name} {value}' for name, value in drops.items()))
    return '\n'.join(lines)


def run(args):
    """Print the summary of ``args.path``."""
    from msg_adapters.bags import BagError
    from vibes_ros.core.recordings import is_recording_file
    path = args.path
    if not path.exists():
        raise CommandError(f'{path} does not exist')
    try:
        topics = (summarize_file(path, args.resolution) if is_recording_file(path)
                  else summarize_bag(path, args.resolution))
    # A bad file header is a ValueError (RawFileError); bad bag contents are BagErrors.
    except (BagError, ValueError, OSError) as error:
        raise CommandError(str(error)) from error
    if args.json:
        print(json.dumps({'topics': topics}))
    else:
        print(format_text(path, topics))
    return 0
