"""What a sweep's figures call its axes and metrics: a human name and a unit for each dotted
scenario key and each runs.csv column (:func:`key_label`, :func:`metric_label`), and the bound
each metric's verdict holds it to (:func:`metric_bounds`).

A key or a column not in the tables is named by itself, its unit read from its suffix (``_N``,
``_Nm``, ``_m``, ``_rad``, ``_s``, ``_Hz``, ...), so that a figure of any sweep has labels.
"""

import numpy as np

from drake_coop.io.style import label
from drake_coop.results import ACCEPTANCE, contact_force_tolerance, internal_tolerances

#: Dotted scenario keys -> (name, unit; None for a name or a pure number).
KEY_LABELS = {
    "plant.environment.stiffness": ("surface stiffness k_e", "N/m"),
    "plant.environment.damping": ("surface damping", "N s/m"),
    "plant.environment.friction": ("surface friction coefficient", None),
    "plant.ball.mass": ("ball mass", "kg"),
    "plant.ball.radius": ("ball radius", "m"),
    "plant.grasp.translational_stiffness": ("grasp stiffness", "N/m"),
    "plant.grasp.rotational_stiffness": ("grasp rotational stiffness", "N m/rad"),
    "controller": ("controller", None),
    "controller.rate": ("controller rate", "Hz"),
    "controller.contact_force_correction": ("contact-force correction", None),
    "controller.environment_model.stiffness": ("modelled surface stiffness", "N/m"),
    "controller.wrench_rate_feedforward": ("wrench-rate feed-forward", None),
    "faults.sensors.noise_force_N": ("F/T force noise σ", "N"),
    "faults.sensors.noise_moment_Nm": ("F/T moment noise σ", "N m"),
    "faults.actuation.delay_ticks": ("actuation delay", "control ticks"),
    "faults.model.ball_mass_scale": ("modelled / true ball mass", None),
    "task.squeeze_force": ("commanded squeeze", "N"),
    "task.contact_force": ("commanded contact force", "N"),
    "task.touchdown_speed": ("touchdown speed", "m/s"),
    "simulation.duration": ("simulated time", "s"),
    "simulation.log_period": ("log period", "s"),
}

#: runs.csv columns (without a phase's ``free.`` / ``contact.``) -> (name, unit).
METRIC_LABELS = {
    "object_position_error_m": ("object position error ‖Δx_oc‖", "m"),
    "object_orientation_error_rad": ("object orientation error ‖ξ_oc‖", "rad"),
    "internal_force_error_N": ("internal force error ‖Δf_I‖, largest arm", "N"),
    "internal_moment_error_Nm": ("internal moment error ‖Δμ_I‖, largest arm", "N m"),
    "internal_force_commanded_N": ("commanded squeeze", "N"),
    "contact_force_N": ("contact force, largest", "N"),
    "contact_force_min_N": ("contact force, least", "N"),
    "contact_force_commanded_N": ("commanded contact force", "N"),
    "contact_force_error_N": ("contact force error", "N"),
    "closed_loop_spectral_radius": ("spectral radius ρ, initial hold", None),
    "closed_loop_spectral_radius_path": ("spectral radius ρ on the path", None),
    "closed_loop_spectral_radius_end_of_motion": ("spectral radius ρ, end of motion", None),
    "closed_loop_spectral_radius_final": ("spectral radius ρ, final hold", None),
    "simulated_time_s": ("simulated time", "s"),
    "wall_time_s": ("simulator wall time", "s"),
    "real_time_factor": ("real-time factor", None),
    "run_wall_s": ("run wall time", "s"),
}
_PHASES = {"free": "free motion", "contact": "contact phase"}
_SUFFIXES = (("_Nm", "N m"), ("_N", "N"), ("_m", "m"), ("_rad", "rad"), ("_deg", "deg"),
             ("_s", "s"), ("_Hz", "Hz"), ("_hz", "Hz"), ("_kg", "kg"))


def key_name(key: str) -> tuple[str, str | None]:
    """(name, unit) of a dotted scenario key (:data:`KEY_LABELS`, else the key and its
    suffix's unit)."""
    if key in KEY_LABELS:
        return KEY_LABELS[key]
    return key, _suffix_unit(key)


def key_label(key: str) -> str:
    """An axis label for a dotted scenario key: "surface stiffness k_e [N/m]"."""
    return label(*key_name(key))


def metric_name(metric: str) -> tuple[str, str | None]:
    """(name, unit) of a runs.csv column; a phase's column says which phase, judged where."""
    phase, _, name = metric.partition(".")
    if phase in _PHASES and name:
        base, unit = METRIC_LABELS.get(name, (name, _suffix_unit(name)))
        return f"{base}, {_PHASES[phase]}", unit
    if metric == "internal_force_error_N":
        return "internal force error ‖Δf_I‖, largest arm and phase", "N"
    return METRIC_LABELS.get(metric, (metric, _suffix_unit(metric)))


def metric_label(metric: str) -> str:
    """An axis label for a runs.csv column: "contact force, largest, contact phase [N]"."""
    return label(*metric_name(metric))


def _suffix_unit(name: str) -> str | None:
    for suffix, unit in _SUFFIXES:
        if name.endswith(suffix):
            return unit
    return None


def metric_bounds(frame, metric: str, summaries: dict | None = None):
    """The verdict's bound on ``metric`` for each row of ``frame``: (commanded, tolerance),
    arrays of the rows (commanded NaN for an error, which must stay below the tolerance; both
    NaN where no bound is known), or None for a metric no verdict bounds. ``summaries`` maps a
    run id to its summary (for each arm's share of the squeeze)."""
    phase, _, name = metric.partition(".")
    rows = len(frame)
    nothing = np.full(rows, np.nan)
    if metric.startswith("closed_loop_spectral_radius"):
        return nothing, np.ones(rows)
    if phase not in _PHASES:
        phase, name = None, metric
    constant = {"object_position_error_m": ACCEPTANCE.position_m,
                "object_orientation_error_rad": ACCEPTANCE.orientation_rad}
    if name in constant:
        return nothing, np.full(rows, constant[name])
    if phase == "contact" and name in ("contact_force_N", "contact_force_min_N",
                                       "contact_force_error_N"):
        commanded = _column(frame, "contact.contact_force_commanded_N")
        tolerance = np.array([contact_force_tolerance(c) if np.isfinite(c) else np.nan
                              for c in commanded])
        return (nothing if name == "contact_force_error_N" else commanded), tolerance
    if name in ("internal_force_error_N", "internal_moment_error_Nm"):
        moment = name == "internal_moment_error_Nm"
        tolerance = np.array([_internal_tolerance(summaries, run_id, phase, moment)
                              for run_id in frame.get("run_id", [None] * rows)])
        return nothing, tolerance
    return None


def _internal_tolerance(summaries, run_id, phase, moment: bool) -> float:
    """The smallest of the arms' internal force (or moment) bounds of a run, over ``phase`` (or
    both phases), from its summary; NaN without one."""
    summary = (summaries or {}).get(run_id) or {}
    bounds = []
    for name in (phase,) if phase else tuple(_PHASES):
        figures = summary.get(name)
        if figures and "internal_force_commanded_per_arm_N" in figures:
            forces, moments = internal_tolerances(figures["internal_force_commanded_per_arm_N"],
                                                  figures["internal_moment_lever_m"])
            bounds += moments if moment else forces
    return min(bounds) if bounds else np.nan


def _column(frame, name: str) -> np.ndarray:
    if name not in frame:
        return np.full(len(frame), np.nan)
    return np.asarray(frame[name].astype(float).to_numpy(), dtype=float)
