"""Kernels compute the same bits whichever kernel is compiled first (numba_config's flags).

Numba compiles a kernel called from another with the caller's fastmath unless the callee sets
its own; the first compile is the one kept and cached. A replay must not depend on that order.
"""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

# Prints sin(k theta), cos(k theta) from _basis_kernel and (d_x, d_y) from _displacement_kernel
# at fixed angles, after compiling the fastmath compensation kernels first or not at all.
PROBE = '''
import json, sys
import numpy as np
from vibes_ros.core import compensation
from vibes_ros.core.estimation import harmonics
from vibes_ros.core.events import empty_events
if sys.argv[1] == 'compensation first':
    events = empty_events(8)
    events['x'], events['y'], events['t'] = 5, 5, np.arange(8) * 1000
    compensation.compensate(events, 0, 0.1, 300.0, np.ones((2, 2, 3, 4)), 64, 64, cell=32)
    compensation.pixel_shift(np.int64(1000), np.int64(0), 0.1, 300.0, np.ones((3, 4)))
thetas = np.linspace(-1e3, 1e3, 4001)
basis = np.empty((len(thetas), 6))
for theta, row in zip(thetas, basis):
    harmonics._basis_kernel(theta, row)
plane = np.random.default_rng(3).normal(size=(3, 4))
shifts = [harmonics._displacement_kernel(plane, s, c) for s, c in basis[:, :2]]
print(json.dumps({'basis': basis.tolist(), 'plane': plane.tolist(), 'shifts': shifts}))
'''


def probe(order, cache):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    result = subprocess.run([sys.executable, '-c', PROBE, order], env=env, capture_output=True,
                            text=True, timeout=600, check=True)
    return json.loads(result.stdout)


def recurrence(s1, c1, orders):
    """sin, cos of k theta from those of theta by angle addition, rounded once per operation."""
    rows = [(s1, c1)]
    for _ in range(orders - 1):
        s, c = rows[-1]
        rows.append((s * c1 + c * s1, c * c1 - s * s1))
    return np.array(rows)


@pytest.mark.parametrize('order', ['compensation first', 'helpers first'])
def test_the_shared_harmonic_kernels_round_alike_whichever_kernel_compiles_first(
        order, tmp_path):
    # compiled in a fresh cache, then loaded from it by a second process
    for run in probe(order, tmp_path / 'numba'), probe('helpers first', tmp_path / 'numba'):
        basis = np.array(run['basis'])
        sin_cos = np.array([recurrence(s1, c1, 3) for s1, c1 in basis[:, :2]])
        np.testing.assert_array_equal(basis, sin_cos.reshape(len(basis), 6))
        np.testing.assert_array_equal(run['shifts'], [
            displacement(run['plane'], rows) for rows in sin_cos])


def displacement(plane, sin_cos):
    """(d_x, d_y): a_k sin(k theta) + b_k cos(k theta) per axis, summed in order of k."""
    dx = dy = 0.0
    for (a_x, b_x, a_y, b_y), (s, c) in zip(plane, sin_cos):
        dx += a_x * s + b_x * c
        dy += a_y * s + b_y * c
    return [dx, dy]
