"""The whole experiment in one YAML file: the cell, the controller, the task, the simulation.

:class:`Scenario`'s defaults are the paper's simulation study (section VI): two human-sized arms
hold the 0.1 m / 0.1 kg ball; over 0–0.5 s it moves 5 cm down onto the surface at z = 0.4 m while
turning 20° about y_w, and is squeezed with 10 N of internal force (ramped over 0–0.2 s); from
0.5 s a 5 N contact force is commanded (ramped over 0.5–0.7 s). Gains: K_p = 700, K_v = 30,
S_i0 = 100, B_i0 = 1, D_o = 0.1, B_o − ΣB_env = 6.28, S_o − ΣS_env = 98.70 (all times I_6).

:func:`load_scenario` reads a file strictly (every key present, no unknown key);
:func:`validate_scenario` checks ranges and the paper's stability conditions before anything is
built, raising :class:`~drake_coop.errors.ConfigError` with the field and its allowed range.
"""

import dataclasses as dc
import math

import numpy as np
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from drake_coop.config import (
    PlantConfig,
    _require_nonnegative,
    _require_positive,
    _require_vector,
    validate_plant_config,
)
from drake_coop.errors import ConfigError


def _six(value: float):
    return dc.field(default_factory=lambda: [value] * 6)


@dc.dataclass
class MotionControlConfig:
    """Gains of the motion controller (7): diagonals of K_p = diag(K_p,t, K_p,α) and K_v."""

    kp: list[float] = _six(700.0)
    kv: list[float] = _six(30.0)


@dc.dataclass
class InternalImpedanceConfig:
    """Tuning (22)–(24) of the internal impedance: diagonals of S_i0 (1/s²) and B_i0 (ratio)."""

    stiffness: list[float] = _six(100.0)
    damping: list[float] = _six(1.0)


@dc.dataclass
class ExternalImpedanceConfig:
    """The external impedance (16) as the paper gives it: diagonals of D_o, B_o − ΣB_env and
    S_o − ΣS_env (Proposition 2 needs all three positive definite)."""

    inertia: list[float] = _six(0.1)
    damping: list[float] = _six(6.28)
    stiffness: list[float] = _six(98.70)


@dc.dataclass
class EnvironmentModelConfig:
    """What the controller assumes of the environment, model (19): S_env (N/m), B_env (N s/m).

    The contact direction is the surface normal and x_env the ball touching the surface, both
    from the plant's environment. Remark 2: over-estimates keep Proposition 2 satisfied.
    """

    stiffness: float = 1.0e4
    damping: float = 1.0


@dc.dataclass
class ControllerConfig:
    """The cascade: rate (Hz), gains, the environment model, the grasp compliance compensation
    (:mod:`drake_coop.systems.object_kinematics`; uses the sensors' stiffness from
    ``plant.grasp``), and the torque-limit watchdog (s beyond a limit before the run stops)."""

    rate: float = 1000.0
    motion: MotionControlConfig = dc.field(default_factory=MotionControlConfig)
    internal_impedance: InternalImpedanceConfig = dc.field(
        default_factory=InternalImpedanceConfig)
    external_impedance: ExternalImpedanceConfig = dc.field(
        default_factory=ExternalImpedanceConfig)
    environment_model: EnvironmentModelConfig = dc.field(default_factory=EnvironmentModelConfig)
    compensate_grasp_compliance: bool = True
    max_saturation_time: float = 0.01


@dc.dataclass
class TaskConfig:
    """The commanded task (see :mod:`drake_coop.systems.commanded_task`); times in s.

    The object starts at ``plant.ball.initial_pose`` and moves to ``final_position`` while
    turning by ``rotation_deg`` about ``rotation_axis`` (world) over [motion_start, motion_end];
    ``squeeze_force`` (N, total internal force) ramps over [squeeze_start, squeeze_end];
    ``contact_force`` (N) over [contact_start, contact_end].
    """

    final_position: list[float] = dc.field(default_factory=lambda: [0.35, 0.0, 0.5])
    rotation_axis: list[float] = dc.field(default_factory=lambda: [0.0, 1.0, 0.0])
    rotation_deg: float = 20.0
    motion_start: float = 0.0
    motion_end: float = 0.5
    squeeze_force: float = 10.0
    squeeze_start: float = 0.0
    squeeze_end: float = 0.2
    contact_force: float = 5.0
    contact_start: float = 0.5
    contact_end: float = 0.7


@dc.dataclass
class SimulationConfig:
    """How long to simulate, how to integrate the plant, how often to log (s)."""

    duration: float = 1.0
    integration_scheme: str = "semi_explicit_euler"
    log_period: float = 1e-3


@dc.dataclass
class Scenario:
    """Everything about one run; the defaults are the paper's section VI."""

    plant: PlantConfig = dc.field(default_factory=PlantConfig)
    controller: ControllerConfig = dc.field(default_factory=ControllerConfig)
    task: TaskConfig = dc.field(default_factory=TaskConfig)
    simulation: SimulationConfig = dc.field(default_factory=SimulationConfig)


def scenario_yaml(scenario: Scenario) -> str:
    """The YAML text of ``scenario`` (what ``drake-coop config`` prints)."""
    return yaml_dump_typed(scenario)


def load_scenario(text: str, source: str = "scenario") -> Scenario:
    """Parse YAML text strictly into a validated :class:`Scenario`."""
    try:
        scenario = yaml_load_typed(schema=Scenario, data=text, allow_schema_with_no_yaml=False)
    except (RuntimeError, ValueError, TypeError) as error:
        raise ConfigError(f"{source}: malformed scenario: {error}") from error
    validate_scenario(scenario)
    return scenario


SCHEMES = ("semi_explicit_euler", "runge_kutta3", "implicit_euler", "radau3",
           "velocity_implicit_euler")


def _require_positive_vector(field: str, value) -> np.ndarray:
    vector = _require_vector(field, value, 6)
    if np.any(vector <= 0):
        raise ConfigError(
            f"{field} = {list(vector)}: every entry must be > 0 (a positive definite diagonal)")
    return vector


def validate_scenario(scenario: Scenario) -> None:
    """Raise :class:`ConfigError` (field and allowed range) if ``scenario`` cannot be run.

    The geometric checks that need the arms' models (reach along the task, singular or
    near-singular configurations, L and L̃ regular) run when the diagram is built, still before
    any simulation (:func:`drake_coop.diagrams.cooperative_controller.check_task_feasible`).
    """
    validate_plant_config(scenario.plant)
    control = scenario.controller
    _require_positive("controller.rate", control.rate)
    _require_positive_vector("controller.motion.kp", control.motion.kp)
    _require_positive_vector("controller.motion.kv", control.motion.kv)
    _require_positive_vector("controller.internal_impedance.stiffness",
                             control.internal_impedance.stiffness)
    _require_positive_vector("controller.internal_impedance.damping",
                             control.internal_impedance.damping)
    # Proposition 2: D_o, B_o − ΣB_env, S_o − ΣS_env positive definite.
    for name in ("inertia", "damping", "stiffness"):
        _require_positive_vector(f"controller.external_impedance.{name}",
                                 getattr(control.external_impedance, name))
    _require_positive("controller.environment_model.stiffness",
                      control.environment_model.stiffness)
    if not (math.isfinite(control.environment_model.damping)
            and control.environment_model.damping >= 0):
        raise ConfigError(f"controller.environment_model.damping = "
                          f"{control.environment_model.damping!r}: must be a finite number >= 0")
    _require_positive("controller.max_saturation_time", control.max_saturation_time)

    task, simulation = scenario.task, scenario.simulation
    _require_positive("simulation.duration", simulation.duration)
    _require_positive("simulation.log_period", simulation.log_period)
    if simulation.integration_scheme not in SCHEMES:
        raise ConfigError(f"simulation.integration_scheme = {simulation.integration_scheme!r}: "
                          f"must be one of {SCHEMES}")
    _require_vector("task.final_position", task.final_position, 3)
    axis = _require_vector("task.rotation_axis", task.rotation_axis, 3)
    if np.linalg.norm(axis) < 1e-9:
        raise ConfigError("task.rotation_axis: must not be zero")
    if not math.isfinite(task.rotation_deg) or abs(task.rotation_deg) >= 90.0:
        # The angle/axis error ξ and L of (8)–(9) hold only for |θ| < 90°; see the feasibility
        # check for the margin kept along the whole task.
        raise ConfigError(f"task.rotation_deg = {task.rotation_deg!r}: must be within "
                          f"(-90, 90) deg (the angle/axis error needs |θ| < 90°)")
    for name in ("squeeze_force", "contact_force"):
        value = getattr(task, name)
        if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
            raise ConfigError(f"task.{name} = {value!r}: must be a finite force >= 0 N")
    for phase in ("motion", "squeeze", "contact"):
        start = getattr(task, f"{phase}_start")
        end = getattr(task, f"{phase}_end")
        _require_nonnegative(f"task.{phase}_start", start)
        _require_nonnegative(f"task.{phase}_end", end)
        if not end > start:
            raise ConfigError(f"task.{phase}_end = {end}: must be later than "
                              f"task.{phase}_start = {start}")
    if task.contact_start < task.motion_end:
        raise ConfigError(f"task.contact_start = {task.contact_start}: the contact force can "
                          f"only be commanded once the motion has ended (task.motion_end = "
                          f"{task.motion_end})")
    if simulation.duration <= task.motion_end:
        raise ConfigError(f"simulation.duration = {simulation.duration}: must be longer than "
                          f"task.motion_end = {task.motion_end} (the free-motion phase)")
    bottom = task.final_position[2] - scenario.plant.ball.radius
    height = scenario.plant.environment.height
    if bottom < height - 1e-9:
        raise ConfigError(f"task.final_position: the ball's lowest point would be at z = "
                          f"{bottom:.4g} m, below the surface at {height} m; command the "
                          f"position at first touch and the force with task.contact_force")
    if task.contact_force > 0 and bottom > height + 1e-6:
        raise ConfigError(f"task.contact_force = {task.contact_force} N needs the ball on the "
                          f"surface at the end of the motion: task.final_position[2] must be "
                          f"{height + scenario.plant.ball.radius} m (it is "
                          f"{task.final_position[2]} m)")


def three_arm_scenario() -> Scenario:
    """The paper's task with three arms, 120° apart around the ball's equator.

    Each base stands 0.45 m from the ball's start, 0.25 m above it, facing it; the squeeze is the
    paper's 10 N of total internal force, now shared by three hands.
    """
    from drake_coop.config import ArmConfig, world_pose

    scenario = Scenario()
    ball = np.asarray(scenario.plant.ball.initial_pose.translation, dtype=float)
    arms = []
    for i, angle in enumerate(np.radians([-90.0, 30.0, 150.0])):
        direction = np.array([math.cos(angle), math.sin(angle), 0.0])
        arms.append(ArmConfig(
            name=f"arm{i + 1}",
            base_pose=world_pose(ball + 0.45 * direction + [0.0, 0.0, 0.25],
                            [0.0, 0.0, math.degrees(angle) + 180.0]),
            grasp_point=list(scenario.plant.ball.radius * direction),
            initial_guess_deg=[0.0, 60.0, -90.0, 0.0, 30.0, 0.0]))
    scenario.plant.arms = arms
    return scenario
