"""A run's results: its logs, the figures of merit measured from them, and the verdicts.

Every metric reads the signals that the cell and the task log for every controller
(:mod:`drake_coop.diagrams.scenario_diagram`): the ball's state and contact wrench, the measured
wrenches split into internal wrenches by the diagram's own instrument, and the commands. So the
same numbers mean the same thing under every controller. Per phase (the free motion, ending at
``task.motion_end``; the contact phase, ending at ``simulation.duration``) each figure is the
largest over the phase's last ``SUMMARY_WINDOW`` s, and each verdict says whether the figure meets
its bound in :data:`ACCEPTANCE`.

A task of segments (``task.segments``) is judged per segment instead (:func:`segment_windows`):
over each segment's last ``SUMMARY_WINDOW`` s (the last segment's ends with the run), a segment
that slides over its whole length; ``summary["segments"]`` lists them in order, each with its
name, kind and verdicts, and ``missed`` names the segment and the command
(``slide.tangential_position``).
"""

import dataclasses as dc

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RotationMatrix

from drake_coop.config.controllers import controller_name
from drake_coop.config.plant import arm_description, hand_mount
from drake_coop.config.scenario import SUMMARY_WINDOW, Scenario, task_plan
from drake_coop.config.segments import PlannedSegment
from drake_coop.diagrams.cell import surface_normal
from drake_coop.diagrams.logs import log_table
from drake_coop.math import spatial
from drake_coop.math.signals import POSITION, rotation_matrices
from drake_coop.math.so3 import orientation_error
from drake_coop.math.spatial import (
    ANGULAR,
    BALL_POSITION,
    BALL_QUATERNION,
    DRAKE_LINEAR,
    LINEAR,
    SPATIAL_SIZE,
)
from drake_coop.robots.arm_model import shared_arm_model


@dc.dataclass(frozen=True)
class Acceptance:
    """The bounds a run's figures must meet for its commands to count as met.

    The paper's Section VI claims: motion errors converge, the internal force error converges,
    the contact force reaches its command. As numbers: the object within ``position_m`` and
    ``orientation_rad`` of its commanded pose in both phases; each arm's internal force within
    ``internal_force_fraction`` of *its own* commanded share of the squeeze (at least
    ``internal_force_floor_N``; a fraction of the total squeeze would allow each arm 2 % of its
    share with two arms and 3 % with three), and each arm's internal moment within the same
    fraction of its share times the ball's radius, the moment the share makes at the grasp's
    lever (at least ``internal_moment_floor_Nm``); in the contact phase the
    contact force within ``contact_force_fraction`` of its command (at least
    ``contact_force_floor_N``), sample by sample over the whole window.
    """

    position_m: float = 1e-3
    orientation_rad: float = 1e-3
    internal_force_fraction: float = 0.01
    internal_force_floor_N: float = 0.01
    internal_moment_floor_Nm: float = 0.001
    contact_force_fraction: float = 0.02
    contact_force_floor_N: float = 0.05


ACCEPTANCE = Acceptance()


@dc.dataclass
class RunResult:
    """A finished (or failed) run: its logs, its figures of merit, and how it went."""

    scenario: Scenario
    status: str                      #: "met", "missed" or "failed" (:func:`run_scenario`)
    error: str | None                #: the diagnosis of a failed run
    simulated_time: float            #: s reached
    wall_time: float                 #: s of wall time in the simulator
    #: "time" (N,) and each signal (N, size), by log name (``arm1.state``; as in ``log.npz``)
    logs: dict[str, np.ndarray]
    summary: dict
    replay_html: str | None = None   #: the Meshcat replay of the run, when recorded
    #: wall time (s) by part: ``checks`` (each check before the run, :func:`~drake_coop.stability
    #: .checks.check_before_run`), ``prepare`` (building and checking), ``simulation``,
    #: ``final_hold`` (its radius) and ``logs`` (the logs collected and judged)
    timings: dict = dc.field(default_factory=dict)

    def log_table(self):
        """The logs as a ``pandas.DataFrame``: ``time`` and a column per component of every
        signal, ``arm1.state.q3``, ``ball_state.position.z``... (:mod:`drake_coop.diagrams.logs`
        names them and documents the layouts)."""
        return log_table(self.logs, [arm.name for arm in self.scenario.plant.arms])


def force_commanded_positions(scenario: Scenario, logs: dict[str, np.ndarray]) -> np.ndarray:
    """x_oc,t moved f_c / s_env into the surface (N, 3): where the real surface, a spring of
    ``plant.environment.stiffness``, gives the commanded contact force f_c. The object's
    position error is measured from there (on the surface, f_c = 0, it is x_oc,t itself)."""
    normal = surface_normal(scenario.plant)
    force = -(logs["commanded_contact_wrench"][:, LINEAR] @ normal)
    shift = (force / scenario.plant.environment.stiffness)[:, None] * normal
    return logs["commanded_motion"][:, POSITION] - shift


def object_errors(scenario: Scenario,
                  logs: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(Δx_oc,t, ξ_oc) per sample: the object's position and orientation errors of Fig. 3.

    Δx_oc,t is measured from :func:`force_commanded_positions`, ξ_oc = ξ(R_o, R_oc) of eq. (8);
    the ball's pose comes from its logged state [quaternion; position; ω; v] (Drake's order,
    :mod:`drake_coop.math.spatial`).
    """
    ball = logs["ball_state"]
    position_error = force_commanded_positions(scenario, logs) - ball[:, BALL_POSITION]
    quaternions = ball[:, BALL_QUATERNION]
    quaternions = quaternions / np.linalg.norm(quaternions, axis=1, keepdims=True)
    R_ball = np.array([RotationMatrix(Quaternion(q)).matrix() for q in quaternions])
    R_commanded = rotation_matrices(logs["commanded_motion"].T)
    rotation_error = np.array([orientation_error(R, Rc) for R, Rc in zip(R_ball, R_commanded,
                                                                          strict=True)])
    return position_error.reshape(-1, 3), rotation_error.reshape(-1, 3)


def contact_normal_force(scenario: Scenario, logs: dict[str, np.ndarray]) -> np.ndarray:
    """The actual normal contact force (N) per sample: the plant's contact force on the ball
    along the surface normal, i.e. how hard the ball presses into the surface (the force half of
    the logged [τ; f], Drake's order)."""
    return spatial.normal_contact_force(surface_normal(scenario.plant),
                                        logs["ball_contact_wrench"])


def contact_friction_force(scenario: Scenario, logs: dict[str, np.ndarray]) -> np.ndarray:
    """The friction force on the ball (N, 3; N): the plant's contact force on it along the
    surface, without its normal part (zero on a frictionless surface but for round-off)."""
    return _along_surface(scenario, logs["ball_contact_wrench"][:, DRAKE_LINEAR])


def commanded_normal_force(scenario: Scenario, logs: dict[str, np.ndarray]) -> np.ndarray:
    """The commanded normal contact force (N) per sample (h_ext,c points into the surface)."""
    return spatial.commanded_normal_force(surface_normal(scenario.plant),
                                          logs["commanded_contact_wrench"])


def internal_wrench_errors(logs: dict[str, np.ndarray]) -> np.ndarray:
    """Δh_I = h_Id − h_I of every arm per sample (N, 6n): desired minus measured internal
    wrench (the sign of the paper's Fig. 4; the cascade's own law uses the opposite,
    :mod:`drake_coop.systems.internal_impedance`)."""
    return logs["desired_internal_wrenches"] - logs["internal_wrenches"]


def summarize(scenario: Scenario, logs: dict[str, np.ndarray]) -> dict:
    """The figures of merit and their verdicts: per phase, each the largest over the phase's last
    ``SUMMARY_WINDOW`` s (a phase the run did not reach is None)."""
    times = logs["time"]
    arms = [arm.name for arm in scenario.plant.arms]
    phase_ends = {"free": scenario.task.motion_end, "contact": scenario.simulation.duration}
    summary: dict = {
        "controller": controller_name(scenario.controller),
        "arms": arms,
        "controller_rate_hz": scenario.controller.rate,
        "grasp_stiffness_N_per_m": scenario.plant.grasp.translational_stiffness,
        "summary_window_s": SUMMARY_WINDOW,
        # which faults acted, and the seed that re-creates the random ones
        "faults": {"sensors": scenario.faults.sensors.active(),
                   "actuation": scenario.faults.actuation.active(),
                   "model": scenario.faults.model.active(), "seed": scenario.faults.seed},
    }
    if task_plan(scenario) is not None:
        if len(times):
            summary["joint_limits"] = joint_limits(scenario, logs)
        return summary | {"segments": summarize_segments(scenario, logs)}
    if len(times) == 0:
        return summary | {"free": None, "contact": None}
    summary["joint_limits"] = joint_limits(scenario, logs)
    position_error, rotation_error = object_errors(scenario, logs)
    actual = contact_normal_force(scenario, logs)
    commanded = commanded_normal_force(scenario, logs)
    half_sample = 0.5 * scenario.simulation.log_period  # no sample lost to round-off
    for phase, end in phase_ends.items():
        window = (times >= end - SUMMARY_WINDOW - half_sample) & (times <= end + half_sample)
        # A phase is reached when the last sample is within one log period of its end (a log
        # period that does not divide the duration leaves the last sample short of it).
        reached = times[-1] >= end - scenario.simulation.log_period - half_sample
        if not reached or not window.any():
            summary[phase] = None  # the run ended (failed) before this phase's end
            continue
        figures = {"window_s": [end - SUMMARY_WINDOW, end]} | window_figures(
            scenario, logs, window, position_error, rotation_error, actual, commanded)
        unreached = unreached_commands(scenario, phase, end - SUMMARY_WINDOW)
        figures["unreached_commands"] = unreached
        figures["verdicts"] = phase_verdicts(figures, phase, unreached=unreached)
        summary[phase] = figures
    return summary


def window_figures(scenario: Scenario, logs: dict[str, np.ndarray], window: np.ndarray,
                   position_error: np.ndarray, rotation_error: np.ndarray, actual: np.ndarray,
                   commanded: np.ndarray) -> dict:
    """The figures of merit over the samples ``window`` (a mask): each the largest there."""
    arms = len(scenario.plant.arms)
    internal_error = internal_wrench_errors(logs)
    desired_force = desired_internal_forces(logs)
    return {
        "object_position_error_m": _largest_norm(position_error[window]),
        "object_orientation_error_rad": _largest_norm(rotation_error[window]),
        "internal_force_error_N": [
            _largest_norm(_arm_part(internal_error[window], i)[:, LINEAR])
            for i in range(arms)],
        "internal_moment_error_Nm": [
            _largest_norm(_arm_part(internal_error[window], i)[:, ANGULAR])
            for i in range(arms)],
        "internal_force_commanded_N": float(desired_force[window].min()),
        "internal_force_commanded_per_arm_N": [
            float(np.linalg.norm(_arm_part(logs["desired_internal_wrenches"][window], i)
                                 [:, LINEAR], axis=1).min()) for i in range(arms)],
        "internal_moment_lever_m": scenario.plant.ball.radius,
        "contact_force_N": float(actual[window].max()),
        "contact_force_min_N": float(actual[window].min()),
        "contact_force_commanded_N": float(commanded[window].max()),
        "contact_force_error_N": float(np.abs(actual[window] - commanded[window]).max()),
    }


def segment_windows(scenario: Scenario) -> list[tuple[PlannedSegment, float, float]]:
    """(segment, start, end) of the window each segment of the task is judged over (s): its
    last ``SUMMARY_WINDOW`` s, the whole segment for one that slides; the last segment's ends
    at the end of the run (it holds on)."""
    plan = task_plan(scenario)
    windows = []
    for segment in plan:
        end = scenario.simulation.duration if segment is plan[-1] else segment.end
        start = segment.start if segment.slides else end - SUMMARY_WINDOW
        windows.append((segment, start, end))
    return windows


def tangential_errors(scenario: Scenario, position_error: np.ndarray) -> np.ndarray:
    """The part of the position errors (N, 3) along the surface (N, 3): without their
    component along its normal."""
    return _along_surface(scenario, position_error)


def _along_surface(scenario: Scenario, vectors: np.ndarray) -> np.ndarray:
    """World vectors (N, 3) without their component along the surface's normal (N, 3)."""
    normal = surface_normal(scenario.plant)
    return vectors - (vectors @ normal)[:, None] * normal


def summarize_segments(scenario: Scenario, logs: dict[str, np.ndarray]) -> list[dict]:
    """Every segment's figures and verdicts (:func:`segment_windows`), in order; a segment the
    run did not reach the end of has figures None.

    Beyond the figures of the phases (:func:`window_figures`): ``contact_samples``, the samples
    of the window with a contact force (the plant's, > 0); for a ``free`` segment (off the
    surface at its end) the verdict ``contact_free``, no contact force in the window; for a
    ``contact`` segment the verdict ``contact_force``, sample by sample; for a sliding one
    ``tangential_position_error_m`` and its verdict ``tangential_position`` (within the
    position bound, over the whole segment), and the friction the slide met: ``friction_force_N``
    (the largest friction force, :func:`contact_friction_force`), ``friction_force_mean_N`` and
    ``friction_to_normal`` (the mean of |f_t| / f_n over the window's contact samples: μ while
    the ball slides, less where it sticks; 0 without contact). Friction is the surface's, not
    a command: it is reported, and judged through what it does to the commands."""
    times = logs["time"]
    if len(times) == 0:
        return [{"name": segment.name, "kind": segment.kind, "slides": segment.slides,
                 "figures": None} for segment, _, _ in segment_windows(scenario)]
    position_error, rotation_error = object_errors(scenario, logs)
    actual = contact_normal_force(scenario, logs)
    commanded = commanded_normal_force(scenario, logs)
    tangential = tangential_errors(scenario, position_error)
    friction = np.linalg.norm(contact_friction_force(scenario, logs), axis=1)
    half_sample = 0.5 * scenario.simulation.log_period
    judged = []
    for segment, start, end in segment_windows(scenario):
        entry = {"name": segment.name, "kind": segment.kind, "slides": segment.slides,
                 "time_s": [segment.start, segment.end]}
        window = (times >= start - half_sample) & (times <= end + half_sample)
        reached = times[-1] >= end - scenario.simulation.log_period - half_sample
        if not reached or not window.any():
            judged.append(entry | {"figures": None})
            continue
        figures = {"window_s": [start, end]} | window_figures(
            scenario, logs, window, position_error, rotation_error, actual, commanded)
        figures["contact_samples"] = int(np.count_nonzero(actual[window] > 0))
        figures["samples"] = int(np.count_nonzero(window))
        if segment.slides:
            figures["tangential_position_error_m"] = _largest_norm(tangential[window])
            figures |= _friction_figures(friction[window], actual[window])
        unreached = [name for name, (changes, ramp_end) in {
            "internal_force": (segment.squeeze_to != segment.squeeze_from,
                               segment.squeeze_ramp_end),
            "internal_moment": (segment.squeeze_to != segment.squeeze_from,
                                segment.squeeze_ramp_end),
            "contact_force": (segment.contact_to != segment.contact_from,
                              segment.contact_ramp_end)}.items()
            if changes and ramp_end > start + 1e-9]
        figures["unreached_commands"] = unreached
        figures["verdicts"] = segment_verdicts(figures, segment, unreached=unreached)
        judged.append(entry | {"figures": figures})
    return judged


def _friction_figures(friction: np.ndarray, normal: np.ndarray) -> dict:
    """The friction figures of a slide's window (:func:`summarize_segments`) from the friction
    force's magnitude and the normal force at each of its samples (N)."""
    pressed = normal > 0
    return {"friction_force_N": float(friction.max()),
            "friction_force_mean_N": float(friction[pressed].mean()) if pressed.any() else 0.0,
            "friction_to_normal": (float(np.mean(friction[pressed] / normal[pressed]))
                                   if pressed.any() else 0.0)}


def segment_verdicts(figures: dict, segment: PlannedSegment,
                     acceptance: Acceptance = ACCEPTANCE, unreached: list[str] = ()) -> dict:
    """Whether one segment's figures meet ``acceptance`` (:func:`summarize_segments`): the
    verdicts of :func:`phase_verdicts` (the contact force for a ``contact`` segment), and
    ``contact_free`` for a ``free`` one and ``tangential_position`` for one that slides."""
    verdicts = phase_verdicts(figures, "contact" if segment.kind == "contact" else "free",
                              acceptance, unreached)
    del verdicts["met"]
    if segment.kind == "free":
        verdicts["contact_free"] = figures["contact_force_N"] < acceptance.contact_force_floor_N
    if segment.slides:
        verdicts["tangential_position"] = (figures["tangential_position_error_m"]
                                           < acceptance.position_m)
    verdicts["met"] = all(verdicts.values())
    return verdicts


def joint_limits(scenario: Scenario, logs: dict[str, np.ndarray]) -> dict:
    """Per arm, how near its joints came to their limits over the whole run, at the logged
    samples: the least margin to a position limit (rad; < 0: beyond it) and its joint, the
    largest speed as a fraction of the joint's velocity limit and its joint, and ``within``
    (every joint inside both). The limits are the arm's model file's."""
    report = {}
    for arm in scenario.plant.arms:
        model = shared_arm_model(arm.base_pose.GetDeterministicValue(), scenario.plant.gravity,
                                 description=arm_description(scenario.plant, arm),
                                 hand=hand_mount(scenario.plant, arm))
        n = model.num_joints
        state = logs.get(f"{arm.name}.state")
        if state is None or len(state) == 0:
            continue
        q, v = state[:, :n], state[:, n:2 * n]
        margins = np.minimum(q - model.position_lower_limits, model.position_upper_limits - q)
        speeds = np.abs(v) / model.velocity_limits
        position_joint = int(np.argmin(margins.min(axis=0)))
        velocity_joint = int(np.argmax(speeds.max(axis=0)))
        margin, speed = float(margins.min()), float(speeds.max())
        first = int(np.argmax(margins[:, position_joint] < 0)) if margin < 0 else None
        report[arm.name] = {
            "position_margin_rad": margin,
            "position_joint": model.joint_names[position_joint],
            "beyond_position_limit_at_s": None if first is None else float(logs["time"][first]),
            "velocity_fraction": speed,
            "velocity_joint": model.joint_names[velocity_joint],
            "within": bool(margin >= 0 and speed <= 1),
        }
    return report


def unreached_commands(scenario: Scenario, phase: str, window_start: float) -> list[str]:
    """The commands of ``phase`` still ramping when its judged window starts at
    ``window_start`` (a run too short for its task, a squeeze ramped up until the end of the
    motion): their final values were never commanded there, so they cannot have been met."""
    task = scenario.task
    ramps = {"internal_force": (task.squeeze_force, task.squeeze_end),
             "internal_moment": (task.squeeze_force, task.squeeze_end)}
    if phase == "contact":
        ramps["contact_force"] = (task.contact_force, task.contact_end)
    return [name for name, (value, end) in ramps.items()
            if value > 0 and end > window_start + 1e-9]


def phase_verdicts(figures: dict, phase: str, acceptance: Acceptance = ACCEPTANCE,
                   unreached: list[str] = ()) -> dict:
    """Whether one phase's figures meet ``acceptance``: a bool per command, and ``met``.

    The contact force is judged in the contact phase only (in the free phase the ball lands at
    its end, where no force is commanded). A command in ``unreached`` (still ramping over the
    window, :func:`unreached_commands`) is not met, whatever its error.
    """
    force_tolerances, moment_tolerances = internal_tolerances(
        figures["internal_force_commanded_per_arm_N"], figures["internal_moment_lever_m"],
        acceptance)
    verdicts = {
        "object_position": figures["object_position_error_m"] < acceptance.position_m,
        "object_orientation": figures["object_orientation_error_rad"] < acceptance.orientation_rad,
        "internal_force": all(error < tolerance for error, tolerance in zip(
            figures["internal_force_error_N"], force_tolerances, strict=True)),
        "internal_moment": all(error < tolerance for error, tolerance in zip(
            figures["internal_moment_error_Nm"], moment_tolerances, strict=True)),
    }
    if phase == "contact":
        tolerance = contact_force_tolerance(figures["contact_force_commanded_N"], acceptance)
        verdicts["contact_force"] = figures["contact_force_error_N"] < tolerance
    verdicts = {name: bool(value) and name not in unreached for name, value in verdicts.items()}
    verdicts["met"] = all(verdicts.values())
    return verdicts


def internal_tolerances(shares: list[float], lever: float,
                        acceptance: Acceptance = ACCEPTANCE) -> tuple[list[float], list[float]]:
    """The bounds of each arm's internal force error (N) and internal moment error (N m) in
    :func:`phase_verdicts`, given each arm's commanded share of the squeeze (N) and the
    moment's lever (m, the ball's radius)."""
    fraction = acceptance.internal_force_fraction
    forces = [max(fraction * share, acceptance.internal_force_floor_N) for share in shares]
    moments = [max(fraction * share * lever, acceptance.internal_moment_floor_Nm)
               for share in shares]
    return forces, moments


def contact_force_tolerance(commanded: float, acceptance: Acceptance = ACCEPTANCE) -> float:
    """The bound of the contact force error (N) in :func:`phase_verdicts` for a commanded
    contact force ``commanded`` (N)."""
    return max(acceptance.contact_force_fraction * commanded, acceptance.contact_force_floor_N)


def commands_met(summary: dict) -> bool:
    """True when the run reached the end of both phases and every verdict in both is met."""
    return not missed_commands(summary)


def missed_commands(summary: dict) -> list[str]:
    """What was not met, as ``phase.command`` (``phase`` alone: the run did not reach its end;
    for a task of segments, ``segment.command``), and the joint limits passed."""
    missed = []
    phases = [(phase, summary.get(phase)) for phase in ("free", "contact")]
    if "segments" in summary:  # a task of segments: each judged as a phase, by its name
        phases = [(segment["name"], segment["figures"]) for segment in summary["segments"]]
    for phase, figures in phases:
        if figures is None:
            missed.append(f"{phase} (not reached)")
            continue
        unreached = figures.get("unreached_commands", [])
        missed += [f"{phase}.{name}" + (" (not reached: still ramping in the judged window)"
                                        if name in unreached else "")
                   for name, met in figures["verdicts"].items() if name != "met" and not met]
    for arm, limits in (summary.get("joint_limits") or {}).items():
        if limits["position_margin_rad"] < 0:
            missed.append(f"joint_limits.{arm} (joint {limits['position_joint']!r} beyond its "
                          f"position limit by {-limits['position_margin_rad']:.3g} rad from "
                          f"t = {limits['beyond_position_limit_at_s']:.4g} s)")
        if limits["velocity_fraction"] > 1:
            missed.append(f"joint_limits.{arm} (joint {limits['velocity_joint']!r} at "
                          f"{limits['velocity_fraction']:.3g} x its velocity limit)")
    return missed


def desired_internal_forces(logs: dict[str, np.ndarray]) -> np.ndarray:
    """The total commanded squeeze (N) per sample: Σ_i ‖f_Iid‖ of the logged desired internal
    wrenches (the squeeze the controllers were given, whatever ``task.squeeze_force`` says)."""
    desired = logs["desired_internal_wrenches"]
    arms = desired.shape[1] // SPATIAL_SIZE
    return sum(np.linalg.norm(_arm_part(desired, i)[:, LINEAR], axis=1) for i in range(arms))


def _arm_part(stacked: np.ndarray, arm: int) -> np.ndarray:
    """Arm ``arm``'s wrench (N, 6, [f; μ]) of stacked per-arm wrenches (N, 6n)."""
    return stacked[:, SPATIAL_SIZE * arm:SPATIAL_SIZE * (arm + 1)]


def _largest_norm(vectors: np.ndarray) -> float:
    return float(np.linalg.norm(vectors, axis=1).max())
