"""The stages' compiled kernels (:mod:`drake_coop.math.jit`) against Drake's own types and numpy.

Each stage computes its law in a numba kernel on its port vectors. These tests run the stages (or
their kernels) on random inputs and compare with the same quantity computed independently: rigid
body kinematics with Drake's SpatialVelocity/SpatialAcceleration, eq. (6) with numpy and the arm
model's mass matrix and bias terms, the commanded task from Drake's AngleAxis, a linear solve with
numpy.
"""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from oracles import end_effector_motion, net_object_wrench, twist_of
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialAcceleration

from drake_coop.math.cooperative_kinematics import split_wrenches
from drake_coop.math.impedance import follower_acceleration
from drake_coop.math.signals import pack_motion, unpack_motion
from drake_coop.math.trajectories import minimum_jerk
from drake_coop.robots.arm_model import ArmModel
from drake_coop.systems.commanded_task import CommandedTask
from drake_coop.systems.internal_wrench_estimator import InternalWrenchEstimator
from drake_coop.systems.motion_controller import MotionController, _solve_in_place
from drake_coop.systems.object_kinematics import (
    GraspComplianceCompensation,
    ObjectToEndEffectors,
    SqueezeDeflection,
)
from tests.strategies import (
    drake_rotation,
    poses,
    spatial_accelerations,
    spatial_velocities,
    vectors,
)

PROPERTY = settings(max_examples=100, deadline=None)


def _motion_of(X, V, A):
    """The motion 24-vector of a Drake pose, SpatialVelocity and SpatialAcceleration."""
    return pack_motion(X.translation(), X.rotation().matrix(), twist_of(V), twist_of(A))


def _fixed_output(system, port, **inputs):
    context = system.CreateDefaultContext()
    for name, value in inputs.items():
        system.GetInputPort(name).FixValue(context, value)
    return system.GetOutputPort(port).Eval(context)


@PROPERTY
@given(poses(), spatial_velocities(), spatial_accelerations(),
       st.lists(poses(0.3), min_size=2, max_size=4))
def test_object_to_end_effectors_is_drakes_rigid_body_kinematics(X_WO, V_WO, A_WO, X_OEs):
    grasps = {f"arm{i}": X_OE for i, X_OE in enumerate(X_OEs)}
    motions = _fixed_output(ObjectToEndEffectors(grasps), "desired_motions",
                            object_motion=_motion_of(X_WO, V_WO, A_WO))
    for i, X_OE in enumerate(X_OEs):
        expected = _motion_of(*end_effector_motion(X_WO, V_WO, A_WO, X_OE))
        np.testing.assert_allclose(motions[24 * i:24 * (i + 1)], expected, rtol=0, atol=1e-12)


@st.composite
def compliances(draw):
    """K_o⁻¹: symmetric positive definite 6 x 6, entries up to ~1e-3 (m/N, rad/(N m))."""
    A = draw(vectors(1.0, size=36)).reshape(6, 6)
    return 1e-3 * (A @ A.T + 0.1 * np.eye(6))


@PROPERTY
@given(poses(), spatial_velocities(), spatial_accelerations(), compliances(), vectors(20.0, 6),
       st.lists(poses(0.3), min_size=2, max_size=3))
def test_compensation_moves_the_hands_as_the_object_moves_by_the_compliance(
        X_WO, V_WO, A_WO, compliance, h_o, X_OEs):
    """GraspComplianceCompensation on the rigid grasp's x_id: every group of frames gets the
    poses of the hands on the object moved by K_o⁻¹ h_o (K_o⁻¹ given in the object frame:
    δ_O = C Tᵀ h_o, δ = T δ_O; the pose X_WO moved to (exp(δφ) R, p + δp), Drake's types), the
    twists and accelerations as given; one displacement serves both groups."""
    grasps = {f"arm{i}": X_OE for i, X_OE in enumerate(X_OEs)}
    motion = _motion_of(X_WO, V_WO, A_WO)
    rigid = _fixed_output(ObjectToEndEffectors(grasps), "desired_motions", object_motion=motion)
    R = X_WO.rotation().matrix()
    offset_O = compliance @ np.concatenate((R.T @ h_o[:3], R.T @ h_o[3:]))
    X_WO_moved = RigidTransform(RotationMatrix(drake_rotation(R @ offset_O[3:]) @ R),
                                X_WO.translation() + R @ offset_O[:3])
    stage = GraspComplianceCompensation(compliance, len(grasps), groups=("a", "b"))
    context = stage.CreateDefaultContext()
    stage.GetInputPort("object_motion").FixValue(context, motion)
    stage.GetInputPort("object_wrench").FixValue(context, h_o)
    for group in ("a", "b"):
        stage.GetInputPort(f"{group}_motions").FixValue(context, rigid)
    for group in ("a", "b"):
        moved = stage.GetOutputPort(f"compensated_{group}_motions").Eval(context)
        for e, X_OE in enumerate(X_OEs):
            X_WE = X_WO_moved @ X_OE
            p, R_WE, _, _ = unpack_motion(moved[24 * e:24 * e + 24])
            np.testing.assert_allclose(p, X_WE.translation(), rtol=0, atol=1e-13)
            np.testing.assert_allclose(R_WE, X_WE.rotation().matrix(), rtol=0, atol=1e-13)
            np.testing.assert_array_equal(moved[24 * e + 12:24 * e + 24],
                                          rigid[24 * e + 12:24 * e + 24])


@PROPERTY
@given(poses(), spatial_velocities(), spatial_accelerations(), vectors(20.0, 6))
def test_squeeze_deflection_moves_each_hand_by_its_sensor_deflection(X_WE, V, A, wrench):
    """p += f / k_t, R ← exp(Λ(μ / k_r)) R; twist and acceleration unchanged."""
    motion = _motion_of(X_WE, V, A)
    moved = _fixed_output(SqueezeDeflection(1, 2.5e5, 2.5e3), "deflected_motions",
                          desired_motions=motion, desired_internal_wrenches=wrench)
    p, R, twist, acceleration = unpack_motion(moved)
    np.testing.assert_allclose(p, X_WE.translation() + wrench[:3] / 2.5e5, rtol=0, atol=1e-13)
    np.testing.assert_allclose(R, drake_rotation(wrench[3:] / 2.5e3) @ X_WE.rotation().matrix(),
                               rtol=0, atol=1e-14)
    np.testing.assert_array_equal(moved[12:], motion[12:])


@pytest.fixture(scope="module")
def estimator_case(paper_plant):
    """(the paper's cell, its estimator, a separate ArmModel of each arm for the reference)."""
    _, cell = paper_plant
    estimator = InternalWrenchEstimator({arm.name: (arm.model, arm.X_OG) for arm in cell.arms})
    return cell, estimator, [ArmModel(arm.model.X_WB) for arm in cell.arms]


@settings(max_examples=30, deadline=None)
@given(st.lists(vectors(0.2, 6), min_size=2, max_size=2), vectors(20.0, 12))
def test_wrench_estimator_splits_with_the_sticks_of_drakes_tool_poses(estimator_case, dqs,
                                                                     wrenches):
    """[h_I; h_o] with p_i = p_WO − p_WE_i from Drake's tool poses and the grasps X_OE."""
    cell, estimator, models = estimator_case
    context = estimator.CreateDefaultContext()
    sticks = []
    for i, (arm, model, dq) in enumerate(zip(cell.arms, models, dqs, strict=True)):
        q = arm.initial_positions + dq
        estimator.GetInputPort(f"{arm.name}_state").FixValue(context, np.concatenate((q, 0 * q)))
        estimator.GetInputPort(f"{arm.name}_measured_wrench").FixValue(
            context, wrenches[6 * i:6 * i + 6])
        model.set_state(q)
        X_WE = model.tool_pose()
        sticks.append((X_WE @ arm.X_OG.inverse()).translation() - X_WE.translation())
    split = estimator.GetOutputPort("wrench_split").Eval(context)
    np.testing.assert_allclose(split[:12], split_wrenches(wrenches, np.array(sticks))[1],
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(split[12:], net_object_wrench(wrenches, np.array(sticks)),
                               rtol=0, atol=1e-12)


@st.composite
def linear_systems(draw):
    """(A, b): 6 x 6 with condition number below 1e6, and a right-hand side."""
    A = draw(vectors(1.0, size=36)).reshape(6, 6)
    assume(np.linalg.cond(A) < 1e6)
    return A, draw(vectors(10.0, 6))


@PROPERTY
@given(linear_systems())
def test_joint_acceleration_solve_matches_numpy(system):
    A, b = system
    x = b.copy()
    assert _solve_in_place(A.copy(), x)
    np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=1e-8,
                               atol=1e-8 * np.abs(np.linalg.solve(A, b)).max())


def test_joint_acceleration_solve_refuses_a_singular_matrix():
    A = np.arange(36.0).reshape(6, 6)  # rank 2
    assert not _solve_in_place(A, np.ones(6))


X_WB = RigidTransform([0.0, -0.25, 0.8])
#: A regular configuration of the arm (as in test_stages.py).
Q0 = np.radians([10.0, 72.0, -86.0, 0.0, 14.0, 80.0])
KP, KV = np.array([700.0, 650.0, 720.0, 600.0, 680.0, 710.0]), np.array([30, 28, 31, 25, 27, 33.0])


_CONTROLLER = MotionController(ArmModel(X_WB), KP, KV)
_MODEL = ArmModel(X_WB)  # the reference computation's own model of the arm


def _controller_torque(q, v, reference, wrench):
    controller = _CONTROLLER
    context = controller.CreateDefaultContext()
    controller.GetInputPort("arm_state").FixValue(context, np.concatenate((q, v)))
    controller.GetInputPort("reference_motion").FixValue(context, reference)
    controller.GetInputPort("measured_wrench").FixValue(context, wrench)
    controller.ExecuteInitializationEvents(context)  # the initialization update: eq. (6) at t=0
    return controller.GetOutputPort("joint_torque").Eval(context)


@PROPERTY
@given(vectors(0.2, 6), vectors(0.5, 6), vectors(0.02), vectors(0.05), vectors(0.3, 6),
       vectors(2.0, 6), vectors(20.0, 6))
def test_motion_controller_torque_is_eq_6(dq, v, dp, dphi, twist_r, acceleration_r, wrench):
    """τ = C q̇ + g + Jᵀh + M J⁻¹(u − J̇q̇), each term from the arm model and numpy."""
    q = Q0 + dq
    model = _MODEL
    model.set_state(q, v)
    X = model.tool_pose()
    reference = pack_motion(X.translation() + dp, drake_rotation(dphi) @ X.rotation().matrix(),
                            twist_r, acceleration_r)
    J = model.jacobian().copy()
    u, _ = follower_acceleration(unpack_motion(reference),
                                 (X.translation(), X.rotation().matrix(), J @ v), np.eye(6),
                                 np.diag(KV), np.diag(KP))
    expected = (model.bias_torques() + model.gravity_torques() + J.T @ wrench
                + model.mass_matrix() @ np.linalg.solve(J, u - model.bias_acceleration()))
    assume(np.all(np.abs(expected) <= model.torque_limits))  # clipping is tested elsewhere
    np.testing.assert_allclose(_controller_torque(q, v, reference, wrench), expected,
                               rtol=1e-9, atol=1e-9 * np.abs(expected).max())


@PROPERTY
@given(vectors(0.2, 6), vectors(0.5, 6))
def test_arm_model_jacobian_and_bias_are_in_paper_order(dq, v):
    """J_i q̇_i is [v; ω] of Drake's tool-frame spatial velocity and J̇_i q̇_i is [a; α] of its bias
    acceleration, each read through Drake's own accessors (the per-tick kernel converts the same
    Drake-order arrays with the same kernels, :mod:`drake_coop.math.spatial`)."""
    model = _MODEL
    model.set_state(Q0 + dq, v)
    V_WE = model.tool_frame.CalcSpatialVelocityInWorld(model.context)
    np.testing.assert_allclose(model.jacobian() @ v, twist_of(V_WE), rtol=0, atol=1e-12)
    bias = SpatialAcceleration(model.spatial_bias_acceleration())
    np.testing.assert_array_equal(model.bias_acceleration(), twist_of(bias))


def test_motion_controller_refuses_a_singular_jacobian():
    """At the stretched-out arm (q = 0) J_i is singular: a named error, not a NaN torque."""
    model = _MODEL
    model.set_state(np.zeros(6), np.zeros(6))
    X = model.tool_pose()
    reference = pack_motion(X.translation(), X.rotation().matrix(), np.zeros(6), np.zeros(6))
    with pytest.raises(np.linalg.LinAlgError, match="Jacobian is singular"):
        _controller_torque(np.zeros(6), np.zeros(6), reference, np.zeros(6))


R0_VECTOR = [0.1, -0.2, 0.3]


def _task(grasps, squeeze_force=10.0):
    return CommandedTask(
        X_WO_start=RigidTransform(RotationMatrix(drake_rotation(R0_VECTOR)), [0.4, 0.0, 0.7]),
        final_position=[0.45, 0.05, 0.55], rotation_axis=[0.0, 2.0, 0.0],
        rotation_angle=math.radians(30.0), motion_profile=minimum_jerk(0.0, 0.5),
        grasps=grasps, squeeze_force=squeeze_force, squeeze_profile=minimum_jerk(0.0, 0.2),
        contact_normal=[0.0, 0.0, 1.0], contact_force=5.0,
        contact_profile=minimum_jerk(0.5, 0.7))


SYMMETRIC = {"arm1": RigidTransform([0.0, 0.05, 0.0]), "arm2": RigidTransform([0.0, -0.05, 0.0])}


@pytest.mark.parametrize("t", [0.0, 0.13, 0.25, 0.4, 0.6])
def test_commanded_motion_is_a_minimum_jerk_line_and_turn(t):
    task = _task(SYMMETRIC)
    context = task.CreateDefaultContext()
    context.SetTime(t)
    p, R, twist, acceleration = unpack_motion(
        task.GetOutputPort("commanded_motion").Eval(context).copy())
    profile = minimum_jerk(0.0, 0.5)
    s, s_dot, s_ddot = (profile.EvalDerivative(t, k)[0, 0] for k in range(3))
    displacement = np.array([0.05, 0.05, -0.15])
    turn = math.radians(30.0) * np.array([0.0, 1.0, 0.0])
    np.testing.assert_allclose(p, [0.4, 0.0, 0.7] + s * displacement, rtol=0, atol=1e-15)
    np.testing.assert_allclose(R, drake_rotation(s * turn) @ drake_rotation(R0_VECTOR),
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(twist, s_dot * np.concatenate((displacement, turn)), atol=1e-15)
    np.testing.assert_allclose(acceleration, s_ddot * np.concatenate((displacement, turn)),
                               atol=1e-14)
    # h_ext,c: the commanded force pushes the object into the surface, along −n.
    np.testing.assert_allclose(task.GetOutputPort("commanded_contact_wrench").Eval(context),
                               [0.0, 0.0, -5.0 * minimum_jerk(0.5, 0.7).value(t)[0, 0], 0, 0, 0],
                               rtol=0, atol=1e-15)


@pytest.mark.parametrize("grasps", [
    SYMMETRIC,
    {"a": RigidTransform([0.05, 0.0, 0.0]), "b": RigidTransform([-0.02, 0.04, 0.01]),
     "c": RigidTransform([-0.03, -0.04, -0.02])},
], ids=["two arms, symmetric", "three arms, asymmetric"])
def test_desired_internal_wrenches_are_the_internal_part_of_the_squeeze(grasps):
    """h_Iid: F/n along each stick towards the centre, projected onto null(J_oᵀ)."""
    task = _task(grasps, squeeze_force=12.0)
    context = task.CreateDefaultContext()
    context.SetTime(0.3)  # squeeze fully ramped, object turned
    wrenches = task.GetOutputPort("desired_internal_wrenches").Eval(context)
    R = unpack_motion(task.GetOutputPort("commanded_motion").Eval(context))[1]
    sticks = np.array([-(R @ X_OE.translation()) for X_OE in grasps.values()])
    squeeze = np.zeros((len(grasps), 6))
    squeeze[:, :3] = 12.0 / len(grasps) * sticks / np.linalg.norm(sticks, axis=1)[:, None]
    np.testing.assert_allclose(wrenches, split_wrenches(squeeze.reshape(-1), sticks)[1],
                               rtol=0, atol=1e-13)
    np.testing.assert_allclose(net_object_wrench(wrenches, sticks), np.zeros(6), atol=1e-13)
    if grasps is SYMMETRIC:  # the squeeze is internal already
        np.testing.assert_allclose(wrenches, squeeze.reshape(-1), rtol=0, atol=1e-13)


def test_a_stage_keeps_its_arm_model_in_its_own_context():
    """Two contexts of one MotionController at different arm states compute each its own torque,
    in any order: the arm's plant context is a cache entry of the stage's context, not state
    kept on the object. A NaN state is a named error."""
    from drake_coop.errors import NonFiniteSignalError

    model = ArmModel(X_WB)
    controller = MotionController(model, [700.0] * 6, [30.0] * 6, name="arm_under_test")
    q0 = np.radians([10.0, 60.0, -90.0, 0.0, 30.0, 60.0])
    model.set_state(q0, np.zeros(6))
    X = model.tool_pose()
    reference = pack_motion(X.translation(), X.rotation().matrix(), np.zeros(6), np.zeros(6))
    contexts = [controller.CreateDefaultContext() for _ in range(2)]
    for context, q in zip(contexts, (q0, q0 + 0.01), strict=True):
        controller.GetInputPort("arm_state").FixValue(context, np.concatenate((q, np.zeros(6))))
        controller.GetInputPort("measured_wrench").FixValue(context, np.zeros(6))
        controller.GetInputPort("reference_motion").FixValue(context, reference)

    def torque(context):
        return controller.EvalUniquePeriodicDiscreteUpdate(context).get_vector(0).CopyToVector()

    first, second = torque(contexts[0]), torque(contexts[1])
    np.testing.assert_array_equal(torque(contexts[0]), first)
    np.testing.assert_array_equal(torque(contexts[1]), second)
    assert np.linalg.norm(first - second) > 1.0
    controller.GetInputPort("arm_state").FixValue(contexts[0], np.full(12, np.nan))
    with pytest.raises(NonFiniteSignalError, match="arm_under_test at t = 0 s: non-finite"):
        torque(contexts[0])


def test_gains_are_parameters_of_the_context():
    """Re-tuning a built controller is setting its context's parameters."""
    model = ArmModel(X_WB)
    controller = MotionController(model, [700.0] * 6, [30.0] * 6)
    context = controller.CreateDefaultContext()
    q0 = np.radians([10.0, 60.0, -90.0, 0.0, 30.0, 60.0])
    model.set_state(q0, np.zeros(6))
    X = model.tool_pose()
    reference = pack_motion(X.translation() + [0.001, 0.0, 0.0], X.rotation().matrix(),
                            np.zeros(6), np.zeros(6))
    controller.GetInputPort("arm_state").FixValue(context, np.concatenate((q0, np.zeros(6))))
    controller.GetInputPort("reference_motion").FixValue(context, reference)
    u, _ = controller.task_space_input(context)
    np.testing.assert_allclose(u[:3], [0.7, 0.0, 0.0], atol=1e-9)  # K_p Δx
    controller.set_gains(context, [100.0] * 6, [20.0] * 6)
    np.testing.assert_array_equal(controller.gains(context)[0], [100.0] * 6)
    u, _ = controller.task_space_input(context)
    np.testing.assert_allclose(u[:3], [0.1, 0.0, 0.0], atol=1e-9)


def test_arm_model_refuses_a_state_of_the_wrong_size():
    model = ArmModel(X_WB)
    for q, v in ((np.zeros(7), None), (np.zeros(12), None), (np.zeros(6), np.zeros(7))):
        with pytest.raises(ValueError, match="6 entries each"):
            model.set_state(q, v)


@pytest.mark.parametrize("where", ["leader position", "follower twist", "wrench", "rotation"])
def test_the_law_refuses_non_finite_inputs(where):
    """A NaN anywhere in the law's inputs is a named error, not a NaN acceleration."""
    from drake_coop.errors import NonFiniteSignalError

    leader = [np.zeros(3), np.eye(3), np.zeros(6), np.zeros(6)]
    follower = [np.zeros(3), np.eye(3), np.zeros(6)]
    wrench = np.zeros(6)
    if where == "leader position":
        leader[0] = np.array([0.0, np.nan, 0.0])
    elif where == "follower twist":
        follower[2] = np.array([0.0, 0.0, 0.0, np.inf, 0.0, 0.0])
    elif where == "wrench":
        wrench[4] = np.nan
    else:
        follower[1] = np.full((3, 3), np.nan)
    with pytest.raises(NonFiniteSignalError, match="not finite"):
        follower_acceleration(leader, follower, np.eye(6), np.eye(6), np.eye(6), wrench)
