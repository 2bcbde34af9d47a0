"""Rigid-grasp kinematics and the motion-inducing/internal wrench split.

Heck et al. (2013), Sec. II, relate n end-effectors that rigidly grasp one
object to the object itself:

* ``object_jacobian`` / ``stacked_object_jacobian``: J_oi, eq. (2), and the
  stacked J_o = [J_o1; ...; J_on] of Sec. II-B;
* ``net_object_wrench``: h_o = J_oᵀ h, the right-hand side of eq. (5);
* ``split_wrenches``: h = h_M + h_I into motion-inducing and internal
  wrenches, Sec. II-C;
* ``grasp_sticks``, ``end_effector_motion``, ``object_motion``: the object
  kinematics of a rigid grasp, in Drake's own types.

Conventions: every vector is expressed in the world frame W. Six-vectors
use the PAPER ORDER: a twist is [v; ω] (translational velocity of a frame's
origin, then angular velocity) and a wrench is [f; μ] (force, then moment).
Drake's SpatialVelocity and SpatialForce use the opposite order, [ω; v] and
[τ; f]; convert with the ``*_from_*`` functions below. h_i is the
wrench that end-effector i exerts on the object, applied at the origin of
the end-effector frame E_i (the grasp point), and h = [h_1; ...; h_n]. The
virtual stick p_i is the vector from E_i's origin to the object frame O's
origin, p_i = p_WO − p_WE_i; for a rigid grasp it is constant in O and E_i
(the paper's p_i = R_i p_i^1).
Drake monogram notation: X_AB is the pose of frame B in A, p_AB_W the
position of B's origin relative to A's, expressed in W, and V_WB, A_WB the
spatial velocity and acceleration of frame B in W, expressed in W.
"""

import numpy as np
from pydrake.multibody.math import SpatialForce, SpatialVelocity

from drake_coop.jit import kernel
from drake_coop.so3 import cross3, skew


def object_jacobian(stick):
    """Return the object Jacobian J_oi(p_i) of eq. (2).

    J_oi = [[I₃, Λ(p_i)], [O₃, I₃]] maps the object twist [v_o; ω_o] to the
    twist [v_i; ω_i] of end-effector i: ω_i = ω_o and
    v_i = v_o + ω_o × (p_WE_i − p_WO) = v_o + Λ(p_i) ω_o.
    J_oi is always invertible (det = 1). The paper calls it positive
    definite, but its symmetric part has smallest eigenvalue 1 − |p_i|/2, so
    that holds only for |p_i| < 2 (in metres).

    Args:
        stick: (3,) virtual stick p_i.

    Returns:
        (6, 6) float64 array.
    """
    jacobian = np.eye(6)
    jacobian[:3, 3:] = skew(stick)
    return jacobian


def stacked_object_jacobian(sticks):
    """Return the stacked object Jacobian J_o(p) = [J_o1; ...; J_on], Sec. II-B.

    Args:
        sticks: (n, 3) virtual sticks p_1, ..., p_n.

    Returns:
        (6n, 6) float64 array.
    """
    sticks = _as_sticks(sticks)
    jacobian = np.zeros((len(sticks), 6, 6))
    jacobian[:, np.arange(6), np.arange(6)] = 1.0
    for block, stick in zip(jacobian, sticks, strict=True):
        block[:3, 3:] = skew(stick)
    return jacobian.reshape(-1, 6)


def net_object_wrench(wrenches, sticks):
    """Return h_o = J_oᵀ h, the net wrench on the object about its origin.

    This is the wrench h_o = [f_o; μ_o] on the right of eq. (5), computed
    from the end-effector wrenches h without forming J_o:
    f_o = Σ f_i and μ_o = Σ (μ_i − p_i × f_i).

    Args:
        wrenches: (6n,) stacked end-effector wrenches h = [h_1; ...; h_n].
        sticks: (n, 3) virtual sticks.

    Returns:
        (6,) float64 array h_o.
    """
    sticks = _as_sticks(sticks)
    return _net_object_wrench(_per_arm(wrenches, len(sticks)), sticks)


def split_wrenches(wrenches, sticks):
    """Split h into motion-inducing h_M and internal h_I wrenches, Sec. II-C.

    h_M = (J_oᵀ)^# J_oᵀ h and h_I = h − h_M. The paper leaves the
    generalized inverse (J_oᵀ)^# open; this uses the Moore–Penrose inverse
    (J_oᵀ)⁺ = J_o (J_oᵀ J_o)⁻¹. Then h_M is the orthogonal projection of h onto
    range(J_o): the minimum-norm stacked wrench that produces the same net
    object wrench h_o, while h_I lies in null(J_oᵀ), is orthogonal to h_M and
    produces no net wrench. The Euclidean norm adds N² and (N·m)², so the
    split depends on the length unit (metres here); a weighted generalized
    inverse would give another, equally consistent split.

    J_oᵀ J_o = Σ J_oiᵀ J_oi has the closed form
    [[n I, Λ(Σ p_i)], [−Λ(Σ p_i), Σ (I + |p_i|² I − p_i p_iᵀ)]], which is
    positive definite for every grasp, so only a 3x3 solve (of its Schur
    complement) is needed.

    Args:
        wrenches: (6n,) stacked end-effector wrenches h.
        sticks: (n, 3) virtual sticks.

    Returns:
        (motion_inducing_wrenches, internal_wrenches): two (6n,) float64
        arrays h_M and h_I.
    """
    sticks = np.ascontiguousarray(_as_sticks(sticks))
    wrenches = np.ascontiguousarray(_per_arm(wrenches, len(sticks)).reshape(-1))
    motion_inducing, internal = np.empty_like(wrenches), np.empty_like(wrenches)
    split_wrenches_into(wrenches, sticks, motion_inducing, internal, np.empty(6))
    return motion_inducing, internal


@kernel
def split_wrenches_into(wrenches, sticks, motion_inducing, internal, net):
    """:func:`split_wrenches`' kernel: h_M, h_I (6n each) and h_o = J_oᵀ h (6) into the arrays.

    Solves (J_oᵀ J_o) c = h_o by its Schur complement: with s = Σ p_i and
    C = Σ (I + |p_i|² I − p_i p_iᵀ), the blocks give c_f = (f_o − Λ(s) c_μ) / n and
    (C + Λ(s)Λ(s) / n) c_μ = μ_o + Λ(s) f_o / n (using Λ(s)ᵀ = −Λ(s)); then h_M = J_o c, arm i
    getting [c_f + p_i × c_μ; c_μ].
    """
    count = sticks.shape[0]
    net[:] = 0.0
    stick_sum = np.zeros(3)
    schur = np.zeros((3, 3))
    squared_norms = 0.0
    for i in range(count):
        p = sticks[i]
        f = wrenches[6 * i:6 * i + 3]
        for k in range(3):
            net[k] += f[k]
            net[3 + k] += wrenches[6 * i + 3 + k]
            stick_sum[k] += p[k]
            squared_norms += p[k] * p[k]
            for m in range(3):
                schur[k, m] -= p[k] * p[m]
        net[3] -= p[1] * f[2] - p[2] * f[1]  # μ_o = Σ (μ_i − p_i × f_i)
        net[4] -= p[2] * f[0] - p[0] * f[2]
        net[5] -= p[0] * f[1] - p[1] * f[0]
    # Λ(s)Λ(s) = s sᵀ − |s|² I
    sum_squared = stick_sum[0] ** 2 + stick_sum[1] ** 2 + stick_sum[2] ** 2
    for k in range(3):
        for m in range(3):
            schur[k, m] += stick_sum[k] * stick_sum[m] / count
        schur[k, k] += count + squared_norms - sum_squared / count
    s_x_f = cross3(stick_sum, net[0:3])
    rhs = np.empty(3)
    for k in range(3):
        rhs[k] = net[3 + k] + s_x_f[k] / count
    moment = _solve3(schur, rhs)
    s_x_moment = cross3(stick_sum, moment)
    for i in range(count):
        p_x_moment = cross3(sticks[i], moment)
        for k in range(3):
            force = (net[k] - s_x_moment[k]) / count + p_x_moment[k]
            motion_inducing[6 * i + k] = force
            motion_inducing[6 * i + 3 + k] = moment[k]
            internal[6 * i + k] = wrenches[6 * i + k] - force
            internal[6 * i + 3 + k] = wrenches[6 * i + 3 + k] - moment[k]


@kernel
def _solve3(A, b):
    """A x = b for a regular 3 x 3 A, by Cramer's rule."""
    c00 = A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1]
    c01 = A[1, 2] * A[2, 0] - A[1, 0] * A[2, 2]
    c02 = A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]
    determinant = A[0, 0] * c00 + A[0, 1] * c01 + A[0, 2] * c02
    x = np.empty(3)
    x[0] = (b[0] * c00 + b[1] * (A[0, 2] * A[2, 1] - A[0, 1] * A[2, 2])
            + b[2] * (A[0, 1] * A[1, 2] - A[0, 2] * A[1, 1])) / determinant
    x[1] = (b[0] * c01 + b[1] * (A[0, 0] * A[2, 2] - A[0, 2] * A[2, 0])
            + b[2] * (A[0, 2] * A[1, 0] - A[0, 0] * A[1, 2])) / determinant
    x[2] = (b[0] * c02 + b[1] * (A[0, 1] * A[2, 0] - A[0, 0] * A[2, 1])
            + b[2] * (A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0])) / determinant
    return x


def twist_from_spatial_velocity(V):
    """Return the twist [v; ω] (paper order, eq. (1)) of a Drake SpatialVelocity.

    Args:
        V: pydrake.multibody.math.SpatialVelocity, coefficients [ω; v].

    Returns:
        (6,) float64 array [v; ω].
    """
    return np.concatenate((V.translational(), V.rotational()))


def spatial_velocity_from_twist(twist):
    """Return the Drake SpatialVelocity of a paper-order twist [v; ω].

    Args:
        twist: (6,) array [v; ω].

    Returns:
        pydrake.multibody.math.SpatialVelocity.
    """
    return SpatialVelocity(w=twist[3:], v=twist[:3])


def wrench_from_spatial_force(F):
    """Return the wrench [f; μ] (paper order, h_i of eq. (3)) of a SpatialForce.

    Args:
        F: pydrake.multibody.math.SpatialForce, coefficients [τ; f].

    Returns:
        (6,) float64 array [f; μ].
    """
    return np.concatenate((F.translational(), F.rotational()))


def spatial_force_from_wrench(wrench):
    """Return the Drake SpatialForce of a paper-order wrench [f; μ].

    Args:
        wrench: (6,) array [f; μ].

    Returns:
        pydrake.multibody.math.SpatialForce.
    """
    return SpatialForce(tau=wrench[3:], f=wrench[:3])


def grasp_sticks(X_WO, X_OEs):
    """Return the virtual sticks p_i = p_WO − p_WE_i of eq. (2) for a grasp.

    Args:
        X_WO: RigidTransform, pose of the object frame O in world.
        X_OEs: sequence of n RigidTransforms, pose of each end-effector frame
            E_i in O (constant for a rigid grasp).

    Returns:
        (n, 3) float64 array whose row i is p_i = −R_WO p_OE_i.
    """
    p_OEs = np.array([X_OE.translation() for X_OE in X_OEs]).reshape(-1, 3)
    return -(p_OEs @ X_WO.rotation().matrix().T)


def end_effector_motion(X_WO, V_WO, A_WO, X_OE):
    """Return the motion of an end-effector frame E rigidly fixed to object O.

    This is the object kinematics of Sec. II-A at pose, velocity (eq. (2))
    and acceleration level: X_WE = X_WO X_OE, and with r = p_WE − p_WO,
    v_E = v_O + ω × r, a_E = a_O + α × r + ω × (ω × r), while E and O share
    ω and α.

    Args:
        X_WO: RigidTransform, pose of O in world.
        V_WO: SpatialVelocity of O in world.
        A_WO: SpatialAcceleration of O in world.
        X_OE: RigidTransform, pose of E in O.

    Returns:
        (X_WE, V_WE, A_WE): RigidTransform, SpatialVelocity and
        SpatialAcceleration of E (of its origin) in world.
    """
    X_WE = X_WO @ X_OE
    p_OE_W = X_WE.translation() - X_WO.translation()
    return X_WE, V_WO.Shift(p_OE_W), A_WO.Shift(p_OE_W, V_WO.rotational())


def object_motion(X_WE, V_WE, A_WE, X_OE):
    """Return the motion of object O from that of a rigidly attached frame E.

    The inverse of ``end_effector_motion``.

    Args:
        X_WE: RigidTransform, pose of E in world.
        V_WE: SpatialVelocity of E in world.
        A_WE: SpatialAcceleration of E in world.
        X_OE: RigidTransform, pose of E in O.

    Returns:
        (X_WO, V_WO, A_WO): RigidTransform, SpatialVelocity and
        SpatialAcceleration of O (of its origin) in world.
    """
    X_WO = X_WE @ X_OE.inverse()
    p_EO_W = X_WO.translation() - X_WE.translation()
    return X_WO, V_WE.Shift(p_EO_W), A_WE.Shift(p_EO_W, V_WE.rotational())


def _as_sticks(sticks):
    """Return sticks as an (n, 3) float64 array, n >= 1."""
    sticks = np.asarray(sticks, dtype=np.float64)
    if sticks.ndim != 2 or sticks.shape[1] != 3 or len(sticks) == 0:
        raise ValueError(f"sticks must have shape (n, 3), n >= 1; got {sticks.shape}")
    return sticks


def _per_arm(wrenches, count):
    """Return stacked (6n,) wrenches as an (n, 6) view, one row per arm."""
    wrenches = np.asarray(wrenches, dtype=np.float64)
    if wrenches.shape != (6 * count,):
        raise ValueError(f"wrenches must have shape ({6 * count},); got {wrenches.shape}")
    return wrenches.reshape(count, 6)


def _net_object_wrench(per_arm, sticks):
    """Return h_o from (n, 6) per-arm wrenches and (n, 3) sticks."""
    forces = per_arm[:, :3]
    net = np.empty(6)
    net[:3] = forces.sum(axis=0)
    net[3:] = per_arm[:, 3:].sum(axis=0) - _sum_of_cross_products(sticks, forces)
    return net


def _sum_of_cross_products(a, b):
    """Return Σ_i a_i × b_i for (n, 3) arrays a, b.

    Uses a × b = vee(b aᵀ − a bᵀ): one 3x3 product instead of np.cross.
    """
    outer_sum = b.T @ a
    return np.array(
        [
            outer_sum[2, 1] - outer_sum[1, 2],
            outer_sum[0, 2] - outer_sum[2, 0],
            outer_sum[1, 0] - outer_sum[0, 1],
        ]
    )
