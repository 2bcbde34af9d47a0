"""Angle/axis orientation error on SO(3) for the task-space motion controller.

Heck et al. (2013), Sec. III, write the orientation part of the tracking
error and of the control input (7) with the angle/axis quantities

* ``skew``                     Λ(z), the cross-product matrix (used in (2), (9));
* ``orientation_error``        ξ, eq. (8) (and ξ̃ of eq. (13));
* ``angle_axis_L``             L, eq. (9) (and L̃ of eq. (15));
* ``angle_axis_L_dot``         dL/dt, which appears in eq. (7);
* ``angle_axis_L_is_regular``  the condition under which L⁻¹ in (7) exists.

Conventions: every vector is expressed in the world frame, and a rotation
matrix R = [n s a] has columns n, s, a (its frame's x, y, z axes in world).
Angular velocities are world-frame, so Ṙ = Λ(ω) R, i.e. ṅ = ω × n etc.

The paper's cross-product sums have closed forms in Q = R_ref Rᵀ, the
rotation that carries R onto R_ref, measured in world (R_ref = Q R). Write
Q = Rot(k, θ) with θ ∈ [0, π]. From a × b = vee(b aᵀ − a bᵀ) and
Λ(a) Λ(b) = b aᵀ − (aᵀb) I:

    ξ = ½ vee(Q − Qᵀ) = sin(θ) k,
    L = ½ (tr(Q) I − Qᵀ),
    dξ/dt = Lᵀ ω_ref − L ω.

The last identity is what eq. (7) needs: the paper prints K_v ξ there, but
the damping term must act on dξ/dt. Since Q is normal, so is L, and its
singular values are cos θ, cos(θ/2), cos(θ/2); det(L) = ½ cos θ (1 + cos θ).
"""

import numpy as np

from drake_coop.jit import kernel


def skew(z):
    """Return the skew-symmetric cross-product matrix Λ(z), so Λ(a) b = a × b.

    Λ(z) is the paper's notation for the skew-symmetric matrix of a vector
    (Sec. II-A, eq. (2)); Λ(z)ᵀ = −Λ(z).

    Args:
        z: 3-vector.

    Returns:
        (3, 3) float64 array.
    """
    x, y, w = z
    matrix = np.zeros((3, 3))
    matrix[0, 1] = -w
    matrix[0, 2] = y
    matrix[1, 0] = w
    matrix[1, 2] = -x
    matrix[2, 0] = -y
    matrix[2, 1] = x
    return matrix


def orientation_error(R, R_ref):
    """Return the angle/axis orientation error ξ of R_ref relative to R, eq. (8).

    ξ = ½ (n × n_r + s × s_r + a × a_r), with R = [n s a] the actual and
    R_ref = [n_r s_r a_r] the reference orientation. Equivalently
    ξ = sin(θ) k, where R_ref Rᵀ = Rot(k, θ), θ ∈ [0, π], is the rotation,
    expressed in world, that carries R onto R_ref. ξ vanishes both for
    θ = 0 and θ = π, so it is a usable error only for θ < π/2.

    Args:
        R: (3, 3) actual rotation matrix.
        R_ref: (3, 3) reference rotation matrix.

    Returns:
        (3,) float64 array ξ.
    """
    Q = R_ref @ R.T
    return 0.5 * np.array([Q[2, 1] - Q[1, 2], Q[0, 2] - Q[2, 0], Q[1, 0] - Q[0, 1]])


def angle_axis_L(R, R_ref):
    """Return the angle/axis matrix L of eq. (9).

    L = −½ (Λ(n_r) Λ(n) + Λ(s_r) Λ(s) + Λ(a_r) Λ(a)) = ½ (tr(Q) I − Qᵀ) with
    Q = R_ref Rᵀ. It maps angular velocities to the rate of the orientation
    error: dξ/dt = Lᵀ ω_ref − L ω. L(R, R) = I.

    Args:
        R: (3, 3) actual rotation matrix [n s a].
        R_ref: (3, 3) reference rotation matrix [n_r s_r a_r].

    Returns:
        (3, 3) float64 array L.
    """
    Q_transpose = R @ R_ref.T
    L = -0.5 * Q_transpose
    L.flat[::4] += 0.5 * np.trace(Q_transpose)  # flat[::4] is the diagonal.
    return L


def angle_axis_L_dot(R, R_ref, omega, omega_ref):
    """Return dL/dt, the time derivative of L (eq. (9)) used in eq. (7).

    With Q = R_ref Rᵀ and world-frame angular velocities, Ṙ = Λ(ω) R and
    Ṙ_ref = Λ(ω_ref) R_ref give Q̇ = Λ(ω_ref) Q − Q Λ(ω), and
    dL/dt = ½ (tr(Q̇) I − Q̇ᵀ).

    Args:
        R: (3, 3) actual rotation matrix.
        R_ref: (3, 3) reference rotation matrix.
        omega: (3,) angular velocity ω of R, in world.
        omega_ref: (3,) angular velocity ω_ref of R_ref, in world.

    Returns:
        (3, 3) float64 array dL/dt.
    """
    Q = R_ref @ R.T
    Q_dot = skew(omega_ref) @ Q - Q @ skew(omega)
    L_dot = -0.5 * Q_dot.T
    L_dot.flat[::4] += 0.5 * np.trace(Q_dot)
    return L_dot


def angle_axis_L_is_regular(R, R_ref, min_cos_angle=0.0):
    """Return True iff cos θ > min_cos_angle, where R_ref Rᵀ = Rot(k, θ).

    With the default ``min_cos_angle = 0`` this is θ < π/2, which is exactly
    where L of eq. (9) is nonsingular with det(L) > 0; the smallest singular
    value of L is then cos θ, so a positive ``min_cos_angle`` bounds
    ‖L⁻¹‖₂ ≤ 1 / min_cos_angle. Here cos θ = (tr(Rᵀ R_ref) − 1) / 2.

    The paper (Sec. III, after eq. (9)) states nᵀn_r, sᵀs_r, aᵀa_r > 0 as the
    condition for a nonsingular L. That condition follows from θ < π/2 but
    does not imply it: for θ = π/2 about k = (1, 1, 1)/√3 all three products
    equal 1/3 while L is singular. This predicate therefore tests θ directly.

    Args:
        R: (3, 3) actual rotation matrix.
        R_ref: (3, 3) reference rotation matrix.
        min_cos_angle: margin in [0, 1).

    Returns:
        bool.
    """
    # np.vdot of two matrices is the sum of elementwise products, tr(Rᵀ R_ref).
    return bool(0.5 * (np.vdot(R, R_ref) - 1.0) > min_cos_angle)


@kernel
def cross3(a, b):
    """a × b of two 3-vectors (compiled, for the per-tick kernels; np.cross costs ~10 µs)."""
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


@kernel
def rotate(R, v):
    """R v for a 3 x 3 R and a 3-vector v (compiled)."""
    out = np.empty(3)
    for i in range(3):
        out[i] = R[i, 0] * v[0] + R[i, 1] * v[1] + R[i, 2] * v[2]
    return out


@kernel
def rotate_transposed(R, v):
    """Rᵀ v for a 3 x 3 R and a 3-vector v (compiled)."""
    out = np.empty(3)
    for j in range(3):
        out[j] = R[0, j] * v[0] + R[1, j] * v[1] + R[2, j] * v[2]
    return out


@kernel
def rotate_by_motion(motion, v):
    """R v for the rotation R of a motion 24-vector (entries 3..11, row-major; compiled)."""
    out = np.empty(3)
    for i in range(3):
        out[i] = motion[3 + 3 * i] * v[0] + motion[4 + 3 * i] * v[1] + motion[5 + 3 * i] * v[2]
    return out
