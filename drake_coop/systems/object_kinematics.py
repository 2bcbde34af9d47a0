"""Object-to-end-effector kinematics: each arm's desired motion x_id from the object's x_od.

Through the rigid grasp (section II-A, eq. (2)) every end-effector frame E_i is fixed to the
object at X_OE_i, so its desired pose, twist and acceleration follow from the object's:
X_WE = X_WO X_OE, v_E = v_O + ω × r, a_E = a_O + α × r + ω × (ω × r) with r = p_WE − p_WO
(the kernel :func:`_end_effector_motions`; ``tests/test_kernels.py`` and
``tests/test_cooperative_kinematics.py`` check it against Drake's rigid-body kinematics and finite
differences).

Compensation of the known grasp compliance (a deviation from the paper, which assumes a rigid
grasp). The hands hold the object through F/T sensors of known stiffness, so under the net wrench
h_o that the grasp exerts on the object (its weight, its inertia, the contact force) the object
sits δ = −K_o⁻¹ h_o away from where a rigid grasp would hold it, K_o = Σ J_oiᵀ K_i J_oi being the
sensors' stiffness seen by the object. With ``grasp_compliance`` = K_o⁻¹ (in the object frame)
given, this stage aims the hands at the object pose x_od + K_o⁻¹ h_o (h_o measured,
quasi-statically: the offset's rate is not fed forward) so that the object itself ends up at x_od.
Without it a 1e5 N/m grasp gives way by (5 N + m g) / K_o under the contact load and the contact
force falls about 4 % short of its command (the README's grasp study,
``benchmarks/grasp_study.py``).
"""

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_coop.impedance import turn_rotation
from drake_coop.jit import kernel
from drake_coop.signals import (
    ANGULAR_ACCELERATION,
    ANGULAR_VELOCITY,
    MOTION_A,
    MOTION_P,
    MOTION_R,
    MOTION_SIZE,
    MOTION_V,
    ROTATION,
)
from drake_coop.so3 import cross3, rotate, rotate_by_motion, rotate_transposed
from drake_coop.spatial import ANGULAR, LINEAR, SPATIAL_SIZE


class ObjectToEndEffectors(LeafSystem):
    """x_od -> x_id for every arm, through the rigid grasp.

    .. pydrake_system::

        name: ObjectToEndEffectors
        input_ports:
        - object_motion
        - object_wrench (only with grasp_compliance)
        output_ports:
        - desired_motions
        - compensated_object_motion (only with grasp_compliance)

    All motions are 24-vectors (:mod:`drake_coop.signals`). ``grasps`` maps each arm's name to its
    X_OE; ``desired_motions`` stacks every arm's x_id (24n), in the order of ``grasps``.
    ``object_wrench`` is h_o = J_oᵀ h (6, world) and ``grasp_compliance`` K_o⁻¹ (6 x 6, paper
    order, object frame).
    """

    def __init__(self, grasps: dict[str, RigidTransform],
                 grasp_compliance: np.ndarray | None = None,
                 name: str = "object_to_end_effectors"):
        super().__init__()
        self.set_name(name)
        self._object = self.DeclareVectorInputPort("object_motion", MOTION_SIZE)
        self._compliance = None
        prerequisites = {self._object.ticket()}
        if grasp_compliance is not None:
            self._compliance = np.array(grasp_compliance, dtype=float)
            self._wrench = self.DeclareVectorInputPort("object_wrench", SPATIAL_SIZE)
            prerequisites.add(self._wrench.ticket())
            self._compensated = self.DeclareVectorOutputPort(
                "compensated_object_motion", BasicVector(MOTION_SIZE), self._calc_compensated,
                prerequisites_of_calc=prerequisites)
            prerequisites = {self._compensated.cache_entry().ticket()}
        self._p_OE = np.array([X_OE.translation() for X_OE in grasps.values()])
        self._R_OE = np.array([X_OE.rotation().matrix() for X_OE in grasps.values()])
        self.DeclareVectorOutputPort(
            "desired_motions", BasicVector(MOTION_SIZE * len(grasps)), self._calc_all,
            prerequisites_of_calc=prerequisites)

    def _calc_compensated(self, context, output):
        """x_od moved by K_o⁻¹ h_o: where the rigid grasp must hold the object."""
        _compensate(self._object.Eval(context), self._wrench.Eval(context), self._compliance,
                    output.get_mutable_value())

    def _calc_all(self, context, output):
        source = self._object if self._compliance is None else self._compensated
        _end_effector_motions(source.Eval(context), self._p_OE, self._R_OE,
                              output.get_mutable_value())


@kernel
def _compensate(motion, h_o, compliance, out):
    """out = the object motion with its pose moved by K_o⁻¹ h_o (K_o⁻¹ = ``compliance``, object
    frame): K_o⁻¹ in world is T C_O Tᵀ with T = diag(R, R), so h_o is rotated in and the offset
    out; the rotation offset turns the pose from the left."""
    R = motion[ROTATION].reshape((3, 3))
    h_O = np.empty(SPATIAL_SIZE)  # h_o in the object frame
    h_O[LINEAR] = rotate_transposed(R, h_o[LINEAR])
    h_O[ANGULAR] = rotate_transposed(R, h_o[ANGULAR])
    offset_O = np.zeros(SPATIAL_SIZE)
    for r in range(SPATIAL_SIZE):
        for c in range(SPATIAL_SIZE):
            offset_O[r] += compliance[r, c] * h_O[c]
    position_offset = rotate(R, offset_O[LINEAR])  # in world
    rotation_offset = rotate(R, offset_O[ANGULAR])
    out[:] = motion
    for i in range(3):
        out[MOTION_P + i] = motion[MOTION_P + i] + position_offset[i]
    turn_rotation(rotation_offset[0], rotation_offset[1], rotation_offset[2], motion[ROTATION],
                  out[ROTATION])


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
