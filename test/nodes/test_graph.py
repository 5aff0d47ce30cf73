"""The whole node graph on simulated input: true frequency and amplitude, sharper output."""

import numpy as np
import pytest

from msg_adapters.bags import iter_event_packets, iter_messages, topic_types
from vibes_ros.core.compensation import compensate, global_grid
from vibes_ros.core.events import EVENT_DTYPE
from vibes_ros.core.metrics import count_frames, count_variance
from vibes_ros.nodes.compensator import CompensatorNode
from vibes_ros.nodes.ingest import IngestNode
from vibes_ros.nodes.recorder import RecorderNode
from vibes_ros.nodes.tracker import TrackerNode

pytestmark = pytest.mark.ros

FREQUENCY_HZ = 40.0
AMPLITUDE_PX = (2.0, 1.5)
SECONDS = 1.0


@pytest.fixture(scope='module')
def simulated_bag(tmp_path_factory):
    """Simulate a static checkerboard seen by a vibrating camera into a driver-style bag."""
    from vibes_ros.cli.simulate import write_simulation_bag
    from vibes_ros.core.simulation import SimulationConfig, Simulator
    simulator = Simulator(SimulationConfig(
        scene='checkerboard', scene_motion='static', recording='vev', seconds=SECONDS,
        width=346, height=260, frequency_hz=FREQUENCY_HZ, amplitude_px=AMPLITUDE_PX, seed=1))
    bag = tmp_path_factory.mktemp('graph') / 'sim'
    write_simulation_bag(simulator, bag, progress=False)
    return bag, simulator.ground_truth


def _sharpness(events, width, height):
    """Return the mean count variance of 10 ms frames (higher: sharper edges)."""
    _, frames = count_frames(events, width, height, 10_000_000)
    return float(np.mean([count_variance(frame) for frame in frames]))


def _compensated_by(events, truth, gain):
    """Return ``events`` moved back by ``gain`` times the true motion of the first plane."""
    # truth: d = A cos(w t + phi) = -A sin(phi) sin(w t) + A cos(phi) cos(w t)
    (a_x, b_x), (a_y, b_y) = ((-gain * amplitude * np.sin(phase), gain * amplitude * np.cos(phase))
                              for amplitude, phase in zip(truth.planes[0].amplitude_px,
                                                          truth.phase_rad))
    out, _ = compensate(events, 0, 0.0, truth.omega_rad_s, global_grid(a_x, b_x, a_y, b_y),
                        346, 260)
    return out


def test_graph_recovers_vibration_and_sharpens_events(ros, simulated_bag, tmp_path):
    bag, truth = simulated_bag
    out = tmp_path / 'recording'
    recorder = ros.add(RecorderNode, output=str(out), discovery_period=0.05,
                       topics=['/vibes/events', '/vibes/compensated', '/vibes/motion'])
    compensator = ros.add(CompensatorNode, preview_rate_hz=5.0)
    tracker = ros.add(TrackerNode)
    # Replay once tracker, compensator and recorder subscribed to the events and the recorder
    # also to /vibes/compensated (it finds /vibes/motion during the delay).
    ingest = ros.add(IngestNode, source='bag', path=str(bag), topic='', rate=1.0,
                     wait_for_subscribers=3, wait_for_topics=['/vibes/compensated'],
                     start_delay_s=0.5)
    ros.wait_for(ingest.finished.is_set, 30, 'the bag to be ingested')
    total = ingest.counters['events']
    assert total > 100_000 and ingest.counters['invalid_packets'] == 0
    ros.wait_for(lambda: compensator.counters['events_in'] == total, 60, 'compensation of all')
    ros.wait_for(lambda: tracker.counters['events'] == total, 60, 'tracking of all events')

    estimate = tracker.pipeline.estimate
    assert estimate is not None and estimate.state == 'tracking'
    # the floors of the accuracy benchmark: 0.02 Hz, 0.1 px; these runs 0.003 Hz and 0.06-0.24
    # px: the trackers in the compensated frame read this checkerboard's x about 10 % low and
    # the sharpest plane of 50 ms that lifts it moves y by up to 0.2 px (README, known limits)
    assert estimate.frequency_hz == pytest.approx(truth.frequency_hz, abs=0.02)
    plane = truth.planes[0]
    assert estimate.amplitude_px == pytest.approx(plane.amplitude_px, abs=0.25)

    packets = compensator.counters['messages']
    ros.wait_for(lambda: recorder.counts.get('/vibes/compensated', 0) == packets, 10,
                 'the recorder to write every compensated packet')
    ros.remove(recorder)
    raw = np.concatenate([result.events for _, _, _, result
                          in iter_event_packets(out, '/vibes/events')], dtype=EVENT_DTYPE)
    motion = [record.twist.twist.angular.z
              for _, _, _, record in iter_messages(out, ['/vibes/motion'])]
    # every event stream is recorded as the driver would send it: EventPacket evt3, the
    # input as the bag held it (forwarded, not encoded again), each seq counted from 0
    types = topic_types(out)
    assert types['/vibes/events'] == types['/vibes/compensated'] == (
        'event_camera_msgs/msg/EventPacket')
    forwarded = [record for _, _, _, record in iter_messages(out, ['/vibes/events'])]
    assert b''.join(bytes(record.events) for record in forwarded) == b''.join(
        bytes(record.events) for _, _, _, record in iter_messages(bag, ['/event_camera/events']))
    assert [record.seq for record in forwarded] == list(range(len(forwarded)))
    assert compensator.counters['sequence_gaps'] == tracker.counters['sequence_gaps'] == 0
    compensated = np.concatenate([result.events for _, _, _, result
                                  in iter_event_packets(out, '/vibes/compensated')],
                                 dtype=EVENT_DTYPE)
    assert len(raw) == total
    assert motion and motion[-1] / (2 * np.pi) == pytest.approx(truth.frequency_hz, abs=0.02)
    # Judge the second half, where the estimator has long been initialised.
    half = int(raw['t'][0] + (raw['t'][-1] - raw['t'][0]) // 2)
    sharp_raw = _sharpness(raw[raw['t'] >= half], 346, 260)
    sharp_compensated = _sharpness(compensated[compensated['t'] >= half], 346, 260)
    late = raw[raw['t'] >= half]
    # as sharp as the true motion makes it (this run: 0.99 of it), a bar that compensating
    # with 40 % of the true amplitude misses (it stays 1.2x the raw events)
    bar = 0.95 * _sharpness(_compensated_by(late, truth, 1.0), 346, 260)
    assert _sharpness(_compensated_by(late, truth, 0.4), 346, 260) < bar
    assert sharp_compensated > bar and sharp_compensated > 1.4 * sharp_raw
