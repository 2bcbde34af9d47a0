"""The paper's Fig. 3 and Fig. 4, drawn from a run's logged signals.

Each function takes a :class:`~drake_coop.results.RunResult` and returns a matplotlib ``Figure``
built with the object API (no pyplot state, no backend switched), so it works in scripts and
tests alike; saving is the caller's job (:func:`save_figures`). In Jupyter a returned (or
``display``-ed) ``Figure`` is drawn as an image by the inline backend's formatters, which are
registered by ``%matplotlib inline`` (or by importing pyplot under the inline backend), not by
this module: without them the cell shows ``<Figure size 700x900 with 4 Axes>`` as text. The
notebooks start with ``%matplotlib inline``; ``tests/package/test_notebooks.py`` fails a cell that
makes a figure and shows no image.
"""

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from drake_coop.math.signals import rotation_matrices
from drake_coop.math.spatial import ANG, LINEAR, SPATIAL_SIZE
from drake_coop.results import (
    RunResult,
    commanded_normal_force,
    contact_normal_force,
    internal_wrench_errors,
    object_errors,
)

_AXES = ("x", "y", "z")


def _finish(figure, axes, result: RunResult, title: str):
    """Time axis, legends, grid, the contact line at the end of the free motion, and the title."""
    axes[-1].set_xlabel("time (s)")
    for ax in axes:
        ax.legend(loc="best", fontsize=8)
        ax.axvline(result.scenario.task.motion_end, color="k", linewidth=1.0)
        ax.grid(True, alpha=0.3)
    figure.suptitle(title)
    _fixed_margins(figure)
    return figure


def _fixed_margins(figure) -> None:
    """Margins in inches fitted once to these figures' labels (two-line y labels, a title):
    ``tight_layout`` measured every text for each figure, a third of the time a run spends on
    its figures."""
    width, height = figure.get_size_inches()
    figure.subplots_adjust(left=1.3 / width, right=1.0 - 0.2 / width, bottom=0.5 / height,
                           top=1.0 - 0.45 / height, hspace=0.12)


def figure_3(result: RunResult):
    """Object position and orientation: commanded trajectories (top), motion errors (bottom)."""
    logs = result.logs
    t = logs["time"]
    commanded = logs["commanded_motion"]
    R = rotation_matrices(commanded.T)
    R0 = R[0] if len(R) else np.eye(3)
    axis = np.asarray(result.scenario.task.rotation_axis, dtype=float)
    axis /= np.linalg.norm(axis)
    # The commanded turn about the task axis: the angle of R R0ᵀ, signed along the axis.
    turn = np.array([np.arctan2(0.5 * axis @ _vee(Rk @ R0.T - R0 @ Rk.T),
                                0.5 * (np.trace(Rk @ R0.T) - 1.0)) for Rk in R])
    position_error, rotation_error = object_errors(result.scenario, logs)
    figure = Figure(figsize=(7, 9))
    axes = figure.subplots(4, 1, sharex=True)
    for k in range(3):
        axes[0].plot(t, commanded[:, k], label=f"$x_{{oc,{_AXES[k]}}}$")
        axes[2].plot(t, position_error[:, k] * 1e3, label=fr"$\Delta x_{{oc,{_AXES[k]}}}$")
        axes[3].plot(t, rotation_error[:, k] * 1e3, label=fr"$\xi_{{oc,{_AXES[k]}}}$")
    axes[1].plot(t, np.degrees(turn), label=r"$x_{oc,\theta}$ about " + _axis_name(axis))
    axes[0].set_ylabel("position (m)")
    axes[1].set_ylabel("orientation (deg)")
    axes[2].set_ylabel("position error (mm)")
    axes[3].set_ylabel("orientation error (mrad)")
    return _finish(figure, axes, result,
                   "Fig. 3 — commanded object motion and object motion errors")


def figure_4(result: RunResult, arm: int = 0):
    """Internal and external forces: desired (top), arm ``arm``'s internal errors, contact."""
    logs = result.logs
    t = logs["time"]
    name = result.scenario.plant.arms[arm].name
    arm_part = slice(SPATIAL_SIZE * arm, SPATIAL_SIZE * (arm + 1))
    desired = logs["desired_internal_wrenches"][:, arm_part]
    error = internal_wrench_errors(logs)[:, arm_part]  # h_Id − h_I, [f; μ]
    figure = Figure(figsize=(7, 9))
    axes = figure.subplots(4, 1, sharex=True)
    for k in range(3):
        x = _AXES[k]
        axes[0].plot(t, desired[:, k], label=fr"$f_{{Id,{x}}}$ {name}")
        axes[2].plot(t, error[:, k], label=fr"$f_{{Id,{x}}} - f_{{I,{x}}}$")
        axes[3].plot(t, error[:, ANG + k], label=fr"$\mu_{{Id,{x}}} - \mu_{{I,{x}}}$")
    axes[1].plot(t, commanded_normal_force(result.scenario, logs), "--",
                 label="commanded $f_{ext,c}$")
    axes[1].plot(t, contact_normal_force(result.scenario, logs),
                 label="actual $f_{ext}$ (plant contact)")
    axes[0].set_ylabel("desired internal\nforce (N)")
    axes[1].set_ylabel("contact force (N)")
    axes[2].set_ylabel(f"internal force\nerror {name} (N)")
    axes[3].set_ylabel(f"internal moment\nerror {name} (N m)")
    return _finish(figure, axes, result, "Fig. 4 — internal and external forces")


def save_figures(result: RunResult, folder: Path) -> list[Path]:
    """Write fig3_object_motion.png and fig4_forces.png into ``folder``."""
    paths = []
    for name, make in (("fig3_object_motion.png", figure_3), ("fig4_forces.png", figure_4)):
        figure = make(result)
        path = Path(folder) / name
        figure.savefig(path, dpi=110)
        paths.append(path)
    return paths


#: The file :func:`figure_lyapunov` is saved as (by :mod:`drake_coop.io.folders`, when the logs
#: hold the Lyapunov monitor's signals).
LYAPUNOV_FIGURE = "fig_lyapunov.png"


def has_lyapunov(logs) -> bool:
    """True if ``logs`` hold the Lyapunov monitor's signals (a run with ``monitor``)."""
    return all(name in logs for name in ("V1", "V2", "V3", "V1_dot", "V2_dot", "V3_dot",
                                         "V2_dot_26"))


def figure_lyapunov(result: RunResult):
    """The paper's Lyapunov functions along the run (:mod:`drake_coop.systems.lyapunov_monitor`):
    V₁ (11), V₂ (25) per arm and V₃ (Prop. 2), log scale (top), and their rates as the paper
    writes them, V̇₂ by (31) and by (26) with the measured Δh_I, symlog scale (bottom)."""
    logs = result.logs
    t = logs["time"]
    names = [arm.name for arm in result.scenario.plant.arms]
    figure = Figure(figsize=(7, 7))
    axes = figure.subplots(2, 1, sharex=True)
    floor = 1e-18
    for i, name in enumerate(names):
        axes[0].semilogy(t, np.maximum(logs["V1"][:, i], floor), color=f"C{i}", linestyle=":",
                         label=f"$V_1$ {name}")
        axes[0].semilogy(t, np.maximum(logs["V2"][:, i], floor), color=f"C{i}",
                         label=f"$V_2$ {name}")
        axes[1].plot(t, logs["V2_dot"][:, i], color=f"C{i}", label=fr"$\dot V_2$ (31) {name}")
        axes[1].plot(t, logs["V2_dot_26"][:, i], color=f"C{i}", linestyle="--",
                     label=fr"$\dot V_2$ (26) {name}")
    axes[0].semilogy(t, np.maximum(logs["V3"][:, 0], floor), color="k", label="$V_3$")
    axes[1].plot(t, logs["V3_dot"][:, 0], color="k", label=r"$\dot V_3$")
    axes[1].set_yscale("symlog", linthresh=1e-8)
    axes[0].set_ylabel("V")
    axes[1].set_ylabel("dV/dt as the paper\nwrites it")
    return _finish(figure, axes, result, "The paper's Lyapunov functions along the run")


def _vee(skew_matrix: np.ndarray) -> np.ndarray:
    return np.array([skew_matrix[2, 1], skew_matrix[0, 2], skew_matrix[1, 0]])


def _axis_name(axis: np.ndarray) -> str:
    for k, name in enumerate(("$x_w$", "$y_w$", "$z_w$")):
        if abs(abs(axis[k]) - 1.0) < 1e-12:
            return name
    return str(np.round(axis, 3).tolist())


def comparison(scenario, runs: dict[str, dict[str, np.ndarray]]) -> Figure:
    """The controllers of ``drake-coop compare`` overlaid: the object's position and orientation
    errors, the largest internal force error over the arms, and the contact force against its
    command. ``runs`` maps a controller's name to its logs; ``scenario`` is the shared cell
    and task (for the surface and the phase boundary)."""
    figure = Figure(figsize=(8, 10))
    axes = figure.subplots(4, 1, sharex=True)
    command_drawn = False
    for k, (name, logs) in enumerate(runs.items()):
        style = {"label": name, "linestyle": ("-", "--", "-.", ":")[k % 4],
                 "color": f"C{k % 10}"}
        t = logs["time"]
        position_error, rotation_error = object_errors(scenario, logs)
        internal = internal_wrench_errors(logs)
        arms = internal.shape[1] // SPATIAL_SIZE
        internal_force = np.max([
            np.linalg.norm(internal[:, SPATIAL_SIZE * i:SPATIAL_SIZE * (i + 1)][:, LINEAR], axis=1)
            for i in range(arms)], axis=0)
        axes[0].semilogy(t, np.maximum(np.linalg.norm(position_error, axis=1), 1e-9), **style)
        axes[1].semilogy(t, np.maximum(np.linalg.norm(rotation_error, axis=1), 1e-9), **style)
        axes[2].semilogy(t, np.maximum(internal_force, 1e-6), **style)
        if not command_drawn:
            axes[3].plot(t, commanded_normal_force(scenario, logs), color="k", linewidth=3,
                         alpha=0.3, label="commanded")
            command_drawn = True
        axes[3].plot(t, contact_normal_force(scenario, logs), **style)
    axes[0].set_ylabel("object position\nerror (m)")
    axes[1].set_ylabel("object orientation\nerror (rad)")
    axes[2].set_ylabel("internal force error\n(largest arm, N)")
    axes[3].set_ylabel("contact force (N)")
    axes[-1].set_xlabel("time (s)")
    for ax in axes:
        ax.axvline(scenario.task.motion_end, color="k", linewidth=1.0)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    axes[3].legend(loc="best", fontsize=8)
    figure.suptitle("One cell, one task, each controller")
    _fixed_margins(figure)
    return figure
