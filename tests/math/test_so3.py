"""Property tests for drake_coop.math.so3 (Heck et al. eqs. (8), (9), Appendix lemmas).

The package computes ξ in closed form (:func:`~drake_coop.math.so3.orientation_error` for the logs,
the stages' kernels per tick) and L, dL/dt only inside
:func:`drake_coop.math.impedance.follower_law`, in the closed forms of :mod:`drake_coop.math.so3`.
These tests check the closed forms against the
literal eqs. (8), (9) of ``tests/oracles.py``, and the facts about L that the law relies on
(regular exactly below 90°, ξ̇ = Lᵀω_ref − Lω, dL/dt) on those literal forms;
``tests/math/test_impedance.py`` checks the kernel against them.
"""

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from oracles import (
    angle_axis_L,
    angle_axis_L_dot,
    angle_axis_L_is_regular,
    cross_matrix,
    orientation_error_oracle,
)
from pydrake.math import RotationMatrix

from drake_coop.math.signals import pack_motion
from drake_coop.math.so3 import (
    cross3,
    orientation_error,
    rotate,
    rotate_by_motion,
    rotate_transposed,
    skew,
)
from tests.strategies import drake_rotation, rotations, vectors

PROPERTY = settings(max_examples=200, deadline=None)


def relative_angle(R, R_ref):
    """θ ∈ [0, π] of R_ref Rᵀ = Rot(k, θ), from Drake."""
    return RotationMatrix(R_ref @ R.T).ToAngleAxis().angle()


@PROPERTY
@given(vectors(10.0), vectors(10.0))
def test_skew_is_the_cross_product_matrix(a, b):
    np.testing.assert_allclose(skew(a) @ b, np.cross(a, b), atol=1e-12)
    np.testing.assert_array_equal(skew(a).T, -skew(a))
    np.testing.assert_array_equal(skew(a), cross_matrix(a))


@PROPERTY
@given(vectors(10.0), vectors(10.0), rotations())
def test_the_compiled_3_vector_algebra_is_numpys(a, b, R):
    np.testing.assert_allclose(cross3(a, b), np.cross(a, b), rtol=0, atol=1e-12)
    np.testing.assert_allclose(rotate(R, a), R @ a, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rotate_transposed(R, a), R.T @ a, rtol=0, atol=1e-12)
    motion = pack_motion(b, R, np.zeros(6), np.zeros(6))
    np.testing.assert_allclose(rotate_by_motion(motion, a), R @ a, rtol=0, atol=1e-12)


@PROPERTY
@given(rotations(), rotations())
def test_closed_forms_match_paper_equations_8_and_9(R, R_ref):
    """ξ = ½ vee(Q − Qᵀ) (the package's) and L = ½ (tr Q I − Qᵀ) (the kernel's closed form),
    Q = R_ref Rᵀ, against the literal sums of eqs. (8) and (9)."""
    np.testing.assert_allclose(
        orientation_error(R, R_ref), orientation_error_oracle(R, R_ref), atol=1e-14
    )
    Q = R_ref @ R.T
    np.testing.assert_allclose(0.5 * (np.trace(Q) * np.eye(3) - Q.T), angle_axis_L(R, R_ref),
                               atol=1e-14)


@PROPERTY
@given(rotations(), vectors(1.0), st.floats(0.0, np.pi))
def test_orientation_error_is_sine_times_axis_of_world_frame_rotation(R, axis, angle):
    norm = np.linalg.norm(axis)
    assume(norm > 1e-3)
    axis = axis / norm
    R_ref = drake_rotation(angle * axis) @ R
    np.testing.assert_allclose(orientation_error(R, R_ref), np.sin(angle) * axis, atol=1e-12)


@PROPERTY
@given(rotations(), rotations())
def test_orientation_error_matches_drake_angle_axis_of_Rref_Rt(R, R_ref):
    angle_axis = RotationMatrix(R_ref @ R.T).ToAngleAxis()
    np.testing.assert_allclose(
        orientation_error(R, R_ref),
        np.sin(angle_axis.angle()) * angle_axis.axis(),
        atol=1e-9,
    )


@PROPERTY
@given(rotations())
def test_no_error_and_identity_L_when_orientations_coincide(R):
    np.testing.assert_allclose(orientation_error(R, R), np.zeros(3), atol=1e-15)
    np.testing.assert_allclose(angle_axis_L(R, R), np.eye(3), atol=1e-15)


@PROPERTY
@given(rotations(), rotations())
def test_lemma_1_difference_of_rotations_has_rank_2(R1, R2):
    angle = relative_angle(R2, R1)
    assume(angle > 1e-3)
    singular_values = np.linalg.svd(R1 - R2, compute_uv=False)
    chord = 2.0 * np.sin(angle / 2.0)
    np.testing.assert_allclose(singular_values, [chord, chord, 0.0], atol=1e-12)
    assert np.linalg.matrix_rank(R1 - R2, tol=1e-9) == 2


@PROPERTY
@given(rotations(), rotations())
def test_lemma_2_error_is_orthogonal_to_columns_of_difference(R1, R2):
    # ξ12 = ½ (n2 × n1 + s2 × s1 + a2 × a1) is the error of R1 relative to R2.
    xi_12 = orientation_error(R2, R1)
    assume(np.linalg.norm(xi_12) > 1e-3)
    np.testing.assert_allclose((R1 - R2).T @ xi_12, np.zeros(3), atol=1e-12)


@PROPERTY
@given(
    vectors(2.0, size=9).map(lambda entries: entries.reshape(3, 3)),
    vectors(5.0),
    vectors(5.0),
)
def test_property_1_cross_product_under_linear_maps(M, a, b):
    assume(abs(np.linalg.det(M)) > 0.1 and np.linalg.cond(M) < 1e3)
    np.testing.assert_allclose(
        np.cross(M @ a, M @ b),
        np.linalg.det(M) * np.linalg.inv(M).T @ np.cross(a, b),
        atol=1e-9,
    )


@PROPERTY
@given(rotations(), rotations())
def test_L_singular_values_and_determinant(R, R_ref):
    cos_angle = np.cos(relative_angle(R, R_ref))
    cos_half_angle = np.cos(relative_angle(R, R_ref) / 2.0)
    L = angle_axis_L(R, R_ref)
    np.testing.assert_allclose(
        np.sort(np.linalg.svd(L, compute_uv=False)),
        np.sort([abs(cos_angle), cos_half_angle, cos_half_angle]),
        atol=1e-9,
    )
    # det as a triple product: np.linalg.det warns on exactly singular L (θ = π).
    determinant = L[:, 0] @ np.cross(L[:, 1], L[:, 2])
    np.testing.assert_allclose(determinant, 0.5 * cos_angle * (1.0 + cos_angle), atol=1e-9)


@PROPERTY
@given(rotations(), rotations())
def test_L_is_nonsingular_exactly_when_predicate_holds(R, R_ref):
    cos_angle = np.cos(relative_angle(R, R_ref))
    assume(abs(cos_angle) > 1e-6)
    regular = angle_axis_L_is_regular(R, R_ref)
    assert regular == (cos_angle > 0.0)
    if regular:
        # The paper's condition nᵀn_r, sᵀs_r, aᵀa_r > 0 is implied ...
        assert np.all(np.diag(R.T @ R_ref) > 0.0)
        # ... and L is invertible with ‖L⁻¹‖₂ = 1 / cos θ.
        L = angle_axis_L(R, R_ref)
        np.testing.assert_allclose(
            np.linalg.norm(np.linalg.inv(L), ord=2), 1.0 / cos_angle, rtol=1e-6
        )
        assert angle_axis_L_is_regular(R, R_ref, min_cos_angle=cos_angle - 1e-9)
        assert not angle_axis_L_is_regular(R, R_ref, min_cos_angle=cos_angle + 1e-9)


def test_paper_condition_does_not_guarantee_nonsingular_L():
    # θ = π/2 about (1, 1, 1)/√3: nᵀn_r = sᵀs_r = aᵀa_r = 1/3 > 0, yet det(L) = 0.
    axis = np.ones(3) / np.sqrt(3.0)
    R = np.eye(3)
    R_ref = drake_rotation(0.5 * np.pi * axis)
    np.testing.assert_allclose(np.diag(R.T @ R_ref), np.full(3, 1.0 / 3.0), atol=1e-15)
    assert np.linalg.svd(angle_axis_L(R, R_ref), compute_uv=False)[-1] < 1e-12
    assert not angle_axis_L_is_regular(R, R_ref)


def _trajectories(R, R_ref, omega, omega_ref, t):
    """R(t), R_ref(t) rotating at constant world angular velocities."""
    return (
        drake_rotation(t * omega) @ R,
        drake_rotation(t * omega_ref) @ R_ref,
    )


STEP = 1e-6


@PROPERTY
@given(rotations(), rotations(), vectors(5.0), vectors(5.0))
def test_orientation_error_rate_is_Lt_omega_ref_minus_L_omega(R, R_ref, omega, omega_ref):
    after = orientation_error(*_trajectories(R, R_ref, omega, omega_ref, STEP))
    before = orientation_error(*_trajectories(R, R_ref, omega, omega_ref, -STEP))
    L = angle_axis_L(R, R_ref)
    np.testing.assert_allclose(
        (after - before) / (2.0 * STEP), L.T @ omega_ref - L @ omega, atol=1e-7
    )


@PROPERTY
@given(rotations(), rotations(), vectors(5.0), vectors(5.0))
def test_L_dot_matches_finite_differences(R, R_ref, omega, omega_ref):
    after = angle_axis_L(*_trajectories(R, R_ref, omega, omega_ref, STEP))
    before = angle_axis_L(*_trajectories(R, R_ref, omega, omega_ref, -STEP))
    np.testing.assert_allclose(
        (after - before) / (2.0 * STEP),
        angle_axis_L_dot(R, R_ref, omega, omega_ref),
        atol=1e-7,
    )


@PROPERTY
@given(rotations(), rotations(), vectors(5.0), vectors(5.0))
def test_L_dot_closed_form_matches_the_literal_derivative(R, R_ref, omega, omega_ref):
    """dL/dt = ½ (tr(Q̇) I − Q̇ᵀ), Q̇ = Λ(ω_ref) Q − Q Λ(ω): the form the law's kernel uses."""
    Q = R_ref @ R.T
    Q_dot = cross_matrix(omega_ref) @ Q - Q @ cross_matrix(omega)
    np.testing.assert_allclose(0.5 * (np.trace(Q_dot) * np.eye(3) - Q_dot.T),
                               angle_axis_L_dot(R, R_ref, omega, omega_ref), atol=1e-12)
