"""The paper's Fig. 3 and Fig. 4, and its Lyapunov functions, drawn from a run's logged signals.

Each function takes a :class:`~drake_coop.results.RunResult` and returns a matplotlib ``Figure``
built with the object API and :mod:`drake_coop.io.style` (no pyplot state, no backend switched),
so it works in scripts and tests alike; :func:`save_figures` writes them. Every figure marks the
touchdown (the end of the free motion), shades the windows the verdicts judge (the last
``SUMMARY_WINDOW`` s of each phase) and draws each verdict's bound
(:func:`drake_coop.results.phase_verdicts`) on the error it bounds. Errors whose steady state
matters are drawn as magnitudes on log scales; a value below an axis's floor is drawn at the
floor and marked ▼, and the legend says so. Where the arms' curves are the same (checked on the
logs, :func:`drake_coop.io.style.coincide`), one curve is drawn and labelled "arm1 = arm2".

In Jupyter a returned (or ``display``-ed) ``Figure`` is drawn as an image by the inline
backend's formatters, which are registered by ``%matplotlib inline`` (or by importing pyplot
under the inline backend), not by this module: without them the cell shows
``<Figure size 700x900 with 4 Axes>`` as text. The notebooks start with ``%matplotlib inline``;
``tests/package/test_notebooks.py`` fails a cell that makes a figure and shows no image.
"""

from pathlib import Path

import numpy as np

from drake_coop.config.scenario import SUMMARY_WINDOW, Scenario, task_plan
from drake_coop.io import style
from drake_coop.math.signals import rotation_matrices
from drake_coop.math.spatial import ANG, LINEAR, SPATIAL_SIZE
from drake_coop.results import (
    ACCEPTANCE,
    RunResult,
    commanded_normal_force,
    contact_force_tolerance,
    contact_friction_force,
    contact_normal_force,
    internal_tolerances,
    internal_wrench_errors,
    object_errors,
    segment_windows,
    tangential_errors,
)

#: The stems of the files :func:`save_figures` writes (and of the Lyapunov figure, written when
#: the logs hold the monitor's signals); the format gives the extension.
FIGURE_3, FIGURE_4, LYAPUNOV = "fig3_object_motion", "fig4_forces", "fig_lyapunov"
#: The Lyapunov figure's PNG file.
LYAPUNOV_FIGURE = f"{LYAPUNOV}.png"
#: The lowest floor of an error's log axis, as a fraction of the error's bound.
FLOOR_SPAN = 1e-7
#: Below this fraction of their largest magnitude two arms' curves count as one.
SAME_CURVE = 1e-6
#: The window (s) of the peak envelope drawn over the internal errors.
PEAK_WINDOW = 0.005


def save_figures(result: RunResult, folder: Path,
                 figure_format: str = style.DEFAULT_FORMAT) -> list[Path]:
    """Write Fig. 3 and Fig. 4 into ``folder``, and the Lyapunov figure when the logs hold the
    monitor's signals, as ``<stem>.<figure_format>``; returns their paths."""
    makers = [(FIGURE_3, figure_3), (FIGURE_4, figure_4)]
    if has_lyapunov(result.logs):
        makers.append((LYAPUNOV, figure_lyapunov))
    paths = []
    for stem, make in makers:
        path = Path(folder) / style.file_name(stem, figure_format)
        style.save_figure(make(result), path, figure_format)
        paths.append(path)
    return paths


def judged_windows(scenario: Scenario, t: np.ndarray) -> list[tuple[float, float]]:
    """The windows the verdicts judge, [end − SUMMARY_WINDOW, end] of each phase the logs
    reach (:func:`drake_coop.results.summarize`)."""
    last = t[-1] if len(t) else -np.inf
    reach = scenario.simulation.log_period * 1.5
    if scenario.task.segments:  # each segment's (results.segment_windows)
        return [(start, end) for _, start, end in segment_windows(scenario)
                if last >= end - reach]
    ends = (scenario.task.motion_end, scenario.simulation.duration)
    return [(end - SUMMARY_WINDOW, end) for end in ends if last >= end - reach]


def contact_windows(scenario: Scenario, t: np.ndarray) -> list[tuple[float, float]]:
    """The judged windows in which a contact force is commanded: the contact phase's, or those
    of the segments that press at their end or slide."""
    windows = judged_windows(scenario, t)
    if not scenario.task.segments:
        return [window for window in windows if window[0] >= scenario.task.motion_end]
    pressing = {(start, end) for segment, start, end in segment_windows(scenario)
                if segment.kind == "contact" or segment.slides}
    return [window for window in windows if window in pressing]


def turn_axis(scenario: Scenario) -> np.ndarray:
    """The unit axis the figure's commanded turn is measured about: the task's, or the first
    turning segment's (the surface normal z_w if none turns)."""
    axis = np.asarray(scenario.task.rotation_axis, dtype=float)
    if scenario.task.segments:
        turns = [segment.turn for segment in scenario.task.segments
                 if segment.turn is not None and segment.turn.deg != 0]
        axis = np.asarray(turns[0].axis if turns else [0.0, 0.0, 1.0], dtype=float)
    return axis / np.linalg.norm(axis)


def in_windows(t: np.ndarray, windows: list[tuple[float, float]]) -> np.ndarray:
    """Which samples of ``t`` fall in any of ``windows``."""
    inside = np.zeros(len(t), dtype=bool)
    for start, end in windows:
        inside |= (t >= start - 1e-9) & (t <= end + 1e-9)
    return inside


def arm_tolerances(scenario: Scenario, logs, windows) -> tuple[list[float], list[float]]:
    """Each arm's internal force and moment bounds (N, N m) in the last judged window, from its
    commanded share there as :func:`drake_coop.results.summarize` measures it."""
    t = logs["time"]
    window = in_windows(t, windows[-1:]) if windows else np.zeros(len(t), dtype=bool)
    if not window.any():
        window = np.arange(len(t)) == len(t) - 1
    desired = logs["desired_internal_wrenches"][window]
    shares = [float(np.linalg.norm(desired[:, SPATIAL_SIZE * i:SPATIAL_SIZE * i + 3],
                                   axis=1).min(initial=np.inf)) if len(desired) else 0.0
              for i in range(desired.shape[1] // SPATIAL_SIZE)]
    return internal_tolerances(shares, scenario.plant.ball.radius)


def figure_3(result: RunResult):
    """Object motion: the commanded displacement from the start and the commanded turn (top),
    the magnitudes of the position and orientation errors per axis and their norms, on log
    scales with their bounds (bottom); for a task that slides, the position error along the
    surface too."""
    scenario, logs = result.scenario, result.logs
    t = logs["time"]
    commanded = logs["commanded_motion"]
    windows = judged_windows(scenario, t)
    position_error, rotation_error = object_errors(scenario, logs)
    plan = task_plan(scenario)
    figure, axes = style.new_figure(8.6, rows=4, hspace=0.22)
    displacement = (commanded[:, :3] - commanded[:1, :3]) * 1e3 if len(t) else commanded[:, :3]
    for k, name in enumerate(style.AXIS_NAMES):
        axes[0].plot(t, displacement[:, k], color=style.AXIS_COLORS[k],
                     linewidth=style.AXIS_WIDTHS[k], label=name)
    axes[0].set_ylabel(style.label("commanded\ndisplacement", "mm"))
    style.legend_outside(axes[0], title="x_oc − x_oc(0)")
    axis = turn_axis(scenario)
    axes[1].plot(t, np.degrees(_turn(commanded, axis)), color="k",
                 label=f"about {_axis_name(axis)}")
    axes[1].set_ylabel(style.label("commanded\nturn", "deg"))
    style.legend_outside(axes[1], title="commanded turn")
    inside = in_windows(t, windows)
    for ax, error, bound, unit, symbol, quantity in (
            (axes[2], position_error, ACCEPTANCE.position_m, "m", "Δx_oc", "position error"),
            (axes[3], rotation_error, ACCEPTANCE.orientation_rad, "rad", "ξ_oc",
             "orientation error")):
        curves = [(np.abs(error[:, k]), {"color": style.AXIS_COLORS[k],
                                         "linewidth": style.AXIS_WIDTHS[k],
                                         "label": f"|{symbol},{name}|"})
                  for k, name in enumerate(style.AXIS_NAMES)]
        curves.append((np.linalg.norm(error, axis=1),
                       style.NORM_STYLE | {"label": f"‖{symbol}‖ (judged)"}))
        if error is position_error and any(segment.slides for segment in plan or []):
            along = np.linalg.norm(tangential_errors(scenario, position_error), axis=1)
            curves.append((along, {"color": "0.45", "linewidth": 1.0, "linestyle": ":",
                                   "label": f"‖{symbol}‖ along the surface\n(judged sliding)"}))
        _log_errors(ax, t, curves, bound, unit, windows, inside,
                    f"bound {bound:g} {unit}")
        ax.set_ylabel(style.label(quantity, unit))
    return _finish(figure, axes, scenario, t, windows,
                   "Fig. 3 — commanded object motion and object motion errors")


def figure_4(result: RunResult):
    """Internal and external forces: each arm's desired internal force, the contact force
    against its command and its error, and each arm's internal force and moment errors
    ‖Δf_I‖, ‖Δμ_I‖ (log scales, with their bounds; each sample drawn light, its peak over
    PEAK_WINDOW on it)."""
    scenario, logs = result.scenario, result.logs
    t = logs["time"]
    names = [arm.name for arm in scenario.plant.arms]
    windows = judged_windows(scenario, t)
    inside = in_windows(t, windows)
    desired = logs["desired_internal_wrenches"]
    error = internal_wrench_errors(logs)  # h_Id − h_I, [f; μ] per arm
    figure, axes = style.new_figure(10.2, rows=5, hspace=0.22)
    for i in range(len(names)):
        for k in range(3):
            axes[0].plot(t, desired[:, SPATIAL_SIZE * i + k], color=style.AXIS_COLORS[k],
                         linewidth=style.AXIS_WIDTHS[k],
                         linestyle=style.ARM_STYLES[i % len(style.ARM_STYLES)])
    handles = [style.proxy(color=style.AXIS_COLORS[k], linewidth=style.AXIS_WIDTHS[k],
                           label=f"f_Id,{name}")
               for k, name in enumerate(style.AXIS_NAMES)]
    handles += [style.proxy(color="0.3", linestyle=style.ARM_STYLES[i % len(style.ARM_STYLES)],
                            label=name) for i, name in enumerate(names)]
    style.legend_outside(axes[0], handles=handles)
    axes[0].set_ylabel(style.label("desired internal\nforce", "N"))
    _contact_panels(axes[1], axes[2], scenario, logs, windows, inside)
    force_bounds, moment_bounds = arm_tolerances(scenario, logs, windows)
    for ax, part, bounds, unit, symbol, quantity in (
            (axes[3], slice(0, 3), force_bounds, "N", "Δf_I", "internal force\nerror"),
            (axes[4], slice(ANG, ANG + 3), moment_bounds, "N m", "Δμ_I",
             "internal moment\nerror")):
        norms = [np.linalg.norm(error[:, SPATIAL_SIZE * i:SPATIAL_SIZE * (i + 1)][:, part],
                                axis=1) for i in range(len(names))]
        curves = _with_peaks(_arm_curves(norms, names, symbol, unit),
                             _samples(t, PEAK_WINDOW))
        text = (f"bound {bounds[0]:g} {unit} an arm" if len(set(bounds)) == 1
                else "bounds " + ", ".join(f"{b:g}" for b in bounds) + f" {unit}")
        _log_errors(ax, t, curves, max(bounds), unit, windows, inside, text)
        ax.set_ylabel(style.label(quantity, unit))
    return _finish(figure, axes, scenario, t, windows, "Fig. 4 — internal and external forces")


def _contact_panels(ax, error_ax, scenario, logs, windows, inside) -> None:
    """The contact force against its command with the verdict's band (linear; on a surface
    with friction μ also the friction force's magnitude and μ times the normal force, the
    Coulomb bound it slides at), and the magnitude of its error with the bound (log)."""
    t = logs["time"]
    commanded = commanded_normal_force(scenario, logs)
    actual = contact_normal_force(scenario, logs)
    ax.plot(t, commanded, label="commanded f_ext,c", **style.COMMAND_STYLE)
    ax.plot(t, actual, color=style.AXIS_COLORS[0], label="actual f_ext\n(plant contact)")
    friction = scenario.plant.environment.friction
    if friction > 0:
        ax.plot(t, np.linalg.norm(contact_friction_force(scenario, logs), axis=1),
                color=style.AXIS_COLORS[1], label="friction |f_t|")
        ax.plot(t, friction * np.maximum(actual, 0.0), color=style.AXIS_COLORS[1],
                linestyle=":", label=f"μ f_ext (μ = {friction:g})")
    contact = contact_windows(scenario, t)
    tolerances = draw_contact_bounds(ax, t, commanded, contact, " (judged)")
    ax.set_ylabel(style.label("contact force", "N"))
    style.legend_outside(ax)
    curves = [(np.abs(actual - commanded), {"color": style.AXIS_COLORS[0],
                                            "label": "|f_ext − f_ext,c|"})]
    if len(set(tolerances)) > 1:  # commands of different sizes: each window its own bound
        bound, text = tolerances, "bounds " + ", ".join(f"{b:g}" for b in tolerances) + " N"
    else:
        bound = tolerances[0] if tolerances else None
        text = None if bound is None else f"bound {bound:g} N"
    _log_errors(error_ax, t, curves, bound, "N", contact,
                in_windows(t, contact) if contact else inside, text)
    error_ax.set_ylabel(style.label("contact force\nerror", "N"))


def draw_contact_bounds(ax, t: np.ndarray, commanded: np.ndarray, windows,
                        suffix: str = "") -> list[float]:
    """The contact force verdict's band (:func:`~drake_coop.results.contact_force_tolerance`)
    over each judged window of ``windows`` ((start, end) pairs, s), about the largest command
    there, each bound labelled once (``suffix`` after it); the bound of each window (N)."""
    tolerances, labelled = [], set()
    for start, end in windows:
        reached = (t >= start - 1e-9) & (t <= end + 1e-9)
        command = float(commanded[reached].max()) if reached.any() else 0.0
        tolerance = contact_force_tolerance(command)
        label = f"bound ±{tolerance:g} N{suffix}"
        style.tolerance_band(ax, start, end, command, tolerance,
                             None if label in labelled else label)
        labelled.add(label)
        tolerances.append(tolerance)
    return tolerances


def _samples(t: np.ndarray, duration: float) -> int:
    """How many samples of ``t`` span ``duration`` (at least 1)."""
    return max(1, int(round(duration / np.median(np.diff(t))))) if len(t) > 1 else 1


def peak_envelope(values: np.ndarray, samples: int) -> np.ndarray:
    """The largest of ``values`` over a window of ``samples`` centred on each sample."""
    if samples <= 1 or len(values) == 0:
        return np.asarray(values, dtype=float)
    padded = np.pad(np.asarray(values, dtype=float), (samples // 2, samples - 1 - samples // 2),
                    mode="edge")
    return np.lib.stride_tricks.sliding_window_view(padded, samples).max(axis=1)


def _with_peaks(curves: list, samples: int) -> list:
    """Each curve thin and light, and its peak envelope over ``samples`` on it (a grasp ringing
    near the sampling rate is a band of zigzags; its envelope is the decay a reader follows)."""
    if samples <= 1:
        return curves
    shown = []
    for curve, line in curves:
        shown.append((curve, line | {"alpha": 0.35, "linewidth": 0.7, "label": "_samples"}))
        shown.append((peak_envelope(curve, samples), line | {
            "label": f"{line['label']}\npeak over {PEAK_WINDOW * 1e3:g} ms\n(light: each sample)"}))
    return shown


def _arm_curves(curves: list[np.ndarray], names: list[str], symbol: str, unit: str) -> list:
    """One curve per arm, or one for all when the logs show they are the same curve."""
    same = [style.coincide(curves[0], other, SAME_CURVE) for other in curves[1:]]
    if len(curves) > 1 and all(equal for equal, _ in same):
        largest = max(difference for _, difference in same)
        return [(curves[0], {"color": "k", "label": f"‖{symbol}‖ {' = '.join(names)}\n"
                             f"(differ ≤ {largest:.1e} {unit})"})]
    return [(curve, {"color": style.ARM_COLORS[i % len(style.ARM_COLORS)],
                     "linestyle": style.ARM_STYLES[i % len(style.ARM_STYLES)],
                     "label": f"‖{symbol}‖ {name}"})
            for i, (curve, name) in enumerate(zip(curves, names, strict=True))]


def _log_errors(ax, t, curves, bound, unit, windows, inside, bound_text) -> None:
    """Error magnitudes on a log axis whose floor is set from the judged windows' values (a
    decade below their least, not below FLOOR_SPAN of the bound): each curve, the bound with
    its band over the windows (``bound`` a list: one per window), a legend beside the axes."""
    judged = np.concatenate([curve[inside] for curve, _ in curves]) if inside.any() else \
        np.concatenate([curve for curve, _ in curves])
    bounds = list(bound) if isinstance(bound, (list, tuple)) else ([bound] if bound else [])
    lowest = (min(bounds) if bounds else max(float(np.max(judged, initial=0.0)), 1e-12)) \
        * FLOOR_SPAN
    floor = style.log_floor(judged, lowest)
    ax.set_yscale("log")
    floored = False
    for curve, line in curves:
        floored |= style.plot_floored(ax, t, curve, floor, **line)
    if bound:
        style.acceptance_bound(ax, bound, windows, floor, bound_text)
    top = max(float(np.max([np.max(curve, initial=0.0) for curve, _ in curves])),
              max(bounds, default=0.0))
    # The limits are set here, not autoscaled: a run that ended before any sample would leave
    # only the bound's line in the data, one value, and matplotlib warns of a singular axis.
    ax.set_autoscaley_on(False)
    ax.set_ylim(floor, 10.0 ** np.ceil(np.log10(max(top, floor * 10)) + 1e-12) * 1.5)
    handles, _ = ax.get_legend_handles_labels()
    if floored:
        handles.append(style.floor_handle(floor, unit))
    style.legend_outside(ax, handles=handles)


def _finish(figure, axes, scenario, t, windows, title: str):
    """The time axis, the touchdown line, the judged windows (named under the last axes),
    the fonts and ticks, the title."""
    axes[-1].set_xlabel(style.label("time", "s"))
    if len(t) > 1:
        axes[-1].set_xlim(t[0], t[-1])
    plan = task_plan(scenario)
    if plan is None:
        style.touchdown(axes, scenario.task.motion_end)
        what = "phase"
    else:
        style.segment_boundaries(axes, [(segment.start, segment.name) for segment in plan])
        what = "segment (a sliding one's whole length)"
    style.judged_windows(axes, windows)
    if windows:
        axes[-1].annotate(f"shaded: judged windows, the last {SUMMARY_WINDOW * 1e3:g} ms of each "
                          f"{what}; green: where the verdict's bound lets the error be",
                          (0.0, -0.32), xycoords="axes fraction", fontsize=style.NOTE_SIZE,
                          color="0.3", va="top")
    return style.finish(figure, title)


#: The logged signals of the Lyapunov monitor.
LYAPUNOV_SIGNALS = ("V1", "V2", "V3", "V1_dot", "V2_dot", "V3_dot", "V2_dot_26")


def has_lyapunov(logs) -> bool:
    """True if ``logs`` hold the Lyapunov monitor's signals (a run with ``monitor``)."""
    return all(name in logs for name in LYAPUNOV_SIGNALS)


def figure_lyapunov(result: RunResult):
    """The paper's Lyapunov functions along the run (:mod:`drake_coop.systems.lyapunov_monitor`):
    V₁ (11), V₂ (25) per arm and V₃ (Prop. 2) in J on a log scale (top), and their rates as the
    paper writes them, V̇₂ by (31) and by (26) with the measured Δh_I and V̇₃, in W on a symlog
    scale (bottom). Arms whose curves coincide (checked) are drawn once."""
    scenario, logs = result.scenario, result.logs
    t = logs["time"]
    names = [arm.name for arm in scenario.plant.arms]
    windows = judged_windows(scenario, t)
    figure, axes = style.new_figure(6.4, rows=2, hspace=0.2)
    energy = [("V1", "V₁ (11)", {"color": "#56B4E9", "linewidth": 3.2, "alpha": 0.8}),
              ("V2", "V₂ (25)", {"color": "#D55E00", "linewidth": 1.2, "linestyle": "--"})]
    rates = [("V2_dot", "V̇₂ (31)", {"color": "#56B4E9", "linewidth": 3.2, "alpha": 0.8}),
             ("V2_dot_26", "V̇₂ (26)", {"color": "#D55E00", "linewidth": 1.2,
                                       "linestyle": "--"})]
    floor = 1e-18
    axes[0].set_yscale("log")
    for key, text, line in energy:
        _per_arm(axes[0], t, np.maximum(logs[key], floor), names, text, line)
    axes[0].plot(t, np.maximum(logs["V3"][:, 0], floor), color="k", linewidth=1.2,
                     label="V₃ (Prop. 2)")
    for key, text, line in rates:
        _per_arm(axes[1], t, logs[key], names, text, line)
    axes[1].plot(t, logs["V3_dot"][:, 0], color="k", linewidth=1.2, label="V̇₃")
    axes[1].set_yscale("symlog", linthresh=1e-8)
    gap = float(np.max(np.abs(logs["V2"] - logs["V1"]) / np.maximum(np.abs(logs["V1"]), 1e-30),
                       initial=0.0))
    axes[0].set_ylabel(style.label("V", "J"))
    axes[1].set_ylabel(style.label("dV/dt as the paper\nwrites it", "W"))
    style.legend_outside(axes[0], title=f"V₂ differs from V₁\nby ≤ {gap:.1%}")
    style.legend_outside(axes[1], title="linear below 10⁻⁸ W")
    return _finish(figure, axes, scenario, t, windows,
                   "The paper's Lyapunov functions along the run")


def _per_arm(ax, t, values: np.ndarray, names: list[str], text: str, line: dict) -> None:
    """One logged function per arm (columns of ``values``), drawn once when every arm's is the
    same (checked on the logs)."""
    same = all(style.coincide(values[:, 0], values[:, i], SAME_CURVE)[0]
               for i in range(1, values.shape[1]))
    if same:
        ax.plot(t, values[:, 0], label=f"{text} {' = '.join(names)}", **line)
        return
    for i, name in enumerate(names):
        ax.plot(t, values[:, i], label=f"{text} {name}",
                **(line | {"linestyle": style.ARM_STYLES[i % len(style.ARM_STYLES)]}))


def _turn(commanded: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """The commanded turn about the task axis: the angle of R R0ᵀ, signed along the axis."""
    R = rotation_matrices(commanded.T)
    if not len(R):
        return np.zeros(0)
    relative = R @ R[0].T
    skew = relative - np.transpose(relative, (0, 2, 1))
    vee = 0.5 * np.stack([skew[:, 2, 1], skew[:, 0, 2], skew[:, 1, 0]], axis=1)
    return np.arctan2(vee @ axis, 0.5 * (np.trace(relative, axis1=1, axis2=2) - 1.0))


def _axis_name(axis: np.ndarray) -> str:
    for k, name in enumerate(("x_w", "y_w", "z_w")):
        if abs(abs(axis[k]) - 1.0) < 1e-12:
            return name
    return str(np.round(axis, 3).tolist())


def largest_internal_force_error(logs) -> np.ndarray:
    """‖Δf_I‖ of the arm with the largest one, per sample (N)."""
    internal = internal_wrench_errors(logs)
    arms = internal.shape[1] // SPATIAL_SIZE
    return np.max([np.linalg.norm(internal[:, SPATIAL_SIZE * i:SPATIAL_SIZE * (i + 1)][:, LINEAR],
                                  axis=1) for i in range(arms)], axis=0)
