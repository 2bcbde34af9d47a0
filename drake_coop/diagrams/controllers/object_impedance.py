"""Object impedance control (a baseline): an impedance between the commanded and the actual object.

After S. A. Schneider and R. H. Cannon, "Object impedance control for cooperative manipulation:
theory and experimental results", IEEE Trans. Robotics and Automation 8(3), 1992, and
F. Caccavale, P. Chiacchio, A. Marino and L. Villani, "Six-DOF impedance control of dual-arm
cooperative manipulators", IEEE/ASME Trans. Mechatronics 13(5), 2008. The law and its
derivation are in :mod:`drake_coop.systems.object_impedance`; :func:`add_object_impedance` wires,
for n arms,

    x_oc, ball state, contact wrench, h_Id ─> ObjectImpedanceController
        ─ [x_o; v_o; a_o*] ─> ObjectToEndEffectors (2) ─ [x_i; v_i; a_i*] ─> MotionController_i
        ─ h_d ─> MotionController_i (its wrench input) ─ τ_i ─> cell

The arm level is eq. (6) with the existing stages: the object's *actual* motion with the
impedance's acceleration a_o*, mapped through the rigid grasp, gives each hand a reference whose
acceleration is a_i* = a_o* + α* × r + ω × (ω × r); a MotionController with K_p = K_v = 0 then
computes τ_i = M_i J_i⁻¹(a_i* − J̇_i q̇_i) + C_i q̇_i + g_i + J_iᵀ h_di, its wrench input fed with
the desired h_di instead of the measured h_i. (With zero gains eq. (7) is u_i = a_i* for the
translation and L⁻¹(Lᵀ α* + L̇ᵀ ω − L̇ ω_i) for the rotation, L of the hand's tiny sensor
deflection from the reference: α* to within that deflection, some 1e-5 rad.)

Unlike the paper's cascade there is no internal-force loop (the squeeze is fed forward through
h_d) and the commanded contact force has no way into the loop: in contact the object is the spring
K_d against the surface, and the contact force goes to K_d times the commanded pose's penetration
of the surface, zero for the paper's task, instead of the commanded force.

The defaults give the object level the paper's external-impedance bandwidth: M_d = 0.1 I,
D_d = 6.28 I, K_d = 98.7 I, critically damped (ζ = 1.00) at √(K_d / M_d) = 31.4 rad/s. The
sampled loop's one-tick spectral radius is then 0.972 in free space (e^{−31.4 T} = 0.969: the
object mode), on the paper's cell at 1 kHz.

In contact the margin is small, and it is the measured contact force that costs it: h_e reaches
the hands' accelerations a_i* through (c) one sample-and-hold later, and that delay takes most
of the damping of the contact mode (√((K_d + S_env) / M_d) = 318 rad/s on the paper's 1e4 N/m
surface): it decays at 11 rad/s instead of D_d / (2 M_d) = 31 rad/s (ρ = 0.989), and a surface
of 2e4 N/m is unstable at 1 kHz (ρ = 1.010; 4e4 N/m: 1.055), while with h_e left out of the law
ρ stays 0.972 for all three (``tests/diagrams/test_object_impedance.py``). The run's end-of-motion
check (:func:`drake_coop.stability.holds.check_end_of_motion_stable`) refuses such a cell before
simulating. The paper's external impedance takes its contact wrenches from a model instead (its
Remark 1).
"""


import numpy as np
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Demultiplexer

from drake_coop.config.controllers import ObjectImpedance
from drake_coop.diagrams.cell import Cell
from drake_coop.diagrams.controllers.base import Commands, ControllerParts
from drake_coop.math.signals import MOTION_SIZE
from drake_coop.systems.motion_controller import MotionController
from drake_coop.systems.object_impedance import ObjectImpedanceController
from drake_coop.systems.object_kinematics import ObjectToEndEffectors

#: ObjectImpedance's context fields (below ``controller.``): M_d, D_d, K_d are the controller's
#: numeric parameter (:meth:`ObjectImpedanceController.set_impedance`), nothing else is built
#: from them.
IMPEDANCE_GAINS = ("inertia", "damping", "stiffness")


def add_object_impedance(builder: DiagramBuilder, cell: Cell, commands: Commands,
                         config: ObjectImpedance) -> ControllerParts:
    """The object impedance around ``cell`` (see the module docstring)."""
    period = 1.0 / config.rate
    plant_config = cell.model.config
    ball = plant_config.ball
    grasps = {arm.name: arm.X_OG for arm in cell.model.arms}
    count = len(cell.model.arms)
    impedance = builder.AddSystem(ObjectImpedanceController(
        grasps=grasps, mass=ball.mass, inertia=cell.model.ball_inertia,
        gravity=[0.0, 0.0, -plant_config.gravity], impedance_inertia=np.diag(config.inertia),
        damping=np.diag(config.damping), stiffness=np.diag(config.stiffness)))
    builder.Connect(commands.commanded_motion, impedance.GetInputPort("commanded_motion"))
    builder.Connect(cell.ball_state_output_port(), impedance.GetInputPort("object_state"))
    builder.Connect(cell.ball_contact_wrench_output_port(),
                    impedance.GetInputPort("contact_wrench"))
    builder.Connect(commands.desired_internal_wrenches,
                    impedance.GetInputPort("desired_internal_wrenches"))
    kinematics = builder.AddSystem(ObjectToEndEffectors(grasps))
    builder.Connect(impedance.GetOutputPort("object_motion"),
                    kinematics.GetInputPort("object_motion"))
    # C++ demultiplexers hand each arm its part (no Python per arm).
    references = builder.AddNamedSystem("hand_references", Demultiplexer([MOTION_SIZE] * count))
    builder.Connect(kinematics.GetOutputPort("desired_motions"), references.get_input_port())
    wrenches = builder.AddNamedSystem("desired_wrench_split", Demultiplexer([6] * count))
    builder.Connect(impedance.GetOutputPort("desired_wrenches"), wrenches.get_input_port())
    stages = {"object_impedance": impedance, "object_to_end_effectors": kinematics}
    signals = {"object_motion": impedance.GetOutputPort("object_motion"),
               "desired_wrenches": impedance.GetOutputPort("desired_wrenches")}
    no_feedback = np.zeros(6)
    for i, arm in enumerate(cell.model.arms):
        controller = builder.AddSystem(MotionController(
            arm.model, no_feedback, no_feedback, period, config.max_saturation_time,
            name=f"{arm.name}_motion_controller", posture=arm.initial_positions,
            before_plant_step=cell.ticks_before_plant_step))
        builder.Connect(references.get_output_port(i), controller.GetInputPort("reference_motion"))
        builder.Connect(cell.arm_state_output_port(i), controller.GetInputPort("arm_state"))
        builder.Connect(wrenches.get_output_port(i), controller.GetInputPort("measured_wrench"))
        builder.Connect(controller.GetOutputPort("joint_torque"), cell.actuation_input_port(i))
        stages[f"{arm.name}/motion_controller"] = controller
        signals[f"{arm.name}.reference_motion"] = references.get_output_port(i)
    def configure(context, config: ObjectImpedance) -> None:
        """M_d, D_d, K_d from ``config`` (:data:`IMPEDANCE_GAINS`), in a context of the diagram."""
        impedance.set_impedance(impedance.GetMyMutableContextFromRoot(context),
                                inertia=np.diag(config.inertia), damping=np.diag(config.damping),
                                stiffness=np.diag(config.stiffness))

    return ControllerParts(period=period, signals=signals, stages=stages, configure=configure)
