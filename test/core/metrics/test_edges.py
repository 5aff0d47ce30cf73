"""Edge maps and their statistics: drawn skeletons, the junction oracle, blur and threshold."""

import numpy as np
import pytest
from naive import metrics as naive

from vibes_ros.core.metrics import (count_frame_edge_statistics, edge_map, edge_statistics,
                                    junction_count)


def drawn_skeleton():
    """Draw a T (7 + 4 pixels) and a separate two-pixel diagonal on a 12x12 map."""
    edges = np.zeros((12, 12), dtype=bool)
    edges[2, 1:8] = True       # bar of the T
    edges[3:7, 4] = True       # stem of the T
    edges[9, 9] = edges[10, 10] = True
    return edges


def test_components_contour_length_and_junctions_of_a_drawn_skeleton():
    stats = edge_statistics(drawn_skeleton())
    assert stats.components == 2  # the diagonal pair is one 8-connected component
    assert stats.contour_length == pytest.approx(13 / 2)
    # more than two neighbours: (2,3), (2,4), (2,5) touch the stem's top, and (3,4) has four
    assert stats.junctions == 4


def test_a_straight_line_has_no_junction_and_an_empty_map_no_edges():
    line = np.zeros((5, 9), dtype=bool)
    line[2, 1:8] = True
    assert edge_statistics(line) == (1, 7.0, 0)
    assert edge_statistics(np.zeros((5, 9), dtype=bool)) == (0, 0.0, 0)


@pytest.mark.parametrize('seed', range(4))
def test_junction_kernel_matches_the_oracle(seed):
    rng = np.random.default_rng(seed)
    edges = rng.random((40, 50)) < 0.3
    assert junction_count(edges) == naive.junction_count(edges)


def test_junctions_on_the_border_and_degenerate_maps():
    full = np.ones((3, 3), dtype=bool)
    assert junction_count(full) == naive.junction_count(full) == 9
    assert junction_count(np.ones((1, 1), dtype=bool)) == 0


def test_edge_map_thins_a_thick_bar_and_drops_isolated_events():
    counts = np.zeros((40, 60), dtype=np.int32)
    counts[18:21, 10:50] = 3       # a three-pixel-wide edge
    counts[5, 5] = counts[35, 55] = 1  # isolated noise events
    edges = edge_map(counts)
    assert edges.dtype == bool
    assert edges[:, 10:50].sum(axis=0).max() == 1  # one pixel wide after thinning
    assert not edges[:10, :10].any() and not edges[30:, 50:].any()
    stats = count_frame_edge_statistics(counts)
    assert stats.components == 1
    assert stats.contour_length >= 35


def test_a_line_of_single_events_survives_the_default_threshold():
    counts = np.zeros((30, 30), dtype=np.int32)
    counts[15, 5:25] = 1
    assert count_frame_edge_statistics(counts).components == 1
    assert count_frame_edge_statistics(counts, threshold=0.5).components == 0
