"""Object-to-end-effector kinematics: each arm's desired motion x_id from the object's x_od.

Through the rigid grasp (section II-A, eq. (2)) every end-effector frame E_i is fixed to the
object at X_OE_i, so its desired pose, twist and acceleration follow from the object's:
X_WE = X_WO X_OE, v_E = v_O + ω × r, a_E = a_O + α × r + ω × (ω × r) with r = p_WE − p_WO
(the kernel :func:`_end_effector_motions`; ``tests/math/test_kernels.py`` and
``tests/math/test_cooperative_kinematics.py`` check it against Drake's rigid-body kinematics and
finite differences).

Compensation of the known grasp compliance (a deviation from the paper, which assumes a rigid
grasp). The hands hold the object through F/T sensors of known stiffness, so under the net wrench
h_o that the grasp exerts on the object (its weight, its inertia, the contact force) the object
sits δ = −K_o⁻¹ h_o away from where a rigid grasp would hold it, K_o = Σ J_oiᵀ K_i J_oi being the
sensors' stiffness seen by the object. :class:`GraspComplianceCompensation`, given K_o⁻¹ (in the
object frame), aims the hands as if at the object pose x_od + K_o⁻¹ h_o (h_o measured,
quasi-statically: the offset's rate is not fed forward) so that the object itself ends up at x_od.
Without it a 1e5 N/m grasp gives way by (5 N + m g) / K_o under the contact load and the contact
force falls about 4 % short of its command (the grasp study in docs/results.md,
``benchmarks/grasp_study.py``).

Where the paper's cascade applies it: after the internal impedance
(:class:`GraspComplianceCompensation`, on x_ir), not before it (on x_id). The offset's rate is not
fed forward (it would be the measured wrench's derivative), so a follower stage behind it lags it:
the internal impedance's follower x_ir, in the motion-inducing directions where no internal
wrench pulls it, by its own 10 rad/s critically damped modes. The contact force then closes a loop
f = k_env (u − (1 − F) f / K_o) through that lag F, with gain ε = k_env / K_o (0.02 for the paper's
1e4 N/m surface on 2 × 2.5e5 N/m sensors): (1 + ε)(s² + a s) + b = 0, the sampled internal mode
(−9.09, −11.11 rad/s) moving to (−8.35, −11.86), and the force trailing (21)'s response by
ε (1 − F) f (0.03 N at 0.9 s). Applied to x_ir, the offset reaches the motion controller at once.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

from drake_coop.math.cooperative_kinematics import object_wrench_shares_into
from drake_coop.math.impedance import rotation_from_rotation_vector_into, turn_rotation
from drake_coop.math.jit import kernel
from drake_coop.math.signals import (
    ANGULAR_ACCELERATION,
    ANGULAR_VELOCITY,
    MOTION_A,
    MOTION_P,
    MOTION_R,
    MOTION_SIZE,
    MOTION_V,
    ROTATION,
)
from drake_coop.math.so3 import cross3, rotate, rotate_by_motion, rotate_transposed
from drake_coop.math.spatial import ANG, ANGULAR, LIN, LINEAR, SPATIAL_SIZE


class ObjectToEndEffectors(LeafSystem):
    """x_od -> x_id for every arm, through the rigid grasp.

    .. pydrake_system::

        name: ObjectToEndEffectors
        input_ports:
        - object_motion
        output_ports:
        - desired_motions

    All motions are 24-vectors (:mod:`drake_coop.math.signals`). ``grasps`` maps each arm's name to
    its X_OE; ``desired_motions`` stacks every arm's x_id (24n), in the order of ``grasps``.
    """

    def __init__(self, grasps: dict[str, RigidTransform], name: str = "object_to_end_effectors"):
        super().__init__()
        self.set_name(name)
        self._object = self.DeclareVectorInputPort("object_motion", MOTION_SIZE)
        self._p_OE = np.array([X_OE.translation() for X_OE in grasps.values()])
        self._R_OE = np.array([X_OE.rotation().matrix() for X_OE in grasps.values()])
        self.DeclareVectorOutputPort(
            "desired_motions", BasicVector(MOTION_SIZE * len(grasps)), self._calc_all,
            prerequisites_of_calc={self._object.ticket()})

    def _calc_all(self, context, output):
        _end_effector_motions(self._object.Eval(context), self._p_OE, self._R_OE,
                              output.get_mutable_value())


class GraspComplianceCompensation(LeafSystem):
    """Frames that move with the object, moved as the object is by K_o⁻¹ h_o (see the module
    docstring): the paper's cascade applies it to every arm's x_ir, behind the internal
    impedance, and to x_id (for the logs and the Lyapunov monitor: the pair the motion
    controller and the impedance then see, both moved alike) — one offset for both.

    .. pydrake_system::

        name: GraspComplianceCompensation
        input_ports:
        - object_motion
        - object_wrench
        - <group>_motions
        - ...
        output_ports:
        - compensated_<group>_motions
        - ...

    ``object_motion`` x_od (24), ``object_wrench`` h_o = J_oᵀ h (6, world); for each name in
    ``groups``, ``<group>_motions`` n stacked motions (24n) and ``compensated_<group>_motions``
    each of them moved by the rigid displacement that takes x_od to x_od + K_o⁻¹ h_o:
    p ← p_od + δp + R_δ (p − p_od), R ← R_δ R, R_δ = exp(Λ(δφ)); twists and accelerations as
    given (quasi-static, as the offset: they would turn by R_δ, |δφ| ~ 1e-5). The displacement
    [δp; R_δ] is a cache entry of the two first inputs, computed once per tick for all groups.
    """

    def __init__(self, grasp_compliance: np.ndarray, count: int,
                 groups: tuple[str, ...] = ("reference", "desired"),
                 name: str = "grasp_compliance_compensation"):
        super().__init__()
        self.set_name(name)
        self._compliance = np.array(grasp_compliance, dtype=float)
        self._object = self.DeclareVectorInputPort("object_motion", MOTION_SIZE)
        self._wrench = self.DeclareVectorInputPort("object_wrench", SPATIAL_SIZE)
        self._displacement = self.DeclareCacheEntry(
            description="[δp (3); R_δ (9, row-major)], the object's displacement K_o⁻¹ h_o",
            value_producer=ValueProducer(allocate=lambda: AbstractValue.Make(np.zeros(12)),
                                         calc=self._calc_displacement),
            prerequisites_of_calc={self._object.ticket(), self._wrench.ticket()})
        for group in groups:
            motions = self.DeclareVectorInputPort(f"{group}_motions", MOTION_SIZE * count)
            self.DeclareVectorOutputPort(
                f"compensated_{group}_motions", BasicVector(MOTION_SIZE * count),
                lambda context, output, motions=motions: _displace_motions(
                    self._object.Eval(context), self._displacement.Eval(context),
                    motions.Eval(context), output.get_mutable_value()),
                prerequisites_of_calc={self._displacement.ticket(), motions.ticket()})

    def _calc_displacement(self, context, value) -> None:
        _compliance_displacement(self._object.Eval(context), self._wrench.Eval(context),
                                 self._compliance, value.get_mutable_value())


@kernel
def _compliance_offset(motion, h_o, compliance, offset):
    """offset = K_o⁻¹ h_o in world ([δp; δφ], K_o⁻¹ = ``compliance`` in the object frame of
    ``motion``): K_o⁻¹ in world is T C_O Tᵀ with T = diag(R, R), so h_o is rotated in and the
    offset out."""
    R = motion[ROTATION].reshape((3, 3))
    h_O = np.empty(SPATIAL_SIZE)  # h_o in the object frame
    h_O[LINEAR] = rotate_transposed(R, h_o[LINEAR])
    h_O[ANGULAR] = rotate_transposed(R, h_o[ANGULAR])
    offset_O = np.zeros(SPATIAL_SIZE)
    for r in range(SPATIAL_SIZE):
        for c in range(SPATIAL_SIZE):
            offset_O[r] += compliance[r, c] * h_O[c]
    offset[LINEAR] = rotate(R, offset_O[LINEAR])
    offset[ANGULAR] = rotate(R, offset_O[ANGULAR])


@kernel
def _compliance_displacement(object_motion, h_o, compliance, displacement):
    """displacement = [δp (3); R_δ (9, row-major)] with [δp; δφ] = K_o⁻¹ h_o in world and
    R_δ = exp(Λ(δφ)) (:class:`GraspComplianceCompensation`)."""
    offset = np.empty(SPATIAL_SIZE)
    _compliance_offset(object_motion, h_o, compliance, offset)
    turn = np.empty((3, 3))
    rotation_from_rotation_vector_into(offset[ANG], offset[ANG + 1], offset[ANG + 2], turn)
    for i in range(3):
        displacement[i] = offset[LIN + i]
        for j in range(3):
            displacement[3 + 3 * i + j] = turn[i, j]


@kernel
def _displace_motions(object_motion, displacement, motions, out):
    """out = ``motions`` (24n) moved by the rigid displacement [δp; R_δ] of ``object_motion``:
    p ← p_od + δp + R_δ (p − p_od), R ← R_δ R, the rest as given."""
    turn = displacement[3:12].reshape((3, 3))
    for e in range(motions.shape[0] // MOTION_SIZE):
        base = MOTION_SIZE * e
        out[base:base + MOTION_SIZE] = motions[base:base + MOTION_SIZE]
        r = np.empty(3)
        for i in range(3):
            r[i] = motions[base + MOTION_P + i] - object_motion[MOTION_P + i]
        turned = rotate(turn, r)
        for i in range(3):
            out[base + MOTION_P + i] = (object_motion[MOTION_P + i] + displacement[i]
                                        + turned[i])
            row = base + MOTION_R + 3 * i  # R_δ R, both row-major
            for j in range(3):
                out[row + j] = (turn[i, 0] * motions[base + MOTION_R + j]
                                + turn[i, 1] * motions[base + MOTION_R + 3 + j]
                                + turn[i, 2] * motions[base + MOTION_R + 6 + j])


@kernel
def _end_effector_motions(motion, p_OE, R_OE, out):
    """Every end-effector's motion (24 each, stacked into ``out``) from the object's (24): with
    r = R_WO p_OE, X_WE = X_WO X_OE, v_E = v_O + ω × r, a_E = a_O + α × r + ω × (ω × r)."""
    w = motion[ANGULAR_VELOCITY]
    alpha = motion[ANGULAR_ACCELERATION]
    for e in range(p_OE.shape[0]):
        base = MOTION_SIZE * e
        r = rotate_by_motion(motion, p_OE[e])
        w_x_r = cross3(w, r)
        w_x_w_x_r = cross3(w, w_x_r)
        alpha_x_r = cross3(alpha, r)
        out[base:base + MOTION_SIZE] = motion
        for i in range(3):
            out[base + MOTION_P + i] = motion[MOTION_P + i] + r[i]
            out[base + MOTION_V + i] = motion[MOTION_V + i] + w_x_r[i]
            out[base + MOTION_A + i] = motion[MOTION_A + i] + alpha_x_r[i] + w_x_w_x_r[i]
            row = MOTION_R + 3 * i  # R_WE = R_WO R_OE, both row-major
            for j in range(3):
                out[base + row + j] = (motion[row] * R_OE[e, 0, j]
                                       + motion[row + 1] * R_OE[e, 1, j]
                                       + motion[row + 2] * R_OE[e, 2, j])


class SqueezeDeflection(LeafSystem):
    """Every arm's x_id moved by its sensor's deflection under its desired internal wrench:
    p_id ← p_id + f_Iid / k_t, R_id ← exp(Λ(μ_Iid / k_r)) R_id (isotropic sensors).

    .. pydrake_system::

        name: SqueezeDeflection
        input_ports:
        - desired_motions
        - desired_internal_wrenches
        output_ports:
        - deflected_motions

    With a compliant grasp a squeeze needs each hand a sensor deflection (20 µm for 5 N on
    2.5e5 N/m) beyond the rigid grasp's x_id. Left to the internal impedance, that deflection is
    its static error Δx̃ = S_i⁻¹ Δh_I, whose S_i (23) couples it into the other directions alike
    for mirrored arms: a common offset of the hands, i.e. of the object (0.61 µm into the
    surface, +6 mN of contact force, for the paper's 10 N squeeze). Fed forward from the
    commanded h_Iid (no measurement, so no loop), the squeeze is held at Δx̃ = 0.
    """

    def __init__(self, count: int, translational_stiffness: float, rotational_stiffness: float,
                 name: str = "squeeze_deflection"):
        super().__init__()
        self.set_name(name)
        self._compliance = np.array([1.0 / translational_stiffness,
                                     1.0 / rotational_stiffness])
        self._motions = self.DeclareVectorInputPort("desired_motions", MOTION_SIZE * count)
        self._wrenches = self.DeclareVectorInputPort("desired_internal_wrenches",
                                                     SPATIAL_SIZE * count)
        self.DeclareVectorOutputPort(
            "deflected_motions", BasicVector(MOTION_SIZE * count), self._calc,
            prerequisites_of_calc={self.all_input_ports_ticket()})

    def _calc(self, context, output):
        _deflect(self._motions.Eval(context), self._wrenches.Eval(context), self._compliance,
                 output.get_mutable_value())


@kernel
def _deflect(motions, wrenches, compliance, out):
    """:class:`SqueezeDeflection`'s law into ``out`` (24n)."""
    for e in range(motions.shape[0] // MOTION_SIZE):
        base, wrench = MOTION_SIZE * e, SPATIAL_SIZE * e
        out[base:base + MOTION_SIZE] = motions[base:base + MOTION_SIZE]
        for i in range(3):
            out[base + MOTION_P + i] += compliance[0] * wrenches[wrench + LIN + i]
        turn_rotation(compliance[1] * wrenches[wrench + ANG],
                      compliance[1] * wrenches[wrench + ANG + 1],
                      compliance[1] * wrenches[wrench + ANG + 2],
                      motions[base + MOTION_R:base + MOTION_R + 9],
                      out[base + MOTION_R:base + MOTION_R + 9])


class WrenchRateShares(LeafSystem):
    """Every arm's share of the object's wrench rate ḣ_o: the motion-inducing split of
    section II-C, (J_oᵀ)⁺ ḣ_o, with the sticks of x_od's pose
    (:func:`~drake_coop.math.cooperative_kinematics.object_wrench_shares_into`).

    .. pydrake_system::

        name: WrenchRateShares
        input_ports:
        - object_motion
        - object_wrench_rate
        output_ports:
        - arm_wrench_rates

    ``object_motion`` x_od (24), ``object_wrench_rate`` ḣ_o (6, world), ``arm_wrench_rates`` the
    n arms' shares stacked (6n, [ḟ_i; μ̇_i], world). ``grasp_points`` (n x 3): each arm's grasp
    point p_OE_i in the object frame.
    """

    def __init__(self, grasp_points, name: str = "wrench_rate_shares"):
        super().__init__()
        self.set_name(name)
        self._grasp_points = np.array(grasp_points, dtype=float)
        count = self._grasp_points.shape[0]
        self._object = self.DeclareVectorInputPort("object_motion", MOTION_SIZE)
        self._rate = self.DeclareVectorInputPort("object_wrench_rate", SPATIAL_SIZE)
        self._work = (np.empty((count, 3)), np.empty((2, SPATIAL_SIZE * count)))
        self.DeclareVectorOutputPort(
            "arm_wrench_rates", BasicVector(SPATIAL_SIZE * count), self._calc,
            prerequisites_of_calc={self.all_input_ports_ticket()})

    def _calc(self, context, output):
        sticks, scratch = self._work
        object_wrench_shares_into(self._object.Eval(context), self._rate.Eval(context),
                                  self._grasp_points, sticks, output.get_mutable_value(),
                                  scratch)
