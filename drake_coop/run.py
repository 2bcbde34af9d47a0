"""Simulate a scenario: build its diagram, check it, run Drake's Simulator, measure the run.

:func:`run_scenario` builds the scenario's diagram (the cell, the task, the chosen controller:
:mod:`drake_coop.diagrams.scenario_diagram`), refuses a sampled closed loop that is unstable at
the start, held at ``simulation.path_checks`` poses along the commanded path or held at its end
(:func:`prepare_run`), simulates it with Drake's ``Simulator``
(configured from the plant's modes, :mod:`drake_coop.diagrams.integration`), and returns the logged
signals with the figures of merit and their verdicts (:mod:`drake_coop.results`). A run that
fails (a non-finite signal, a torque beyond its limit for too long, a diverging integrator) keeps
what was logged up to then and is marked ``failed`` with the diagnosis. The same function serves
the CLI, the notebooks, the tests and ``drake-coop compare``; :mod:`drake_coop.io.folders` writes
the result files.
"""

import collections
import copy
import dataclasses as dc
import math
import time

import numpy as np
from pydrake.common.schema import Transform
from pydrake.common.yaml import yaml_dump
from pydrake.math import RigidTransform
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig

from drake_coop.config.controllers import controller_name, default_config
from drake_coop.config.keys import dotted, scenario_tree, tree_differences
from drake_coop.config.loader import show
from drake_coop.config.plant import grasp_frame_pose
from drake_coop.config.scenario import Scenario, load_scenario, validate_scenario
from drake_coop.diagrams.integration import resolve_simulator_config
from drake_coop.diagrams.scenario_diagram import (
    DiagramCache,
    ScenarioDiagram,
    build_diagram,
    derived_signals,
)
from drake_coop.errors import ConfigError, NonFiniteSignalError, TorqueLimitError
from drake_coop.math.signals import motion_pose, pack_motion
from drake_coop.results import RunResult, missed_commands, summarize
from drake_coop.robots.cooperative_kinematics import distribute_object_wrench
from drake_coop.stability.multipliers import (
    closed_loop_multipliers,
    continuous_poles,
    initial_spectral_radius,
    spectral_radius,
)

#: What a held loop may raise inside a stability check, for a design that cannot run as given:
#: the stages' named errors and numpy's on a linearization of non-finite numbers
#: (OrientationErrorTooLarge is a LinAlgError). Anything else is a bug and keeps its traceback.
HELD_LOOP_FAILURES = (NonFiniteSignalError, TorqueLimitError, np.linalg.LinAlgError)
#: Simulated time per Simulator.AdvanceTo call (s), the progress granularity.
PROGRESS_CHUNK = 0.01
#: A failed run is diagnosed at a snapshot of the diagram taken every SNAPSHOT_PERIOD (s),
#: the older of the last two: 50–100 ms before the failure. (A context clone costs about 0.75 ms.)
SNAPSHOT_PERIOD = 0.05


@dc.dataclass
class PreparedRun:
    """A scenario built and checked, ready to simulate (:func:`prepare_run`)."""

    built: ScenarioDiagram
    simulator_config: SimulatorConfig
    radius: float                 #: one-tick spectral radius at the initial hold
    end_radius: float | None      #: the same held at the end of the commanded motion
    #: (t, ρ) held at each of ``simulation.path_checks`` poses along the commanded path
    path_radii: list = dc.field(default_factory=list)


def prepare_run(scenario: Scenario, meshcat=None, check_path: bool = True,
                monitor: bool = False, diagrams: DiagramCache | None = None) -> PreparedRun:
    """Everything before the simulation: validate, build, check the sampled loop's stability.

    Raises :class:`~drake_coop.errors.ConfigError` on bad input. A loop that is unstable at the
    initial hold or (with ``check_path``) held along the commanded path — at
    ``simulation.path_checks`` poses inside it (:func:`path_check_times`) and at its end, each
    with the squeeze commanded there held in the sensors (:func:`held_radius`) — is refused with
    its cause: each field where ``scenario`` differs from the paper's scenario is put back to the
    paper's value, one at a time, and the message names those that make the loop stable again
    (:func:`stability_causes`).

    The loop is checked without the sensors' noise, quantization and drop-outs
    (:func:`deterministic`): they are disturbances and non-smooth maps that a linearization
    cannot see (quantization has no slope), and what they do is what the run measures. Bias,
    drift, the drives' faults and the model errors are in the checked loop.

    With ``diagrams`` (and no ``meshcat``) the diagrams come from that cache, built once per
    structure (:class:`~drake_coop.diagrams.scenario_diagram.DiagramCache`).
    """
    validate_scenario(scenario)
    cached = diagrams is not None and meshcat is None
    built = (diagrams.build(scenario, monitor=monitor) if cached
             else build_diagram(scenario, meshcat=meshcat, monitor=monitor))
    period = built.controller.period
    simulator_config = resolve_simulator_config(built.diagram, period,
                                                scenario.simulation.simulator,
                                                context=built.create_context())
    checked = deterministic(scenario)
    checked_built = built if checked is scenario else (
        diagrams.build(checked) if cached else build_diagram(checked))
    try:
        radius = check_closed_loop_stable(checked_built, period, simulator_config)
        path_radii = check_path_stable(checked_built) if check_path else []
        end_radius = check_end_of_motion_stable(checked_built, period) if check_path else None
    except UnstableLoop as unstable:
        raise ConfigError(f"{unstable}; {stability_causes(checked_built, unstable)}") \
            from unstable
    except (RuntimeError, np.linalg.LinAlgError) as failure:  # HELD_LOOP_FAILURES among them
        if not isinstance(failure, HELD_LOOP_FAILURES) and "non-finite" not in str(failure):
            raise  # a bug, not the design
        # A stage's named error (a non-finite signal, the torque watchdog, the angle/axis
        # limit), Drake's on a non-finite value, or a linearization of non-finite numbers, in a
        # held loop before any simulation: the design cannot run as given (a force or a
        # damping so large that the laws overflow).
        raise ConfigError(f"the sampled closed loop of {controller_name(scenario.controller)} "
                          f"cannot be checked before the run, a held loop fails: "
                          f"{type(failure).__name__}: {' '.join(str(failure).split())}") \
            from failure
    return PreparedRun(built, simulator_config, radius, end_radius, path_radii)


def active_faults(scenario: Scenario) -> list[str]:
    """Every fault field of ``scenario`` that differs from none, as ``faults.x.y = value``."""
    ours = scenario_tree(scenario)["faults"]
    none = scenario_tree(Scenario())["faults"]
    return [f"faults.{dotted(path)} = {_show(_get(ours, path))}"
            for path in tree_differences(ours, none) if path != ("seed",)]


def deterministic(scenario: Scenario) -> Scenario:
    """``scenario`` without its sensors' noise, quantization and drop-outs (itself if it has
    none): the loop whose stability :func:`prepare_run` checks."""
    sensors = scenario.faults.sensors
    if not (sensors.noise_force_N or sensors.noise_moment_Nm or sensors.quantization_force_N
            or sensors.quantization_moment_Nm or sensors.dropout_rate_hz):
        return scenario
    checked = copy.deepcopy(scenario)
    checked.faults.sensors = dc.replace(
        sensors, noise_force_N=0.0, noise_moment_Nm=0.0, quantization_force_N=0.0,
        quantization_moment_Nm=0.0, dropout_rate_hz=0.0, dropout_ticks=0)
    return checked


def run_scenario(scenario: Scenario, progress: bool = False,
                 analyze_final_hold: bool = True, meshcat=None,
                 record: bool = False, check_path: bool = True,
                 prepared: PreparedRun | None = None, monitor: bool = False,
                 diagrams: DiagramCache | None = None) -> RunResult:
    """Build, check and simulate ``scenario``; ``progress`` shows a progress bar on stderr.

    Raises :class:`~drake_coop.errors.ConfigError` (before simulating) on bad input, including a
    sampled closed loop that is unstable at the start or, with ``check_path``, held along the
    commanded path or at its end (:func:`prepare_run`; pass its result as ``prepared`` to skip
    that work). With ``analyze_final_hold`` the summary also holds the loop's spectral
    radius at the end of the run (in contact, commands constant).
    With a ``meshcat`` the run is drawn there live; with ``record`` (a Meshcat of its own if none
    is given) it is also recorded, and ``replay_html`` holds the self-contained replay.

    The result's ``status`` is ``met`` (every command met, :func:`drake_coop.results.commands_met`),
    ``missed`` (the run finished, some command was not met: the summary's verdicts say which) or
    ``failed`` (the run stopped early; ``error`` holds the diagnosis).
    With ``monitor`` (HeckCascade only) the paper's Lyapunov functions are logged too
    (:mod:`drake_coop.systems.lyapunov_monitor`; ``build_diagram(monitor=True)``).
    ``diagrams``: a cache to build from (:func:`prepare_run`).
    """
    if record and meshcat is None:
        from pydrake.geometry import Meshcat

        meshcat = Meshcat()
    if prepared is None:
        prepared = prepare_run(scenario, meshcat=meshcat, check_path=check_path,
                               monitor=monitor, diagrams=diagrams)
    built, simulator_config = prepared.built, prepared.simulator_config
    radius, end_radius = prepared.radius, prepared.end_radius
    period = built.controller.period
    simulator = Simulator(built.diagram, built.create_context())
    ApplySimulatorConfig(simulator_config, simulator)
    duration = scenario.simulation.duration
    bar = _progress_bar(duration) if progress else None
    status, error = "running", None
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
        status = "finished"
    except (RuntimeError, ValueError, ArithmeticError) as failure:
        status = "failed"
        error = f"{type(failure).__name__}: {failure}"
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - start
    if status == "failed" and snapshots:
        error += " — " + _diagnose_loop(built, snapshots[0], period, simulator_config)
    if status == "failed" and active_faults(scenario):
        error += " — with the faults " + ", ".join(active_faults(scenario))
    context = simulator.get_context()
    replay = None
    if record:
        built.visualizer.StopRecording()
        built.visualizer.PublishRecording()
        replay = meshcat.StaticHtml()
    # The loop at the end of the task (commands constant, in contact): a fixed point again.
    final_radius = None
    if status == "finished" and analyze_final_hold:
        final_radius = spectral_radius(
            closed_loop_multipliers(built.diagram, context, period, simulator_config))
    logs = collect_logs(built, context)
    summary = summarize(scenario, logs)
    reached = float(context.get_time())
    missed = missed_commands(summary)
    if final_radius is not None and not final_hold_stable(final_radius, built.controller):
        # The commands may be met at the end, but a loop that is unstable there will not keep
        # them (a 60 N squeeze: ρ = 1.00075 in contact, the tilt about x_w grows at 0.75 rad/s
        # once noise excites it): not "met".
        missed.append(f"final_hold.closed_loop_stable (one-tick spectral radius "
                      f"{final_radius:.6f} > 1 + {FINAL_HOLD_TOLERANCE:g})")
    if status == "finished":
        status = "met" if not missed else "missed"
    summary.update(
        status=status, error=error, commands_met=status == "met",
        missed=missed if status == "missed" else [],
        simulated_time_s=reached, wall_time_s=wall,
        real_time_factor=reached / wall if wall > 0 else math.nan,
        closed_loop_spectral_radius=radius,
        closed_loop_spectral_radius_end_of_motion=end_radius,
        closed_loop_spectral_radius_path=(max(r for _, r in prepared.path_radii)
                                          if prepared.path_radii else None),
        closed_loop_path_times_s=[t for t, _ in prepared.path_radii],
        closed_loop_spectral_radius_final=final_radius,
        integrator={"scheme": simulator_config.integration_scheme,
                    "step_s": simulator_config.max_step_size,
                    "error_control": simulator_config.use_error_control},
    )
    return RunResult(scenario, status, error, reached, wall, logs, summary, replay)


class UnstableLoop(ConfigError):
    """The sampled closed loop is unstable where :func:`prepare_run` checks it (a ConfigError:
    the design cannot run). ``instant`` is "initial hold", "path" (held at ``time`` along the
    commanded path) or "end of motion"."""

    def __init__(self, message: str, instant: str, radius: float, time: float = 0.0):
        super().__init__(message)
        self.instant = instant
        self.radius = radius
        self.time = time


def check_closed_loop_stable(built: ScenarioDiagram, period: float,
                             simulator_config) -> float:
    """The closed loop's spectral radius at the start; :class:`UnstableLoop` if it is not below 1.

    :mod:`drake_coop.stability.multipliers`: the multipliers of one control period at the initial hold. A
    lightly damped stiff grasp makes the sampled wrench feed-forward of eq. (6) unstable
    (ρ = 1.06 at 1e6 N/m, ζ = 0.05, 1 kHz), which a run would only show as a torque blow-up.
    """
    radius = initial_spectral_radius(built.diagram, period, simulator_config,
                                     built.create_context())
    if not _acceptable(radius, built):
        raise UnstableLoop(
            f"the sampled closed loop of {controller_name(built.scenario.controller)} is "
            f"unstable at the initial hold: one-tick spectral radius {radius:.4f}, must be "
            f"{_bound(built)}", "initial hold", radius)
    return radius


def path_check_times(scenario: Scenario, samples: int | None = None) -> np.ndarray:
    """The times strictly inside the commanded motion at which the loop is checked held:
    ``samples`` (default ``simulation.path_checks``) of them, evenly spaced."""
    task = scenario.task
    if samples is None:
        samples = scenario.simulation.path_checks
    return task.motion_start + (task.motion_end - task.motion_start) * (
        np.arange(1, samples + 1) / (samples + 1))


def check_path_stable(built: ScenarioDiagram) -> list[tuple[float, float]]:
    """(t, ρ) held at each :func:`path_check_times` pose of x_oc(t) (:func:`held_radius`, the
    squeeze commanded at t in the sensors); :class:`UnstableLoop` at the first that is not
    below 1.

    The internal impedance is tuned once, at the start, and the squeeze ramps up while the
    object moves: a design can be stable at the start and at the end of the motion and not in
    between, or only once the squeeze is on (60 N at this tuning: ρ = 1.0006 held at 0.167 s
    with the squeeze of that time, 1.0008 from 0.2 s, 0.9910 with empty sensors). Each pose
    costs one ρ (about 0.15 s).
    """
    radii = []
    for t in path_check_times(built.scenario):
        radius = held_radius(built, commanded_pose(built, t), t)
        if not _acceptable(radius, built):
            raise UnstableLoop(
                f"the sampled closed loop of {controller_name(built.scenario.controller)} is "
                f"unstable held on the commanded path at t = {t:.4g} s (the squeeze commanded "
                f"there in the sensors): one-tick spectral radius {radius:.4f}, must be "
                f"{_bound(built)}", "path", radius, t)
        radii.append((float(t), radius))
    return radii


def check_end_of_motion_stable(built: ScenarioDiagram, period: float) -> float:
    """The closed loop's spectral radius held at the end of the commanded motion;
    :class:`UnstableLoop` if it is not below 1.

    The internal impedance is tuned once, at the start (eq. (22)), and its D_i, S_i, B_i are
    fixed in the world frame; after the object has turned, they no longer fit the arms, and a
    stiff grasp's sampled loop can turn unstable there although it is stable at the start. (Three
    arms on 1e6 N/m sensors after the paper's 20° turn: ρ = 1.131 with the tuning of the start,
    0.991 re-tuned at that pose.) This puts a context of the run's own diagram at rest at
    x_oc(motion_end) — the task a hold there (:meth:`CommandedTask.hold_at`), the cell re-posed
    (:meth:`Cell.rest_at`), the controller's state re-posed by its ``rest_at``, its gains and
    tuning as they are, the squeeze commanded then held in the sensors — and computes ρ there
    (:mod:`drake_coop.stability.multipliers`). A controller that gives no ``rest_at`` is rebuilt at that pose
    instead, with its ``tuning``.
    """
    X_WO = end_of_motion_pose(built)
    scenario = built.scenario
    time, depth = end_of_motion_hold(built)
    radius = held_radius(built, X_WO, time, depth=depth)
    if not _acceptable(radius, built):
        env = scenario.plant.environment
        on_surface = X_WO.translation()[2] - scenario.plant.ball.radius <= env.height + 1e-6
        where = (f", the ball pressed into the surface by the contact force commanded at "
                 f"t = {time:g} s" if depth is not None else
                 ", the ball on the surface" if on_surface else "")
        raise UnstableLoop(
            f"the sampled closed loop of {controller_name(scenario.controller)} is unstable at "
            f"the end of the commanded motion (t = {scenario.task.motion_end:g} s{where}): "
            f"one-tick spectral radius {radius:.4f}, must be {_bound(built)}", "end of motion",
            radius)
    return radius


def end_of_motion_hold(built: ScenarioDiagram) -> tuple[float, float | None]:
    """(time, depth) of the hold at the end of the commanded motion. A controller that presses
    a commanded contact force by design (``ControllerParts.presses``) is held pressing the force
    the task commands at the end of its ramp (``task.contact_end``, or the run's end if that
    comes first), the ball ``depth`` = f / k_env into the surface, where the plant's surface
    gives it (:func:`pressed_rest`; with a wrong environment model that is not where the
    controller settles, which the run's final hold measures); otherwise (no contact force
    commanded, or a controller that does not press) at ``task.motion_end`` at a bare touch,
    ``depth`` None."""
    scenario, parts = built.scenario, built.controller
    task = scenario.task
    if task.contact_force > 0 and parts.presses and parts.rest_at is not None:
        time = max(task.motion_end, min(task.contact_end, scenario.simulation.duration))
        context = built.create_task_context()
        context.SetTime(time)
        force = -float(built.cell.surface_normal @ built.task.GetOutputPort(
            "commanded_contact_wrench").Eval(context)[:3])
        if force > 0:
            return time, force / scenario.plant.environment.stiffness
    return task.motion_end, None


def closed_loop_poles(scenario: Scenario, time: float = 0.0) -> np.ndarray:
    """The sampled loop's modes as continuous-time poles s = ln μ / T (rad/s,
    :func:`drake_coop.stability.multipliers.continuous_poles`), linearized along ``scenario``'s own run at
    ``time`` (0: the initial hold)."""
    built = build_diagram(scenario)
    period = built.controller.period
    config = resolve_simulator_config(built.diagram, period, scenario.simulation.simulator,
                                      context=built.create_context())
    simulator = Simulator(built.diagram, built.create_context())
    ApplySimulatorConfig(config, simulator)
    simulator.Initialize()
    if time > 0:
        simulator.AdvanceTo(time)
    return continuous_poles(closed_loop_multipliers(built.diagram, simulator.get_context(),
                                                    period, config), period)


def held_radius(built: ScenarioDiagram, X_WO, time: float = 0.0,
                depth: float | None = None) -> float:
    """ρ of one tick of ``built`` at rest holding the ball at X_WO at ``time``, its gains and
    tuning as they are: a context of the run's own diagram at that time (a control tick) re-posed
    there — the task a hold with the squeeze it commands at ``time``
    (:meth:`CommandedTask.hold_at`), the cell at rest with its sensors carrying that squeeze
    (:meth:`Cell.rest_at`; both only for a controller that ``squeezes``), the controller's state
    re-posed by its ``rest_at`` — or, for a controller that gives no ``rest_at``, the scenario
    rebuilt there (no squeeze).

    The squeeze must be in the sensors: the measured split turns with the hands while the
    commanded h_Iid does not, a negative rotational stiffness that grows with the squeeze
    (README, "Stability"), and a hold with unloaded sensors cannot show it. The held state is
    the hold's equilibrium to within the sensors' linearized springs and the ball's µm-scale
    sag. With a ``depth`` the hold also presses (X_WO on the surface): the task commands its
    contact force of ``time``, the ball rests ``depth`` into the surface and each hand's share
    of the surface's push is in its sensor (:func:`pressed_rest`; :func:`end_of_motion_hold`
    says where the controller holds it); the ball is then in contact, where a bare touch puts
    it at the kink of the contact law."""
    if built.controller.rest_at is None:
        return rebuilt_end_of_motion_radius(built, X_WO)
    return rest_radius(built, held_context(built, X_WO, time, depth))


def rest_radius(built: ScenarioDiagram, context=None) -> float:
    """ρ of one tick of ``built`` from ``context``, a state at rest before its initialization
    events (default: :meth:`ScenarioDiagram.create_context`, the initial hold), with the
    integrator's step derived there."""
    context = built.create_context() if context is None else context
    period = built.controller.period
    return initial_spectral_radius(built.diagram, period, resolve_simulator_config(
        built.diagram, period, built.scenario.simulation.simulator, context=context), context)


def held_context(built: ScenarioDiagram, X_WO, time: float = 0.0, depth: float | None = None):
    """The context :func:`held_radius` linearizes (for a controller with a ``rest_at``): a new
    context of ``built``'s diagram at the control tick nearest ``time``, before its
    initialization events."""
    period = built.controller.period
    held = built.create_context()
    held.SetTime(period * round(time / period))
    task = built.task.GetMyMutableContextFromRoot(held)
    squeezes = built.controller.squeezes
    built.task.hold_at(task, X_WO, squeeze=squeezes, contact=depth is not None)
    loads = (np.reshape(built.task.GetOutputPort("desired_internal_wrenches").Eval(task),
                        (-1, 6)) if squeezes else None)
    if depth is not None:
        X_WO, loads = pressed_rest(built, X_WO, depth, loads)
    rest = built.cell.rest_at(built.cell.plant.GetMyMutableContextFromRoot(held), X_WO, loads)
    built.controller.rest_at(held, X_WO, rest.arm_positions)
    return held


def pressed_rest(built: ScenarioDiagram, X_WO, depth: float, squeeze=None):
    """(X_WO', h) of the ball at rest pressed ``depth`` m into the surface from X_WO (a touch):
    X_WO moved ``depth`` along −n, and the hands' wrenches (n x 6, world) that hold it there
    against the push the plant's surface then gives, f = k_env ``depth`` along n: each its
    share of [−f n; 0] ((J_oᵀ)⁺ of it, section II-C's split, with the true grasp points) plus
    the internal part of ``squeeze`` (n x 6, or none). Their weight-bearing part is the cell's
    own (:meth:`Cell.rest_at`)."""
    config = built.scenario.plant
    normal = built.cell.surface_normal
    pressed = RigidTransform(X_WO.rotation(), X_WO.translation() - depth * normal)
    push = np.zeros(6)
    push[:3] = -config.environment.stiffness * depth * normal
    arms = config.arms  # the true grasp points: this is the plant's state
    internal = (np.zeros(6 * len(arms)) if squeeze is None
                else np.asarray(squeeze, dtype=float).reshape(-1))
    at_rest = np.zeros(6)
    wrenches = distribute_object_wrench(
        pack_motion(pressed.translation(), pressed.rotation().matrix(), at_rest, at_rest),
        push, internal, [grasp_frame_pose(arm).translation() for arm in arms])
    return pressed, wrenches.reshape(-1, 6)


def end_of_motion_pose(built: ScenarioDiagram):
    """X_WO of the commanded motion at ``task.motion_end``."""
    return commanded_pose(built, built.scenario.task.motion_end)


def commanded_pose(built: ScenarioDiagram, t: float):
    """X_WO of the commanded motion x_oc(t)."""
    if built.task is None:
        raise ValueError("a pose of the commanded motion needs the scenario's CommandedTask to "
                         "know x_oc(t); a diagram built with export_commands has none")
    context = built.create_task_context()
    context.SetTime(t)
    return motion_pose(built.task.GetOutputPort("commanded_motion").Eval(context))


#: How many fields :func:`stability_causes` tries, at most (each costs a build and a check).
MAX_CAUSE_CANDIDATES = 12


def stability_causes(built: ScenarioDiagram, unstable: UnstableLoop) -> str:
    """Why the loop of ``built`` is unstable where ``unstable`` says, in words.

    Each field in which the scenario differs from the paper's (with the same controller's
    defaults) is put back to the paper's value on its own, and the loop checked again at the same
    instant; the fields whose paper value makes it stable are the cause. For a controller tuned
    at the start (the cascade's eq. (22)) the end of the motion is also checked with the
    impedance re-tuned there. Costs a build and a check per field tried (only on refusal).
    """
    scenario = built.scenario
    paper = Scenario()
    paper.controller = default_config(controller_name(scenario.controller))
    ours, theirs = (scenario_tree(s) for s in (scenario, paper))
    tried = []
    for path in tree_differences(ours, theirs)[:MAX_CAUSE_CANDIDATES]:
        variant = copy.deepcopy(ours)
        _put(variant, path, _get(theirs, path))
        try:
            radius = _radius_at(load_scenario(yaml_dump(variant)), unstable)
        except (ConfigError, *HELD_LOOP_FAILURES):
            continue  # that field alone cannot go back (e.g. the grasp would be out of reach)
        tried.append((radius, dotted(path), _get(ours, path), _get(theirs, path)))
    tried.sort(key=lambda entry: entry[0])
    causes = [entry for entry in tried if entry[0] < 1.0]
    retuned = None
    if unstable.instant == "end of motion" and built.controller.tuning is not None:
        try:
            retuned = rebuilt_end_of_motion_radius(built, end_of_motion_pose(built),
                                                    retune=True)
        except (ConfigError, *HELD_LOOP_FAILURES):
            retuned = None  # re-tuned there, it cannot be checked either: nothing to add
    if causes:
        named = "; ".join(f"{path} = {_show(value)} (with the paper's {_show(default)}: "
                          f"rho = {radius:.4f})" for radius, path, value, default in causes)
        text = f"cause: {named}"
    elif tried:
        text = ("no single field put back to the paper's value makes it stable: " + "; ".join(
            f"{path} = {_show(value)} -> {_show(default)} gives rho = {radius:.4f}"
            for radius, path, value, default in tried[:4]))
    else:
        text = ("the paper's scenario with this controller is itself unstable here; a softer or "
                "better damped grasp, a faster controller or other gains are needed")
    if retuned is not None and retuned < 1.0:
        text += (f"; the internal impedance tuned at the start (eq. (22)) no longer fits the "
                 f"arms there: re-tuned at that pose, rho = {retuned:.4f}")
    return text


def _radius_at(scenario: Scenario, unstable: UnstableLoop) -> float:
    built = build_diagram(scenario)
    period = built.controller.period
    if unstable.instant == "initial hold":
        return rest_radius(built)
    if unstable.instant == "path":
        return held_radius(built, commanded_pose(built, unstable.time), unstable.time)
    try:
        return check_end_of_motion_stable(built, period)
    except UnstableLoop as unstable:
        return unstable.radius


def _get(tree, path):
    for key in path:
        tree = tree[key]
    return tree


def _put(tree, path, value) -> None:
    _get(tree, path[:-1])[path[-1]] = copy.deepcopy(value)


def _show(value) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, list) and all(isinstance(item, (int, float)) for item in value):
        return "[" + ", ".join(f"{item:g}" for item in value) + "]"
    return show(value)


def _bound(built: ScenarioDiagram) -> str:
    return "< 1" if built.controller.asymptotically_stable else f"<= 1 + {MARGINAL:g}"


def rebuilt_end_of_motion_radius(built: ScenarioDiagram, X_WO, retune: bool = False) -> float:
    """ρ of the scenario rebuilt at rest at X_WO with the controller's ``tuning`` (for a
    controller that cannot re-pose a context: no squeeze), or tuned there afresh with
    ``retune`` (held there with the squeeze of the end of the motion, :func:`held_radius`, so
    that a squeeze too strong for the loop is not taken for a tuning that no longer fits)."""
    held = copy.deepcopy(built.scenario)
    held.plant.ball.initial_pose = Transform(X_WO)
    held.task.final_position = list(X_WO.translation())
    held.task.rotation_deg = 0.0
    if built.controller.rest_at is None:
        held.task.squeeze_force = 0.0
        held.task.contact_force = 0.0
    hold = build_diagram(held, tuning=None if retune else built.controller.tuning)
    if hold.controller.rest_at is not None:
        time, depth = end_of_motion_hold(hold)
        return held_radius(hold, X_WO, time, depth=depth)
    return rest_radius(hold)


#: Spectral radii this close to 1 are called marginal, neither stable nor unstable.
MARGINAL = 1e-3
#: The final hold's ρ may exceed 1 by this much (a mode growing by e in 10 s at 1 kHz, or
#: slower: the neutral modes of controllers with an unfed direction, 1 + 1.1e-6 measured, and
#: finite-difference noise) before the run is not "met".
FINAL_HOLD_TOLERANCE = 1e-4


def final_hold_stable(radius: float, parts) -> bool:
    """The loop held at the end of the run, in contact with the commands constant, is stable
    enough to keep what the run met: ρ <= 1 + FINAL_HOLD_TOLERANCE (1 + MARGINAL for a
    controller that leaves motions without feedback by design)."""
    if not parts.asymptotically_stable:
        return radius <= 1.0 + MARGINAL
    return radius <= 1.0 + FINAL_HOLD_TOLERANCE


def _acceptable(radius: float, built: ScenarioDiagram) -> bool:
    return acceptable_radius(radius, built.controller)


def acceptable_radius(radius: float, parts) -> bool:
    """ρ < 1; or, for a controller that leaves motions without feedback by design (a hold:
    ``parts.asymptotically_stable`` false), ρ <= 1 + MARGINAL."""
    if parts.asymptotically_stable:
        return radius < 1.0
    return radius <= 1.0 + MARGINAL


def _diagnose_loop(built: ScenarioDiagram, snapshot, period: float, simulator_config) -> str:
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


def collect_logs(built: ScenarioDiagram, context) -> dict[str, np.ndarray]:
    """Every logged signal of ``built`` at ``context`` (a Simulator's), with the derived ones:
    "time" (N,) and each signal (N, size)."""
    logs = {}
    for name, logger in built.loggers.items():
        log = logger.FindLog(context)
        logs.setdefault("time", log.sample_times().copy())
        logs[name] = log.data().T.copy()
    n = min(len(data) for data in logs.values())  # a failed run may leave one sample short
    logs = {name: data[:n] for name, data in logs.items()}
    return logs | derived_signals(built, logs)
