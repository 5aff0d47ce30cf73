"""What a benchmark reports to ``vibes bench``: each figure beside a peer's from the same run."""

import typing


class Figure(typing.NamedTuple):
    """One measured figure and the peer it is compared with (measured in the same run)."""

    value: float
    unit: str
    peer: str
    peer_value: float

    @property
    def ratio(self):
        """Return value / peer_value (None where the peer gave nothing)."""
        if not self.peer_value:
            return None
        return self.value / self.peer_value

    def as_json(self):
        """Return the figure as the ``vibes bench --json`` entry."""
        return {'value': self.value, 'unit': self.unit, 'peer': self.peer,
                'peer_value': self.peer_value, 'ratio': self.ratio}
