"""The cooperative plant: real Drake plant, real bushing sensors, real compliant contact."""

import numpy as np
import pytest
from oracles import net_object_wrench, twist_of
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from drake_coop.config.plant import PlantConfig
from drake_coop.diagrams.hold import build_hold_diagram
from drake_coop.diagrams.integration import grasp_simulator_config
from drake_coop.math.cooperative_kinematics import object_jacobian, split_wrenches
from drake_coop.math.signals import MOTION_SIZE, pack_motion, unpack_motion
from drake_coop.math.spatial import (
    BALL_ANGULAR_VELOCITY,
    BALL_POSITION,
    BALL_QUATERNION,
    BALL_STATE_SIZE,
    BALL_VELOCITY,
    DRAKE_ANGULAR,
    DRAKE_LINEAR,
)
from drake_coop.systems.object_kinematics import ObjectToEndEffectors
from tests.conftest import build_plant, holding_torques

GRAVITY = np.array([0.0, 0.0, -9.81])


def _wrenches(diagram, cell, context):
    return [
        cell.measured_wrench_output_port(i).Eval(cell.sensors.GetMyContextFromRoot(context))
        for i, arm in enumerate(cell.arms)
    ]


def _sticks(cell, plant_context):
    p_WO = cell.ball.EvalPoseInWorld(plant_context).translation()
    return np.array([
        p_WO - arm.tool_frame.CalcPoseInWorld(plant_context).translation() for arm in cell.arms
    ])


def test_initial_state_is_consistent(paper_plant):
    """Tool frames sit on their grasp frames (up to the weight's deflection), all at rest."""
    diagram, cell = paper_plant
    context = diagram.CreateDefaultContext()
    plant_context = cell.plant.GetMyContextFromRoot(context)
    assert np.all(cell.plant.GetVelocities(plant_context) == 0)
    grasp = cell.config.grasp
    weight = cell.config.ball.mass * 9.81
    for arm in cell.arms:
        X_EG = arm.tool_frame.CalcPose(plant_context, arm.grasp_frame)
        # The ball hangs by its weight shared over the sensors: mg / (n k_t) downwards.
        assert np.linalg.norm(X_EG.translation()) == pytest.approx(
            weight / (len(cell.arms) * grasp.translational_stiffness), rel=1e-3)
        assert X_EG.rotation().ToAngleAxis().angle() < 1e-9


def test_measured_wrenches_carry_the_weight_at_rest(paper_plant):
    """At t = 0 the sensors measure the ball's weight, shared equally, and no squeeze."""
    diagram, cell = paper_plant
    context = diagram.CreateDefaultContext()
    wrenches = np.array(_wrenches(diagram, cell, context))
    weight = cell.config.ball.mass * 9.81
    np.testing.assert_allclose(wrenches.sum(axis=0), [0, 0, weight, 0, 0, 0], atol=1e-6)
    np.testing.assert_allclose(wrenches[:, 2], weight / 2, rtol=1e-6)
    sticks = _sticks(cell, cell.plant.GetMyContextFromRoot(context))
    _, internal = split_wrenches(wrenches.ravel(), sticks)
    assert np.abs(internal).max() < 1e-6


def test_a_cell_at_rest_with_loaded_sensors_measures_the_load(paper_plant):
    """Cell.rest_at with grasp wrenches (a held check's squeeze) stands each hand where its
    sensor carries them: the sensors measure the weight's share plus each wrench, the sign
    included (a squeeze pushes each hand towards the centre)."""
    diagram, cell = paper_plant
    context = diagram.CreateDefaultContext()
    plant_context = cell.plant.GetMyMutableContextFromRoot(context)
    X_WO = cell.config.ball.initial_pose.GetDeterministicValue()
    sticks = _sticks(cell, plant_context)
    squeeze = 30.0 / 2  # N per hand, along each stick, and a small moment about it
    loads = np.array([np.concatenate((squeeze * u, 0.02 * u))
                      for u in sticks / np.linalg.norm(sticks, axis=1, keepdims=True)])
    cell.rest_at(plant_context, X_WO, loads)
    measured = np.array(_wrenches(diagram, cell, context))
    weight = np.array([0, 0, cell.config.ball.mass * 9.81 / 2, 0, 0, 0])
    # the sensors' springs linearized: round-off and the µm sag's geometry, 1e-4 of the load
    np.testing.assert_allclose(measured - weight, loads, atol=2e-3)
    _, internal = split_wrenches(measured.ravel(), _sticks(cell, plant_context))
    np.testing.assert_allclose(np.linalg.norm(internal.reshape(2, 6)[:, :3], axis=1), squeeze,
                               rtol=1e-4)


def test_measured_wrench_is_the_net_wrench_on_the_ball(paper_plant):
    """J_oᵀ h equals the net grasp wrench on the ball that Drake's dynamics produce.

    A disturbed state (ball moved and turned in its grasp, everything moving), free of contact:
    J_oᵀ h + m g must equal the Newton–Euler wrench m a, I α + ω × I ω of the ball's spatial
    acceleration computed by the plant.
    """
    diagram, cell = paper_plant
    plant = cell.plant
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    rng = np.random.default_rng(7)
    X_WO = cell.ball.EvalPoseInWorld(plant_context)
    plant.SetFreeBodyPose(plant_context, cell.ball, RigidTransform(
        RollPitchYaw(rng.normal(0, 2e-3, 3)).ToRotationMatrix() @ X_WO.rotation(),
        X_WO.translation() + rng.normal(0, 1e-4, 3),
    ))
    plant.SetVelocities(plant_context, rng.normal(0, 0.05, plant.num_velocities()))
    for i, torque in enumerate(holding_torques(cell, [np.zeros(6)] * 2)):
        diagram.get_input_port(i).FixValue(context, torque)
    wrenches = np.concatenate(_wrenches(diagram, cell, context))
    h_o = net_object_wrench(wrenches, _sticks(cell, plant_context))

    A_WO = plant.get_body_spatial_accelerations_output_port().Eval(plant_context)[
        cell.ball.index()]
    V_WO = cell.ball.EvalSpatialVelocityInWorld(plant_context)
    mass = cell.config.ball.mass
    R_WO = cell.ball.EvalPoseInWorld(plant_context).rotation().matrix()
    I_W = R_WO @ (cell.ball.default_rotational_inertia().CopyToFullMatrix3()) @ R_WO.T
    w = V_WO.rotational()
    force = mass * (A_WO.translational() - GRAVITY)
    moment = I_W @ A_WO.rotational() + np.cross(w, I_W @ w)
    np.testing.assert_allclose(h_o, np.concatenate((force, moment)), rtol=1e-6, atol=1e-8)
    assert np.linalg.norm(h_o[:3] - mass * -GRAVITY) > 1e-2  # the test state is really disturbed


def test_grasp_kinematics_match_drake_frame_kinematics(paper_plant):
    """Object pose/twist/acceleration -> grasp frame (ObjectToEndEffectors, the package's rigid-
    grasp kinematics), against Drake's own frame kinematics of the plant."""
    diagram, cell = paper_plant
    plant = cell.plant
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    rng = np.random.default_rng(3)
    plant.SetVelocities(plant_context, rng.normal(0, 0.3, plant.num_velocities()))
    for i, torque in enumerate(holding_torques(cell, [np.zeros(6)] * 2)):
        diagram.get_input_port(i).FixValue(context, torque)
    ball = cell.ball
    X_WO = ball.EvalPoseInWorld(plant_context)
    V_WO = ball.EvalSpatialVelocityInWorld(plant_context)
    A_WO = plant.get_body_spatial_accelerations_output_port().Eval(plant_context)[ball.index()]
    ball_velocities = slice(ball.floating_velocities_start_in_v(),
                            ball.floating_velocities_start_in_v() + 6)
    kinematics = ObjectToEndEffectors({arm.name: arm.X_OG for arm in cell.arms})
    kinematics_context = kinematics.CreateDefaultContext()
    kinematics.GetInputPort("object_motion").FixValue(kinematics_context, pack_motion(
        X_WO.translation(), X_WO.rotation().matrix(), twist_of(V_WO), twist_of(A_WO)))
    motions = kinematics.GetOutputPort("desired_motions").Eval(kinematics_context)
    for i, arm in enumerate(cell.arms):
        p, R, twist, acceleration = unpack_motion(motions[MOTION_SIZE * i:MOTION_SIZE * (i + 1)])
        X_WG = RigidTransform(p)  # only the translation is needed for the stick below
        X_WG_drake = plant.CalcRelativeTransform(plant_context, plant.world_frame(),
                                                 arm.grasp_frame)
        np.testing.assert_allclose(p, X_WG_drake.translation(), atol=1e-12)
        np.testing.assert_allclose(R, X_WG_drake.rotation().matrix(), atol=1e-12)
        np.testing.assert_allclose(
            twist, twist_of(arm.grasp_frame.CalcSpatialVelocityInWorld(plant_context)),
            atol=1e-12)
        np.testing.assert_allclose(
            acceleration,
            twist_of(arm.grasp_frame.CalcSpatialAccelerationInWorld(plant_context)), atol=1e-9)
        # Eq. (2): the grasp frame's Jacobian w.r.t. the ball's twist is J_oi (paper order).
        J = plant.CalcJacobianSpatialVelocity(
            plant_context, JacobianWrtVariable.kV, arm.grasp_frame, np.zeros(3),
            plant.world_frame(), plant.world_frame())[:, ball_velocities]
        J_paper = np.block([[J[3:, 3:], J[3:, :3]], [J[:3, 3:], J[:3, :3]]])
        np.testing.assert_allclose(
            J_paper, object_jacobian(X_WO.translation() - X_WG.translation()), atol=1e-12)


def test_gravity_compensation_holds_the_ball_still():
    """With τ_i = g_i + J_iᵀ h_i the cell stays at rest; the sensors keep measuring m g / 2."""
    hold = build_hold_diagram(PlantConfig())
    simulator = Simulator(hold.diagram)
    ApplySimulatorConfig(grasp_simulator_config(hold.diagram), simulator)
    context = simulator.get_mutable_context()
    plant_context = hold.cell.plant.GetMyContextFromRoot(context)
    q0 = hold.cell.plant.GetPositions(plant_context).copy()
    simulator.AdvanceTo(0.5)
    assert np.abs(hold.cell.plant.GetPositions(plant_context) - q0).max() < 1e-8
    assert np.abs(hold.cell.plant.GetVelocities(plant_context)).max() < 1e-7
    weight = hold.cell.config.ball.mass * 9.81
    for logger in hold.wrench_loggers:
        log = logger.FindLog(context)
        assert log.sample_times()[-1] == pytest.approx(0.5)
        np.testing.assert_allclose(log.data()[2], weight / 2, rtol=1e-6)
        assert np.abs(log.data()[[0, 1, 3, 4, 5]]).max() < 1e-6


def test_ball_signals_have_the_layouts_the_package_names(paper_plant):
    """The ball's state port is [quaternion wxyz; p; ω; v] and its contact wrench port [τ; f]
    (Drake's order), as :mod:`drake_coop.math.spatial` names them, against Drake's accessors."""
    diagram, cell = paper_plant
    plant, ball = cell.plant, cell.ball
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    height, radius = cell.config.environment.height, cell.config.ball.radius
    X_WO = RigidTransform(RollPitchYaw([0.1, -0.2, 0.3]), [0.35, 0.02, height + radius - 5e-4])
    plant.SetFreeBodyPose(plant_context, ball, X_WO)
    plant.SetFreeBodySpatialVelocity(plant_context, ball,
                                     SpatialVelocity([0.3, -0.1, 0.2], [0.01, 0.02, -0.03]))
    state = cell.ball_state_output_port().Eval(plant_context)
    assert state.shape == (BALL_STATE_SIZE,)
    V_WO = ball.EvalSpatialVelocityInWorld(plant_context)
    np.testing.assert_allclose(state[BALL_QUATERNION], X_WO.rotation().ToQuaternion().wxyz(),
                               atol=1e-15)
    np.testing.assert_array_equal(state[BALL_POSITION], X_WO.translation())
    np.testing.assert_array_equal(state[BALL_ANGULAR_VELOCITY], V_WO.rotational())
    np.testing.assert_array_equal(state[BALL_VELOCITY], V_WO.translational())
    for i in range(len(cell.arms)):
        diagram.get_input_port(i).FixValue(context, np.zeros(6))
    contact = cell.ball_contact_wrench_output_port().Eval(plant_context)
    results = plant.get_contact_results_output_port().Eval(plant_context)
    assert results.num_point_pair_contacts() == 1
    force = results.point_pair_contact_info(0).contact_force()  # on body B, −it on A
    on_ball = force if force[2] > 0 else -force  # the surface pushes the ball up
    np.testing.assert_allclose(contact[DRAKE_LINEAR], on_ball, rtol=1e-9, atol=1e-12)
    assert contact[DRAKE_LINEAR][2] > 4.0  # 0.5 mm into 1e4 N/m, and damping
    # the moment about the centre: the contact point lies below it on the normal, r × f
    contact_point = results.point_pair_contact_info(0).contact_point()
    np.testing.assert_allclose(contact[DRAKE_ANGULAR],
                               np.cross(contact_point - X_WO.translation(), on_ball), atol=1e-9)


def _contact_force(diagram, cell, penetration, rate):
    """Normal force of the ball on the surface at ``penetration`` (m) and its ``rate`` (m/s)."""
    context = diagram.CreateDefaultContext()
    plant_context = cell.plant.GetMyMutableContextFromRoot(context)
    height = cell.config.environment.height
    radius = cell.config.ball.radius
    cell.plant.SetFreeBodyPose(plant_context, cell.ball, RigidTransform(
        [0.35, 0.0, height + radius - penetration]))
    cell.plant.SetFreeBodySpatialVelocity(
        plant_context, cell.ball, SpatialVelocity(np.zeros(3), [0, 0, -rate]))
    results = cell.plant.get_contact_results_output_port().Eval(plant_context)
    if results.num_point_pair_contacts() == 0:
        return 0.0
    assert results.num_point_pair_contacts() == 1
    info = results.point_pair_contact_info(0)
    force = info.contact_force()
    # The force on the ball points up, whichever body Drake calls A.
    return abs(force[2]) if np.allclose(force[:2], 0) else np.nan


def test_contact_force_follows_the_spring_damper_model(paper_plant):
    """Normal contact force vs penetration and rate: k = 1e4 N/m exactly, b = 1 Ns/m at 5 N."""
    diagram, cell = paper_plant
    env = cell.config.environment
    assert _contact_force(diagram, cell, -1e-3, 0.0) == 0.0  # above the surface: no force
    penetrations = np.array([1e-4, 2e-4, 5e-4, 1e-3, 2e-3])
    forces = np.array([_contact_force(diagram, cell, x, 0.0) for x in penetrations])
    np.testing.assert_allclose(forces, env.stiffness * penetrations, rtol=1e-6)
    # Damping: at the reference penetration (f = 5 N) the force grows by b per m/s of rate.
    reference = env.damping_reference_force / env.stiffness
    rate = 1e-3
    damping = (_contact_force(diagram, cell, reference, rate)
               - _contact_force(diagram, cell, reference, 0.0)) / rate
    assert damping == pytest.approx(env.damping, rel=1e-6)


def test_three_arms_share_the_weight():
    """n = 3 arms grasping at 120° around the ball's equator."""
    from drake_coop.config.plant import ArmConfig, world_pose

    config = PlantConfig()
    ball = np.array(config.ball.initial_pose.translation)
    arms = []
    for i, angle in enumerate(np.radians([-90.0, 30.0, 150.0])):
        direction = np.array([np.cos(angle), np.sin(angle), 0.0])
        base = ball + 0.45 * direction + [0.0, 0.0, 0.25]
        yaw = np.degrees(angle) + 180.0
        arms.append(ArmConfig(
            name=f"arm{i + 1}", base_pose=world_pose(base, [0, 0, yaw]),
            grasp_point=list(0.1 * direction), initial_guess_deg=[0, 60, -90, 0, 30, 0]))
    config.arms = arms
    diagram, cell = build_plant(config)
    context = diagram.CreateDefaultContext()
    wrenches = np.array(_wrenches(diagram, cell, context))
    weight = config.ball.mass * 9.81
    np.testing.assert_allclose(wrenches.sum(axis=0), [0, 0, weight, 0, 0, 0], atol=1e-6)
    np.testing.assert_allclose(wrenches[:, 2], weight / 3, rtol=1e-3)
