"""Slow, obvious twins of the simulator kernels: the oracles the Numba kernels are checked by."""

import numpy as np
from scipy.integrate import solve_ivp


def render_log_naive(ideal_x, ideal_y, textures, feathers, background, transforms, gain=0.0):
    """Return (log intensity, dominant plane) of one sample with per-plane numpy operations."""
    value = np.zeros(ideal_x.size)
    remaining = np.ones(ideal_x.size)
    best_weight = np.zeros(ideal_x.size)
    best_plane = np.full(ideal_x.size, -1)
    for j, texture in enumerate(textures):
        rows, cols = texture.shape
        m = transforms[j]
        u = m[0] * ideal_x + m[1] * ideal_y + m[2]
        v = m[3] * ideal_x + m[4] * ideal_y + m[5]
        hit = (u >= 0) & (v >= 0) & (u <= cols - 1) & (v <= rows - 1) & (remaining > 0)
        inside = np.minimum(np.minimum(u, cols - 1 - u), np.minimum(v, rows - 1 - v))
        alpha = np.minimum(1.0, inside / feathers[j]) if feathers[j] > 0 else np.ones(u.size)
        u0 = np.clip(np.floor(u), 0, cols - 2).astype(int)
        v0 = np.clip(np.floor(v), 0, rows - 2).astype(int)
        fu, fv = u - u0, v - v0
        tex = texture.astype(np.float64)
        sample = ((tex[v0, u0] * (1 - fu) + tex[v0, u0 + 1] * fu) * (1 - fv)
                  + (tex[v0 + 1, u0] * (1 - fu) + tex[v0 + 1, u0 + 1] * fu) * fv)
        weight = np.where(hit, remaining * alpha, 0.0)
        value += weight * sample
        better = weight > best_weight
        best_plane[better] = j
        best_weight[better] = weight[better]
        remaining -= weight
    best_plane[remaining > best_weight] = -1
    value += remaining * background
    return np.log(value) + gain, best_plane


def crossings_naive(log, plane, sample_t_ns, prev_t_ns, ref_log, prev_log, last_t_ns, c_on,
                    c_off, refractory_ns, pixel_start=0):
    """Return crossing events [(pixel, t_ns, polarity, plane)] and the new state arrays.

    Written as the textbook ESIM loop: for each pixel and render interval, step the reference
    one threshold at a time towards the new value, interpolating each crossing time linearly.
    """
    ref_log, prev_log, last_t_ns = ref_log.copy(), prev_log.copy(), last_t_ns.copy()
    events, dropped = [], 0
    for row in range(log.shape[0]):
        i = pixel_start + row
        t0 = prev_t_ns
        for k in range(log.shape[1]):
            new, old, t1 = log[row, k], prev_log[i], sample_t_ns[k]
            while True:
                if new - ref_log[i] >= c_on[i]:
                    ref_log[i] += c_on[i]
                    polarity = 1
                elif ref_log[i] - new >= c_off[i]:
                    ref_log[i] -= c_off[i]
                    polarity = 0
                else:
                    break
                t_cross = t0 + (ref_log[i] - old) / (new - old) * (t1 - t0)
                if t_cross - last_t_ns[i] < refractory_ns:
                    dropped += 1
                    continue
                last_t_ns[i] = t_cross
                events.append((i, int(np.floor(t_cross + 0.5)), polarity, int(plane[row, k])))
            prev_log[i] = new
            t0 = t1
    return events, ref_log, prev_log, last_t_ns, dropped


def integrate_vibration_naive(duration_s, voltage_v, motor, mount, voltage_slope_v_s=0.0,
                              initial_state=None, t_eval=None):
    """Integrate the motor + mount ODE with scipy's adaptive RK45 (tight tolerances)."""
    k, resistance = motor.k_phi_v_s, motor.resistance_ohm
    unbalance = motor.eccentric_mass_kg * motor.eccentricity_m

    def derivative(t, state):
        theta, omega, x, vx, y, vy = state
        current = (voltage_v + voltage_slope_v_s * t - k * omega) / resistance
        drive = k * current - motor.viscous_friction_n_m_s * omega
        accel = (drive - motor.load_torque_n_m) / motor.inertia_kg_m2
        if omega <= 0 and drive <= motor.load_torque_n_m:
            accel = 0.0
        force_x = unbalance * (omega ** 2 * np.cos(theta) + accel * np.sin(theta))
        force_y = unbalance * (omega ** 2 * np.sin(theta) - accel * np.cos(theta))
        kx, ky = mount.stiffness_n_m
        cx, cy = mount.damping_n_s_m
        return [omega, accel, vx, (force_x - cx * vx - kx * x) / mount.mass_kg,
                vy, (force_y - cy * vy - ky * y) / mount.mass_kg]

    start = np.zeros(6) if initial_state is None else np.asarray(initial_state, dtype=float)
    solution = solve_ivp(derivative, (0.0, duration_s), start, t_eval=t_eval, rtol=1e-10,
                         atol=1e-13, max_step=2e-5)
    return solution.t, solution.y.T


def profile_crossing(row, level):
    """Return the position (texels) where the piecewise-linear row first reaches log ``level``.

    Bilinear sampling of a texture whose rows are equal is linear interpolation of ``row`` in
    intensity, so the crossing is solved exactly in intensity, not in log.
    """
    values = row.astype(np.float64)
    target = np.exp(level)
    rising = values[-1] > values[0]
    reached = values >= target if rising else values <= target
    index = int(np.argmax(reached))
    lower, upper = values[index - 1], values[index]
    return index - 1 + (target - lower) / (upper - lower)
