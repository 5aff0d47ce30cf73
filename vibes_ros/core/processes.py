"""Process lifetime helpers shared by the launcher and worker processes (Linux semantics)."""

import ctypes
import signal
import sys

#: prctl option: the signal the kernel sends this process when its parent exits.
PR_SET_PDEATHSIG = 1


def exit_with_parent():
    """Have the kernel SIGTERM this process when its parent exits (Linux only; else nothing)."""
    if sys.platform.startswith('linux'):
        ctypes.CDLL(None).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
