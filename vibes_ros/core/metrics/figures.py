"""PNG figures of an evaluation: frames and y-t slices, metrics over time, reconstructions.

Each function takes ``{label: ...}`` for the recordings compared side by side (for example
S-EV, V-EV and VibES), writes one PNG with matplotlib's Agg backend and returns its path.
"""

import pathlib

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402

#: Frames per shaded block in the metrics-over-time plot (the paper shades every 10 frames).
BLOCK_FRAMES = 10


def _save(figure, path):
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110, bbox_inches='tight')
    plt.close(figure)
    return path


def plot_frames_and_slices(samples, path):
    """Plot each recording's count frame above its y-t slice (the paper's Figure 1 a/b/c).

    ``samples`` maps a label to a :class:`~vibes_ros.core.metrics.evaluation.FigureSamples`.
    """
    labels = list(samples)
    figure, axes = plt.subplots(2, len(labels), figsize=(4.5 * len(labels), 6.5), squeeze=False)
    for column, label in enumerate(labels):
        sample = samples[label]
        top, bottom = axes[0, column], axes[1, column]
        if sample.counts is not None:
            top.imshow(sample.counts, cmap='gray_r', interpolation='nearest',
                       vmax=max(1, np.percentile(sample.counts, 99.5)))
        top.set_title(f'{label}: events per pixel')
        top.set_axis_off()
        y, t_ns, p = sample.slice_events()
        if t_ns.size:
            t_s = (t_ns - t_ns[0]) * 1e-9
            bottom.scatter(t_s[p > 0], y[p > 0], s=0.3, c='tab:red', label='ON', linewidths=0)
            bottom.scatter(t_s[p <= 0], y[p <= 0], s=0.3, c='tab:blue', label='OFF',
                           linewidths=0)
        bottom.set_title(f'y-t slice at x = {sample.slice_column}')
        bottom.set_xlabel('t [s]')
        bottom.set_ylabel('y [px]')
        bottom.invert_yaxis()
    return _save(figure, path)


def _block_ranges(values):
    """Return (centre indices, means, minima, maxima) of blocks of about BLOCK_FRAMES values."""
    blocks = np.array_split(np.arange(values.size), max(1, values.size // BLOCK_FRAMES))
    finite = [values[index][np.isfinite(values[index])] for index in blocks]
    kept = [(index, block) for index, block in zip(blocks, finite) if block.size]
    centres = np.array([index.mean() for index, _ in kept])
    return (centres, np.array([block.mean() for _, block in kept]),
            np.array([block.min() for _, block in kept]),
            np.array([block.max() for _, block in kept]))


def plot_metrics_over_time(series, path, metrics=('entropy', 'niqe')):
    """Plot ``metrics`` over time per recording, shading the min-max range of 10-frame blocks.

    ``series`` maps a label to a :class:`~vibes_ros.core.metrics.evaluation.MetricSeries`.
    """
    figure, axes = plt.subplots(len(metrics), 1, figsize=(9, 2.8 * len(metrics)), squeeze=False)
    for axis, metric in zip(axes[:, 0], metrics):
        for label, result in series.items():
            times, values = result.times_ns[metric], result.values[metric]
            if not times.size or not np.isfinite(values).any():
                continue
            t_s = (times - times[0]) * 1e-9
            centres, means, lows, highs = _block_ranges(values)
            centres_s = np.interp(centres, np.arange(t_s.size), t_s)
            line, = axis.plot(centres_s, means, label=label)
            axis.fill_between(centres_s, lows, highs, color=line.get_color(), alpha=0.25)
        axis.set_ylabel(metric)
        axis.grid(alpha=0.3)
        axis.legend(loc='upper right', fontsize='small')
    axes[-1, 0].set_xlabel('t [s]')
    return _save(figure, path)


def plot_reconstructions(samples, path):
    """Plot each recording's kept reconstructions in a row, one column per time."""
    labels = list(samples)
    columns = max([len(samples[label].reconstructions) for label in labels] + [1])
    figure, axes = plt.subplots(len(labels), columns, figsize=(4 * columns, 2.6 * len(labels)),
                                squeeze=False)
    for row, label in enumerate(labels):
        kept = samples[label].reconstructions
        t0 = kept[0][0] if kept else 0
        for column in range(columns):
            axis = axes[row, column]
            axis.set_axis_off()
            if column < len(kept):
                t_ns, grey = kept[column]
                axis.imshow(grey, cmap='gray', vmin=0, vmax=255, interpolation='nearest')
                axis.set_title(f'{label}, +{(t_ns - t0) * 1e-9:.2f} s', fontsize='small')
    return _save(figure, path)


def plot_depth_maps(maps, width, height, path):
    """Plot each relative-depth map over the sensor with its colour scale bar.

    ``maps`` maps a label to a :class:`~vibes_ros.core.estimation.depth_map.DepthMap`; tiles
    that are not confident stay blank (grey).
    """
    labels = list(maps)
    figure, axes = plt.subplots(1, len(labels), figsize=(5.5 * len(labels), 4.2), squeeze=False)
    colours = matplotlib.colormaps['viridis'].with_extremes(bad='0.85')
    for axis, label in zip(axes[0], labels):
        depth = maps[label]
        shown = depth.shown
        rows, cols = shown.shape
        finite = shown[np.isfinite(shown)]
        low, high = ((float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0))
        image = axis.imshow(np.ma.masked_invalid(shown), cmap=colours, interpolation='nearest',
                            extent=(0, cols * depth.tile, rows * depth.tile, 0),
                            vmin=low, vmax=max(high, low + 1e-3))
        axis.set_xlim(0, width)
        axis.set_ylim(height, 0)
        axis.set_title(f'{label}: {int(depth.confident.sum())} of {shown.size} tiles')
        axis.set_xlabel('x [px]')
        axis.set_ylabel('y [px]')
        bar = figure.colorbar(image, ax=axis, fraction=0.046, pad=0.04)
        bar.set_label('amplitude over the dominant plane (Z_plane / Z)')
    return _save(figure, path)
