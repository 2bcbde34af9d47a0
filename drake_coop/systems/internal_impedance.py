"""The internal-force impedance of one arm, eqs. (12)–(15), tuned by eqs. (22)–(24).

    D_i Δẍ̃_i + B_i Δẋ̃_i + S_i Δx̃_i = Δh_Ii,     Δx̃_i = [x_id − x_ir; ξ̃_i]              (12), (13)

integrates the arm's reference trajectory x_ir (for the motion controller) from its desired
trajectory x_id (from the object's desired motion through the rigid grasp) and the internal-wrench
error. The law is :func:`drake_coop.math.impedance.follower_law` with leader x_id and follower
x_ir; ξ̃ and L̃ of (13)–(15) are ξ and L of (8)–(9) with R_ir in place of R_i. Eqs. (12) and (13)
as printed drop the tildes of Δẍ̃ and Δẋ̃; they are meant.

Sign convention, and a deviation from the paper: h_i is the wrench the end-effector exerts on the
object (eq. (3)), so a hand that squeezes too little (h_Ii short of h_Iid along the grasp line)
must move its reference *into* the object, i.e. make x_id − x_ir point outwards. That needs

    Δh_Ii = h_Ii − h_Iid,

the opposite of the paper's printed Δh_Ii = h_Iid − h_Ii, which with this h makes the stiff grasp
diverge within tens of milliseconds (``docs/conventions.md``, deviation 3;
``tests/systems/test_stages.py`` checks the stage's sign; ``tests/run/test_paper_scenario.py`` shows
the printed sign diverging in the full closed loop).

D_i, S_i, B_i are computed once, before the run, from the arm's Cartesian inertia at its initial
configuration (eq. (22)) and kept constant, as Proposition 1 requires.

The state x_ir (pose and twist) advances once per period by a semi-implicit Euler step; the output
at a tick is that state with the acceleration computed from the inputs at the same tick, so the
motion controller sees no extra delay (:mod:`drake_coop.systems.impedance_stage`).
"""

import numpy as np
from pydrake.systems.framework import BasicVector

from drake_coop.math.signals import MOTION_SIZE
from drake_coop.systems.impedance_stage import ImpedanceStage


class InternalImpedance(ImpedanceStage):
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
    (6 each, [f; μ], world), ``reference_motion`` x_ir (24, with its acceleration). ``inertia``,
    ``stiffness``, ``damping`` are D_i, S_i, B_i (6 x 6, from the tuning (22)–(24));
    keyword-only, so that they cannot be swapped silently.
    """

    def __init__(self, *, inertia, stiffness, damping, initial_motion: np.ndarray,
                 period: float = 1e-3, name: str = "internal_impedance"):
        super().__init__(inertia=inertia, damping=damping, stiffness=stiffness,
                         initial_motion=initial_motion, period=period,
                         output_name="reference_motion")
        self.set_name(name)
        self._desired = self.DeclareVectorInputPort("desired_motion", MOTION_SIZE)
        self._internal = self.DeclareVectorInputPort("internal_wrench", 6)
        self._desired_internal = self.DeclareVectorInputPort("desired_internal_wrench", 6)
        # A numeric parameter of the context: +1, Δh_I = h_I − h_Id (stable, see the module
        # docstring); −1 gives the paper's printed h_Id − h_I, so that a test can show, on a
        # context of the production diagram, that it diverges.
        self._sign = self.DeclareNumericParameter(BasicVector([1.0]))
        self._wrench_error = np.empty(6)

    def set_wrench_error_sign(self, context, sign: float) -> None:
        """Set the sign of Δh_I in this stage's ``context`` (+1: h_I − h_Id, the default)."""
        context.get_mutable_numeric_parameter(self._sign).SetAtIndex(0, float(sign))

    def leader_vector(self, context) -> np.ndarray:
        """x_id (24)."""
        return self._desired.Eval(context)

    def wrench(self, context, leader, state) -> np.ndarray:
        """Δh_Ii = h_Ii − h_Iid (times the context's wrench-error sign)."""
        error = np.subtract(self._internal.Eval(context), self._desired_internal.Eval(context),
                            out=self._wrench_error)
        error *= context.get_numeric_parameter(self._sign).GetAtIndex(0)
        return error
