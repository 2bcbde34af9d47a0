"""The controllers a scenario can choose, and the registry that builds them.

:data:`REGISTRY` maps each controller's config type (:mod:`drake_coop.config.controllers`, its
YAML tag in a scenario) to its :class:`Controller`: the function that adds it to a builder around
the cell (:mod:`drake_coop.diagrams.controllers.base`), a one-line summary, the config's fields
its systems take from their context, and the hooks through which the stability checks
(:mod:`drake_coop.stability`) and the paper's Lyapunov monitor read it. Every hook has a default
that fits a controller which says nothing more: adding a controller is a config dataclass with
its validation (:mod:`drake_coop.config.controllers`), one module here with its ``add`` function,
and one line in :data:`REGISTRY`; from outside the package, :func:`register`.
"""

import dataclasses as dc
from collections.abc import Callable

from pydrake.systems.framework import Context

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
from drake_coop.diagrams.controllers import heck_cascade
from drake_coop.diagrams.controllers.base import (
    MOTION_GAINS,
    Commands,
    ControllerParts,
    DesignedMode,
    motion_gains_of,
    rest_unchanged,
)
from drake_coop.diagrams.controllers.heck_cascade import (
    add_heck_cascade,
    add_internal_impedance_only,
)
from drake_coop.diagrams.controllers.holds import (
    add_gravity_compensation_hold,
    add_joint_inverse_dynamics_hold,
    rest_joint_hold,
)
from drake_coop.diagrams.controllers.hybrid_force_position import add_hybrid_force_position
from drake_coop.diagrams.controllers.motion_only import add_motion_control_only
from drake_coop.diagrams.controllers.object_impedance import (
    IMPEDANCE_GAINS,
    add_object_impedance,
)
from drake_coop.errors import ConfigError
from drake_coop.systems.lyapunov_monitor import MonitoredStages


@dc.dataclass(frozen=True)
class Controller:
    """A registered controller: how to add it, what it is, and what it gives the stability
    checks.

    The hooks that take ``parts`` read a build of this controller (the
    :class:`~drake_coop.diagrams.controllers.base.ControllerParts` its ``add`` returned, its
    ``own`` included); those that take ``config`` read its config.
    """

    #: ``add(builder, cell, commands, config) -> ControllerParts``
    #: (:mod:`drake_coop.diagrams.controllers.base`)
    add: Callable[..., ControllerParts]
    summary: str  #: one line, for tables
    #: the config's fields (dotted, below ``controller.``) that its systems take from their
    #: context, set by its parts' ``configure``: a built diagram serves configs that differ
    #: only in them (:mod:`drake_coop.diagrams.scenario_diagram`)
    context_fields: tuple[str, ...] = ()
    #: False for a controller that leaves some motions without feedback (a gravity-compensation
    #: hold): its sampled loop is marginal by design, and the stability checks then refuse only a
    #: loop that grows (spectral radius beyond 1 + :data:`drake_coop.stability.holds.MARGINAL`)
    asymptotically_stable: bool = True
    #: True for a controller that squeezes the object with the task's h_Iid: the held checks
    #: then hold the loop with that squeeze in the sensors
    #: (:func:`drake_coop.stability.holds.held_radius`); one that ignores it (a hold) is checked
    #: with empty sensors, its own equilibrium
    squeezes: bool = False
    #: True for a controller that presses the task's commanded contact force by design (the
    #: cascade): the end-of-motion check then holds the loop in contact, the ball where the
    #: surface gives that force (:func:`drake_coop.stability.holds.pressed_rest`); False holds it
    #: at a bare touch
    presses: bool = False
    #: ``rest_at(parts, context, X_WO, arm_positions)``: put the controller's state, in a context
    #: of the whole diagram, at rest holding the ball at X_WO (the arms at ``arm_positions``),
    #: with the gains it has; the held checks re-pose the built diagram with it. None: the
    #: checks rebuild the scenario at that pose instead (with no squeeze)
    rest_at: Callable[[ControllerParts, Context, object, list], None] | None = None
    #: ``tuning(parts)``: each arm's (D_i, S_i, B_i) of the internal impedance as tuned at the
    #: start, eq. (22), for a controller tuned there; the paper's conditions check them
    #: (Proposition 1, Lemma 3) and the cause search re-tunes them at the end of the motion.
    #: None: no such tuning
    tuning: Callable[[ControllerParts], list] | None = None
    #: ``add_tuned(builder, cell, commands, config, tuning)``: ``add`` with ``tuning`` (what the
    #: ``tuning`` hook gave of an earlier build) instead of tuning at the cell's initial pose,
    #: to rebuild the controller elsewhere with the same gains
    #: (``build_diagram(tuning=...)``); None for a controller without ``tuning``
    add_tuned: Callable[..., ControllerParts] | None = None
    #: ``motion_gains(config)``: (K_p, K_v) of its motion controllers, eq. (7), checked positive
    #: definite (Proposition 1); None: no motion controller
    motion_gains: Callable[[object], tuple] | None = None
    #: ``external_impedance(config)``: (gains, environment model) of its external impedance,
    #: eq. (16) (the configs' ``ExternalImpedanceConfig`` and ``EnvironmentModelConfig``),
    #: checked by Proposition 2 and Remark 2; None: no external impedance
    external_impedance: Callable[[object], tuple] | None = None
    #: ``designed_modes(config)``: the modes its gains design
    #: (:class:`~drake_coop.diagrams.controllers.base.DesignedMode`); None: none stated
    designed_modes: Callable[[object], list[DesignedMode]] | None = None
    #: ``lyapunov_stages(parts)``: the stages the paper's Lyapunov monitor reads
    #: (:class:`~drake_coop.systems.lyapunov_monitor.MonitoredStages`), for a controller that
    #: carries it (the paper's cascade); its gains are then taken when the diagram is built.
    #: None: no monitor
    lyapunov_stages: Callable[[ControllerParts], MonitoredStages] | None = None


#: Config type -> controller, in the order of :data:`drake_coop.config.controllers.CONFIGS`.
REGISTRY: dict[type, Controller] = {
    HeckCascade: Controller(
        add_heck_cascade, "the paper's cascade: motion, internal and external impedance",
        MOTION_GAINS, squeezes=True, presses=True, rest_at=heck_cascade.rest_at,
        tuning=heck_cascade.start_tuning, add_tuned=add_heck_cascade,
        motion_gains=motion_gains_of, external_impedance=heck_cascade.external_impedance_of,
        designed_modes=heck_cascade.designed_modes,
        lyapunov_stages=heck_cascade.lyapunov_stages),
    MotionControlOnly: Controller(
        add_motion_control_only, "motion control (6)-(10) of the rigidly mapped command",
        MOTION_GAINS, rest_at=rest_unchanged, motion_gains=motion_gains_of),
    InternalImpedanceOnly: Controller(
        add_internal_impedance_only, "internal impedance only (Bonitz & Hsia 1996)",
        MOTION_GAINS, squeezes=True, rest_at=heck_cascade.rest_at,
        tuning=heck_cascade.start_tuning, add_tuned=add_internal_impedance_only,
        motion_gains=motion_gains_of),
    HybridForcePosition: Controller(
        add_hybrid_force_position, "hybrid position/force at object level (Raibert & Craig 1981)",
        MOTION_GAINS, squeezes=True, rest_at=heck_cascade.rest_at,
        tuning=heck_cascade.start_tuning, add_tuned=add_hybrid_force_position,
        motion_gains=motion_gains_of),
    ObjectImpedance: Controller(
        add_object_impedance, "object impedance (Schneider & Cannon 1992)", IMPEDANCE_GAINS,
        squeezes=True, rest_at=rest_unchanged),
    GravityCompensationHold: Controller(
        add_gravity_compensation_hold, "gravity compensation, no feedback (holds still)",
        asymptotically_stable=False, rest_at=rest_unchanged),
    JointInverseDynamicsHold: Controller(
        add_joint_inverse_dynamics_hold, "Drake's C++ joint inverse dynamics (holds still)",
        rest_at=rest_joint_hold),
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
