"""Compensated output that goes out only where it is at least as sharp as its input.

Where the motor changes speed unannounced, the filter compensates with the old frequency until
a sharpness check or its innovations catch it (20-45 ms of sensor time): that output is
blurrier than the vibrating stream itself. ``CheckedOutput`` holds the pipeline's output for
each ``CHECK_NS`` of sensor time and compares its count variance with the input's over that
stretch: the stretch goes out compensated where it is at least ``floor`` times as sharp, else
every packet of it goes out as it came. So the stream is never compensated with a motion that
blurs it, at the cost of one stretch and one packet of latency: for recordings
(``vibes process``, the benchmarks), not for a robot's live stream, whose motor node says when
the speed changes.
"""

import collections

from vibes_ros.core.compensation_evt3 import unshifted
from vibes_ros.core.events import time_ordered
from vibes_ros.core.metrics.accumulation import RunningCountVariance

#: Sensor time over which output and input are compared: the stretches end on its multiples.
CHECK_NS = 10_000_000

#: A packet as it goes out: the caller's tag, its events, whether they are compensated, and the
#: pipeline's emitted_shift for them (unshifted() where they went out unchanged).
Released = collections.namedtuple('Released', 'tag events compensated shift')


class CheckedOutput:
    """Wrap a VibesPipeline: ``process(events, tag)`` -> the packets released, in order."""

    def __init__(self, pipeline, floor=1.0):
        """Check ``pipeline``'s output; a stretch passes at ``floor`` x the input's variance."""
        self.pipeline = pipeline
        self.floor = floor
        width, height = pipeline.params.width, pipeline.params.height
        self._input = RunningCountVariance(width, height)
        self._output = RunningCountVariance(width, height)
        #: (input events, events dropped, Released) of the packets of this stretch.
        self._held = []
        self._end_ns = None
        #: Whether this stretch holds a compensated packet: its packets are being counted.
        self._counting = False
        #: Events the pipeline compensated that went out unchanged, their stretch blurred.
        self.events_held_back = 0

    def process(self, events, tag=None):
        """Feed the pipeline one packet; return the list of Released that it let go.

        ``events`` is held until its stretch ends: the caller must not reuse its memory.
        """
        released = []
        if self._end_ns is not None and len(events) and int(events['t'][0]) >= self._end_ns:
            released = self._release()
        out, stats = self.pipeline.process(events)
        compensated = _compensated(events, stats)
        if compensated and not self._counting:
            # the whole stretch, raw packets included: a frame that mixes the two blurs
            self._counting = True
            for before, _, held in self._held:
                self._count(before, held.events)
        self._held.append((events, stats.events_dropped,
                           Released(tag, out, compensated, self.pipeline.emitted_shift)))
        if self._counting:
            # counted while the packet is still in cache, not when the stretch ends
            self._count(events, out)
        if self._end_ns is None and len(events):
            self._end_ns = (int(events['t'][0]) // CHECK_NS + 1) * CHECK_NS
        return released

    def flush(self):
        """Return what is still held, judged on the stretch so far (the recording ended)."""
        return self._release()

    def _release(self):
        """Return the stretch's packets, compensated where it passed; start the next one."""
        passed = True
        if self._counting:
            before, after = self._input.take(), self._output.take()
            passed = after >= self.floor * before
        totals = self.pipeline.totals
        released = []
        for events, dropped, held in self._held:
            if passed or not held.compensated:
                released.append(held)
                continue
            # the pipeline ordered the packet in time; what goes out unchanged must be too
            events = time_ordered(events)
            released.append(Released(held.tag, events, False,
                                     None if held.shift is None else unshifted()))
            self.events_held_back += len(events)
            totals.events_out += len(events) - len(held.events)
            totals.events_dropped -= dropped
            totals.events_passed_through += len(events)
        self._held = []
        self._end_ns = None
        self._counting = False
        return released

    def _count(self, events, out):
        self._input.add(events)
        self._output.add(out)


class UncheckedOutput:
    """The same interface as CheckedOutput, every packet released as the pipeline put it out."""

    def __init__(self, pipeline):
        """Pass ``pipeline``'s output on."""
        self.pipeline = pipeline
        self.events_held_back = 0

    def process(self, events, tag=None):
        """Feed the pipeline one packet; return [Released] of it."""
        out, stats = self.pipeline.process(events)
        return [Released(tag, out, _compensated(events, stats), self.pipeline.emitted_shift)]

    def flush(self):
        """Return nothing: nothing is held."""
        return []


def _compensated(events, stats):
    """Return whether the pipeline put ``events`` out compensated (PipelineStats ``stats``)."""
    return len(events) > 0 and not stats.events_passed_through


def pipeline_output(pipeline, params):
    """Return the output stream of ``pipeline`` that ``params.compensation.checked`` asks for."""
    return CheckedOutput(pipeline) if params.compensation.checked else UncheckedOutput(pipeline)
