"""Test oracles: literal implementations of the paper's formulas, independent of the package's.

The package keeps one implementation of each law (compiled where it runs per tick); tests check
it against these, written as the paper prints them (numpy, or Drake's own types where Drake
computes the quantity itself). Nothing here is imported by the package, and nothing here uses the
package's layout constants or kernels: an oracle that shared them would share their mistakes.

* SO(3), Heck et al. (2013) Sec. III: :func:`cross_matrix` Λ(z), :func:`orientation_error_oracle`
  ξ of eq. (8), :func:`angle_axis_L` L of eq. (9) and :func:`angle_axis_L_dot` its rate,
  :func:`angle_axis_L_is_regular` the condition for L⁻¹ in eq. (7), :func:`pose_error` e of
  eqs. (8), (13), (17);
* the rigid grasp, Sec. II: :func:`grasp_sticks` p_i, :func:`stacked_object_jacobian` J_o,
  :func:`net_object_wrench` h_o = J_oᵀ h, :func:`end_effector_motion` and its inverse
  :func:`object_motion` (with Drake's SpatialVelocity/SpatialAcceleration);
* the order conventions: :func:`twist_of`, :func:`wrench_of` (Drake's [ω; v], [τ; f] ->
  the paper's [v; ω], [f; μ]) and back, :func:`spatial_velocity_of`, :func:`spatial_force_of`;
* the environment model (19): :func:`penetration`; the hybrid selection of Raibert & Craig:
  :func:`selection_matrices`;
* logged signals: :func:`ball_rotations`.
"""

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RotationMatrix
from pydrake.multibody.math import SpatialForce, SpatialVelocity

# --- SO(3), Sec. III --------------------------------------------------------------------------


def cross_matrix(z) -> np.ndarray:
    """Λ(z), so that Λ(a) b = a × b (Sec. II-A)."""
    return np.array([[0.0, -z[2], z[1]], [z[2], 0.0, -z[0]], [-z[1], z[0], 0.0]])


def orientation_error_oracle(R, R_ref) -> np.ndarray:
    """ξ of eq. (8), literally: ½ (n × n_r + s × s_r + a × a_r), with R = [n s a] and
    R_ref = [n_r s_r a_r]."""
    return 0.5 * sum(np.cross(R[:, k], R_ref[:, k]) for k in range(3))


def angle_axis_L(R, R_ref) -> np.ndarray:
    """L of eq. (9), literally: −½ (Λ(n_r) Λ(n) + Λ(s_r) Λ(s) + Λ(a_r) Λ(a))."""
    return -0.5 * sum(cross_matrix(R_ref[:, k]) @ cross_matrix(R[:, k]) for k in range(3))


def angle_axis_L_dot(R, R_ref, omega, omega_ref) -> np.ndarray:
    """dL/dt of eq. (9) differentiated term by term, with world-frame angular velocities
    (ṅ = ω × n, ṅ_r = ω_ref × n_r, ...): −½ Σ (Λ(ṅ_r) Λ(n) + Λ(n_r) Λ(ṅ))."""
    total = np.zeros((3, 3))
    for k in range(3):
        column, column_ref = R[:, k], R_ref[:, k]
        total += (cross_matrix(np.cross(omega_ref, column_ref)) @ cross_matrix(column)
                  + cross_matrix(column_ref) @ cross_matrix(np.cross(omega, column)))
    return -0.5 * total


def angle_axis_L_is_regular(R, R_ref, min_cos_angle=0.0) -> bool:
    """cos θ > ``min_cos_angle``, R_ref Rᵀ = Rot(k, θ), cos θ = (tr(Rᵀ R_ref) − 1) / 2.

    With the default 0 this is θ < π/2, where L of eq. (9) is regular (its smallest singular
    value is cos θ). The paper's condition nᵀn_r, sᵀs_r, aᵀa_r > 0 follows from it, but does not
    imply it.
    """
    return bool(0.5 * (np.trace(R.T @ R_ref) - 1.0) > min_cos_angle)


def pose_error(p_follower, R_follower, p_leader, R_leader) -> np.ndarray:
    """e = [p_l − p_f; ξ(R_f, R_l)] (6,), the pose error of eqs. (8), (13), (17)."""
    return np.concatenate((np.asarray(p_leader) - np.asarray(p_follower),
                           orientation_error_oracle(R_follower, R_leader)))


# --- the rigid grasp, Sec. II -----------------------------------------------------------------


def grasp_sticks(X_WO, X_OEs) -> np.ndarray:
    """p_i = p_WO − p_WE_i (n, 3) of eq. (2), X_WE_i = X_WO X_OE_i (Drake's RigidTransforms)."""
    return np.array([X_WO.translation() - (X_WO @ X_OE).translation() for X_OE in X_OEs])


def stacked_object_jacobian(sticks) -> np.ndarray:
    """J_o = [J_o1; ...; J_on] (6n x 6), J_oi = [[I, Λ(p_i)], [0, I]] of eq. (2)."""
    return np.vstack([np.block([[np.eye(3), cross_matrix(p)], [np.zeros((3, 3)), np.eye(3)]])
                      for p in np.asarray(sticks)])


def net_object_wrench(wrenches, sticks) -> np.ndarray:
    """h_o = J_oᵀ h = [Σ f_i; Σ (μ_i − p_i × f_i)] (6,), the right-hand side of eq. (5)."""
    force, moment = np.zeros(3), np.zeros(3)
    for h_i, p_i in zip(np.reshape(wrenches, (-1, 6)), np.asarray(sticks), strict=True):
        force += h_i[:3]
        moment += h_i[3:] - np.cross(p_i, h_i[:3])
    return np.concatenate((force, moment))


def end_effector_motion(X_WO, V_WO, A_WO, X_OE):
    """(X_WE, V_WE, A_WE) of a frame E fixed to O at X_OE: X_WE = X_WO X_OE, and Drake's shift
    of the spatial velocity and acceleration to E's origin (v_E = v_O + ω × r,
    a_E = a_O + α × r + ω × (ω × r), r = p_WE − p_WO)."""
    X_WE = X_WO @ X_OE
    p_OE_W = X_WE.translation() - X_WO.translation()
    return X_WE, V_WO.Shift(p_OE_W), A_WO.Shift(p_OE_W, V_WO.rotational())


def object_motion(X_WE, V_WE, A_WE, X_OE):
    """(X_WO, V_WO, A_WO) of O from the motion of a frame E fixed to it at X_OE: the inverse of
    :func:`end_effector_motion`."""
    X_WO = X_WE @ X_OE.inverse()
    p_EO_W = X_WO.translation() - X_WE.translation()
    return X_WO, V_WE.Shift(p_EO_W), A_WE.Shift(p_EO_W, V_WE.rotational())


# --- the order conventions --------------------------------------------------------------------


def twist_of(V) -> np.ndarray:
    """[v; ω] (paper order, eq. (1)) of a Drake SpatialVelocity (or SpatialAcceleration: [a; α])."""
    return np.concatenate((V.translational(), V.rotational()))


def wrench_of(F) -> np.ndarray:
    """[f; μ] (paper order, h_i of eq. (3)) of a Drake SpatialForce."""
    return np.concatenate((F.translational(), F.rotational()))


def spatial_velocity_of(twist) -> SpatialVelocity:
    """The Drake SpatialVelocity of a paper-order twist [v; ω]."""
    return SpatialVelocity(w=twist[3:], v=twist[:3])


def spatial_force_of(wrench) -> SpatialForce:
    """The Drake SpatialForce of a paper-order wrench [f; μ]."""
    return SpatialForce(tau=wrench[3:], f=wrench[:3])


# --- the environment and the hybrid selection -------------------------------------------------


def penetration(environment, position) -> float:
    """How far (m) the object origin is past first touch, into the environment of model (19):
    n · (x_env − x)."""
    return float(np.dot(environment.normal, np.asarray(environment.touch_position) - position))


def selection_matrices(normal) -> tuple[np.ndarray, np.ndarray]:
    """(Σ, I − Σ) of the unit ``normal`` n (3): Σ = n nᵀ selects the force-controlled direction,
    I − Σ the position-controlled ones (Raibert & Craig 1981)."""
    n = np.asarray(normal, dtype=float)
    selection = np.outer(n, n)
    return selection, np.eye(3) - selection


# --- logged signals ---------------------------------------------------------------------------


def ball_rotations(ball_state: np.ndarray) -> np.ndarray:
    """R_WO (N, 3, 3) of logged ball states [quaternion wxyz; p; ω; v] (Drake's order)."""
    return np.array([RotationMatrix(Quaternion(q / np.linalg.norm(q))).matrix()
                     for q in ball_state[:, :4]])
