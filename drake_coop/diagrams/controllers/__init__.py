"""The controllers a scenario can choose, each by its YAML tag, and the registry that adds them.

A scenario's ``controller`` is one of the config dataclasses below, written in YAML with its type
as a tag (Drake's yaml reads a ``typing.Union`` of dataclasses that way)::

    controller: !HeckCascade
      rate: 1000.0
      ...
    controller: !MotionControlOnly {rate: 1000.0}

:data:`REGISTRY` maps each config type to its :class:`Controller`: the function that adds it to a
builder around the cell (:mod:`drake_coop.diagrams.controllers.base`) and the function that
validates its config, naming the field. Adding a controller is one module (a config dataclass,
its validation, its ``add`` function) and one line in :data:`REGISTRY`.
"""

import dataclasses as dc
import typing
from collections.abc import Callable

from drake_coop.diagrams.controllers.base import (
    MOTION_GAINS,
    Commands,
    ControllerParts,
    MotionControlConfig,
)
from drake_coop.diagrams.controllers.heck_cascade import (
    EnvironmentModelConfig,
    ExternalImpedanceConfig,
    HeckCascade,
    InternalImpedanceConfig,
    InternalImpedanceOnly,
    add_heck_cascade,
    add_internal_impedance_only,
    validate_heck_cascade,
    validate_internal_impedance_only,
)
from drake_coop.diagrams.controllers.holds import (
    GravityCompensationHold,
    JointInverseDynamicsHold,
    add_gravity_compensation_hold,
    add_joint_inverse_dynamics_hold,
    validate_gravity_compensation_hold,
    validate_joint_inverse_dynamics_hold,
)
from drake_coop.diagrams.controllers.hybrid_force_position import (
    HybridForcePosition,
    add_hybrid_force_position,
    validate_hybrid_force_position,
)
from drake_coop.diagrams.controllers.motion_only import (
    MotionControlOnly,
    add_motion_control_only,
    validate_motion_control_only,
)
from drake_coop.diagrams.controllers.object_impedance import (
    IMPEDANCE_GAINS,
    ObjectImpedance,
    add_object_impedance,
    validate_object_impedance,
)
from drake_coop.errors import ConfigError


@dc.dataclass(frozen=True)
class Controller:
    """A registered controller: how to add it, how to validate its config, what it is."""

    add: Callable[..., ControllerParts]
    validate: Callable[[object, str], None]
    summary: str  #: one line, for tables
    #: the config's fields (dotted, below ``controller.``) that its systems take from their
    #: context, set by its parts' ``configure``: a built diagram serves configs that differ
    #: only in them (:mod:`drake_coop.diagrams.scenario_diagram`)
    context_fields: tuple[str, ...] = ()


#: Config type -> controller. The first entry is the default (the paper's).
REGISTRY: dict[type, Controller] = {
    HeckCascade: Controller(add_heck_cascade, validate_heck_cascade,
                            "the paper's cascade: motion, internal and external impedance",
                            MOTION_GAINS),
    MotionControlOnly: Controller(add_motion_control_only, validate_motion_control_only,
                                  "motion control (6)-(10) of the rigidly mapped command",
                                  MOTION_GAINS),
    InternalImpedanceOnly: Controller(add_internal_impedance_only,
                                      validate_internal_impedance_only,
                                      "internal impedance only (Bonitz & Hsia 1996)",
                                      MOTION_GAINS),
    HybridForcePosition: Controller(add_hybrid_force_position, validate_hybrid_force_position,
                                    "hybrid position/force at object level (Raibert & Craig 1981)",
                                    MOTION_GAINS),
    ObjectImpedance: Controller(add_object_impedance, validate_object_impedance,
                                "object impedance (Schneider & Cannon 1992)", IMPEDANCE_GAINS),
    GravityCompensationHold: Controller(add_gravity_compensation_hold,
                                        validate_gravity_compensation_hold,
                                        "gravity compensation, no feedback (holds still)"),
    JointInverseDynamicsHold: Controller(add_joint_inverse_dynamics_hold,
                                         validate_joint_inverse_dynamics_hold,
                                         "Drake's C++ joint inverse dynamics (holds still)"),
}

#: The type of ``Scenario.controller``: any registered config, chosen by its YAML tag.
ControllerConfig = typing.Union[tuple(REGISTRY)]  # noqa: UP007 (Drake's yaml needs a Union)


def controller_name(config) -> str:
    """The controller's name: its config's type name, the YAML tag (``"HeckCascade"``)."""
    return type(config).__name__


def controller_names() -> list[str]:
    """Every registered controller's name, the default first."""
    return [config_type.__name__ for config_type in REGISTRY]


def default_config(name: str):
    """A registered controller's default config, by name; ConfigError naming the choices."""
    for config_type in REGISTRY:
        if config_type.__name__ == name:
            return config_type()
    raise ConfigError(f"controller {name!r}: not a registered controller; one of "
                      f"{', '.join(controller_names())}")


def lookup(config) -> Controller:
    """The registered controller of ``config``; ConfigError if its type is not registered."""
    try:
        return REGISTRY[type(config)]
    except KeyError:
        raise ConfigError(f"controller: {type(config).__name__} is not a registered controller; "
                          f"one of {', '.join(controller_names())}") from None


def validate_controller(config, field: str = "controller") -> None:
    """Raise ConfigError, naming the field by its dotted path, if ``config`` cannot be built."""
    lookup(config).validate(config, field)


__all__ = [
    "REGISTRY",
    "Commands",
    "Controller",
    "ControllerConfig",
    "ControllerParts",
    "EnvironmentModelConfig",
    "ExternalImpedanceConfig",
    "GravityCompensationHold",
    "HeckCascade",
    "HybridForcePosition",
    "InternalImpedanceConfig",
    "InternalImpedanceOnly",
    "JointInverseDynamicsHold",
    "MotionControlConfig",
    "MotionControlOnly",
    "ObjectImpedance",
    "controller_name",
    "controller_names",
    "default_config",
    "lookup",
    "validate_controller",
]
