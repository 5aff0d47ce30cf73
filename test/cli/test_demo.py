"""``vibes demo``: the node graph on a tiny simulated camera, end to end, with its outputs."""

import json
import math
import subprocess
import sys

import pytest

from msg_adapters.bags import topic_types

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_demo_writes_bag_metrics_and_figures(tmp_path):
    out = tmp_path / 'demo'
    result = subprocess.run(
        [sys.executable, '-m', 'vibes_ros', 'demo', '--out', str(out), '--seconds', '0.4',
         '--width', '128', '--height', '96'], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads((out / 'metrics.json').read_text())
    events = report['events']
    assert events['V-EV'] > 10_000 and events['S-EV'] < events['V-EV']
    # Nothing is lost between ingestion and the recorded compensated stream at this size.
    assert events['compensated'] <= events['V-EV']
    assert events['compensated'] > 0.95 * events['V-EV']
    for label in ('S-EV', 'V-EV', 'compensated'):
        for name in ('entropy', 'variance', 'gradient'):
            mean, _ = report['metrics_mean_std'][label][name]
            assert math.isfinite(mean)
    for figure in ('frames_and_slices.png', 'metrics_over_time.png', 'estimate.png'):
        assert (out / figure).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    types = topic_types(out / 'bag')
    assert types['/vibes/events'] == 'event_camera_msgs/msg/EventPacket'
    assert types['/vibes/compensated'] == 'event_camera_msgs/msg/EventPacket'
    assert types['/vibes/motion'] == 'geometry_msgs/msg/TwistWithCovarianceStamped'
    assert f'wrote {out}/bag' in result.stdout


def test_estimate_series_leaves_a_gap_before_the_first_estimate():
    import numpy as np

    from vibes_ros.cli.demo import estimate_series
    omega = 2 * math.pi * 75.0
    rows = np.array([[1e9, 0.0, 0.0, 0.0], [1.5e9, 0.0, 0.0, 0.0], [2e9, omega, 1.2, 1.4],
                     [2.5e9, omega, 1.3, 1.5]])
    t_s, frequency_hz, amplitude_x, amplitude_y = estimate_series(rows)
    assert t_s.tolist() == [0.0, 0.5, 1.0, 1.5]
    assert np.isnan(frequency_hz[:2]).all() and np.isnan(amplitude_x[:2]).all()
    assert frequency_hz[2:].tolist() == pytest.approx([75.0, 75.0])
    assert (amplitude_x[2:].tolist(), amplitude_y[2:].tolist()) == ([1.2, 1.3], [1.4, 1.5])
