"""The full cooperative diagram: plant, sensors and the paper's three-stage cascade.

:func:`build_cooperative_diagram` wires, for n arms (see the README's architecture diagram):

    CommandedTask ─ x_oc, h_ext,c ─> ExternalImpedance (16) ─ x_od ─> ObjectToEndEffectors (2)
        ─ x_id ─> InternalImpedance_i (12) ─ x_ir ─> MotionController_i (6) ─ τ_i ─> plant
    plant ─ q_i, q̇_i; h_i (ForceTorqueSensor_i) ─> InternalWrenchEstimator (II-C) ─ h_Ii ─┘
    CommandedTask ─ h_Iid ─> InternalImpedance_i

Every controller stage is a discrete system at ``controller.rate`` (1 kHz by default): the
stateful stages (the two impedances, the motion controllers) update once per tick; the stateless
ones (task, kinematics, estimator) are output computations evaluated on demand at the ticks. The
impedance matrices are tuned once from each arm's initial configuration.

Every signal a user analyses is logged by a Drake ``VectorLogSink`` at ``simulation.log_period``.
"""

import dataclasses as dc
import math

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    Demultiplexer,
    LogVectorOutput,
    Multiplexer,
    PassThrough,
    VectorLogSink,
)

from drake_coop.diagrams.cooperative_plant import CooperativePlant, add_cooperative_plant
from drake_coop.impedance import tuned_impedance
from drake_coop.initial_conditions import grasp_stiffness_on_object, solve_arm_inverse_kinematics
from drake_coop.scenario import Scenario, validate_scenario
from drake_coop.signals import MOTION_SIZE, motion_pose, pack_motion
from drake_coop.systems.commanded_task import CommandedTask
from drake_coop.systems.external_impedance import EnvironmentModel, ExternalImpedance
from drake_coop.systems.internal_impedance import InternalImpedance
from drake_coop.systems.internal_wrench_estimator import InternalWrenchEstimator
from drake_coop.systems.motion_controller import MotionController
from drake_coop.systems.object_kinematics import ObjectToEndEffectors
from drake_coop.trajectories import minimum_jerk

#: Number of poses along the commanded path checked for reach before building.
FEASIBILITY_SAMPLES = 11


@dc.dataclass
class CooperativeDiagram:
    """The built diagram, its parts, and the loggers keyed by signal name."""

    scenario: Scenario
    diagram: Diagram
    cell: CooperativePlant
    task: CommandedTask | None  #: None when the commands are exported input ports
    external_impedance: ExternalImpedance
    internal_impedances: list[InternalImpedance]
    motion_controllers: list[MotionController]
    estimator: InternalWrenchEstimator
    loggers: dict[str, VectorLogSink]
    visualizer: object = None  #: the MeshcatVisualizer, when built with a Meshcat


def make_commanded_task(scenario: Scenario, grasps: dict[str, RigidTransform]) -> CommandedTask:
    """The paper's commanded task from ``scenario.task``."""
    task = scenario.task
    return CommandedTask(
        X_WO_start=scenario.plant.ball.initial_pose.GetDeterministicValue(),
        final_position=task.final_position,
        rotation_axis=task.rotation_axis,
        rotation_angle=math.radians(task.rotation_deg),
        motion_profile=minimum_jerk(task.motion_start, task.motion_end),
        grasps=grasps,
        squeeze_force=task.squeeze_force,
        squeeze_profile=minimum_jerk(task.squeeze_start, task.squeeze_end),
        contact_normal=[0.0, 0.0, 1.0],
        contact_force=task.contact_force,
        contact_profile=minimum_jerk(task.contact_start, task.contact_end),
    )


def check_task_feasible(scenario: Scenario, cell: CooperativePlant,
                        task: CommandedTask) -> None:
    """Every arm reaches its grasp, away from singularities, all along the commanded path.

    Solves the IK at FEASIBILITY_SAMPLES poses of x_oc(t) over the motion, each from the
    previous solution; raises :class:`~drake_coop.initial_conditions.UnreachableGraspError`
    naming the arm and the time.
    """
    context = task.CreateDefaultContext()
    port = task.GetOutputPort("commanded_motion")
    timing = scenario.task
    positions = [arm.initial_positions for arm in cell.arms]
    for t in np.linspace(timing.motion_start, timing.motion_end, FEASIBILITY_SAMPLES):
        context.SetTime(t)
        motion = port.Eval(context)
        X_WO = motion_pose(motion)
        for i, arm in enumerate(cell.arms):
            positions[i] = solve_arm_inverse_kinematics(
                arm.model, X_WO @ arm.X_OG, positions[i],
                label=f"task at t = {t:.3g} s, arms[{i}] ({arm.name!r})")


def command_sizes(count: int) -> dict[str, int]:
    """The command signals of a cell of ``count`` arms: name -> size.

    With ``export_commands`` they are the diagram's input ports, otherwise the CommandedTask of
    ``scenario.task`` drives them.
    """
    return {"commanded_motion": MOTION_SIZE, "commanded_contact_wrench": 6,
            "desired_internal_wrenches": 6 * count}


def build_cooperative_diagram(scenario: Scenario, export_commands: bool = False,
                              meshcat=None,
                              internal_tuning: list[tuple] | None = None) -> CooperativeDiagram:
    """Validate ``scenario``, check the task is feasible, and build the whole diagram.

    With ``export_commands`` the diagram has no CommandedTask: its input ports
    ``commanded_motion`` (x_oc, 24, :mod:`drake_coop.signals`), ``commanded_contact_wrench``
    (h_ext,c, 6) and ``desired_internal_wrenches`` (h_Iid of every arm, 6n) take the commands
    from outside (a user's own trajectory sources, a planner, ...); their values at t = 0 must
    agree with the initial state (the ball at rest at ``plant.ball.initial_pose``, no squeeze).
    With a ``meshcat`` (``pydrake.geometry.Meshcat``) the cell and its contact force are drawn
    there (:mod:`drake_coop.visualization`). ``internal_tuning`` gives each arm's (D_i, S_i, B_i)
    instead of tuning them at the initial configuration (to analyse another pose with the
    tuning of a run, :func:`drake_coop.run.check_end_of_motion_stable`).
    """
    validate_scenario(scenario)
    control = scenario.controller
    period = 1.0 / control.rate
    builder = DiagramBuilder()
    cell = add_cooperative_plant(builder, scenario.plant)
    grasps = {arm.name: arm.X_OG for arm in cell.arms}
    # The commands pass through C++ PassThrough systems: from the task, or from exported inputs.
    commands = {name: builder.AddNamedSystem(f"{name}_command", PassThrough(size))
                for name, size in command_sizes(len(cell.arms)).items()}
    task = None
    if export_commands:
        for name, system in commands.items():
            builder.ExportInput(system.get_input_port(), name)
    else:
        task = builder.AddSystem(make_commanded_task(scenario, grasps))
        check_task_feasible(scenario, cell, task)
        for name, system in commands.items():
            builder.Connect(task.GetOutputPort(name), system.get_input_port())

    X_WO = scenario.plant.ball.initial_pose.GetDeterministicValue()
    at_rest = np.zeros(6)
    plant_env = scenario.plant.environment
    environment = EnvironmentModel(
        normal=[0.0, 0.0, 1.0],
        touch_position=[0.0, 0.0, plant_env.height + scenario.plant.ball.radius],
        stiffness=control.environment_model.stiffness,
        damping=control.environment_model.damping,
    )
    gains = control.external_impedance
    external = builder.AddSystem(ExternalImpedance(
        np.diag(gains.inertia), np.diag(gains.damping), np.diag(gains.stiffness), environment,
        pack_motion(X_WO.translation(), X_WO.rotation().matrix(), at_rest, at_rest), period))
    compliance = None
    if control.compensate_grasp_compliance:
        sticks_O = np.array([-arm.X_OG.translation() for arm in cell.arms])
        compliance = np.linalg.inv(grasp_stiffness_on_object(scenario.plant, sticks_O))
    kinematics = builder.AddSystem(ObjectToEndEffectors(grasps, compliance))
    estimator = builder.AddSystem(InternalWrenchEstimator(
        {arm.name: (arm.model, arm.X_OG) for arm in cell.arms}))
    count = len(cell.arms)
    # C++ demultiplexers hand each arm its part of the stacked signals (no Python per arm).
    split = builder.AddNamedSystem("wrench_split", Demultiplexer([6] * count + [6]))
    builder.Connect(estimator.GetOutputPort("wrench_split"), split.get_input_port())
    desired_motions = builder.AddNamedSystem(
        "desired_motions", Demultiplexer([MOTION_SIZE] * count))
    builder.Connect(kinematics.GetOutputPort("desired_motions"),
                    desired_motions.get_input_port())
    desired_internal = builder.AddNamedSystem("desired_internal_wrenches",
                                              Demultiplexer([6] * count))
    builder.Connect(commands["desired_internal_wrenches"].get_output_port(),
                    desired_internal.get_input_port())
    internal_wrenches = builder.AddNamedSystem("internal_wrenches", Multiplexer([6] * count))
    for i in range(count):
        builder.Connect(split.get_output_port(i), internal_wrenches.get_input_port(i))
    if compliance is not None:
        builder.Connect(split.get_output_port(count), kinematics.GetInputPort("object_wrench"))
    builder.Connect(commands["commanded_motion"].get_output_port(),
                    external.GetInputPort("commanded_motion"))
    builder.Connect(commands["commanded_contact_wrench"].get_output_port(),
                    external.GetInputPort("commanded_contact_wrench"))
    builder.Connect(external.GetOutputPort("desired_motion"),
                    kinematics.GetInputPort("object_motion"))

    impedances, controllers = [], []
    tuning = control.internal_impedance
    for i, arm in enumerate(cell.arms):
        builder.Connect(cell.arm_state_output_port(i),
                        estimator.GetInputPort(f"{arm.name}_state"))
        builder.Connect(cell.measured_wrench_output_port(i),
                        estimator.GetInputPort(f"{arm.name}_measured_wrench"))
        if internal_tuning is None:
            arm.model.set_state(arm.initial_positions)
            inertia = arm.model.cartesian_inertia()  # D_i, eq. (22), once at the start
            stiffness, damping = tuned_impedance(inertia, tuning.stiffness, tuning.damping)
        else:
            inertia, stiffness, damping = internal_tuning[i]
        X_WE = X_WO @ arm.X_OG
        impedance = builder.AddSystem(InternalImpedance(
            inertia, stiffness, damping,
            pack_motion(X_WE.translation(), X_WE.rotation().matrix(), at_rest, at_rest),
            period, name=f"{arm.name}_internal_impedance"))
        controller = builder.AddSystem(MotionController(
            arm.model, control.motion.kp, control.motion.kv, period,
            control.max_saturation_time, name=f"{arm.name}_motion_controller"))
        builder.Connect(desired_motions.get_output_port(i),
                        impedance.GetInputPort("desired_motion"))
        builder.Connect(split.get_output_port(i), impedance.GetInputPort("internal_wrench"))
        builder.Connect(desired_internal.get_output_port(i),
                        impedance.GetInputPort("desired_internal_wrench"))
        builder.Connect(impedance.GetOutputPort("reference_motion"),
                        controller.GetInputPort("reference_motion"))
        builder.Connect(cell.arm_state_output_port(i), controller.GetInputPort("arm_state"))
        builder.Connect(cell.measured_wrench_output_port(i),
                        controller.GetInputPort("measured_wrench"))
        builder.Connect(controller.GetOutputPort("joint_torque"), cell.actuation_input_port(i))
        impedances.append(impedance)
        controllers.append(controller)


    log_period = scenario.simulation.log_period
    logged = {
        "commanded_motion": commands["commanded_motion"].get_output_port(),
        "force_commanded_motion": external.GetOutputPort("force_commanded_motion"),
        "desired_object_motion": external.GetOutputPort("desired_motion"),
        "commanded_contact_wrench": commands["commanded_contact_wrench"].get_output_port(),
        "ball_state": cell.ball_state_output_port(),
        "ball_contact_wrench": cell.ball_contact_wrench_output_port(),
        "internal_wrenches": internal_wrenches.get_output_port(),
        "desired_internal_wrenches": commands["desired_internal_wrenches"].get_output_port(),
    }
    for i, arm in enumerate(cell.arms):
        logged[f"{arm.name}/measured_wrench"] = cell.measured_wrench_output_port(i)
        logged[f"{arm.name}/desired_motion"] = desired_motions.get_output_port(i)
        logged[f"{arm.name}/reference_motion"] = impedances[i].GetOutputPort("reference_motion")
        logged[f"{arm.name}/joint_torque"] = controllers[i].GetOutputPort("joint_torque")
        logged[f"{arm.name}/state"] = cell.arm_state_output_port(i)
    loggers = {}
    for name, port in logged.items():
        logger = LogVectorOutput(port, builder, log_period)
        logger.set_name(f"log[{name}]")
        loggers[name] = logger
    visualizer = None
    if meshcat is not None:
        from drake_coop.visualization import add_meshcat

        visualizer = add_meshcat(builder, cell, meshcat)
    return CooperativeDiagram(scenario, builder.Build(), cell, task, external, impedances,
                              controllers, estimator, loggers, visualizer)
