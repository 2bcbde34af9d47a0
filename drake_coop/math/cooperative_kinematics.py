"""Rigid-grasp kinematics and the motion-inducing/internal wrench split.

Heck et al. (2013), Sec. II, relate n end-effectors that rigidly grasp one
object to the object itself:

* ``object_jacobian``: J_oi, eq. (2) (the stacked J_o = [J_o1; ...; J_on] of
  Sec. II-B is never formed: the split below works in closed form);
* ``split_wrenches`` (its kernel ``split_wrenches_into``): h = h_M + h_I into
  motion-inducing and internal wrenches, Sec. II-C, and h_o = J_oᵀ h, the
  right-hand side of eq. (5).

(The object kinematics of a rigid grasp at pose, velocity and acceleration
level are the kernel of :class:`~drake_coop.systems.ObjectToEndEffectors`;
the tests check it against Drake's own rigid-body kinematics.)

Conventions: every vector is expressed in the world frame W. Six-vectors
use the PAPER ORDER: a twist is [v; ω] (translational velocity of a frame's
origin, then angular velocity) and a wrench is [f; μ] (force, then moment).
Drake's SpatialVelocity and SpatialForce use the opposite order, [ω; v] and
[τ; f]; :mod:`drake_coop.math.spatial` names both and converts. h_i is the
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

from drake_coop.math.jit import as_vector, kernel
from drake_coop.math.so3 import cross3, rotate_by_motion, skew
from drake_coop.math.spatial import ANG, ANGULAR, LIN, LINEAR, SPATIAL_SIZE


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
    jacobian = np.eye(SPATIAL_SIZE)
    jacobian[LINEAR, ANGULAR] = skew(stick)
    return jacobian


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
    split_wrenches_into(wrenches, sticks, motion_inducing, internal, np.empty(SPATIAL_SIZE))
    return motion_inducing, internal


def squeeze_shares(sticks) -> np.ndarray:
    """How much of a squeeze each hand can exert (n,): the norm of the internal part h_Ii of a
    unit push along each virtual stick (towards the object's centre, all hands at once).

    1 for opposed grasps (the paper's two hands, three at 120°); it falls as hands come
    together, 0 for two hands at one point (their pushes are all motion-inducing).
    """
    sticks = np.asarray(_as_sticks(sticks), dtype=float)
    pushes = np.zeros((len(sticks), SPATIAL_SIZE))
    pushes[:, LINEAR] = sticks / np.linalg.norm(sticks, axis=1, keepdims=True)
    _, internal = split_wrenches(pushes.reshape(-1), sticks)
    return np.linalg.norm(internal.reshape(-1, SPATIAL_SIZE)[:, LINEAR], axis=1)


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
        base = SPATIAL_SIZE * i  # arm i's wrench [f_i; μ_i]
        f = wrenches[base + LIN:base + LIN + 3]
        for k in range(3):
            net[LIN + k] += f[k]
            net[ANG + k] += wrenches[base + ANG + k]
            stick_sum[k] += p[k]
            squared_norms += p[k] * p[k]
            for m in range(3):
                schur[k, m] -= p[k] * p[m]
        net[ANG] -= p[1] * f[2] - p[2] * f[1]  # μ_o = Σ (μ_i − p_i × f_i)
        net[ANG + 1] -= p[2] * f[0] - p[0] * f[2]
        net[ANG + 2] -= p[0] * f[1] - p[1] * f[0]
    # Λ(s)Λ(s) = s sᵀ − |s|² I
    sum_squared = stick_sum[0] ** 2 + stick_sum[1] ** 2 + stick_sum[2] ** 2
    for k in range(3):
        for m in range(3):
            schur[k, m] += stick_sum[k] * stick_sum[m] / count
        schur[k, k] += count + squared_norms - sum_squared / count
    s_x_f = cross3(stick_sum, net[LINEAR])
    rhs = np.empty(3)
    for k in range(3):
        rhs[k] = net[ANG + k] + s_x_f[k] / count
    moment = _solve3(schur, rhs)
    s_x_moment = cross3(stick_sum, moment)
    for i in range(count):
        p_x_moment = cross3(sticks[i], moment)
        base = SPATIAL_SIZE * i
        for k in range(3):
            force = (net[LIN + k] - s_x_moment[k]) / count + p_x_moment[k]
            motion_inducing[base + LIN + k] = force
            motion_inducing[base + ANG + k] = moment[k]
            internal[base + LIN + k] = wrenches[base + LIN + k] - force
            internal[base + ANG + k] = wrenches[base + ANG + k] - moment[k]


def distribute_object_wrench(object_motion, object_wrench, internal_wrenches,
                             grasp_points) -> np.ndarray:
    """h_d = (J_oᵀ)⁺ h_o + (I − (J_oᵀ)⁺ J_oᵀ) h_Id (6n): the object wrench ``object_wrench`` h_o
    (6, at the object's origin, world) shared among the hands by the Moore–Penrose inverse of
    :func:`split_wrenches`, plus the internal part of ``internal_wrenches`` h_Id (6n); J_o with
    the sticks −R_o p_OE_i of the object motion's (24) rotation and the (n, 3) ``grasp_points``
    p_OE_i (the grasp points in the object frame)."""
    points = np.ascontiguousarray(grasp_points, dtype=np.float64).reshape(-1, 3)
    out = np.empty(SPATIAL_SIZE * len(points))
    distribute_object_wrench_into(as_vector(object_motion), as_vector(object_wrench),
                                  as_vector(internal_wrenches), points, out,
                                  np.empty((3, SPATIAL_SIZE * len(points))))
    return out


@kernel
def object_wrench_shares_into(motion, object_wrench, grasp_points, sticks, out, scratch):
    """(J_oᵀ)⁺ h_o into ``out`` (6n), the sticks p_i = −R_o p_OE_i into ``sticks`` (n, 3);
    ``scratch`` is (2, 6n).

    The motion-inducing part of a stacked wrench whose net wrench is h_o (h_o at the first
    hand, [f_o; μ_o + p_1 × f_o]) is (J_oᵀ)⁺ J_oᵀ of it, (J_oᵀ)⁺ h_o
    (:func:`split_wrenches_into`)."""
    for i in range(grasp_points.shape[0]):
        point = rotate_by_motion(motion, grasp_points[i])
        for k in range(3):
            sticks[i, k] = -point[k]
    carrier = scratch[0]
    carrier[:] = 0.0
    moment = cross3(sticks[0], object_wrench[LINEAR])
    for k in range(3):
        carrier[LIN + k] = object_wrench[LIN + k]
        carrier[ANG + k] = object_wrench[ANG + k] + moment[k]
    split_wrenches_into(carrier, sticks, out, scratch[1], np.empty(SPATIAL_SIZE))


@kernel
def distribute_object_wrench_into(motion, object_wrench, internal, grasp_points, out, scratch):
    """:func:`distribute_object_wrench`'s kernel, into ``out`` (6n); ``scratch`` is (3, 6n)."""
    sticks = np.empty((grasp_points.shape[0], 3))
    motion_inducing = scratch[2]
    object_wrench_shares_into(motion, object_wrench, grasp_points, sticks, motion_inducing,
                              scratch[:2])
    internal_part = scratch[1]
    split_wrenches_into(internal, sticks, out, internal_part, np.empty(SPATIAL_SIZE))
    for j in range(out.shape[0]):
        out[j] = motion_inducing[j] + internal_part[j]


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


def _as_sticks(sticks):
    """Return sticks as an (n, 3) float64 array, n >= 1."""
    sticks = np.asarray(sticks, dtype=np.float64)
    if sticks.ndim != 2 or sticks.shape[1] != 3 or len(sticks) == 0:
        raise ValueError(f"sticks must have shape (n, 3), n >= 1; got {sticks.shape}")
    return sticks


def _per_arm(wrenches, count):
    """Return stacked (6n,) wrenches as an (n, 6) view, one row per arm."""
    wrenches = np.asarray(wrenches, dtype=np.float64)
    if wrenches.shape != (SPATIAL_SIZE * count,):
        raise ValueError(f"wrenches must have shape ({SPATIAL_SIZE * count},); got "
                         f"{wrenches.shape}")
    return wrenches.reshape(count, SPATIAL_SIZE)
