"""Ground truth of a simulated recording: camera vibration, per-plane image motion, motor state.

All times are nanoseconds from the start of the recording, lengths metres, image motion pixels,
angles radians. The closed-form parameters describe the steady state:

    d_i(t) = amplitude_m[i] cos(omega_rad_s t + omega_rate_rad_s2 t^2 / 2 + phase_rad[i])
             (+ harmonics[k-2] amplitude_m[i] cos(k (...) + harmonic_phase_rad[k-2]),
             k = 2, 3, ...; a missing phase offset is 0),

and a plane at depth Z moves in the image by (fx d_x / Z, fy d_y / Z), so its pixel amplitude is
``planes[j].amplitude_px``. ``samples`` hold the exact motion at ``sample_rate_hz`` (including any
start-up transient) and are what the bag's ground-truth topics carry.
"""

import dataclasses
import json
import pathlib

import numpy as np

#: File name of the ground truth inside a simulated bag folder.
GROUND_TRUTH_FILE = 'ground_truth.json'


@dataclasses.dataclass(frozen=True)
class PlaneTruth:
    """One scene plane: name, depth (m), image amplitude per axis (px) of the vibration."""

    name: str
    depth_m: float
    amplitude_px: tuple


@dataclasses.dataclass(frozen=True, eq=False)
class GroundTruth:
    """Everything known about a simulated recording (see the module docstring for the model)."""

    recording: str
    scene: str
    scene_motion: str
    seed: int
    seconds: float
    camera: dict
    sensor: dict
    vibrating: bool
    compensated: bool
    omega_rad_s: float
    omega_rate_rad_s2: float
    amplitude_m: tuple
    phase_rad: tuple
    harmonics: tuple
    startup_transient: bool
    motor_voltage_v: float
    motor_voltage_slope_v_s: float
    motor_current_a: float
    motor_omega_rad_s: float
    planes: tuple
    reference_plane: int
    scene_frequency_hz: float
    depth_ratio: float
    static_intervals_ns: tuple
    sample_rate_hz: float
    sample_t_ns: np.ndarray
    sample_displacement_m: np.ndarray
    sample_velocity_m_s: np.ndarray
    sample_omega_rad_s: np.ndarray
    harmonic_phase_rad: tuple = ()
    #: The exact motion model (not serialised); ``None`` after :meth:`from_dict`.
    vibration: object = dataclasses.field(default=None, repr=False)

    @property
    def frequency_hz(self):
        """Return the vibration frequency omega / 2 pi in Hz (0 for a static camera)."""
        return self.omega_rad_s / (2 * np.pi)

    def displacement_m(self, t_ns):
        """Return the camera displacement (N, 2) in metres at times ``t_ns``."""
        t_s = np.asarray(t_ns, dtype=float) * 1e-9
        if self.vibration is not None:
            return self.vibration.displacement(t_s)
        return self._hermite(t_s)

    def velocity_m_s(self, t_ns):
        """Return the camera velocity (N, 2) in m/s at times ``t_ns``."""
        t_s = np.asarray(t_ns, dtype=float) * 1e-9
        if self.vibration is not None:
            return self.vibration.velocity(t_s)
        return self._hermite(t_s, derivative=True)

    def _hermite(self, t_s, derivative=False):
        """Interpolate the samples with cubic Hermite splines (positions and velocities)."""
        from scipy.interpolate import CubicHermiteSpline

        spline = CubicHermiteSpline(self.sample_t_ns * 1e-9, self.sample_displacement_m,
                                    self.sample_velocity_m_s, axis=0)
        return spline.derivative()(t_s) if derivative else spline(t_s)

    def pixel_displacement(self, t_ns, plane=None):
        """Return the image motion (N, 2) in px of ``plane`` (index; default reference plane)."""
        depth = self.planes[self.reference_plane if plane is None else plane].depth_m
        scale = np.array([self.camera['fx'], self.camera['fy']]) / depth
        return self.displacement_m(t_ns) * scale

    def to_dict(self):
        """Return a JSON-ready dict (arrays as lists)."""
        out = {}
        for field in dataclasses.fields(self):
            if field.name == 'vibration':
                continue
            value = getattr(self, field.name)
            if field.name == 'planes':
                value = [dataclasses.asdict(plane) for plane in value]
            out[field.name] = _jsonable(value)
        out['frequency_hz'] = self.frequency_hz
        return out

    def to_json(self):
        """Return the ground truth as a JSON string (sorted keys, stable across runs)."""
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, data):
        """Rebuild from :meth:`to_dict` output (the exact model is replaced by the samples)."""
        names = {field.name for field in dataclasses.fields(cls)} - {'vibration'}
        # files written before harmonic phase offsets existed have none
        values = {name: data[name] for name in names if name in data}
        values['planes'] = tuple(PlaneTruth(p['name'], p['depth_m'], tuple(p['amplitude_px']))
                                 for p in data['planes'])
        for name in ('amplitude_m', 'phase_rad', 'harmonics', 'harmonic_phase_rad'):
            values[name] = tuple(values.get(name, ()))
        values['static_intervals_ns'] = tuple(tuple(i) for i in values['static_intervals_ns'])
        for name in ('sample_t_ns',):
            values[name] = np.asarray(values[name], dtype=np.int64)
        for name in ('sample_displacement_m', 'sample_velocity_m_s', 'sample_omega_rad_s'):
            values[name] = np.asarray(values[name], dtype=float)
        return cls(**values)

    @classmethod
    def from_json(cls, text):
        """Rebuild from :meth:`to_json` output."""
        return cls.from_dict(json.loads(text))


def _jsonable(value):
    """Convert numpy values and tuples to plain JSON types."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (tuple, list)):
        return [_jsonable(item) for item in value]
    if isinstance(value, dict):
        return {key: _jsonable(item) for key, item in value.items()}
    if isinstance(value, np.generic):
        return value.item()
    return value


def load_ground_truth(path):
    """Return the :class:`GroundTruth` of a simulated bag folder or of a ground-truth JSON file."""
    path = pathlib.Path(path)
    if path.is_dir():
        path = path / GROUND_TRUTH_FILE
    return GroundTruth.from_json(path.read_text())
