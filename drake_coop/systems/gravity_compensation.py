"""Gravity compensation with the measured-wrench feed-forward: the arms just hold still.

τ_i = g_i(q_i) + J_iᵀ(q_i) h_i — eq. (6) with u_i = J̇_i q̇_i and no motion feedback: every
arm balances its own weight and the load h_i it feels through its sensor (eq. (3)). Started at the
consistent initial state (arms at rest, ball preloaded by its weight) the cell then stays at rest;
it is the plant's reference test and the baseline of the benchmarks. There is no feedback on
position, so a disturbance is not corrected: for holding against disturbances use a controller.
"""

from pydrake.systems.framework import LeafSystem

from drake_coop.robots.arm_model import ArmModel
from drake_coop.systems.ticks import declare_periodic_tick


class GravityCompensation(LeafSystem):
    """τ_i = g_i(q_i) + J_iᵀ h_i, computed every ``period`` seconds and held in between.

    .. pydrake_system::

        name: GravityCompensation
        input_ports:
        - arm_state
        - measured_wrench
        output_ports:
        - joint_torque

    ``arm_state`` is [q_i; q̇_i] (12), ``measured_wrench`` is h_i (6, [f; μ], world),
    ``joint_torque`` is τ_i (6). The torque is discrete state, updated at initialization and
    periodically, so the plant's integrator never calls into Python between control ticks; with
    ``before_plant_step`` (for a discrete plant) the tick lands before the plant's step at the
    same time (:mod:`drake_coop.systems.ticks`).
    """

    def __init__(self, arm: ArmModel, period: float = 1e-3, before_plant_step: bool = False):
        super().__init__()
        self._arm = arm
        n = arm.num_joints
        self._state = self.DeclareVectorInputPort("arm_state", 2 * n)
        self._wrench = self.DeclareVectorInputPort("measured_wrench", 6)
        self._arm_context = arm.declare_arm_context(self, self._state, positions_only=True)
        torque = self.DeclareDiscreteState(n)
        self.DeclareStateOutputPort("joint_torque", torque)
        self.DeclareInitializationDiscreteUpdateEvent(self._update)
        declare_periodic_tick(self, period, self._update, before_plant_step)

    def _update(self, context, discrete_state):
        arm_context = self._arm_context.Eval(context)
        torque = (self._arm.gravity_torques(arm_context)
                  + self._arm.jacobian(arm_context).T @ self._wrench.Eval(context))
        discrete_state.set_value(0, torque)
