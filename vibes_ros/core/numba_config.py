"""The one place that sets Numba compilation flags for every kernel in the package.

Kernels are cached on disk (``NUMBA_CACHE_DIR`` or ``__pycache__``) so a second run starts fast.
"""

from numba import njit

#: Flags shared by all kernels: on-disk cache, no GIL (nodes run kernels beside rclpy threads).
#: fastmath is set explicitly: Numba gives a kernel that leaves it unset the flags of the first
#: kernel that calls it, so its rounding (and every replay) would depend on compile order.
JIT_OPTIONS = {'cache': True, 'nogil': True, 'fastmath': False}

#: Kernels whose floating-point maths may be reordered (trigonometry in compensation, metrics).
FAST_OPTIONS = {**JIT_OPTIONS, 'fastmath': True}


def kernel(function=None, *, fast=False):
    """Compile ``function`` with the package's flags; ``fast=True`` also allows fastmath."""
    options = FAST_OPTIONS if fast else JIT_OPTIONS
    if function is None:
        return njit(**options)
    return njit(**options)(function)
