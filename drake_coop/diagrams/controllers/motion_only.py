"""Motion control only: each arm tracks the commanded object motion mapped rigidly to its hand.

The baseline with the paper's first stage alone, eqs. (6)–(10): x_ir = x_id, the hand's motion
rigidly attached to the commanded object motion x_oc (eq. (2), :class:`ObjectToEndEffectors`),
tracked by the inverse-dynamics motion controller with the measured-wrench feed-forward J_iᵀ h_i.
There is no internal-force or contact-force loop: the squeeze is whatever the hands' position
errors make of the stiff grasp, and the commanded contact force has no way into the loop (the
commanded pose lies on the surface). This is cooperative control as a pure position task
(e.g. the "master/slave" schemes reviewed by Caccavale & Uchiyama, "Cooperative manipulators",
Springer Handbook of Robotics, 2008).
"""


from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Demultiplexer

from drake_coop.config.controllers import MotionControlOnly
from drake_coop.diagrams.cell import Cell
from drake_coop.diagrams.controllers.base import Commands, ControllerParts, configure_motion_gains
from drake_coop.math.signals import MOTION_SIZE
from drake_coop.systems.motion_controller import MotionController
from drake_coop.systems.object_kinematics import ObjectToEndEffectors


def add_motion_control_only(builder: DiagramBuilder, cell: Cell, commands: Commands,
                            config: MotionControlOnly) -> ControllerParts:
    """x_oc -> x_id (rigid grasp) -> MotionController_i -> τ_i, for every arm."""
    period = 1.0 / config.rate
    kinematics = builder.AddSystem(ObjectToEndEffectors(
        {arm.name: arm.X_OG for arm in cell.model.arms}))
    builder.Connect(commands.commanded_motion, kinematics.GetInputPort("object_motion"))
    references = builder.AddNamedSystem(
        "hand_references", Demultiplexer([MOTION_SIZE] * len(cell.model.arms)))
    builder.Connect(kinematics.GetOutputPort("desired_motions"), references.get_input_port())
    stages, signals = {"object_to_end_effectors": kinematics}, {}
    for i, arm in enumerate(cell.model.arms):
        controller = builder.AddSystem(MotionController(
            arm.model, config.motion.kp, config.motion.kv, period, config.max_saturation_time,
            name=f"{arm.name}_motion_controller", posture=arm.initial_positions,
            posture_gains=(config.motion.posture_kp, config.motion.posture_kv),
            before_plant_step=cell.ticks_before_plant_step))
        builder.Connect(references.get_output_port(i), controller.GetInputPort("reference_motion"))
        builder.Connect(cell.arm_state_output_port(i), controller.GetInputPort("arm_state"))
        builder.Connect(cell.measured_wrench_output_port(i),
                        controller.GetInputPort("measured_wrench"))
        builder.Connect(controller.GetOutputPort("joint_torque"), cell.actuation_input_port(i))
        stages[f"{arm.name}/motion_controller"] = controller
        signals[f"{arm.name}.reference_motion"] = references.get_output_port(i)
    return ControllerParts(period=period, signals=signals, stages=stages,
                           configure=configure_motion_gains(
                               [stages[f"{arm.name}/motion_controller"]
                                for arm in cell.model.arms]))
