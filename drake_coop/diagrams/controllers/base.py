"""What every controller builder receives and returns: the seam between the cell and a controller.

A controller is added to a ``DiagramBuilder`` around a :class:`~drake_coop.diagrams.cell.Cell` by
a function ``add(builder, cell, commands, config) -> ControllerParts``:

* ``cell`` gives the hardware's ports (per arm: state, measured wrench, actuation; the ball's
  state; the measured contact wrench) and each arm's own model;
* ``commands`` gives the task's command ports (:class:`Commands`), the same for every controller;
* ``config`` is the controller's own config dataclass (its YAML tag in a scenario); every
  config has a ``rate`` (Hz), the rate its discrete stages run at (for a continuous controller,
  the period its sampled loop is analysed at), which the summary reports.

:class:`ControllerParts` is the wiring it added. What a controller contributes to the stability
checks (how to hold it at rest, whether it squeezes or presses, its tuning, its designed modes,
the paper's Lyapunov monitor) are hooks of its registry entry
(:class:`drake_coop.diagrams.controllers.Controller`), which read the build through the parts.
A controller knows the cell's ports and nothing of the run; the run knows a controller only
through the parts it returns and its registry entry.
"""

import dataclasses as dc
from collections.abc import Callable

from pydrake.systems.framework import Context, OutputPort, System


@dc.dataclass
class Commands:
    """The task's command signals (output ports in the builder), shared by every controller.

    ``commanded_motion`` x_oc (24, :mod:`drake_coop.math.signals`; on or above the surface),
    ``commanded_contact_wrench`` h_ext,c (6, [f; μ] the object shall exert on the environment),
    ``desired_internal_wrenches`` h_Iid of every arm (6n, [f; μ], world).
    """

    commanded_motion: OutputPort
    commanded_contact_wrench: OutputPort
    desired_internal_wrenches: OutputPort


@dc.dataclass
class ControllerParts:
    """What a controller builder added: its period, the signals to log, its systems."""

    period: float                      #: the control period (s); the stability checks sample it
    signals: dict[str, OutputPort]     #: its own signals to log, by log name (``arm1.x``)
    stages: dict[str, System]          #: its systems by role (for tests, benchmarks, notebooks)
    #: ``configure(context, config)``: set, in a context of the whole diagram, the fields of the
    #: controller's ``config`` that its systems take from their context (its registry entry's
    #: ``context_fields``), so that one built diagram serves configs that differ only in them
    #: (:meth:`drake_coop.diagrams.scenario_diagram.ScenarioDiagram.create_context`); None for a
    #: controller that takes none.
    configure: Callable[[Context, object], None] | None = None
    #: what the controller's own registry hooks keep of this build (its stages by their place in
    #: the controller, its tuning); opaque to everyone else, None for a controller whose hooks
    #: need nothing
    own: object = None


@dc.dataclass(frozen=True)
class DesignedMode:
    """A mode the gains design: natural frequency ω (rad/s) and damping ratio ζ."""

    name: str
    frequency: float
    damping_ratio: float


#: The context fields (below ``controller.``) of a controller whose MotionControllers run its
#: ``motion`` gains: K_p and K_v are the MotionControllers' numeric parameters, and nothing else
#: is built from them (the internal impedance's tuning (22)–(24) is not).
MOTION_GAINS = ("motion.kp", "motion.kv")


def configure_motion_gains(controllers: list) -> Callable[[Context, object], None]:
    """``ControllerParts.configure`` for :data:`MOTION_GAINS`: sets ``config.motion``'s K_p, K_v
    in each of ``controllers`` (MotionControllers)."""
    def configure(context, config) -> None:
        for controller in controllers:
            controller.set_gains(controller.GetMyMutableContextFromRoot(context),
                                 config.motion.kp, config.motion.kv)

    return configure




def rest_unchanged(parts: ControllerParts, context: Context, X_WO, arm_positions) -> None:
    """The registry's ``rest_at`` of a controller with no state that depends on the pose:
    nothing to re-pose."""


def motion_gains_of(config) -> tuple:
    """The registry's ``motion_gains`` of a controller whose motion controllers run
    ``config.motion``: (K_p, K_v) of eq. (7)."""
    return config.motion.kp, config.motion.kv
