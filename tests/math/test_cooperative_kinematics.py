"""Property tests for the rigid-grasp kinematics (Heck et al. Sec. II) and the order conventions.

The package's J_oi (:func:`~drake_coop.math.cooperative_kinematics.object_jacobian`), its wrench
split and net wrench (:func:`~drake_coop.math.cooperative_kinematics.split_wrenches_into`), the
object-to-end-effector kinematics (the kernel of :class:`~drake_coop.systems.ObjectToEndEffectors`)
and the order conversions (:mod:`drake_coop.math.spatial`) against Drake's own rigid-body types,
numpy and the literal formulas of ``tests/oracles.py``.
"""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from oracles import (
    grasp_sticks,
    net_object_wrench,
    object_motion,
    spatial_force_of,
    spatial_velocity_of,
    stacked_object_jacobian,
    twist_of,
    wrench_of,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialAcceleration, SpatialForce, SpatialVelocity

from drake_coop.math.cooperative_kinematics import (
    object_jacobian,
    split_wrenches,
    split_wrenches_into,
)
from drake_coop.math.signals import MOTION_SIZE, pack_motion, unpack_motion
from drake_coop.math.spatial import (
    jacobian_paper_from_drake,
    jacobian_to_paper,
    paper_from_drake,
    to_drake,
    to_paper,
)
from drake_coop.systems.object_kinematics import _end_effector_motions
from tests.strategies import (
    drake_rotation,
    poses,
    spatial_accelerations,
    spatial_velocities,
    vectors,
)

PROPERTY = settings(max_examples=200, deadline=None)


@st.composite
def grasps(draw):
    """(X_WO, [X_OE_i], h): object pose, 2..4 rigid grasps, stacked wrenches."""
    count = draw(st.integers(2, 4))
    X_OEs = [draw(poses()) for _ in range(count)]
    wrenches = draw(vectors(50.0, size=6 * count))
    return draw(poses()), X_OEs, wrenches


@st.composite
def sticks_and_wrenches(draw):
    """(p, h): 2..4 virtual sticks of up to ~1.7 m and stacked wrenches."""
    count = draw(st.integers(2, 4))
    sticks = draw(vectors(1.0, size=3 * count)).reshape(count, 3)
    return sticks, draw(vectors(50.0, size=6 * count))


def vee(skew_matrix):
    return np.array([skew_matrix[2, 1], skew_matrix[0, 2], skew_matrix[1, 0]])


@PROPERTY
@given(vectors(1.0), vectors(2.0))
def test_conversions_reorder_drake_coefficients_into_paper_order(linear, angular):
    """The one conversion (:mod:`drake_coop.math.spatial`) puts the translational half of Drake's
    SpatialVelocity, SpatialAcceleration and SpatialForce first, and back."""
    for drake in (SpatialVelocity(w=angular, v=linear), SpatialAcceleration(alpha=angular,
                                                                            a=linear),
                  SpatialForce(tau=angular, f=linear)):
        paper = to_paper(drake.get_coeffs())
        np.testing.assert_array_equal(paper, np.concatenate((drake.translational(),
                                                             drake.rotational())))
        np.testing.assert_array_equal(to_drake(paper), drake.get_coeffs())
        out = np.empty(6)  # the kernel itself, as the per-tick kernels call it
        paper_from_drake(drake.get_coeffs(), out)
        np.testing.assert_array_equal(out, paper)
    twist = to_paper(SpatialVelocity(w=angular, v=linear).get_coeffs())
    np.testing.assert_array_equal(twist, twist_of(SpatialVelocity(w=angular, v=linear)))
    np.testing.assert_array_equal(to_drake(twist), spatial_velocity_of(twist).get_coeffs())
    wrench = to_paper(SpatialForce(tau=angular, f=linear).get_coeffs())
    np.testing.assert_array_equal(wrench, wrench_of(SpatialForce(tau=angular, f=linear)))
    np.testing.assert_array_equal(to_drake(wrench), spatial_force_of(wrench).get_coeffs())


@PROPERTY
@given(vectors(1.0, size=36), vectors(1.0, size=6))
def test_a_jacobian_in_paper_order_maps_to_the_paper_order_twist(entries, qdot):
    """J (rows [ω; v], Drake's) -> rows [v; ω]: J_paper q̇ = the paper-order twist of J q̇, for a
    C- and a Fortran-ordered J (Drake returns the latter)."""
    J = entries.reshape(6, 6)
    for layout in (np.ascontiguousarray(J), np.asfortranarray(J)):
        paper = jacobian_to_paper(layout)
        np.testing.assert_allclose(paper @ qdot, to_paper(layout @ qdot), rtol=0, atol=1e-14)
        out = np.empty((6, 6))
        jacobian_paper_from_drake(layout, out)
        np.testing.assert_array_equal(out, paper)


@PROPERTY
@given(poses(), poses(), spatial_velocities())
def test_object_jacobian_transfers_twists_like_a_rigid_body(X_WO, X_OE, V_WO):
    (stick,) = grasp_sticks(X_WO, [X_OE])
    p_OE_W = (X_WO @ X_OE).translation() - X_WO.translation()
    V_WE = V_WO.Shift(p_OE_W)
    np.testing.assert_allclose(
        object_jacobian(stick) @ twist_of(V_WO),
        twist_of(V_WE),
        atol=1e-12,
    )


@PROPERTY
@given(vectors(3.0))
def test_object_jacobian_is_positive_definite_only_for_short_sticks(stick):
    symmetric_part = 0.5 * (object_jacobian(stick) + object_jacobian(stick).T)
    np.testing.assert_allclose(
        np.linalg.eigvalsh(symmetric_part)[0],
        1.0 - 0.5 * np.linalg.norm(stick),
        atol=1e-12,
    )
    assert np.linalg.det(object_jacobian(stick)) == 1.0


@PROPERTY
@given(sticks_and_wrenches())
def test_object_jacobian_is_the_literal_one_of_eq_2(sticks_wrenches):
    sticks, _ = sticks_wrenches
    expected = np.vstack([object_jacobian(stick) for stick in sticks])
    np.testing.assert_array_equal(stacked_object_jacobian(sticks), expected)


@PROPERTY
@given(grasps())
def test_net_object_wrench_equals_sum_of_drake_forces_shifted_to_object(grasp):
    """h_o = J_oᵀ h, as the split's kernel reports it, is Drake's sum of the hands' spatial
    forces shifted to the object's origin (and the literal J_oᵀ h)."""
    X_WO, X_OEs, wrenches = grasp
    sticks = grasp_sticks(X_WO, X_OEs)
    net_about_object_origin = SpatialForce.Zero()
    for X_OE, wrench in zip(X_OEs, wrenches.reshape(-1, 6), strict=True):
        F_E = SpatialForce(tau=wrench[3:], f=wrench[:3])
        p_EO_W = X_WO.translation() - (X_WO @ X_OE).translation()
        net_about_object_origin += F_E.Shift(p_EO_W)
    expected = np.concatenate(
        (net_about_object_origin.translational(), net_about_object_origin.rotational())
    )
    net = np.empty(6)
    split_wrenches_into(wrenches, sticks, np.empty_like(wrenches), np.empty_like(wrenches), net)
    np.testing.assert_allclose(net, expected, atol=1e-10)
    np.testing.assert_allclose(net_object_wrench(wrenches, sticks), expected, atol=1e-10)
    np.testing.assert_allclose(stacked_object_jacobian(sticks).T @ wrenches, expected, atol=1e-10)


@PROPERTY
@given(sticks_and_wrenches())
def test_split_is_the_orthogonal_decomposition_range_plus_null_space(sticks_wrenches):
    sticks, wrenches = sticks_wrenches
    motion_inducing, internal = split_wrenches(wrenches, sticks)
    J_o = stacked_object_jacobian(sticks)

    np.testing.assert_allclose(motion_inducing + internal, wrenches, atol=1e-12)
    # h_I produces no net wrench on the object: it lies in null(J_oᵀ).
    np.testing.assert_allclose(J_o.T @ internal, np.zeros(6), atol=1e-9)
    # h_M = J_o c for some c, i.e. it lies in range(J_o).
    coefficients = np.linalg.lstsq(J_o, motion_inducing, rcond=None)[0]
    np.testing.assert_allclose(J_o @ coefficients, motion_inducing, atol=1e-9)
    # Moore–Penrose choice: the two parts are orthogonal and h_M = (J_oᵀ)⁺ J_oᵀ h.
    assert abs(motion_inducing @ internal) < 1e-8 * (1.0 + wrenches @ wrenches)
    np.testing.assert_allclose(
        motion_inducing, np.linalg.pinv(J_o.T) @ (J_o.T @ wrenches), atol=1e-9
    )


@PROPERTY
@given(sticks_and_wrenches(), vectors(20.0, size=6))
def test_split_of_a_motion_inducing_wrench_has_no_internal_part(sticks_wrenches, coefficients):
    sticks, _ = sticks_wrenches
    wrenches = stacked_object_jacobian(sticks) @ coefficients
    motion_inducing, internal = split_wrenches(wrenches, sticks)
    np.testing.assert_allclose(internal, np.zeros_like(wrenches), atol=1e-9)
    np.testing.assert_allclose(motion_inducing, wrenches, atol=1e-9)


def test_squeezing_a_bar_is_purely_internal():
    # Arms at x = −0.5 and x = +0.5 push towards the object origin with 10 N.
    sticks = np.array([[0.5, 0.0, 0.0], [-0.5, 0.0, 0.0]])
    wrenches = np.array([10.0, 0.0, 0.0, 0.0, 0.0, 0.0, -10.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    motion_inducing, internal = split_wrenches(wrenches, sticks)
    np.testing.assert_allclose(motion_inducing, np.zeros(12), atol=1e-12)
    np.testing.assert_allclose(internal, wrenches, atol=1e-12)


def end_effector_motion(X_WO, V_WO, A_WO, X_OE):
    """The package's rigid-grasp kinematics (the kernel of ObjectToEndEffectors) on Drake's
    types: (X_WE, V_WE, A_WE) of the frame E fixed to O at X_OE."""
    motion = pack_motion(X_WO.translation(), X_WO.rotation().matrix(), twist_of(V_WO),
                         twist_of(A_WO))
    out = np.empty(MOTION_SIZE)
    _end_effector_motions(motion, X_OE.translation().reshape(1, 3),
                          X_OE.rotation().matrix().reshape(1, 3, 3), out)
    p, R, twist, acceleration = unpack_motion(out)
    return (RigidTransform(RotationMatrix(R), p), spatial_velocity_of(twist),
            SpatialAcceleration(alpha=acceleration[3:], a=acceleration[:3]))


@PROPERTY
@given(poses(), spatial_velocities(), spatial_accelerations(), poses())
def test_end_effector_motion_matches_rigid_body_closed_forms(X_WO, V_WO, A_WO, X_OE):
    X_WE, V_WE, A_WE = end_effector_motion(X_WO, V_WO, A_WO, X_OE)
    r = X_WE.translation() - X_WO.translation()
    omega, alpha = V_WO.rotational(), A_WO.rotational()
    np.testing.assert_allclose(
        X_WE.GetAsMatrix4(), X_WO.GetAsMatrix4() @ X_OE.GetAsMatrix4(), atol=1e-12
    )
    np.testing.assert_allclose(V_WE.rotational(), omega, atol=0)
    np.testing.assert_allclose(
        V_WE.translational(), V_WO.translational() + np.cross(omega, r), atol=1e-12
    )
    np.testing.assert_allclose(A_WE.rotational(), alpha, atol=0)
    np.testing.assert_allclose(
        A_WE.translational(),
        A_WO.translational() + np.cross(alpha, r) + np.cross(omega, np.cross(omega, r)),
        atol=1e-12,
    )


@PROPERTY
@given(poses(), spatial_velocities(), spatial_accelerations(), poses())
def test_object_motion_inverts_end_effector_motion(X_WO, V_WO, A_WO, X_OE):
    """Drake's shift back from E to O (the oracle) undoes the package's kinematics."""
    X_WO_back, V_WO_back, A_WO_back = object_motion(
        *end_effector_motion(X_WO, V_WO, A_WO, X_OE), X_OE
    )
    np.testing.assert_allclose(X_WO_back.GetAsMatrix4(), X_WO.GetAsMatrix4(), atol=1e-12)
    np.testing.assert_allclose(V_WO_back.get_coeffs(), V_WO.get_coeffs(), atol=1e-12)
    np.testing.assert_allclose(A_WO_back.get_coeffs(), A_WO.get_coeffs(), atol=1e-11)


STEP = 1e-4


@PROPERTY
@given(poses(), spatial_velocities(), spatial_accelerations(), poses())
def test_end_effector_motion_matches_finite_differences_of_pose(X_WO, V_WO, A_WO, X_OE):
    omega, alpha = V_WO.rotational(), A_WO.rotational()

    def X_WE_at(t):
        # Object trajectory with spatial velocity V_WO and acceleration A_WO at
        # t = 0: R_WO(t) = exp(Λ(ω t + ½ α t²)) R_WO(0) has, at t = 0,
        # Ṙ = Λ(ω) R and R̈ = (Λ(α) + Λ(ω)²) R.
        R_WO = drake_rotation(omega * t + 0.5 * alpha * t**2) @ X_WO.rotation().matrix()
        p_WO = X_WO.translation() + V_WO.translational() * t + 0.5 * A_WO.translational() * t**2
        return RigidTransform(RotationMatrix(R_WO), p_WO) @ X_OE

    before, now, after = X_WE_at(-STEP), X_WE_at(0.0), X_WE_at(STEP)
    R_before, R_now, R_after = (X.rotation().matrix() for X in (before, now, after))
    p_before, p_now, p_after = (X.translation() for X in (before, now, after))
    # Ṙ Rᵀ = Λ(ω) and the skew part of R̈ Rᵀ = Λ(α) + Λ(ω)² is Λ(α).
    omega_fd = vee((R_after - R_before) @ R_now.T) / (2.0 * STEP)
    second_difference = (R_after - 2.0 * R_now + R_before) @ R_now.T / STEP**2
    alpha_fd = vee(0.5 * (second_difference - second_difference.T))
    velocity_fd = (p_after - p_before) / (2.0 * STEP)
    acceleration_fd = (p_after - 2.0 * p_now + p_before) / STEP**2

    _, V_WE, A_WE = end_effector_motion(X_WO, V_WO, A_WO, X_OE)
    np.testing.assert_allclose(V_WE.rotational(), omega_fd, atol=1e-6)
    np.testing.assert_allclose(V_WE.translational(), velocity_fd, atol=1e-6)
    np.testing.assert_allclose(A_WE.rotational(), alpha_fd, atol=1e-5)
    np.testing.assert_allclose(A_WE.translational(), acceleration_fd, atol=1e-5)
