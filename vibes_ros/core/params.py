"""Every estimation parameter of the pipeline as frozen dataclasses, loaded from a ROS YAML file.

The file is a ROS 2 parameter file; the estimation values live under
``vibes_tracker: ros__parameters:`` with dotted groups flattened the ROS way
(``haste.patch_size: 31`` or nested mappings ``haste: {patch_size: 31}``; both are read).
Unknown keys are an error so a typo never silently falls back to a default.
"""

from collections.abc import Iterable
import dataclasses
import math
import pathlib

#: The node section of config/vibes.yaml that holds the estimation parameters.
SECTION = 'vibes_tracker'


class ParameterError(ValueError):
    """A parameter file or value that cannot be used."""


@dataclasses.dataclass(frozen=True)
class HasteParams:
    """HASTE (HasteDifferenceStar) tracker settings; defaults from the paper's code."""

    patch_size: int = 31              # template side in pixels (odd)
    window_size: int = 193            # events in each tracker's sliding window
    rotation_deg: float = 4.0         # the two rotation hypotheses are +-this angle
    template_update: float = 0.1      # template <- (1-u) template + u window on each move
    hysteresis: float = 0.05          # a hypothesis must beat the null by this fraction
    sample_interval_us: int = 500     # at most one centroid sample per tracker per interval

    def validate(self):
        """Raise ParameterError when a value is out of range."""
        _check(self.patch_size >= 7 and self.patch_size % 2 == 1, 'haste.patch_size', 'odd >= 7',
               self.patch_size)
        _check(self.window_size >= 16, 'haste.window_size', '>= 16', self.window_size)
        _check(0.0 <= self.template_update <= 1.0, 'haste.template_update', 'in [0, 1]',
               self.template_update)
        _check(0.0 <= self.hysteresis < 1.0, 'haste.hysteresis', 'in [0, 1)', self.hysteresis)
        _check(self.sample_interval_us >= 1, 'haste.sample_interval_us', '>= 1',
               self.sample_interval_us)


@dataclasses.dataclass(frozen=True)
class SeedingParams:
    """Automatic choice of tracker regions."""

    num_trackers: int = 8             # trackers kept alive at once (see vibes bench depth)
    seed_events: int = 200000         # events accumulated before choosing seeds, or
    seed_after_s: float = 0.05        # this much sensor time with a tenth of them (sparse scenes)
    min_separation: int = 48          # minimum distance between two seeds in pixels
    # seeds are spread over this grid: each textured cell gets one before any gets two
    grid_columns: int = 4
    grid_rows: int = 3
    border: int = 24                  # seeds keep this far from the sensor edge
    min_score: float = 1e-3           # texture score below which a region is not used
    min_relative_score: float = 0.02  # nor below this share of the best region's score
    lost_after_us: int = 200000       # a tracker without events this long is re-seeded
    # re-seed a tracker this far from its seed (0: never; scene motion moves trackers too)
    max_drift_px: float = 0.0
    # a track whose fit explains less of its motion than this on both axes is re-seeded
    min_quality: float = 0.3
    seeds: tuple = ()                 # explicit (x, y) seeds; empty = choose automatically

    def validate(self):
        """Raise ParameterError when a value is out of range."""
        _check(self.num_trackers >= 1, 'seeding.num_trackers', '>= 1', self.num_trackers)
        _check(self.seed_events >= 100, 'seeding.seed_events', '>= 100', self.seed_events)
        _check(self.seed_after_s > 0.0, 'seeding.seed_after_s', '> 0', self.seed_after_s)
        _check(self.min_separation >= 1, 'seeding.min_separation', '>= 1', self.min_separation)
        _check(self.grid_columns >= 1, 'seeding.grid_columns', '>= 1', self.grid_columns)
        _check(self.grid_rows >= 1, 'seeding.grid_rows', '>= 1', self.grid_rows)
        _check(0.0 <= self.min_relative_score < 1.0, 'seeding.min_relative_score', 'in [0, 1)',
               self.min_relative_score)
        _check(0.0 <= self.min_quality < 1.0, 'seeding.min_quality', 'in [0, 1)',
               self.min_quality)
        for seed in self.seeds:
            _check(len(seed) == 2, 'seeding.seeds', 'a list of [x, y] pairs', seed)


@dataclasses.dataclass(frozen=True)
class InitParams:
    """NUFFT initialisation and the periodic re-check that detects frequency jumps."""

    window_s: float = 0.25            # seconds of centroid samples used for one NUFFT
    min_samples: int = 100            # per tracker, before the NUFFT runs
    omega_min: float = 30.0           # rad/s, lower edge of the search band
    omega_max: float = 1000.0         # rad/s, upper edge of the fundamental's band (159 Hz)
    modes_per_bin: int = 4            # NUFFT oversampling of the 2 pi / T frequency grid
    peak_ratio: float = 8.0           # a line's power over the spectrum's running median
    search_harmonics: int = 4         # multiples of a candidate fundamental that are scored
    min_amplitude_px: float = 0.2     # below this the camera is considered still
    recheck_s: float = 0.5            # seconds between background frequency re-checks
    jump_rad_s: float = 3.0           # re-initialise when the re-check differs by more
    background: bool = True           # run the NUFFT in a worker thread (never blocks)
    eps: float = 1e-9                 # finufft tolerance
    refine_events: int = 20000        # events for the sharpness refinement of the plane (0: off)
    refine_window_s: float = 0.05     # the latest this many seconds of events are used
    refine_interval_s: float = 0.5    # seconds between refinements
    recovery_window_s: float = 0.1    # samples gathered after a lost vibration before a start
    # the event rate starts where trackers see no vibration and witnesses the filter's
    # frequency (false where lights flicker at about twice the motor's frequency)
    event_rate: bool = True
    # offline (a replay): sensor seconds from handing a worker its job to taking its result
    replay_delay_s: float = 0.0

    def validate(self):
        """Raise ParameterError when a value is out of range."""
        _check(0.0 < self.omega_min < self.omega_max, 'init.omega_min/omega_max',
               '0 < omega_min < omega_max', (self.omega_min, self.omega_max))
        _check(self.window_s > 0.0, 'init.window_s', '> 0', self.window_s)
        _check(self.min_samples >= 16, 'init.min_samples', '>= 16', self.min_samples)
        _check(self.modes_per_bin >= 1, 'init.modes_per_bin', '>= 1', self.modes_per_bin)
        _check(self.peak_ratio > 0.0, 'init.peak_ratio', '> 0', self.peak_ratio)
        _check(self.recheck_s > 0.0, 'init.recheck_s', '> 0', self.recheck_s)
        _check(self.jump_rad_s > 0.0, 'init.jump_rad_s', '> 0', self.jump_rad_s)
        _check(1 <= self.search_harmonics <= 16, 'init.search_harmonics', 'in [1, 16]',
               self.search_harmonics)
        _check(self.refine_events >= 0, 'init.refine_events', '>= 0', self.refine_events)
        _check(self.refine_window_s > 0.0, 'init.refine_window_s', '> 0', self.refine_window_s)
        _check(self.refine_interval_s > 0.0, 'init.refine_interval_s', '> 0',
               self.refine_interval_s)
        _check(self.window_s * self.omega_min >= 2.0 * math.pi, 'init.window_s',
               'long enough for one period at omega_min', self.window_s)
        _check(0.0 < self.recovery_window_s <= self.window_s, 'init.recovery_window_s',
               'in (0, init.window_s]', self.recovery_window_s)
        _check(self.replay_delay_s >= 0.0, 'init.replay_delay_s', '>= 0', self.replay_delay_s)


@dataclasses.dataclass(frozen=True)
class EkfParams:
    """Process/measurement noise and initial covariance of the shared-phase EKF.

    Q values are rates per second (scaled by dt in the predict step); R is in px^2.
    """

    p0_theta: float = 1e-2
    p0_omega: float = 1.0
    p0_ab: float = 1e-2
    p0_c: float = 1e-1
    q_theta: float = 1e-4
    q_omega: float = 1e-1
    q_ab: float = 1e-3
    q_c: float = 20.0                 # the rest position follows scene motion (~100 px/s)
    r: float = 0.1
    gate: float = 3.0                 # innovations beyond this many sigmas are rejected
    harmonics: int = 3                # K: orders of the motion model (1 = the paper's sine)
    r_plane: float = 1e-4             # px^2: the sharpness refinement's plane, per coefficient
    divergence_window_s: float = 0.02  # sensor time over which gated updates are counted
    divergence_rejected: float = 0.5  # share of gated updates that means the filter is lost

    def validate(self):
        """Raise ParameterError when a value is out of range."""
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            _check(value >= 0.0, f'ekf.{field.name}', '>= 0', value)
        _check(self.r > 0.0, 'ekf.r', '> 0', self.r)
        _check(1 <= self.harmonics <= 8, 'ekf.harmonics', 'in [1, 8]', self.harmonics)
        _check(self.divergence_window_s > 0.0, 'ekf.divergence_window_s', '> 0',
               self.divergence_window_s)
        _check(0.0 < self.divergence_rejected <= 1.0, 'ekf.divergence_rejected', 'in (0, 1]',
               self.divergence_rejected)


@dataclasses.dataclass(frozen=True)
class CompensationParams:
    """How the estimated displacement is removed from each event."""

    amplitude_mode: str = 'global'    # 'global' plane, 'nearest' tracker, 'interpolated' (IDW)
    grid_cell: int = 16               # pixels per amplitude-grid cell for the per-tracker modes
    undistort: bool = False           # apply the radtan lookup table before compensating
    checked: bool = True              # recordings: output compensated only where checked sharp
    fx: float = 1047.56
    fy: float = 1047.56
    cx: float = 641.74
    cy: float = 366.11
    distortion: tuple = (-0.4353, 0.1981, 0.00103, -0.00042, 0.0)

    def validate(self):
        """Raise ParameterError when a value is out of range."""
        _check(self.amplitude_mode in AMPLITUDE_MODES, 'compensation.amplitude_mode',
               f'one of {AMPLITUDE_MODES}', self.amplitude_mode)
        _check(self.grid_cell >= 1, 'compensation.grid_cell', '>= 1', self.grid_cell)
        for name in ('fx', 'fy'):
            _check(getattr(self, name) > 0.0, f'compensation.{name}', '> 0',
                   getattr(self, name))
        _check(len(self.distortion) == 5, 'compensation.distortion', '5 radtan coefficients',
               self.distortion)


@dataclasses.dataclass(frozen=True)
class DepthParams:
    """The dense relative-depth map (estimation/depth_map.py)."""

    enable: bool = True               # the tracker node publishes the map
    tile_px: int = 24                 # side of a map tile in pixels
    window_s: float = 0.1             # the latest this many seconds of events are used
    period_s: float = 1.0             # seconds of events between two maps

    def validate(self):
        """Raise ParameterError when a value is out of range."""
        _check(4 <= self.tile_px <= 256, 'depth.tile_px', 'in [4, 256]', self.tile_px)
        _check(self.window_s > 0.0, 'depth.window_s', '> 0', self.window_s)
        _check(self.period_s > 0.0, 'depth.period_s', '> 0', self.period_s)


#: Ways to choose the amplitude for an event.
AMPLITUDE_MODES = ('global', 'nearest', 'interpolated')


@dataclasses.dataclass(frozen=True)
class VibesParams:
    """All estimation parameters; sensor size is taken from the data unless given here."""

    width: int = 0
    height: int = 0
    haste: HasteParams = HasteParams()
    seeding: SeedingParams = SeedingParams()
    init: InitParams = InitParams()
    ekf: EkfParams = EkfParams()
    compensation: CompensationParams = CompensationParams()
    depth: DepthParams = DepthParams()

    def validate(self):
        """Raise ParameterError when any value is out of range; return self."""
        _check(self.width >= 0 and self.height >= 0, 'width/height', '>= 0',
               (self.width, self.height))
        for group in GROUPS:
            values = getattr(self, group)
            # NaN fails every comparison, so checks written as 'not below' let it through.
            for field in dataclasses.fields(values):
                name, value = f'{group}.{field.name}', getattr(values, field.name)
                _check(_finite(value), name, 'finite', value)
                if name in LIMITS:
                    low, high = LIMITS[name]
                    _check(low <= value <= high, name, f'in [{low}, {high}]', value)
            values.validate()
        return self

    def with_sensor(self, width, height):
        """Return a copy with the sensor size set."""
        return dataclasses.replace(self, width=int(width), height=int(height))


#: Parameter groups of VibesParams, in file order.
GROUPS = ('haste', 'seeding', 'init', 'ekf', 'compensation', 'depth')

#: Inclusive bounds of every numeric estimation parameter, wide around any useful value: they
#: keep a typo from allocating without limit (a window of 10^12 events) or breaking the maths.
#: The checks of each group narrow some of them (odd sizes, open intervals, combinations); the
#: tracker node declares them as its parameters' ranges.
LIMITS = {
    'haste.patch_size': (7, 255), 'haste.window_size': (16, 100_000),
    'haste.rotation_deg': (0.0, 45.0), 'haste.template_update': (0.0, 1.0),
    'haste.hysteresis': (0.0, 1.0), 'haste.sample_interval_us': (1, 10_000_000),
    'seeding.num_trackers': (1, 1024), 'seeding.seed_events': (100, 10**9),
    'seeding.seed_after_s': (0.0, 3600.0), 'seeding.min_separation': (1, 4096),
    'seeding.grid_columns': (1, 256), 'seeding.grid_rows': (1, 256), 'seeding.border': (0, 2048),
    'seeding.min_score': (0.0, 1e9), 'seeding.min_relative_score': (0.0, 1.0),
    'seeding.lost_after_us': (1, 3_600_000_000), 'seeding.max_drift_px': (0.0, 4096.0),
    'seeding.min_quality': (0.0, 1.0),
    'init.window_s': (0.0, 600.0), 'init.min_samples': (16, 10**7),
    'init.omega_min': (0.0, 1e5), 'init.omega_max': (0.0, 1e5), 'init.modes_per_bin': (1, 64),
    'init.peak_ratio': (0.0, 1e6), 'init.search_harmonics': (1, 16),
    'init.min_amplitude_px': (0.0, 1000.0), 'init.recheck_s': (0.0, 3600.0),
    'init.jump_rad_s': (0.0, 1e5), 'init.eps': (1e-15, 0.1), 'init.refine_events': (0, 10**8),
    'init.refine_window_s': (0.0, 60.0), 'init.refine_interval_s': (0.0, 3600.0),
    'init.replay_delay_s': (0.0, 60.0),
    'init.recovery_window_s': (0.0, 600.0),
    'ekf.p0_theta': (0.0, 1e12), 'ekf.p0_omega': (0.0, 1e12), 'ekf.p0_ab': (0.0, 1e12),
    'ekf.p0_c': (0.0, 1e12), 'ekf.q_theta': (0.0, 1e12), 'ekf.q_omega': (0.0, 1e12),
    'ekf.q_ab': (0.0, 1e12), 'ekf.q_c': (0.0, 1e12), 'ekf.r': (0.0, 1e12),
    'ekf.gate': (0.0, 1000.0), 'ekf.harmonics': (1, 8), 'ekf.r_plane': (0.0, 1e12),
    'ekf.divergence_window_s': (0.0, 60.0), 'ekf.divergence_rejected': (0.0, 1.0),
    'compensation.grid_cell': (1, 1024), 'compensation.fx': (0.0, 1e6),
    'compensation.fy': (0.0, 1e6), 'compensation.cx': (-1e5, 1e5),
    'compensation.cy': (-1e5, 1e5),
    'depth.tile_px': (4, 256), 'depth.window_s': (0.0, 60.0), 'depth.period_s': (0.0, 3600.0),
}


def _finite(value):
    """Return whether every number in ``value`` (a number, string or nested tuple) is finite."""
    if isinstance(value, tuple):
        return all(_finite(item) for item in value)
    return not isinstance(value, float) or math.isfinite(value)


def _check(condition, name, expected, value):
    if not condition:
        message = f'parameter {name} must be {expected}, got {value!r}'
        raise ParameterError(message)


def _flatten(mapping, prefix=''):
    flat = {}
    for key, value in mapping.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            flat.update(_flatten(value, f'{name}.'))
        else:
            flat[name] = value
    return flat


def _is_number(value):
    """Return whether ``value`` is an int or float (a bool is neither here)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _coerce(name, default, value):
    """Return ``value`` as the type of ``default``; raise ParameterError where it is not one.

    Nothing is converted that would change it: no strings to numbers, no 2.5 to 2, no 1 to true.
    """
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ParameterError(f'parameter {name} must be true or false, got {value!r}')
        return value
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ParameterError(f'parameter {name} must be a string, got {value!r}')
        return value
    if isinstance(default, tuple):
        # Lists from YAML, array.array from ROS array parameters.
        if isinstance(value, (str, bytes, dict)) or not isinstance(value, Iterable):
            raise ParameterError(f'parameter {name} must be a list, got {value!r}')
        items = tuple(tuple(item) if isinstance(item, (list, tuple)) else item for item in value)
        numbers = [number for item in items
                   for number in (item if isinstance(item, tuple) else (item,))]
        if not all(_is_number(number) for number in numbers):
            raise ParameterError(f'parameter {name} must be a list of numbers, got {value!r}')
        return items
    if not _is_number(value):
        raise ParameterError(f'parameter {name} must be a number, got {value!r}')
    if isinstance(default, int):
        if isinstance(value, float) and not value.is_integer():
            raise ParameterError(f'parameter {name} must be an integer, got {value!r}')
        return int(value)
    return float(value)


def params_from_dict(values):
    """Build VibesParams from a flat or nested mapping of parameter names to values."""
    flat = _flatten(values)
    groups = {group: {} for group in GROUPS}
    top = {}
    for name, value in flat.items():
        group, _, key = name.partition('.')
        if group in groups and key:
            groups[group][key] = value
        else:
            top[name] = value
    kwargs = {}
    for group in GROUPS:
        cls = type(getattr(VibesParams(), group))
        fields = {field.name: field for field in dataclasses.fields(cls)}
        unknown = sorted(set(groups[group]) - set(fields))
        if unknown:
            raise ParameterError(f'unknown parameters {[f"{group}.{k}" for k in unknown]}')
        kwargs[group] = cls(**{key: _coerce(f'{group}.{key}', fields[key].default, value)
                               for key, value in groups[group].items()})
    unknown = sorted(set(top) - {'width', 'height'})
    if unknown:
        raise ParameterError(f'unknown parameters {unknown} in section {SECTION}')
    kwargs.update({key: _coerce(key, 0, value) for key, value in top.items()})
    return VibesParams(**kwargs).validate()


def params_to_dict(params):
    """Return the flat ROS-style mapping (``group.name: value``) of ``params``."""
    flat = {'width': params.width, 'height': params.height}
    for group in GROUPS:
        for key, value in dataclasses.asdict(getattr(params, group)).items():
            flat[f'{group}.{key}'] = list(map(list, value)) if key == 'seeds' else (
                list(value) if isinstance(value, tuple) else value)
    return flat


def load_params(path=None, section=SECTION):
    """Load VibesParams from the ``section`` of a ROS parameter file (defaults when None)."""
    if path is None:
        return VibesParams().validate()
    import yaml
    path = pathlib.Path(path)
    if not path.is_file():
        raise ParameterError(f'parameter file {path} does not exist')
    try:
        with open(path, encoding='utf-8') as stream:
            document = yaml.safe_load(stream)
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as error:
        raise ParameterError(f'parameter file {path} cannot be read: {error}') from error
    document = {} if document is None else document
    _check_mapping(document, f'parameter file {path}')
    node = document.get(section) or document.get(f'/{section}')
    if node is None:
        return VibesParams().validate()
    _check_mapping(node, f'section {section} of {path}')
    values = node.get('ros__parameters') or {}
    _check_mapping(values, f'{section}: ros__parameters of {path}')
    return params_from_dict(values)


def _check_mapping(value, what):
    """Raise ParameterError unless ``value`` is a mapping."""
    if not isinstance(value, dict):
        raise ParameterError(f'{what} must be a mapping of names to values, got {value!r}')


def default_config_path():
    """Return config/vibes.yaml of the source tree or the installed package share."""
    source = pathlib.Path(__file__).resolve().parents[2] / 'config' / 'vibes.yaml'
    if source.is_file():
        return source
    try:
        from ament_index_python.packages import get_package_share_directory
        return pathlib.Path(get_package_share_directory('vibes_ros')) / 'config' / 'vibes.yaml'
    except (ImportError, LookupError):
        return None
