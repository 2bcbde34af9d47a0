"""The shared machinery of the two impedance stages: a frame that follows a leader.

Both impedances of the paper integrate a *follower* motion (x_ir behind x_id, eq. (12); x_od
behind x_oc, eq. (16)) under D ë + B ė + S e = w (:mod:`drake_coop.impedance`). ``ImpedanceStage``
holds the follower's pose and twist as discrete state, outputs them with the acceleration the law
gives at the current inputs (direct feed-through, so the next stage sees no extra tick of delay),
and advances them once per period by a semi-implicit Euler step. A subclass says what leads
(:meth:`leader_vector`) and what wrench drives the error (:meth:`wrench`).
"""

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_coop.impedance import LAW_OK, follower_law, integrate_follower, law_failure
from drake_coop.jit import kernel
from drake_coop.signals import ACCELERATION, MOTION_SIZE, ROTATION, unpack_motion

#: The follower state: [p (3); R (9, row-major); twist (6)], the first 18 entries of a motion.
STATE_SIZE = 18


class ImpedanceStage(LeafSystem):
    """A follower motion integrated under D ë + B ė + S e = w behind a leader (a base class).

    The state is [p (3); R (9, row-major); twist (6)]; the output port ``output_name`` carries the
    follower's motion (24, :mod:`drake_coop.signals`) with its acceleration. A subclass defines
    ``leader_vector(context)`` -> the leader's motion 24-vector and
    ``wrench(context, leader, state)`` -> w (6), given that vector and the follower state.
    """

    def __init__(self, *, inertia, damping, stiffness, initial_motion: np.ndarray,
                 period: float, output_name: str):
        super().__init__()
        self.inertia = np.array(inertia, dtype=float)
        self.damping = np.array(damping, dtype=float)
        self.stiffness = np.array(stiffness, dtype=float)
        self._inverse_inertia = np.linalg.inv(self.inertia)
        self._period = period
        self._state_index = self.DeclareDiscreteState(
            np.array(initial_motion, dtype=float)[:STATE_SIZE])
        self._errors = np.empty(12)
        self._follower_output = self.DeclareVectorOutputPort(
            output_name, BasicVector(MOTION_SIZE), self._calc_follower,
            prerequisites_of_calc={self.all_input_ports_ticket(), self.xd_ticket()},
        )
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)

    def follower_state(self, context):
        """The follower's (p, R, twist) at ``context``."""
        p, R, twist, _ = unpack_motion(self._state(context))
        return p, R, twist

    def _state(self, context) -> np.ndarray:
        return context.get_discrete_state(self._state_index).get_value()

    def _calc_follower(self, context, output):
        state = self._state(context)
        leader = self.leader_vector(context)
        status = follower_motion(leader, state, self._inverse_inertia, self.damping,
                                 self.stiffness, self.wrench(context, leader, state),
                                 output.get_mutable_value(), self._errors)
        if status != LAW_OK:
            error = law_failure(status, leader[ROTATION], state[ROTATION])
            raise type(error)(
                f"{self.get_name()} at t = {context.get_time():.6g} s: {error}") from error

    def _update(self, context, discrete_state):
        acceleration = self._follower_output.Eval(context)[ACCELERATION]
        integrate_follower(self._state(context), acceleration, self._period,
                           discrete_state.get_mutable_vector(self._state_index).get_mutable_value())


@kernel
def follower_motion(leader, state, inverse_inertia, damping, stiffness, wrench, out, errors):
    """:func:`~drake_coop.impedance.follower_law` on a follower state (18): writes the follower's
    motion (24: the state, then its acceleration) into ``out``; returns the law's status."""
    rotation = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            rotation[i, j] = state[3 + 3 * i + j]
    out[:STATE_SIZE] = state
    return follower_law(leader, state[0:3], rotation, state[12:18], inverse_inertia, damping,
                        stiffness, wrench, out[18:24], errors)
