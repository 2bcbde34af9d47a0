"""The task-space inverse-dynamics motion controller of one arm, eqs. (6)–(10).

    τ_i = C_i q̇_i + g_i + J_iᵀ h_i + M_i J_i⁻¹ (u_i − J̇_i q̇_i)                        (6)

with the task-space input u_i of eq. (7) computed by
:func:`drake_coop.impedance.follower_acceleration` (leader x_ir, follower x_i, D = I, B = K_v,
S = K_p). Deviation from the paper as printed: (7) writes K_v,α ξ_i; the error dynamics (10)
need K_v,α ξ̇_i with ξ̇_i = L_iᵀ ω_ir − L_i ω_i (``tests/test_so3.py`` checks that identity;
``tests/test_stages.py`` fits (10) to a closed-loop step response).

The controller uses its own model of its arm (:class:`~drake_coop.arm_model.ArmModel`), runs every
``period`` seconds and holds its torque in between (discrete state). It clips the torque to the
arm's torque limits, as the drives would; a demand beyond a limit for longer than
``max_saturation_time`` stops the run with :class:`TorqueLimitError` (which arm, which joint, when).
"""


import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_coop.arm_model import ArmModel
from drake_coop.errors import NonFiniteSignalError, OrientationErrorTooLarge, TorqueLimitError
from drake_coop.impedance import follower_acceleration
from drake_coop.signals import MOTION_SIZE, unpack_motion


class MotionController(LeafSystem):
    """Inverse dynamics in task space with angle/axis errors and wrench feed-forward.

    .. pydrake_system::

        name: MotionController
        input_ports:
        - arm_state
        - measured_wrench
        - reference_motion
        output_ports:
        - joint_torque

    ``arm_state`` [q_i; q̇_i] (12); ``measured_wrench`` h_i (6, [f; μ], world);
    ``reference_motion`` x_ir with its twist and acceleration (24, see :mod:`drake_coop.signals`);
    ``joint_torque`` τ_i (6), held between updates.
    """

    def __init__(self, arm: ArmModel, kp, kv, period: float = 1e-3,
                 max_saturation_time: float = 0.01, name: str = "motion_controller"):
        super().__init__()
        self.set_name(name)
        self._arm = arm
        n = arm.num_joints
        self._n = n
        self._kp = np.diag(np.asarray(kp, dtype=float))
        self._kv = np.diag(np.asarray(kv, dtype=float))
        self._identity = np.eye(6)
        self._limits = arm.torque_limits
        self._max_saturation_time = max_saturation_time
        self._state = self.DeclareVectorInputPort("arm_state", 2 * n)
        self._wrench = self.DeclareVectorInputPort("measured_wrench", 6)
        self._reference = self.DeclareVectorInputPort("reference_motion", MOTION_SIZE)
        self._torque_group = self.DeclareDiscreteState(n)
        # The time the torque demand first exceeded a limit in the current stretch (-1: never).
        self._saturation_group = self.DeclareDiscreteState(np.array([-1.0]))
        self.DeclareStateOutputPort("joint_torque", self._torque_group)
        self.DeclareInitializationDiscreteUpdateEvent(self._update)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self._twist = np.empty(6)

    def task_space_input(self, context) -> tuple[np.ndarray, np.ndarray]:
        """(u_i, [Δx_i; Δẋ_i]) at ``context``: eq. (7) and the errors of eq. (8)."""
        x = self._state.Eval(context)
        self._arm.set_state(x[:self._n], x[self._n:])
        u, errors, _ = self._task_space_input(context, x)
        return u, errors

    def _task_space_input(self, context, x):
        """(u_i, errors, J_i) for the state ``x`` already set in the arm model."""
        arm = self._arm
        X = arm.tool_pose()
        J = arm.jacobian()
        np.matmul(J, x[self._n:], out=self._twist)
        follower = (X.translation(), X.rotation().matrix(), self._twist)
        u, errors = follower_acceleration(unpack_motion(self._reference.Eval(context)), follower,
                                          self._identity, self._kv, self._kp)
        return u, errors, J

    def _update(self, context, discrete_state):
        time = context.get_time()
        x = self._state.Eval(context)
        n = self._n
        arm = self._arm
        try:
            arm.set_state(x[:n], x[n:])
        except NonFiniteSignalError as error:
            raise NonFiniteSignalError(f"{self.get_name()} at t = {time:.6g} s: {error}") from error
        try:
            u, _, J = self._task_space_input(context, x)
        except OrientationErrorTooLarge as error:
            raise OrientationErrorTooLarge(
                f"{self.get_name()} at t = {time:.6g} s: {error}") from error
        u -= arm.bias_acceleration()
        torque = arm.inertial_torques(np.linalg.solve(J, u))  # M J⁻¹(u − J̇q̇) + C q̇
        torque += arm.gravity_torques()
        torque += J.T @ self._wrench.Eval(context)
        # One test for both: NaN fails every comparison, so "within limits" also means finite.
        saturated = not (np.abs(torque) <= self._limits).all()
        if saturated and not np.isfinite(torque).all():
            raise NonFiniteSignalError(
                f"{self.get_name()} at t = {time:.6g} s: non-finite torque {torque} "
                f"(state {x}, measured wrench {self._wrench.Eval(context)})")
        since = discrete_state.get_value(self._saturation_group)[0]
        if saturated:
            since = time if since < 0 else since
            if time - since > self._max_saturation_time:
                joint = int(np.argmax(np.abs(torque) / self._limits))
                raise TorqueLimitError(
                    f"{self.get_name()} at t = {time:.6g} s: joint {arm.joint_names[joint]!r} "
                    f"has demanded {torque[joint]:.4g} N m, beyond its limit "
                    f"{self._limits[joint]:g} N m, since t = {since:.6g} s (allowed "
                    f"{self._max_saturation_time:g} s)")
        else:
            since = -1.0
        if saturated:
            torque = np.clip(torque, -self._limits, self._limits)
        discrete_state.set_value(self._torque_group, torque)
        discrete_state.set_value(self._saturation_group, [since])
