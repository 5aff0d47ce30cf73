"""Procedural scenes: textured planes at given depths (fronto-parallel or tilted) and their motion.

Textures are linear intensities in (0, 1], generated here (no downloads) at ``texels_per_px``
texels per image pixel and blurred by the lens point-spread function, so bilinear sampling at
pixel spacing is smooth. The paper's three patterns are stood in for by a text-rich logo board,
a checkerboard and a high-contrast shape pattern; the application scenes are an object on a
circle in front of a static camera and two staggered planes at a depth ratio; for relative depth,
two planes side by side, three staggered planes and one plane tilted about the vertical axis.

A tilted plane's inverse depth is affine in the image (true of any plane seen by a pinhole
camera), so the image motion a camera translation causes is affine in the pixel and the plane
still renders through one affine pixel-to-texel map per sample.
"""

import dataclasses
import math

import numpy as np
from scipy import ndimage

from vibes_ros.core.simulation.motion import CircleMotion, StaticPose, robot_arm_motion
from vibes_ros.core.simulation.names import SCENE_MOTIONS, SCENE_NAMES

#: Default motion per scene (the paper's *Pattern* sequence is the fast one).
DEFAULT_SCENE_MOTION = {'logo': 'robot', 'checkerboard': 'robot', 'pattern': 'robot_fast',
                        'circle': 'static', 'stagger': 'static', 'side_by_side': 'static',
                        'three_planes': 'static', 'tilted': 'static'}
#: Depths of the three staggered planes over the far one's (near, middle, far).
THREE_PLANE_RATIOS = (0.5, 0.7, 1.0)
#: Inverse depth of the tilted plane at its left and right image edges over its centre's.
TILT_INVERSE_DEPTH = (1.25, 0.75)
#: Depth of the pattern board and of the wall behind it (m).
BOARD_DEPTH_M, WALL_DEPTH_M = 0.4, 2.0
#: Far plane of the staggered scene (paper's synthetic table, 64.1 cm).
STAGGER_FAR_DEPTH_M = 0.641
#: Depth of the monitor in the circle scene (m).
MONITOR_DEPTH_M = 0.5
#: Dark and bright print intensities (linear).
DARK, BRIGHT = 0.08, 0.9


class SceneError(ValueError):
    """Unknown scene or scene parameters out of range."""


@dataclasses.dataclass(frozen=True, eq=False)
class Plane:
    """A textured plane; its texture centre sits at ``anchor_px`` (ideal px), at ``depth_m``.

    ``motion.pose(t)`` gives its in-plane translation (px) and rotation (rad) about the anchor.
    ``tilt_per_px`` (r_x, r_y): the plane's inverse depth at ideal pixel p over the anchor's is
    1 + r . (p - anchor) (0, 0: fronto-parallel).
    """

    name: str
    texture: np.ndarray
    depth_m: float
    anchor_px: tuple
    texels_per_px: float = 2.0
    motion: object = StaticPose()
    tilt_per_px: tuple = (0.0, 0.0)

    def inverse_depth_scale(self, x, y):
        """Return the inverse depth at ideal pixels (x, y) over the anchor's."""
        return (1.0 + self.tilt_per_px[0] * (np.asarray(x, float) - self.anchor_px[0])
                + self.tilt_per_px[1] * (np.asarray(y, float) - self.anchor_px[1]))

    def transforms(self, t_s, shift_px):
        """Return (N, 6) maps from ideal pixel to texel coordinates at times ``t_s``.

        ``shift_px`` (N, 2) is the image motion of the plane's anchor caused by the camera;
        at pixel p it is shift (1 + r . (p - anchor)).
        q = c_tex + s R(-rot) ((I - shift r^T) (p - anchor) - translation - shift).
        """
        pose = self.motion.pose(t_s)
        cos_r, sin_r = np.cos(pose[:, 2]), np.sin(pose[:, 2])
        scale = self.texels_per_px
        centre_u = (self.texture.shape[1] - 1) / 2
        centre_v = (self.texture.shape[0] - 1) / 2
        rotation = np.empty((pose.shape[0], 2, 2))
        rotation[:, 0, 0] = scale * cos_r
        rotation[:, 0, 1] = scale * sin_r
        rotation[:, 1, 0] = -scale * sin_r
        rotation[:, 1, 1] = scale * cos_r
        # I - shift r^T: the camera moves nearer parts of a tilted plane further
        stretch = np.eye(2)[None] - shift_px[:, :, None] * np.asarray(self.tilt_per_px)[None, None]
        linear = rotation @ stretch
        anchor = np.asarray(self.anchor_px, float)
        moved = pose[:, :2] + shift_px
        out = np.empty((pose.shape[0], 6))
        out[:, [0, 1]] = linear[:, 0]
        out[:, [3, 4]] = linear[:, 1]
        out[:, 2] = (centre_u - linear[:, 0] @ anchor
                     - (rotation[:, 0] * moved).sum(axis=1))
        out[:, 5] = (centre_v - linear[:, 1] @ anchor
                     - (rotation[:, 1] * moved).sum(axis=1))
        return out


@dataclasses.dataclass(frozen=True, eq=False)
class Scene:
    """Planes ordered near to far, a background intensity, and optional global brightness ramp.

    ``reference_plane`` is the plane whose depth the amplitude override refers to;
    ``brightness_log_rate`` adds that many log-intensity units per second to every pixel.
    """

    name: str
    planes: tuple
    background: float = 0.2
    brightness_log_rate: float = 0.0
    reference_plane: int = 0
    scene_frequency_hz: float = None
    depth_ratio: float = None

    def __post_init__(self):
        """Check plane order and the reference index."""
        depths = [plane.depth_m for plane in self.planes]
        if not self.planes or any(d <= 0 for d in depths) or depths != sorted(depths):
            message = f'scene {self.name!r} needs planes ordered near to far, depths {depths}'
            raise SceneError(message)
        if not 0 <= self.reference_plane < len(self.planes):
            message = f'reference_plane {self.reference_plane} out of range'
            raise SceneError(message)
        if not self.background > 0:
            message = f'background intensity must be positive, got {self.background}'
            raise SceneError(message)

    def static_intervals(self, seconds):
        """Return the intervals (s) in which no plane moves (camera vibration aside)."""
        intervals = [(0.0, float(seconds))]
        for plane in self.planes:
            intervals = _intersect(intervals, plane.motion.static_intervals(seconds))
        return intervals


def _intersect(first, second):
    """Return the intersection of two lists of (start, stop) intervals."""
    out = []
    for a0, a1 in first:
        for b0, b1 in second:
            start, stop = max(a0, b0), min(a1, b1)
            if stop > start:
                out.append((start, stop))
    return out


# Textures ---------------------------------------------------------------------------------------

def _finish(texture, texels_per_px, psf_px):
    """Blur by the lens PSF (sigma in image pixels) and clip to positive intensities."""
    blurred = ndimage.gaussian_filter(texture.astype(np.float64), psf_px * texels_per_px)
    return np.clip(blurred, 0.02, 1.0).astype(np.float32)


def _texture_shape(width_px, height_px, texels_per_px):
    """Return (rows, columns) of a texture covering width_px x height_px image pixels."""
    return (max(2, int(round(height_px * texels_per_px))),
            max(2, int(round(width_px * texels_per_px))))


def checkerboard_texture(width_px, height_px, square_px, texels_per_px=2.0, psf_px=0.6):
    """Return a checkerboard of ``square_px`` squares (dark/bright print)."""
    rows, cols = _texture_shape(width_px, height_px, texels_per_px)
    v, u = np.mgrid[0:rows, 0:cols] / (square_px * texels_per_px)
    parity = (np.floor(u).astype(np.int64) + np.floor(v).astype(np.int64)) % 2
    return _finish(np.where(parity == 0, BRIGHT, DARK), texels_per_px, psf_px)


def pattern_texture(width_px, height_px, rng, texels_per_px=2.0, psf_px=0.6):
    """Return a high-contrast pattern of random discs, triangles and bars on white."""
    from skimage import draw

    rows, cols = _texture_shape(width_px, height_px, texels_per_px)
    canvas = np.full((rows, cols), BRIGHT)
    size = min(rows, cols)
    for _ in range(int(24 * cols / rows)):
        kind = rng.integers(3)
        centre = rng.uniform((0, 0), (rows, cols))
        radius = rng.uniform(0.03, 0.09) * size
        if kind == 0:
            rr, cc = draw.disk(centre, radius, shape=canvas.shape)
        else:
            corners = 3 if kind == 1 else 4
            angles = rng.uniform(0, 2 * math.pi) + np.arange(corners) * 2 * math.pi / corners
            stretch = 1.0 if kind == 1 else rng.uniform(0.2, 0.4)
            r = centre[0] + radius * np.sin(angles) * (stretch if kind == 2 else 1.0)
            c = centre[1] + radius * np.cos(angles)
            rr, cc = draw.polygon(r, c, shape=canvas.shape)
        if rr.size:     # a shape may miss a narrow canvas
            canvas[rr, cc] = DARK if canvas[rr, cc].mean() > (DARK + BRIGHT) / 2 else BRIGHT
    return _finish(canvas, texels_per_px, psf_px)


def logo_texture(width_px, height_px, rng, texels_per_px=2.0, psf_px=0.6):
    """Return a text-rich logo board: a big word mark, an emblem and lines of small print."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Wedge

    rows, cols = _texture_shape(width_px, height_px, texels_per_px)
    dpi = 100
    figure = Figure(figsize=(cols / dpi, rows / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(figure)
    axes = figure.add_axes([0, 0, 1, 1])
    axes.set_axis_off()
    axes.set_xlim(0, cols)
    axes.set_ylim(rows, 0)
    figure.patch.set_facecolor('white')
    points_per_texel = 72 / dpi
    axes.add_patch(Circle((0.16 * cols, 0.3 * rows), 0.16 * rows, color='black'))
    axes.add_patch(Wedge((0.16 * cols, 0.3 * rows), 0.11 * rows, 20, 200, color='white'))
    axes.text(0.3 * cols, 0.3 * rows, 'VIBES', fontsize=0.2 * cols * points_per_texel,
              weight='bold', va='center', ha='left')
    words = ('event', 'camera', 'vibration', 'motor', 'static', 'scene', 'edge', 'frequency',
             'amplitude', 'phase', 'depth', 'robot', 'pixel', 'noise', 'filter', 'tracker')
    line_height = 0.055 * rows
    for line in range(int(0.45 * rows / line_height)):
        text = ' '.join(rng.choice(words, size=12))
        axes.text(0.05 * cols, 0.55 * rows + line * line_height, text,
                  fontsize=0.6 * line_height * points_per_texel, va='top', ha='left')
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())[:rows, :cols, :3].mean(axis=2) / 255.0
    return _finish(DARK + (BRIGHT - DARK) * rgba, texels_per_px, psf_px)


def wall_texture(width_px, height_px, rng, texels_per_px=2.0, psf_px=0.6):
    """Return a low-contrast wall of large panels (the room behind the board)."""
    rows, cols = _texture_shape(width_px, height_px, texels_per_px)
    panel = max(2, int(0.2 * min(rows, cols)))
    shades = rng.uniform(0.25, 0.35, size=(rows // panel + 1, cols // panel + 1))
    wall = np.kron(shades, np.ones((panel, panel)))[:rows, :cols]
    return _finish(wall, texels_per_px, 2 * psf_px)


def triangle_texture(size_px, texels_per_px=2.0, psf_px=0.6):
    """Return a dark triangle on a bright square (the monitor stimulus)."""
    from skimage import draw

    rows, cols = _texture_shape(2 * size_px, 2 * size_px, texels_per_px)
    canvas = np.full((rows, cols), BRIGHT)
    angles = -math.pi / 2 + np.arange(3) * 2 * math.pi / 3
    radius = size_px * texels_per_px / 2
    rr, cc = draw.polygon(rows / 2 + radius * np.sin(angles), cols / 2 + radius * np.cos(angles),
                          shape=canvas.shape)
    canvas[rr, cc] = DARK
    return _finish(canvas, texels_per_px, psf_px)


def noise_image(rows, cols, rng, feature_px):
    """Return a grey picture in [0, 1] of smoothed random noise with blobs of ``feature_px``."""
    field = ndimage.gaussian_filter(rng.standard_normal((rows, cols)), feature_px)
    field = (field - field.mean()) / max(field.std(), 1e-12)
    return 1.0 / (1.0 + np.exp(-2.0 * field))


#: Prefix of an image source that names one of scikit-image's bundled photographs.
SKIMAGE_PREFIX = 'skimage:'


def load_image(source):
    """Return a photograph as a float (rows, cols) grey image in [0, 1].

    ``source``: a path to any image file scikit-image reads (grey, RGB or RGBA; transparent
    parts lie on white), or ``skimage:NAME`` for a photograph bundled with scikit-image.
    """
    from skimage import color, data, io, util

    source = str(source)
    if source.startswith(SKIMAGE_PREFIX):
        name = source[len(SKIMAGE_PREFIX):]
        loader = getattr(data, name, None)
        if loader is None or not callable(loader):
            message = f'scikit-image ships no image named {name!r}'
            raise SceneError(message)
        image = loader()
    else:
        try:
            image = io.imread(source)
        except (OSError, ValueError) as error:
            message = f'cannot read the image {source}: {error}'
            raise SceneError(message) from error
    image = util.img_as_float(np.asarray(image))
    if image.ndim == 3 and image.shape[2] == 4:
        image = color.rgba2rgb(image)
    if image.ndim == 3 and image.shape[2] == 3:
        image = color.rgb2gray(image)
    if image.ndim != 2 or min(image.shape) < 8:
        message = f'the image {source} must be a grey or colour picture, got shape {image.shape}'
        raise SceneError(message)
    return image


def image_texture(image, width_px, height_px, texels_per_px=2.0, psf_px=0.6):
    """Return ``image`` (grey, [0, 1]) scaled to cover width_px x height_px and centre-cropped.

    The picture's display values are turned into linear intensity (gamma 2.2) between the
    print's dark and bright levels.
    """
    from skimage.transform import resize

    rows, cols = _texture_shape(width_px, height_px, texels_per_px)
    zoom = max(rows / image.shape[0], cols / image.shape[1])
    scaled = resize(image, (max(rows, int(math.ceil(image.shape[0] * zoom))),
                            max(cols, int(math.ceil(image.shape[1] * zoom)))),
                    anti_aliasing=zoom < 1.0)
    top, left = (scaled.shape[0] - rows) // 2, (scaled.shape[1] - cols) // 2
    linear = np.clip(scaled[top:top + rows, left:left + cols], 0.0, 1.0) ** 2.2
    return _finish(DARK + (BRIGHT - DARK) * linear, texels_per_px, psf_px)


# Scenes -----------------------------------------------------------------------------------------

def _scene_motion(kind, seconds, rng, width):
    """Return the pose object for a named scene motion."""
    if kind == 'static':
        return StaticPose()
    if kind in ('robot', 'robot_fast'):
        return robot_arm_motion(seconds, rng, fast=kind == 'robot_fast', travel_px=0.05 * width)
    message = f'unknown scene motion {kind!r}; choose one of {", ".join(SCENE_MOTIONS)}'
    raise SceneError(message)


def image_scene(image, camera, rng, seconds, *, scene_motion='static', texels_per_px=2.0,
                name='image', depth_m=BOARD_DEPTH_M):
    """Return a :class:`Scene` of one plane showing ``image`` over the whole view.

    ``image``: a grey picture in [0, 1] (see :func:`load_image`), scaled to cover the view plus
    a margin of a quarter width on every side, so the plane fills the view while it vibrates
    and moves (``scene_motion`` as for the named scenes).
    """
    margin = 0.25 * camera.width
    cover_w, cover_h = camera.width + 2 * margin, camera.height + 2 * margin
    texture = image_texture(image, cover_w, cover_h, texels_per_px)
    plane = Plane(name, texture, depth_m, (camera.cx, camera.cy), texels_per_px,
                  _scene_motion(scene_motion, seconds, rng, camera.width))
    return Scene(name, (plane,), background=0.3)


def build_scene(name, camera, rng, seconds, *, scene_motion=None, scene_frequency_hz=10.0,
                circle_radius_px=None, depth_ratio=0.5, texels_per_px=2.0):
    """Return the named :class:`Scene` for ``camera`` (a CameraModel), drawn from ``rng``.

    ``scene_motion`` overrides the scene's default motion (see :data:`DEFAULT_SCENE_MOTION`);
    ``scene_frequency_hz`` and ``circle_radius_px`` set the circle scene's object motion;
    ``depth_ratio`` is Z_near / Z_far of the staggered and side-by-side scenes.
    """
    if name not in SCENE_NAMES:
        message = f'unknown scene {name!r}; choose one of {", ".join(SCENE_NAMES)}'
        raise SceneError(message)
    width, height = camera.width, camera.height
    centre = (camera.cx, camera.cy)
    kind = scene_motion or DEFAULT_SCENE_MOTION[name]
    margin = 0.25 * width
    scale = texels_per_px
    wall = Plane('wall', wall_texture(width + 2 * margin, height + 2 * margin, rng, scale),
                 WALL_DEPTH_M, centre, scale)
    if name in ('logo', 'checkerboard', 'pattern'):
        board_w, board_h = 0.75 * width, 0.75 * height
        if name == 'logo':
            texture = logo_texture(board_w, board_h, rng, scale)
        elif name == 'checkerboard':
            texture = checkerboard_texture(board_w, board_h, height / 9, scale)
        else:
            texture = pattern_texture(board_w, board_h, rng, scale)
        board = Plane(name, texture, BOARD_DEPTH_M, centre, scale,
                      _scene_motion(kind, seconds, rng, width))
        return Scene(name, (board, wall), background=0.3)
    if name == 'circle':
        if not scene_frequency_hz > 0:
            message = f'scene_frequency_hz must be positive, got {scene_frequency_hz}'
            raise SceneError(message)
        radius = circle_radius_px if circle_radius_px is not None else 0.015 * height
        triangle = Plane('triangle', triangle_texture(height / 6, scale), MONITOR_DEPTH_M,
                         centre, scale, CircleMotion(radius, scene_frequency_hz))
        monitor = Plane('monitor', np.full(_texture_shape(width + 2 * margin, height + 2 * margin,
                                                          scale), BRIGHT, np.float32),
                        MONITOR_DEPTH_M, centre, scale, _scene_motion(kind, seconds, rng, width))
        return Scene(name, (triangle, monitor), background=0.3, reference_plane=1,
                     scene_frequency_hz=float(scene_frequency_hz))
    if name == 'tilted':
        # texture beyond the view, so the vibrating plane always fills it
        texture = pattern_texture(width + 2 * margin, height + 2 * margin, rng, scale)
        left, right = TILT_INVERSE_DEPTH
        tilt = ((right - left) / width, 0.0)
        plane = Plane('tilted', texture, BOARD_DEPTH_M, centre, scale,
                      _scene_motion(kind, seconds, rng, width), tilt)
        return Scene(name, (plane,), background=0.3)
    if name == 'three_planes':
        return _three_planes(camera, rng, seconds, kind, scale)
    if not 0 < depth_ratio <= 1:
        message = f'depth_ratio must be in (0, 1], got {depth_ratio}'
        raise SceneError(message)
    if name == 'side_by_side':
        # the left half of the view near, the right half (and what lies behind) far
        near = Plane('near', pattern_texture(0.5 * width + margin, height + 2 * margin, rng,
                                             scale),
                     depth_ratio * STAGGER_FAR_DEPTH_M, (0.25 * width - 0.5 * margin, centre[1]),
                     scale, _scene_motion(kind, seconds, rng, width))
        far = Plane('far', pattern_texture(width + 2 * margin, height + 2 * margin, rng, scale),
                    STAGGER_FAR_DEPTH_M, centre, scale, _scene_motion(kind, seconds, rng, width))
        return Scene(name, (near, far), background=0.3, depth_ratio=float(depth_ratio))
    near_w, near_h = 0.42 * width, 0.7 * height
    near_anchor = (0.27 * width, centre[1])
    near = Plane('near', checkerboard_texture(near_w, near_h, height / 12, scale),
                 depth_ratio * STAGGER_FAR_DEPTH_M, near_anchor, scale,
                 _scene_motion(kind, seconds, rng, width))
    far = Plane('far', pattern_texture(width + 2 * margin, height + 2 * margin, rng, scale),
                STAGGER_FAR_DEPTH_M, centre, scale, _scene_motion(kind, seconds, rng, width))
    return Scene(name, (near, far), background=0.3, reference_plane=1,
                 depth_ratio=float(depth_ratio))


def _three_planes(camera, rng, seconds, kind, scale):
    """Return three staggered planes: near on the left, middle in the centre, far behind."""
    width, height = camera.width, camera.height
    margin = 0.25 * width
    planes = []
    for index, ratio in enumerate(THREE_PLANE_RATIOS[:2]):
        # each nearer plane covers a third of the view, the far plane shows in the last third;
        # its texture is cut from one as large as the far plane's, so it is as dense
        left = -margin if index == 0 else width / 3
        right = (index + 1) * width / 3
        whole = pattern_texture(width + 2 * margin, height + 2 * margin, rng, scale)
        texture = whole[:, :int(round((right - left) * scale))]
        planes.append(Plane(('near', 'middle')[index], texture,
                            ratio * STAGGER_FAR_DEPTH_M, ((left + right) / 2, camera.cy), scale,
                            _scene_motion(kind, seconds, rng, width)))
    planes.append(Plane('far', pattern_texture(width + 2 * margin, height + 2 * margin, rng,
                                               scale),
                        THREE_PLANE_RATIOS[2] * STAGGER_FAR_DEPTH_M, (camera.cx, camera.cy),
                        scale, _scene_motion(kind, seconds, rng, width)))
    return Scene('three_planes', tuple(planes), background=0.3)
