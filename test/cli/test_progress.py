"""Progress bars: redrawn in place on a terminal, sparse in files and CI logs."""

import io

from vibes_ros.cli import progress


class Terminal(io.StringIO):
    """A text stream that says it is a terminal."""

    def isatty(self):
        return True


def drawn_lines(stream, updates):
    """Update a bar ``updates`` times on ``stream``; return how many times it was drawn."""
    bar = progress.progress_bar(total=updates, file=stream, mininterval=0, miniters=1)
    for _ in range(updates):
        bar.update()
    bar.close()
    return stream.getvalue().count('\r')


def test_a_log_file_gets_a_few_lines_a_terminal_every_redraw(monkeypatch):
    assert drawn_lines(Terminal(), 200) >= 200
    assert drawn_lines(io.StringIO(), 200) <= 3
    monkeypatch.setattr(progress, 'LOG_INTERVAL_S', 0.0)
    assert drawn_lines(io.StringIO(), 200) >= 200
