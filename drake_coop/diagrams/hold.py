"""The cell holding the ball still under any registered controller: constant commands at rest.

:func:`build_hold_diagram` wires the cell with the controller of ``controller`` (a registered
config, :mod:`drake_coop.diagrams.controllers`; by default the gravity-compensation hold) and
commands that hold the ball at its initial pose with no squeeze and no contact force. At the
cell's consistent initial state nothing should move: the plant's reference test, ``drake-coop
demo``, the benchmarks' baseline, and the first test every controller must pass.

The measured wrench of each arm and the ball's state are logged with Drake's ``VectorLogSink``.
"""

import dataclasses as dc

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, VectorLogSink

from drake_coop.config.controllers import GravityCompensationHold, validate_controller
from drake_coop.config.plant import PlantConfig, validate_plant_config
from drake_coop.diagrams.cell import Cell, add_cell
from drake_coop.diagrams.controllers import Commands, ControllerParts, lookup
from drake_coop.diagrams.logs import log_at_ticks
from drake_coop.math.signals import pack_motion


@dc.dataclass
class HoldDiagram:
    """The holding diagram, its cell, its controller, and its loggers."""

    diagram: Diagram
    cell: Cell
    controller: ControllerParts
    wrench_loggers: list[VectorLogSink]   #: h_i of each arm, [f; μ] in world
    ball_logger: VectorLogSink            #: the ball's state, Drake order
    signal_loggers: dict[str, VectorLogSink]  #: the controller's own signals, by name


def add_hold_commands(builder: DiagramBuilder, cell: Cell, X_WO: RigidTransform) -> Commands:
    """Constant commands (C++ sources) holding the ball at X_WO at rest: no squeeze, no contact
    force."""
    at_rest = np.zeros(6)
    sources = {
        "commanded_motion": pack_motion(X_WO.translation(), X_WO.rotation().matrix(), at_rest,
                                        at_rest),
        "commanded_contact_wrench": np.zeros(6),
        "desired_internal_wrenches": np.zeros(6 * len(cell.arms)),
    }
    return Commands(**{
        name: builder.AddNamedSystem(f"held_{name}", ConstantVectorSource(value)).get_output_port()
        for name, value in sources.items()})


def build_hold_diagram(config: PlantConfig, controller=None,
                       log_period: float = 1e-3) -> HoldDiagram:
    """The cell of ``config`` held at its initial pose by ``controller`` (a registered config;
    default :class:`GravityCompensationHold`), both validated here (ConfigError naming the
    field)."""
    controller = GravityCompensationHold() if controller is None else controller
    validate_plant_config(config)
    validate_controller(controller)
    builder = DiagramBuilder()
    cell = add_cell(builder, config)
    commands = add_hold_commands(builder, cell, config.ball.initial_pose.GetDeterministicValue())
    parts = lookup(controller).add(builder, cell, commands, controller)
    wrench_loggers = [log_at_ticks(cell.measured_wrench_output_port(i), builder, log_period)
                      for i in range(len(cell.arms))]
    ball_logger = log_at_ticks(cell.ball_state_output_port(), builder, log_period)
    signal_loggers = {name: log_at_ticks(port, builder, log_period)
                      for name, port in parts.signals.items()}
    return HoldDiagram(builder.Build(), cell, parts, wrench_loggers, ball_logger, signal_loggers)
