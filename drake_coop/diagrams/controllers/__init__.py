"""The controllers a scenario can choose, and the registry that builds them.

:data:`REGISTRY` maps each controller's config type (:mod:`drake_coop.config.controllers`, its
YAML tag in a scenario) to its :class:`Controller`: the function that adds it to a builder around
the cell (:mod:`drake_coop.diagrams.controllers.base`), a one-line summary, and the config's
fields its systems take from their context. Adding a controller is a config dataclass with its
validation (:mod:`drake_coop.config.controllers`), one module here with its ``add`` function, and
one line in :data:`REGISTRY`; from outside the package, :func:`register`.
"""

import dataclasses as dc
from collections.abc import Callable

from drake_coop.config.controllers import (
    CONFIGS,
    GravityCompensationHold,
    HeckCascade,
    HybridForcePosition,
    InternalImpedanceOnly,
    JointInverseDynamicsHold,
    MotionControlOnly,
    ObjectImpedance,
    controller_names,
)
from drake_coop.diagrams.controllers.base import MOTION_GAINS, Commands, ControllerParts
from drake_coop.diagrams.controllers.heck_cascade import (
    add_heck_cascade,
    add_internal_impedance_only,
)
from drake_coop.diagrams.controllers.holds import (
    add_gravity_compensation_hold,
    add_joint_inverse_dynamics_hold,
)
from drake_coop.diagrams.controllers.hybrid_force_position import add_hybrid_force_position
from drake_coop.diagrams.controllers.motion_only import add_motion_control_only
from drake_coop.diagrams.controllers.object_impedance import (
    IMPEDANCE_GAINS,
    add_object_impedance,
)
from drake_coop.errors import ConfigError


@dc.dataclass(frozen=True)
class Controller:
    """A registered controller: how to add it, what it is."""

    add: Callable[..., ControllerParts]
    summary: str  #: one line, for tables
    #: the config's fields (dotted, below ``controller.``) that its systems take from their
    #: context, set by its parts' ``configure``: a built diagram serves configs that differ
    #: only in them (:mod:`drake_coop.diagrams.scenario_diagram`)
    context_fields: tuple[str, ...] = ()


#: Config type -> controller, in the order of :data:`drake_coop.config.controllers.CONFIGS`.
REGISTRY: dict[type, Controller] = {
    HeckCascade: Controller(add_heck_cascade,
                            "the paper's cascade: motion, internal and external impedance",
                            MOTION_GAINS),
    MotionControlOnly: Controller(add_motion_control_only,
                                  "motion control (6)-(10) of the rigidly mapped command",
                                  MOTION_GAINS),
    InternalImpedanceOnly: Controller(add_internal_impedance_only,
                                      "internal impedance only (Bonitz & Hsia 1996)",
                                      MOTION_GAINS),
    HybridForcePosition: Controller(add_hybrid_force_position,
                                    "hybrid position/force at object level (Raibert & Craig 1981)",
                                    MOTION_GAINS),
    ObjectImpedance: Controller(add_object_impedance,
                                "object impedance (Schneider & Cannon 1992)", IMPEDANCE_GAINS),
    GravityCompensationHold: Controller(add_gravity_compensation_hold,
                                        "gravity compensation, no feedback (holds still)"),
    JointInverseDynamicsHold: Controller(add_joint_inverse_dynamics_hold,
                                         "Drake's C++ joint inverse dynamics (holds still)"),
}
assert list(REGISTRY) == list(CONFIGS), "every controller config has one registry entry"


def register(config_type: type, validate: Callable[[object, str], None],
             controller: Controller) -> None:
    """Register a controller from outside the package: its config type (its YAML tag from then
    on), the validation of its config (raising ConfigError naming the field) and its entry."""
    CONFIGS[config_type] = validate
    REGISTRY[config_type] = controller


def unregister(config_type: type) -> None:
    """Undo :func:`register`."""
    del CONFIGS[config_type]
    del REGISTRY[config_type]


def lookup(config) -> Controller:
    """The registered controller of ``config``; ConfigError if its type is not registered."""
    try:
        return REGISTRY[type(config)]
    except KeyError:
        raise ConfigError(f"controller: {type(config).__name__} is not a registered controller; "
                          f"one of {', '.join(controller_names())}") from None


__all__ = ["REGISTRY", "Commands", "Controller", "ControllerParts", "lookup", "register",
           "unregister"]
