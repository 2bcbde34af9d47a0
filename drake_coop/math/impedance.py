"""Second-order error dynamics on poses: the one law behind all three controller stages.

Each stage of the paper makes a *follower* frame track a *leader* frame with linear second-order
error dynamics, the orientation error being the angle/axis error ξ of eq. (8):

    D ë + B ė + S e = w,     e = [p_l − p_f; ξ(R_f, R_l)],     ė = [v_l − v_f; Lᵀω_l − L ω_f],

with L = L(R_f, R_l) of eq. (9) (so that ė really is de/dt, see :mod:`drake_coop.math.so3`), and

* the motion controller, eqs. (7), (10): leader x_ir, follower the end-effector x_i,
  D = I, B = K_v, S = K_p, w = 0;
* the internal impedance, eqs. (12)–(15): leader x_id, follower x_ir, w the internal-wrench error
  (ξ̃ and L̃ of (13), (15) are ξ and L with R_ir in place of R_i);
* the external impedance, eqs. (16)–(18): leader x_oc, follower x_od, w the contact-wrench error.

:func:`follower_acceleration` solves this law for the follower's acceleration [a_f; α_f] (and
returns [e; ė], laid out as :data:`ERROR`, :data:`ERROR_RATE` say); :func:`integrate_motion`
advances a follower state by one controller period; :func:`tuned_impedance` is the tuning
guideline of eqs. (22)–(24). The stages run the first two as the compiled kernels
:func:`follower_law` and :func:`integrate_follower` (:mod:`drake_coop.math.jit`), on their port
vectors (:mod:`drake_coop.math.signals`); :func:`rotation_from_rotation_vector` is the exponential
map that :func:`integrate_follower` turns with.
"""

import math

import numpy as np

from drake_coop.errors import NonFiniteSignalError, OrientationErrorTooLarge
from drake_coop.math.jit import as_matrix, as_vector, kernel
from drake_coop.math.signals import (
    ANGULAR_ACCELERATION,
    ANGULAR_VELOCITY,
    FOLLOWER_STATE_SIZE,
    MOTION_A,
    MOTION_P,
    MOTION_R,
    MOTION_V,
    POSITION,
    ROTATION,
    TWIST,
    pack_motion,
)
from drake_coop.math.so3 import cross3, rotate, rotate_transposed
from drake_coop.math.spatial import ANG, ANGULAR, LIN, SPATIAL_SIZE

#: The law's errors [e (6); ė (6)], e = [p_l − p_f; ξ(R_f, R_l)] of eqs. (8), (13), (17) and its
#: rate, both in the paper's order: where e and ė start, and the size.
ERROR, ERROR_RATE, ERRORS_SIZE = 0, SPATIAL_SIZE, 2 * SPATIAL_SIZE


def follower_acceleration(
    leader, follower, inverse_inertia: np.ndarray, damping: np.ndarray,
    stiffness: np.ndarray, wrench: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """[a_f; α_f] that makes e obey D ë + B ė + S e = w (see the module docstring).

    ``leader`` is (p, R, twist, acceleration) and ``follower`` is (p, R, twist) (paper order
    twists [v; ω], accelerations [a; α], R as 3x3 arrays); ``inverse_inertia`` is D⁻¹,
    ``wrench`` is w (default 0). Returns (acceleration (6,) [a_f; α_f], errors (12,) [e; ė]).
    Raises :class:`~drake_coop.errors.OrientationErrorTooLarge` beyond
    MAX_ORIENTATION_ERROR_DEG, :class:`~drake_coop.errors.NonFiniteSignalError` on NaN. The
    stages call the kernel :func:`follower_law` directly, on their port vectors.
    """
    p_l, R_l, twist_l, acceleration_l = leader
    p_f, R_f, twist_f = follower
    leader_vector = pack_motion(p_l, R_l, twist_l, acceleration_l)
    acceleration, errors = np.empty(SPATIAL_SIZE), np.empty(ERRORS_SIZE)
    status = follower_law(
        leader_vector, as_vector(p_f), as_matrix(R_f), as_vector(twist_f),
        as_matrix(inverse_inertia), as_matrix(damping), as_matrix(stiffness),
        np.zeros(SPATIAL_SIZE) if wrench is None else as_vector(wrench), acceleration, errors)
    if status != LAW_OK:
        raise law_failure(status, R_l, R_f)
    return acceleration, errors


#: The largest angle/axis error (deg) the stages accept: L's smallest singular value is cos θ.
MAX_ORIENTATION_ERROR_DEG = 60.0
#: tr Q = 1 + 2 cos θ at that angle (the stages' limit on tr(R_leader R_followerᵀ)).
MIN_TRACE = 1.0 + 2.0 * math.cos(math.radians(MAX_ORIENTATION_ERROR_DEG))
#: :func:`follower_law`'s status codes.
LAW_OK, LAW_ORIENTATION_TOO_LARGE, LAW_L_SINGULAR, LAW_NOT_FINITE = 0, 1, 2, 3


def law_failure(status: int, R_leader, R_follower) -> Exception:
    """The named error for a failed :func:`follower_law`: OrientationErrorTooLarge with the angle
    between the two frames (which the kernel stops before computing), or NonFiniteSignalError.
    The rotations may be given as 3 x 3 arrays or as their 9 entries, row-major."""
    if status == LAW_NOT_FINITE:
        return NonFiniteSignalError(
            "the law's acceleration or errors are not finite (a NaN or infinite input: leader "
            f"rotation {np.ravel(R_leader)}, follower rotation {np.ravel(R_follower)})")
    Q = np.reshape(R_leader, (3, 3)) @ np.reshape(R_follower, (3, 3)).T
    angle = math.degrees(math.acos(max(-1.0, min(1.0, 0.5 * (np.trace(Q) - 1.0)))))
    if status == LAW_L_SINGULAR:
        return OrientationErrorTooLarge(
            f"the angle/axis matrix L is singular at an orientation error of {angle:.1f}°")
    return OrientationErrorTooLarge(
        f"the angle/axis error between leader and follower is {angle:.1f}°, beyond the "
        f"{MAX_ORIENTATION_ERROR_DEG:g}° within which ξ and L of eqs. (8)–(9) are used "
        f"(L is singular at 90°)")


@kernel
def follower_law(leader, p_f, R_f, twist_f, inverse_inertia, damping, stiffness, wrench,
                 acceleration, errors):
    """The law's kernel: writes [a_f; α_f] into ``acceleration`` (6) and [e; ė] into ``errors``.

    ``leader`` is a motion 24-vector (:mod:`drake_coop.math.signals`), the follower p_f (3),
    R_f (3 x 3), twist_f (6); D⁻¹, B, S are 6 x 6, w is 6. Returns LAW_OK, or
    LAW_ORIENTATION_TOO_LARGE (then nothing is written), LAW_L_SINGULAR (unreachable behind the
    60° limit, where det L ≥ 3/8; kept in case the limit is raised) or LAW_NOT_FINITE (a NaN or
    infinity in any input that reached the results).

    Derivation: ë = [a_l − a_f; L̇ᵀω_l + Lᵀα_l − L̇ω_f − L α_f]. With y = D⁻¹(w − B ė − S e) the
    required ë, a_f = a_l − y_t and α_f = L⁻¹(L̇ᵀω_l + Lᵀα_l − L̇ω_f − y_α). The 3-vector algebra
    is written out in the closed forms of :mod:`drake_coop.math.so3` in Q = R_l R_fᵀ:
    L = ½(tr Q I − Qᵀ), Lᵀω_l − Lω_f = ½(tr Q (ω_l − ω_f) − Q ω_l + Qᵀ ω_f),
    Q̇ = Λ(ω_l)Q − QΛ(ω_f), tr Q̇ = −2 (ω_l − ω_f)·ξ; ``tests/math/test_impedance.py`` checks it
    against the literal L and L̇ of ``tests/oracles.py``.
    """
    Q = np.empty((3, 3))
    trace = rotation_error_matrix(leader, R_f, Q)
    if trace < MIN_TRACE:  # cos θ = (tr Q − 1) / 2
        return LAW_ORIENTATION_TOO_LARGE
    follower_errors_into(leader, p_f, twist_f, Q, trace, errors)
    w_l = leader[ANGULAR_VELOCITY]
    w_f = twist_f[ANGULAR]
    dw = w_l - w_f
    Q_w_l = rotate(Q, w_l)
    QT_w_f = rotate_transposed(Q, w_f)
    xi = ERROR + ANG  # where ξ(R_f, R_l) is in [e; ė]
    minus_target = np.empty(SPATIAL_SIZE)  # B ė + S e − w
    for r in range(SPATIAL_SIZE):
        total = -wrench[r]
        for c in range(SPATIAL_SIZE):
            total += damping[r, c] * errors[ERROR_RATE + c] + stiffness[r, c] * errors[ERROR + c]
        minus_target[r] = total
    minus_y = np.empty(SPATIAL_SIZE)  # −y = −D⁻¹(w − B ė − S e)
    for r in range(SPATIAL_SIZE):
        total = 0.0
        for c in range(SPATIAL_SIZE):
            total += inverse_inertia[r, c] * minus_target[c]
        minus_y[r] = total
    # L̇ᵀω_l − L̇ω_f = ½(tr Q̇ (ω_l − ω_f) − Q̇ ω_l + Q̇ᵀ ω_f), where
    # Q̇ω_l = ω_l × Qω_l − Q(ω_f × ω_l) and Q̇ᵀω_f = Qᵀ(ω_f × ω_l) + ω_f × Qᵀω_f.
    trace_dot = -2.0 * (dw[0] * errors[xi] + dw[1] * errors[xi + 1] + dw[2] * errors[xi + 2])
    w_f_x_w_l = cross3(w_f, w_l)
    Q_dot_w_l = cross3(w_l, Q_w_l) - rotate(Q, w_f_x_w_l)
    Q_dot_T_w_f = rotate_transposed(Q, w_f_x_w_l) + cross3(w_f, QT_w_f)
    alpha_l = leader[ANGULAR_ACCELERATION]
    Q_alpha_l = rotate(Q, alpha_l)
    # right-hand side: L̇ᵀω_l − L̇ω_f + Lᵀα_l − y_α, with Lᵀα = ½(tr Q α − Qα)
    rhs = np.empty(3)
    for i in range(3):
        rhs[i] = (0.5 * (trace_dot * dw[i] - Q_dot_w_l[i] + Q_dot_T_w_f[i])
                  + 0.5 * (trace * alpha_l[i] - Q_alpha_l[i]) + minus_y[ANG + i])
        acceleration[LIN + i] = leader[MOTION_A + i] + minus_y[LIN + i]
    if not solve_L(Q, trace, rhs, acceleration[ANGULAR]):
        return LAW_L_SINGULAR
    # a NaN trace passes the angle test above and lands here
    return LAW_OK if all_finite(acceleration) and all_finite(errors) else LAW_NOT_FINITE


@kernel
def rotation_error_matrix(leader, R_f, Q) -> float:
    """Q = R_l R_fᵀ into ``Q`` (R_l: the leader motion's rotation entries, row-major); returns
    tr Q (cos θ = (tr Q − 1) / 2)."""
    for i in range(3):
        row = MOTION_R + 3 * i
        for j in range(3):
            Q[i, j] = (leader[row] * R_f[j, 0] + leader[row + 1] * R_f[j, 1]
                       + leader[row + 2] * R_f[j, 2])
    return Q[0, 0] + Q[1, 1] + Q[2, 2]


@kernel
def follower_errors_into(leader, p_f, twist_f, Q, trace, errors) -> None:
    """[e; ė] of :func:`follower_law` into ``errors`` (12), from Q and tr Q of
    :func:`rotation_error_matrix`: e = [p_l − p_f; ½ vee(Q − Qᵀ)] (ξ of eq. (8)),
    ė = [v_l − v_f; Lᵀω_l − Lω_f] = [v_l − v_f; ½(tr Q (ω_l − ω_f) − Q ω_l + Qᵀ ω_f)]."""
    w_l = leader[ANGULAR_VELOCITY]
    w_f = twist_f[ANGULAR]
    dw = w_l - w_f
    Q_w_l = rotate(Q, w_l)
    QT_w_f = rotate_transposed(Q, w_f)
    xi = ERROR + ANG
    errors[xi] = 0.5 * (Q[2, 1] - Q[1, 2])
    errors[xi + 1] = 0.5 * (Q[0, 2] - Q[2, 0])
    errors[xi + 2] = 0.5 * (Q[1, 0] - Q[0, 1])
    for i in range(3):
        errors[ERROR + LIN + i] = leader[MOTION_P + i] - p_f[i]
        errors[ERROR_RATE + LIN + i] = leader[MOTION_V + i] - twist_f[LIN + i]
        errors[ERROR_RATE + ANG + i] = 0.5 * (trace * dw[i] - Q_w_l[i] + QT_w_f[i])


@kernel
def all_finite(values) -> bool:
    """True if no entry of the 1-D array ``values`` is NaN or infinite (compiled)."""
    for value in values:
        if not math.isfinite(value):
            return False
    return True


@kernel
def solve_L(Q, trace, rhs, out) -> bool:
    """L x = rhs with L = ½(tr Q I − Qᵀ), by Cramer's rule, into ``out``; False if L is singular.

    L is regular for θ < 90° (det L = ½ cos θ (1 + cos θ)).
    """
    h = 0.5 * trace
    a, b, c = h - 0.5 * Q[0, 0], -0.5 * Q[1, 0], -0.5 * Q[2, 0]
    d, e, f = -0.5 * Q[0, 1], h - 0.5 * Q[1, 1], -0.5 * Q[2, 1]
    g, k, m = -0.5 * Q[0, 2], -0.5 * Q[1, 2], h - 0.5 * Q[2, 2]
    cofactor0, cofactor1, cofactor2 = e * m - f * k, f * g - d * m, d * k - e * g
    determinant = a * cofactor0 + b * cofactor1 + c * cofactor2
    if abs(determinant) < 1e-12:
        return False
    r0, r1, r2 = rhs[0], rhs[1], rhs[2]
    out[0] = (r0 * cofactor0 + r1 * (c * k - b * m) + r2 * (b * f - c * e)) / determinant
    out[1] = (r0 * cofactor1 + r1 * (a * m - c * g) + r2 * (c * d - a * f)) / determinant
    out[2] = (r0 * cofactor2 + r1 * (b * g - a * k) + r2 * (a * e - b * d)) / determinant
    return True


@kernel
def rotation_from_rotation_vector_into(x, y, z, R):
    """R = exp(Λ(φ)), φ = (x, y, z) = θ k, by Rodrigues' formula (3 x 3, written in place)."""
    angle = math.sqrt(x * x + y * y + z * z)
    if angle < 1e-9:  # second-order series: exact to round-off at these angles
        s, c = 1.0, 0.5
    else:
        s = math.sin(angle) / angle
        c = (1.0 - math.cos(angle)) / (angle * angle)
    R[0, 0] = 1.0 - c * (y * y + z * z)
    R[0, 1] = -s * z + c * x * y
    R[0, 2] = s * y + c * x * z
    R[1, 0] = s * z + c * x * y
    R[1, 1] = 1.0 - c * (x * x + z * z)
    R[1, 2] = -s * x + c * y * z
    R[2, 0] = -s * y + c * x * z
    R[2, 1] = s * x + c * y * z
    R[2, 2] = 1.0 - c * (x * x + y * y)


@kernel
def turn_rotation(x, y, z, rotation, out):
    """out = exp(Λ(φ)) R, φ = (x, y, z), for R given and written as 9 entries, row-major (a
    world-frame turn: it multiplies from the left). ``out`` must not alias ``rotation``."""
    turn = np.empty((3, 3))
    rotation_from_rotation_vector_into(x, y, z, turn)
    for i in range(3):
        for j in range(3):
            out[3 * i + j] = (turn[i, 0] * rotation[j] + turn[i, 1] * rotation[3 + j]
                              + turn[i, 2] * rotation[6 + j])


def rotation_from_rotation_vector(rotation_vector) -> np.ndarray:
    """exp(Λ(φ)) by Rodrigues' formula, φ = θ k (3,) -> 3x3."""
    x, y, z = (float(value) for value in rotation_vector)
    R = np.empty((3, 3))
    rotation_from_rotation_vector_into(x, y, z, R)
    return R


@kernel
def integrate_follower(state, acceleration, dt, out):
    """One semi-implicit Euler step on SE(3) of a follower state [p (3); R (9, row-major); twist]
    (:mod:`drake_coop.math.signals`): twist += dt·acc, then p += dt·v, R ← exp(dt ω) R, written into
    ``out`` (18, not ``state``).

    World-frame angular velocity, so the rotation increment multiplies from the left.
    """
    twist = np.empty(SPATIAL_SIZE)
    for i in range(SPATIAL_SIZE):
        twist[i] = state[MOTION_V + i] + dt * acceleration[i]
    turn_rotation(dt * twist[ANG], dt * twist[ANG + 1], dt * twist[ANG + 2], state[ROTATION],
                  out[ROTATION])
    for i in range(3):
        out[MOTION_P + i] = state[MOTION_P + i] + dt * twist[LIN + i]
    out[TWIST] = twist


def integrate_motion(p, R, twist, acceleration, dt: float):
    """:func:`integrate_follower` on (p, R, twist); returns new (p, R, twist) arrays."""
    state = np.concatenate((np.ravel(p), np.ravel(R), np.ravel(twist))).astype(np.float64)
    new = np.empty(FOLLOWER_STATE_SIZE)
    integrate_follower(state, as_vector(acceleration), float(dt), new)
    return new[POSITION], new[ROTATION].reshape(3, 3), new[TWIST]


def tuned_impedance(inertia: np.ndarray, stiffness0, damping0) -> tuple[np.ndarray, np.ndarray]:
    """S_i = Q S_i0 Qᵀ and B_i = 2 Q B_i0 S_i0^{1/2} Qᵀ with D_i = Q Qᵀ, eqs. (23)–(24).

    ``inertia`` is D_i (eq. (22): the arm's Cartesian inertia), ``stiffness0`` and ``damping0``
    the diagonals of S_i0 and B_i0. Q is D_i's Cholesky factor; in the coordinates y = Qᵀ e the
    law D ë + B ė + S e = 0 decouples into ÿ_j + 2 B0_j √S0_j ẏ_j + S0_j y_j = 0, i.e. modes of
    natural frequency √S0_j and damping ratio B0_j (B_i0 = I is critical damping).
    """
    Q = np.linalg.cholesky(inertia)
    S0 = np.asarray(stiffness0, dtype=float)
    B0 = np.asarray(damping0, dtype=float)
    stiffness = Q @ np.diag(S0) @ Q.T
    damping = Q @ np.diag(2.0 * B0 * np.sqrt(S0)) @ Q.T
    return 0.5 * (stiffness + stiffness.T), 0.5 * (damping + damping.T)
