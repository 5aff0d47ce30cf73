"""``vibes info``: per-topic summaries of real and generated bags, counted drops, clear errors."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from msg_adapters.bags import BagWriter, iter_messages
from msg_adapters.dvs import events_to_dvs
from msg_adapters.event_packet import events_to_packet, PacketWriter
from msg_adapters.pointcloud import camera_info
from msg_adapters.typestore import CAMERA_INFO, DVS_EVENT_ARRAY, EVENT_PACKET
from vibes_ros.cli import info
from vibes_ros.cli.main import main
from vibes_ros.core.codecs import get_encoder
from vibes_ros.core.codecs.raw_file import write_raw_file
from vibes_ros.core.events import make_events

TOPIC = '/event_camera/events'


def info_json(path, capsys):
    assert main(['info', str(path), '--json']) == 0
    return json.loads(capsys.readouterr().out)['topics']


def info_error(path, capsys):
    assert main(['info', str(path)]) == 2
    captured = capsys.readouterr()
    assert 'Traceback' not in captured.err
    return captured.err


def evt3(*words):
    """EVT 3.0 bytes of ``(type, value)`` words."""
    return np.array([(kind << 12) | value for kind, value in words], dtype='<u2').view(np.uint8)


#: One ON event at x=10, y=3, t=5 us, after the time is known.
ONE_EVENT = ((0x8, 0), (0x6, 5), (0x0, 3), (0x2, (1 << 11) | 10))


def write_packets(path, payloads, encoding='evt3', width=1280, height=720):
    with BagWriter(path) as writer:
        writer.add_topic(TOPIC, EVENT_PACKET)
        for seq, payload in enumerate(payloads):
            packet = events_to_packet(np.asarray(payload, dtype=np.uint8), encoding=encoding,
                                      width=width, height=height, stamp_ns=seq, seq=seq,
                                      record=True)
            writer.write(TOPIC, seq, packet)
    return path


def test_real_recording_reports_the_known_sums(evt3_trigger_bag, capsys):
    topics = info_json(evt3_trigger_bag, capsys)
    entry = topics[TOPIC]
    # ../shared/data/README.md: sum t = 1,222,326,831,810,000 ns.
    assert entry['sum_t_us'] == 1_222_326_831_810_000 // 1000
    assert (entry['events'], entry['sum_x'], entry['sum_y'], entry['sum_p']) == (
        82_469, 42_078_718, 31_656_267, 41_439)
    assert (entry['on'], entry['off']) == (41_439, 82_469 - 41_439)
    assert (entry['type'], entry['messages'], entry['triggers']) == (EVENT_PACKET, 105, 2)
    assert (entry['width'], entry['height']) == (1280, 720)
    count = entry['events']
    assert count * entry['t_first_us'] <= entry['sum_t_us'] <= count * entry['t_last_us']
    assert set(entry['dropped']) >= {'out_of_range', 'unknown_words', 'truncated_bytes'}


def test_raw_file_reports_under_the_events_key(evt3_trigger_bag, tmp_path, capsys):
    payload = b''.join(bytes(record.events) for _, _, _, record in iter_messages(evt3_trigger_bag))
    raw = tmp_path / 'recording.raw'
    write_raw_file(raw, payload, 1280, 720)
    bag_entry = info_json(evt3_trigger_bag, capsys)[TOPIC]
    raw_entry = info_json(raw, capsys)['events']
    fields = ('events', 'on', 'off', 'sum_t_us', 'sum_x', 'sum_y', 'sum_p', 'triggers', 'width',
              'height', 't_first_us', 't_last_us')
    assert {name: raw_entry[name] for name in fields} == {name: bag_entry[name] for name in fields}
    assert raw_entry['encoding'] == 'evt3'


def test_raw_file_with_a_bad_header_is_a_clear_error(tmp_path, capsys):
    raw = tmp_path / 'broken.raw'
    raw.write_bytes(b'% evt 2.1\n% format EVT21;height=720;width=1280\n% end\n' + bytes(64))
    assert str(raw) in info_error(raw, capsys)


def test_progress_bar_goes_to_stderr_for_long_inputs(evt3_trigger_bag, capsys, monkeypatch):
    monkeypatch.setattr(info, 'PROGRESS_MIN_MESSAGES', 100)  # the bag has 105 messages
    assert main(['info', str(evt3_trigger_bag), '--json']) == 0
    captured = capsys.readouterr()
    assert '/105 [' in captured.err and 'msg/s' in captured.err
    monkeypatch.setattr(info, 'PROGRESS_MIN_MESSAGES', 106)
    assert main(['info', str(evt3_trigger_bag), '--json']) == 0
    assert capsys.readouterr().err == ''


def test_text_report_names_topic_type_and_counts(evt3_trigger_bag, capsys):
    assert main(['info', str(evt3_trigger_bag)]) == 0
    out = capsys.readouterr().out
    assert f'{TOPIC}  {EVENT_PACKET}  105 messages' in out
    assert 'events 82469 (on 41439, off 41030)' in out
    assert 'x 42078718, y 31656267, p 41439' in out


def test_generated_bag_reports_its_events_and_plain_topics(tmp_path, capsys):
    rng = np.random.default_rng(5)
    t_us = np.cumsum(rng.integers(0, 50, 4000))
    events = make_events(rng.integers(0, 640, t_us.size), rng.integers(0, 480, t_us.size),
                         rng.integers(0, 2, t_us.size), t_us * 1000 + 7)
    bag = tmp_path / 'bag'
    packets = PacketWriter(640, 480, 'mono')
    with BagWriter(bag) as writer:
        writer.add_topic(TOPIC, EVENT_PACKET)
        writer.add_topic('/camera_info', CAMERA_INFO)
        writer.add_topic('/dvs', DVS_EVENT_ARRAY)
        writer.write('/camera_info', 0, camera_info(640, 480, record=True))
        for index, chunk in enumerate(np.array_split(events, 9)):
            writer.write(TOPIC, index + 1, packets.pack(chunk, index, record=True))
        writer.write('/dvs', 20, events_to_dvs(events[:10], 640, 480, 0, record=True))
    topics = info_json(bag, capsys)
    assert topics['/camera_info'] == {'type': CAMERA_INFO, 'messages': 1}
    entry = topics[TOPIC]
    assert (entry['messages'], entry['events'], entry['encoding']) == (9, 4000, 'mono')
    assert entry['sum_t_us'] == int(events['t'].sum()) / 1000  # not whole microseconds
    assert entry['t_first_us'] == events['t'][0] / 1000
    assert entry['sum_x'] == int(events['x'].sum())
    assert entry['on'] == int(np.count_nonzero(events['p'] == 1))
    assert topics['/dvs']['events'] == 10 and topics['/dvs']['encoding'] == 'dvs'


def test_messages_missing_by_seq_are_counted(tmp_path, capsys):
    # a recording that lost two packets between the driver and the recorder
    events = make_events(np.arange(60) % 640, 5, 1, np.arange(60) * 1000)
    bag = tmp_path / 'bag'
    packets = PacketWriter(640, 480)
    with BagWriter(bag) as writer:
        writer.add_topic(TOPIC, EVENT_PACKET)
        for index, chunk in enumerate(np.array_split(events, 6)):
            if index == 4:
                packets.seq += 2
            writer.write(TOPIC, index, packets.pack(chunk, index, record=True))
    assert info_json(bag, capsys)[TOPIC]['dropped']['missing_messages'] == 2
    assert main(['info', str(bag)]) == 0
    assert 'missing_messages 2' in capsys.readouterr().out


def test_bare_mcap_file_is_summarised(tmp_path, capsys):
    bag = write_packets(tmp_path / 'bag', [evt3(*ONE_EVENT)])
    entry = info_json(next(bag.glob('*.mcap')), capsys)[TOPIC]
    assert (entry['events'], entry['sum_x'], entry['sum_y'], entry['t_first_us']) == (1, 10, 3, 5)


def test_odd_length_and_truncated_payloads_are_counted_drops(tmp_path, capsys):
    payload = evt3(*ONE_EVENT)
    bag = write_packets(tmp_path / 'bag', [payload[:-1], np.append(payload, 0x12)])
    entry = info_json(bag, capsys)[TOPIC]
    assert entry['dropped']['truncated_bytes'] >= 1
    assert entry['messages'] == 2


def test_unknown_word_codes_are_counted_drops(tmp_path, capsys):
    bag = write_packets(tmp_path / 'bag', [evt3(*ONE_EVENT, (0x1, 0), (0x9, 7), (0xB, 1))])
    entry = info_json(bag, capsys)[TOPIC]
    assert entry['dropped']['unknown_words'] == 3
    assert entry['events'] == 1


def test_out_of_range_addresses_are_counted_drops(tmp_path, capsys):
    words = ((0x8, 0), (0x6, 5), (0x0, 3), (0x2, 700), (0x0, 500), (0x2, 10), (0x0, 3),
             (0x2, 11))
    bag = write_packets(tmp_path / 'bag', [evt3(*words)], width=640, height=480)
    entry = info_json(bag, capsys)[TOPIC]
    assert entry['dropped']['out_of_range'] == 2
    assert (entry['events'], entry['sum_x']) == (1, 11)


def test_time_going_backwards_is_held_and_counted(tmp_path, capsys):
    words = ((0x8, 0), (0x6, 811), (0x0, 3), (0x2, 10), (0x6, 800), (0x2, 11))
    bag = write_packets(tmp_path / 'bag', [evt3(*words)])
    entry = info_json(bag, capsys)[TOPIC]
    assert entry['dropped']['backsteps'] == 1
    assert entry['t_first_us'] == entry['t_last_us'] == 811


def test_empty_packets_are_counted_messages(tmp_path, capsys):
    bag = write_packets(tmp_path / 'bag', [[], evt3(*ONE_EVENT), []])
    entry = info_json(bag, capsys)[TOPIC]
    assert (entry['messages'], entry['events']) == (3, 1)


def test_bag_without_events_reports_nulls(tmp_path, capsys):
    bag = write_packets(tmp_path / 'bag', [[]])
    entry = info_json(bag, capsys)[TOPIC]
    assert (entry['events'], entry['t_first_us'], entry['sum_t_us']) == (0, None, 0)


@pytest.mark.parametrize('encoding, match', [
    ('evt21', 'evt3'), ('', 'empty encoding'), ('mono ', 'mono')])
def test_wrong_or_empty_encoding_is_a_clear_error(tmp_path, capsys, encoding, match):
    bag = write_packets(tmp_path / 'bag', [evt3(*ONE_EVENT)], encoding=encoding)
    assert match in info_error(bag, capsys)


@pytest.mark.parametrize('width, height, match', [
    (0, 720, 'non-zero'), (1280, 0, 'non-zero'), (4096, 720, 'width')])
def test_bad_sensor_size_is_a_clear_error(tmp_path, capsys, width, height, match):
    bag = write_packets(tmp_path / 'bag', [evt3(*ONE_EVENT)], width=width, height=height)
    error = info_error(bag, capsys)
    assert match in error and f'topic {TOPIC}' in error


def test_missing_path_is_a_clear_error(tmp_path, capsys):
    assert 'does not exist' in info_error(tmp_path / 'nothing', capsys)


def test_corrupt_bag_fails_cleanly_in_a_real_process(tmp_path):
    bag = write_packets(tmp_path / 'bag', [evt3(*ONE_EVENT)] * 50)
    mcap = next(bag.glob('*.mcap'))
    mcap.write_bytes(mcap.read_bytes()[:200])
    completed = subprocess.run([sys.executable, '-m', 'vibes_ros', 'info', str(bag)],
                               capture_output=True, text=True, timeout=60, env=os.environ)
    assert completed.returncode == 2
    assert 'vibes info: error:' in completed.stderr and str(bag) in completed.stderr
    assert 'Traceback' not in completed.stderr


def test_resolution_overrides_the_size_of_bag_packets(tmp_path, capsys):
    bag = write_packets(tmp_path / 'bag', [evt3(*ONE_EVENT)], width=8, height=2)
    assert info_json(bag, capsys)[TOPIC]['events'] == 0  # y=3 lies outside 8x2
    assert main(['info', str(bag), '--json', '--resolution', '64x64']) == 0
    entry = json.loads(capsys.readouterr().out)['topics'][TOPIC]
    assert (entry['width'], entry['height'], entry['events']) == (64, 64, 1)


def test_bad_resolution_is_a_usage_error(evt3_trigger_bag, capsys):
    with pytest.raises(SystemExit):
        main(['info', str(evt3_trigger_bag), '--resolution', '1280by720'])
    assert 'WIDTHxHEIGHT' in capsys.readouterr().err


def test_raw_file_without_a_size_is_read_with_a_warning_line(tmp_path, capsys):
    events = make_events([5, 99], [3, 49], [1, 0], [1000, 2000])
    raw = tmp_path / 'nameless.raw'
    payload = get_encoder('evt3', 1280, 720).encode(events).tobytes()
    raw.write_bytes(b'% evt 3.0\n% end\n' + payload)  # no size line, no sensor named
    assert main(['info', str(raw)]) == 0
    captured = capsys.readouterr()
    assert 'vibes info: warning: ' in captured.err and 'largest coordinates' in captured.err
    assert 'Traceback' not in captured.err
    assert '100x50 (from largest coordinates)' in captured.out
