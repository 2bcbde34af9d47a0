"""Object-to-end-effector kinematics: each arm's desired motion x_id from the object's x_od.

Through the rigid grasp (section II-A, eq. (2)) every end-effector frame E_i is fixed to the
object at X_OE_i, so its desired pose, twist and acceleration follow from the object's:
X_WE = X_WO X_OE, v_E = v_O + ω × r, a_E = a_O + α × r + ω × (ω × r) with r = p_WE − p_WO
(:func:`drake_coop.cooperative_kinematics.end_effector_motion`).

Compensation of the known grasp compliance (a deviation from the paper, which assumes a rigid
grasp). The hands hold the object through F/T sensors of known stiffness, so under the net wrench
h_o that the grasp exerts on the object (its weight, its inertia, the contact force) the object
sits δ = −K_o⁻¹ h_o away from where a rigid grasp would hold it, K_o = Σ J_oiᵀ K_i J_oi being the
sensors' stiffness seen by the object. With ``grasp_compliance`` = K_o⁻¹ (in the object frame)
given, this stage aims the hands at the object pose x_od + K_o⁻¹ h_o (h_o measured,
quasi-statically: the offset's rate is not fed forward) so that the object itself ends up at x_od.
Without it a 1e5 N/m grasp gives way by (5 N + m g) / K_o under the contact load and the contact
force falls about 4 % short of its command (``shared/notes/cascade-findings.md``).
"""

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_coop.cooperative_kinematics import end_effector_motion_arrays
from drake_coop.impedance import rotation_from_rotation_vector
from drake_coop.signals import MOTION_SIZE, pack_motion, unpack_motion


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
            self._wrench = self.DeclareVectorInputPort("object_wrench", 6)
            prerequisites.add(self._wrench.ticket())
            self._compensated = self.DeclareVectorOutputPort(
                "compensated_object_motion", BasicVector(MOTION_SIZE), self._calc_compensated,
                prerequisites_of_calc=prerequisites)
            prerequisites = {self._compensated.cache_entry().ticket()}
        self._grasps = [(X_OE.translation().copy(), X_OE.rotation().matrix().copy())
                        for X_OE in grasps.values()]
        self.DeclareVectorOutputPort(
            "desired_motions", BasicVector(MOTION_SIZE * len(grasps)), self._calc_all,
            prerequisites_of_calc=prerequisites)

    def _calc_compensated(self, context, output):
        """x_od moved by K_o⁻¹ h_o: where the rigid grasp must hold the object."""
        p, R, twist, acceleration = unpack_motion(self._object.Eval(context))
        h_o = self._wrench.Eval(context)
        # K_o⁻¹ in world = T C_O Tᵀ with T = diag(R, R): rotate h_o in, the offset out.
        h_O = np.concatenate((R.T @ h_o[:3], R.T @ h_o[3:]))
        offset_O = self._compliance @ h_O
        output.SetFromVector(pack_motion(
            p + R @ offset_O[:3], rotation_from_rotation_vector(R @ offset_O[3:]) @ R,
            twist, acceleration))

    def _calc_all(self, context, output):
        source = self._object if self._compliance is None else self._compensated
        p, R, twist, acceleration = unpack_motion(source.Eval(context))
        motions = np.empty(MOTION_SIZE * len(self._grasps))
        for i, (p_OE, R_OE) in enumerate(self._grasps):
            pack_motion(*end_effector_motion_arrays(p, R, twist, acceleration, p_OE, R_OE),
                        out=motions[MOTION_SIZE * i:MOTION_SIZE * (i + 1)])
        output.SetFromVector(motions)
