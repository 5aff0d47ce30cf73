"""The paper's evaluation metrics over EVENT_DTYPE arrays and a sensor size (ROS-free).

* :mod:`.accumulation`: per-pixel count frames over fixed windows (streamed or at once);
* :mod:`.frame_metrics`: Shannon entropy of binary frames, count variance, gradient magnitude;
* :mod:`.edges`: edge maps (blur, binarise, Zhang-Suen) and their components, contour length
  and junctions;
* :mod:`.reconstruction`: model-free intensity reconstruction (Scheerlinck et al.'s high-pass
  filter, standing in for E2VID);
* :mod:`.niqe`: NIQE with the MATLAB release's pristine model;
* :mod:`.evaluation`: all of them over one stream; :mod:`.figures`: the plots.
"""

from vibes_ros.core.metrics.accumulation import (EventsOutsideSensorError, WindowAccumulator,
                                                 accumulate_counts, count_frames)
from vibes_ros.core.metrics.edges import (EdgeStatistics, count_frame_edge_statistics,
                                          edge_map, edge_statistics, junction_count)
from vibes_ros.core.metrics.evaluation import (METRIC_NAMES, MetricsConfig, MetricSeries,
                                               StreamEvaluator, evaluate_events)
from vibes_ros.core.metrics.frame_metrics import (FrameStatistics, binary_entropy,
                                                  count_variance, frame_statistics,
                                                  mean_gradient_magnitude)
from vibes_ros.core.metrics.niqe import niqe
from vibes_ros.core.metrics.reconstruction import HighPassReconstructor, reconstruct

__all__ = [
    'EdgeStatistics', 'EventsOutsideSensorError', 'FrameStatistics', 'HighPassReconstructor',
    'METRIC_NAMES', 'MetricSeries', 'MetricsConfig', 'StreamEvaluator', 'WindowAccumulator',
    'accumulate_counts', 'binary_entropy', 'count_frame_edge_statistics', 'count_frames',
    'count_variance', 'edge_map', 'edge_statistics', 'evaluate_events', 'frame_statistics',
    'junction_count', 'mean_gradient_magnitude', 'niqe', 'reconstruct',
]
