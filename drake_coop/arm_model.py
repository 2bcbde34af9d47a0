"""A controller's own model of one arm: kinematics and dynamics of the arm alone.

Each controller stage of the paper works with the model of *its* arm (eq. (3) without the object):
the inertia matrix M_i(q_i), the bias terms C_i(q_i, q̇_i) q̇_i, the gravity vector g_i(q_i), the
geometric Jacobian J_i(q_i) of eq. (1) and J̇_i q̇_i. :class:`ArmModel` computes them with a
:class:`~pydrake.multibody.plant.MultibodyPlant` that holds the arm only, welded at its base pose,
so every quantity is expressed in the world frame like the paper's.

Order convention: the paper orders twists [v; ω] and wrenches [f; μ]; Drake orders spatial vectors
[ω; v]. :meth:`ArmModel.jacobian` and :meth:`ArmModel.bias_acceleration` return the paper order.
"""

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable, MultibodyForces

from drake_coop import models
from drake_coop.errors import NonFiniteSignalError
from drake_coop.jit import (
    NOT_FINITE,
    POSITIONS_CHANGED,
    VELOCITIES_CHANGED,
    WRONG_SIZE,
    store_state,
)


class ArmModel:
    """The model of one arm welded at ``X_WB``: call :meth:`set_state`, then query.

    The queries reuse one plant context, so after ``set_state(q, v)`` each of them costs only the
    Drake computation it needs (Drake caches the kinematics between queries).
    """

    def __init__(self, X_WB: RigidTransform):
        self.plant = MultibodyPlant(time_step=0.0)
        (instance,) = models.make_parser(self.plant).AddModels(url=models.ARM_URL)
        self.plant.WeldFrames(
            self.plant.world_frame(), self.plant.GetFrameByName(models.BASE_LINK, instance), X_WB
        )
        self.plant.Finalize()
        self.X_WB = RigidTransform(X_WB)
        self.tool_frame = self.plant.GetFrameByName(models.TOOL_FRAME, instance)
        self.context = self.plant.CreateDefaultContext()
        self.num_joints = self.plant.num_positions()
        self.position_lower_limits = self.plant.GetPositionLowerLimits()
        self.position_upper_limits = self.plant.GetPositionUpperLimits()
        self.torque_limits = self.plant.GetEffortUpperLimits()
        self.joint_names = [
            self.plant.get_joint(index).name() for index in self.plant.GetJointIndices(instance)
            if self.plant.get_joint(index).num_positions() == 1
        ]
        self._world = self.plant.world_frame()
        self._origin = np.zeros(3)
        self._jacobian = np.empty((6, self.num_joints))
        # The state last set into ``context`` (the default context's: zero).
        self._qv = np.concatenate((self.plant.GetPositions(self.context),
                                   self.plant.GetVelocities(self.context)))
        self._no_forces = MultibodyForces(self.plant)
        self._keep = np.empty(0)  # set_state's "velocities unchanged"

    def set_state(self, q: np.ndarray, v: np.ndarray | None = None) -> None:
        """Set the joint positions q_i and velocities q̇_i the queries refer to.

        With ``v`` omitted the velocities stay as they were; only :meth:`bias_torques` and
        :meth:`bias_acceleration` depend on them.

        Raises :class:`~drake_coop.errors.NonFiniteSignalError` on NaN or infinity (Drake would
        abort the process), ValueError on a wrong number of entries.
        """
        # Several stages query the same arm at the same tick: setting an unchanged state again
        # would only throw away Drake's cached kinematics.
        change = store_state(self._qv, self.num_joints, np.asarray(q, dtype=np.float64),
                             self._keep if v is None else np.asarray(v, dtype=np.float64))
        if change == POSITIONS_CHANGED:
            self.plant.SetPositionsAndVelocities(self.context, self._qv)
        elif change == VELOCITIES_CHANGED:  # keep the cached position kinematics
            self.plant.SetVelocities(self.context, self._qv[self.num_joints:])
        elif change == NOT_FINITE:
            raise NonFiniteSignalError(f"arm model at base {self.X_WB.translation()}: "
                                       f"non-finite joint state q = {q}, v = {v}")
        elif change == WRONG_SIZE:
            raise ValueError(f"arm model at base {self.X_WB.translation()}: q and v must have "
                             f"{self.num_joints} entries each; got q = {q}, v = {v}")

    def tool_pose_matrix(self) -> np.ndarray:
        """X_WE as a 3 x 4 array [R_i | x_it] (one call: the per-tick path)."""
        return self.tool_frame.CalcPoseInWorld(self.context).GetAsMatrix34()

    def spatial_jacobian(self) -> np.ndarray:
        """J_i in Drake's order: [ω_i; v_i] = J q̇_i (6 x 6; :meth:`jacobian` is the paper's)."""
        return self.plant.CalcJacobianSpatialVelocity(
            self.context, JacobianWrtVariable.kV, self.tool_frame, self._origin,
            self._world, self._world)

    def spatial_bias_acceleration(self) -> np.ndarray:
        """J̇_i q̇_i in Drake's order [α; a] (6; :meth:`bias_acceleration` is the paper's)."""
        return self.plant.CalcBiasSpatialAcceleration(
            self.context, JacobianWrtVariable.kV, self.tool_frame, self._origin,
            self._world, self._world).get_coeffs()

    def generalized_gravity_forces(self) -> np.ndarray:
        """τ_g = −g_i(q_i), Drake's generalized gravity forces (6; the per-tick path)."""
        return self.plant.CalcGravityGeneralizedForces(self.context)

    def tool_rotation(self) -> np.ndarray:
        """R_i: the end-effector frame's orientation in world (3 x 3)."""
        return self.tool_frame.CalcRotationMatrixInWorld(self.context).matrix()

    def tool_pose(self) -> RigidTransform:
        """X_WE: the end-effector (tool) frame's pose in world; x_it and R_i of the paper."""
        return self.tool_frame.CalcPoseInWorld(self.context)

    def jacobian(self) -> np.ndarray:
        """J_i, eq. (1): [v_i; ω_i] = J_i q̇_i for the tool frame origin, world frame (6 x 6)."""
        J_drake = self.spatial_jacobian()
        self._jacobian[:3] = J_drake[3:]
        self._jacobian[3:] = J_drake[:3]
        return self._jacobian

    def bias_acceleration(self) -> np.ndarray:
        """J̇_i q̇_i in paper order [a; α] for the tool frame origin, world frame (6,)."""
        coefficients = self.spatial_bias_acceleration()  # [α; a]
        return np.concatenate((coefficients[3:], coefficients[:3]))

    def inertial_torques(self, joint_acceleration: np.ndarray) -> np.ndarray:
        """M_i q̈_i + C_i q̇_i for the given q̈_i, in one recursive Newton–Euler pass (6,)."""
        return self.plant.CalcInverseDynamics(self.context, joint_acceleration, self._no_forces)

    def mass_matrix(self) -> np.ndarray:
        """M_i(q_i), the arm's joint-space inertia matrix (6 x 6)."""
        return self.plant.CalcMassMatrix(self.context)

    def bias_torques(self) -> np.ndarray:
        """C_i(q_i, q̇_i) q̇_i, the Coriolis and centrifugal torques (6,)."""
        return self.plant.CalcBiasTerm(self.context)

    def gravity_torques(self) -> np.ndarray:
        """g_i(q_i) of eq. (3): the joint torques that balance gravity (6,)."""
        return -self.generalized_gravity_forces()

    def cartesian_inertia(self) -> np.ndarray:
        """D_i = (J_i M_i⁻¹ J_iᵀ)⁻¹, the inertia felt at the end-effector, eq. (22)."""
        J = self.jacobian()
        return np.linalg.inv(J @ np.linalg.solve(self.mass_matrix(), J.T))
