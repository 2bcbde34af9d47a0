"""Property tests for drake_coop.math.impedance: the pose-error law D ë + B ė + S e = w of
every stage.

Heck et al. (2013) impose the same second-order error dynamics three times: the motion controller
(7), (10), the internal impedance (12)–(15) and the external impedance (16)–(21). These tests check
the hand-optimised solver of that law against a literal implementation with the L and L̇ of
eq. (9) as printed (``tests/oracles.py``), check that its [e; ė] really are the error and its
rate, that following its acceleration makes the error obey the linear ODE, that the follower's
step is the semi-implicit Euler step on SE(3) it claims, and that the tuning rule (22)–(24) gives
the promised modes.
"""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from oracles import angle_axis_L, angle_axis_L_dot, orientation_error_oracle, pose_error

from drake_coop.math.impedance import (
    follower_acceleration,
    integrate_motion,
    rotation_from_rotation_vector,
    solve_L,
    tuned_impedance,
)
from tests.conftest import damped_response
from tests.strategies import drake_rotation, rotations, vectors

PROPERTY = settings(max_examples=200, deadline=None)
#: The law's cases draw ~90 floats each; 100 examples keep each test near a second.
LAW_PROPERTY = settings(max_examples=100, deadline=None)


@st.composite
def unit_vectors(draw):
    axis = draw(vectors(1.0))
    norm = np.linalg.norm(axis)
    assume(norm > 0.1)
    return axis / norm


#: The largest orientation error the law's cases draw: L of eq. (9) is regular below 90°.
MAX_ANGLE = np.radians(55.0)  # inside MAX_ORIENTATION_ERROR_DEG = 60°


@st.composite
def rotation_pairs(draw):
    """(R_f, R_l) with R_l = Rot(k, θ) R_f, θ ≤ 55°."""
    R_follower = draw(rotations())
    angle = draw(st.floats(0.0, MAX_ANGLE))
    return R_follower, drake_rotation(angle * draw(unit_vectors())) @ R_follower


@st.composite
def spd_matrices(draw, size=6, scale=1.0):
    """Random symmetric positive-definite matrices A Aᵀ + εI (A lower triangular), cond < 1e4."""
    A = np.zeros((size, size))
    A[np.tril_indices(size)] = draw(vectors(1.0, size=size * (size + 1) // 2))
    M = scale * (A @ A.T + 0.05 * np.eye(size))
    assume(np.linalg.cond(M) < 1e4)
    return M


@st.composite
def law_cases(draw):
    """A leader, a follower, D, B, S and w: one instance of D ë + B ė + S e = w."""
    R_follower, R_leader = draw(rotation_pairs())
    leader = (draw(vectors(1.0)), R_leader, draw(vectors(2.0, 6)), draw(vectors(5.0, 6)))
    follower = (draw(vectors(1.0)), R_follower, draw(vectors(2.0, 6)))
    inertia = draw(spd_matrices())
    damping = draw(spd_matrices(scale=10.0))
    stiffness = draw(spd_matrices(scale=100.0))
    wrench = draw(vectors(10.0, 6))
    return leader, follower, inertia, damping, stiffness, wrench


def reference_acceleration(leader, follower, inertia, damping, stiffness, wrench):
    """The law solved literally with L, L̇ and ξ as printed (the oracles): ([a_f; α_f], [e; ė]).

    ë = [a_l − a_f; L̇ᵀω_l + Lᵀα_l − L̇ω_f − Lα_f] must equal D⁻¹(w − B ė − S e).
    """
    p_l, R_l, twist_l, acceleration_l = leader
    p_f, R_f, twist_f = follower
    w_l, w_f = twist_l[3:], twist_f[3:]
    L = angle_axis_L(R_f, R_l)
    L_dot = angle_axis_L_dot(R_f, R_l, w_f, w_l)
    e = np.concatenate((p_l - p_f, orientation_error_oracle(R_f, R_l)))
    e_dot = np.concatenate((twist_l[:3] - twist_f[:3], L.T @ w_l - L @ w_f))
    e_ddot = np.linalg.solve(inertia, wrench - damping @ e_dot - stiffness @ e)
    a_f = acceleration_l[:3] - e_ddot[:3]
    alpha_f = np.linalg.solve(
        L, L_dot.T @ w_l + L.T @ acceleration_l[3:] - L_dot @ w_f - e_ddot[3:])
    return np.concatenate((a_f, alpha_f)), np.concatenate((e, e_dot))


def _assert_close(actual, expected, rtol):
    np.testing.assert_allclose(actual, expected, rtol=rtol,
                               atol=rtol * max(1.0, np.abs(expected).max()))


@LAW_PROPERTY
@given(law_cases())
def test_follower_acceleration_matches_the_literal_law(case):
    """The scalar closed forms in Q = R_l R_fᵀ equal the law written with L, L̇ of eqs. (7), (9)."""
    leader, follower, inertia, damping, stiffness, wrench = case
    acceleration, errors = follower_acceleration(
        leader, follower, np.linalg.inv(inertia), damping, stiffness, wrench)
    expected_acceleration, expected_errors = reference_acceleration(*case)
    _assert_close(errors, expected_errors, 1e-12)
    _assert_close(acceleration, expected_acceleration, 1e-9)
    # wrench=None (the motion controller, eq. (10)) is the homogeneous law, w = 0.
    homogeneous, _ = follower_acceleration(
        leader, follower, np.linalg.inv(inertia), damping, stiffness)
    _assert_close(homogeneous, reference_acceleration(*case[:5], np.zeros(6))[0], 1e-9)


@PROPERTY
@given(vectors(1.0), rotations(), vectors(2.0, 6), vectors(5.0, 6), st.floats(1e-4, 1e-2))
def test_integrate_motion_is_a_semi_implicit_euler_step_on_se3(p, R, twist, acceleration, dt):
    """twist⁺ = twist + dt acc, then p⁺ = p + dt v⁺ and R⁺ = exp(Λ(dt ω⁺)) R (world frame), with
    Drake's AngleAxis for the exponential."""
    new_p, new_R, new_twist = integrate_motion(p, R, twist, acceleration, dt)
    expected_twist = twist + dt * acceleration
    np.testing.assert_allclose(new_twist, expected_twist, rtol=0, atol=1e-15)
    np.testing.assert_allclose(new_p, p + dt * expected_twist[:3], rtol=0, atol=1e-15)
    np.testing.assert_allclose(new_R, drake_rotation(dt * expected_twist[3:]) @ R, rtol=0,
                               atol=1e-14)


def _advance(leader, follower, follower_acc, dt):
    """Leader and follower moved by dt (may be negative) with their own twists/accelerations.

    Constant world twist rates over ±dt; R(t) = exp(Λ(ω t + ½ α t²)) R is exact to O(t³) with
    an odd t³ term, which central differences cancel.
    """
    p_l, R_l, twist_l, acc_l = leader
    p_f, R_f, twist_f = follower

    def moved(p, R, twist, acc):
        v, w = twist[:3], twist[3:]
        return (p + dt * v + 0.5 * dt**2 * acc[:3],
                drake_rotation(dt * w + 0.5 * dt**2 * acc[3:]) @ R,
                twist + dt * acc)

    p, R, twist = moved(p_l, R_l, twist_l, acc_l)
    return (p, R, twist, acc_l), moved(p_f, R_f, twist_f, follower_acc)


@LAW_PROPERTY
@given(law_cases())
def test_errors_are_the_pose_error_and_its_true_time_derivative(case):
    """[e; ė]: e is pose_error (eqs. (8), (13), (17)) and ė = de/dt along the two motions.

    Leader and follower move on with their twists for ±h; the central difference of e is ė
    (the rotational part Lᵀω_l − Lω_f, the quantity eq. (7) as printed gets wrong).
    """
    leader, follower, inertia, damping, stiffness, wrench = case
    args = (np.linalg.inv(inertia), damping, stiffness, wrench)
    _, errors = follower_acceleration(leader, follower, *args)
    np.testing.assert_allclose(
        errors[:6], pose_error(follower[0], follower[1], leader[0], leader[1]), rtol=0, atol=1e-14)
    h = 1e-6
    still = np.zeros(6)
    no_acc_leader = leader[:3] + (still,)
    ahead = _advance(no_acc_leader, follower, still, h)
    behind = _advance(no_acc_leader, follower, still, -h)
    e_ahead = pose_error(ahead[1][0], ahead[1][1], ahead[0][0], ahead[0][1])
    e_behind = pose_error(behind[1][0], behind[1][1], behind[0][0], behind[0][1])
    np.testing.assert_allclose((e_ahead - e_behind) / (2 * h), errors[6:], rtol=0, atol=1e-8)


@LAW_PROPERTY
@given(law_cases())
def test_the_returned_acceleration_gives_the_commanded_error_acceleration(case):
    """With the follower accelerating as returned, d²e/dt² = D⁻¹(w − B ė − S e).

    ė at ±h comes from the solver itself (checked above); its central difference is ë.
    """
    leader, follower, inertia, damping, stiffness, wrench = case
    args = (np.linalg.inv(inertia), damping, stiffness, wrench)
    acceleration, errors = follower_acceleration(leader, follower, *args)
    h = 1e-6
    rates = []
    for dt in (h, -h):
        moved_leader, moved_follower = _advance(leader, follower, acceleration, dt)
        rates.append(follower_acceleration(moved_leader, moved_follower, *args)[1][6:])
    e_ddot = (rates[0] - rates[1]) / (2 * h)
    expected = np.linalg.solve(inertia, wrench - damping @ errors[6:] - stiffness @ errors[:6])
    np.testing.assert_allclose(e_ddot, expected, rtol=0,
                               atol=1e-6 * max(1.0, np.abs(expected).max()))


#: Diagonal D, B, S of the closed-loop test: x, y, z and the three rotations get different modes
#: (ζ = 0.3, 1, 2.5, 0.7, 1, 0.5; ω = 8 ... 15 rad/s) and a constant w.
_D = np.array([1.0, 2.0, 0.5, 0.05, 0.02, 0.08])
_OMEGA = np.array([8.0, 10.0, 12.0, 15.0, 9.0, 11.0])
_ZETA = np.array([0.3, 1.0, 2.5, 0.7, 1.0, 0.5])
_S = _D * _OMEGA**2
_B = 2.0 * _ZETA * _OMEGA * _D
_W = _S * np.array([0.01, -0.005, 0.008, 0.05, -0.04, 0.06])  # static offset w / S


def _closed_loop_errors(dt, duration):
    """e(t_k) of a follower driven by follower_acceleration behind a leader of constant twist.

    Both are advanced with integrate_motion (semi-implicit Euler; exact for the leader).
    """
    R0 = drake_rotation([0.2, -0.1, 0.3])
    leader = [np.array([0.4, 0.1, 0.6]), R0, np.array([0.1, -0.2, 0.05, 0.3, -0.5, 0.4]),
              np.zeros(6)]
    follower = (leader[0] + [0.01, -0.02, 0.015], drake_rotation([0.1, 0.15, -0.12]) @ R0,
                np.array([0.0, 0.05, -0.1, 0.2, 0.0, -0.3]))
    inverse_inertia, damping, stiffness = np.diag(1 / _D), np.diag(_B), np.diag(_S)
    errors = []
    for _ in range(round(duration / dt) + 1):
        acceleration, e = follower_acceleration(
            leader, follower, inverse_inertia, damping, stiffness, _W)
        errors.append(e)
        follower = integrate_motion(*follower, acceleration, dt)
        leader[:3] = integrate_motion(*leader[:3], leader[3], dt)
    return np.array(errors)


def test_closed_loop_error_follows_the_linear_second_order_ode():
    """Following the solver's acceleration, e(t) solves D ë + B ė + S e = w exactly.

    The leader moves and turns at a constant twist; the follower starts 2.8 cm and 12° away with
    another twist. Each error component is a damped oscillator (diagonal D, B, S). Semi-implicit
    Euler is first order, so the error halves with dt; the Richardson extrapolation 2 e(dt/2) −
    e(dt) cancels that and matches the analytic solution to ~3e-7 of the initial error.
    """
    duration = 1.0
    coarse = _closed_loop_errors(2e-4, duration)
    fine = _closed_loop_errors(1e-4, duration)
    t = np.linspace(0.0, duration, coarse.shape[0])
    e0, e0_dot = fine[0, :6], fine[0, 6:]
    exact = np.column_stack([
        damped_response(t, _D[j], _B[j], _S[j], e0[j], e0_dot[j], _W[j]) for j in range(6)])
    scale = np.abs(e0 - _W / _S).max() + np.abs(e0_dot / _OMEGA).max()
    coarse_deviation = np.abs(coarse[:, :6] - exact).max()
    fine_deviation = np.abs(fine[::2, :6] - exact).max()
    assert fine_deviation < 1e-3 * scale
    assert fine_deviation == pytest.approx(coarse_deviation / 2, rel=0.05)  # first order in dt
    richardson = 2 * fine[::2, :6] - coarse[:, :6]
    assert np.abs(richardson - exact).max() < 2e-6 * scale


def _first_order_eigenvalues(inertia, damping, stiffness):
    n = inertia.shape[0]
    inverse = np.linalg.inv(inertia)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-inverse @ stiffness, -inverse @ damping]])
    return np.linalg.eigvals(A)


def _sorted_by_frequency(eigenvalues):
    """Pairs −ζω ± iω√(1−ζ²) have modulus ω: sort by modulus, then imaginary part."""
    return eigenvalues[np.lexsort((eigenvalues.imag, np.round(np.abs(eigenvalues), 6)))]


def _expected_eigenvalues(stiffness0, damping0):
    omega = np.sqrt(stiffness0)
    root = 1j * omega * np.sqrt(1.0 - damping0**2 + 0j)
    return np.concatenate((-damping0 * omega - root, -damping0 * omega + root))


@st.composite
def distinct_stiffnesses(draw):
    """Six diagonal entries of S_i0 in [1, 1e4] (ω from 1 to 100 rad/s), 2 % apart."""
    values = np.sort(draw(st.lists(st.floats(1.0, 1e4), min_size=6, max_size=6)))
    assume(np.all(np.diff(np.sqrt(values)) > 0.02 * np.sqrt(values[1:])))
    return values


@PROPERTY
@given(spd_matrices(), distinct_stiffnesses(),
       st.lists(st.floats(0.05, 0.95), min_size=6, max_size=6).map(np.array))
def test_tuned_impedance_gives_modes_of_natural_frequency_sqrt_S0_and_damping_ratio_B0(
        inertia, stiffness0, damping0):
    """Eqs. (23), (24): D ë + B ė + S e = 0 has modes ω_j = √S0_j with damping ratios ζ_j = B0_j.

    The eigenvalues of [[0, I], [−D⁻¹S, −D⁻¹B]] are −ζ_jω_j ± iω_j√(1 − ζ_j²), though D couples
    all six directions; S and B are symmetric positive definite like D.
    """
    stiffness, damping = tuned_impedance(inertia, stiffness0, damping0)
    for matrix in (stiffness, damping):
        np.testing.assert_array_equal(matrix, matrix.T)
        assert np.linalg.eigvalsh(matrix).min() > 0
    computed = _sorted_by_frequency(_first_order_eigenvalues(inertia, damping, stiffness))
    expected = _sorted_by_frequency(_expected_eigenvalues(stiffness0, damping0))
    scale = np.sqrt(stiffness0.max())
    np.testing.assert_allclose(computed, expected, rtol=0, atol=1e-7 * scale)


@PROPERTY
@given(spd_matrices(), distinct_stiffnesses())
def test_tuned_impedance_with_unit_B0_is_critically_damped(inertia, stiffness0):
    """B_i0 = I (the paper's choice) gives the double real eigenvalue −ω_j per mode.

    A double eigenvalue is defective, so eig splits it by about √ε·ω; hence the 1e-6 tolerance.
    """
    stiffness, damping = tuned_impedance(inertia, stiffness0, np.ones(6))
    computed = _sorted_by_frequency(_first_order_eigenvalues(inertia, damping, stiffness))
    expected = np.repeat(-np.sqrt(stiffness0), 2)
    np.testing.assert_allclose(computed.real, expected, rtol=0, atol=1e-5 * np.sqrt(
        stiffness0.max()))
    assert np.abs(computed.imag).max() < 1e-5 * np.sqrt(stiffness0.max())
    # In y = Qᵀe the law decouples exactly: Q⁻¹ S Q⁻ᵀ = S0, Q⁻¹ B Q⁻ᵀ = 2 √S0.
    Q = np.linalg.cholesky(inertia)
    for matrix, diagonal in ((stiffness, stiffness0), (damping, 2 * np.sqrt(stiffness0))):
        modal = np.linalg.solve(Q, np.linalg.solve(Q, matrix).T)
        np.testing.assert_allclose(modal, np.diag(diagonal), rtol=0, atol=1e-8 * diagonal.max())


@st.composite
def rotation_vectors(draw):
    """φ = θ k with θ from 0 over the series branch (< 1e-9) to 10 rad."""
    angle = draw(st.one_of(
        st.sampled_from([0.0, 1e-300, 1e-12, 0.999e-9, 1.001e-9, np.pi, 2 * np.pi]),
        st.floats(0.0, 1e-6), st.floats(0.0, 10.0)))
    return angle * draw(unit_vectors())


@PROPERTY
@given(rotation_vectors())
def test_rotation_from_rotation_vector_matches_drake_angle_axis(rotation_vector):
    """Rodrigues' formula and its small-angle series agree with Drake's AngleAxis."""
    R = rotation_from_rotation_vector(rotation_vector)
    np.testing.assert_allclose(R, drake_rotation(rotation_vector), rtol=0, atol=2e-15)
    np.testing.assert_allclose(R @ R.T, np.eye(3), rtol=0, atol=2e-15)


def test_rotation_from_rotation_vector_at_tiny_and_zero_angles():
    """exp(Λ(φ)) = I + Λ(φ) to round-off at 1e-12 rad (both branches), and exactly I at 0."""
    np.testing.assert_array_equal(rotation_from_rotation_vector(np.zeros(3)), np.eye(3))
    axis = np.array([2.0, -3.0, 6.0]) / 7.0
    for angle in (1e-12, 2e-9):
        phi = angle * axis
        skew = np.array([[0, -phi[2], phi[1]], [phi[2], 0, -phi[0]], [-phi[1], phi[0], 0]])
        R = rotation_from_rotation_vector(phi)
        np.testing.assert_allclose(R - np.eye(3), skew, rtol=1e-6, atol=1e-22)
        np.testing.assert_allclose(R, drake_rotation(phi), rtol=0, atol=1e-16)


@pytest.mark.parametrize("axis", [[0.0, 0.0, 1.0], [1.0, 1.0, 1.0], [0.3, -0.8, 0.2]])
def test_solver_refuses_a_90_degree_orientation_error(axis):
    """At θ = 90° L is singular (det L = ½ cos θ (1 + cos θ)): a LinAlgError says so."""
    axis = np.array(axis) / np.linalg.norm(axis)
    R_follower = drake_rotation([0.3, 0.2, -0.1])
    R_leader = drake_rotation(0.5 * np.pi * axis) @ R_follower
    assert np.linalg.svd(angle_axis_L(R_follower, R_leader), compute_uv=False).min() < 1e-12
    leader = (np.zeros(3), R_leader, np.zeros(6), np.zeros(6))
    follower = (np.zeros(3), R_follower, np.zeros(6))
    with pytest.raises(np.linalg.LinAlgError, match="90°"):
        follower_acceleration(leader, follower, np.eye(6), np.eye(6), np.eye(6))
    Q = R_leader @ R_follower.T
    assert not solve_L(Q, float(np.trace(Q)), np.array([1.0, 0.0, 0.0]), np.empty(3))
    assert solve_L(np.eye(3), 3.0, np.array([1.0, 0.0, 0.0]), np.empty(3))


def test_orientation_errors_beyond_the_limit_are_refused_with_the_angle():
    """Past MAX_ORIENTATION_ERROR_DEG the stages stop, long before L becomes singular."""
    from drake_coop.errors import OrientationErrorTooLarge
    from drake_coop.math.impedance import MAX_ORIENTATION_ERROR_DEG

    R_follower = drake_rotation([0.3, 0.2, -0.1])
    follower = (np.zeros(3), R_follower, np.zeros(6))
    axis = np.array([0.2, -0.7, 0.4]) / np.linalg.norm([0.2, -0.7, 0.4])
    for angle, allowed in ((MAX_ORIENTATION_ERROR_DEG - 1, True),
                           (MAX_ORIENTATION_ERROR_DEG + 1, False), (100.0, False)):
        R_leader = drake_rotation(np.radians(angle) * axis) @ R_follower
        leader = (np.zeros(3), R_leader, np.zeros(6), np.zeros(6))
        if allowed:
            follower_acceleration(leader, follower, np.eye(6), np.eye(6), np.eye(6))
        else:
            with pytest.raises(OrientationErrorTooLarge, match=f"{angle:.1f}°"):
                follower_acceleration(leader, follower, np.eye(6), np.eye(6), np.eye(6))



def test_the_singular_L_path_on_its_own():
    """The test above meets the 60° guard first (its message mentions 90° too), so the law's own
    singular-L branch is tested here: the compiled solve of L x = b is exact just below 90°, and
    the error for its status names L at the angle, not the guard."""
    from drake_coop.math.impedance import LAW_L_SINGULAR, law_failure

    rhs = np.array([0.3, -0.2, 0.1])
    for angle in (89.0, 45.0):
        Q = drake_rotation(np.radians(angle) * np.array([1.0, 0.0, 0.0]))
        out = np.empty(3)
        assert solve_L(Q, float(np.trace(Q)), rhs, out)
        L = 0.5 * (np.trace(Q) * np.eye(3) - Q.T)
        np.testing.assert_allclose(L @ out, rhs, atol=1e-12)
    error = law_failure(LAW_L_SINGULAR, drake_rotation([0.5 * np.pi, 0.0, 0.0]), np.eye(3))
    assert "the angle/axis matrix L is singular at an orientation error of 90.0°" in str(error)
    assert "60" not in str(error)
