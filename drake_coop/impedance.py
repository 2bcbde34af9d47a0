"""Second-order error dynamics on poses: the one law behind all three controller stages.

Each stage of the paper makes a *follower* frame track a *leader* frame with linear second-order
error dynamics, the orientation error being the angle/axis error ξ of eq. (8):

    D ë + B ė + S e = w,     e = [p_l − p_f; ξ(R_f, R_l)],     ė = [v_l − v_f; Lᵀω_l − L ω_f],

with L = L(R_f, R_l) of eq. (9) (so that ė really is de/dt, see :mod:`drake_coop.so3`), and

* the motion controller, eqs. (7), (10): leader x_ir, follower the end-effector x_i,
  D = I, B = K_v, S = K_p, w = 0;
* the internal impedance, eqs. (12)–(15): leader x_id, follower x_ir, w the internal-wrench error
  (ξ̃ and L̃ of (13), (15) are ξ and L with R_ir in place of R_i);
* the external impedance, eqs. (16)–(18): leader x_oc, follower x_od, w the contact-wrench error.

:func:`follower_acceleration` solves this law for the follower's acceleration [a_f; α_f];
:func:`integrate_motion` advances a follower state by one controller period; :func:`tuned_impedance`
is the tuning guideline of eqs. (22)–(24).
"""

import math

import numpy as np

from drake_coop.errors import OrientationErrorTooLarge
from drake_coop.so3 import orientation_error


def pose_error(p_follower, R_follower, p_leader, R_leader) -> np.ndarray:
    """e = [p_l − p_f; ξ(R_f, R_l)] (6,), the pose error of eqs. (8), (13), (17)."""
    error = np.empty(6)
    error[:3] = p_leader - p_follower
    error[3:] = orientation_error(R_follower, R_leader)
    return error


def follower_acceleration(
    leader, follower, inverse_inertia: np.ndarray, damping: np.ndarray,
    stiffness: np.ndarray, wrench: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """[a_f; α_f] that makes e obey D ë + B ė + S e = w (see the module docstring).

    ``leader`` is (p, R, twist, acceleration) and ``follower`` is (p, R, twist) (paper order
    twists [v; ω], accelerations [a; α], R as 3x3 arrays); ``inverse_inertia`` is D⁻¹,
    ``wrench`` is w (default 0). Returns (acceleration (6,) [a_f; α_f], errors (12,) [e; ė]).

    Derivation: ë = [a_l − a_f; L̇ᵀω_l + Lᵀα_l − L̇ω_f − L α_f]. With y = D⁻¹(w − B ė − S e) the
    required ë, a_f = a_l − y_t and α_f = L⁻¹(L̇ᵀω_l + Lᵀα_l − L̇ω_f − y_α).

    This runs several times per control tick, so the 3-vector algebra is written out in the
    closed forms of :mod:`drake_coop.so3` in Q = R_l R_fᵀ: L = ½(tr Q I − Qᵀ),
    Lᵀω_l − Lω_f = ½(tr Q (ω_l − ω_f) − Q ω_l + Qᵀ ω_f), Q̇ = Λ(ω_l)Q − QΛ(ω_f),
    tr Q̇ = −2 (ω_l − ω_f)·ξ; ``tests/test_impedance.py`` checks it against
    :func:`~drake_coop.so3.angle_axis_L`, :func:`~drake_coop.so3.angle_axis_L_dot`.
    """
    p_l, R_l, twist_l, acceleration_l = leader
    p_f, R_f, twist_f = follower
    Q = R_l @ R_f.T
    q = Q.tolist()
    trace = q[0][0] + q[1][1] + q[2][2]
    if trace < 1.0 + 2.0 * _COS_MAX_ERROR:  # cos θ = (tr Q − 1) / 2
        angle = math.degrees(math.acos(max(-1.0, min(1.0, 0.5 * (trace - 1.0)))))
        raise OrientationErrorTooLarge(
            f"the angle/axis error between leader and follower is {angle:.1f}°, beyond the "
            f"{MAX_ORIENTATION_ERROR_DEG:g}° within which ξ and L of eqs. (8)–(9) are used "
            f"(L is singular at 90°)")
    xi = (0.5 * (q[2][1] - q[1][2]), 0.5 * (q[0][2] - q[2][0]), 0.5 * (q[1][0] - q[0][1]))
    w_l = twist_l[3:].tolist()
    w_f = twist_f[3:].tolist()
    dw = (w_l[0] - w_f[0], w_l[1] - w_f[1], w_l[2] - w_f[2])
    Q_w_l = _rows(q, w_l)
    QT_w_f = _columns(q, w_f)
    errors = np.empty(12)
    errors[:3] = p_l - p_f
    errors[3:6] = xi
    errors[6:9] = twist_l[:3] - twist_f[:3]
    errors[9:] = [0.5 * (trace * dw[i] - Q_w_l[i] + QT_w_f[i]) for i in range(3)]
    minus_target = damping @ errors[6:]
    minus_target += stiffness @ errors[:6]
    if wrench is not None:
        minus_target -= wrench
    minus_y = (inverse_inertia @ minus_target).tolist()  # −y = −D⁻¹(w − B ė − S e)
    # L̇ᵀω_l − L̇ω_f = ½(tr Q̇ (ω_l − ω_f) − Q̇ ω_l + Q̇ᵀ ω_f), where
    # Q̇ω_l = ω_l × Qω_l − Q(ω_f × ω_l) and Q̇ᵀω_f = Qᵀ(ω_f × ω_l) + ω_f × Qᵀω_f.
    trace_dot = -2.0 * (dw[0] * xi[0] + dw[1] * xi[1] + dw[2] * xi[2])
    w_f_x_w_l = _cross(w_f, w_l)
    Q_dot_w_l = _subtract(_cross(w_l, Q_w_l), _rows(q, w_f_x_w_l))
    Q_dot_T_w_f = _add(_columns(q, w_f_x_w_l), _cross(w_f, QT_w_f))
    alpha_l = acceleration_l[3:].tolist()
    Q_alpha_l = _rows(q, alpha_l)
    # right-hand side: L̇ᵀω_l − L̇ω_f + Lᵀα_l − y_α, with Lᵀα = ½(tr Q α − Qα)
    rhs = [0.5 * (trace_dot * dw[i] - Q_dot_w_l[i] + Q_dot_T_w_f[i])
           + 0.5 * (trace * alpha_l[i] - Q_alpha_l[i]) + minus_y[3 + i] for i in range(3)]
    acceleration = np.empty(6)
    acceleration[:3] = acceleration_l[:3]
    acceleration[:3] += minus_y[:3]
    acceleration[3:] = _solve_L(q, trace, rhs)
    return acceleration, errors


#: The largest angle/axis error (deg) the stages accept: L's smallest singular value is cos θ.
MAX_ORIENTATION_ERROR_DEG = 60.0
_COS_MAX_ERROR = math.cos(math.radians(MAX_ORIENTATION_ERROR_DEG))


def _rows(q, v):
    """Q v for Q given as nested lists."""
    return [q[i][0] * v[0] + q[i][1] * v[1] + q[i][2] * v[2] for i in range(3)]


def _columns(q, v):
    """Qᵀ v for Q given as nested lists."""
    return [q[0][j] * v[0] + q[1][j] * v[1] + q[2][j] * v[2] for j in range(3)]


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def _subtract(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _solve_L(q, trace, rhs):
    """Solve L x = rhs with L = ½(tr Q I − Qᵀ) by Cramer's rule (L is regular for θ < 90°)."""
    h = 0.5 * trace
    a, b, c = h - 0.5 * q[0][0], -0.5 * q[1][0], -0.5 * q[2][0]
    d, e, f = -0.5 * q[0][1], h - 0.5 * q[1][1], -0.5 * q[2][1]
    g, k, m = -0.5 * q[0][2], -0.5 * q[1][2], h - 0.5 * q[2][2]
    cofactor0, cofactor1, cofactor2 = e * m - f * k, f * g - d * m, d * k - e * g
    determinant = a * cofactor0 + b * cofactor1 + c * cofactor2
    if abs(determinant) < 1e-12:
        raise OrientationErrorTooLarge(
            f"the angle/axis matrix L is singular (det L = {determinant:.3g}): the orientation "
            "error has reached 90°")
    r0, r1, r2 = rhs
    x0 = (r0 * cofactor0 + r1 * (c * k - b * m) + r2 * (b * f - c * e)) / determinant
    x1 = (r0 * cofactor1 + r1 * (a * m - c * g) + r2 * (c * d - a * f)) / determinant
    x2 = (r0 * cofactor2 + r1 * (b * g - a * k) + r2 * (a * e - b * d)) / determinant
    return (x0, x1, x2)


def rotation_from_rotation_vector(rotation_vector) -> np.ndarray:
    """exp(Λ(φ)) by Rodrigues' formula, φ = θ k (3,) -> 3x3."""
    x, y, z = (float(value) for value in rotation_vector)
    angle = math.sqrt(x * x + y * y + z * z)
    if angle < 1e-9:  # second-order series: exact to round-off at these angles
        return np.array([[1.0 - 0.5 * (y * y + z * z), -z + 0.5 * x * y, y + 0.5 * x * z],
                         [z + 0.5 * x * y, 1.0 - 0.5 * (x * x + z * z), -x + 0.5 * y * z],
                         [-y + 0.5 * x * z, x + 0.5 * y * z, 1.0 - 0.5 * (x * x + y * y)]])
    s = math.sin(angle) / angle
    c = (1.0 - math.cos(angle)) / (angle * angle)
    return np.array([[1.0 - c * (y * y + z * z), -s * z + c * x * y, s * y + c * x * z],
                     [s * z + c * x * y, 1.0 - c * (x * x + z * z), -s * x + c * y * z],
                     [-s * y + c * x * z, s * x + c * y * z, 1.0 - c * (x * x + y * y)]])


def integrate_motion(p, R, twist, acceleration, dt: float):
    """One semi-implicit Euler step on SE(3): twist += dt·acc, then p += dt·v, R ← exp(dt ω) R.

    World-frame angular velocity, so the rotation increment multiplies from the left. Returns
    new (p, R, twist) arrays.
    """
    new_twist = twist + dt * acceleration
    new_p = p + dt * new_twist[:3]
    new_R = rotation_from_rotation_vector(dt * new_twist[3:]) @ R
    return new_p, new_R, new_twist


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
