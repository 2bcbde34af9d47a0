"""Holds of the sampled closed loop: a built scenario at rest at a pose, and its one-tick ρ there.

A run is refused before it simulates when its sampled closed loop is unstable at the initial hold
(:func:`check_closed_loop_stable`), held at ``simulation.path_checks`` poses along the commanded
path (:func:`check_path_stable`) or held at the end of the motion
(:func:`check_end_of_motion_stable`); each raises :class:`UnstableLoop`. A hold is a context of
the run's own diagram re-posed at rest (:func:`held_context`: the task a hold with the squeeze it
commands then, the cell at rest with that squeeze in its sensors, the controller's state re-posed
by its registry entry's ``rest_at``), or the scenario rebuilt there for a controller that cannot
re-pose one (:func:`rebuilt_end_of_motion_radius`); :func:`held_radius` and :func:`rest_radius`
give ρ there (:mod:`drake_coop.stability.multipliers`). :func:`acceptable_radius` and
:func:`final_hold_stable` say what ρ a controller may have, and :func:`diagnose_loop` words the
loop's state before a failed run.
"""

import copy
import dataclasses as dc

import numpy as np
from pydrake.common.schema import Transform
from pydrake.math import RigidTransform

from drake_coop.config.controllers import controller_name
from drake_coop.config.plant import grasp_frame_pose
from drake_coop.config.scenario import Scenario, contact_hold_time, hold_task, motion_window
from drake_coop.diagrams.controllers import Controller
from drake_coop.diagrams.integration import resolve_simulator_config
from drake_coop.diagrams.scenario_diagram import ScenarioDiagram, build_diagram
from drake_coop.errors import ConfigError, NonFiniteSignalError, TorqueLimitError
from drake_coop.math.cooperative_kinematics import distribute_object_wrench
from drake_coop.math.signals import motion_pose, pack_motion
from drake_coop.robots.initial_conditions import UnreachableGraspError
from drake_coop.stability.multipliers import (
    RadiusMemo,
    closed_loop_multipliers,
    initial_spectral_radius,
    spectral_radius,
)

#: What a held loop may raise inside a stability check, for a design that cannot run as given:
#: the stages' named errors and numpy's on a linearization of non-finite numbers
#: (OrientationErrorTooLarge is a LinAlgError). Anything else is a bug and keeps its traceback.
HELD_LOOP_FAILURES = (NonFiniteSignalError, TorqueLimitError, np.linalg.LinAlgError)
#: Spectral radii this close to 1 are called marginal, neither stable nor unstable.
MARGINAL = 1e-3
#: The final hold's ρ may exceed 1 by this much (a mode growing by e in 10 s at 1 kHz, or
#: slower: the neutral modes of controllers with an unfed direction, 1 + 1.1e-6 measured, and
#: finite-difference noise) before the run is not "met".
FINAL_HOLD_TOLERANCE = 1e-4


class UnstableLoop(ConfigError):
    """The sampled closed loop is unstable where :func:`drake_coop.run.prepare_run` checks it
    (a ConfigError: the design cannot run). ``instant`` is "initial hold", "path" (held at
    ``time`` along the commanded path) or "end of motion"."""

    def __init__(self, message: str, instant: str, radius: float, time: float = 0.0):
        super().__init__(message)
        self.instant = instant
        self.radius = radius
        self.time = time



def deterministic(scenario: Scenario) -> Scenario:
    """``scenario`` without its sensors' noise, quantization and drop-outs (itself if it has
    none): the loop whose stability :func:`drake_coop.run.prepare_run` checks."""
    sensors = scenario.faults.sensors
    if not (sensors.noise_force_N or sensors.noise_moment_Nm or sensors.quantization_force_N
            or sensors.quantization_moment_Nm or sensors.dropout_rate_hz):
        return scenario
    checked = copy.deepcopy(scenario)
    checked.faults.sensors = dc.replace(
        sensors, noise_force_N=0.0, noise_moment_Nm=0.0, quantization_force_N=0.0,
        quantization_moment_Nm=0.0, dropout_rate_hz=0.0, dropout_ticks=0)
    return checked



def check_closed_loop_stable(built: ScenarioDiagram, period: float,
                             simulator_config) -> float:
    """The closed loop's spectral radius at the start; :class:`UnstableLoop` if it is not below 1.

    :mod:`drake_coop.stability.multipliers`: the multipliers of one control period at the
    initial hold. A lightly damped stiff grasp makes the sampled wrench feed-forward of eq. (6)
    unstable (ρ = 1.06 at 1e6 N/m, ζ = 0.05, 1 kHz), which a run would only show as a torque
    blow-up.
    """
    radius = initial_spectral_radius(built.diagram, period, simulator_config,
                                     built.create_context(), memo=radius_memo(built))
    if not _acceptable(radius, built):
        raise UnstableLoop(
            f"the sampled closed loop of {controller_name(built.scenario.controller)} is "
            f"unstable at the initial hold: one-tick spectral radius {radius:.4f}, must be "
            f"{_bound(built)}", "initial hold", radius)
    return radius



def path_check_times(scenario: Scenario, samples: int | None = None) -> np.ndarray:
    """The times strictly inside the commanded motion at which the loop is checked held:
    ``samples`` (default ``simulation.path_checks``) of them, evenly spaced."""
    start, end = motion_window(scenario)
    if samples is None:
        samples = scenario.simulation.path_checks
    return start + (end - start) * (np.arange(1, samples + 1) / (samples + 1))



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
    (:meth:`Cell.rest_at`), the controller's state re-posed by its registry entry's ``rest_at``,
    its gains and tuning as they are, the squeeze commanded then held in the sensors — and
    computes ρ there (:mod:`drake_coop.stability.multipliers`). A controller that gives no
    ``rest_at`` is rebuilt at that pose instead (:func:`rebuilt_end_of_motion_radius`).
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
            f"the end of the commanded motion (t = {motion_window(scenario)[1]:g} s{where}): "
            f"one-tick spectral radius {radius:.4f}, must be {_bound(built)}", "end of motion",
            radius)
    return radius



def end_of_motion_hold(built: ScenarioDiagram) -> tuple[float, float | None]:
    """(time, depth) of the hold at the end of the commanded motion. A controller that presses
    a commanded contact force by design (its registry entry's ``presses``) is held pressing the
    force the task commands at the end of its ramp (``task.contact_end``, or the run's end if that
    comes first), the ball ``depth`` = f / k_env into the surface, where the plant's surface
    gives it (:func:`pressed_rest`; with a wrong environment model that is not where the
    controller settles, which the run's final hold measures); otherwise (no contact force
    commanded, or a controller that does not press) at ``task.motion_end`` at a bare touch,
    ``depth`` None."""
    scenario, controller = built.scenario, built.entry
    time = contact_hold_time(scenario)
    if time is not None and controller.presses and controller.rest_at is not None:
        context = built.create_task_context()
        context.SetTime(time)
        force = -float(built.cell.surface_normal @ built.task.GetOutputPort(
            "commanded_contact_wrench").Eval(context)[:3])
        if force > 0:
            return time, force / scenario.plant.environment.stiffness
    return motion_window(scenario)[1], None



def held_radius(built: ScenarioDiagram, X_WO, time: float = 0.0,
                depth: float | None = None) -> float:
    """ρ of one tick of ``built`` at rest holding the ball at X_WO at ``time``, its gains and
    tuning as they are: a context of the run's own diagram at that time (a control tick) re-posed
    there — the task a hold with the squeeze it commands at ``time``
    (:meth:`CommandedTask.hold_at`), the cell at rest with its sensors carrying that squeeze
    (:meth:`Cell.rest_at`; both only for a controller that ``squeezes``), the controller's state
    re-posed by its ``rest_at`` (the hooks of its registry entry,
    :class:`~drake_coop.diagrams.controllers.Controller`) — or, for a controller that gives no
    ``rest_at``, the scenario rebuilt there (no squeeze).

    The squeeze must be in the sensors: the measured split turns with the hands while the
    commanded h_Iid does not, a negative rotational stiffness that grows with the squeeze
    (docs/stability.md), and a hold with unloaded sensors cannot show it. The held state is
    the hold's equilibrium to within the sensors' linearized springs and the ball's µm-scale
    sag. With a ``depth`` the hold also presses (X_WO on the surface): the task commands its
    contact force of ``time``, the ball rests ``depth`` into the surface and each hand's share
    of the surface's push is in its sensor (:func:`pressed_rest`; :func:`end_of_motion_hold`
    says where the controller holds it); the ball is then in contact, where a bare touch puts
    it at the kink of the contact law."""
    if built.entry.rest_at is None:
        return rebuilt_end_of_motion_radius(built, X_WO)
    return rest_radius(built, held_context(built, X_WO, time, depth))



def rest_radius(built: ScenarioDiagram, context=None) -> float:
    """ρ of one tick of ``built`` from ``context``, a state at rest before its initialization
    events (default: :meth:`ScenarioDiagram.create_context`, the initial hold), with the
    integrator's step derived there."""
    context = built.create_context() if context is None else context
    period = built.controller.period
    return initial_spectral_radius(built.diagram, period, resolve_simulator_config(
        built.diagram, period, built.scenario.simulation.simulator, context=context), context,
        memo=radius_memo(built))


def radius_memo(built: ScenarioDiagram) -> RadiusMemo:
    """The :class:`~drake_coop.stability.multipliers.RadiusMemo` of ``built``'s diagram, shared
    by every scenario the diagram serves: a held loop whose one-period map has the fingerprint
    of one checked before is served its radius."""
    return built.memos.setdefault("radii", RadiusMemo())



def held_context(built: ScenarioDiagram, X_WO, time: float = 0.0, depth: float | None = None):
    """The context :func:`held_radius` linearizes (for a controller with a ``rest_at``): a new
    context of ``built``'s diagram at the control tick nearest ``time``, before its
    initialization events."""
    period = built.controller.period
    held = built.create_context()
    held.SetTime(period * round(time / period))
    task = built.task.GetMyMutableContextFromRoot(held)
    controller = built.entry
    squeezes = controller.squeezes
    built.task.hold_at(task, X_WO, squeeze=squeezes, contact=depth is not None)
    loads = (np.reshape(built.task.GetOutputPort("desired_internal_wrenches").Eval(task),
                        (-1, 6)) if squeezes else None)
    if depth is not None:
        X_WO, loads = pressed_rest(built, X_WO, depth, loads)
    try:
        rest = built.cell.rest_at(built.cell.plant.GetMyMutableContextFromRoot(held), X_WO,
                                  loads)
    except UnreachableGraspError as error:
        if depth is None:
            raise
        env = built.scenario.plant.environment
        raise UnreachableGraspError(
            f"the loop is checked held pressing task.contact_force = "
            f"{built.scenario.task.contact_force:g} N at t = {time:.3g} s, where the surface "
            f"(plant.environment.stiffness = {env.stiffness:g} N/m) gives it {depth:.3g} m "
            f"deep; there {error}") from error
    controller.rest_at(built.controller, held, X_WO, rest.arm_positions)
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
    """X_WO of the commanded motion at its end (``task.motion_end``, or the end of the last
    segment that moves)."""
    return commanded_pose(built, motion_window(built.scenario)[1])



def commanded_pose(built: ScenarioDiagram, t: float):
    """X_WO of the commanded motion x_oc(t)."""
    if built.task is None:
        raise ValueError("a pose of the commanded motion needs the scenario's CommandedTask to "
                         "know x_oc(t); a diagram built with export_commands has none")
    context = built.create_task_context()
    context.SetTime(t)
    return motion_pose(built.task.GetOutputPort("commanded_motion").Eval(context))



def rebuilt_end_of_motion_radius(built: ScenarioDiagram, X_WO, retune: bool = False) -> float:
    """ρ of the scenario rebuilt at rest at X_WO with the controller's tuning of the start (its
    registry entry's ``tuning``, for a controller that has one; for a controller that cannot
    re-pose a context, no squeeze), or tuned there afresh with ``retune`` (held there with the
    squeeze of the end of the motion, :func:`held_radius`, so that a squeeze too strong for the
    loop is not taken for a tuning that no longer fits)."""
    held = copy.deepcopy(built.scenario)
    held.plant.ball.initial_pose = Transform(X_WO)
    held.task = hold_task(built.scenario, X_WO.translation())
    controller = built.entry
    if controller.rest_at is None:
        held.task.squeeze_force = 0.0
        held.task.contact_force = 0.0
    tuning = (None if retune or controller.tuning is None
              else controller.tuning(built.controller))
    hold = build_diagram(held, tuning=tuning)
    if controller.rest_at is not None:
        time, depth = end_of_motion_hold(hold)
        return held_radius(hold, X_WO, time, depth=depth)
    return rest_radius(hold)


def final_hold_stable(radius: float, controller: Controller) -> bool:
    """The loop held at the end of the run, in contact with the commands constant, is stable
    enough to keep what the run met: ρ <= 1 + FINAL_HOLD_TOLERANCE (1 + MARGINAL for a
    controller that leaves motions without feedback by design: ``controller``, its registry
    entry, not ``asymptotically_stable``)."""
    if not controller.asymptotically_stable:
        return radius <= 1.0 + MARGINAL
    return radius <= 1.0 + FINAL_HOLD_TOLERANCE



def _acceptable(radius: float, built: ScenarioDiagram) -> bool:
    return acceptable_radius(radius, built.entry)



def acceptable_radius(radius: float, controller: Controller) -> bool:
    """ρ < 1; or, for a controller that leaves motions without feedback by design (a hold: its
    registry entry ``controller`` not ``asymptotically_stable``), ρ <= 1 + MARGINAL."""
    if controller.asymptotically_stable:
        return radius < 1.0
    return radius <= 1.0 + MARGINAL



def _bound(built: ScenarioDiagram) -> str:
    asymptotic = built.entry.asymptotically_stable
    return "< 1" if asymptotic else f"<= 1 + {MARGINAL:g}"



def diagnose_loop(built: ScenarioDiagram, snapshot, period: float, simulator_config) -> str:
    """Whether the sampled closed loop was unstable shortly before a failure, in words."""
    radius = spectral_radius(
        closed_loop_multipliers(built.diagram, snapshot, period, simulator_config))
    verdict = ("unstable" if radius > 1.0 + MARGINAL else
               "marginal (a saturated or neutral mode)" if radius > 1.0 - MARGINAL else "stable")
    return (f"the sampled closed loop was {verdict} at t = {snapshot.get_time():.3g} s "
            f"(one-tick spectral radius {radius:.4f})")
