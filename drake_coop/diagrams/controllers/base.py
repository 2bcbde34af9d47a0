"""What every controller builder receives and returns: the seam between the cell and a controller.

A controller is added to a ``DiagramBuilder`` around a :class:`~drake_coop.diagrams.cell.Cell` by
a function ``add(builder, cell, commands, config, tuning=None) -> ControllerParts``:

* ``cell`` gives the hardware's ports (per arm: state, measured wrench, actuation; the ball's
  state; the measured contact wrench) and each arm's own model;
* ``commands`` gives the task's command ports (:class:`Commands`), the same for every controller;
* ``config`` is the controller's own config dataclass (its YAML tag in a scenario); every
  config has a ``rate`` (Hz), the rate its discrete stages run at (for a continuous controller,
  the period its sampled loop is analysed at), which the summary reports;
* ``tuning`` is what an earlier build of the same controller returned as
  :attr:`ControllerParts.tuning`, to rebuild it at another pose with the same gains (the
  end-of-motion stability check, :func:`drake_coop.run.check_end_of_motion_stable`).

A controller knows the cell's ports and nothing of the run; the run knows a controller only
through the :class:`ControllerParts` it returns.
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
    """What a controller builder added, as far as the run needs to know."""

    period: float                      #: the control period (s); the stability checks sample it
    signals: dict[str, OutputPort]     #: the controller's own signals to log, by log name
    stages: dict[str, System]          #: its systems by role (for tests, benchmarks, notebooks)
    tuning: object = None              #: opaque; give it back to ``add`` to rebuild elsewhere
    #: False for a controller that leaves some motions without feedback (a gravity-compensation
    #: hold): its sampled loop is marginal by design, and the run's stability checks then
    #: refuse only a loop that grows (spectral radius beyond 1 + ``drake_coop.run.MARGINAL``).
    asymptotically_stable: bool = True
    #: ``rest_at(context, X_WO, arm_positions)``: put the controller's state, in a context of
    #: the whole diagram, at rest holding the ball at X_WO (the arms at ``arm_positions``), with
    #: the gains it has. The end-of-motion stability check re-poses the built diagram with it;
    #: None (the default, for a controller that does not say) makes the check rebuild the
    #: diagram at that pose instead, passing ``tuning``.
    rest_at: object = None
    #: True for a controller that squeezes the object with the task's h_Iid: the stability
    #: checks along the path then hold the loop with that squeeze in the sensors
    #: (:func:`drake_coop.run.held_radius`); a controller that ignores it (a hold) is checked
    #: with empty sensors, its own equilibrium.
    squeezes: bool = False
    #: True for a controller that presses the task's commanded contact force by design (the
    #: cascade): the end-of-motion check then holds the loop in contact, the ball where the
    #: surface gives that force (:func:`drake_coop.run.pressed_rest`); False (the default)
    #: holds it at a bare touch, for a controller that does not press by itself.
    presses: bool = False
    #: ``configure(context, config)``: set, in a context of the whole diagram, the fields of the
    #: controller's ``config`` that its systems take from their context (its registry entry's
    #: ``context_fields``), so that one built diagram serves configs that differ only in them
    #: (:meth:`drake_coop.diagrams.scenario_diagram.ScenarioDiagram.create_context`); None for a
    #: controller that takes none.
    configure: Callable[[Context, object], None] | None = None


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


