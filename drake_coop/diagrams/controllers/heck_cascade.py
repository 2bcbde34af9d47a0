"""The paper's cascade (Heck et al. 2013), and the cascade without its external stage.

:func:`add_heck_cascade` wires, for n arms (see the cascade's drawing in docs/architecture.md):

    x_oc, h_ext,c ─> ExternalImpedance (16) ─ x_od ─> ObjectToEndEffectors (2)
        ─ x_id ─> InternalImpedance_i (12) ─ x_ir ─> MotionController_i (6) ─ τ_i ─> cell
    cell ─ q_i, q̇_i; h_i ─> InternalWrenchEstimator (II-C) ─ h_Ii ─> InternalImpedance_i
    h_Iid ─> InternalImpedance_i

Every stage is a discrete system at ``rate`` (1 kHz by default): the stateful stages (the two
impedances, the motion controllers) update once per tick; the stateless ones (kinematics,
estimator) are output computations evaluated on demand at the ticks. The impedance matrices are
tuned once from each arm's initial configuration, eq. (22).

What the cascades give the stability checks through their registry entries: :func:`rest_at`
(the impedances' followers re-posed), :func:`start_tuning` (each arm's D_i, S_i, B_i as tuned at the
start; the builders take it back to rebuild with the same gains), :func:`external_impedance_of`,
:func:`designed_modes` and, for the paper's cascade, :func:`lyapunov_stages` (what the paper's
Lyapunov monitor reads). A build keeps what they read in its parts' ``own``
(:class:`CascadeBuild`).

:func:`add_internal_impedance_only` is the baseline of Bonitz & Hsia, "Internal force-based
impedance control for cooperating manipulators", IEEE Trans. Robotics and Automation 12(1), 1996
(the paper's reference [5]): the same internal impedance and motion controllers, but the commanded
object pose is sent straight to the object (x_od = x_oc), with no external impedance; the
commanded contact force therefore has no way into the loop.
"""

import dataclasses as dc
import math

import numpy as np
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Demultiplexer, Multiplexer

from drake_coop.config.controllers import HeckCascade, InternalImpedanceOnly
from drake_coop.diagrams.cell import Cell
from drake_coop.diagrams.controllers.base import (
    Commands,
    ControllerParts,
    DesignedMode,
    configure_motion_gains,
)
from drake_coop.math.impedance import tuned_impedance
from drake_coop.math.signals import MOTION_SIZE, pack_motion
from drake_coop.robots.initial_conditions import grasp_stiffness_on_object
from drake_coop.systems.external_impedance import (
    ContactForceCorrection,
    EnvironmentModel,
    ExternalImpedance,
)
from drake_coop.systems.internal_impedance import InternalImpedance
from drake_coop.systems.internal_wrench_estimator import InternalWrenchEstimator
from drake_coop.systems.lyapunov_monitor import MonitoredStages
from drake_coop.systems.motion_controller import MotionController
from drake_coop.systems.object_kinematics import (
    GraspComplianceCompensation,
    ObjectToEndEffectors,
    SqueezeDeflection,
    WrenchRateShares,
)


@dc.dataclass
class CascadeBuild:
    """What a cascade's registry hooks read of one build (its parts' ``own``)."""

    tuning: list[tuple]                 #: each arm's (D_i, S_i, B_i), eq. (22)
    grasps: list                        #: each arm's X_OG, in the cell's order
    internal_impedances: list           #: each arm's InternalImpedance
    motion_controllers: list            #: each arm's MotionController
    reference_motions: list             #: each arm's x_ir port (the motion controller's input)
    desired_motions: list               #: each arm's x_id port
    estimator: object                   #: the InternalWrenchEstimator
    desired_object_motion: object       #: the x_od port
    external_impedance: object = None   #: the ExternalImpedance (None without the stage)
    force_commanded_motion: object = None  #: its x_oc moved f_c / S_env into the surface


def rest_at(parts: ControllerParts, context, X_WO, arm_positions) -> None:
    """The registry's ``rest_at``: the impedances' followers at rest at the held pose X_WO (the
    motion controllers' torques are set by their initialization events)."""
    own, at_rest = parts.own, np.zeros(6)
    if own.external_impedance is not None:
        stage = own.external_impedance
        stage.set_follower(stage.GetMyMutableContextFromRoot(context), pack_motion(
            X_WO.translation(), X_WO.rotation().matrix(), at_rest, at_rest))
    for X_OG, stage in zip(own.grasps, own.internal_impedances, strict=True):
        X_WE = X_WO @ X_OG
        stage.set_follower(stage.GetMyMutableContextFromRoot(context), pack_motion(
            X_WE.translation(), X_WE.rotation().matrix(), at_rest, at_rest))


def start_tuning(parts: ControllerParts) -> list[tuple]:
    """The registry's ``tuning``: each arm's (D_i, S_i, B_i) as tuned at the start, eq. (22)."""
    return parts.own.tuning


def external_impedance_of(config: HeckCascade) -> tuple:
    """The registry's ``external_impedance``: the cascade's gains of (16) and its environment
    model."""
    return config.external_impedance, config.environment_model


def lyapunov_stages(parts: ControllerParts) -> MonitoredStages:
    """The registry's ``lyapunov_stages``: the stages of the paper's cascade the Lyapunov monitor
    reads."""
    own = parts.own
    return MonitoredStages(
        motion_controllers=own.motion_controllers, internal_impedances=own.internal_impedances,
        reference_motions=own.reference_motions, desired_motions=own.desired_motions,
        external_impedance=own.external_impedance,
        wrench_split=own.estimator.GetOutputPort("wrench_split"),
        force_commanded_motion=own.force_commanded_motion,
        desired_object_motion=own.desired_object_motion)


def designed_modes(config: HeckCascade) -> list[DesignedMode]:
    """The modes the cascade's gains design, one per distinct gain (rad/s, damping ratio):
    the motion error dynamics (10), ω = √K_p, ζ = K_v / (2√K_p); the internal impedance
    (23)–(24) in D_i's coordinates, ω = √S_i0, ζ = B_i0; the external impedance (21),
    ω = √((S_o − ΣS_env) / D_o), ζ = (B_o − ΣB_env) / (2√((S_o − ΣS_env) D_o))."""
    modes = set()
    for kp, kv in zip(config.motion.kp, config.motion.kv, strict=True):
        modes.add(("motion error (10)", math.sqrt(kp), kv / (2.0 * math.sqrt(kp))))
    internal = config.internal_impedance
    for s0, b0 in zip(internal.stiffness, internal.damping, strict=True):
        modes.add(("internal impedance (23)-(24)", math.sqrt(s0), b0))
    external = config.external_impedance
    for d, b, s in zip(external.inertia, external.damping, external.stiffness, strict=True):
        modes.add(("external impedance (21)", math.sqrt(s / d), b / (2.0 * math.sqrt(s * d))))
    return [DesignedMode(*mode) for mode in sorted(modes)]


def add_heck_cascade(builder: DiagramBuilder, cell: Cell, commands: Commands,
                     config: HeckCascade, tuning: list[tuple] | None = None) -> ControllerParts:
    """The paper's cascade around ``cell`` (see the module docstring).

    ``tuning`` gives each arm's (D_i, S_i, B_i) instead of tuning them at the cell's initial
    configuration (what :func:`start_tuning` gave of an earlier build; the registry's
    ``add_tuned``).
    """
    return _add_cascade(builder, cell, commands, config, tuning, external=True)


def add_internal_impedance_only(builder: DiagramBuilder, cell: Cell, commands: Commands,
                                config: InternalImpedanceOnly,
                                tuning: list[tuple] | None = None) -> ControllerParts:
    """Bonitz & Hsia's internal impedance: the cascade with x_od = x_oc (``tuning`` as for
    :func:`add_heck_cascade`)."""
    return _add_cascade(builder, cell, commands, config, tuning, external=False)


def _add_cascade(builder, cell: Cell, commands: Commands, config, tuning, external: bool,
                 desired_object_motion=None):
    """The cascade; without the external stage its desired object motion is
    ``desired_object_motion`` (an OutputPort, 24) if given, else the commands' x_oc."""
    period = 1.0 / config.rate
    plant_config = cell.model.config
    X_WO = plant_config.ball.initial_pose.GetDeterministicValue()
    at_rest = np.zeros(6)
    grasps = {arm.name: arm.X_OG for arm in cell.model.arms}
    stages, signals = {}, {}
    if external:
        environment = EnvironmentModel(
            normal=cell.surface_normal,
            touch_position=cell.surface_normal * (plant_config.environment.height
                                                  + plant_config.ball.radius),
            stiffness=config.environment_model.stiffness,
            damping=config.environment_model.damping,
        )
        gains = config.external_impedance
        correction = None
        if config.contact_force_correction == "adaptive":
            correction = ContactForceCorrection(
                mass=plant_config.ball.mass, gravity=(0.0, 0.0, -plant_config.gravity))
        object_stage = builder.AddSystem(ExternalImpedance(
            inertia=np.diag(gains.inertia), damping=np.diag(gains.damping),
            stiffness=np.diag(gains.stiffness), environment=environment,
            initial_motion=pack_motion(X_WO.translation(), X_WO.rotation().matrix(), at_rest,
                                       at_rest), period=period, correction=correction))
        builder.Connect(commands.commanded_motion, object_stage.GetInputPort("commanded_motion"))
        builder.Connect(commands.commanded_contact_wrench,
                        object_stage.GetInputPort("commanded_contact_wrench"))
        desired_object_motion = object_stage.GetOutputPort("desired_motion")
        stages["external_impedance"] = object_stage
        signals["force_commanded_motion"] = object_stage.GetOutputPort("force_commanded_motion")
        if correction is not None:
            signals["environment_stiffness_estimate"] = object_stage.GetOutputPort(
                "stiffness_estimate")
    elif desired_object_motion is None:
        desired_object_motion = commands.commanded_motion
    signals["desired_object_motion"] = desired_object_motion

    compliance = None
    if config.compensate_grasp_compliance:
        sticks_O = np.array([-arm.X_OG.translation() for arm in cell.model.arms])
        compliance = np.linalg.inv(grasp_stiffness_on_object(plant_config, sticks_O))
    # The compensation acts behind the internal impedance, on x_ir (GraspComplianceCompensation:
    # ahead of it, on x_id, the follower would lag the offset by its own 10 rad/s modes).
    kinematics = builder.AddSystem(ObjectToEndEffectors(grasps))
    estimator = builder.AddSystem(InternalWrenchEstimator(
        {arm.name: (arm.model, arm.X_OG) for arm in cell.model.arms}))
    stages.update(object_to_end_effectors=kinematics, estimator=estimator)
    count = len(cell.model.arms)
    # C++ demultiplexers hand each arm its part of the stacked signals (no Python per arm).
    split = builder.AddNamedSystem("wrench_split", Demultiplexer([6] * count + [6]))
    builder.Connect(estimator.GetOutputPort("wrench_split"), split.get_input_port())
    stacked_desired = kinematics.GetOutputPort("desired_motions")
    if compliance is not None:
        deflection = builder.AddSystem(SqueezeDeflection(
            count, plant_config.grasp.translational_stiffness,
            plant_config.grasp.rotational_stiffness))
        builder.Connect(stacked_desired, deflection.GetInputPort("desired_motions"))
        builder.Connect(commands.desired_internal_wrenches,
                        deflection.GetInputPort("desired_internal_wrenches"))
        stacked_desired = deflection.GetOutputPort("deflected_motions")
        stages["squeeze_deflection"] = deflection
    desired_motions = builder.AddNamedSystem(
        "desired_motions", Demultiplexer([MOTION_SIZE] * count))
    builder.Connect(stacked_desired, desired_motions.get_input_port())
    desired_internal = builder.AddNamedSystem("desired_internal_wrench_split",
                                              Demultiplexer([6] * count))
    builder.Connect(commands.desired_internal_wrenches, desired_internal.get_input_port())
    references = compensated_desired = None
    if compliance is not None:
        stacked_references = builder.AddNamedSystem(
            "reference_motions", Multiplexer([MOTION_SIZE] * count))
        compensation = builder.AddSystem(GraspComplianceCompensation(
            compliance, count, groups=("reference", "desired")))
        builder.Connect(desired_object_motion, compensation.GetInputPort("object_motion"))
        builder.Connect(split.get_output_port(count), compensation.GetInputPort("object_wrench"))
        stages["grasp_compliance_compensation"] = compensation
        for name, motions in (("desired", stacked_desired),
                              ("reference", stacked_references.get_output_port())):
            builder.Connect(motions, compensation.GetInputPort(f"{name}_motions"))
            unstacked = builder.AddNamedSystem(f"compensated_{name}_motions",
                                               Demultiplexer([MOTION_SIZE] * count))
            builder.Connect(compensation.GetOutputPort(f"compensated_{name}_motions"),
                            unstacked.get_input_port())
            if name == "desired":
                compensated_desired = unstacked
            else:
                references = unstacked
    if external and config.contact_force_correction == "adaptive":
        builder.Connect(split.get_output_port(count),
                        stages["external_impedance"].GetInputPort("object_wrench"))
        builder.Connect(cell.ball_state_output_port(),
                        stages["external_impedance"].GetInputPort("object_state"))
    builder.Connect(desired_object_motion, kinematics.GetInputPort("object_motion"))

    wrench_rates = None
    if external and config.wrench_rate_feedforward:
        # The contact force's rate, fed forward over half a tick (MotionController's
        # wrench_rate_lead: the held J_iᵀ h_i of eq. (6) would fall ḣ T / 2 short).
        shares = builder.AddSystem(WrenchRateShares(
            [arm.X_OG.translation() for arm in cell.model.arms]))
        builder.Connect(desired_object_motion, shares.GetInputPort("object_motion"))
        builder.Connect(stages["external_impedance"].GetOutputPort("object_wrench_rate"),
                        shares.GetInputPort("object_wrench_rate"))
        wrench_rates = builder.AddNamedSystem("arm_wrench_rates", Demultiplexer([6] * count))
        builder.Connect(shares.GetOutputPort("arm_wrench_rates"), wrench_rates.get_input_port())
        stages["wrench_rate_shares"] = shares
    gains = config.internal_impedance
    tunings = []
    for i, arm in enumerate(cell.model.arms):
        builder.Connect(cell.arm_state_output_port(i),
                        estimator.GetInputPort(f"{arm.name}_state"))
        builder.Connect(cell.measured_wrench_output_port(i),
                        estimator.GetInputPort(f"{arm.name}_measured_wrench"))
        if tuning is None:
            arm.model.set_state(arm.initial_positions)
            inertia = arm.model.cartesian_inertia()  # D_i, eq. (22), once at the start
            stiffness, damping = tuned_impedance(inertia, gains.stiffness, gains.damping)
        else:
            inertia, stiffness, damping = tuning[i]
        tunings.append((inertia, stiffness, damping))
        X_WE = X_WO @ arm.X_OG
        impedance = builder.AddSystem(InternalImpedance(
            inertia=inertia, stiffness=stiffness, damping=damping,
            initial_motion=pack_motion(X_WE.translation(), X_WE.rotation().matrix(), at_rest,
                                       at_rest),
            period=period, name=f"{arm.name}_internal_impedance"))
        controller = builder.AddSystem(MotionController(
            arm.model, config.motion.kp, config.motion.kv, period,
            config.max_saturation_time,
            wrench_rate_lead=None if wrench_rates is None else 0.5 * period,
            name=f"{arm.name}_motion_controller", posture=arm.initial_positions,
            posture_gains=(config.motion.posture_kp, config.motion.posture_kv),
            before_plant_step=cell.ticks_before_plant_step))

        builder.Connect(desired_motions.get_output_port(i),
                        impedance.GetInputPort("desired_motion"))
        builder.Connect(split.get_output_port(i), impedance.GetInputPort("internal_wrench"))
        builder.Connect(desired_internal.get_output_port(i),
                        impedance.GetInputPort("desired_internal_wrench"))
        reference = impedance.GetOutputPort("reference_motion")
        desired = desired_motions.get_output_port(i)
        if references is not None:
            builder.Connect(reference, stacked_references.get_input_port(i))
            reference = references.get_output_port(i)
            desired = compensated_desired.get_output_port(i)
        builder.Connect(reference, controller.GetInputPort("reference_motion"))
        if wrench_rates is not None:
            builder.Connect(wrench_rates.get_output_port(i),
                            controller.GetInputPort("wrench_rate"))
            builder.Connect(desired, controller.GetInputPort("desired_motion"))
        builder.Connect(cell.arm_state_output_port(i), controller.GetInputPort("arm_state"))
        builder.Connect(cell.measured_wrench_output_port(i),
                        controller.GetInputPort("measured_wrench"))
        builder.Connect(controller.GetOutputPort("joint_torque"), cell.actuation_input_port(i))
        stages[f"{arm.name}/internal_impedance"] = impedance
        stages[f"{arm.name}/motion_controller"] = controller
        signals[f"{arm.name}.desired_motion"] = desired
        signals[f"{arm.name}.reference_motion"] = reference
    arms = cell.model.arms
    motion_controllers = [stages[f"{arm.name}/motion_controller"] for arm in arms]
    own = CascadeBuild(
        tuning=tunings, grasps=[arm.X_OG for arm in arms],
        internal_impedances=[stages[f"{arm.name}/internal_impedance"] for arm in arms],
        motion_controllers=motion_controllers,
        reference_motions=[signals[f"{arm.name}.reference_motion"] for arm in arms],
        desired_motions=[signals[f"{arm.name}.desired_motion"] for arm in arms],
        estimator=estimator, desired_object_motion=desired_object_motion,
        external_impedance=stages.get("external_impedance"),
        force_commanded_motion=signals.get("force_commanded_motion"))
    return ControllerParts(period=period, signals=signals, stages=stages,
                           configure=configure_motion_gains(motion_controllers), own=own)
