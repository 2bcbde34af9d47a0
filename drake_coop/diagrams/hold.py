"""The cell holding the ball still: the plant's reference test, demo and benchmark baseline.

:func:`build_hold_diagram` wires the cooperative plant with one holding controller per arm:

* ``"gravity_compensation"`` — :class:`~drake_coop.systems.GravityCompensation`, the paper's
  eq. (6) with no motion feedback, τ_i = g_i + J_iᵀ h_i, a Python system run at ``period``;
* ``"inverse_dynamics"`` — Drake's C++ ``InverseDynamicsController`` on the arm's own model,
  holding the initial joint positions (K_p = 700, K_d = 2√700, K_i = 0, no wrench feed-forward:
  it sags a little under the ball), a continuous system evaluated by the integrator.

The measured wrench of each arm and the ball's state are logged with Drake's ``VectorLogSink``.
"""

import dataclasses as dc

import numpy as np
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, VectorLogSink

from drake_coop.config import PlantConfig
from drake_coop.diagrams.cooperative_plant import CooperativePlant, add_cooperative_plant
from drake_coop.systems.gravity_compensation import GravityCompensation

HOLD_CONTROLLERS = ("gravity_compensation", "inverse_dynamics")


@dc.dataclass
class HoldDiagram:
    """The holding diagram, its plant, and its loggers."""

    diagram: Diagram
    cell: CooperativePlant
    wrench_loggers: list[VectorLogSink]   #: h_i of each arm, [f; μ] in world
    ball_logger: VectorLogSink            #: the ball's state, Drake order


def build_hold_diagram(
    config: PlantConfig, controller: str = "gravity_compensation", period: float = 1e-3
) -> HoldDiagram:
    """The cell of ``config`` holding its initial pose with ``controller`` (see module doc)."""
    if controller not in HOLD_CONTROLLERS:
        raise ValueError(f"controller = {controller!r}: must be one of {HOLD_CONTROLLERS}")
    builder = DiagramBuilder()
    cell = add_cooperative_plant(builder, config)
    for i, arm in enumerate(cell.arms):
        if controller == "gravity_compensation":
            system = builder.AddNamedSystem(
                f"{arm.name}_gravity_compensation", GravityCompensation(arm.model, period)
            )
            builder.Connect(cell.arm_state_output_port(i), system.GetInputPort("arm_state"))
            builder.Connect(
                cell.measured_wrench_output_port(i), system.GetInputPort("measured_wrench")
            )
            torque = system.GetOutputPort("joint_torque")
        else:
            gains = np.full(arm.model.num_joints, 700.0)
            system = builder.AddNamedSystem(
                f"{arm.name}_inverse_dynamics",
                InverseDynamicsController(arm.model.plant, gains, 0 * gains, 2 * np.sqrt(gains),
                                          False),
            )
            desired = builder.AddSystem(ConstantVectorSource(
                np.concatenate((arm.initial_positions, np.zeros(arm.model.num_joints)))
            ))
            builder.Connect(cell.arm_state_output_port(i), system.get_input_port_estimated_state())
            builder.Connect(desired.get_output_port(), system.get_input_port_desired_state())
            torque = system.get_output_port_control()
        builder.Connect(torque, cell.actuation_input_port(i))
    wrench_loggers = [
        LogVectorOutput(cell.measured_wrench_output_port(i), builder, period)
        for i in range(len(cell.arms))
    ]
    ball_logger = LogVectorOutput(cell.ball_state_output_port(), builder, period)
    return HoldDiagram(builder.Build(), cell, wrench_loggers, ball_logger)
