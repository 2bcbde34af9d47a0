"""The internal-force impedance of one arm, eqs. (12)–(15), tuned by eqs. (22)–(24).

    D_i Δẍ̃_i + B_i Δẋ̃_i + S_i Δx̃_i = Δh_Ii,     Δx̃_i = [x_id − x_ir; ξ̃_i]              (12), (13)

integrates the arm's reference trajectory x_ir (for the motion controller) from its desired
trajectory x_id (from the object's desired motion through the rigid grasp) and the internal-wrench
error. The law is :func:`drake_coop.impedance.follower_acceleration` with leader x_id and follower
x_ir; ξ̃ and L̃ of (13)–(15) are ξ and L of (8)–(9) with R_ir in place of R_i. Eqs. (12) and (13)
as printed drop the tildes of Δẍ̃ and Δẋ̃; they are meant.

Sign convention, and a deviation from the paper: h_i is the wrench the end-effector exerts on the
object (eq. (3)), so a hand that squeezes too little (h_Ii short of h_Iid along the grasp line)
must move its reference *into* the object, i.e. make x_id − x_ir point outwards. That needs

    Δh_Ii = h_Ii − h_Iid,

the opposite of the paper's printed Δh_Ii = h_Iid − h_Ii, which with this h makes the stiff grasp
diverge within tens of milliseconds (``shared/notes/cascade-findings.md``;
``tests/test_stages.py`` checks the stage's sign; ``tests/test_paper_scenario.py`` shows the
printed sign diverging in the full closed loop).

D_i, S_i, B_i are computed once, before the run, from the arm's Cartesian inertia at its initial
configuration (eq. (22)) and kept constant, as Proposition 1 requires.

The state x_ir (pose and twist) advances once per period by a semi-implicit Euler step; the output
at a tick is that state with the acceleration computed from the inputs at the same tick, so the
motion controller sees no extra delay.
"""

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_coop.errors import OrientationErrorTooLarge
from drake_coop.impedance import follower_acceleration, integrate_motion
from drake_coop.signals import MOTION_SIZE, pack_motion, unpack_motion

#: Layout of the discrete state: p_r (3), R_r (9, row-major), twist_r (6).
_STATE_SIZE = 18


class InternalImpedance(LeafSystem):
    """x_ir from x_id and the internal-wrench error, by the impedance law (12).

    .. pydrake_system::

        name: InternalImpedance
        input_ports:
        - desired_motion
        - internal_wrench
        - desired_internal_wrench
        output_ports:
        - reference_motion

    ``desired_motion`` x_id (24), ``internal_wrench`` h_Ii and ``desired_internal_wrench`` h_Iid
    (6 each, [f; μ], world), ``reference_motion`` x_ir (24, with its acceleration).
    """

    def __init__(self, inertia, stiffness, damping, initial_motion: np.ndarray,
                 period: float = 1e-3, name: str = "internal_impedance"):
        super().__init__()
        self.set_name(name)
        self.inertia = np.array(inertia, dtype=float)
        self.stiffness = np.array(stiffness, dtype=float)
        self.damping = np.array(damping, dtype=float)
        self._inverse_inertia = np.linalg.inv(self.inertia)
        #: +1: Δh_I = h_I − h_Id (stable, see the module docstring); −1 gives the paper's
        #: printed h_Id − h_I, kept so that a test can show that it diverges.
        self.wrench_error_sign = 1.0
        self._period = period
        self._desired = self.DeclareVectorInputPort("desired_motion", MOTION_SIZE)
        self._internal = self.DeclareVectorInputPort("internal_wrench", 6)
        self._desired_internal = self.DeclareVectorInputPort("desired_internal_wrench", 6)
        p, R, twist, _ = unpack_motion(np.asarray(initial_motion, dtype=float))
        initial = np.concatenate((p, R.reshape(9), twist))
        self._state_index = self.DeclareDiscreteState(initial)
        self._reference = self.DeclareVectorOutputPort(
            "reference_motion", BasicVector(MOTION_SIZE), self._calc_reference,
            prerequisites_of_calc={self.all_input_ports_ticket(), self.xd_ticket()},
        )
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self._motion = np.empty(MOTION_SIZE)

    def reference_acceleration(self, context) -> tuple[np.ndarray, np.ndarray]:
        """([ẍ_ir; ω̇_ir], [Δx̃_i; Δẋ̃_i]) at ``context``."""
        state = context.get_discrete_state(self._state_index).get_value()
        follower = (state[:3], state[3:12].reshape(3, 3), state[12:])
        wrench_error = self._internal.Eval(context) - self._desired_internal.Eval(context)
        wrench_error *= self.wrench_error_sign
        try:
            return follower_acceleration(unpack_motion(self._desired.Eval(context)), follower,
                                         self._inverse_inertia, self.damping, self.stiffness,
                                         wrench_error)
        except OrientationErrorTooLarge as error:
            raise OrientationErrorTooLarge(
                f"{self.get_name()} at t = {context.get_time():.6g} s: {error}") from error

    def _calc_reference(self, context, output):
        state = context.get_discrete_state(self._state_index).get_value()
        acceleration, _ = self.reference_acceleration(context)
        output.SetFromVector(pack_motion(state[:3], state[3:12], state[12:], acceleration,
                                         out=self._motion))

    def _update(self, context, discrete_state):
        state = context.get_discrete_state(self._state_index).get_value()
        acceleration = self._reference.Eval(context)[18:]
        p, R, twist = integrate_motion(state[:3], state[3:12].reshape(3, 3), state[12:],
                                       acceleration, self._period)
        discrete_state.set_value(self._state_index, np.concatenate((p, R.reshape(9), twist)))
