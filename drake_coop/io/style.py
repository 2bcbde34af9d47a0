"""How every figure of drake_coop looks, and how it is written: sizes, fonts, colours, units,
the marks every figure shares (the touchdown, the judged windows, the acceptance bounds), and the
file formats.

Every figure (:mod:`drake_coop.io.figures`, :mod:`drake_coop.io.comparison_figure`,
:mod:`drake_coop.studies.sweep.plots`, ``benchmarks/closed_loop_modes.py``) is made by
:func:`new_figure`, marked with the helpers here, finished by :func:`finish` and written by
:func:`save_figure`. The figures are matplotlib ``Figure`` objects drawn with the object API (no
pyplot, no backend switched, no global rcParams changed): :func:`finish` sets the fonts, grids
and tick formats on each axes itself, so a figure looks the same in a script, a test and a
notebook.

Text is plain Unicode (Δ, ξ, µ, V̇, subscripts written out) and log-scale ticks read 10⁻³ through
:func:`power_of_ten`: no mathtext, whose parser a cold process would build on its first use
(about a quarter of a second, ``docs/benchmarks.md``).
Linear axes never use an offset (a "+4.999" beside the axis): their ticks carry the values.
matplotlib is imported only inside the functions that draw, so that the command line can read
:data:`FORMATS` without it.
"""

import math
from pathlib import Path

import numpy as np

from drake_coop.errors import ConfigError

#: The file formats a figure can be written in, and the default.
FORMATS = ("png", "pdf", "svg")
DEFAULT_FORMAT = "png"
#: Raster resolution of a PNG (PDF and SVG are vector; their few raster parts use the same).
PNG_DPI = 200

#: Width of a figure (in): a two-column paper's full text width.
WIDTH = 7.0
#: Font sizes (pt) of titles, axis labels, tick labels, legends and notes.
TITLE_SIZE, LABEL_SIZE, TICK_SIZE, LEGEND_SIZE, NOTE_SIZE = 9.5, 8.5, 7.5, 7.5, 7.0
LINE_WIDTH = 1.2

#: The colours of the x, y and z components (Okabe–Ito, readable by colour-blind readers).
AXIS_COLORS = ("#0072B2", "#D55E00", "#009E73")
AXIS_NAMES = ("x", "y", "z")
#: Their line widths: nested, so that components lying on one another all show.
AXIS_WIDTHS = (2.6, 1.7, 1.0)
#: A norm drawn over its components: black, dashed, on top.
NORM_STYLE = {"color": "k", "linewidth": 1.0, "linestyle": (0, (3, 2)), "zorder": 4}
#: An arm's line style (arm 1 solid, arm 2 dashed, ...), its colour where arms are compared.
ARM_STYLES = ("-", "--", ":", "-.")
ARM_COLORS = ("#0072B2", "#E69F00", "#009E73", "#CC79A7")
#: Each registered controller's line; the cascade of the paper is the black, heavier one.
CONTROLLER_STYLES = {
    "HeckCascade": {"color": "k", "linestyle": "-", "linewidth": 2.0, "zorder": 5},
    "MotionControlOnly": {"color": "#E69F00", "linestyle": "--"},
    "InternalImpedanceOnly": {"color": "#56B4E9", "linestyle": "-", "linewidth": 2.8},
    "HybridForcePosition": {"color": "#D55E00", "linestyle": (0, (1, 1))},
    "ObjectImpedance": {"color": "#009E73", "linestyle": "-."},
    "GravityCompensationHold": {"color": "#BBBBBB", "linestyle": "-", "linewidth": 2.8},
    "JointInverseDynamicsHold": {"color": "#CC79A7", "linestyle": (0, (5, 1, 1, 1))},
}
_OTHER_COLORS = ("#0072B2", "#F0E442", "#882255", "#44AA99", "#117733", "#332288")
#: The commanded value (grey, under the measured one) and the marks every figure shares.
COMMAND_STYLE = {"color": "0.55", "linewidth": 2.6, "alpha": 0.7, "zorder": 1}
BOUND_COLOR = "#B2182B"
BAND_COLOR = "#4DAF4A"
WINDOW_COLOR = "0.88"
SEGMENT_GID = "segment_boundary"
TOUCHDOWN_STYLE = {"color": "0.25", "linewidth": 0.9, "linestyle": "-."}

#: The marks' artist ids, which the tests look for.
TOUCHDOWN_GID, WINDOW_GID, BOUND_GID, BAND_GID, FLOOR_GID = (
    "touchdown", "judged_window", "acceptance_bound", "acceptance_band", "below_floor")


def check_format(figure_format: str) -> str:
    """``figure_format`` if it is one of :data:`FORMATS`; a ConfigError naming them otherwise."""
    if figure_format not in FORMATS:
        raise ConfigError(f"--figure-format {figure_format}: must be one of "
                          f"{', '.join(FORMATS)}")
    return figure_format


def file_name(stem: str, figure_format: str = DEFAULT_FORMAT) -> str:
    """The file a figure named ``stem`` is written to in ``figure_format``."""
    return f"{stem}.{check_format(figure_format)}"


def save_figure(figure, path: Path | str, figure_format: str = DEFAULT_FORMAT) -> None:
    """Write ``figure`` to ``path`` in ``figure_format`` (given explicitly: ``path`` may be a
    temporary name). PDF and SVG carry no creation date, so the same figure gives the same
    bytes."""
    check_format(figure_format)
    metadata = {"pdf": {"CreationDate": None}, "svg": {"Date": None}}.get(figure_format)
    # zlib level 3 instead of 6: a sixth of a PNG's time, about 10 % larger
    options = {"pil_kwargs": {"compress_level": 3}} if figure_format == "png" else {}
    figure.savefig(path, format=figure_format, dpi=PNG_DPI, metadata=metadata, **options)


def controller_style(name: str, index: int = 0) -> dict:
    """The line of controller ``name`` (:data:`CONTROLLER_STYLES`; another controller gets a
    colour of its own by ``index``)."""
    style = {"linewidth": LINE_WIDTH} | CONTROLLER_STYLES.get(
        name, {"color": _OTHER_COLORS[index % len(_OTHER_COLORS)], "linestyle": "-"})
    return style | {"label": name}


def label(quantity: str, unit: str | None) -> str:
    """An axis label: ``quantity [unit]`` (no brackets for a pure number)."""
    return quantity if not unit else f"{quantity} [{unit}]"


def new_figure(height: float, rows: int = 1, width: float = WIDTH, left: float = 0.85,
               right: float = 2.0, top: float = 0.45, bottom: float = 0.5, hspace: float = 0.3,
               sharex: bool = True):
    """A figure of ``rows`` axes stacked, with fixed margins in inches (``right`` leaves room for
    the legends beside the data): a layout engine measures every text of every figure, which
    costs more than drawing it. Returns (figure, list of axes)."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height))
    axes = figure.subplots(rows, 1, sharex=sharex, squeeze=False)[:, 0].tolist()
    figure.subplots_adjust(left=left / width, right=1.0 - right / width, bottom=bottom / height,
                           top=1.0 - top / height, hspace=hspace)
    return figure, axes


def finish(figure, title: str | None = None):
    """Fonts, grids and tick formats of every axes of ``figure`` (insets included): linear axes
    without offset, log and symlog axes in powers of ten; the title. Returns ``figure``."""
    from matplotlib.ticker import (
        FuncFormatter,
        LogFormatter,
        LogLocator,
        NullFormatter,
        NullLocator,
        ScalarFormatter,
    )

    for ax in [ax for parent in figure.axes for ax in (parent, *parent.child_axes)]:
        ax.tick_params(labelsize=TICK_SIZE)
        ax.xaxis.label.set_fontsize(LABEL_SIZE)
        ax.yaxis.label.set_fontsize(LABEL_SIZE)
        ax.title.set_fontsize(TITLE_SIZE)
        for axis, scale in ((ax.xaxis, ax.get_xscale()), (ax.yaxis, ax.get_yscale())):
            formatter = axis.get_major_formatter()
            if scale in ("log", "symlog") and isinstance(formatter, LogFormatter):
                # (ticks set by hand, e.g. a sweep's values, keep their own labels)
                if isinstance(axis.get_major_locator(), LogLocator):
                    axis.set_major_locator(LogLocator(base=10, numticks=8))
                axis.set_major_formatter(FuncFormatter(power_of_ten))
                # no minor ticks: each is an object of its own, most of a log axis's cost
                axis.set_minor_locator(NullLocator())
                axis.set_minor_formatter(NullFormatter())
            elif isinstance(formatter, ScalarFormatter):
                formatter.set_useOffset(False)
                formatter.set_useMathText(False)
        if not getattr(ax, "_drake_coop_no_grid", False):
            ax.grid(True, which="major", alpha=0.3, linewidth=0.6)
    if title:
        figure.suptitle(title, fontsize=TITLE_SIZE + 0.5)
    return figure


_SUPERSCRIPTS = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def power_of_ten(value: float, position=None) -> str:
    """A log axis's tick: 10⁻³ for 1e-3, −10⁻⁸ for −1e-8, 0 for 0; a value between decades
    as a plain number."""
    if value == 0:
        return "0"
    exponent = math.log10(abs(value))
    sign = "−" if value < 0 else ""
    if abs(exponent - round(exponent)) < 1e-9:
        return f"{sign}10" + str(int(round(exponent))).translate(_SUPERSCRIPTS)
    return f"{value:g}".replace("-", "−")


def touchdown(axes, time: float, label_axes=None) -> None:
    """The end of the free motion, where the ball meets the surface: a dash-dotted line on each
    of ``axes``, named on ``label_axes`` (default the first)."""
    label_axes = axes[0] if label_axes is None else label_axes
    for ax in axes:
        ax.axvline(time, gid=TOUCHDOWN_GID, **TOUCHDOWN_STYLE)
    label_axes.annotate(f"touchdown {time:g} s", (time, 1.0), xycoords=("data", "axes fraction"),
                        xytext=(3, -2), textcoords="offset points", ha="left", va="top",
                        fontsize=NOTE_SIZE, color=TOUCHDOWN_STYLE["color"])


def segment_boundaries(axes, boundaries: list[tuple[float, str]], label_axes=None) -> None:
    """Where each segment of a task starts: a dash-dotted line on each of ``axes`` at each
    (time, name) of ``boundaries``, the segment's name beside it on ``label_axes`` (default the
    first)."""
    label_axes = axes[0] if label_axes is None else label_axes
    for time, name in boundaries:
        for ax in axes:
            ax.axvline(time, gid=SEGMENT_GID, **TOUCHDOWN_STYLE)
        label_axes.annotate(name, (time, 1.0), xycoords=("data", "axes fraction"),
                            xytext=(2, -2), textcoords="offset points", ha="left", va="top",
                            rotation=90, fontsize=NOTE_SIZE, color=TOUCHDOWN_STYLE["color"])


def judged_windows(axes, windows: list[tuple[float, float]]) -> None:
    """The windows each phase is judged over (its last 50 ms), shaded on each of ``axes``."""
    for ax in axes:
        for start, end in windows:
            ax.axvspan(start, end, color=WINDOW_COLOR, zorder=0, linewidth=0, gid=WINDOW_GID)


def acceptance_bound(ax, value, windows: list[tuple[float, float]] | None = None,
                     floor: float | None = None, text: str | None = None) -> None:
    """A verdict's bound on an error (drawn at ``value``): a dashed line, and over each judged
    window the band where the error must stay (from ``floor``, the axis's bottom). ``value`` may
    also be one bound per window (a list): each then drawn over its own window only."""
    low = 0.0 if floor is None else floor
    if isinstance(value, (list, tuple)):
        for index, ((start, end), bound) in enumerate(zip(windows, value, strict=True)):
            ax.hlines(bound, start, end, color=BOUND_COLOR, linewidth=0.9, linestyle="--",
                      gid=BOUND_GID, label=text if index == 0 else None, zorder=2)
            ax.fill_between([start, end], [low, low], [bound, bound], color=BAND_COLOR,
                            alpha=0.25, linewidth=0, gid=BAND_GID, zorder=1)
        return
    ax.axhline(value, color=BOUND_COLOR, linewidth=0.9, linestyle="--", gid=BOUND_GID,
               label=text, zorder=2)
    for start, end in windows or []:
        ax.fill_between([start, end], [low, low], [value, value], color=BAND_COLOR, alpha=0.25,
                        linewidth=0, gid=BAND_GID, zorder=1)


def tolerance_band(ax, start: float, end: float, centre: float, tolerance: float,
                   text: str | None = None) -> None:
    """A verdict's band around a command (``centre`` ± ``tolerance``) over [start, end]."""
    ax.fill_between([start, end], [centre - tolerance] * 2, [centre + tolerance] * 2,
                    color=BAND_COLOR, alpha=0.35, linewidth=0, gid=BAND_GID, label=text, zorder=1)


def log_floor(values: np.ndarray, lowest: float) -> float:
    """The bottom of a log axis for ``values`` (the values that must show, e.g. those in the
    judged windows): the decade below their smallest positive one, but not below the decade of
    ``lowest``."""
    shown = np.asarray(values, dtype=float)
    shown = shown[np.isfinite(shown) & (shown > 0)]
    lowest = 10.0 ** math.floor(math.log10(lowest) + 1e-12)
    if not len(shown):
        return lowest
    return max(10.0 ** math.floor(math.log10(shown.min()) - 1e-12), lowest)


def plot_floored(ax, t: np.ndarray, values: np.ndarray, floor: float, **style) -> bool:
    """``values`` on a log axis whose bottom is ``floor``: samples below it are drawn at the
    floor, each run of them marked by ▼ (at most about 30 marks a curve). True if any was."""
    values = np.asarray(values, dtype=float)
    ax.plot(t, np.maximum(values, floor), **style)
    below = np.flatnonzero(values < floor)
    if len(below):
        marks = below[::max(1, len(below) // 30)]
        ax.plot(t[marks], np.full(len(marks), floor), "v", color=style.get("color"),
                markersize=3.5, linestyle="none", gid=FLOOR_GID, clip_on=False)
    return bool(len(below))


def floor_handle(floor: float, unit: str):
    """The legend entry that says what ▼ at the axis's bottom means."""
    from matplotlib.lines import Line2D

    return Line2D([], [], marker="v", color="0.3", linestyle="none", markersize=4,
                  label=f"below {power_of_ten(floor)} {unit}:\ndrawn at the floor")


def legend_outside(ax, handles=None, title: str | None = None, **options) -> None:
    """The legend of ``ax`` beside it, on the right, out of the data."""
    kwargs = {"loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "fontsize": LEGEND_SIZE,
              "frameon": False, "borderaxespad": 0.0, "handlelength": 2.4,
              "title_fontsize": LEGEND_SIZE} | options
    if handles is None:
        ax.legend(title=title, **kwargs)
    else:
        ax.legend(handles=handles, title=title, **kwargs)
    ax.get_legend()._legend_box.align = "left"


def proxy(**style):
    """A legend entry drawn like ``style`` (a line, a marker or a patch by its keys)."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    if "facecolor" in style:
        return Patch(**style)
    return Line2D([], [], **style)


def coincide(a: np.ndarray, b: np.ndarray, relative: float = 1e-6) -> tuple[bool, float]:
    """Whether two logged curves are the same to ``relative`` of their largest magnitude, and
    the largest difference (so that a figure can draw one and say so, having checked)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    difference = float(np.max(np.abs(a - b))) if a.size else 0.0
    scale = float(max(np.max(np.abs(a)), np.max(np.abs(b)))) if a.size else 0.0
    return difference <= relative * scale, difference
