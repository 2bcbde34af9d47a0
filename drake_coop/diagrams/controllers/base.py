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

import numpy as np
from pydrake.systems.framework import Context, OutputPort, System

from drake_coop.config import _require_positive, _require_vector
from drake_coop.errors import ConfigError


@dc.dataclass
class Commands:
    """The task's command signals (output ports in the builder), shared by every controller.

    ``commanded_motion`` x_oc (24, :mod:`drake_coop.signals`; on or above the surface),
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


def diagonal_field(value: float):
    """A config field holding the 6 entries of a diagonal gain, each ``value`` by default."""
    return dc.field(default_factory=lambda: [value] * 6)


@dc.dataclass
class MotionControlConfig:
    """Gains of the motion controller (7): diagonals of K_p = diag(K_p,t, K_p,α) and K_v."""

    kp: list[float] = diagonal_field(700.0)
    kv: list[float] = diagonal_field(30.0)


def require_positive_diagonal(field: str, value) -> np.ndarray:
    """The 6 entries of a positive definite diagonal; ConfigError naming ``field`` otherwise."""
    vector = _require_vector(field, value, 6)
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
    _require_positive(f"{field}.rate", config.rate)
    low, high = RATE_RANGE_HZ
    if not low <= config.rate <= high:
        raise ConfigError(f"{field}.rate = {float(config.rate):g}: must be within "
                          f"[{low:g}, {high:g}] Hz (a control rate, in Hz)")
    if hasattr(config, "max_saturation_time"):
        _require_positive(f"{field}.max_saturation_time", config.max_saturation_time)


def validate_motion_gains(field: str, motion: MotionControlConfig) -> None:
    """Proposition 1's K_p, K_v positive definite."""
    require_positive_diagonal(f"{field}.kp", motion.kp)
    require_positive_diagonal(f"{field}.kv", motion.kv)
