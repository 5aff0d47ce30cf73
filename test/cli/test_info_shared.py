"""``vibes info --json`` on every real recording in ../shared/data: the checksums its README gives.

Each README figure was found by two independent decoders (times there in microseconds).
"""

import json

import pytest

from vibes_ros.cli.main import main

TOPIC = '/event_camera/events'


def info_json(path, capsys, *options):
    assert main(['info', str(path), '--json', *options]) == 0
    return json.loads(capsys.readouterr().out)['topics']


def test_evt2_gen3_raw_without_size_line(shared_data, capsys):
    entry = info_json(shared_data / 'evt2_gen3_grass' / 'evt2.raw', capsys)['events']
    assert (entry['encoding'], entry['width'], entry['height']) == ('evt2', 640, 480)
    assert (entry['events'], entry['on'], entry['off']) == (521_252, 185_861, 521_252 - 185_861)
    assert (entry['t_first_us'], entry['t_last_us']) == (913_716_224, 913_812_095)
    assert entry['sum_t_us'] == 476_298_094_656_969
    assert (entry['sum_x'], entry['sum_y']) == (128_979_953, 216_346_680)
    assert not any(entry['dropped'].values())


def test_evt2_gen3_raw_read_at_a_given_resolution(shared_data, capsys):
    entry = info_json(shared_data / 'evt2_gen3_grass' / 'evt2.raw', capsys,
                      '--resolution', '320x240')['events']
    assert (entry['width'], entry['height'], entry['size_from']) == (320, 240, 'resolution given')
    assert entry['events'] + entry['dropped']['out_of_range'] == 521_252


@pytest.mark.parametrize('folder', ['test_data_evt3_trigger'])
def test_evt3_bag(shared_data, capsys, folder):
    entry = info_json(shared_data / folder, capsys)[TOPIC]
    assert (entry['events'], entry['sum_t_us'], entry['sum_x'], entry['sum_y'], entry['sum_p']) \
        == (82_469, 1_222_326_831_810, 42_078_718, 31_656_267, 41_439)
    assert entry['triggers'] == 2


def test_aedat4_dvxplorer_file_with_imu(shared_data, capsys):
    topics = info_json(shared_data / 'aedat4_dvxplorer' / 'sample.aedat4', capsys)
    entry = topics['events']
    assert (entry['type'], entry['width'], entry['height']) == ('aedat4', 320, 240)
    assert (entry['events'], entry['on'], entry['off']) == (111_954, 55_023, 111_954 - 55_023)
    assert (entry['t_first_us'], entry['t_last_us']) == (1_605_537_493_718_345,
                                                         1_605_537_494_308_262)
    assert entry['sum_t_us'] == 179_746_344_603_429_281_628
    assert (entry['sum_x'], entry['sum_y']) == (18_342_405, 15_105_898)
    assert topics['imu']['messages'] == 475 and 780 < topics['imu']['rate_hz'] < 830


def test_libcaer_rollover_bag(shared_data, capsys):
    entry = info_json(shared_data / 'libcaer_rollover', capsys)[TOPIC]
    assert (entry['encoding'], entry['width'], entry['height']) == ('libcaer', 640, 480)
    # event_camera_codecs' golden sums (ns), t as an unsigned 64-bit sum with wrap-around.
    assert entry['sum_t_ns'] % 2**64 == 15_762_826_572_202_229_126
    assert (entry['sum_x'], entry['sum_y'], entry['sum_p']) == (111_651_612, 82_801_007, 181_908)
    assert entry['events'] == 334_331


def test_libcaer_cmp_davis346_bag(shared_data, capsys):
    entry = info_json(shared_data / 'libcaer_cmp_davis346', capsys)[TOPIC]
    assert (entry['encoding'], entry['width'], entry['height']) == ('libcaer_cmp', 346, 260)
    assert (entry['off'], entry['on'], entry['events']) == (360_223, 211_043, 571_266)
    assert entry['t_first_us'] == 1_744_227_144_732_712
    assert not any(entry['dropped'].values())
