"""Object impedance control: the object, not each hand, obeys a mass–spring–damper (a baseline).

After S. A. Schneider and R. H. Cannon, "Object impedance control for cooperative manipulation:
theory and experimental results", IEEE Trans. Robotics and Automation 8(3), 1992, and
F. Caccavale, P. Chiacchio, A. Marino and L. Villani, "Six-DOF impedance control of dual-arm
cooperative manipulators", IEEE/ASME Trans. Mechatronics 13(5), 2008 (their object-level
impedance). :class:`ObjectImpedanceController` computes, once per control tick, the object
acceleration the impedance asks for and the wrench every hand must apply for it; the arms realise
them with the motion controller of eq. (6) (see :mod:`drake_coop.diagrams.controllers.
object_impedance`).

Notation (world frame, paper order): x_o = (p_o, R_o) the actual object pose and [v_o; ω_o] its
twist, from the ball's state; x_oc the commanded motion (pose, twist, acceleration a_oc = [a_c;
α_c]); Δx = [p_c − p_o; ξ(R_o, R_c)] with ξ the angle/axis error of eq. (8)
(:func:`drake_coop.math.so3.orientation_error`: the rotation carrying R_o onto R_c is Rot(k, θ),
ξ = sin θ k), Δv = [v_c − v_o; ω_c − ω_o] (ξ̇ ≈ ω_c − ω_o, exact to first order in ξ);
h_e = [f_e; μ_e] the wrench the object exerts on the environment about its centre, the negative
of the measured contact wrench on the ball (``contact_wrench``, Drake's [τ; f], reordered).

**Object level.** The ball's Newton–Euler equations about its centre O (mass m, inertia I_o =
R_o I_B R_oᵀ, M_o = diag(m I₃, I_o), gravity g = [0, 0, −g]):

    M_o a_o + [0; ω_o × I_o ω_o] = J_oᵀ h + [m g; 0] − h_e,                                   (a)

J_oᵀ h = Σ J_oiᵀ h_i the net wrench of the hands (eq. (5)), −h_e the environment's reaction.
The desired behaviour is an impedance between command and object,

    M_d (a_oc − a_o) + D_d Δv + K_d Δx = h_e,                                                (b)

i.e. with e = x_o ⊖ x_oc, M_d ë + D_d ė + K_d e = −h_e: the object is a mass–spring–damper
driven by the force the environment exerts on it. Solving (b) for the object acceleration gives
the object-level law

    a_o* = a_oc + M_d⁻¹ (D_d Δv + K_d Δx − h_e),                                             (c)

and (a) with a_o = a_o* the net wrench the hands must exert,

    h_o* = M_o a_o* + [0; ω_o × I_o ω_o] − [m g; 0] + h_e.                                    (d)

Signs: pressed onto the surface, h_e points into it (−n f, f > 0), so −M_d⁻¹ h_e in (c)
accelerates the object away from the surface: it yields like the spring K_d. In free motion
(h_e = 0) and with the arms realising (d) exactly, (b) is M_d ë + D_d ė + K_d e = 0: e decays
from any start, critically damped at √(K_d / M_d) for D_d = 2 √(K_d M_d). (With M_d = m I₃,
the paper's 0.1 kg for its 0.1 kg ball, the translational h_e cancels in the net wrench (d),
though not in a_o*, which the hands' accelerations follow: sampled, that path is what limits the
loop in contact, see :mod:`drake_coop.diagrams.controllers.object_impedance`.)

**What it does with a contact force.** At rest in contact (Δv = 0, a_o* = 0) eq. (b) reads
K_d Δx = h_e: the contact force is that of the spring K_d stretched from x_o to x_oc. Against an
environment of stiffness S_env with x_oc commanded d_c past first touch, the object settles
d = K_d d_c / (K_d + S_env) into it and presses with S_env d = K_d S_env / (K_d + S_env) d_c ≈
K_d d_c. The paper's task commands x_oc *on* the surface (d_c = 0) and the contact force
separately: object impedance control has no input for that force, so it regulates the contact
force toward K_d · 0 = 0 N instead of the commanded 5 N. To press with f_c it would have to
command x_oc f_c (1/K_d + 1/S_env) into the surface (5 cm for 5 N at K_d = 98.7 N/m), knowing
S_env — the shortcoming the paper's external impedance (16)–(21) removes by taking the commanded
contact force and an environment model (cf. its Remark 1).

**Distribution.** The net wrench is shared by the Moore–Penrose inverse of the grasp matrix and
the commanded internal wrenches h_Id are added in the null space of J_oᵀ:

    h_d = (J_oᵀ)⁺ h_o* + (I − (J_oᵀ)⁺ J_oᵀ) h_Id,                                            (e)

J_o of the *actual* grasp, sticks p_i = −R_o p_OE_i (p_OE_i the hand's grasp point in the object
frame). So J_oᵀ h_d = h_o* exactly, and h_d's internal part (section II-C) is h_Id's. (The null
space projection removes the small motion-inducing part that h_Id has when it was computed for
the commanded rather than the actual grasp; for an internal h_Id it is h_Id itself.)

**Arm level** (in the builder, by the existing stages). Arm i's dynamics are
M_i q̈ + C_i q̇ + g_i = τ_i − J_iᵀ h_i. With

    τ_i = M_i J_i⁻¹ (a_i* − J̇_i q̇_i) + C_i q̇_i + g_i + J_iᵀ h_di,                            (f)

a_i* = a_o* + α* × r_i + ω_o × (ω_o × r_i) (r_i = p_WE_i − p_WO: the acceleration of the grasp
point of an object accelerating at a_o*), the hand accelerates at ẍ_i = a_i* + Λ_i⁻¹ (h_di − h_i)
(Λ_i the arm's Cartesian inertia). When the sensors carry h_i = h_di, (a) gives the object a_o*
and the hands a_i*, the same rigid motion, and the sensors' deflections stay as they are. A
deflection δ away from that gives h − h_d = K_s δ + C_s δ̇ and δ̈ = −(Λ⁻¹ + J_o M_o⁻¹ J_oᵀ)
(h − h_d): the grasp rings at its own (kHz) frequency, damped by the sensors, until h = h_d.
There is no position feedback at the hands: the position loop is closed at the object, (c).

The stage has no state: its outputs are computed on demand from its inputs, as the other stateless
stages' (the kinematics, the wrench estimator). The plant's integrator only evaluates the arms'
torques, which the motion controllers hold as discrete state, so this stage runs when the motion
controllers update, once per tick, from the plant's state at the tick (and when a logger publishes
its signals).
"""

import math

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_coop.math.cooperative_kinematics import distribute_object_wrench_into
from drake_coop.math.impedance import (
    ERROR,
    ERROR_RATE,
    ERRORS_SIZE,
    LAW_NOT_FINITE,
    LAW_OK,
    LAW_ORIENTATION_TOO_LARGE,
    MIN_TRACE,
    all_finite,
    law_failure,
)
from drake_coop.math.jit import as_matrix, as_vector, kernel
from drake_coop.math.signals import (
    ANGULAR_ACCELERATION,
    ANGULAR_VELOCITY,
    MOTION_A,
    MOTION_P,
    MOTION_R,
    MOTION_SIZE,
    MOTION_V,
    MOTION_W,
    ROTATION,
)
from drake_coop.math.so3 import cross3, rotate
from drake_coop.math.spatial import (
    ANG,
    BALL_P,
    BALL_QUATERNION,
    BALL_STATE_SIZE,
    BALL_V,
    BALL_W,
    LIN,
    SPATIAL_SIZE,
    paper_from_drake,
)
from drake_coop.systems.impedance_stage import ImpedanceParameter

#: The ball's free-body state in Drake's order: [quaternion wxyz (4); p (3); ω (3); v (3)]
#: (:mod:`drake_coop.math.spatial`).
OBJECT_STATE_SIZE = BALL_STATE_SIZE


class ObjectImpedanceController(LeafSystem):
    """The object impedance (c), the net object wrench (d) and its distribution (e).

    .. pydrake_system::

        name: ObjectImpedanceController
        input_ports:
        - commanded_motion
        - object_state
        - contact_wrench
        - desired_internal_wrenches
        output_ports:
        - object_motion
        - desired_wrenches

    ``commanded_motion`` x_oc (24, :mod:`drake_coop.math.signals`); ``object_state`` the ball's
    free-body state (13, Drake's [quaternion wxyz; p; ω; v], world); ``contact_wrench`` the
    contact wrench on the ball (6, Drake's [τ; f], world, about its centre);
    ``desired_internal_wrenches`` h_Id of every arm (6n, [f; μ], world).
    ``object_motion`` is the actual pose and twist of the object with the impedance's
    acceleration a_o* (24); ``desired_wrenches`` h_d of every arm (6n, [f; μ], world, each about
    its hand's origin), in the order of ``grasps``.

    ``grasps`` maps each arm's name to X_OE (its hand's pose in the object frame); ``mass`` m
    (kg) and ``inertia`` I_B (3 x 3, object frame, about the centre) are the object's;
    ``gravity`` the gravity vector (3, world); ``impedance_inertia``, ``damping``, ``stiffness``
    M_d, D_d, K_d (6 x 6, paper order), a numeric parameter of the context (108 entries, M_d,
    D_d, K_d row-major; :meth:`set_impedance` re-tunes a built diagram). Outputs are computed on
    demand from the inputs (no state; see the module docstring).
    """

    def __init__(self, *, grasps: dict[str, RigidTransform], mass: float, inertia,
                 gravity, impedance_inertia, damping, stiffness,
                 name: str = "object_impedance"):
        super().__init__()
        self.set_name(name)
        self._p_OE = np.ascontiguousarray([X_OE.translation() for X_OE in grasps.values()],
                                          dtype=float).reshape(-1, 3)
        count = len(self._p_OE)
        self._mass = float(mass)
        self._inertia = np.ascontiguousarray(inertia, dtype=float).reshape(3, 3)
        self._gravity = np.ascontiguousarray(gravity, dtype=float).reshape(3)
        self._impedance = ImpedanceParameter(self, inertia=impedance_inertia, damping=damping,
                                             stiffness=stiffness)
        self._commanded = self.DeclareVectorInputPort("commanded_motion", MOTION_SIZE)
        self._object = self.DeclareVectorInputPort("object_state", OBJECT_STATE_SIZE)
        self._contact = self.DeclareVectorInputPort("contact_wrench", SPATIAL_SIZE)
        self._internal = self.DeclareVectorInputPort("desired_internal_wrenches",
                                                     SPATIAL_SIZE * count)
        self._motion = self.DeclareVectorOutputPort(
            "object_motion", BasicVector(MOTION_SIZE), self._calc_motion,
            prerequisites_of_calc={self._commanded.ticket(), self._object.ticket(),
                                   self._contact.ticket(), self._impedance.ticket()})
        self.DeclareVectorOutputPort(
            "desired_wrenches", BasicVector(SPATIAL_SIZE * count), self._calc_wrenches,
            prerequisites_of_calc={self._motion.cache_entry().ticket(), self._contact.ticket(),
                                   self._internal.ticket()})
        self._count = count

    def impedance(self, context) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(M_d, D_d, K_d) in ``context`` (6 x 6 each)."""
        return self._impedance.get(context)

    def set_impedance(self, context, *, inertia, damping, stiffness) -> None:
        """Set M_d, D_d, K_d (6 x 6 each) in this stage's ``context``."""
        self._impedance.set(context, inertia=inertia, damping=damping, stiffness=stiffness)

    def _calc_motion(self, context, output):
        commanded = self._commanded.Eval(context)
        state = self._object.Eval(context)
        inverse_inertia, damping, stiffness = self._impedance.law(context)
        status = object_impedance_acceleration_into(
            commanded, state, self._contact.Eval(context), inverse_inertia, damping, stiffness,
            output.get_mutable_value(), np.empty(ERRORS_SIZE))
        if status != LAW_OK:
            error = law_failure(status, commanded[ROTATION], _rotation_or_nan(state))
            raise type(error)(
                f"{self.get_name()} at t = {context.get_time():.6g} s: {error}") from error

    def _calc_wrenches(self, context, output):
        motion = self._motion.Eval(context)
        wrench = np.empty(SPATIAL_SIZE)  # h_o*; no buffers kept: contexts may be many
        object_wrench_into(motion, self._contact.Eval(context), self._mass, self._inertia,
                           self._gravity, wrench)
        distribute_object_wrench_into(motion, wrench, self._internal.Eval(context), self._p_OE,
                                      output.get_mutable_value(),
                                      np.empty((3, SPATIAL_SIZE * self._count)))


def _rotation_or_nan(state) -> np.ndarray:
    """R_o of a ball state (for error messages); NaN if its quaternion is not usable."""
    rotation = np.full((3, 3), np.nan)
    quaternion = np.asarray(state[BALL_QUATERNION], dtype=float)
    norm = np.linalg.norm(quaternion)
    if np.isfinite(norm) and norm > 0:
        quaternion_rotation_into(quaternion / norm, rotation)
    return rotation


# --- the law as plain functions: the kernels and their numpy wrappers -------------------------


def object_impedance_acceleration(commanded, object_state, contact_wrench, impedance_inertia,
                                  damping, stiffness) -> tuple[np.ndarray, np.ndarray]:
    """(object motion (24) with a_o* of (c), errors [Δx; Δv] (12)) for one sample.

    ``commanded`` x_oc (24), ``object_state`` Drake's ball state (13), ``contact_wrench`` the
    contact wrench on the ball (Drake's [τ; f]); M_d, D_d, K_d 6 x 6. Raises the named error
    (:func:`drake_coop.math.impedance.law_failure`) beyond the orientation limit or on NaN.
    """
    commanded, state = as_vector(commanded), as_vector(object_state)
    motion, errors = np.empty(MOTION_SIZE), np.empty(ERRORS_SIZE)
    status = object_impedance_acceleration_into(
        commanded, state, as_vector(contact_wrench),
        np.linalg.inv(np.asarray(impedance_inertia, dtype=float)), as_matrix(damping),
        as_matrix(stiffness), motion, errors)
    if status != LAW_OK:
        raise law_failure(status, commanded[ROTATION], _rotation_or_nan(state))
    return motion, errors


def object_wrench(object_motion, contact_wrench, mass: float, inertia, gravity) -> np.ndarray:
    """h_o* of (d) (6, [f; μ], world, about the object's centre) for an object motion (24) whose
    acceleration is a_o*; ``inertia`` I_B (3 x 3, object frame), ``gravity`` (3, world)."""
    out = np.empty(SPATIAL_SIZE)
    object_wrench_into(as_vector(object_motion), as_vector(contact_wrench), float(mass),
                       as_matrix(inertia), as_vector(gravity), out)
    return out


@kernel
def quaternion_rotation_into(q, R):
    """R of a unit quaternion q = (w, x, y, z) (Drake's order), into the 3 x 3 ``R``."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    R[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[0, 1] = 2.0 * (x * y - w * z)
    R[0, 2] = 2.0 * (x * z + w * y)
    R[1, 0] = 2.0 * (x * y + w * z)
    R[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[1, 2] = 2.0 * (y * z - w * x)
    R[2, 0] = 2.0 * (x * z - w * y)
    R[2, 1] = 2.0 * (y * z + w * x)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)


@kernel
def object_impedance_acceleration_into(commanded, state, contact, inverse_inertia, damping,
                                       stiffness, motion, errors):
    """(c) for one sample: the object motion [p_o; R_o; v_o; ω_o; a_o*] (24) into ``motion`` and
    [Δx; Δv] (12) into ``errors``; returns LAW_OK, LAW_ORIENTATION_TOO_LARGE (beyond
    MAX_ORIENTATION_ERROR_DEG; nothing written) or LAW_NOT_FINITE.

    ``commanded`` x_oc (24), ``state`` the ball's [q; p; ω; v] (13, q normalised here),
    ``contact`` the contact wrench on the ball [τ; f], so h_e = −[f; τ]; ``inverse_inertia``
    M_d⁻¹, ``damping`` D_d, ``stiffness`` K_d (6 x 6).
    """
    quaternion = state[BALL_QUATERNION]
    norm = math.sqrt(quaternion[0] ** 2 + quaternion[1] ** 2 + quaternion[2] ** 2
                     + quaternion[3] ** 2)
    if not (norm > 0.0 and math.isfinite(norm)):
        return LAW_NOT_FINITE
    R = np.empty((3, 3))
    quaternion_rotation_into(quaternion / norm, R)
    Q = np.empty((3, 3))  # R_c R_oᵀ, R_c the command's rotation entries, row-major
    for i in range(3):
        row = MOTION_R + 3 * i
        for j in range(3):
            Q[i, j] = (commanded[row] * R[j, 0] + commanded[row + 1] * R[j, 1]
                       + commanded[row + 2] * R[j, 2])
    trace = Q[0, 0] + Q[1, 1] + Q[2, 2]
    if trace < MIN_TRACE:  # a NaN passes here and is caught below
        return LAW_ORIENTATION_TOO_LARGE
    xi = ERROR + ANG  # ξ(R_o, R_c) = ½ vee(Q − Qᵀ)
    errors[xi] = 0.5 * (Q[2, 1] - Q[1, 2])
    errors[xi + 1] = 0.5 * (Q[0, 2] - Q[2, 0])
    errors[xi + 2] = 0.5 * (Q[1, 0] - Q[0, 1])
    for i in range(3):
        errors[ERROR + LIN + i] = commanded[MOTION_P + i] - state[BALL_P + i]       # p_c − p_o
        errors[ERROR_RATE + LIN + i] = commanded[MOTION_V + i] - state[BALL_V + i]  # v_c − v_o
        errors[ERROR_RATE + ANG + i] = commanded[MOTION_W + i] - state[BALL_W + i]  # ω_c − ω_o
    minus_h_e = np.empty(SPATIAL_SIZE)  # [f; τ] of the contact wrench on the ball
    paper_from_drake(contact, minus_h_e)
    target = np.empty(SPATIAL_SIZE)  # D_d Δv + K_d Δx − h_e
    for r in range(SPATIAL_SIZE):
        total = minus_h_e[r]
        for c in range(SPATIAL_SIZE):
            total += damping[r, c] * errors[ERROR_RATE + c] + stiffness[r, c] * errors[ERROR + c]
        target[r] = total
    for i in range(3):
        motion[MOTION_P + i] = state[BALL_P + i]
        motion[MOTION_V + i] = state[BALL_V + i]
        motion[MOTION_W + i] = state[BALL_W + i]
        for j in range(3):
            motion[MOTION_R + 3 * i + j] = R[i, j]
    for r in range(SPATIAL_SIZE):
        total = commanded[MOTION_A + r]
        for c in range(SPATIAL_SIZE):
            total += inverse_inertia[r, c] * target[c]
        motion[MOTION_A + r] = total
    return LAW_OK if all_finite(motion) and all_finite(errors) else LAW_NOT_FINITE


@kernel
def object_wrench_into(motion, contact, mass, inertia, gravity, out):
    """(d): h_o* = [m (a* − g); I_o α* + ω × I_o ω] + h_e into ``out`` (6), I_o = R_o I_B R_oᵀ,
    h_e = −[f; τ] of the ``contact`` wrench on the ball (Drake's [τ; f])."""
    inertia_W = np.zeros((3, 3))  # R_o I_B R_oᵀ, R_o the motion's rotation entries, row-major
    for i in range(3):
        for j in range(3):
            for k in range(3):
                for m in range(3):
                    inertia_W[i, j] += (motion[MOTION_R + 3 * i + k] * inertia[k, m]
                                        * motion[MOTION_R + 3 * j + m])
    omega = motion[ANGULAR_VELOCITY]
    alpha = motion[ANGULAR_ACCELERATION]
    gyroscopic = cross3(omega, rotate(inertia_W, omega))
    angular = rotate(inertia_W, alpha)
    minus_h_e = np.empty(SPATIAL_SIZE)  # [f; τ] of the contact wrench on the ball
    paper_from_drake(contact, minus_h_e)
    for i in range(3):
        out[LIN + i] = mass * (motion[MOTION_A + i] - gravity[i]) - minus_h_e[LIN + i]
        out[ANG + i] = angular[i] + gyroscopic[i] - minus_h_e[ANG + i]
