"""The shared machinery of the two impedance stages: a frame that follows a leader.

Both impedances of the paper integrate a *follower* motion (x_ir behind x_id, eq. (12); x_od
behind x_oc, eq. (16)) under D ë + B ė + S e = w (:mod:`drake_coop.impedance`). ``ImpedanceStage``
holds the follower's pose and twist as discrete state, outputs them with the acceleration the law
gives at the current inputs (direct feed-through, so the next stage sees no extra tick of delay),
and advances them once per period by a semi-implicit Euler step. A subclass says what leads
(:meth:`leader`) and what wrench drives the error (:meth:`wrench`).
"""

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_coop.errors import OrientationErrorTooLarge
from drake_coop.impedance import follower_acceleration, integrate_motion
from drake_coop.signals import MOTION_SIZE, pack_motion, unpack_motion


class ImpedanceStage(LeafSystem):
    """A follower motion integrated under D ë + B ė + S e = w behind a leader (a base class).

    The state is [p (3); R (9, row-major); twist (6)]; the output port ``output_name`` carries the
    follower's motion (24, :mod:`drake_coop.signals`) with its acceleration. A subclass defines
    ``leader(context)`` -> (p, R, twist, acceleration) and ``wrench(context, leader, follower)``
    -> w (6).
    """

    def __init__(self, inertia, damping, stiffness, initial_motion: np.ndarray, period: float,
                 output_name: str):
        super().__init__()
        self.inertia = np.array(inertia, dtype=float)
        self.damping = np.array(damping, dtype=float)
        self.stiffness = np.array(stiffness, dtype=float)
        self._inverse_inertia = np.linalg.inv(self.inertia)
        self._period = period
        p, R, twist, _ = unpack_motion(np.asarray(initial_motion, dtype=float))
        self._state_index = self.DeclareDiscreteState(np.concatenate((p, R.reshape(9), twist)))
        self._motion = np.empty(MOTION_SIZE)
        self._follower_output = self.DeclareVectorOutputPort(
            output_name, BasicVector(MOTION_SIZE), self._calc_follower,
            prerequisites_of_calc={self.all_input_ports_ticket(), self.xd_ticket()},
        )
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)

    def follower_state(self, context):
        """The follower's (p, R, twist) at ``context``."""
        state = context.get_discrete_state(self._state_index).get_value()
        return state[:3], state[3:12].reshape(3, 3), state[12:]

    def follower_acceleration(self, context) -> tuple[np.ndarray, np.ndarray]:
        """(follower acceleration [a; α], errors [e; ė]) at ``context``."""
        leader = self.leader(context)
        follower = self.follower_state(context)
        try:
            return follower_acceleration(leader, follower, self._inverse_inertia, self.damping,
                                         self.stiffness, self.wrench(context, leader, follower))
        except OrientationErrorTooLarge as error:
            raise OrientationErrorTooLarge(
                f"{self.get_name()} at t = {context.get_time():.6g} s: {error}") from error

    def _calc_follower(self, context, output):
        p, R, twist = self.follower_state(context)
        acceleration, _ = self.follower_acceleration(context)
        output.SetFromVector(pack_motion(p, R, twist, acceleration, out=self._motion))

    def _update(self, context, discrete_state):
        p, R, twist = self.follower_state(context)
        acceleration = self._follower_output.Eval(context)[18:]
        p, R, twist = integrate_motion(p, R, twist, acceleration, self._period)
        discrete_state.set_value(self._state_index, np.concatenate((p, R.reshape(9), twist)))
