"""Injected faults with real nodes over real DDS: what survives, what is counted, what is lost."""

import logging
import signal

import numpy as np
import pytest
import yaml

from msg_adapters.bags import iter_messages
from msg_adapters.mcap_storage import CHUNK_SIZE
from nodes.ros_harness import EventPacketTalker, node_process
from vibes_ros.core.events import make_events
from vibes_ros.nodes import graph
from vibes_ros.nodes.common import EVENT_QOS, STATE_QOS

pytestmark = pytest.mark.ros

WIDTH, HEIGHT = 640, 480
#: Events per packet: about 10 kB of evt3, so a recording fills several MCAP chunks.
PACKET_EVENTS = 4000


def _packet_events(index, rng):
    """Return the events of packet ``index``: 1 ms of random pixels, time-sorted."""
    t = np.sort(rng.integers(0, 1_000_000, PACKET_EVENTS)) + index * 1_000_000
    return make_events(rng.integers(0, WIDTH, PACKET_EVENTS), rng.integers(0, HEIGHT,
                       PACKET_EVENTS), rng.integers(0, 2, PACKET_EVENTS), t)


def watch_diagnostics(node):
    """Return ``{node name: {key: value}}``, kept up to date from ``/diagnostics``."""
    from diagnostic_msgs.msg import DiagnosticArray
    latest = {}

    def on_diagnostics(message):
        for status in message.status:
            latest[status.name] = {value.key: value.value for value in status.values}
    node.create_subscription(DiagnosticArray, graph.DIAGNOSTICS, on_diagnostics, STATE_QOS)
    return latest


def _written(diagnostics, topic):
    """Return the messages the recorder reported written on ``topic`` (0 before its first)."""
    return int(diagnostics.get('vibes_recorder', {}).get(f'messages {topic}', 0))


@pytest.mark.parametrize('stop_signal', [signal.SIGINT, signal.SIGTERM, signal.SIGKILL],
                         ids=['SIGINT', 'SIGTERM', 'SIGKILL'])
def test_recorder_process_stopped_mid_stream_leaves_a_readable_bag(ros, tmp_path, stop_signal,
                                                                   caplog):
    out = tmp_path / 'bag'
    node = ros.plain_node('talker')
    diagnostics = watch_diagnostics(node)
    talker = EventPacketTalker(node, graph.EVENTS, WIDTH, HEIGHT, EVENT_QOS)
    rng = np.random.default_rng(7)
    with node_process('recorder', tmp_path / 'recorder.log', output=out,
                      topics=[graph.EVENTS], discovery_period=0.05) as recorder:
        ros.wait_for(lambda: talker.get_subscription_count() >= 1, 30, 'the recorder')
        # a first part that the recorder reports written, then the signal mid-stream
        before = 300
        for index in range(before):
            talker.publish(_packet_events(index, rng), index)
        ros.wait_for(lambda: _written(diagnostics, graph.EVENTS) == before, 30,
                     'the recorder to write the first part')
        for index in range(before, before + 100):
            talker.publish(_packet_events(index, rng), index)
            if index == before + 50:
                recorder.send_signal(stop_signal)
        code = recorder.wait(timeout=20)
    log = (tmp_path / 'recorder.log').read_text()
    with caplog.at_level(logging.WARNING, logger='msg_adapters.bags'):
        records = [record for _, _, _, record in iter_messages(out, [graph.EVENTS])]
    seqs = [record.seq for record in records]
    # what the bag holds is the stream from its start, nothing missing in between
    assert seqs == list(range(len(seqs))), log
    if stop_signal == signal.SIGKILL:
        assert code == -signal.SIGKILL and not (out / 'metadata.yaml').exists()
        # the complete chunks are read; the one being filled is lost
        assert 'was not closed' in caplog.text
        packet_bytes = min(len(record.events) for record in records)
        assert before - CHUNK_SIZE // packet_bytes - 1 <= len(seqs) <= before + 51, log
        return
    assert code == 0 and 'Traceback' not in log, log
    assert len(seqs) >= before and 'was not closed' not in caplog.text
    metadata = yaml.safe_load((out / 'metadata.yaml').read_text())
    assert metadata['rosbag2_bagfile_information']['message_count'] == len(seqs)
