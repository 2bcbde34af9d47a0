"""The sweep's figures: ``drake-coop sweep --plot DIR`` draws recorded metrics against the axes.

:func:`plot_sweep` reads a sweep folder's ``runs.csv`` and writes ``sweep_<metric>.png`` per
metric, listed in its manifest; :func:`sweep_figure` draws one metric as lines or a heat map,
marking the runs that failed or were refused.
"""

import json
from pathlib import Path

import numpy as np

from drake_coop.errors import ConfigError
from drake_coop.studies.sweep.folder import SweepFolder
from drake_coop.studies.sweep.spec import short
from drake_coop.studies.sweep.table import COLUMNS, RUNS_CSV, STATUSES, cell

#: What ``--plot`` draws by default.
DEFAULT_PLOT_METRICS = ("contact.contact_force_N", "contact.object_position_error_m",
                        "internal_force_error_N", "closed_loop_spectral_radius")


def plot_sweep(out_dir: Path | str, metrics: list[str] | None = None,
               layout: str = "auto") -> list[Path]:
    """Write ``DIR/sweep_<metric>.png`` for each metric (default :data:`DEFAULT_PLOT_METRICS`),
    listed in the sweep folder's manifest; returns their paths. See :func:`sweep_figure`."""
    import pandas

    metrics = list(DEFAULT_PLOT_METRICS if metrics is None else metrics)
    with SweepFolder.open(out_dir, None) as folder:
        if not (folder.path / RUNS_CSV).is_file():
            raise ConfigError(f"--plot {out_dir}: has no {RUNS_CSV}")
        frame = pandas.read_csv(folder.path / RUNS_CSV)
        numeric = {column: _numbers(frame[column]) for column in frame.columns
                   if column in COLUMNS and column not in ("status", "missed", "error")}
        numeric = {column: values for column, values in numeric.items() if values is not None}
        unknown = [metric for metric in metrics if metric not in numeric]
        if unknown or not metrics:
            what = ("no metric named" if not metrics else
                    f"{unknown[0]} is not a column of numbers of" if unknown[0] in COLUMNS
                    else f"{unknown[0]} is not a column of")
            raise ConfigError(f"--metrics {','.join(metrics)}: {what} {RUNS_CSV}; one of "
                              f"{', '.join(numeric)}")
        for metric in metrics:
            frame[metric] = numeric[metric]
        paths = []
        for metric in metrics:
            figure = sweep_figure(frame, folder.record["axes"], metric, layout)
            paths.append(folder.write_file(
                f"sweep_{metric}.png",
                lambda path, figure=figure: figure.savefig(path, dpi=110, format="png")))
        return paths


def _numbers(column):
    """A runs.csv column as floats (booleans as 0 and 1, empty cells NaN), None if it holds
    anything else (text)."""
    import pandas

    values = column.map(lambda value: float(value) if isinstance(value, bool) else value)
    try:
        return pandas.to_numeric(values, errors="raise").astype(float)
    except (ValueError, TypeError):
        return None


def sweep_figure(frame, axes: list[dict], metric: str, layout: str = "auto"):
    """One metric of a sweep's runs (a ``pandas.DataFrame`` of runs.csv) against its axes
    (``[{"key", "values"}]`` as the manifest records them), as a matplotlib ``Figure``.

    ``layout`` "lines": the metric against the first axis, one line per value of the second (if
    any); "heatmap": over the first two axes; "auto": lines unless the second axis has more than
    six values. Further axes are folded into the median. Runs that met their commands are
    filled markers, those that missed hollow; failed runs and refused ones (an unstable sampled
    loop, an infeasible task) have no figures and are marked by x (failed) and + (refused) at
    the bottom of a line plot, hatched cells in a heat map.
    """
    from matplotlib.figure import Figure

    if layout not in ("auto", "lines", "heatmap"):
        raise ConfigError(f"--layout {layout}: must be auto, lines or heatmap")
    if layout == "auto":
        layout = "heatmap" if len(axes) >= 2 and len(axes[1]["values"]) > 6 else "lines"
    if layout == "heatmap" and len(axes) < 2:
        raise ConfigError("--layout heatmap: needs a sweep of two axes or more")
    figure = Figure(figsize=(7.5, 5.0))
    ax = figure.subplots()
    others = [axis["key"] for axis in axes[2:]]
    if layout == "heatmap":
        _heatmap(figure, ax, frame, axes[0], axes[1], metric)
        title = f"{metric}\nover {axes[0]['key']} and {axes[1]['key']}"
    else:
        _lines(ax, frame, axes[0], axes[1] if len(axes) > 1 else None, metric)
        title = f"{metric}\nagainst {axes[0]['key']}" + (
            f", one line per {axes[1]['key']}" if len(axes) > 1 else "")
    if others:
        title += f" (median over {', '.join(others)})"
    ax.set_title(title, fontsize=10)
    figure.tight_layout()
    return figure


def _axis_positions(frame, axis: dict) -> tuple[np.ndarray, list[float], list[str], bool]:
    """Each row's position along ``axis``, the positions and labels of the axis's distinct
    values, and whether it is numeric (a numeric axis is placed by value, any other by the index
    of the value, in the order the sweep gave them)."""
    values = [json.loads(text) for text in
              dict.fromkeys(json.dumps(value) for value in axis["values"])]
    labels = [short(value) for value in values]
    column = frame[axis["key"]]
    if _is_numeric(axis):
        return column.astype(float).to_numpy(), [float(value) for value in values], labels, True
    index = {str(cell(value)): k for k, value in enumerate(values)}
    rows = np.array([index.get(str(cell), np.nan) for cell in column], dtype=float)
    return rows, [float(k) for k in range(len(values))], labels, False


def _is_numeric(axis: dict) -> bool:
    return all(isinstance(value, (int, float)) and not isinstance(value, bool)
               for value in axis["values"])


def _kinds(frame) -> dict[str, np.ndarray]:
    status = frame["status"].astype(str).to_numpy()
    return {kind: status == kind for kind in STATUSES}


def _metric(frame, metric: str) -> np.ndarray:
    return np.asarray(frame[metric].astype(float).to_numpy(), dtype=float)


def _log_scale(values: np.ndarray, metric: str) -> bool:
    """Whether ``values`` (positive, over two decades or more) are better seen on a log scale;
    never a spectral radius (read against 1)."""
    shown = values[np.isfinite(values)]
    return bool(len(shown) and np.all(shown > 0) and shown.max() / shown.min() >= 100
                and not metric.startswith("closed_loop_spectral_radius"))


def _lines(ax, frame, x_axis: dict, group_axis: dict | None, metric: str) -> None:
    from matplotlib.lines import Line2D

    x, x_points, x_labels, numeric = _axis_positions(frame, x_axis)
    y = _metric(frame, metric)
    kinds = _kinds(frame)
    radius = metric.startswith("closed_loop_spectral_radius")
    if group_axis is not None:
        group, points, labels, _ = _axis_positions(frame, group_axis)
        groups = [(f"{group_axis['key']} = {label}", group == point)
                  for point, label in zip(points, labels, strict=True)]
    else:
        groups = [(None, np.ones(len(frame), dtype=bool))]
    bottom = ax.get_xaxis_transform()  # x in data, y in axes coordinates
    for k, (label, members) in enumerate(groups):
        color = f"C{k % 10}"
        ran = members & (kinds["met"] | kinds["missed"]) & np.isfinite(y)
        xs = np.unique(x[ran])
        ax.plot(xs, [np.median(y[ran & (x == value)]) for value in xs], "-", color=color,
                label=label)
        for kind, face in (("met", color), ("missed", "none")):
            chosen = ran & kinds[kind]
            ax.plot(x[chosen], y[chosen], "o", color=color, markerfacecolor=face,
                    linestyle="none")
        # A design refused as unstable has the radius its refusal names: drawn where it is.
        named = members & kinds["refused"] & np.isfinite(y) if radius else \
            np.zeros(len(frame), dtype=bool)
        ax.plot(x[named], y[named], "+", color=color, markersize=11, linestyle="none")
        for kind, marker in (("failed", "x"), ("refused", "+")):
            chosen = members & kinds[kind] & ~named
            ax.plot(x[chosen], np.full(int(chosen.sum()), 0.03), marker, color=color,
                    markersize=11, linestyle="none", transform=bottom, clip_on=False)
    if radius:
        ax.axhline(1.0, color="k", linewidth=0.8, linestyle="--")
    grey = "0.3"
    handles = [Line2D([], [], marker="o", color=grey, linestyle="none", label="met"),
               Line2D([], [], marker="o", color=grey, markerfacecolor="none",
                      linestyle="none", label="missed"),
               Line2D([], [], marker="x", color=grey, linestyle="none", markersize=9,
                      label="failed (at the bottom)"),
               Line2D([], [], marker="+", color=grey, linestyle="none", markersize=10,
                      label="refused: unstable or infeasible")]
    group_handles = [handle for handle in ax.get_lines() if handle.get_label()
                     and not handle.get_label().startswith("_")]
    ax.legend(handles=group_handles + handles, fontsize=8, loc="best")
    ax.set_xlabel(x_axis["key"])
    ax.set_ylabel(metric)
    if numeric:
        if min(x_points) > 0 and max(x_points) / min(x_points) >= 10:
            ax.set_xscale("log")
        if len(x_points) <= 12:
            ax.set_xticks(x_points, x_labels)
            ax.minorticks_off()
    else:
        ax.set_xticks(x_points, x_labels, rotation=20 if len(x_points) > 4 else 0)
    if _log_scale(y, metric):
        ax.set_yscale("log")
    ax.grid(True, alpha=0.3)


def _heatmap(figure, ax, frame, x_axis: dict, y_axis: dict, metric: str) -> None:
    from matplotlib.colors import LogNorm
    from matplotlib.patches import Rectangle

    x, x_points, x_labels, _ = _axis_positions(frame, x_axis)
    y, y_points, y_labels, _ = _axis_positions(frame, y_axis)
    values = _metric(frame, metric)
    kinds = _kinds(frame)
    ran = (kinds["met"] | kinds["missed"]) & np.isfinite(values)
    if metric.startswith("closed_loop_spectral_radius"):
        ran |= kinds["refused"] & np.isfinite(values)  # the radius a refusal names
    grid = np.full((len(y_points), len(x_points)), np.nan)
    marks, refused = {}, set()
    for i, y_point in enumerate(y_points):
        for j, x_point in enumerate(x_points):
            cell = (x == x_point) & (y == y_point)
            if (cell & ran).any():
                grid[i, j] = np.median(values[cell & ran])
                if (cell & ran & kinds["refused"]).any():
                    refused.add((i, j))
            elif cell.any():
                marks[(i, j)] = "failed" if (cell & kinds["failed"]).any() else "refused"
    norm = None
    if _log_scale(grid.ravel(), metric):
        shown = grid[np.isfinite(grid)]
        norm = LogNorm(vmin=shown.min(), vmax=shown.max())
    image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis", norm=norm)
    figure.colorbar(image, ax=ax, label=metric)
    for (i, j), kind in marks.items():
        ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, edgecolor="0.4",
                               hatch="xx" if kind == "failed" else "//", linewidth=0))
        ax.text(j, i, kind, ha="center", va="center", fontsize=8, color="0.1",
                backgroundcolor="w")
    if grid.size <= 100:
        for (i, j), value in np.ndenumerate(grid):
            if np.isfinite(value):
                red, green, blue, _ = image.cmap(image.norm(value))
                light = 0.299 * red + 0.587 * green + 0.114 * blue > 0.5
                ax.text(j, i, f"{value:.4g}" + ("\nrefused" if (i, j) in refused else ""),
                        ha="center", va="center", fontsize=7, color="k" if light else "w")
    ax.set_xticks(range(len(x_points)), x_labels, rotation=20 if len(x_points) > 4 else 0)
    ax.set_yticks(range(len(y_points)), y_labels)
    ax.set_xlabel(x_axis["key"])
    ax.set_ylabel(y_axis["key"])
