"""The event-time token bucket: rate kept over a long stream, bounded bursts, off at rate 0."""

import pytest

from vibes_ros.core.budget import EventBudget


def _stream(budget, rate, packets, count, step_ns):
    """Offer ``packets`` packets of ``count`` events every ``step_ns``; return those admitted."""
    return [k for k in range(packets) if budget.admit((k + 1) * step_ns, count, rate)]


def test_admits_the_rate_over_a_long_stream():
    budget = EventBudget()
    # 10 s of 1 ms packets of 5000 events (5 Mev/s) under a 1 Mev/s budget
    admitted = _stream(budget, 1e6, 10_000, 5000, 1_000_000)
    assert budget.admitted == pytest.approx(10 * 1e6, rel=0.01)
    assert budget.admitted + budget.skipped == 10_000 * 5000
    # spread out, not in bursts: every fifth packet or so
    gaps = [b - a for a, b in zip(admitted, admitted[1:])]
    assert max(gaps) <= 6


def test_a_pause_saves_at_most_one_second_of_budget():
    budget = EventBudget()
    assert budget.admit(0, 100, 1000.0)
    # 10 s later: at most 1000 events (one second) are admitted in a burst
    burst = [budget.admit(10_000_000_000, 100, 1000.0) for _ in range(20)]
    assert sum(burst) == 10


def test_rate_zero_admits_everything_and_old_times_add_nothing():
    budget = EventBudget()
    assert all(budget.admit(k, 10**6, 0.0) for k in range(5)) and budget.skipped == 0
    limited = EventBudget()
    assert limited.admit(5_000_000_000, 10, 100.0)
    # a packet stamped earlier than the last one brings no new budget
    assert [limited.admit(1_000_000_000, 10, 100.0) for _ in range(10)].count(True) == 0
