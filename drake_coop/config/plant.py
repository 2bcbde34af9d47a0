"""Typed configuration of the cooperative cell, loaded from YAML with Drake's yaml tools.

One :class:`PlantConfig` holds everything physical about the cell of the paper's section VI: the
arms and where their bases stand, where each hand grasps the ball, the ball, the force/torque
sensors that make up the tight grasp, and the environment surface. The defaults *are* the paper's
cell. :func:`validate_plant_config` checks a configuration before anything is built and raises a
:class:`ConfigError` that names the field and its allowed range.

YAML round trip::

    from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
    text = yaml_dump_typed(PlantConfig())
    config = load_plant_config(text)
"""

import dataclasses as dc
import math
from pathlib import Path

import numpy as np
from pydrake.common import schema
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlantConfig

from drake_coop.config.loader import load_typed
from drake_coop.config.messages import show
from drake_coop.config.objects import check_object
from drake_coop.config.schema import KEEPS_DEFAULT
from drake_coop.config.validation import (
    require_nonnegative,
    require_positive,
    require_vector,
    require_world_pose,
)
from drake_coop.errors import ConfigError
from drake_coop.models import ARM_DESCRIPTIONS, DEFAULT_ARM, ArmDescription, HandMount


def world_pose(translation, rpy_deg=(0.0, 0.0, 0.0)) -> schema.Transform:
    """A pose in world for a config field: ``translation`` (m), roll-pitch-yaw ``rpy_deg``."""
    pose = schema.Transform()
    pose.translation = np.array(translation, dtype=float)
    pose.rotation = schema.Rotation()
    pose.rotation.set_rpy_deg(np.array(rpy_deg, dtype=float))
    return pose


@dc.dataclass
class HandConfig:
    """The 6-axis force/torque sensor and the short rigid hand an arm's flange carries.

    Both are solid cylinders of ``radius`` (m) on the flange's axis: the sensor ``sensor_length``
    m long and ``sensor_mass`` kg, then the hand ``hand_length`` m and ``hand_mass`` kg, whose
    end is the tool frame T_i, where the hand holds the ball. The defaults are a 0.3 kg
    sensor of 35 mm (an ATI Axia80-class sensor with its adapter) and a 0.4 kg, 10 cm hand.
    Arms whose model file has its own hand (the built-in arm) take none.
    """

    sensor_mass: float = 0.3
    sensor_length: float = 0.035
    hand_mass: float = 0.4
    hand_length: float = 0.1
    radius: float = 0.04


@dc.dataclass
class ArmConfig:
    """One arm: its model, its base pose in world and where its hand holds the ball.

    ``model`` names a row of :data:`drake_coop.models.ARM_DESCRIPTIONS` (``drake_coop_arm``, the
    paper's human-sized arm and the default; ``panda``; ``ur5``) or an entry of
    ``plant.arm_models`` (any URDF or SDF file). ``hand`` is the sensor and hand on the flange of
    an arm that has one (all but the built-in arm).

    ``grasp_point`` is the grasp point on the ball's surface, in the ball frame (m). The hand's tool
    frame is placed there with its x axis pointing at the ball's centre (the hand presses into the
    ball) and turned by ``grasp_roll_deg`` about that axis; at zero roll its z axis is as close to
    the ball frame's z axis as possible (its y axis when the grasp is at a pole).
    ``initial_guess_deg`` seeds the inverse kinematics of the initial configuration and thereby
    picks the arm's posture (elbow down, wrist unflipped); empty, the model's home posture.
    ``torque_limits_Nm`` are the drives' limits, joint by joint from the base; empty, the model
    file's effort limits (the built-in arm's: 80/80/60 N m at shoulder and elbow, 15 N m at the
    wrist); every controller's torque is saturated there.
    """

    name: str = "arm"
    model: str = dc.field(default=DEFAULT_ARM, metadata={KEEPS_DEFAULT: True})
    base_pose: schema.Transform = dc.field(default_factory=lambda: world_pose([0.0, 0.0, 0.8]))
    grasp_point: list[float] = dc.field(default_factory=lambda: [0.0, -0.1, 0.0])
    grasp_roll_deg: float = 0.0
    initial_guess_deg: list[float] = dc.field(default_factory=list,
                                              metadata={KEEPS_DEFAULT: True})
    torque_limits_Nm: list[float] = dc.field(default_factory=list,
                                             metadata={KEEPS_DEFAULT: True})
    hand: HandConfig = dc.field(default_factory=HandConfig, metadata={KEEPS_DEFAULT: True})


@dc.dataclass
class ArmModelConfig:
    """An arm model from a file: a URDF or SDF that Drake parses.

    ``file`` is a path or a ``package://`` URL (``packages`` maps each package name it uses to its
    folder); ``base_frame`` is welded to the world at the arm's base pose; ``joints`` are its
    revolute joints from base to flange; the hand (``plant.arms[i].hand``) is mounted on
    ``flange_frame``, or, with ``flange_frame`` empty, the model has its own and ``tool_frame``
    is where it holds. ``home_deg`` is a posture that seeds the inverse kinematics. Masses,
    inertias and joint limits are the file's. A URDF is read as its chain from base to flange
    (:mod:`drake_coop.robots.descriptions`).
    """

    file: str = ""
    base_frame: str = ""
    joints: list[str] = dc.field(default_factory=list)
    flange_frame: str = ""
    tool_frame: str = "tool"
    home_deg: list[float] = dc.field(default_factory=list)
    packages: dict[str, str] = dc.field(default_factory=dict)


def _paper_arms() -> list[ArmConfig]:
    # Section VI: two identical arms that hold the ball between them, like a person holding a ball
    # in front of the chest: shoulders 0.5 m apart and 0.25 m above the ball's start.
    return [
        ArmConfig(
            name="arm1",
            base_pose=world_pose([0.0, -0.25, 0.8]),
            grasp_point=[0.0, -0.1, 0.0],
            initial_guess_deg=[10.0, 60.0, -90.0, 0.0, 30.0, 60.0],
        ),
        ArmConfig(
            name="arm2",
            base_pose=world_pose([0.0, 0.25, 0.8]),
            grasp_point=[0.0, 0.1, 0.0],
            initial_guess_deg=[-10.0, 60.0, -90.0, 0.0, 30.0, -60.0],
        ),
    ]


@dc.dataclass
class BallConfig:
    """The manipulated object: a rigid solid ball (the paper: radius 0.1 m, mass 0.1 kg).

    ``initial_pose`` is the desired pose of the ball's centre frame T_o at t = 0 in world; the arms'
    initial joint positions are solved from it and the grasp.
    """

    radius: float = 0.1
    mass: float = 0.1
    initial_pose: schema.Transform = dc.field(default_factory=lambda: world_pose([0.35, 0.0, 0.55]))


@dc.dataclass
class GraspConfig:
    """The tight grasp: each hand holds the ball through a stiff 6-axis force/torque sensor.

    The sensor is a linear spring–damper between the hand's tool frame and the ball's grasp frame
    (Drake's ``LinearBushingRollPitchYaw``); its wrench is what the sensor measures. Translational
    stiffness in N/m along each axis, rotational stiffness in N m/rad about each axis. The default
    rotational value is the translational one times (0.1 m)², the same deflection at the ball's
    surface under a force or its moment. The default, 2.5e5 N/m (20 µm under a hand's 5 N of
    squeeze), is what a 6-axis sensor behind a gripper's fingers and pads gives (sensors alone:
    1e7–1e8 N/m); the grasp study (docs/results.md) shows why it is the cheapest that passes.

    ``damping_ratio`` ζ sets the dampers, c_t = 2ζ√(k_t m) and c_r = 2ζ√(k_r I) with the ball's
    mass m and inertia I: the ratio of the ball hanging in one sensor. Gripper pads are lossy; a
    lightly damped grasp (ζ = 0.05) made the 1 kHz cascade ring unstably at 2.5e5–1e7 N/m,
    ζ = 0.2 was stable throughout (the grasp study, docs/results.md).
    """

    translational_stiffness: float = 2.5e5
    rotational_stiffness: float = 2.5e3
    damping_ratio: float = 0.2


@dc.dataclass
class EnvironmentConfig:
    """The environment: a horizontal surface at ``height`` (the paper: z_env = 0.4 m).

    Its contact with the ball follows the paper's model (19) in the surface normal: a spring of
    ``stiffness`` (N/m) and a damper of ``damping`` (N s/m). Drake's compliant point contact makes
    the spring exact (both geometries get twice the stiffness: in series they give ``stiffness``).
    Its damping is Hunt–Crossley, proportional to penetration, f = k x (1 + d ẋ), so a constant
    damper cannot be represented; d is chosen so the damping equals ``damping`` at the penetration
    where the spring carries ``damping_reference_force`` (the paper's 5 N contact force):
    d = damping / damping_reference_force. ``friction`` is the Coulomb coefficient (model (19) has
    no tangential force, hence 0).
    """

    height: float = 0.4
    stiffness: float = 1.0e4
    damping: float = 1.0
    damping_reference_force: float = 5.0
    friction: float = 0.0


#: The longest discrete plant step (s) the cell accepts: the slowest control period allowed.
MAX_TIME_STEP = 0.01


#: The largest deflection a commanded force may cause, as a fraction of the ball's radius: of each
#: grasp sensor under its share of the squeeze, of the surface under the contact force.
MAX_DEFLECTION_FRACTION = 0.1


def squeeze_force_limit(config: "PlantConfig") -> tuple[float, str]:
    """The largest commanded squeeze (N) the cell models, and why: its share per arm deflects
    each grasp sensor (``grasp.translational_stiffness``) by :data:`MAX_DEFLECTION_FRACTION` of
    the ball's radius."""
    stiffness = config.grasp.translational_stiffness
    limit = MAX_DEFLECTION_FRACTION * config.ball.radius * stiffness * len(config.arms)
    return limit, f"its share deflects each grasp sensor ({stiffness:g} N/m)"


def contact_force_limit(config: "PlantConfig") -> tuple[float, str]:
    """The largest commanded contact force (N) the cell models, and why: it presses the ball
    into the surface (``environment.stiffness``) by :data:`MAX_DEFLECTION_FRACTION` of the
    ball's radius."""
    stiffness = config.environment.stiffness
    limit = MAX_DEFLECTION_FRACTION * config.ball.radius * stiffness
    return limit, f"it presses the ball into the surface ({stiffness:g} N/m)"


#: The limit of each commanded force, by the task's name for it.
COMMANDED_FORCE_LIMITS = {"squeeze": squeeze_force_limit, "contact": contact_force_limit}


def require_commanded_force(field: str, value: float, limit, config: "PlantConfig") -> None:
    """Refuse a commanded force ``value`` (N) above its ``limit`` in ``config``
    (:func:`squeeze_force_limit` or :func:`contact_force_limit`): the cell's model of a stiff
    grasp and a compliant surface ends there."""
    largest, what = limit(config)
    if value > largest:
        deflection = MAX_DEFLECTION_FRACTION * config.ball.radius
        raise ConfigError(f"{field} = {show(value)}: must be at most {largest:g} N ({what} by "
                          f"{value / largest * deflection:.3g} m, beyond a tenth of the ball's "
                          f"radius, {deflection:g} m)")


def is_discrete(config: "PlantConfig") -> bool:
    """Whether ``config``'s plant is discrete (``formulation.time_step`` > 0, SAP)."""
    return config.formulation.time_step > 0


def discrete_formulation(time_step: float = 1e-3) -> MultibodyPlantConfig:
    """The discrete cell's formulation: Drake's SAP solver at ``time_step``, point contact,
    live output ports (:func:`continuous_formulation`)."""
    return MultibodyPlantConfig(time_step=time_step, discrete_contact_approximation="sap",
                                contact_model="point", use_sampled_output_ports=False)


def continuous_formulation() -> MultibodyPlantConfig:
    """The cell's MultibodyPlant formulation: continuous time, compliant point contact.

    ``use_sampled_output_ports`` is false (Drake ignores it at ``time_step: 0``), so a file that
    sets only ``time_step`` (and ``discrete_contact_approximation``) gets the discrete cell's
    live ports: a sampled plant steps as an unrestricted update, which lands together with the
    controllers' ticks instead of after them (:mod:`drake_coop.systems.ticks`), and keeps its
    step in abstract state, which the one-tick stability checks cannot perturb
    (:func:`_validate_formulation`)."""
    return MultibodyPlantConfig(time_step=0.0, contact_model="point",
                                use_sampled_output_ports=False)


#: Drake's names for ``discrete_contact_approximation`` and ``contact_surface_representation``.
DISCRETE_CONTACT_APPROXIMATIONS = ("", "tamsi", "sap", "similar", "lagged")
#: The approximations Drake's SAP solver steps (with constraints): the discrete cell's choice.
#: They differ only in how friction is approximated; ``lagged`` takes the normal force of the
#: step before, which removes ``sap``'s normal-force error on a slide with friction (the
#: convex approximation's μ v_t δt of "gliding": +0.25 N on 5 N at 5 cm/s, μ = 0.5, 1 ms).
SAP_APPROXIMATIONS = ("sap", "similar", "lagged")
CONTACT_SURFACE_REPRESENTATIONS = ("polygon", "triangle")


@dc.dataclass
class PlantConfig:
    """The cooperative cell: n >= 2 arms, the ball they hold, the grasp sensors, the environment.

    ``arm_models`` names arm models from files, for ``arms[i].model`` (:class:`ArmModelConfig`).
    ``formulation`` is Drake's own :class:`~pydrake.multibody.plant.MultibodyPlantConfig`, applied
    as Drake's ``AddMultibodyPlant`` applies it (a file may leave it out:
    :func:`continuous_formulation`). Continuous (``time_step: 0``, the default): the grasp
    sensors are force elements (``LinearBushingRollPitchYaw``); discrete (``time_step`` > 0,
    ``discrete_contact_approximation: sap``, :func:`discrete_formulation`): they are compliant
    distance constraints, which SAP treats implicitly; the contact is the paper's point
    spring–damper (19) on both (:mod:`drake_coop.diagrams.cell`).
    """

    arms: list[ArmConfig] = dc.field(default_factory=_paper_arms)
    ball: BallConfig = dc.field(default_factory=BallConfig)
    grasp: GraspConfig = dc.field(default_factory=GraspConfig)
    environment: EnvironmentConfig = dc.field(default_factory=EnvironmentConfig)
    gravity: float = 9.81
    arm_models: dict[str, ArmModelConfig] = dc.field(default_factory=dict,
                                                     metadata={KEEPS_DEFAULT: True})
    formulation: MultibodyPlantConfig = dc.field(default_factory=continuous_formulation,
                                                 metadata={KEEPS_DEFAULT: True})


def load_plant_config(text: str, source: str = "plant configuration") -> PlantConfig:
    """Parse YAML text into a validated :class:`PlantConfig`; a key left out takes its default
    (every other problem is refused as in a scenario, :func:`drake_coop.config.loader.load_typed`).
    """
    if not text.strip():
        raise ConfigError(f"{source}: the plant configuration file is empty (drake-coop config "
                          f"--plant prints one)")
    config = load_typed(text, PlantConfig, source, allow_missing=True)
    validate_plant_config(config, prefix="")
    return config


# ---------------------------------------------------------------------------------------------
# Validation

#: How far (m) a grasp point may lie off the ball's surface.
GRASP_SURFACE_TOLERANCE = 1e-6
#: The closest two hands may grasp (m, between grasp points) and two bases stand (m).
MIN_GRASP_SEPARATION = 0.02
MIN_BASE_SEPARATION = 0.1
#: How far (m) the ball may start below the surface: round-off only (a pose computed on the
#: surface, 0.5 − 0.1 m, can come out 1e-16 m below it).
SURFACE_TOLERANCE = 1e-9


def _require_apart(config: PlantConfig, field: str, minimum: float, where, what: str,
                   p: str) -> None:
    """Every two arms' ``where(arm)`` at least ``minimum`` m apart (two hands cannot hold the
    ball at one point, two arms cannot stand in one place)."""
    points = [where(arm) for arm in config.arms]
    for i in range(len(points)):
        for j in range(i):
            distance = float(np.linalg.norm(points[i] - points[j]))
            if distance < minimum:
                raise ConfigError(
                    f"{p}arms[{i}].{field}: {distance:.3g} m from {p}arms[{j}].{field}; "
                    f"two {what} at least {minimum:g} m apart")


#: The longest arm name (characters): names become model instances, frames and log keys.
MAX_NAME_LENGTH = 32


def validate_plant_config(config: PlantConfig, prefix: str = "plant.",
                          typed: bool = False) -> None:
    """Raise :class:`ConfigError`, naming the field (``prefix`` + its path) and its allowed range,
    if ``config`` is unusable (``prefix=""`` for a plant-only file). Each field is first checked
    to be of its type (:func:`~drake_coop.config.objects.check_object`), unless ``typed`` says
    that was done.

    Checks ranges, shapes and the grasp's geometry; whether each arm can reach its grasp is
    checked when the initial configuration is solved
    (:func:`drake_coop.robots.initial_conditions.solve_initial_state`).
    """
    p = prefix
    if not typed:
        check_object(config, PlantConfig, prefix.rstrip("."))
    if len(config.arms) < 2:
        raise ConfigError(
            f"{p}arms: {len(config.arms)} arm(s) given; cooperative manipulation needs at least 2"
        )
    names = [arm.name for arm in config.arms]
    for i, arm in enumerate(config.arms):
        if not (isinstance(arm.name, str) and arm.name.isidentifier()
                and len(arm.name) <= MAX_NAME_LENGTH):
            raise ConfigError(f"{p}arms[{i}].name = {show(arm.name)}: must be an identifier "
                              f"(letters, digits, _) of 1 to {MAX_NAME_LENGTH} characters")
        if arm.name in names[:i]:
            raise ConfigError(f"{p}arms[{i}].name = {arm.name!r}: arm names must be unique")
    ball = config.ball
    require_positive(f"{p}ball.radius", ball.radius)
    require_positive(f"{p}ball.mass", ball.mass)
    require_world_pose(f"{p}ball.initial_pose", ball.initial_pose)
    for i, arm in enumerate(config.arms):
        require_world_pose(f"{p}arms[{i}].base_pose", arm.base_pose)
        point = require_vector(f"{p}arms[{i}].grasp_point", arm.grasp_point, 3)
        distance = float(np.linalg.norm(point))
        if abs(distance - ball.radius) > GRASP_SURFACE_TOLERANCE:
            raise ConfigError(
                f"{p}arms[{i}].grasp_point = {show(point)}: must lie on the ball's surface, "
                f"|grasp_point| = {p}ball.radius = {ball.radius:g} m (within "
                f"{GRASP_SURFACE_TOLERANCE:g} m); it is {distance:.6g} m from the centre"
            )
        if not (isinstance(arm.grasp_roll_deg, (int, float))
                and math.isfinite(arm.grasp_roll_deg)):
            raise ConfigError(f"{p}arms[{i}].grasp_roll_deg = {show(arm.grasp_roll_deg)}: "
                              f"must be a finite angle (deg)")
        known = {**ARM_DESCRIPTIONS, **config.arm_models}
        if not (isinstance(arm.model, str) and arm.model in known):
            raise ConfigError(f"{p}arms[{i}].model = {show(arm.model)}: must name an arm model; "
                              f"the models: {', '.join(known)}")
        description = arm_description(config, arm)
        joints = len(description.joints)
        if len(arm.initial_guess_deg) or not description.home_deg:
            require_vector(f"{p}arms[{i}].initial_guess_deg", arm.initial_guess_deg, joints)
        if len(arm.torque_limits_Nm):
            limits = require_vector(f"{p}arms[{i}].torque_limits_Nm", arm.torque_limits_Nm,
                                    joints)
            if not (limits > 0).all():
                raise ConfigError(f"{p}arms[{i}].torque_limits_Nm = {show(limits)}: every limit "
                                  f"must be > 0 N m (or leave it empty: the model file's)")
        if description.mounts_hand:
            _validate_hand(arm.hand, f"{p}arms[{i}].hand")
        elif arm.hand != HandConfig():
            raise ConfigError(f"{p}arms[{i}].hand: the arm model {arm.model!r} has its own hand "
                              f"in its model file; leave hand out")
    _require_apart(config, "grasp_point", MIN_GRASP_SEPARATION,
                   lambda arm: np.asarray(arm.grasp_point, dtype=float), "hands must grasp", p)
    _require_apart(config, "base_pose", MIN_BASE_SEPARATION,
                   lambda arm: arm.base_pose.GetDeterministicValue().translation(),
                   "bases must stand", p)
    for name, model in config.arm_models.items():
        _validate_arm_model(name, model, f"{p}arm_models.{name}")
    grasp = config.grasp
    require_positive(f"{p}grasp.translational_stiffness", grasp.translational_stiffness)
    require_positive(f"{p}grasp.rotational_stiffness", grasp.rotational_stiffness)
    require_nonnegative(f"{p}grasp.damping_ratio", grasp.damping_ratio)
    env = config.environment
    if not isinstance(env.height, (int, float)) or not math.isfinite(env.height):
        raise ConfigError(f"{p}environment.height = {show(env.height)}: must be a finite "
                          f"number (m)")
    require_positive(f"{p}environment.stiffness", env.stiffness)
    require_nonnegative(f"{p}environment.damping", env.damping)
    require_positive(f"{p}environment.damping_reference_force", env.damping_reference_force)
    require_nonnegative(f"{p}environment.friction", env.friction)
    require_nonnegative(f"{p}gravity", config.gravity)
    _validate_formulation(config.formulation, f"{p}formulation")
    X_WO = config.ball.initial_pose.GetDeterministicValue()
    bottom = X_WO.translation()[2] - ball.radius
    if bottom < env.height - SURFACE_TOLERANCE:
        raise ConfigError(
            f"{p}ball.initial_pose: the ball's lowest point (z = {bottom:.4g} m) must not be "
            f"below {p}environment.height = {env.height:g} m"
        )


def _validate_hand(hand: HandConfig, p: str) -> None:
    for field in ("sensor_mass", "hand_mass"):
        require_nonnegative(f"{p}.{field}", getattr(hand, field))
    for field in ("sensor_length", "hand_length", "radius"):
        require_positive(f"{p}.{field}", getattr(hand, field))


def _validate_arm_model(name: str, model: ArmModelConfig, p: str) -> None:
    """Refuse an arm model from a file that cannot describe an arm, naming the field; whether
    the file holds the frames and joints it names is checked when it is parsed
    (:func:`drake_coop.robots.descriptions.add_arm`)."""
    if name in ARM_DESCRIPTIONS:
        raise ConfigError(f"{p}: {name!r} is a built-in arm model; give yours another name")
    if not name.isidentifier():
        raise ConfigError(f"{p}: the name {name!r} must be an identifier (letters, digits, _)")
    if not (isinstance(model.file, str) and model.file):
        raise ConfigError(f"{p}.file = {show(model.file)}: must be a URDF or SDF file (a path "
                          f"or a package:// URL)")
    suffix = model.file.rsplit(".", 1)[-1].lower()
    if suffix not in ("urdf", "sdf"):
        raise ConfigError(f"{p}.file = {model.file!r}: must end in .urdf or .sdf")
    if "://" not in model.file and not Path(model.file).is_file():
        raise ConfigError(f"{p}.file = {model.file!r}: no such file (relative paths are from the "
                          f"working directory, {Path.cwd()})")
    for field in ("base_frame",):
        if not getattr(model, field):
            raise ConfigError(f"{p}.{field}: must name a frame of {model.file!r}")
    if not model.flange_frame and not model.tool_frame:
        raise ConfigError(f"{p}: give flange_frame (the cell mounts a hand there) or tool_frame "
                          f"(the model's own hand)")
    if not model.joints or not all(isinstance(j, str) and j for j in model.joints):
        raise ConfigError(f"{p}.joints = {show(model.joints)}: must name the arm's revolute "
                          f"joints, base to flange")
    if len(model.home_deg):
        require_vector(f"{p}.home_deg", model.home_deg, len(model.joints))
    for package, folder in model.packages.items():
        if not Path(folder).is_dir():
            raise ConfigError(f"{p}.packages.{package} = {folder!r}: no such folder")


def arm_description(config: PlantConfig, arm: ArmConfig) -> ArmDescription:
    """The model ``arm`` names: a row of :data:`~drake_coop.models.ARM_DESCRIPTIONS` or the
    :class:`ArmModelConfig` of ``config.arm_models`` it names."""
    if arm.model in ARM_DESCRIPTIONS:
        return ARM_DESCRIPTIONS[arm.model]
    model = config.arm_models[arm.model]
    file = model.file if "://" in model.file else str(Path(model.file).resolve())
    return ArmDescription(
        file, model.base_frame, tuple(model.joints),
        tool_frame=model.tool_frame if not model.flange_frame else "tool",
        flange_frame=model.flange_frame, home_deg=tuple(float(x) for x in model.home_deg),
        packages=tuple(sorted((name, str(Path(folder).resolve()))
                              for name, folder in model.packages.items())))


def hand_mount(config: PlantConfig, arm: ArmConfig) -> HandMount | None:
    """The sensor and hand on ``arm``'s flange (None for an arm model that has its own)."""
    if not arm_description(config, arm).mounts_hand:
        return None
    return HandMount(**dc.asdict(arm.hand))


def initial_guess(config: PlantConfig, arm: ArmConfig) -> np.ndarray:
    """The joint positions (rad) that seed ``arm``'s inverse kinematics: its
    ``initial_guess_deg``, or its model's home posture."""
    guess = arm.initial_guess_deg if len(arm.initial_guess_deg) else \
        arm_description(config, arm).home_deg
    return np.radians(np.asarray(guess, dtype=float))


def torque_limits(arm: ArmConfig) -> tuple[float, ...] | None:
    """``arm``'s drive limits (N m), or None: its model file's."""
    return tuple(float(x) for x in arm.torque_limits_Nm) if len(arm.torque_limits_Nm) else None


def _validate_formulation(formulation: MultibodyPlantConfig, p: str) -> None:
    """Refuse a plant formulation the cell cannot be built with, naming the field."""
    if not isinstance(formulation, MultibodyPlantConfig):
        raise ConfigError(f"{p}: must be a MultibodyPlantConfig")
    if not (isinstance(formulation.time_step, (int, float)) and math.isfinite(
            formulation.time_step) and 0.0 <= formulation.time_step <= MAX_TIME_STEP):
        raise ConfigError(
            f"{p}.time_step = {show(formulation.time_step)}: must be 0 (a continuous plant) or "
            f"within (0, {MAX_TIME_STEP:g}] s (a discrete plant, with "
            f"discrete_contact_approximation: sap)")
    if (formulation.time_step > 0
            and formulation.discrete_contact_approximation not in SAP_APPROXIMATIONS):
        raise ConfigError(
            f"{p}.discrete_contact_approximation = "
            f"{show(formulation.discrete_contact_approximation)}: a discrete cell takes one of "
            f"{', '.join(repr(a) for a in SAP_APPROXIMATIONS)} (its sensors are compliant "
            f"constraints, which only Drake's SAP solver supports)")
    if formulation.time_step > 0 and formulation.use_sampled_output_ports is not False:
        raise ConfigError(
            f"{p}.use_sampled_output_ports = "
            f"{str(formulation.use_sampled_output_ports).lower()}: must "
            f"be false on a discrete cell (a sampled plant takes its step as an unrestricted "
            f"update, together with the controllers' ticks, so the step would apply the torques "
            f"of the tick before, and keeps it in abstract state the one-tick stability checks "
            f"cannot difference)")
    if formulation.contact_model != "point":
        raise ConfigError(f"{p}.contact_model = {show(formulation.contact_model)}: must be "
                          f"'point' (the surface is the paper's point spring-damper, model (19))")
    for field, allowed in (("discrete_contact_approximation", DISCRETE_CONTACT_APPROXIMATIONS),
                           ("contact_surface_representation", CONTACT_SURFACE_REPRESENTATIONS)):
        value = getattr(formulation, field)
        if value not in allowed:
            raise ConfigError(f"{p}.{field} = {show(value)}: must be one of "
                              f"{', '.join(repr(a) for a in allowed)}")
    require_positive(f"{p}.penetration_allowance", formulation.penetration_allowance)
    require_positive(f"{p}.stiction_tolerance", formulation.stiction_tolerance)
    require_nonnegative(f"{p}.sap_near_rigid_threshold", formulation.sap_near_rigid_threshold)


# ---------------------------------------------------------------------------------------------
# Derived quantities


def grasp_damping(config: PlantConfig) -> tuple[float, float]:
    """(c_t in N s/m, c_r in N m s/rad) of each sensor, from ``grasp.damping_ratio``."""
    grasp, ball = config.grasp, config.ball
    inertia = 0.4 * ball.mass * ball.radius**2
    return (2.0 * grasp.damping_ratio * math.sqrt(grasp.translational_stiffness * ball.mass),
            2.0 * grasp.damping_ratio * math.sqrt(grasp.rotational_stiffness * inertia))


def grasp_frame_pose(arm: ArmConfig) -> RigidTransform:
    """X_OG: the grasp frame on the ball, in the ball frame (see :class:`ArmConfig`)."""
    point = np.asarray(arm.grasp_point, dtype=float)
    x = -point / np.linalg.norm(point)
    up = np.array([0.0, 0.0, 1.0]) if abs(x[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    z = up - (up @ x) * x
    z /= np.linalg.norm(z)
    y = np.cross(z, x)
    R_OG = RotationMatrix(np.column_stack((x, y, z))) @ RotationMatrix.MakeXRotation(
        math.radians(arm.grasp_roll_deg)
    )
    return RigidTransform(R_OG, point)
