"""The checked output: compensated only over stretches where it is sharper than the stream."""

import dataclasses

import numpy as np
import pytest

from vibes_ros.core.checked_output import (
    CHECK_NS, CheckedOutput, UncheckedOutput, pipeline_output)
from vibes_ros.core.compensation_evt3 import unshifted
from vibes_ros.core.events import empty_events
from vibes_ros.core.metrics.accumulation import RunningCountVariance
from vibes_ros.core.params import HasteParams, InitParams, SeedingParams, VibesParams
from vibes_ros.core.pipeline import VibesPipeline

WIDTH, HEIGHT = 160, 120
#: the start runs in the calling thread, so both runs of a recording see the same results
PARAMS = VibesParams(
    haste=HasteParams(rotation_deg=0.0),
    seeding=SeedingParams(num_trackers=4, seed_events=30000, min_separation=30, border=16),
    init=InitParams(window_s=0.2, omega_min=40.0, min_samples=100, recheck_s=0.2,
                    background=False))


def simulate(**overrides):
    from vibes_ros.core.simulation import SimulationConfig, simulate as run
    config = dict(scene='checkerboard', recording='vev', seconds=1.2, width=WIDTH,
                  height=HEIGHT, seed=7, scene_motion='static', frequency_hz=45.0,
                  amplitude_px=(2.5, 2.0))
    config.update(overrides)
    return run(SimulationConfig(**config)).events


def packets(events, step_ns=1_000_000):
    edges = np.searchsorted(events['t'], np.arange(0, int(events['t'][-1]) + step_ns, step_ns))
    return [events[a:b] for a, b in zip(edges[:-1], edges[1:]) if b > a]


def run(output_class, events):
    """Return (the packets fed, the Released in order, the pipeline's totals, the output)."""
    fed = packets(events)
    with VibesPipeline(PARAMS, WIDTH, HEIGHT) as pipeline:
        stream = output_class(pipeline)
        released = [item for index, packet in enumerate(fed)
                    for item in stream.process(packet, index)]
        released += stream.flush()
    return fed, released, pipeline.totals, stream


def window_variances(events, t0, t1):
    """Return the count variance of each CHECK_NS window of ``events`` in [t0, t1)."""
    frame = RunningCountVariance(WIDTH, HEIGHT)
    values = []
    for start in range(t0, t1, CHECK_NS):
        frame.add(events[(events['t'] >= start) & (events['t'] < start + CHECK_NS)])
        values.append(frame.take())
    return np.array(values)


@pytest.fixture(scope='module')
def motor_step():
    """A 45 Hz vibration whose motor steps to 34 Hz at 0.6 s, untold: the filter lags it."""
    return simulate(frequency_step=(0.6, 34.0))


def test_a_stretch_blurred_by_a_motor_step_goes_out_as_it_came(motor_step):
    raw = window_variances(motor_step, 600_000_000, 900_000_000)
    worst = {}
    for output_class in (UncheckedOutput, CheckedOutput):
        fed, released, totals, stream = run(output_class, motor_step)
        # every packet once, in order; held back, its events exactly as they came
        assert [item.tag for item in released] == list(range(len(fed)))
        for item in released:
            if not item.compensated:
                assert np.array_equal(item.events, fed[item.tag])
                assert item.shift is None or np.array_equal(item.shift[3], unshifted()[3])
        out = np.concatenate([item.events for item in released])
        assert totals.events_in == len(motor_step) == totals.events_out + totals.events_dropped
        assert totals.events_out == len(out)
        worst[output_class] = (window_variances(out, 600_000_000, 900_000_000) / raw).min()
    # the filter compensated with 45 Hz for a while after the step: blurrier than the raw
    # stream (0.89 of it); checked, each such stretch goes out raw instead
    assert worst[UncheckedOutput] < 0.95
    assert worst[CheckedOutput] >= 0.999
    assert stream.events_held_back > 0
    assert totals.events_passed_through >= stream.events_held_back


def test_a_steady_vibration_goes_out_as_the_pipeline_compensated_it():
    events = simulate(seconds=0.8)
    _, unchecked, _, _ = run(UncheckedOutput, events)
    _, checked, totals, stream = run(CheckedOutput, events)
    assert stream.events_held_back == 0
    assert sum(item.compensated for item in checked) > len(checked) / 2
    assert len(checked) == len(unchecked)
    for got, want in zip(checked, unchecked):
        assert got.tag == want.tag and got.compensated == want.compensated
        assert np.array_equal(got.events, want.events)
    assert totals.events_in == totals.events_out + totals.events_dropped


def test_empty_and_unsorted_packets_are_held_and_released_in_order():
    events = simulate(seconds=0.05)
    with VibesPipeline(PARAMS, WIDTH, HEIGHT) as pipeline:
        stream = CheckedOutput(pipeline)
        first = events[:500]
        assert stream.process(first[::-1].copy(), 'unsorted') == []
        assert stream.process(empty_events(), 'empty') == []
        # the next stretch's first packet lets the first stretch go
        later = events[events['t'] >= CHECK_NS][:100]
        released = stream.process(later, 'later')
        assert [item.tag for item in released] == ['unsorted', 'empty']
        # still waiting for a start: passed through, in time order
        out = released[0].events
        assert not released[0].compensated and np.array_equal(out['t'], first['t'])
        assert np.array_equal(np.sort(out), np.sort(first))
        assert len(released[1].events) == 0
        assert [item.tag for item in stream.flush()] == ['later']
        assert stream.flush() == []


def test_the_parameter_chooses_the_output():
    with VibesPipeline(PARAMS, WIDTH, HEIGHT) as pipeline:
        assert isinstance(pipeline_output(pipeline, PARAMS), CheckedOutput)
        unchecked = dataclasses.replace(
            PARAMS, compensation=dataclasses.replace(PARAMS.compensation, checked=False))
        assert isinstance(pipeline_output(pipeline, unchecked), UncheckedOutput)
