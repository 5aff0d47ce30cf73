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
vibes_ros/core/codecs/evt3.py:
  - function: <module>
    before: PARALLEL_MIN_BYTES = 512 * 1024
    after: PARALLEL_MIN_BYTES = 513 * 1024
    reason: the size from which a payload is split over threads; pieces decode to the same
      events and counters as one pass (test_evt3_threads.py), so it only moves the speed.
  - function: <module>
    before: PARALLEL_MIN_BYTES = 512 * 1024
    after: PARALLEL_MIN_BYTES = 512 * 1025
    reason: the size from which a payload is split over threads; pieces decode to the same
      events and counters as one pass (test_evt3_threads.py), so it only moves the speed.
  - function: <module>
    before: _STATE_SIZE = 7
    after: _STATE_SIZE = 8
    reason: a state slot more that nothing reads or writes.
  - function: <module>
    before: _TRIGGERS_FULL = 3
    after: _TRIGGERS_FULL = 4
    reason: the statuses only need to differ from each other; 4 is no other one.
  - function: _decode_evt3_kernel
    before: events_capacity = out_events.size // 2 - words.VECT_12_WIDTH
    after: events_capacity = out_events.size / 2 - words.VECT_12_WIDTH
    reason: the flat output holds two words per event, so its size is even and the division
      exact.
  - function: _decode_evt3_kernel
    before: if position == n_words or data[np.uint64(position)] >> words.CODE_SHIFT != \
    after: if position == n_words or data[np.uint64(position)] << words.CODE_SHIFT != \
    reason: the hand-over to the next block is a shortcut; without it (a left shift never
      equals a code) the next word goes through the loop's own dispatch to the same block.
  - function: _decode_evt3_kernel
    before: while (position + 1 < n_words
    after: while (position + 2 < n_words
    reason: 'the run skip is a shortcut: a monitoring word it leaves comes back through the
      loop''s dispatch to the same skip.'
  - function: _decode_evt3_kernel
    before: 'and _is_skipped_code(data[np.uint64(position + 1)] >> words.CODE_SHIFT)):'
    after: 'and _is_skipped_code(data[np.uint64(position + 1)] << words.CODE_SHIFT)):'
    reason: 'the run skip is a shortcut: a monitoring word it leaves comes back through the
      loop''s dispatch to the same skip.'
  - function: _state_at_kernel
    before: high = low = row = base = -1
    after: high = low = row = base = - 2
    reason: each is a "not found" value of which only the sign is read (found values and
      positions are >= 0).
  - function: _state_at_kernel
    before: high_at = low_at = -1
    after: high_at = low_at = - 2
    reason: each is a "not found" value of which only the sign is read (found values and
      positions are >= 0).
  - function: _state_at_kernel
    before: 'while position >= 0 and (high < 0 or low < 0 or row < 0):'
    after: 'while position >= 0 and (high <= 0 or low < 0 or row < 0):'
    reason: a field once found is never replaced (each test asks for < 0), so scanning on past a
      found 0 only looks for the base and its vectors, as the next loop does the same way.
  - function: _state_at_kernel
    before: 'while position >= 0 and (high < 0 or low < 0 or row < 0):'
    after: 'while position >= 0 and (high < 1 or low < 0 or row < 0):'
    reason: a field once found is never replaced (each test asks for < 0), so scanning on past a
      found 0 only looks for the base and its vectors, as the next loop does the same way.
  - function: _state_at_kernel
    before: 'while position >= 0 and (high < 0 or low < 0 or row < 0):'
    after: 'while position >= 0 and (high < 0 or low <= 0 or row < 0):'
    reason: a field once found is never replaced (each test asks for < 0), so scanning on past a
      found 0 only looks for the base and its vectors, as the next loop does the same way.
  - function: _state_at_kernel
    before: 'while position >= 0 and (high < 0 or low < 0 or row < 0):'
    after: 'while position >= 0 and (high < 0 or low < 1 or row < 0):'
    reason: a field once found is never replaced (each test asks for < 0), so scanning on past a
      found 0 only looks for the base and its vectors, as the next loop does the same way.
  - function: _state_at_kernel
    before: 'while position >= 0 and (high < 0 or low < 0 or row < 0):'
    after: 'while position >= 0 and (high < 0 or low < 0 or row < 1):'
    reason: a field once found is never replaced (each test asks for < 0), so scanning on past a
      found 0 only looks for the base and its vectors, as the next loop does the same way.
  - function: _state_at_kernel
    before: 'while position >= 0 and (high < 0 or low < 0 or row < 0):'
    after: 'while position >= 0 and (high < 0 or low < 0 or row <= 0):'
    reason: a field once found is never replaced (each test asks for < 0), so scanning on past a
      found 0 only looks for the base and its vectors, as the next loop does the same way.
  - function: _state_at_kernel
    before: high_before_low = (flags & _SEEN_HIGH) != 0 or 0 <= high_at < low_at
    after: high_before_low = (flags & _SEEN_HIGH) != 0 or 1 <= high_at < low_at
    reason: 'the test is a shortcut: where it fails, the scan below looks at every word before
      the TIME_LOW, word 0 included; and a TIME_HIGH and a TIME_LOW are never one word.'
  - function: _state_at_kernel
    before: high_before_low = (flags & _SEEN_HIGH) != 0 or 0 <= high_at < low_at
    after: high_before_low = (flags & _SEEN_HIGH) != 0 or 0 < high_at < low_at
    reason: 'the test is a shortcut: where it fails, the scan below looks at every word before
      the TIME_LOW, word 0 included; and a TIME_HIGH and a TIME_LOW are never one word.'
  - function: _state_at_kernel
    before: high_before_low = (flags & _SEEN_HIGH) != 0 or 0 <= high_at < low_at
    after: high_before_low = (flags & _SEEN_HIGH) != 0 or 0 <= high_at <= low_at
    reason: 'the test is a shortcut: where it fails, the scan below looks at every word before
      the TIME_LOW, word 0 included; and a TIME_HIGH and a TIME_LOW are never one word.'
  - function: _grown
    before: bigger = np.empty(max(2 * array.size, used + needed), dtype=array.dtype)
    after: bigger = np.empty(max(2 / array.size, used + needed), dtype=array.dtype)
    reason: 'the growth factor: the kernel stops when the output is full and the wrapper grows
      it, so only the number of copies changes; used + needed never binds (outputs start
      at 12 events or more, 4 triggers, and grow by 12 and 1).'
  - function: _grown
    before: bigger = np.empty(max(2 * array.size, used + needed), dtype=array.dtype)
    after: bigger = np.empty(max( 3 * array.size, used + needed), dtype=array.dtype)
    reason: 'the growth factor: the kernel stops when the output is full and the wrapper grows
      it, so only the number of copies changes; used + needed never binds (outputs start
      at 12 events or more, 4 triggers, and grow by 12 and 1).'
  - function: _grown
    before: bigger = np.empty(max(2 * array.size, used + needed), dtype=array.dtype)
    after: bigger = np.empty(max(2 * array.size, used - needed), dtype=array.dtype)
    reason: 'the growth factor: the kernel stops when the output is full and the wrapper grows
      it, so only the number of copies changes; used + needed never binds (outputs start
      at 12 events or more, 4 triggers, and grow by 12 and 1).'
  - function: _decode_run
    before: triggers = np.empty(4, dtype=TRIGGER_DTYPE)
    after: triggers = np.empty( 5, dtype=TRIGGER_DTYPE)
    reason: 'the first trigger output size: a full output is grown, only the copies change.'
  - function: _decode_run
    before: triggers = _grown(triggers, n_triggers, 1)
    after: triggers = _grown(triggers, n_triggers, 2)
    reason: 'the growth factor: the kernel stops when the output is full and the wrapper grows
      it, so only the number of copies changes; used + needed never binds (outputs start
      at 12 events or more, 4 triggers, and grow by 12 and 1).'
  - function: reset
    before: self._state[_LAST_T] = -1
    after: self._state[_LAST_T] = - 2
    reason: a "none" value of which only the sign is read (times and bytes are >= 0).
  - function: reset
    before: self._state[_CARRY] = -1
    after: self._state[_CARRY] = - 2
    reason: a "none" value of which only the sign is read (times and bytes are >= 0).
  - function: _decode
    before: self._state[_CARRY] = -1
    after: self._state[_CARRY] = - 2
    reason: a "none" value of which only the sign is read (times and bytes are >= 0).
  - function: reset
    before: self._words_decoded = 0
    after: self._words_decoded = 1
    reason: 'the output size guessed before a decode: a low guess costs a copy, a high one is
      cut back by the half-full rule (a result never holds more than twice its events''
      memory, tested), so the events and counters are the same.'
  - function: _expected_events
    before: 'if self._words_decoded < max(n_words, 1):'
    after: 'if self._words_decoded <= max(n_words, 1):'
    reason: 'the output size guessed before a decode: a low guess costs a copy, a high one is
      cut back by the half-full rule (a result never holds more than twice its events''
      memory, tested), so the events and counters are the same.'
  - function: _expected_events
    before: 'if self._words_decoded < max(n_words, 1):'
    after: 'if self._words_decoded < max(n_words, 2):'
    reason: 'the output size guessed before a decode: a low guess costs a copy, a high one is
      cut back by the half-full rule (a result never holds more than twice its events''
      memory, tested), so the events and counters are the same.'
  - function: _expected_events
    before: return int(n_words * per_word * 1.25) + 4 * words.VECT_12_WIDTH
    after: return int(n_words * per_word / 1.25) + 4 * words.VECT_12_WIDTH
    reason: 'the output size guessed before a decode: a low guess costs a copy, a high one is
      cut back by the half-full rule (a result never holds more than twice its events''
      memory, tested), so the events and counters are the same.'
  - function: _expected_events
    before: return int(n_words * per_word * 1.25) + 4 * words.VECT_12_WIDTH
    after: return int(n_words * per_word * 2.25) + 4 * words.VECT_12_WIDTH
    reason: 'the output size guessed before a decode: a low guess costs a copy, a high one is
      cut back by the half-full rule (a result never holds more than twice its events''
      memory, tested), so the events and counters are the same.'
  - function: _expected_events
    before: return int(n_words * per_word * 1.25) + 4 * words.VECT_12_WIDTH
    after: return int(n_words * per_word * 1.25) + 5 * words.VECT_12_WIDTH
    reason: 'the output size guessed before a decode: a low guess costs a copy, a high one is
      cut back by the half-full rule (a result never holds more than twice its events''
      memory, tested), so the events and counters are the same.'
  - function: _decode_in_pieces
    before: capacity = self._expected_events(bounds[1])
    after: capacity = self._expected_events(bounds[ 2])
    reason: 'the output size guessed before a decode: a low guess costs a copy, a high one is
      cut back by the half-full rule (a result never holds more than twice its events''
      memory, tested), so the events and counters are the same.'
  - function: _decode_in_pieces
    before: pool = _thread_pool(self.threads - 1)
    after: pool = _thread_pool(self.threads + 1)
    reason: 'the pool size: one thread more than the later pieces leaves one idle.'
  - function: _decode_in_pieces
    before: 'if index and held_ns >= 0:'
    after: 'if index or held_ns >= 0:'
    reason: 'the first piece starts from the decoder''s own state, whose held time is this one:
      decoding it again held there gives the same run.'
  - function: _decode_in_pieces
    before: 'if index and held_ns >= 0:'
    after: 'if index and held_ns > 0:'
    reason: a time held at 0 clamps nothing (no time is below 0) and counts no back step.
  - function: _decode_in_pieces
    before: 'if index and held_ns >= 0:'
    after: 'if index and held_ns >= 1:'
    reason: a time held at 0 clamps nothing (no time is below 0) and counts no back step.
  - function: _decode
    before: data = np.concatenate((self._state[_CARRY:_CARRY + 1].astype(np.uint8), data))
    after: data = np.concatenate((self._state[_CARRY:_CARRY + 2].astype(np.uint8), data))
    reason: 'the carry is the state''s last slot: the slice ends there either way.'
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
  - function: hypothesis_lut
    before: 'cos_a, sin_a = math.cos(-spin * angle), math.sin(-spin * angle)'
    after: 'cos_a, sin_a = math.cos(spin * angle), math.sin(-spin * angle)'
    reason: cos is even.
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
  - function: _track_kernel
    before: 'if best != 0 and scores[k, best] < (1.0 - hysteresis) * scores[k, 0]:'
    after: 'if best != 0 and scores[k, best] <= (1.0 - hysteresis) * scores[k, 0]:'
    reason: differs only where the best score equals (1 - hysteresis) times the null score to
      the last bit; the oracle comparisons refuse inputs that come within 1e-9 of a decision.
  - function: _track_kernel
    before: and abs(win_y[k, j] - cy[k]) <= radius) else -1
    after: and abs(win_y[k, j] - cy[k]) <= radius) else - 2
    reason: any negative index is read as outside the patch by the test below it.
  - function: _track_kernel
    context: and abs(win_y[k, j] - cy[k]) <= radius) else -1
    before: 'if q >= 0:'
    after: 'if q > 0:'
    reason: the null hypothesis' table reaches half - 1 from the centre, never the patch's
      corner pixel 0 (half a patch away on both axes).
  - function: _track_kernel
    context: and abs(win_y[k, j] - cy[k]) <= radius) else -1
    before: 'if q >= 0:'
    after: 'if q >= 1:'
    reason: the same as q > 0 there.
  - function: _track_kernel
    before: 'if t - last_sample_t[k] >= sample_interval_ns and n_out < capacity:'
    after: 'if t - last_sample_t[k] >= sample_interval_ns and n_out <= capacity:'
    reason: "process() sizes the output for every sample the packet can give (one per
      tracker per event and per interval), so the guard never binds; it stays because the
      compiled kernel does not check bounds."
  - function: _track_kernel
    before: out_t[n_out] = win_tsum[k] // window_size
    after: out_t[n_out] = win_tsum[k] / window_size
    reason: the int64 output truncates the quotient, the floor for the non-negative sensor
      times.
  - function: __init__
    before: 'def __init__(self, capacity, haste_params, width=4096, height=4096):'
    after: 'def __init__(self, capacity, haste_params, width= 4097, height=4096):'
    reason: 4097 >> 4 is 4096 >> 4; the grid has the same cells.
  - function: __init__
    before: 'def __init__(self, capacity, haste_params, width=4096, height=4096):'
    after: 'def __init__(self, capacity, haste_params, width=4096, height= 4097):'
    reason: the same for the rows.
  - function: seed
    before: 'def seed(self, k, x, y, t_ns=0):'
    after: 'def seed(self, k, x, y, t_ns= 1):'
    reason: the seed time is overwritten by the tracker's first event (last_event_t) and by
      its template's completion (last_sample_t) before either is read.
  - function: process
    before: span = int(events['t'][-1]) - int(events['t'][0])
    after: span = int(events['t'][-1]) + int(events['t'][0])
    reason: a larger span only enlarges the output buffer.
  - function: process
    before: per_tracker = span // (params.sample_interval_us * 1000) + 2
    after: per_tracker = span // (params.sample_interval_us / 1000) + 2
    reason: a larger bound only enlarges the output buffer.
  - function: process
    before: per_tracker = span // (params.sample_interval_us * 1000) + 2
    after: per_tracker = span // (params.sample_interval_us * 1000) + 3
    reason: a larger bound only enlarges the output buffer.
  - function: process
    before: capacity = 0
    after: capacity = 1
    reason: an empty packet gives no sample; the one-entry buffer is cut to none.
vibes_ros/core/estimation/nufft_init.py:
  - function: detrended
    before: t_s = (chosen['t'] - chosen['t'][0]) * 1e-9
    after: t_s = (chosen['t'] - chosen['t'][ 1]) * 1e-9
    reason: 't_s from the second sample instead of the first is a constant shift: the centred line fit
      and the +-pi/omega_min windows (differences of t_s) are unchanged.'
  - function: detrended
    before: design = np.stack([np.ones_like(t_s), t_s - t_s.mean()], axis=1)
    after: design = np.stack([np.ones_like(t_s), t_s + t_s.mean()], axis=1)
    reason: 'columns 1 and t_s + mean span the same space as 1 and t_s - mean: the least-squares residual
      is the same (t_s spans one window, so conditioning is fine).'
  - function: band_power
    before: spectrum = finufft.nufft1d3(t_s, values, np.asarray(omegas, np.float64), isign=-1,
    after: spectrum = finufft.nufft1d3(t_s, values, np.asarray(omegas, np.float64), isign=- 2,
    reason: finufft uses only the sign of isign; -2 is -1.
  - function: band_power
    before: spectrum = finufft.nufft1d3(t_s, values, np.asarray(omegas, np.float64), isign=-1,
    after: spectrum = finufft.nufft1d3(t_s, values, np.asarray(omegas, np.float64), isign=1,
    reason: the values are real (x, y as complex), so F(+omega) = conj F(-omega) and |F|^2 is the same
      with either sign.
  - function: band_power
    before: eps=1e-12, nthreads=1)
    after: eps=1e-12, nthreads= 2)
    reason: nthreads 2 instead of 1 gives the same sums to rounding (eps 1e-12).
  - function: periodogram
    before: scaled = (2.0 * math.pi * (chosen['t'] - t0) * 1e-9 / span_s - math.pi) / oversample
    after: scaled = (2.0 * math.pi * (chosen['t'] - t0) * 1e-9 / span_s + math.pi) / oversample
    reason: + pi instead of - pi shifts every scaled time by 2 pi / oversample, a phase factor per mode
      that |F|^2 drops; finufft 2.5 folds points outside [-3pi, 3pi).
  - function: periodogram
    before: spectrum = finufft.nufft1d1(scaled, values, n_modes, isign=-1, eps=params.eps, nthreads=1)
    after: spectrum = finufft.nufft1d1(scaled, values, n_modes, isign=- 2, eps=params.eps, nthreads=1)
    reason: finufft uses only the sign of isign; -2 is -1.
  - function: periodogram
    before: spectrum = finufft.nufft1d1(scaled, values, n_modes, isign=-1, eps=params.eps, nthreads=1)
    after: spectrum = finufft.nufft1d1(scaled, values, n_modes, isign=-1, eps=params.eps, nthreads=
      2)
    reason: nthreads 2 instead of 1 gives the same sums to rounding.
  - function: periodogram
    before: spectrum = finufft.nufft1d1(scaled, values, n_modes, isign=-1, eps=params.eps, nthreads=1)
    after: spectrum = finufft.nufft1d1(scaled, values, n_modes, isign=1, eps=params.eps, nthreads=1)
    reason: the values are real, so |sum c_j exp(+i k x_j)| = |sum c_j exp(-i k x_j)|.
  - function: periodogram
    before: modes = np.arange(-(n_modes // 2), n_modes - n_modes // 2)
    after: modes = np.arange(-(n_modes / 2), n_modes - n_modes // 2)
    reason: n_modes = 2 k_max + 2 is always even, so n_modes / 2 == n_modes // 2 and the float arange
      holds the same values.
  - function: periodogram
    before: modes = np.arange(-(n_modes // 2), n_modes - n_modes // 2)
    after: modes = np.arange(-(n_modes // 2), n_modes - n_modes / 2)
    reason: n_modes is always even, so n_modes - n_modes / 2 == n_modes - n_modes // 2.
  - function: series_scores
    before: break
    after: continue
    reason: once k i - (k + 2) // 2 >= len(line) it stays so for every larger k (non-decreasing in k
      for i >= 1; never true for i = 0), so continue skips the same orders.
  - function: refine_peak
    before: grid = omega + step * np.linspace(-1.0, 1.0, ZOOM_POINTS)
    after: grid = omega - step * np.linspace(-1.0, 1.0, ZOOM_POINTS)
    reason: omega - step * linspace(-1, 1) is the same symmetric grid in reverse order; step then comes
      out negative, and the parabola's offset 0.5 step (l - r) / d is unchanged under reversal; the
      next pass restores the order (same points, same vertex).
  - function: refine_peak
    before: 'if denominator < 0.0:'
    after: 'if denominator < 1.0:'
    reason: best is the first argmax and lies inside, so left < centre >= right and the denominator
      is negative; it is never in [0, 1), so < 1.0 takes the same branches.
  - function: refine_peak
    before: 'if denominator < 0.0:'
    after: 'if denominator <= 0.0:'
    reason: at an interior first argmax left < centre >= right, so the denominator is strictly negative;
      it is never 0, so <= 0.0 takes the same branches.
  - function: explained
    before: _, drift_only = fit_track(chosen, 0.0, 0.0, int(chosen['t'][0]), 0, omega_min)
    after: _, drift_only = fit_track(chosen, 1.0, 0.0, int(chosen['t'][0]), 0, omega_min)
    reason: with orders 0 the harmonic basis has no columns, so omega never enters the drift-only design;
      only its residuals are used.
  - function: explained
    before: _, drift_only = fit_track(chosen, 0.0, 0.0, int(chosen['t'][0]), 0, omega_min)
    after: _, drift_only = fit_track(chosen, 0.0, 1.0, int(chosen['t'][0]), 0, omega_min)
    reason: with orders 0 the harmonic basis has no columns, so theta_ref never enters the drift-only
      design.
  - function: explained
    before: _, drift_only = fit_track(chosen, 0.0, 0.0, int(chosen['t'][0]), 0, omega_min)
    after: _, drift_only = fit_track(chosen, 0.0, 0.0, int(chosen['t'][ 1]), 0, omega_min)
    reason: t_ref_ns only sets the phase of the (absent, orders 0) harmonics and the rest position of
      the block, which explained discards; the residuals are unchanged.
  - function: explained
    before: _, drift_only = fit_track(chosen, 0.0, 0.0, int(chosen['t'][0]), 0, omega_min)
    after: _, drift_only = fit_track(chosen, 0.0, 0.0, int(chosen['t'][0]), 1, omega_min)
    reason: at omega 0 and theta_ref 0 order 1 adds sin(0) = 0 and cos(0) = 1 columns, both in the span
      of the drift's constant column; lstsq's projection and residuals are the same.
  - function: explained
    before: return np.clip(1.0 - left.var(axis=0) / np.maximum(total, 1e-300), 0.0, 1.0)
    after: return np.clip(1.0 - left.var(axis=0) / np.maximum(total, 1e-300), 0.0, 2.0)
    reason: a variance is never negative, so 1 - var / total never exceeds 1 and the upper clip at 1
      or 2 gives the same value.
  - function: _is_multiple
    before: return any(abs(index - k * base) <= (k + 2) // 2 for k in range(2, orders + 1))
    after: return any(abs(index - k * base) <= (k + 2) / 2 for k in range(2, orders + 1))
    reason: index and base are integer grid indices (initialise passes int()), so the distance is an
      integer and <= (k + 2) / 2 holds exactly when <= (k + 2) // 2 does.
  - function: initialise
    before: and k * index * step <= omegas[-1]]
    after: and k * index * step <= omegas[- 2]]
    reason: the grid's top is ceil(search omega_max / step) + 2 steps, so omegas[-2] is still above
      search * omega_max >= k * index * step for every band index and k <= search.
  - function: initialise
    before: and k * index * step <= omegas[-1]]
    after: and k / index * step <= omegas[-1]]
    reason: band indices are >= 1, so k / index * step <= search * step, far below the grid's top; the
      condition stays true as in the original (where it is always true, see above).
  - function: initialise
    before: and k * index * step <= omegas[-1]]
    after: and k * index * step < omegas[-1]]
    reason: k * index * step <= search * omega_max lies at least two grid steps below omegas[-1], so
      equality never occurs.
  - function: initialise
    before: row = 2 if prominent[2, zero + index] >= params.peak_ratio else int(
    after: row = 2 if prominent[2, zero - index] >= params.peak_ratio else int(
    reason: x and y are real, so the power (and its running median) at -omega equals that at omega to
      finufft's eps; zero - index >= 0 as the band lies inside the grid's half.
  - function: initialise
    before: np.argmax(prominent[:2, zero + index]))
    after: 'np.argmax(prominent[: 3, zero + index]))'
    reason: this branch runs only when row 2 < peak_ratio <= line[index] = max of the rows, so row 2
      is never the argmax of the three rows.
  - function: initialise
    before: np.argmax(prominent[:2, zero + index]))
    after: np.argmax(prominent[:2, zero - index]))
    reason: real x and y give the same power at -omega and omega to finufft's eps; the argmax of the
      x and y rows is unchanged (zero - index >= 0).
  - function: initialise
    before: t_mid = int(np.mean([int(chosen['t'][len(chosen) // 2]) for chosen in groups.values()]))
    after: t_mid = int(np.mean([int(chosen['t'][len(chosen) // 3]) for chosen in groups.values()]))
    reason: t_mid is only the time origin of phases in band_power, refine_peak and refine_fit; powers
      and least-squares residuals are invariant to it, omega changes by rounding only.
vibes_ros/core/codecs/raw_file.py:
  - function: <module>
    before: DEFAULT_CHUNK_BYTES = 1 << 22
    after: DEFAULT_CHUNK_BYTES = 2 << 22
    reason: a read size, documented only as "enough for the decoder to split each chunk over its threads".
      The events, stats and largest-coordinate guess are the same for any chunk size. Only how many
      pieces a default iter_chunks() yields changes, and no contract or caller depends on that (bench/decode.py
      just sums them).
  - function: <module>
    before: DEFAULT_CHUNK_BYTES = 1 << 22
    after: DEFAULT_CHUNK_BYTES = 1 << 23
    reason: a read size, documented only as "enough for the decoder to split each chunk over its threads".
      The events, stats and largest-coordinate guess are the same for any chunk size. Only how many
      pieces a default iter_chunks() yields changes, and no contract or caller depends on that (bench/decode.py
      just sums them).
  - function: _parse_header_line
    before: key, _, value = text[1:].strip().partition(' ')
    after: key, _, value = text[ 2:].strip().partition(' ')
    reason: 'every header line starts with ''% '' (the reader stops at any other): its text after the
      first or the second byte strips to the same.'
vibes_ros/core/codecs/base.py:
  - function: WordStreamDecoder
    before: state_size = 0
    after: state_size = 1
    reason: a class default that every concrete subclass (Evt2Decoder, LibcaerDecoder, LibcaerCmpDecoder)
      overrides; no decoder ever builds its state from it.
vibes_ros/core/codecs/evt2.py:
  - function: <module>
    before: _STATE_SIZE = 3
    after: _STATE_SIZE = 4
    reason: Only slots 0..2 (_HIGH, _HIGH_KNOWN, _LAST_T) are ever read or written; a fourth zero slot
      in the decoder's state array is never touched.
  - function: _decode_evt2_kernel
    before: high_known = 1
    after: high_known = 2
    reason: high_known is only read as a truth value (`not high_known`, `high_known != 0`) and stored
      back into a slot only the kernel reads; 2 and 1 behave alike.
  - function: reset
    before: self._state[:] = (-1, 0)
    after: self._state[:] = (- 2, 0)
    reason: state[0] is only compared with target = t_us >> 6 >= 0 (never equal to a negative value)
      and clamped by max(., 0); -2 and -1 give identical words and sizes.
  - function: encode
    before: walked = int(t_us[-1] >> TIME_LOW_BITS) - max(int(self._state[0]), 0)
    after: walked = int(t_us[-1] >> TIME_LOW_BITS) - max(int(self._state[0]), 1)
    reason: Shrinks the unused spare capacity behind the returned bytes by one word when walked is a
      multiple of HIGH_STRIDE (or 0); the +1 spare word keeps the buffer >= the words written, so bytes
      and state are identical; only an exact-capacity assertion could see it.
vibes_ros/core/codecs/libcaer.py:
  - function: <module>
    before: _STATE_SIZE = 4
    after: _STATE_SIZE = 5
    reason: The kernel reads and writes only state slots 0..3; a fifth slot stays 0, is never read,
      and _state is private, so no result or counter changes.
  - function: _decode_libcaer_kernel
    before: previous_us = state[_PREVIOUS_US] if state[_RESUMING] else np.int64(-(1 << 62))
    after: previous_us = state[_PREVIOUS_US] if state[_RESUMING] else np.int64(-(1 >> 62))
    reason: The start value becomes 0 instead of -2^62; negative timestamps are dropped before the wrap
      test, so 0 - stamp_us <= 0 never exceeds 2^30 and no first record wraps either way.
  - function: _capacity
    before: return words.size, 0
    after: return words.size, 1
    reason: Only allocates one trigger slot that the kernel never receives or writes; _run returns 0
      triggers, so result.triggers is triggers[:0], empty, and no counter changes.
vibes_ros/core/codecs/libcaer_cmp.py:
  - function: <module>
    before: _STATE_SIZE = 7
    after: _STATE_SIZE = 8
    reason: The kernel reads and writes only state slots 0..6; an eighth slot stays 0 after reset, is
      never read, and _state is private, so no event, stop point or counter changes.
  - function: _capacity
    before: + VECT_8_WIDTH * int(np.count_nonzero(codes == VECT_8))), 0
    after: + VECT_8_WIDTH * int(np.count_nonzero(codes == VECT_8))), 1
    reason: Only allocates one trigger record the libcaer_cmp kernel never receives or writes; _run
      returns 0 triggers, so result.triggers is triggers[:0], empty, and no counter changes.
vibes_ros/core/estimation/fusion.py:
  - function: fuse
    before: 'columns = slice(2 * axis, 2 * axis + 2)'
    after: 'columns = slice(2 * axis, 3 * axis + 2)'
    reason: for axis 0 it is the same slice, for axis 1 slice(2, 5) stops at the plane's last
      (fourth) column, as slice(2, 4) does.
  - function: fuse
    before: 'columns = slice(2 * axis, 2 * axis + 2)'
    after: 'columns = slice(2 * axis, 2 * axis + 3)'
    reason: axis 0 also writes column 2 with the x weights, which axis 1 then overwrites; axis
      1's slice(2, 5) stops at the last column.
vibes_ros/core/estimation/depth.py:
  - function: amplitude
    before: 'coefficients = np.asarray(coefficients, np.float64).reshape(-1, 4)'
    after: 'coefficients = np.asarray(coefficients, np.float64).reshape(- 2, 4)'
    reason: numpy takes any negative size in a reshape as the one to infer, as it takes -1.
  - function: dominant_plane
    before: 'coefficients = np.asarray(coefficients, np.float64).reshape(-1, 4)'
    after: 'coefficients = np.asarray(coefficients, np.float64).reshape(- 2, 4)'
    reason: numpy takes any negative size in a reshape as the one to infer, as it takes -1.
  - function: relative_to_plane
    before: 'coefficients = np.asarray(coefficients, np.float64).reshape(-1, 4)'
    after: 'coefficients = np.asarray(coefficients, np.float64).reshape(- 2, 4)'
    reason: numpy takes any negative size in a reshape as the one to infer, as it takes -1.
  - function: relative_to_plane
    before: 'variances = np.asarray(variances, np.float64).reshape(-1, 4)'
    after: 'variances = np.asarray(variances, np.float64).reshape(- 2, 4)'
    reason: numpy takes any negative size in a reshape as the one to infer, as it takes -1.
vibes_ros/core/estimation/frequency.py:
  - function: scene_frequency
    before: "trackers.seed(k, x, y, int(events['t'][0]))"
    after: "trackers.seed(k, x, y, int(events['t'][ 1]))"
    reason: the seed time is overwritten before it is read (last_event_t by the first event the
      tracker takes, last_sample_t when its window fills), and scene_frequency reads neither.
vibes_ros/core/estimation/harmonics.py:
  - function: split_blocks
    before: 'blocks = np.asarray(blocks, np.float64).reshape(-1, block_size(orders))'
    after: 'blocks = np.asarray(blocks, np.float64).reshape(- 2, block_size(orders))'
    reason: numpy takes any negative size in a reshape as the one to infer, as it takes -1.
  - function: displacement
    before: 'coefficients = np.asarray(coefficients, np.float64).reshape(-1, PLANE_COLUMNS)'
    after: 'coefficients = np.asarray(coefficients, np.float64).reshape(- 2, PLANE_COLUMNS)'
    reason: numpy takes any negative size in a reshape as the one to infer, as it takes -1.
  - function: amplitudes
    before: 'coefficients = np.asarray(coefficients, np.float64).reshape(-1, PLANE_COLUMNS)'
    after: 'coefficients = np.asarray(coefficients, np.float64).reshape(- 2, PLANE_COLUMNS)'
    reason: numpy takes any negative size in a reshape as the one to infer, as it takes -1.
  - function: phases
    before: 'coefficients = np.asarray(coefficients, np.float64).reshape(-1, PLANE_COLUMNS)'
    after: 'coefficients = np.asarray(coefficients, np.float64).reshape(- 2, PLANE_COLUMNS)'
    reason: numpy takes any negative size in a reshape as the one to infer, as it takes -1.
  - function: rotated
    before: 'coefficients = np.asarray(coefficients, np.float64).reshape(-1, PLANE_COLUMNS)'
    after: 'coefficients = np.asarray(coefficients, np.float64).reshape(- 2, PLANE_COLUMNS)'
    reason: numpy takes any negative size in a reshape as the one to infer, as it takes -1.
  - function: join_blocks
    before: 'blocks[:, 0:size - 1:2], blocks[:, 1:size - 1:2] = coefficients[:, :, 0], coefficients[:, :, 1]'
    after: 'blocks[:, 0:size - 2:2], blocks[:, 1:size - 1:2] = coefficients[:, :, 0], coefficients[:, :, 1]'
    reason: with a step of 2 from 0 the stops 2K and 2K - 1 (size = 2K + 1) take the same K
      columns.
  - function: join_blocks
    before: 'blocks[:, size:2 * size - 1:2] = coefficients[:, :, 2]'
    after: 'blocks[:, size:2 * size - 2:2] = coefficients[:, :, 2]'
    reason: with a step of 2 from size the stops 2 size - 1 and 2 size - 2 take the same K
      columns.
  - function: join_blocks
    before: 'blocks[:, size + 1:2 * size - 1:2] = coefficients[:, :, 3]'
    after: 'blocks[:, size + 1: 3 * size - 1:2] = coefficients[:, :, 3]'
    reason: the block has 2 size columns, so the stop is clipped there, and the last column
      (2 size - 1) lies off the step of 2 from size + 1.
  - function: join_blocks
    before: 'blocks[:, size + 1:2 * size - 1:2] = coefficients[:, :, 3]'
    after: 'blocks[:, size + 1:2 * size + 1:2] = coefficients[:, :, 3]'
    reason: the block has 2 size columns, so the stop is clipped there, and the last column
      (2 size - 1) lies off the step of 2 from size + 1.
vibes_ros/core/estimation/traces.py:
  - function: choose_orders
    before: 'for orders in range(max_orders + 1):'
    after: 'for orders in range(max_orders + 2):'
    reason: the extra fit's rms is never read (the orders tried stop at max_orders).
  - function: choose_orders
    before: 'squares = [np.square(nufft_init.fit_track(chosen, omega, 0.0, t_ref_ns, orders,'
    after: 'squares = [np.square(nufft_init.fit_track(chosen, omega, 1.0, t_ref_ns, orders,'
    reason: a phase origin turns the sine and cosine columns of every order into another basis
      of the same space; the least-squares residual is the same.
  - function: choose_orders
    before: 'gaining = [k for k in range(2, max_orders + 1) if left[k] <= (1.0 - ORDER_GAIN) * left[k - 1]]'
    after: 'gaining = [k for k in range(2, max_orders + 1) if left[k] < (1.0 - ORDER_GAIN) * left[k - 1]]'
    reason: differs only where an order takes exactly 5 % off the rms, to the last bit.
  - function: load_traces
    before: 'if len(x) != len(y) or np.abs(x[:, 1] - y[:, 1]).max() > 1e-6:'
    after: 'if len(x) != len(y) or np.abs(x[:, 1] - y[:, 1]).max() >= 1e-6:'
    reason: differs only for two times exactly 1e-6 s apart after their decimal reading, to
      the last bit.
vibes_ros/core/estimation/layouts.py:
  - function: harmonic_points
    before: 'plane = np.asarray(plane, np.float64).reshape(-1, harmonics.PLANE_COLUMNS)'
    after: 'plane = np.asarray(plane, np.float64).reshape(- 2, harmonics.PLANE_COLUMNS)'
    reason: numpy takes any negative size as the one to infer.
vibes_ros/core/estimation/refine.py:
  - function: sharpen_plane
    before: 'plane = np.asarray(plane, np.float64).reshape(-1, harmonics.PLANE_COLUMNS)'
    after: 'plane = np.asarray(plane, np.float64).reshape(- 2, harmonics.PLANE_COLUMNS)'
    reason: numpy takes any negative size as the one to infer.
  - function: _grid_start
    before: columns = slice(2 * axis, 2 * axis + 2)
    after: columns = slice(2 * axis, 3 * axis + 2)
    reason: "axis 0 gives the same slice, and axis 1's slice(2, 5) of four columns is 2..3."
  - function: refine_plane
    before: scales = 1.0 + np.linspace(-max_scale_error, max_scale_error, steps)
    after: scales = 1.0 - np.linspace(-max_scale_error, max_scale_error, steps)
    reason: the same symmetric grid in reverse order; the argmax, the parabola (its step
      turns sign with the order) and the edge flag give the same scale.
vibes_ros/core/compensation_evt3.py:
  - function: <module>
    before: '_STATE_SIZE = 10'
    after: '_STATE_SIZE = 11'
    reason: a state slot that nothing reads or writes.
  - function: <module>
    before: '@kernel(fast=True)'
    after: '@kernel(fast=False)'
    reason: fastmath only lets the compiler reorder the floating-point sums of pixel_shift;
      the shifts round to the same whole pixels (the tests compare them with the numpy
      oracle's).
  - function: _shift_evt3_kernel
    before: shift_t = np.int64(-1)     # the time the shift below belongs to
    after: shift_t = np.int64(1)     # the time the shift below belongs to
    reason: an event's time is a whole microsecond in ns (a multiple of 1000, never 1), so the
      first event still computes its shift.
  - function: _shift_evt3_kernel
    before: shift_t = np.int64(-1)     # the time the shift below belongs to
    after: shift_t = np.int64(- 2)     # the time the shift below belongs to
    reason: event times are never negative, so the first event still computes its shift.
  - function: _shift_evt3_kernel
    before: shift_x = np.int64(0)
    after: shift_x = np.int64( 1)
    reason: overwritten by the first event's shift before any use.
  - function: _shift_evt3_kernel
    before: shift_y = np.int64(0)
    after: shift_y = np.int64( 1)
    reason: overwritten by the first event's shift before any use.
  - function: _shift_evt3_kernel
    before: ready = _TIME_KNOWN | _ROW_KNOWN | (_BASE_KNOWN if is_vector else 0)
    after: ready = _TIME_KNOWN | _ROW_KNOWN | (_BASE_KNOWN if is_vector else 1)
    reason: 1 is _SEEN_HIGH, which every state with _TIME_KNOWN has (a TIME_LOW sets that only
      after a TIME_HIGH).
  - function: _stand_in
    before: out[n_out] = _word(words.ADDR_X, 0)
    after: out[n_out] = _word(words.ADDR_X, 1)
    reason: the stand-in's row (2047) is off every sensor the rewriter takes, so any column
      is out of range.
  - function: __init__
    before: self._state[[_LAST_T, _OUT_ROW, _OUT_BASE, _OUT_POLARITY, _OUT_LAST_T]] = -1
    after: self._state[[_LAST_T, _OUT_ROW, _OUT_BASE, _OUT_POLARITY, _OUT_LAST_T]] = - 2
    reason: each is a "none yet" value below every value it is compared with (times, rows and
      written bases are never negative, polarities are 0 or 1).
vibes_ros/core/estimation/depth_map.py:
  - function: _warm_up
    before: events = empty_events(1)
    after: events = empty_events( 2)
    reason: the warm-up only makes the worker compile (or load) the warp kernel; two events
      of the same types compile the same code.
  - function: _warm_up
    before: EventWarp(events, 0, 0.0, 1.0, 1, 4, 4).image(np.zeros((1, 4)))
    after: EventWarp(events, 1, 0.0, 1.0, 1, 4, 4).image(np.zeros((1, 4)))
    reason: another time reference, phase, rate or image size of the same types compiles the
      same kernel; the warm-up's image is never read.
  - function: _warm_up
    before: EventWarp(events, 0, 0.0, 1.0, 1, 4, 4).image(np.zeros((1, 4)))
    after: EventWarp(events, 0, 1.0, 1.0, 1, 4, 4).image(np.zeros((1, 4)))
    reason: another time reference, phase, rate or image size of the same types compiles the
      same kernel; the warm-up's image is never read.
  - function: _warm_up
    before: EventWarp(events, 0, 0.0, 1.0, 1, 4, 4).image(np.zeros((1, 4)))
    after: EventWarp(events, 0, 0.0, 2.0, 1, 4, 4).image(np.zeros((1, 4)))
    reason: another time reference, phase, rate or image size of the same types compiles the
      same kernel; the warm-up's image is never read.
  - function: _warm_up
    before: EventWarp(events, 0, 0.0, 1.0, 1, 4, 4).image(np.zeros((1, 4)))
    after: EventWarp(events, 0, 0.0, 1.0, 1, 5, 4).image(np.zeros((1, 4)))
    reason: another time reference, phase, rate or image size of the same types compiles the
      same kernel; the warm-up's image is never read.
  - function: _warm_up
    before: EventWarp(events, 0, 0.0, 1.0, 1, 4, 4).image(np.zeros((1, 4)))
    after: EventWarp(events, 0, 0.0, 1.0, 1, 4, 5).image(np.zeros((1, 4)))
    reason: another time reference, phase, rate or image size of the same types compiles the
      same kernel; the warm-up's image is never read.
  - function: <module>
    before: WORKER_NICE = 19
    after: WORKER_NICE = 20
    reason: the kernel clamps a niceness above 19 to 19.
  - function: tile_scales
    before: plane = np.asarray(plane, np.float64).reshape(-1, 4)
    after: plane = np.asarray(plane, np.float64).reshape(- 2, 4)
    reason: numpy takes any negative size as the one to infer.
  - function: track_scales
    before: plane = np.asarray(plane, np.float64).reshape(-1, 4)
    after: plane = np.asarray(plane, np.float64).reshape(- 2, 4)
    reason: numpy takes any negative size as the one to infer.
  - function: dominant_normalised
    before: dominant = confident(found, confidence) & (np.abs(found - 1.0) <= DOMINANT_TOLERANCE)
    after: dominant = confident(found, confidence) & (np.abs(found - 1.0) < DOMINANT_TOLERANCE)
    reason: no double lies exactly 0.15 from 1 (0.15 needs finer bits than doubles near 1
      carry), so the tolerance's edge is never met.
  - function: _restart
    before: self._executor.shutdown(wait=False)
    after: self._executor.shutdown(wait=True)
    reason: the pool being replaced is broken, its worker gone; there is nothing to wait for,
      and shutdown returns at once either way.
vibes_ros/core/tracking/seeding.py:
  - function: grid_cell
    before: + np.clip(y * grid_rows // h, 0, grid_rows - 1))
    after: '- np.clip(y * grid_rows // h, 0, grid_rows - 1))'
    reason: column x rows - row still gives every grid cell its own index (negative ones wrap
      in the candidate list and the count alike), and candidates and points share it; only
      the order of cells whose best candidates score exactly alike could change.
  - function: choose_seeds
    before: points = np.array(chosen).astype(np.int64).reshape(-1, 2)
    after: points = np.array(chosen).astype(np.int64).reshape(- 2, 2)
    reason: numpy takes any negative size as the one to infer.
