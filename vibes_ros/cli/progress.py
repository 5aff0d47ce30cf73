"""Progress bars on stderr that do not flood files and CI logs.

On a terminal tqdm redraws one line in place; written to a file or a pipe every redraw is kept,
so there a bar is redrawn at most every :data:`LOG_INTERVAL_S` seconds.
"""

import sys

#: Seconds between redraws of a bar whose stream is not a terminal.
LOG_INTERVAL_S = 30.0


def progress_bar(iterable=None, **options):
    """Return a tqdm bar on stderr (``options`` as tqdm's), sparse where stderr is no terminal."""
    from tqdm import tqdm
    stream = options.setdefault('file', sys.stderr)
    isatty = getattr(stream, 'isatty', None)
    if not (isatty and isatty()):
        options['mininterval'] = max(options.get('mininterval', 0.0), LOG_INTERVAL_S)
        options['maxinterval'] = max(options.get('maxinterval', 0.0), LOG_INTERVAL_S)
    return tqdm(iterable, **options)
