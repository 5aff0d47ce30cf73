"""Camera vibration (translation in the camera x-y plane) and scene motion (planes in the image).

Camera vibration ``d(t)`` is in metres; a fronto-parallel plane at depth ``Z`` then moves in the
image by ``(fx d_x / Z, fy d_y / Z)`` pixels (paper eq. for v'). Scene motion moves a plane inside
its own plane: a translation in pixels plus a rotation about the plane's anchor.
"""

import dataclasses
import math

import numpy as np


class MotionError(ValueError):
    """Motion parameters out of range."""


def harmonic_terms(angle, harmonics, harmonic_phases=()):
    """Return sum_k r_k cos(k angle + psi_k) over k = 2, 3, ... and its derivative by angle.

    ``harmonics`` holds r_2, r_3, ...; ``harmonic_phases`` psi_2, psi_3, ... (missing ones 0).
    """
    value = np.zeros(np.shape(angle))
    slope = np.zeros(np.shape(angle))
    for order, ratio in enumerate(harmonics, start=2):
        offset = harmonic_phases[order - 2] if order - 2 < len(harmonic_phases) else 0.0
        value += ratio * np.cos(order * angle + offset)
        slope -= ratio * order * np.sin(order * angle + offset)
    return value, slope


@dataclasses.dataclass(frozen=True)
class HarmonicVibration:
    """d_i(t) = A_i [cos(theta(t) + phi_i) + sum_k r_k cos(k (theta(t) + phi_i) + psi_k)].

    theta(t) = omega t + omega_rate t^2 / 2 (slow drift); ``harmonics`` holds r_2, r_3, ...,
    ``harmonic_phases`` the offsets psi_2, psi_3, ... (0 when left out).
    """

    omega_rad_s: float
    amplitude_m: tuple
    phase_rad: tuple
    omega_rate_rad_s2: float = 0.0
    harmonics: tuple = ()
    harmonic_phases: tuple = ()

    def _phase(self, t_s):
        """Return theta(t) and its rate for times ``t_s`` (s)."""
        t_s = np.asarray(t_s, dtype=float)
        return (self.omega_rad_s * t_s + 0.5 * self.omega_rate_rad_s2 * t_s ** 2,
                self.omega_rad_s + self.omega_rate_rad_s2 * t_s)

    def omega(self, t_s):
        """Return the instantaneous angular frequency in rad/s at ``t_s``."""
        return self._phase(t_s)[1]

    def displacement(self, t_s):
        """Return the (N, 2) camera displacement in metres at times ``t_s`` (s)."""
        theta, _ = self._phase(t_s)
        out = np.empty(theta.shape + (2,))
        for axis in range(2):
            angle = theta + self.phase_rad[axis]
            value, _ = harmonic_terms(angle, self.harmonics, self.harmonic_phases)
            out[..., axis] = self.amplitude_m[axis] * (np.cos(angle) + value)
        return out

    def velocity(self, t_s):
        """Return the (N, 2) camera velocity in m/s at times ``t_s`` (s)."""
        theta, rate = self._phase(t_s)
        out = np.empty(theta.shape + (2,))
        for axis in range(2):
            angle = theta + self.phase_rad[axis]
            _, slope = harmonic_terms(angle, self.harmonics, self.harmonic_phases)
            out[..., axis] = self.amplitude_m[axis] * rate * (slope - np.sin(angle))
        return out


@dataclasses.dataclass(frozen=True)
class SampledVibration:
    """Vibration integrated on a fixed grid: Hermite interpolation of position and velocity.

    ``states`` columns: theta, omega, x, vx, y, vy (see motor_model.integrate_vibration);
    ``harmonics`` add r_k A_i cos(k (theta(t) + phi_i) + psi_k) with the steady
    ``amplitude_m`` and ``phase_rad`` of the fundamental (``harmonic_phases`` holds psi_k).
    """

    step_s: float
    states: np.ndarray
    amplitude_m: tuple = (0.0, 0.0)
    phase_rad: tuple = (0.0, 0.0)
    harmonics: tuple = ()
    harmonic_phases: tuple = ()

    def _locate(self, t_s):
        """Return grid index and fraction in [0, 1] for times ``t_s``."""
        position = np.clip(np.asarray(t_s, dtype=float) / self.step_s, 0,
                           self.states.shape[0] - 1 - 1e-9)
        index = np.floor(position).astype(np.int64)
        return index, position - index

    def omega(self, t_s):
        """Return the instantaneous shaft angular speed in rad/s at ``t_s``."""
        index, fraction = self._locate(t_s)
        omega = self.states[:, 1]
        return omega[index] * (1 - fraction) + omega[index + 1] * fraction

    def _theta(self, t_s):
        """Return the shaft angle at ``t_s`` (Hermite with omega as derivative)."""
        return self._hermite(t_s, 0, 1)

    def _hermite(self, t_s, value_column, rate_column):
        """Return cubic Hermite interpolation of one state column and its derivative column."""
        index, s = self._locate(t_s)
        h = self.step_s
        p0, p1 = self.states[index, value_column], self.states[index + 1, value_column]
        m0, m1 = self.states[index, rate_column] * h, self.states[index + 1, rate_column] * h
        s2, s3 = s * s, s * s * s
        return ((2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * m0
                + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * m1)

    def _hermite_rate(self, t_s, value_column, rate_column):
        """Return the derivative of :meth:`_hermite`."""
        index, s = self._locate(t_s)
        h = self.step_s
        p0, p1 = self.states[index, value_column], self.states[index + 1, value_column]
        m0, m1 = self.states[index, rate_column] * h, self.states[index + 1, rate_column] * h
        s2 = s * s
        return ((6 * s2 - 6 * s) * p0 + (3 * s2 - 4 * s + 1) * m0
                + (-6 * s2 + 6 * s) * p1 + (3 * s2 - 2 * s) * m1) / h

    def displacement(self, t_s):
        """Return the (N, 2) camera displacement in metres at times ``t_s`` (s)."""
        t_s = np.asarray(t_s, dtype=float)
        out = np.stack([self._hermite(t_s, 2, 3), self._hermite(t_s, 4, 5)], axis=-1)
        if self.harmonics:
            theta = self._theta(t_s)
            for axis in range(2):
                value, _ = harmonic_terms(theta + self.phase_rad[axis], self.harmonics,
                                          self.harmonic_phases)
                out[..., axis] += self.amplitude_m[axis] * value
        return out

    def velocity(self, t_s):
        """Return the (N, 2) camera velocity in m/s at times ``t_s`` (s)."""
        t_s = np.asarray(t_s, dtype=float)
        out = np.stack([self._hermite_rate(t_s, 2, 3), self._hermite_rate(t_s, 4, 5)], axis=-1)
        if self.harmonics:
            theta, rate = self._theta(t_s), self.omega(t_s)
            for axis in range(2):
                _, slope = harmonic_terms(theta + self.phase_rad[axis], self.harmonics,
                                          self.harmonic_phases)
                out[..., axis] += self.amplitude_m[axis] * rate * slope
        return out


@dataclasses.dataclass(frozen=True)
class NoVibration:
    """A camera that does not move (S-EV)."""

    def omega(self, t_s):
        """Return zeros."""
        return np.zeros(np.shape(t_s))

    def displacement(self, t_s):
        """Return an (N, 2) zero displacement."""
        return np.zeros(np.shape(t_s) + (2,))

    def velocity(self, t_s):
        """Return an (N, 2) zero velocity."""
        return np.zeros(np.shape(t_s) + (2,))


# Scene motion -----------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class StaticPose:
    """A plane that stays where it is."""

    def pose(self, t_s):
        """Return (N, 3) poses: translation x, y in pixels and rotation in radians."""
        return np.zeros(np.shape(t_s) + (3,))

    def static_intervals(self, seconds):
        """Return the time intervals (s) during which the plane does not move."""
        return [(0.0, float(seconds))]


@dataclasses.dataclass(frozen=True)
class ConstantVelocity:
    """A plane translating at ``velocity_px_s`` (vx, vy) from ``start_px``."""

    velocity_px_s: tuple
    start_px: tuple = (0.0, 0.0)

    def pose(self, t_s):
        """Return (N, 3) poses: translation x, y in pixels and rotation in radians."""
        t_s = np.asarray(t_s, dtype=float)
        out = np.zeros(t_s.shape + (3,))
        out[..., 0] = self.start_px[0] + self.velocity_px_s[0] * t_s
        out[..., 1] = self.start_px[1] + self.velocity_px_s[1] * t_s
        return out

    def static_intervals(self, seconds):
        """Return no static interval unless the velocity is zero."""
        moving = any(v != 0 for v in self.velocity_px_s)
        return [] if moving else [(0.0, float(seconds))]


@dataclasses.dataclass(frozen=True)
class CircleMotion:
    """A plane moving on a circle of ``radius_px`` at ``frequency_hz`` (application (a))."""

    radius_px: float
    frequency_hz: float
    phase_rad: float = 0.0

    def pose(self, t_s):
        """Return (N, 3) poses: translation x, y in pixels and rotation in radians."""
        angle = 2 * math.pi * self.frequency_hz * np.asarray(t_s, dtype=float) + self.phase_rad
        out = np.zeros(angle.shape + (3,))
        out[..., 0] = self.radius_px * np.cos(angle)
        out[..., 1] = self.radius_px * np.sin(angle)
        return out

    def static_intervals(self, seconds):
        """Return no static interval (the object always moves)."""
        return []


@dataclasses.dataclass(frozen=True)
class KeyframeMotion:
    """Minimum-jerk moves between keyframe poses (x px, y px, rotation rad).

    Segment i runs from ``times_s[i]`` to ``times_s[i + 1]``; two equal consecutive poses make a
    fully static pause, as in the paper's robot-arm sequences.
    """

    times_s: tuple
    poses: tuple

    def pose(self, t_s):
        """Return (N, 3) poses at times ``t_s``."""
        t_s = np.asarray(t_s, dtype=float)
        times = np.asarray(self.times_s)
        poses = np.asarray(self.poses, dtype=float)
        segment = np.clip(np.searchsorted(times, t_s, side='right') - 1, 0, len(times) - 2)
        start, stop = times[segment], times[segment + 1]
        tau = np.clip((t_s - start) / (stop - start), 0.0, 1.0)
        blend = tau ** 3 * (10 - 15 * tau + 6 * tau ** 2)
        return poses[segment] + (poses[segment + 1] - poses[segment]) * blend[..., None]

    def static_intervals(self, seconds):
        """Return the pauses (s) within [0, seconds]."""
        intervals = []
        for i in range(len(self.times_s) - 1):
            if np.array_equal(self.poses[i], self.poses[i + 1]):
                start, stop = self.times_s[i], min(self.times_s[i + 1], seconds)
                if stop > start:
                    intervals.append((float(start), float(stop)))
        return intervals


def robot_arm_motion(seconds, rng, fast=False, travel_px=60.0, max_rotation_deg=8.0):
    """Return a :class:`KeyframeMotion` like the paper's Franka sequences.

    Pauses and moves alternate, starting with a pause; moves are translations of up to
    ``travel_px`` and partial rotations of up to ``max_rotation_deg``; ``fast`` halves pause and
    move durations and doubles travel (the faster *Pattern* sequence).
    """
    if not seconds > 0:
        message = f'seconds must be positive, got {seconds}'
        raise MotionError(message)
    scale = 2.0 if fast else 1.0
    times, poses = [0.0], [(0.0, 0.0, 0.0)]
    t, pause = 0.0, True
    while t < seconds:
        if pause:
            t += float(rng.uniform(0.15, 0.3)) / scale
            poses.append(poses[-1])
        else:
            t += float(rng.uniform(0.25, 0.5)) / scale
            # Targets are absolute poses, so the board stays within travel_px of the centre.
            target = rng.uniform(-1, 1, size=3) * (travel_px * scale, travel_px * scale,
                                                   math.radians(max_rotation_deg))
            poses.append(tuple(float(v) for v in target))
        times.append(t)
        pause = not pause
    return KeyframeMotion(times_s=tuple(times), poses=tuple(tuple(p) for p in poses))
