"""``vibes process`` on a simulated bag written and read back with real rosbag2 files."""

import json
import math

import numpy as np
import pytest

from msg_adapters.bags import iter_messages
from msg_adapters.event_packet import stamp_ns_of
from vibes_ros.cli.main import main

PARAMS_YAML = """vibes_tracker:
  ros__parameters:
    seeding:
      num_trackers: 4
      seed_events: 30000
      min_separation: 30
      border: 16
    haste:
      rotation_deg: 0.0
    init:
      window_s: 0.2
      omega_min: 40.0
      min_samples: 100
"""


@pytest.fixture(scope='module')
def simulated(tmp_path_factory):
    folder = tmp_path_factory.mktemp('process')
    bag = folder / 'vev'
    assert main(['simulate', '--scene', 'checkerboard', '--recording', 'vev', '--seconds', '0.7',
                 '--resolution', '160x120', '--seed', '3', '--scene-motion', 'static',
                 '--frequency', '45', '--amplitude', '2.0', '1.5', bag.as_posix()]) == 0
    params = folder / 'params.yaml'
    params.write_text(PARAMS_YAML)
    return bag, params


def with_motor_states(bag, out, states):
    """Write a copy of ``bag`` to ``out`` with (seconds after its first message, voltage V)
    motor states on /vibes/motor/state, as the graph's recorder writes them."""
    from msg_adapters.bags import BagWriter
    from msg_adapters.typestore import get_typestore
    from vibes_ros.nodes import graph
    types = get_typestore().types
    messages = list(iter_messages(bag))
    first_ns = min(t_ns for _, _, t_ns, _ in messages)
    with BagWriter(out) as writer:
        for topic, msgtype in dict((m[0], m[1]) for m in messages).items():
            writer.add_topic(topic, msgtype)
        for topic, _, t_ns, record in messages:
            writer.write(topic, t_ns, record)
        writer.add_topic(graph.MOTOR_STATE, 'std_msgs/msg/Float64MultiArray')
        for seconds, voltage in states:
            state = types['std_msgs/msg/Float64MultiArray'](
                layout=types['std_msgs/msg/MultiArrayLayout'](dim=[], data_offset=0),
                data=np.array([voltage, 0.0, 0.0, 0.0, 1.0]))
            writer.write(graph.MOTOR_STATE, first_ns + int(seconds * 1e9), state)
    return first_ns


def test_recorded_motor_voltage_steps_tell_the_pipeline_as_the_tracker_node_is_told(
        simulated, tmp_path, capsys):
    from msg_adapters.bags import iter_event_packets
    bag, params = simulated
    # a millivolt's drift moves the motor's speed by less than init.jump_rad_s; 2.0 -> 2.4 V by
    # about 100 rad/s (the node test's states)
    states = [(0.1, 2.0), (0.2, 2.001), (0.45, 2.4), (5.0, 2.4)]
    first_ns = with_motor_states(bag, tmp_path / 'in', states)
    outputs = {}
    for name, source in (('told', tmp_path / 'in'), ('plain', bag)):
        capsys.readouterr()
        assert main(['process', source.as_posix(), (tmp_path / name).as_posix(), '--params',
                     params.as_posix(), '--json']) == 0
        summary = json.loads(capsys.readouterr().out)
        assert summary['motor_hints'] == (1 if name == 'told' else 0)
        outputs[name] = [(t_ns, result.events) for t_ns, _, _, result in
                         iter_event_packets(tmp_path / name, '/vibes/compensated')]
    # the motor states are copied as recorded, the last one after the events included
    copied = [(t_ns, record.data[0]) for _, _, t_ns, record in
              iter_messages(tmp_path / 'told', ['/vibes/motor/state'])]
    assert copied == [(first_ns + int(seconds * 1e9), voltage) for seconds, voltage in states]
    inputs = np.concatenate([result.events for _, _, _, result in
                             iter_event_packets(bag, '/event_camera/events')])
    # from the first batch after the step the events pass through unchanged; unhinted, the
    # same batches go out compensated
    hint_ns = first_ns + 450_000_000
    for name, passed in (('told', True), ('plain', False)):
        after = [events for t_ns, events in outputs[name] if t_ns > hint_ns][:10]
        start, end = int(after[0]['t'][0]), int(after[-1]['t'][-1])
        window = inputs[(inputs['t'] >= start) & (inputs['t'] <= end)]
        out = np.concatenate(after)
        assert (len(out) == len(window) and np.array_equal(out, window)) == passed


def test_process_writes_compensated_packets_motion_and_tracks(simulated, tmp_path, capsys):
    from msg_adapters.bags import iter_event_packets, iter_messages
    bag, params = simulated
    out = tmp_path / 'out'
    capsys.readouterr()
    assert main(['process', bag.as_posix(), out.as_posix(), '--params', params.as_posix(),
                 '--json']) == 0
    summary = json.loads(capsys.readouterr().out)
    assert set(summary) == {'frequency_hz', 'omega_rad_s', 'amplitude_px', 'phase_rad',
                            'harmonics', 'state', 'tracks', 'events_in', 'events_out',
                            'events_dropped', 'events_held_back', 'motor_hints', 'divergences',
                            'restarts', 'starts_from_event_rate', 'divergences_from_event_rate',
                            'seconds', 'mev_per_s'}
    assert summary['motor_hints'] == 0      # the simulated bag holds no motor states
    # a steady motor the trackers follow: one start, never lost
    assert summary['divergences'] == summary['restarts'] == 0
    # every checked stretch was sharper compensated: none went out unchanged
    assert summary['events_held_back'] == 0
    assert summary['starts_from_event_rate'] == summary['divergences_from_event_rate'] == 0
    # the default model holds three orders: the second and third harmonics are reported
    assert [h['order'] for h in summary['harmonics']] == [2, 3]
    assert all(len(h['amplitude_px']) == len(h['phase_rad']) == 2 for h in summary['harmonics'])
    truth = json.loads((bag / 'ground_truth.json').read_text())
    # floors 0.02 Hz and 0.1 px; this run 0.008 Hz and 0.20 px: on this small checkerboard the
    # trackers in the compensated frame read x 5 % low even under the true motion (README)
    assert summary['frequency_hz'] == pytest.approx(45.0, abs=0.02)
    assert summary['omega_rad_s'] == pytest.approx(2 * math.pi * summary['frequency_hz'])
    np.testing.assert_allclose(summary['amplitude_px'], truth['planes'][0]['amplitude_px'],
                               atol=0.25)
    assert summary['tracks'] and set(summary['tracks'][0]) == {
        'x', 'y', 'amplitude_px', 'phase_rad', 'quality', 'relative_depth', 'relative_depth_std'}
    # one plane: every track moves as the dominant plane
    for track in summary['tracks']:
        assert track['relative_depth'] == pytest.approx(1.0, abs=0.1)
        assert 0.0 < track['relative_depth_std'] < 0.1
    assert summary['events_in'] == summary['events_out'] + summary['events_dropped']

    inputs = [(t, r.events) for t, _, _, r in iter_event_packets(bag, '/event_camera/events')]
    outputs = [(t, r.events) for t, _, _, r in iter_event_packets(out, '/vibes/compensated')]
    assert sum(len(e) for _, e in outputs) == summary['events_out']
    # 1 ms input messages are gathered into batches of 5 ms, each stamped as its first message
    starts = [index for index, (t, _) in enumerate(inputs) if t in {t for t, _ in outputs}]
    assert len(starts) == len(outputs) and starts[0] == 0
    assert len(outputs) < len(inputs) / 4
    stamps_in = [r.header.stamp for _, _, _, r in iter_messages(bag, ['/event_camera/events'])]
    stamps_out = [r.header.stamp for _, _, _, r in iter_messages(out, ['/vibes/compensated'])]
    assert stamps_out == [stamps_in[index] for index in starts]
    for (start, end), (_, batch) in zip(zip(starts, starts[1:] + [len(inputs)]), outputs[:-1]):
        spanned = [e for _, e in inputs[start:end]]
        assert spanned[-1]['t'][-1] - spanned[0]['t'][0] >= 5_000_000
    # before the estimator starts the stream passes unchanged, afterwards events move
    first = np.concatenate([e for _, e in inputs[:starts[1]]])
    np.testing.assert_array_equal(outputs[0][1], first)
    assert any(len(a) != len(b) or np.any(a['x'] != b['x']) for (_, a), b
               in zip(outputs[-10:], [np.concatenate([e for _, e in inputs[start:end]])
                                      for start, end in zip(starts[-10:],
                                                            starts[-9:] + [len(inputs)])]))
    # the input goes on as the graph records it: its evt3 bytes as they came, one message per
    # batch; seq counts each event topic's messages
    forwarded = [r for _, _, _, r in iter_messages(out, ['/vibes/events'])]
    assert b''.join(bytes(r.events) for r in forwarded) == b''.join(
        bytes(r.events) for _, _, _, r in iter_messages(bag, ['/event_camera/events']))
    assert [r.seq for r in forwarded] == list(range(len(outputs)))
    assert [r.seq for _, _, _, r in iter_messages(out, ['/vibes/compensated'])] == [
        r.seq for r in forwarded]
    assert [(r.width, r.height) for _, _, _, r in iter_messages(out, ['/vibes/camera_info'])] == [
        (160, 120)]
    motions = [r for _, _, _, r in iter_messages(out, ['/vibes/motion'])]
    assert len(motions) == len(outputs)
    # the summary's omega: the published ones of the last half second, averaged
    last_ns = stamp_ns_of(motions[-1])
    recent = [r.twist.twist.angular.z for r in motions
              if stamp_ns_of(r) >= last_ns - 500_000_000]
    assert min(recent) <= summary['omega_rad_s'] <= max(recent) and min(recent) < max(recent)
    tracks = [r for _, _, _, r in iter_messages(out, ['/vibes/tracks'])]
    assert tracks and tracks[-1].width == len(summary['tracks'])
    names = [field.name for field in tracks[-1].fields]
    assert names[-2:] == ['relative_depth', 'relative_depth_std']
    points = np.frombuffer(tracks[-1].data, dtype=np.float32).reshape(tracks[-1].width, 11)
    np.testing.assert_allclose(points[:, 1], [t['x'] for t in summary['tracks']], rtol=1e-6)
    np.testing.assert_allclose(points[:, 9], [t['relative_depth'] for t in summary['tracks']],
                               rtol=1e-6)
    harmonics = [r for _, _, _, r in iter_messages(out, ['/vibes/harmonics'])]
    assert len(harmonics) == len(outputs)
    # the last cloud holds the summary's harmonics, with the motion's stamp
    assert harmonics[-1].header.stamp == motions[-1].header.stamp
    points = np.frombuffer(harmonics[-1].data, dtype=np.float64).reshape(2, 9)
    assert points[:, 0].tolist() == [2.0, 3.0]
    np.testing.assert_allclose(points[:, 5:7], [h['amplitude_px'] for h in summary['harmonics']],
                               rtol=1e-9)


def test_batch_s_zero_keeps_one_output_per_input_message(simulated, tmp_path, capsys):
    from msg_adapters.bags import iter_event_packets, iter_messages
    bag, params = simulated
    out = tmp_path / 'out'
    assert main(['process', bag.as_posix(), out.as_posix(), '--params', params.as_posix(),
                 '--batch-s', '0']) == 0
    inputs = [t for t, _, _, _ in iter_event_packets(bag, '/event_camera/events')]
    assert [t for t, _, _, _ in iter_event_packets(out, '/vibes/compensated')] == inputs
    assert len(list(iter_messages(out, ['/vibes/motion']))) == len(inputs)
    assert main(['process', bag.as_posix(), (tmp_path / 'o2').as_posix(),
                 '--batch-s', '-1']) == 2
    assert '--batch-s' in capsys.readouterr().err


@pytest.mark.parametrize('mode', ['global', 'nearest'])
def test_the_compensated_topic_holds_what_the_pipeline_put_out(simulated, tmp_path, mode):
    """An evt3 input's words are rewritten (one plane), a grid of planes encodes the events:
    either way the bag decodes to the pipeline's output batch by batch."""
    from msg_adapters.bags import iter_event_packets
    from vibes_ros.cli.process import bag_packets, batches, DEFAULT_BATCH_S, DEFAULT_TOPIC
    from vibes_ros.core.params import load_params
    from vibes_ros.core.pipeline import VibesPipeline
    bag, params_path = simulated
    params_path_mode = tmp_path / 'params.yaml'
    params_path_mode.write_text(params_path.read_text() + f"""    compensation:
      amplitude_mode: {mode}
""")
    out = tmp_path / 'out'
    assert main(['process', bag.as_posix(), out.as_posix(), '--params',
                 params_path_mode.as_posix()]) == 0
    written = [r.events for _, _, _, r in iter_event_packets(out, '/vibes/compensated')]
    params = load_params(params_path_mode)
    compensated = 0
    with VibesPipeline(params, 160, 120, replay=True) as pipeline:
        batched = list(batches(bag_packets(bag, DEFAULT_TOPIC), int(DEFAULT_BATCH_S * 1e9)))
        assert len(batched) == len(written)
        for batch, events in zip(batched, written):
            out_events, _ = pipeline.process(batch[4])
            np.testing.assert_array_equal(events, out_events)
            compensated += pipeline.compensating
    assert compensated > len(written) / 2


def test_process_gives_each_track_its_depth_and_writes_the_depth_map(tmp_path, capsys):
    bag = tmp_path / 'planes'
    assert main(['simulate', '--scene', 'side_by_side', '--recording', 'vev', '--seconds', '0.6',
                 '--resolution', '320x240', '--seed', '1', '--frequency', '44', '--amplitude',
                 '4.0', '3.0', bag.as_posix()]) == 0
    params = tmp_path / 'params.yaml'
    params.write_text(PARAMS_YAML.replace('num_trackers: 4', 'num_trackers: 12'))
    png = tmp_path / 'depth.png'
    capsys.readouterr()
    assert main(['process', bag.as_posix(), (tmp_path / 'out').as_posix(), '--params',
                 params.as_posix(), '--json', '--depth-map', png.as_posix()]) == 0
    summary = json.loads(capsys.readouterr().out)
    # the near plane (left half) moves twice as far as the far one (right half)
    ratios = {side: [t['relative_depth'] for t in summary['tracks']
                     if (t['x'] < 140) == (side == 'near') and not 140 <= t['x'] < 180]
              for side in ('near', 'far')}
    near, far = np.median(ratios['near']), np.median(ratios['far'])
    assert len(ratios['near']) >= 3 and len(ratios['far']) >= 3
    assert far / near == pytest.approx(0.5, abs=0.05)
    assert summary['depth_map']['png'] == png.as_posix() and png.stat().st_size > 0
    scale = np.load(tmp_path / 'depth.npy')
    assert scale.shape == (10, 13) and scale.dtype == np.float32
    assert summary['depth_map']['confident_tiles'] == int(np.isfinite(scale).sum()) > 20
    left, right = scale[:, :6], scale[:, 7:]
    assert (np.nanmedian(right) / np.nanmedian(left)) == pytest.approx(0.5, abs=0.05)
    # the output bag holds the same map, and vibes eval draws it
    from msg_adapters.bags import iter_messages
    images = [r for _, _, _, r in iter_messages(tmp_path / 'out', ['/vibes/depth'])]
    assert len(images) == 1 and images[0].encoding == '32FC1'
    np.testing.assert_array_equal(
        np.frombuffer(bytes(images[0].data), '<f4').reshape(10, 13), scale)
    figures = tmp_path / 'figures'
    assert main(['eval', (tmp_path / 'out').as_posix(), '--out', figures.as_posix(),
                 '--no-niqe', '--json']) == 0
    assert (figures / 'depth_map.png').stat().st_size > 0


def test_input_without_events_and_bad_paths_are_clear_errors(simulated, tmp_path, capsys):
    from msg_adapters.bags import BagWriter
    from msg_adapters.typestore import EVENT_PACKET
    empty = tmp_path / 'empty'
    with BagWriter(empty) as bag:
        bag.add_topic('/event_camera/events', EVENT_PACKET)
    assert main(['process', empty.as_posix(), (tmp_path / 'o1').as_posix()]) == 2
    assert 'holds no events' in capsys.readouterr().err
    assert not (tmp_path / 'o1').exists()
    assert main(['process', (tmp_path / 'missing').as_posix(), (tmp_path / 'o2').as_posix()]) == 2
    assert 'does not exist' in capsys.readouterr().err
    bag, _ = simulated
    assert main(['process', bag.as_posix(), bag.as_posix()]) == 2
    assert 'exists already' in capsys.readouterr().err
    assert main(['process', bag.as_posix(), (tmp_path / 'o3').as_posix(), '--topic',
                 '/nothing']) == 2
    assert 'not an event topic' in capsys.readouterr().err


def test_file_packets_take_the_given_resolution(shared_data):
    from vibes_ros.cli.process import file_packets
    from vibes_ros.core.recordings import open_recording
    packets = file_packets(open_recording(shared_data / 'evt2_gen3_grass' / 'evt2.raw',
                                          (320, 240)))
    first = next(packets)
    assert first[2:4] == (320, 240)
    assert first[4]['x'].max() < 320 and first[4]['y'].max() < 240
    assert first[4]['t'][-1] - first[4]['t'][0] < 1_000_000


def test_aedat4_input_is_processed_and_its_imu_copied(shared_data, tmp_path, capsys):
    from msg_adapters.bags import topic_types
    source = shared_data / 'aedat4_dvxplorer' / 'sample.aedat4'
    out = tmp_path / 'out'
    assert main(['process', str(source), str(out), '--json']) == 0
    result = json.loads(capsys.readouterr().out)
    assert result['events_in'] == 111_954
    assert topic_types(out)['/vibes/imu'] == 'sensor_msgs/msg/Imu'
    stamps = [t for _, _, t, _ in iter_messages(out, ['/vibes/imu'])]
    assert len(stamps) == 475 and stamps == sorted(stamps)
    # The output starts its EVT 3.0 clock at the first event: no walk up from time 0.
    assert sum(p.stat().st_size for p in out.rglob('*')) < 20 * source.stat().st_size


def test_prefetched_keeps_order_and_raises_the_readers_error_in_place():
    from vibes_ros.cli.process import prefetched

    def failing():
        yield from range(10)
        raise ValueError('bad message 10')

    seen = []
    with pytest.raises(ValueError, match='bad message 10'):
        for item in prefetched(failing(), depth=2):
            seen.append(item)
    assert seen == list(range(10))
    # a consumer that stops early leaves no worker behind
    for item in prefetched(iter(range(1000)), depth=2):
        if item == 3:
            break


def test_a_processed_bag_has_the_topics_and_types_the_graph_records(simulated, tmp_path):
    from msg_adapters.bags import topic_types
    from vibes_ros.cli.eval import _event_topic
    from vibes_ros.nodes import graph
    bag, params = simulated
    out = tmp_path / 'out'
    assert main(['process', bag.as_posix(), out.as_posix(), '--params', params.as_posix()]) == 0
    packet = 'event_camera_msgs/msg/EventPacket'
    assert topic_types(out) == {
        graph.CAMERA_INFO: 'sensor_msgs/msg/CameraInfo', graph.EVENTS: packet,
        graph.COMPENSATED: packet, graph.HARMONICS: 'sensor_msgs/msg/PointCloud2',
        graph.MOTION: 'geometry_msgs/msg/TwistWithCovarianceStamped',
        graph.TRACKS: 'sensor_msgs/msg/PointCloud2'}
    # `vibes eval` takes the compensated stream of such a bag unless told otherwise
    assert _event_topic(out, None)[0] == graph.COMPENSATED
    assert _event_topic(out, graph.EVENTS)[0] == graph.EVENTS


def test_an_evt3_raw_file_goes_on_as_its_bytes(evt3_trigger_bag, tmp_path, capsys):
    """A real 1280x720 EVT 3.0 recording written as a .raw: its words pass on undecoded."""
    from msg_adapters.bags import iter_event_packets
    from vibes_ros.core.codecs.raw_file import write_raw_file
    from vibes_ros.core.events import join_events
    from vibes_ros.core.recordings import open_recording
    payload = b''.join(bytes(r.events) for _, _, _, r in iter_messages(
        evt3_trigger_bag, ['/event_camera/events']))
    raw = tmp_path / 'trigger.raw'
    write_raw_file(raw, payload, 1280, 720)
    out = tmp_path / 'out'
    assert main(['process', str(raw), str(out), '--json']) == 0
    summary = json.loads(capsys.readouterr().out)
    forwarded = [r for _, _, _, r in iter_messages(out, ['/vibes/events'])]
    assert len(forwarded) > 1 and b''.join(bytes(r.events) for r in forwarded) == payload
    assert [r.seq for r in forwarded] == list(range(len(forwarded)))
    # no vibration in this recording: the rewritten words decode to the file's events
    decoded = join_events([result.events for result in open_recording(raw).iter_chunks()])
    compensated = join_events([r.events for _, _, _, r in iter_event_packets(
        out, '/vibes/compensated')])
    assert summary['frequency_hz'] is None and len(decoded) == summary['events_in'] == 82_469
    np.testing.assert_array_equal(compensated, decoded)
