"""Run a scenario, measure it, and write its results atomically.

:func:`run_scenario` builds the cooperative diagram, simulates it with Drake's ``Simulator``
(configured from the plant's modes, :mod:`drake_coop.integration`), and returns the logged
signals and the summary figures. A run that fails (a non-finite signal, a torque beyond its limit
for too long, a diverging integrator) keeps what was logged up to then and is marked ``failed``
with the diagnosis. :func:`write_results` writes ``log.npz``, ``summary.json``, ``scenario.yaml``
and the figures into a temporary folder beside the target and renames it into place only when
all is written, so no half-written result folder ever exists.
"""

import collections
import copy
import dataclasses as dc
import json
import math
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.common.schema import Transform
from pydrake.math import RotationMatrix
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from drake_coop.analysis import closed_loop_multipliers, initial_spectral_radius, spectral_radius
from drake_coop.diagrams.cooperative_controller import (
    CooperativeDiagram,
    build_cooperative_diagram,
)
from drake_coop.errors import ConfigError
from drake_coop.integration import grasp_simulator_config
from drake_coop.scenario import Scenario, scenario_yaml
from drake_coop.signals import motion_pose, rotation_matrices
from drake_coop.so3 import orientation_error

#: Figures are the largest over this window at the end of each phase (s).
SUMMARY_WINDOW = 0.05
#: Simulated time per Simulator.AdvanceTo call (s), the progress granularity.
PROGRESS_CHUNK = 0.01
#: A failed run is diagnosed at a snapshot of the diagram taken every SNAPSHOT_PERIOD (s),
#: the older of the last two: 50–100 ms before the failure. (A context clone costs about 0.75 ms.)
SNAPSHOT_PERIOD = 0.05


@dc.dataclass
class RunResult:
    """A finished (or failed) run: its logs, its figures of merit, and how it went."""

    scenario: Scenario
    status: str                      #: "ok" or "failed"
    error: str | None                #: the diagnosis of a failed run
    simulated_time: float            #: s reached
    wall_time: float                 #: s of wall time in the simulator
    logs: dict[str, np.ndarray]      #: "time" (N,) and each signal (N, size)
    summary: dict
    replay_html: str | None = None   #: the Meshcat replay of the run, when recorded


def run_scenario(scenario: Scenario, progress: bool = False,
                 analyze_final_hold: bool = True, meshcat=None,
                 record: bool = False, check_end_of_motion: bool = True) -> RunResult:
    """Build and simulate ``scenario``; ``progress`` shows a progress bar on stderr.

    Raises :class:`~drake_coop.errors.ConfigError` (before simulating) on bad input, including a
    sampled closed loop that is unstable at the start or, with ``check_end_of_motion``, held
    at the end of the commanded motion (:func:`check_end_of_motion_stable`). With
    ``analyze_final_hold`` the summary also holds the loop's spectral radius at the end of the
    run (in contact, commands constant).
    With a ``meshcat`` the run is drawn there live; with ``record`` (a Meshcat of its own if none
    is given) it is also recorded, and ``replay_html`` holds the self-contained replay.
    """
    if record and meshcat is None:
        from pydrake.geometry import Meshcat

        meshcat = Meshcat()
    built = build_cooperative_diagram(scenario, meshcat=meshcat)
    period = 1.0 / scenario.controller.rate
    simulator_config = grasp_simulator_config(
        built.diagram, period, scenario.simulation.integration_scheme)
    radius = check_closed_loop_stable(built, period, simulator_config)
    end_radius = check_end_of_motion_stable(built, period) if check_end_of_motion else None
    simulator = Simulator(built.diagram)
    ApplySimulatorConfig(simulator_config, simulator)
    duration = scenario.simulation.duration
    bar = _progress_bar(duration) if progress else None
    status, error = "ok", None
    if record:
        built.visualizer.StartRecording(False)
    start = time.perf_counter()
    snapshots = collections.deque(maxlen=2)  # contexts at recent ticks, for a diagnosis
    chunks_per_snapshot = max(1, round(SNAPSHOT_PERIOD / PROGRESS_CHUNK))
    try:
        simulator.Initialize()
        t = 0.0
        chunk = 0
        while t < duration - 1e-12:
            if chunk % chunks_per_snapshot == 0:
                snapshots.append(simulator.get_context().Clone())
            chunk += 1
            t = min(duration, t + PROGRESS_CHUNK)
            simulator.AdvanceTo(t)
            if bar is not None:
                bar.update(round(simulator.get_context().get_time() * 1000) - bar.n)
    except (RuntimeError, ValueError, ArithmeticError) as failure:
        status = "failed"
        error = f"{type(failure).__name__}: {failure}"
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - start
    if status == "failed" and snapshots:
        error += " — " + _diagnose_loop(built, snapshots[0], period, simulator_config)
    context = simulator.get_context()
    replay = None
    if record:
        built.visualizer.StopRecording()
        built.visualizer.PublishRecording()
        replay = meshcat.StaticHtml()
    # The loop at the end of the task (commands constant, in contact): a fixed point again.
    final_radius = None
    if status == "ok" and analyze_final_hold:
        final_radius = spectral_radius(
            closed_loop_multipliers(built.diagram, context, period, simulator_config))
    logs = _collect_logs(built, context)
    summary = summarize(scenario, logs)
    reached = float(context.get_time())
    summary.update(
        status=status, error=error, simulated_time_s=reached, wall_time_s=wall,
        real_time_factor=reached / wall if wall > 0 else math.nan,
        closed_loop_spectral_radius=radius,
        closed_loop_spectral_radius_end_of_motion=end_radius,
        closed_loop_spectral_radius_final=final_radius,
        integrator={"scheme": simulator_config.integration_scheme,
                    "step_s": simulator_config.max_step_size,
                    "error_control": simulator_config.use_error_control},
    )
    return RunResult(scenario, status, error, reached, wall, logs, summary, replay)


def check_closed_loop_stable(built: CooperativeDiagram, period: float,
                             simulator_config) -> float:
    """The closed loop's spectral radius at the start; ConfigError if it is not below 1.

    :mod:`drake_coop.analysis`: the multipliers of one control period at the initial hold. A
    lightly damped stiff grasp makes the sampled wrench feed-forward of eq. (6) unstable
    (ρ = 1.06 at 1e6 N/m, ζ = 0.05, 1 kHz), which a run would only show as a torque blow-up.
    """
    radius = initial_spectral_radius(built.diagram, period, simulator_config)
    if not radius < 1.0:
        grasp = built.scenario.plant.grasp
        raise ConfigError(
            f"the sampled closed loop is unstable at the initial hold: one-tick spectral radius "
            f"{radius:.4f}, must be < 1 (plant.grasp.translational_stiffness = "
            f"{grasp.translational_stiffness:g} N/m, plant.grasp.damping_ratio = "
            f"{grasp.damping_ratio:g}, controller.rate = {built.scenario.controller.rate:g} Hz);"
            f" a better damped or softer grasp, or a faster controller, is needed")
    return radius


def check_end_of_motion_stable(built: CooperativeDiagram, period: float) -> float:
    """The closed loop's spectral radius held at the end of the commanded motion; ConfigError
    if it is not below 1.

    The internal impedance is tuned once, at the start (eq. (22)), and its D_i, S_i, B_i are
    fixed in the world frame; after the object has turned, they no longer fit the arms, and a
    stiff grasp's sampled loop can turn unstable there although it is stable at the start. (Three
    arms on 1e6 N/m sensors after the paper's 20° turn: ρ = 1.131 with the tuning of the start,
    0.991 re-tuned at that pose.) This builds the cell at rest at x_oc(motion_end), with the
    run's own tuning, and computes ρ there (:mod:`drake_coop.analysis`), about 0.5 s.
    """
    scenario = built.scenario
    context = built.task.CreateDefaultContext()
    context.SetTime(scenario.task.motion_end)
    X_WO = motion_pose(built.task.GetOutputPort("commanded_motion").Eval(context))
    held = copy.deepcopy(scenario)
    held.plant.ball.initial_pose = Transform(X_WO)
    held.task.final_position = list(X_WO.translation())
    held.task.rotation_deg = 0.0
    held.task.squeeze_force = 0.0
    held.task.contact_force = 0.0
    tuning = [(impedance.inertia, impedance.stiffness, impedance.damping)
              for impedance in built.internal_impedances]
    hold = build_cooperative_diagram(held, internal_tuning=tuning)
    radius = initial_spectral_radius(hold.diagram, period, grasp_simulator_config(
        hold.diagram, period, held.simulation.integration_scheme))
    if not radius < 1.0:
        grasp = scenario.plant.grasp
        raise ConfigError(
            f"the sampled closed loop is unstable at the end of the commanded motion "
            f"(t = {scenario.task.motion_end:g} s): one-tick spectral radius {radius:.4f}, must "
            f"be < 1; the internal impedance, tuned at the start (eq. (22)), no longer fits the "
            f"arms there (plant.grasp.translational_stiffness = "
            f"{grasp.translational_stiffness:g} N/m, plant.grasp.damping_ratio = "
            f"{grasp.damping_ratio:g}, controller.rate = {scenario.controller.rate:g} Hz, "
            f"task.rotation_deg = {scenario.task.rotation_deg:g}); a softer or better damped "
            f"grasp, a faster controller or a smaller turn is needed")
    return radius


#: Spectral radii this close to 1 are called marginal, neither stable nor unstable.
MARGINAL = 1e-3


def _diagnose_loop(built: CooperativeDiagram, snapshot, period: float, simulator_config) -> str:
    """Whether the sampled closed loop was unstable shortly before a failure, in words."""
    radius = spectral_radius(
        closed_loop_multipliers(built.diagram, snapshot, period, simulator_config))
    verdict = ("unstable" if radius > 1.0 + MARGINAL else
               "marginal (a saturated or neutral mode)" if radius > 1.0 - MARGINAL else "stable")
    return (f"the sampled closed loop was {verdict} at t = {snapshot.get_time():.3g} s "
            f"(one-tick spectral radius {radius:.4f})")


def _progress_bar(duration: float):
    from tqdm import tqdm

    return tqdm(total=round(duration * 1000), unit="ms", desc="simulating", leave=False)


def _collect_logs(built: CooperativeDiagram, context) -> dict[str, np.ndarray]:
    logs = {}
    for name, logger in built.loggers.items():
        log = logger.FindLog(context)
        logs.setdefault("time", log.sample_times().copy())
        logs[name] = log.data().T.copy()
    n = min(len(data) for data in logs.values())  # a failed run may leave one sample short
    return {name: data[:n] for name, data in logs.items()}


def object_errors(logs: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(Δx_oc,t, ξ_oc) per sample: the object's position and orientation errors of Fig. 3.

    Measured from the commanded pose moved by the commanded contact force into the surface
    (``force_commanded_motion``, see :mod:`drake_coop.systems.external_impedance`); the ball's
    pose comes from its logged state [quaternion; position; ...].
    """
    commanded = logs["force_commanded_motion"]
    ball = logs["ball_state"]
    position_error = commanded[:, :3] - ball[:, 4:7]
    quaternions = ball[:, :4] / np.linalg.norm(ball[:, :4], axis=1, keepdims=True)
    R_ball = np.array([RotationMatrix(Quaternion(q)).matrix() for q in quaternions])
    R_commanded = rotation_matrices(commanded.T)
    rotation_error = np.array([orientation_error(R, Rc) for R, Rc in zip(R_ball, R_commanded,
                                                                          strict=True)])
    return position_error, rotation_error


def contact_normal_force(logs: dict[str, np.ndarray]) -> np.ndarray:
    """The actual normal contact force (N) per sample: the plant's contact force on the ball
    along the surface normal (+z), i.e. how hard the ball presses into the surface."""
    return logs["ball_contact_wrench"][:, 5]


def commanded_normal_force(logs: dict[str, np.ndarray]) -> np.ndarray:
    """The commanded normal contact force (N) per sample."""
    return -logs["commanded_contact_wrench"][:, 2]


def summarize(scenario: Scenario, logs: dict[str, np.ndarray]) -> dict:
    """The figures of merit: per phase, each the largest over the phase's last 50 ms."""
    times = logs["time"]
    arms = [arm.name for arm in scenario.plant.arms]
    phase_ends = {"free": scenario.task.motion_end, "contact": scenario.simulation.duration}
    summary: dict = {
        "arms": arms,
        "controller_rate_hz": scenario.controller.rate,
        "grasp_stiffness_N_per_m": scenario.plant.grasp.translational_stiffness,
        "summary_window_s": SUMMARY_WINDOW,
    }
    if len(times) == 0:
        return summary
    position_error, rotation_error = object_errors(logs)
    internal_error = logs["desired_internal_wrenches"] - logs["internal_wrenches"]
    actual, commanded = contact_normal_force(logs), commanded_normal_force(logs)
    for phase, end in phase_ends.items():
        window = (times >= end - SUMMARY_WINDOW - 1e-9) & (times <= end + 1e-9)
        if times[-1] < end - 1e-9 or not window.any():
            summary[phase] = None  # the run ended (failed) before this phase's end
            continue
        summary[phase] = {
            "window_s": [end - SUMMARY_WINDOW, end],
            "object_position_error_m": _largest_norm(position_error[window]),
            "object_orientation_error_rad": _largest_norm(rotation_error[window]),
            "internal_force_error_N": [
                _largest_norm(internal_error[window, 6 * i:6 * i + 3]) for i in range(len(arms))],
            "internal_moment_error_Nm": [
                _largest_norm(internal_error[window, 6 * i + 3:6 * i + 6])
                for i in range(len(arms))],
            "internal_force_commanded_N": scenario.task.squeeze_force,
            "contact_force_N": float(actual[window].max()),
            "contact_force_min_N": float(actual[window].min()),
            "contact_force_commanded_N": float(commanded[window].max()),
        }
    return summary


def _largest_norm(vectors: np.ndarray) -> float:
    return float(np.linalg.norm(vectors, axis=1).max())


def write_results(result: RunResult, out_dir: Path, overwrite: bool = False) -> None:
    """Write the run's files into ``out_dir``, atomically (see the module docstring)."""
    from drake_coop.figures import save_figures

    out_dir = Path(out_dir)
    if out_dir.exists() and not overwrite and any(out_dir.iterdir()):
        raise FileExistsError(f"{out_dir}: exists and is not empty (use --overwrite)")
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    try:
        np.savez_compressed(staging / "log.npz", **{
            name.replace("/", "."): data for name, data in result.logs.items()})
        (staging / "summary.json").write_text(json.dumps(result.summary, indent=2) + "\n")
        (staging / "scenario.yaml").write_text(scenario_yaml(result.scenario))
        save_figures(result, staging)
        if result.replay_html is not None:
            (staging / "replay.html").write_text(result.replay_html)
        if out_dir.exists():
            shutil.rmtree(out_dir)
        os.replace(staging, out_dir)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
