"""A token bucket over event time: admit whole packets up to a rate of events per second.

Used where a consumer can process fewer events than the stream carries (the tracker) and must
stay current rather than fall behind: packets beyond the budget are skipped, not queued.
"""


class EventBudget:
    """Admit packets while their events fit ``rate`` events per second of event time.

    ``admit(t_last_ns, count, rate)``: ``t_last_ns`` is the packet's newest event time; a rate
    of 0 admits everything. At most one second of budget is saved up, so a burst after a pause
    stays bounded. ``admitted`` and ``skipped`` count events.
    """

    def __init__(self):
        """Start with no history: the first packet is admitted."""
        self._last_ns = None
        self._allowance = 0.0
        self.admitted = 0
        self.skipped = 0

    def admit(self, t_last_ns, count, rate):
        """Return whether a packet of ``count`` events ending at ``t_last_ns`` fits the budget."""
        t_last_ns = int(t_last_ns)
        if rate <= 0.0:
            self.admitted += count
            return True
        if self._last_ns is None:
            self._last_ns, self._allowance = t_last_ns, float(count)
        elapsed_s = max(t_last_ns - self._last_ns, 0) * 1e-9
        self._allowance = min(self._allowance + elapsed_s * rate, rate)
        self._last_ns = t_last_ns
        if self._allowance < count:
            self.skipped += count
            return False
        self._allowance -= count
        self.admitted += count
        return True
