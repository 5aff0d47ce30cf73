"""Edge continuity and fragmentation of accumulated event frames (the paper's edge metrics).

An edge map is made from a per-pixel count frame (33 ms in the paper): Gaussian blur, binarise,
Zhang-Suen thinning (``skimage.morphology.skeletonize(method='zhang')``). On the thinned map:

* number of 8-connected components (``skimage.measure.label(connectivity=2)``): fewer means
  less fragmented edges;
* average contour length: pixels per component (edges are one pixel wide), 0 without edges;
* junction count: edge pixels with more than two edge pixels among their 8 neighbours (the
  supplement's definition; its parenthesis "at least 2" would make every inner pixel of a
  line a junction, which its junction counts, well below its edge pixel counts, rule out).

The paper gives neither blur width nor threshold. The defaults here, sigma 1 px and 0.25
events per pixel after blurring, keep a line of single events (its blurred peak is
``1 / sqrt(2 pi) = 0.40``) and drop an isolated event (``1 / (2 pi) = 0.16``).
"""

from typing import NamedTuple

import numpy as np
from scipy import ndimage
from skimage.measure import label
from skimage.morphology import skeletonize

from vibes_ros.core.numba_config import kernel

#: Default Gaussian blur of the count frame, in pixels.
EDGE_BLUR_SIGMA = 1.0

#: Default binarisation threshold on the blurred count frame, in events per pixel.
EDGE_THRESHOLD = 0.25

#: A junction has more than this many edge pixels among its 8 neighbours.
JUNCTION_NEIGHBOURS = 2


class EdgeStatistics(NamedTuple):
    """Components, average contour length (pixels) and junctions of one edge map."""

    components: int
    contour_length: float
    junctions: int


def edge_map(counts, blur_sigma=EDGE_BLUR_SIGMA, threshold=EDGE_THRESHOLD):
    """Return the thinned boolean edge map of a 2-D count frame."""
    counts = np.asarray(counts, dtype=np.float64)
    if counts.ndim != 2:
        raise ValueError(f'a count frame must be 2-D, got shape {counts.shape}')
    blurred = ndimage.gaussian_filter(counts, blur_sigma) if blur_sigma > 0 else counts
    return skeletonize(blurred > threshold, method='zhang')


@kernel
def _junction_count_kernel(edges, min_neighbours):
    height, width = edges.shape
    junctions = 0
    for row in range(height):
        for column in range(width):
            if not edges[row, column]:
                continue
            neighbours = 0
            for d_row in range(-1, 2):
                for d_column in range(-1, 2):
                    r, c = row + d_row, column + d_column
                    if (d_row or d_column) and 0 <= r < height and 0 <= c < width:
                        neighbours += edges[r, c]
            junctions += neighbours > min_neighbours
    return junctions


def junction_count(edges):
    """Return the number of edge pixels with more than two edge pixels among 8 neighbours."""
    edges = np.ascontiguousarray(edges, dtype=np.bool_)
    if edges.ndim != 2:
        raise ValueError(f'an edge map must be 2-D, got shape {edges.shape}')
    return int(_junction_count_kernel(edges, JUNCTION_NEIGHBOURS))


def edge_statistics(edges):
    """Return the :class:`EdgeStatistics` of a thinned boolean edge map."""
    edges = np.asarray(edges, dtype=np.bool_)
    components = int(label(edges, connectivity=2).max()) if edges.any() else 0
    contour_length = float(edges.sum()) / components if components else 0.0
    return EdgeStatistics(components, contour_length, junction_count(edges))


def count_frame_edge_statistics(counts, blur_sigma=EDGE_BLUR_SIGMA, threshold=EDGE_THRESHOLD):
    """Return the :class:`EdgeStatistics` of the edge map of a count frame."""
    return edge_statistics(edge_map(counts, blur_sigma, threshold))
