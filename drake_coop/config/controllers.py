"""The controllers' configs: one dataclass per controller, written in a scenario with its YAML tag.

A scenario's ``controller`` is one of the config dataclasses below, written in YAML with its type
as a tag (Drake's yaml reads a ``typing.Union`` of dataclasses that way)::

    controller: !HeckCascade
      rate: 1000.0
      ...
    controller: !MotionControlOnly {rate: 1000.0}

:data:`CONFIGS` maps each config type to the function that validates it, naming the field; the
first entry is the default (the paper's). What builds each controller is its registry entry in
:mod:`drake_coop.diagrams.controllers`.
"""

import dataclasses as dc
import typing
from collections.abc import Callable

import numpy as np

from drake_coop.config.messages import show
from drake_coop.config.schema import KEEPS_DEFAULT
from drake_coop.config.validation import require_nonnegative, require_positive, require_vector
from drake_coop.errors import ConfigError


def diagonal_field(value: float):
    """A config field holding the 6 entries of a diagonal gain, each ``value`` by default."""
    return dc.field(default_factory=lambda: [value] * 6)


@dc.dataclass
class MotionControlConfig:
    """Gains of the motion controller (7): diagonals of K_p = diag(K_p,t, K_p,α) and K_v; and,
    for an arm of more than six joints, the posture task in its null space: K_n
    (``posture_kp``, 1/s²) and D_n (``posture_kv``, 1/s) pull the joints towards the posture
    they started in without moving the hand (:mod:`drake_coop.systems.motion_controller`)."""

    kp: list[float] = diagonal_field(700.0)
    kv: list[float] = diagonal_field(30.0)
    posture_kp: float = dc.field(default=100.0, metadata={KEEPS_DEFAULT: True})
    posture_kv: float = dc.field(default=20.0, metadata={KEEPS_DEFAULT: True})


def require_positive_diagonal(field: str, value) -> np.ndarray:
    """The 6 entries of a positive definite diagonal; ConfigError naming ``field`` otherwise."""
    vector = require_vector(field, value, 6)
    if np.any(vector <= 0):
        raise ConfigError(
            f"{field} = {[float(v) for v in vector]}: every entry must be > 0 "
            f"(a positive definite diagonal)")
    return vector


#: The controller rates (Hz) a scenario may ask for: below, the stability check alone would take
#: minutes (it simulates one period per state component) and no arm is run that slowly; above,
#: a simulated second takes minutes of Python ticks. Real arms run their loops at 0.5–2 kHz.
RATE_RANGE_HZ = (10.0, 20_000.0)


def validate_rate(field: str, config) -> None:
    """``config.rate`` (Hz, within RATE_RANGE_HZ) and ``config.max_saturation_time`` (s), where
    the config has them."""
    require_positive(f"{field}.rate", config.rate)
    low, high = RATE_RANGE_HZ
    if not low <= config.rate <= high:
        raise ConfigError(f"{field}.rate = {float(config.rate):g}: must be within "
                          f"[{low:g}, {high:g}] Hz (a control rate, in Hz)")
    if hasattr(config, "max_saturation_time"):
        require_positive(f"{field}.max_saturation_time", config.max_saturation_time)


def validate_motion_gains(field: str, motion: MotionControlConfig) -> None:
    """Proposition 1's K_p, K_v positive definite."""
    require_positive_diagonal(f"{field}.kp", motion.kp)
    require_positive_diagonal(f"{field}.kv", motion.kv)
    require_positive(f"{field}.posture_kp", motion.posture_kp)
    require_positive(f"{field}.posture_kv", motion.posture_kv)


@dc.dataclass
class InternalImpedanceConfig:
    """Tuning (22)–(24) of the internal impedance: diagonals of S_i0 (1/s²) and B_i0 (ratio)."""

    stiffness: list[float] = diagonal_field(100.0)
    damping: list[float] = diagonal_field(1.0)


@dc.dataclass
class ExternalImpedanceConfig:
    """The external impedance (16) as the paper gives it: diagonals of D_o, B_o − ΣB_env and
    S_o − ΣS_env (Proposition 2 needs all three positive definite)."""

    inertia: list[float] = diagonal_field(0.1)
    damping: list[float] = diagonal_field(6.28)
    stiffness: list[float] = diagonal_field(98.70)


@dc.dataclass
class EnvironmentModelConfig:
    """What the controller assumes of the environment, model (19): S_env (N/m), B_env (N s/m).

    The contact direction is the surface normal and x_env the ball touching the surface, both
    from the cell's environment. Remark 2: over-estimates keep Proposition 2 satisfied.
    """

    stiffness: float = 1.0e4
    damping: float = 1.0


@dc.dataclass
class HeckCascade:
    """The paper's cascade (YAML tag ``!HeckCascade``): rate (Hz), gains, the environment model,
    the grasp compliance compensation (:mod:`drake_coop.systems.object_kinematics`; uses the
    sensors' stiffness from ``plant.grasp``), the torque-limit watchdog (s beyond a limit
    before the run stops), and ``contact_force_correction``: ``none`` (the paper's: f_c is
    reached only if ``environment_model`` is the surface) or ``adaptive`` (the surface's
    stiffness estimated in contact from the F/T sensors,
    :class:`~drake_coop.systems.external_impedance.ContactForceCorrection`), and
    ``wrench_rate_feedforward``: the torque of eq. (6) aimed at the middle of its tick, the
    model's contact-force rate fed forward over half a tick and the reference acceleration
    advanced by half the last tick's change of x_id's, in free motion too
    (:class:`~drake_coop.systems.motion_controller.MotionController`'s ``wrench_rate_lead``,
    a deviation from the paper's continuous law for its sampled implementation; ``false`` runs
    eq. (6) as printed, its held J_iᵀ h_i a tick's half-change behind a ramping force)."""

    rate: float = 1000.0
    motion: MotionControlConfig = dc.field(default_factory=MotionControlConfig)
    internal_impedance: InternalImpedanceConfig = dc.field(
        default_factory=InternalImpedanceConfig)
    external_impedance: ExternalImpedanceConfig = dc.field(
        default_factory=ExternalImpedanceConfig)
    environment_model: EnvironmentModelConfig = dc.field(default_factory=EnvironmentModelConfig)
    compensate_grasp_compliance: bool = True
    max_saturation_time: float = 0.01
    contact_force_correction: str = "none"
    wrench_rate_feedforward: bool = True


#: The values of ``HeckCascade.contact_force_correction``.
CONTACT_FORCE_CORRECTIONS = ("none", "adaptive")


@dc.dataclass
class InternalImpedanceOnly:
    """Bonitz & Hsia (1996) (YAML tag ``!InternalImpedanceOnly``): the cascade's internal
    impedance and motion controllers with the commanded object motion as the desired one."""

    rate: float = 1000.0
    motion: MotionControlConfig = dc.field(default_factory=MotionControlConfig)
    internal_impedance: InternalImpedanceConfig = dc.field(
        default_factory=InternalImpedanceConfig)
    compensate_grasp_compliance: bool = True
    max_saturation_time: float = 0.01


def validate_internal_impedance_only(config: InternalImpedanceOnly, field: str) -> None:
    """Proposition 1: K_p, K_v, S_i0, B_i0 positive definite (D_i is by construction)."""
    validate_rate(field, config)
    validate_motion_gains(f"{field}.motion", config.motion)
    require_positive_diagonal(f"{field}.internal_impedance.stiffness",
                              config.internal_impedance.stiffness)
    require_positive_diagonal(f"{field}.internal_impedance.damping",
                              config.internal_impedance.damping)


def validate_heck_cascade(config: HeckCascade, field: str) -> None:
    """Propositions 1–2: the gains positive definite, and D_o, B_o − ΣB_env, S_o − ΣS_env too."""
    validate_internal_impedance_only(config, field)
    for name in ("inertia", "damping", "stiffness"):
        require_positive_diagonal(f"{field}.external_impedance.{name}",
                                  getattr(config.external_impedance, name))
    require_positive(f"{field}.environment_model.stiffness", config.environment_model.stiffness)
    require_nonnegative(f"{field}.environment_model.damping", config.environment_model.damping)
    if config.contact_force_correction not in CONTACT_FORCE_CORRECTIONS:
        raise ConfigError(f"{field}.contact_force_correction = "
                          f"{show(config.contact_force_correction)}: must be one of "
                          f"{', '.join(CONTACT_FORCE_CORRECTIONS)}")


@dc.dataclass
class MotionControlOnly:
    """The motion controller alone (YAML tag ``!MotionControlOnly``): rate (Hz), K_p, K_v, and
    the torque-limit watchdog (s)."""

    rate: float = 1000.0
    motion: MotionControlConfig = dc.field(default_factory=MotionControlConfig)
    max_saturation_time: float = 0.01


def validate_motion_control_only(config: MotionControlOnly, field: str) -> None:
    """K_p, K_v positive definite (Proposition 1's part for (10))."""
    validate_rate(field, config)
    validate_motion_gains(f"{field}.motion", config.motion)


@dc.dataclass
class HybridForcePosition:
    """Hybrid position/force control at object level (YAML tag ``!HybridForcePosition``).

    ``rate`` (Hz), the motion controller's and the internal impedance's gains, the grasp
    compliance compensation and the torque-limit watchdog (s) as in
    :class:`~drake_coop.diagrams.controllers.heck_cascade.InternalImpedanceOnly`; the force loop:
    ``environment_stiffness`` the model s_env (N/m) the integral gain is designed for,
    ``force_bandwidth`` the loop's pole k_i s_env (rad/s), so k_i = force_bandwidth /
    environment_stiffness (m/(N s)); ``max_depth`` (m) the clamp of δ against windup.
    """

    rate: float = 1000.0
    motion: MotionControlConfig = dc.field(default_factory=MotionControlConfig)
    internal_impedance: InternalImpedanceConfig = dc.field(
        default_factory=InternalImpedanceConfig)
    compensate_grasp_compliance: bool = True
    max_saturation_time: float = 0.01
    environment_stiffness: float = 1.0e4
    force_bandwidth: float = 31.4
    max_depth: float = 0.005

    @property
    def integral_gain(self) -> float:
        """k_i (m/(N s)) = force_bandwidth / environment_stiffness."""
        return self.force_bandwidth / self.environment_stiffness


def validate_hybrid_force_position(config: HybridForcePosition, field: str) -> None:
    """K_p, K_v, S_i0, B_i0 positive definite; the model stiffness, the force bandwidth and the
    depth clamp positive."""
    validate_internal_impedance_only(config, field)
    for name in ("environment_stiffness", "force_bandwidth", "max_depth"):
        require_positive(f"{field}.{name}", getattr(config, name))


@dc.dataclass
class ObjectImpedance:
    """Object impedance control (YAML tag ``!ObjectImpedance``): rate (Hz), the diagonals of the
    object impedance M_d (``inertia``: kg, kg m²), D_d (``damping``) and K_d (``stiffness``),
    translation then rotation, and the torque-limit watchdog (s)."""

    rate: float = 1000.0
    inertia: list[float] = diagonal_field(0.1)
    damping: list[float] = diagonal_field(6.28)
    stiffness: list[float] = diagonal_field(98.70)
    max_saturation_time: float = 0.01


def validate_object_impedance(config: ObjectImpedance, field: str) -> None:
    """A positive rate and watchdog; M_d, D_d, K_d positive definite diagonals."""
    validate_rate(field, config)
    for name in ("inertia", "damping", "stiffness"):
        require_positive_diagonal(f"{field}.{name}", getattr(config, name))


@dc.dataclass
class GravityCompensationHold:
    """Gravity compensation with the wrench feed-forward (YAML tag ``!GravityCompensationHold``),
    at ``rate`` (Hz)."""

    rate: float = 1000.0


def validate_gravity_compensation_hold(config: GravityCompensationHold, field: str) -> None:
    """A positive rate."""
    validate_rate(field, config)


@dc.dataclass
class JointInverseDynamicsHold:
    """Drake's InverseDynamicsController holding the initial joints (YAML tag
    ``!JointInverseDynamicsHold``): joint stiffness ``kp`` (1/s²; K_d = 2√K_p, K_i = 0).
    ``rate`` (Hz) is only the period the stability analysis samples this continuous loop at."""

    kp: float = 700.0
    rate: float = 1000.0


def validate_joint_inverse_dynamics_hold(config: JointInverseDynamicsHold, field: str) -> None:
    """A positive joint stiffness and rate."""
    require_positive(f"{field}.kp", config.kp)
    validate_rate(field, config)


#: Config type -> its validation; the first entry is the default (the paper's).
CONFIGS: dict[type, Callable[[object, str], None]] = {
    HeckCascade: validate_heck_cascade,
    MotionControlOnly: validate_motion_control_only,
    InternalImpedanceOnly: validate_internal_impedance_only,
    HybridForcePosition: validate_hybrid_force_position,
    ObjectImpedance: validate_object_impedance,
    GravityCompensationHold: validate_gravity_compensation_hold,
    JointInverseDynamicsHold: validate_joint_inverse_dynamics_hold,
}

#: The type of ``Scenario.controller``: any controller's config, chosen by its YAML tag.
ControllerConfig = typing.Union[tuple(CONFIGS)]  # noqa: UP007 (Drake's yaml needs a Union)


def controller_name(config) -> str:
    """The controller's name: its config's type name, the YAML tag (``"HeckCascade"``)."""
    return type(config).__name__


def controller_names() -> list[str]:
    """Every registered controller's name, the default first."""
    return [config_type.__name__ for config_type in CONFIGS]


def default_config(name: str):
    """A registered controller's default config, by name; ConfigError naming the choices."""
    for config_type in CONFIGS:
        if config_type.__name__ == name:
            return config_type()
    raise ConfigError(f"controller {name!r}: not a registered controller; one of "
                      f"{', '.join(controller_names())}")


def validate_controller(config, field: str = "controller") -> None:
    """Raise ConfigError, naming the field by its dotted path, if ``config`` cannot be built."""
    try:
        validate = CONFIGS[type(config)]
    except KeyError:
        raise ConfigError(f"controller: {type(config).__name__} is not a registered controller; "
                          f"one of {', '.join(controller_names())}") from None
    validate(config, field)
