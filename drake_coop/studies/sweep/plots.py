"""The sweep's figures: ``drake-coop sweep --plot DIR`` draws recorded metrics against the axes.

:func:`plot_sweep` reads a sweep folder's ``runs.csv`` and writes ``sweep_<metric>.png`` (or
``.pdf``, ``.svg``) per metric, listed in its manifest; :func:`sweep_figure` draws one metric as
lines or a heat map (:mod:`drake_coop.io.style`), its axes named with their units
(:mod:`drake_coop.studies.sweep.labels`), the verdict's bound drawn (the commanded value and its
tolerance band, or the bound an error must stay below; the internal errors' from each run
folder's ``summary.json``, a damaged one refused), and the runs that failed or were refused
marked.
"""

import json
from pathlib import Path

import numpy as np

from drake_coop.config.messages import one_line
from drake_coop.errors import ConfigError
from drake_coop.io import style
from drake_coop.studies.sweep.folder import RUNS_FOLDER, SUMMARY, SweepFolder, read_summary
from drake_coop.studies.sweep.labels import key_label, metric_bounds, metric_label, metric_name
from drake_coop.studies.sweep.spec import Sweep, short
from drake_coop.studies.sweep.table import COLUMNS, RUNS_CSV, STATUSES, cell

#: What ``--plot`` draws by default.
DEFAULT_PLOT_METRICS = ("contact.contact_force_N", "contact.object_position_error_m",
                        "internal_force_error_N", "closed_loop_spectral_radius")
#: The columns of runs.csv that hold text, never drawn.
_TEXT_COLUMNS = ("status", "missed", "error")


def plot_sweep(out_dir: Path | str, metrics: list[str] | None = None,
               layout: str = "auto", figure_format: str = style.DEFAULT_FORMAT) -> list[Path]:
    """Write ``DIR/sweep_<metric>.<figure_format>`` for each metric (default
    :data:`DEFAULT_PLOT_METRICS`), listed in the sweep folder's manifest; returns their paths.
    See :func:`sweep_figure`."""
    import pandas

    style.check_format(figure_format)

    metrics = list(DEFAULT_PLOT_METRICS if metrics is None else metrics)
    with SweepFolder.open(out_dir, None) as folder:
        if not (folder.path / RUNS_CSV).is_file():
            raise ConfigError(f"--plot {out_dir}: has no {RUNS_CSV}")
        # text, also a run id of decimal digits only (its run folder is found by it)
        frame = pandas.read_csv(folder.path / RUNS_CSV, dtype={"run_id": str})
        numeric = {column: _numbers(frame[column]) for column in frame.columns
                   if column in COLUMNS and column not in _TEXT_COLUMNS}
        numeric = {column: values for column, values in numeric.items() if values is not None}
        _check_metrics(metrics, list(numeric))
        for metric in metrics:
            frame[metric] = numeric[metric]
        summaries = _summaries(folder, frame)
        paths = []
        for metric in metrics:
            figure = sweep_figure(frame, folder.record["axes"], metric, layout, summaries)
            paths.append(folder.write_file(
                style.file_name(f"sweep_{metric}", figure_format),
                lambda path, figure=figure: style.save_figure(figure, path, figure_format)))
        return paths


def check_plot(sweep: Sweep, metrics: list[str] | None = None, layout: str = "auto") -> None:
    """What :func:`plot_sweep` is to draw of ``sweep`` once it has run, checked before it runs:
    each metric (default :data:`DEFAULT_PLOT_METRICS`) a column of :data:`COLUMNS` that holds
    numbers (not status, missed or error), ``layout`` auto, lines or heatmap, a heat map only of
    two axes or more. The one-line ConfigError :func:`plot_sweep` would raise otherwise."""
    metrics = list(DEFAULT_PLOT_METRICS if metrics is None else metrics)
    _check_metrics(metrics, [column for column in COLUMNS if column not in _TEXT_COLUMNS])
    _check_layout(layout, len(sweep.axes))


def _check_metrics(metrics: list[str], numeric: list[str]) -> None:
    """ConfigError naming the first of ``metrics`` that is not one of the ``numeric`` columns
    (or that there is none)."""
    unknown = [metric for metric in metrics if metric not in numeric]
    if unknown or not metrics:
        what = ("no metric named" if not metrics else
                f"{unknown[0]} is not a column of numbers of" if unknown[0] in COLUMNS
                else f"{unknown[0]} is not a column of")
        raise ConfigError(one_line(f"--metrics {','.join(metrics)}: {what} {RUNS_CSV}; one of "
                                   f"{', '.join(numeric)}", escape=True))


def _check_layout(layout: str, axes: int) -> None:
    if layout not in ("auto", "lines", "heatmap"):
        raise ConfigError(one_line(f"--layout {layout}: must be auto, lines or heatmap",
                                   escape=True))
    if layout == "heatmap" and axes < 2:
        raise ConfigError("--layout heatmap: needs a sweep of two axes or more")


def _numbers(column):
    """A runs.csv column as floats (booleans as 0 and 1, empty cells NaN), None if it holds
    anything else (text)."""
    import pandas

    values = column.map(lambda value: float(value) if isinstance(value, bool) else value)
    try:
        return pandas.to_numeric(values, errors="raise").astype(float)
    except (ValueError, TypeError):
        return None


def _summaries(folder: SweepFolder, frame) -> dict[str, dict]:
    """Each recorded run's summary.json (run id -> summary), of the runs that have a run folder
    (a run whose folder could not be written has none: its row says where its files went).
    A summary that is missing from its run folder, cannot be read or is damaged
    (:func:`~drake_coop.studies.sweep.folder.read_summary`) is refused, as a damaged line of
    runs.csv is: a one-line ConfigError ``--plot DIR: runs/<run id>/summary.json ...`` saying
    what is wrong and how to repair it."""
    summaries = {}
    for run_id in frame.get("run_id", []):
        name = f"{RUNS_FOLDER}/{run_id}/{SUMMARY}"
        try:
            if not (folder.path / RUNS_FOLDER / str(run_id)).is_dir():
                continue
            summaries[str(run_id)] = read_summary(folder.path / name)
            continue
        except FileNotFoundError:
            problem = "is missing"
        except OSError as error:
            problem = f"cannot be read ({error.strerror or one_line(error)})"
        except ValueError as error:  # not UTF-8, not JSON, not a summary
            problem = (f"is not a run's summary "
                       f"({error if type(error) is ValueError else one_line(error)})")
        raise ConfigError(one_line(
            f"--plot {folder.given}: {name} {problem}; the verdicts' bounds are read from it: "
            f"the sweep's own command (drake-coop sweep SWEEP --out {folder.given}) runs that "
            f"run again, or delete its line from {RUNS_CSV}", escape=True))
    return summaries


def sweep_figure(frame, axes: list[dict], metric: str, layout: str = "auto",
                 summaries: dict | None = None):
    """One metric of a sweep's runs (a ``pandas.DataFrame`` of runs.csv) against its axes
    (``[{"key", "values"}]`` as the manifest records them), as a matplotlib ``Figure``;
    ``summaries`` (run id -> summary.json) give the internal errors' bounds.

    ``layout`` "lines": the metric against the first axis, one line per value of the second (if
    any); "heatmap": over the first two axes; "auto": lines unless the second axis has more than
    six values. Further axes are folded into the median. Runs that met their commands are
    filled markers, those that missed hollow; failed runs and refused ones (an unstable sampled
    loop, an infeasible task) have no figures and are marked by x (failed) and + (refused) at
    the bottom of a line plot, hatched cells in a heat map; the legend lists only the kinds that
    occur. The verdict's bound (:func:`~drake_coop.studies.sweep.labels.metric_bounds`) is a
    band around the commanded value, or a dashed line with the band below it; in a heat map a
    line on the colour bar, and the cells beyond it outlined.
    """
    _check_layout(layout, len(axes))
    if layout == "auto":
        layout = "heatmap" if len(axes) >= 2 and len(axes[1]["values"]) > 6 else "lines"
    heatmap = layout == "heatmap"
    figure, [ax] = style.new_figure(4.6, left=1.0, right=0.4 if heatmap else 2.6, top=0.75,
                                    bottom=0.85 if heatmap else 0.6)
    bounds = metric_bounds(frame, metric, summaries)
    others = [key_label(axis["key"]) for axis in axes[2:]]
    name = metric_label(metric).split(" [")[0]
    if heatmap:
        _heatmap(figure, ax, frame, axes[0], axes[1], metric, bounds)
        title = f"{name}\nover {key_label(axes[0]['key'])} and {key_label(axes[1]['key'])}"
    else:
        _lines(ax, frame, axes[0], axes[1] if len(axes) > 1 else None, metric, bounds)
        title = f"{name}\nagainst {key_label(axes[0]['key'])}"
    if others:
        title += f" (median over {', '.join(others)})"
    ax.set_title(title)
    return style.finish(figure)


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



def _lines(ax, frame, x_axis: dict, group_axis: dict | None, metric: str, bounds) -> None:
    x, x_points, x_labels, numeric = _axis_positions(frame, x_axis)
    y = _metric(frame, metric)
    kinds = _kinds(frame)
    radius = metric.startswith("closed_loop_spectral_radius")
    if group_axis is not None:
        group, points, labels, _ = _axis_positions(frame, group_axis)
        groups = [(label, group == point)
                  for point, label in zip(points, labels, strict=True)]
    else:
        groups = [(None, np.ones(len(frame), dtype=bool))]
    bottom = ax.get_xaxis_transform()  # x in data, y in axes coordinates
    occurring = set()
    drawn = []  # (x, y, style) of the lines and marks in data coordinates
    valueless = []  # the groups with no value of the metric (e.g. a phase a task does not have)
    for k, (label, members) in enumerate(groups):
        if label is not None and not (members & (np.isfinite(y) | kinds["failed"]
                                                 | kinds["refused"])).any():
            valueless.append(label)
            continue
        line = (style.controller_style(label, k) if group_axis is not None
                and group_axis["key"] == "controller" else
                {"color": style.ARM_COLORS[k % len(style.ARM_COLORS)], "label": label})
        color = line["color"]
        ran = members & (kinds["met"] | kinds["missed"]) & np.isfinite(y)
        xs = np.unique(x[ran])
        median = (xs, [np.median(y[ran & (x == value)]) for value in xs],
                  line | {"linewidth": min(line.get("linewidth", 1.4), 1.8), "alpha": 0.9})
        ax.plot(median[0], median[1], **median[2])
        drawn.append(median)
        for kind, face in (("met", color), ("missed", "white")):
            chosen = ran & kinds[kind]
            occurring |= {kind} if chosen.any() else set()
            marks = {"marker": "o", "color": color, "markerfacecolor": face,
                     "linestyle": "none", "markersize": 5, "zorder": 6}
            ax.plot(x[chosen], y[chosen], **marks)
            drawn.append((x[chosen], y[chosen], marks | {"markersize": 4}))
        # A design refused as unstable has the radius its refusal names: drawn where it is.
        named = members & kinds["refused"] & np.isfinite(y) if radius else \
            np.zeros(len(frame), dtype=bool)
        ax.plot(x[named], y[named], "+", color=color, markersize=11, linestyle="none")
        occurring |= {"refused"} if named.any() else set()
        for kind, marker in (("failed", "x"), ("refused", "+")):
            chosen = members & kinds[kind] & ~named
            occurring |= {kind} if chosen.any() else set()
            ax.plot(x[chosen], np.full(int(chosen.sum()), 0.03), marker, color=color,
                    markersize=11, linestyle="none", transform=bottom, clip_on=False)
    if valueless:
        ax.plot([], [], linestyle="none", label="no value:\n" + "\n".join(valueless))
    ax.set_xlabel(key_label(x_axis["key"]))
    ax.set_ylabel(metric_label(metric))
    if numeric:
        if min(x_points) > 0 and max(x_points) / min(x_points) >= 10:
            ax.set_xscale("log")
        if len(x_points) <= 12:
            ax.set_xticks(x_points, x_labels)
            ax.minorticks_off()
    else:
        ax.set_xticks(x_points, x_labels, rotation=20 if len(x_points) > 4 else 0)
    error_bound = bounds is not None and not radius and not np.isfinite(bounds[0]).any()
    if _log_scale(y, metric) or (error_bound and _log_scale(
            np.concatenate([y, bounds[1]]), metric)):
        ax.set_yscale("log")
    bound_handles = _line_bounds(ax, x, bounds, radius, metric_name(metric)[1], drawn)
    ax.set_xlim(*_padded(x_points, ax.get_xscale() == "log"))
    group_handles = [handle for handle in ax.get_lines() if handle.get_label()
                     and not handle.get_label().startswith("_")]
    ax.legend_ = None
    style.legend_outside(ax, handles=group_handles + bound_handles + _kind_handles(occurring),
                         title=key_label(group_axis["key"]) if group_axis else None)


def _padded(points: list[float], log: bool) -> tuple[float, float]:
    low, high = min(points), max(points)
    if log:
        ratio = (high / low) ** 0.04
        return low / ratio, high * ratio
    pad = 0.04 * (high - low) or 0.5
    return low - pad, high + pad


def _kind_handles(occurring: set) -> list:
    """The legend's status marks, of the kinds that occur."""
    grey = "0.3"
    marks = {"met": {"marker": "o", "color": grey, "label": "met"},
             "missed": {"marker": "o", "color": grey, "markerfacecolor": "white",
                        "label": "missed"},
             "failed": {"marker": "x", "color": grey, "markersize": 9,
                        "label": "failed (at the bottom)"},
             "refused": {"marker": "+", "color": grey, "markersize": 10,
                         "label": "refused: unstable\nor infeasible"}}
    return [style.proxy(linestyle="none", **marks[kind]) for kind in STATUSES
            if kind in occurring]


def _line_bounds(ax, x: np.ndarray, bounds, radius: bool, unit: str | None,
                 drawn: list) -> list:
    """The verdict's bound against the x axis: the commanded value and its band, or the bound
    an error must stay below (the band under it); returns the legend's entries."""
    if bounds is None:
        return []
    commanded, tolerance = bounds
    xs = np.unique(x[np.isfinite(x) & np.isfinite(tolerance)])
    if not len(xs):
        return []
    def per_x(values):
        return np.array([np.nanmedian(values[x == value]) for value in xs])
    tol = per_x(tolerance)
    if radius:
        ax.axhline(1.0, color=style.BOUND_COLOR, linewidth=0.9, linestyle="--",
                   gid=style.BOUND_GID)
        return [style.proxy(color=style.BOUND_COLOR, linestyle="--",
                            label="ρ = 1: stability limit")]
    low, high = ax.get_ylim()
    span = (xs[0], xs[-1]) if len(xs) > 1 else (xs[0] - 0.5, xs[0] + 0.5)
    xb = xs if len(xs) > 1 else np.array(span)
    if np.isfinite(commanded).any():
        centre = per_x(commanded)
        centre, tol = (centre, tol) if len(xs) > 1 else (np.repeat(centre, 2), np.repeat(tol, 2))
        ax.plot(xb, centre, **style.COMMAND_STYLE)
        ax.fill_between(xb, centre - tol, centre + tol, color=style.BAND_COLOR, alpha=0.35,
                        linewidth=0, gid=style.BAND_GID, zorder=1)
        ax.set_ylim(min(low, float(np.min(centre - tol))), max(high, float(np.max(centre + tol))))
        if np.ptp(ax.get_ylim()) > 20 * np.max(tol):
            _band_zoom(ax, xb, centre, tol, drawn)
        text = (f"±{tol[0]:g} {unit or ''}" if np.ptp(tol) == 0 else "±tolerance")
        return [style.proxy(**style.COMMAND_STYLE, label="commanded"),
                style.proxy(facecolor=style.BAND_COLOR, alpha=0.35, label=f"verdict's band {text}")]
    tol = tol if len(xs) > 1 else np.repeat(tol, 2)
    ax.plot(xb, tol, color=style.BOUND_COLOR, linewidth=0.9, linestyle="--", gid=style.BOUND_GID)
    top = max(high, float(np.max(tol)) * (2.0 if ax.get_yscale() == "log" else 1.1))
    bottom = low if ax.get_yscale() == "log" else min(low, 0.0)
    ax.fill_between(xb, np.full(len(xb), bottom), tol, color=style.BAND_COLOR, alpha=0.18,
                    linewidth=0, gid=style.BAND_GID, zorder=1)
    ax.set_ylim(bottom, top)
    text = f" {tol[0]:g} {unit or ''}" if np.ptp(tol) == 0 else ""
    return [style.proxy(color=style.BOUND_COLOR, linestyle="--", label=f"verdict's bound{text}")]


def _band_zoom(ax, xb: np.ndarray, centre: np.ndarray, tol: np.ndarray, drawn: list) -> None:
    """The band too thin to read at the axis's scale, zoomed: an inset beside the axes, under
    the legend, with the same lines and marks (``drawn``), ±2.5 tolerances around the
    command."""
    inset = ax.inset_axes([1.17, 0.0, 0.5, 0.4])
    inset.plot(xb, centre, **style.COMMAND_STYLE)
    for xs, ys, line in drawn:
        inset.plot(xs, ys, **(line | {"label": None}))
    inset.fill_between(xb, centre - tol, centre + tol, color=style.BAND_COLOR, alpha=0.35,
                       linewidth=0, gid=style.BAND_GID, zorder=1)
    inset.set_xscale(ax.get_xscale())
    inset.set_xlim(ax.get_xlim())
    inset.set_ylim(float(np.min(centre - 2.5 * tol)), float(np.max(centre + 2.5 * tol)))
    inset.set_xticks(ax.get_xticks(), [])
    inset.minorticks_off()
    inset.set_title("zoom on the band", fontsize=style.NOTE_SIZE)


def _heatmap(figure, ax, frame, x_axis: dict, y_axis: dict, metric: str, bounds) -> None:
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
    beyond = np.zeros(grid.shape, dtype=bool)
    marks, refused = {}, set()
    for i, y_point in enumerate(y_points):
        for j, x_point in enumerate(x_points):
            cell = (x == x_point) & (y == y_point)
            if (cell & ran).any():
                grid[i, j] = np.median(values[cell & ran])
                beyond[i, j] = _beyond(grid[i, j], bounds, cell)
                if (cell & ran & kinds["refused"]).any():
                    refused.add((i, j))
            elif cell.any():
                marks[(i, j)] = "failed" if (cell & kinds["failed"]).any() else "refused"
    norm = None
    if _log_scale(grid.ravel(), metric):
        shown = grid[np.isfinite(grid)]
        norm = LogNorm(vmin=shown.min(), vmax=shown.max())
    image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis", norm=norm)
    colorbar = figure.colorbar(image, ax=ax, label=metric_label(metric), pad=0.02)
    colorbar.ax.yaxis.label.set_fontsize(style.LABEL_SIZE)
    ax._drake_coop_no_grid = True
    tolerance = _constant_bound(bounds)
    if tolerance is not None and image.norm.vmin <= tolerance <= image.norm.vmax:
        colorbar.ax.axhline(tolerance, color=style.BOUND_COLOR, linewidth=1.5,
                            gid=style.BOUND_GID)
    for (i, j), kind in marks.items():
        ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, edgecolor="0.4",
                               hatch="xx" if kind == "failed" else "//", linewidth=0))
        ax.text(j, i, kind, ha="center", va="center", fontsize=style.NOTE_SIZE, color="0.1",
                backgroundcolor="w")
    for i, j in zip(*np.nonzero(beyond), strict=True):
        ax.add_patch(Rectangle((j - 0.47, i - 0.47), 0.94, 0.94, fill=False,
                               edgecolor=style.BOUND_COLOR, linewidth=1.6, gid=style.BOUND_GID))
    if grid.size <= 100:
        for (i, j), value in np.ndenumerate(grid):
            if np.isfinite(value):
                red, green, blue, _ = image.cmap(image.norm(value))
                light = 0.299 * red + 0.587 * green + 0.114 * blue > 0.5
                ax.text(j, i, f"{value:.3g}" + ("\nrefused" if (i, j) in refused else ""),
                        ha="center", va="center", fontsize=style.NOTE_SIZE,
                        color="k" if light else "w")
    ax.set_xticks(range(len(x_points)), x_labels, rotation=20 if len(x_points) > 4 else 0)
    ax.set_yticks(range(len(y_points)), y_labels)
    ax.set_xlabel(key_label(x_axis["key"]))
    ax.set_ylabel(key_label(y_axis["key"]))
    if beyond.any() or tolerance is not None:
        text = "red: the verdict's bound" + (f" ({tolerance:g})" if tolerance is not None else "")
        ax.annotate(text + "; outlined cells exceed it", (0.0, -0.24), xycoords="axes fraction",
                    va="top", fontsize=style.NOTE_SIZE, color=style.BOUND_COLOR)


def _beyond(value: float, bounds, cell: np.ndarray) -> bool:
    """Whether a cell's value is outside the verdict's bound."""
    if bounds is None:
        return False
    commanded, tolerance = (np.nanmedian(part[cell]) if np.isfinite(part[cell]).any()
                            else np.nan for part in bounds)
    if not np.isfinite(tolerance):
        return False
    if np.isfinite(commanded):
        return bool(abs(value - commanded) > tolerance)
    return bool(value >= tolerance)


def _constant_bound(bounds) -> float | None:
    """The bound an error must stay below when it is one number for every run."""
    if bounds is None or np.isfinite(bounds[0]).any():
        return None
    shown = bounds[1][np.isfinite(bounds[1])]
    return float(shown[0]) if len(shown) and np.ptp(shown) == 0 else None
