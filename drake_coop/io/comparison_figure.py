"""The figure of ``drake-coop compare``: one cell and one task, each controller overlaid.

:func:`comparison` draws the object's position and orientation errors, the largest internal force
error over the arms (log scales, each with its verdict's bound over the judged windows) and the
contact force against its command (with its band), one line per controller in the colours of
:data:`drake_coop.io.style.CONTROLLER_STYLES` (the paper's cascade black). Each log axis's floor
is set from the judged windows' values of every controller (a decade below the least), so no
controller's steady state sits on it; a transient dip below it is drawn at the floor and marked
▼, and the legend says so.
"""

import numpy as np

from drake_coop.config.scenario import task_plan
from drake_coop.io import style
from drake_coop.io.figures import (
    FLOOR_SPAN,
    arm_tolerances,
    contact_windows,
    draw_contact_bounds,
    in_windows,
    judged_windows,
    largest_internal_force_error,
)
from drake_coop.results import (
    ACCEPTANCE,
    commanded_normal_force,
    contact_normal_force,
    object_errors,
)

#: The file ``drake-coop compare`` writes the figure to, without its extension.
COMPARISON = "comparison"


def comparison(scenario, runs: dict[str, dict[str, np.ndarray]]):
    """The controllers of ``drake-coop compare`` overlaid (the module docstring). ``runs`` maps a
    controller's name to its logs; ``scenario`` is the shared cell and task (the surface, the
    phases)."""
    figure, axes = style.new_figure(9.0, rows=4, hspace=0.2, right=1.95)
    series = {name: _series(scenario, logs) for name, logs in runs.items()}
    longest = max((logs["time"] for logs in runs.values()), key=len, default=np.zeros(0))
    windows = judged_windows(scenario, longest)
    bounds = (ACCEPTANCE.position_m, ACCEPTANCE.orientation_rad,
              max(arm_tolerances(scenario, runs[next(iter(runs))], windows)[0]) if runs else None)
    units = ("m", "rad", "N")
    floored = [False] * 3
    for row in range(3):
        judged = [values[row][in_windows(t, windows)] for t, values in series.values()]
        judged = np.concatenate(judged) if judged else np.zeros(0)
        floor = style.log_floor(judged, bounds[row] * FLOOR_SPAN if bounds[row] else 1e-12)
        axes[row].set_yscale("log")
        for k, (name, (t, values)) in enumerate(series.items()):
            floored[row] |= style.plot_floored(axes[row], t, values[row], floor,
                                               **style.controller_style(name, k))
        if bounds[row]:
            style.acceptance_bound(axes[row], bounds[row], windows, floor,
                                   f"bound {bounds[row]:g} {units[row]}")
        top = max([np.max(values[row], initial=0.0) for _, values in series.values()]
                  + [bounds[row] or 0.0])
        axes[row].set_ylim(floor, 10.0 ** np.ceil(np.log10(max(top, 10 * floor)) + 1e-12) * 1.5)
    _contact(axes[3], scenario, runs, windows)
    axes[0].set_ylabel(style.label("object position\nerror ‖Δx_oc‖", "m"))
    axes[1].set_ylabel(style.label("object orientation\nerror ‖ξ_oc‖", "rad"))
    axes[2].set_ylabel(style.label("internal force error\n‖Δf_I‖, largest arm", "N"))
    axes[3].set_ylabel(style.label("contact force", "N"))
    style.legend_outside(axes[0], handles=[style.proxy(**style.controller_style(name, k))
                                           for k, name in enumerate(series)],
                         title="controller")
    for row in range(3):
        handles = [h for h in axes[row].get_legend_handles_labels()[0]
                   if h.get_gid() == style.BOUND_GID]
        if floored[row]:
            handles.append(style.floor_handle(axes[row].get_ylim()[0], units[row]))
        if row:
            style.legend_outside(axes[row], handles=handles)
        else:
            axes[0].add_artist(axes[0].get_legend())
            style.legend_outside(axes[0], handles=handles, loc="lower left",
                                 bbox_to_anchor=(1.01, 0.0))
    axes[-1].set_xlabel(style.label("time", "s"))
    if len(longest) > 1:
        axes[-1].set_xlim(longest[0], longest[-1])
    plan = task_plan(scenario)
    if plan is None:
        style.touchdown(axes, scenario.task.motion_end)
    else:
        style.segment_boundaries(axes, [(segment.start, segment.name) for segment in plan])
    style.judged_windows(axes, windows)
    return style.finish(figure, "One cell, one task, each controller")


def _series(scenario, logs) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
    """A run's time and its three error magnitudes: ‖Δx_oc‖, ‖ξ_oc‖, the largest ‖Δf_I‖."""
    position_error, rotation_error = object_errors(scenario, logs)
    return logs["time"], (np.linalg.norm(position_error, axis=1),
                          np.linalg.norm(rotation_error, axis=1),
                          largest_internal_force_error(logs))


def _contact(ax, scenario, runs, windows) -> None:
    """Each controller's contact force, the command once (grey, under them), the verdict's band
    over the contact phase's judged window."""
    command_drawn = False
    for k, (name, logs) in enumerate(runs.items()):
        t = logs["time"]
        if not command_drawn:
            commanded = commanded_normal_force(scenario, logs)
            ax.plot(t, commanded, label="commanded", **style.COMMAND_STYLE)
            pressing = contact_windows(scenario, t)
            draw_contact_bounds(ax, t, commanded,
                                [window for window in windows if window in pressing])
            command_drawn = True
        ax.plot(t, contact_normal_force(scenario, logs), **style.controller_style(name, k))
    handles = [h for h in ax.get_legend_handles_labels()[0]
               if h.get_label() == "commanded" or h.get_gid() == style.BAND_GID]
    style.legend_outside(ax, handles=handles)
