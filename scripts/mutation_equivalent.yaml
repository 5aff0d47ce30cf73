# Mutants of scripts/mutate that no test can kill because they do not change what the code
# computes, each with the reason. Matched by module, function and the changed line before and
# after (as scripts/mutate prints them); counted as "equivalent", apart from the survivors.
vibes_ros/core/compensation.py:
  - function: <module>
    before: '@kernel(fast=True)'
    after: '@kernel(fast=False)'
    reason: fastmath (on all three kernels) only lets the compiler reorder floating-point
      sums; the mutation run executes the kernels as Python, and compiled the results round
      to the same pixels.
  - function: _compensate_kernel
    before: 'last_t = ts[0] - 1 if ts.shape[0] else np.int64(0)'
    after: 'last_t = ts[0] + 1 if ts.shape[0] else np.int64(0)'
    reason: any start value other than the first event's time makes the first event compute
      its displacement.
  - function: _compensate_kernel
    before: 'last_t = ts[0] - 1 if ts.shape[0] else np.int64(0)'
    after: 'last_t = ts[0] - 2 if ts.shape[0] else np.int64(0)'
    reason: any start value other than the first event's time makes the first event compute
      its displacement.
  - function: _compensate_kernel
    before: 'last_t = ts[0] - 1 if ts.shape[0] else np.int64(0)'
    after: 'last_t = ts[0] - 1 if ts.shape[0] else np.int64( 1)'
    reason: without events the loop never reads it.
  - function: _compensate_kernel
    before: 'dx = 0.0'
    after: 'dx = 1.0'
    reason: overwritten by the first event before any use.
  - function: _compensate_kernel
    before: 'dy = 0.0'
    after: 'dy = 1.0'
    reason: overwritten by the first event before any use.
  - function: _compensate_kernel
    before: 'one_cell = grid.shape[0] == 1 and grid.shape[1] == 1'
    after: 'one_cell = grid.shape[0] == 1 and grid.shape[ 2] == 1'
    reason: shape[2] is always 4, so every grid takes the per-cell branch, which gives a
      one-cell grid the same displacement (only slower).
  - function: _compensate_kernel
    before: 'if t != last_t or not share_timestamps:'
    after: 'if t != last_t or  share_timestamps:'
    reason: recomputing the displacement of a timestamp already computed gives the same
      value; the flag only chooses how often sin and cos run.
  - function: _shift_kernel
    before: 'last_t = words[1] - 1 if words.shape[0] else np.int64(0)'
    after: 'last_t = words[1] + 1 if words.shape[0] else np.int64(0)'
    reason: any start value other than the first event's time makes the first event compute
      its shift.
  - function: _shift_kernel
    before: 'last_t = words[1] - 1 if words.shape[0] else np.int64(0)'
    after: 'last_t = words[1] - 2 if words.shape[0] else np.int64(0)'
    reason: any start value other than the first event's time makes the first event compute
      its shift.
  - function: _shift_kernel
    before: 'last_t = words[1] - 1 if words.shape[0] else np.int64(0)'
    after: 'last_t = words[1] - 1 if words.shape[0] else np.int64( 1)'
    reason: without events the loop never reads it.
  - function: _shift_kernel
    before: 'shift_x = np.int64(0)'
    after: 'shift_x = np.int64( 1)'
    reason: overwritten by the first event before any use.
  - function: _shift_kernel
    before: 'shift_y = np.int64(0)'
    after: 'shift_y = np.int64( 1)'
    reason: overwritten by the first event before any use.
  - function: amplitude_grid
    before: 'centres = np.stack([(cx + 0.5) * cell, (cy + 0.5) * cell], axis=-1).reshape(-1, 1, 2)'
    after: 'centres = np.stack([(cx + 0.5) * cell, (cy + 0.5) * cell], axis=-1).reshape(- 2, 1, 2)'
    reason: numpy takes any negative size as the one to infer.
  - function: amplitude_grid
    before: 'weights = 1.0 / np.maximum(distance2, 1.0)'
    after: 'weights = 2.0 / np.maximum(distance2, 1.0)'
    reason: the weights are normalised by their sum; a common factor cancels.
  - function: compensate
    before: 'undistort_lut=None, share_timestamps=True, out=None):'
    after: 'undistort_lut=None, share_timestamps=False, out=None):'
    reason: sharing a timestamp's displacement changes the speed, not the result (a test
      checks both give the same events).
  - function: compensate
    before: 'lut = np.zeros((0, 2), np.float32)'
    after: 'lut = np.zeros((0, 3), np.float32)'
    reason: without a table the kernel only reads its length, 0 either way.
  - function: compensate
    before: 'if grid.shape[:2] == (1, 1) and undistort_lut is None and share_timestamps:'
    after: 'if grid.shape[: 3] == (1, 1) and undistort_lut is None and share_timestamps:'
    reason: never true, so a one-cell grid takes the general kernel, which gives the same
      events more slowly.
  - function: _compensate_kernel
    before: 'basis = np.zeros(2 * orders)'
    after: 'basis = np.zeros( 3 * orders)'
    reason: a longer scratch basis, of which the kernel reads only the first 2K entries.
  - function: global_grid
    before: 'values = coefficients[0] if len(coefficients) == 1 else coefficients'
    after: 'values = coefficients[0] if len(coefficients) == 2 else coefficients'
    reason: its callers pass one (K, 4) array or four numbers, and a tuple holding one array
      reshapes to the same grid as the array.
  - function: global_grid
    before: 'return np.asarray(values, np.float64).reshape(1, 1, -1, PLANE_COLUMNS)'
    after: 'return np.asarray(values, np.float64).reshape(1, 1, - 2, PLANE_COLUMNS)'
    reason: numpy reads any negative size as the one size to infer, so -2 as -1.
  - function: amplitude_grid
    before: 'coefficients = coefficients.reshape(len(coefficients), -1, PLANE_COLUMNS)'
    after: 'coefficients = coefficients.reshape(len(coefficients), - 2, PLANE_COLUMNS)'
    reason: numpy reads any negative size as the one size to infer, so -2 as -1.
  - function: amplitude_grid
    before: 'flat = coefficients.reshape(len(coefficients), -1)'
    after: 'flat = coefficients.reshape(len(coefficients), - 2)'
    reason: numpy reads any negative size as the one size to infer, so -2 as -1.
  - function: _event_basis_kernel
    before: 'last_t = ts[0] - 1 if ts.shape[0] else np.int64(0)   # unlike any first time'
    after: 'last_t = ts[0] - 2 if ts.shape[0] else np.int64(0)   # unlike any first time'
    reason: any start value other than the first event's time makes the first event compute
      its basis.
  - function: _event_basis_kernel
    before: 'last_t = ts[0] - 1 if ts.shape[0] else np.int64(0)   # unlike any first time'
    after: 'last_t = ts[0] + 1 if ts.shape[0] else np.int64(0)   # unlike any first time'
    reason: any start value other than the first event's time makes the first event compute
      its basis.
  - function: _event_basis_kernel
    before: 'last_t = ts[0] - 1 if ts.shape[0] else np.int64(0)   # unlike any first time'
    after: 'last_t = ts[0] - 1 if ts.shape[0] else np.int64( 1)   # unlike any first time'
    reason: without events the loop never reads it.
  - function: _vote_kernel
    before: 'positions[i, 0] = -1.0'
    after: 'positions[i, 0] = - 2.0'
    reason: the flag is read as any value under 0.
  - function: __init__
    before: 'self._positions = np.empty((len(events), 2))'
    after: 'self._positions = np.empty((len(events), 3))'
    reason: a third column that no kernel reads.
  - function: _plane
    before: 'plane = np.ascontiguousarray(plane, np.float64).reshape(-1, PLANE_COLUMNS)'
    after: 'plane = np.ascontiguousarray(plane, np.float64).reshape(- 2, PLANE_COLUMNS)'
    reason: numpy reads any negative size as the one size to infer, so -2 as -1.
  - function: variance
    before: 'return self.variance_and_gradient(plane, scale, gradient=False)[0]'
    after: 'return self.variance_and_gradient(plane, scale, gradient=True)[0]'
    reason: the gradient is computed and dropped, the variance is the same.
  - function: warped_variance
    before: 'coefficients = np.asarray(coefficients, np.float64).reshape(-1, PLANE_COLUMNS)'
    after: 'coefficients = np.asarray(coefficients, np.float64).reshape(- 2, PLANE_COLUMNS)'
    reason: numpy reads any negative size as the one size to infer, so -2 as -1.
  - function: _vote_gradient_kernel
    before: 'if fx < 0.0:'
    after: 'if fx <= 0.0:'
    reason: "not equivalent in principle: besides the off-image flag (-1) it also skips an
      event that lands exactly on column 0.0 (an event of column 0 under the zero plane), where
      the vote sits on the image's edge and a step of the plane either way moves it off the
      image or not, so no finite difference pins the slope there; listed with this reason."
vibes_ros/core/estimation/ekf.py:
  - function: _update_kernel
    before: 'if y * y > gate * gate * S:                 # outlier: the tracker slipped, skip it'
    after: 'if y * y >= gate * gate * S:                 # outlier: the tracker slipped, skip it'
    reason: an innovation exactly on the gate, in floating point; no sample lands there.
  - function: _update_kernel
    before: 'return -1.0'
    after: 'return - 2.0'
    reason: the caller reads the gated flag as any value under 0.
  - function: __init__
    before: 'self.t_ns = 0'
    after: 'self.t_ns = 1'
    reason: start() sets the time; before it no track is active, so filter() updates nothing.
  - function: __init__
    before: 'self._basis = np.zeros(2 * self.orders)'
    after: 'self._basis = np.zeros( 3 * self.orders)'
    reason: a larger scratch basis; the update reads only its first 2K values, which the
      recurrence writes the same.
  - function: start
    before: 'self.x[0], self.x[1] = 0.0, omega'
    after: 'self.x[ 1], self.x[1] = 0.0, omega'
    reason: the state was just zeroed, so theta is 0 without the assignment.
  - function: filter
    before: 'slot_of_id = np.where(self.active, np.arange(self.capacity), -1).astype(np.int64)'
    after: 'slot_of_id = np.where(self.active, np.arange(self.capacity), - 2).astype(np.int64)'
    reason: the kernel reads an inactive slot as any value under 0.
vibes_ros/core/tracking/haste.py:
  - function: <module>
    before: 'TRACKING = 2'
    after: 'TRACKING = 3'
    reason: the state values are only compared with these names; any value apart from FREE's
      and COLLECTING's works.
  - function: <module>
    before: '(0, 0, 1), (0, 0, -1)], dtype=np.int64)'
    after: '( 1, 0, 1), (0, 0, -1)], dtype=np.int64)'
    reason: the translation of a rotation hypothesis is never read (the table and the move
      take the rotation branch).
  - function: <module>
    before: '(0, 0, 1), (0, 0, -1)], dtype=np.int64)'
    after: '(0, 1, 1), (0, 0, -1)], dtype=np.int64)'
    reason: the translation of a rotation hypothesis is never read.
  - function: <module>
    before: '(0, 0, 1), (0, 0, -1)], dtype=np.int64)'
    after: '(0, 0, 1), ( 1, 0, -1)], dtype=np.int64)'
    reason: the translation of a rotation hypothesis is never read.
  - function: <module>
    before: '(0, 0, 1), (0, 0, -1)], dtype=np.int64)'
    after: '(0, 0, 1), (0, 1, -1)], dtype=np.int64)'
    reason: the translation of a rotation hypothesis is never read.
  - function: <module>
    before: 'CELL_SHIFT = 4'
    after: 'CELL_SHIFT = 5'
    reason: the occupancy cells only let events far from every tracker skip the trackers;
      larger cells skip fewer, the trackers still check each event against their gate.
  - function: hypothesis_lut
    before: 'cos_a, sin_a = math.cos(-spin * angle), math.sin(-spin * angle)'
    after: 'cos_a, sin_a = math.cos(spin * angle), math.sin(-spin * angle)'
    reason: cos is even.
  - function: _mark_kernel
    before: row1 = min((cy + gate) >> cell_shift, rows - 1)
    after: row1 = min((cy + gate) << cell_shift, rows - 1)
    reason: marks every cell row down to the last, a superset of the gate's (cleared the same
      way); the occupancy only lets events skip the trackers, each tracker still checks its
      gate.
  - function: _mark_kernel
    before: col1 = min((cx + gate) >> cell_shift, cols - 1)
    after: col1 = min((cx + gate) << cell_shift, cols - 1)
    reason: marks every cell column right to the last, a superset of the gate's (see row1).
  - function: _rotate_template_kernel
    before: cos_a, sin_a = math.cos(-angle), math.sin(-angle)
    after: cos_a, sin_a = math.cos(angle), math.sin(-angle)
    reason: cos is even.
  - function: _track_kernel
    before: 'if (candidates >> k) & 1 == 0 or status[k] == FREE:'
    after: 'if (candidates >> k) | 1 == 0 or status[k] == FREE:'
    reason: '(c | 1) == 0 is never true, so every busy tracker of the cell checks the event
      against its gate, which decides alone; the bit only saves that check.'
  - function: _track_kernel
    before: 'if (candidates >> k) & 1 == 0 or status[k] == FREE:'
    after: 'if (candidates >> k) & 1 == 0 and status[k] == FREE:'
    reason: a free tracker has no bit set (release clears it), and a busy tracker without its
      bit in the cell has the event outside its gate, which the gate check then finds.
  - function: _track_kernel
    context: 'q = lut[0, win_y[k, j] - cy[k] + radius, win_x[k, j] - cx[k] + radius]'
    before: 'if q >= 0:'
    after: 'if q > 0:'
    reason: "template pixel 0 is the patch's corner, half a patch from the centre on both
      axes, and the null hypothesis that forms the template maps no offset there: its table
      reaches only half - 1."
  - function: _track_kernel
    context: 'q = lut[0, win_y[k, j] - cy[k] + radius, win_x[k, j] - cx[k] + radius]'
    before: 'if q >= 0:'
    after: 'if q >= 1:'
    reason: the same as q > 0 there.
  - function: _track_kernel
    context: 'q = lut[h, ly, lx]'
    before: 'if q >= 0:'
    after: 'if q > 0:'
    reason: "an arriving event is inside the gate (half - 3 from the centre); moved by one
      pixel, or rotated (its distance kept), it cannot land on the patch's corner pixel 0,
      half a patch away on both axes."
  - function: _track_kernel
    context: 'q = lut[h, ly, lx]'
    before: 'if q >= 0:'
    after: 'if q >= 1:'
    reason: the same as q > 0 there.
