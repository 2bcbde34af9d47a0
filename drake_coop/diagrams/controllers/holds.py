"""Holds: controllers that ignore every command and keep the arms where they start.

* :class:`GravityCompensationHold`: every arm balances its own weight and the load it feels,
  τ_i = g_i(q_i) + J_iᵀ h_i (:class:`~drake_coop.systems.GravityCompensation`, eq. (6) with no
  motion feedback). Started at the cell's consistent initial state it holds the ball where it is
  (``drake-coop demo``); under a task it shows what the cell does with no controller at all. The
  plant's reference test and the benchmarks' baseline.
* :class:`JointInverseDynamicsHold`: Drake's C++ ``InverseDynamicsController`` on each arm's own
  model holding the initial joint positions (PD with K_d = 2√K_p, no wrench feed-forward: it
  sags a little under the ball), a continuous system evaluated by the integrator: the reference
  cost of a controller that needs no Python per tick.
"""


import numpy as np
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_coop.config.controllers import GravityCompensationHold, JointInverseDynamicsHold
from drake_coop.diagrams.cell import Cell
from drake_coop.diagrams.controllers.base import Commands, ControllerParts
from drake_coop.systems.gravity_compensation import GravityCompensation


def add_gravity_compensation_hold(builder: DiagramBuilder, cell: Cell, commands: Commands,
                                  config: GravityCompensationHold) -> ControllerParts:
    """One GravityCompensation per arm; the commands are left unconnected to anything."""
    period = 1.0 / config.rate
    stages = {}
    for i, arm in enumerate(cell.model.arms):
        system = builder.AddNamedSystem(f"{arm.name}_gravity_compensation",
                                        GravityCompensation(arm.model, period,
                                                            cell.ticks_before_plant_step))
        builder.Connect(cell.arm_state_output_port(i), system.GetInputPort("arm_state"))
        builder.Connect(cell.measured_wrench_output_port(i),
                        system.GetInputPort("measured_wrench"))
        builder.Connect(system.GetOutputPort("joint_torque"), cell.actuation_input_port(i))
        stages[f"{arm.name}/gravity_compensation"] = system
    return ControllerParts(period=period, signals={}, stages=stages)


def add_joint_inverse_dynamics_hold(builder: DiagramBuilder, cell: Cell, commands: Commands,
                                    config: JointInverseDynamicsHold) -> ControllerParts:
    """One C++ InverseDynamicsController per arm, its desired state the initial one."""
    stages = {}
    for i, arm in enumerate(cell.model.arms):
        gains = np.full(arm.model.num_joints, config.kp)
        system = builder.AddNamedSystem(
            f"{arm.name}_inverse_dynamics",
            InverseDynamicsController(arm.model.plant, gains, 0 * gains, 2 * np.sqrt(gains),
                                      False))
        desired = builder.AddNamedSystem(f"{arm.name}_held_state", ConstantVectorSource(
            np.concatenate((arm.initial_positions, np.zeros(arm.model.num_joints)))))
        builder.Connect(cell.arm_state_output_port(i), system.get_input_port_estimated_state())
        builder.Connect(desired.get_output_port(), system.get_input_port_desired_state())
        builder.Connect(system.get_output_port_control(), cell.actuation_input_port(i))
        stages[f"{arm.name}/inverse_dynamics"] = system
        stages[f"{arm.name}/held_state"] = desired
    return ControllerParts(period=1.0 / config.rate, signals={}, stages=stages,
                           own=[stages[f"{arm.name}/held_state"] for arm in cell.model.arms])


def rest_joint_hold(parts: ControllerParts, context, X_WO, arm_positions) -> None:
    """The registry's ``rest_at`` of the joint inverse-dynamics hold: hold the joints where the
    re-posed arms are (its parts' ``own``: each arm's held-state source)."""
    for source, q in zip(parts.own, arm_positions, strict=True):
        source.get_mutable_source_value(source.GetMyMutableContextFromRoot(context)
                                        ).SetFromVector(np.concatenate((q, np.zeros(len(q)))))
