"""The contact force's rate fed forward over half a tick (branch ramp-feedforward; see the
MotionController's ``wrench_rate_lead``): the model's ḣ_o and its split to the arms."""

import numpy as np
from oracles import net_object_wrench

from drake_coop.signals import pack_motion
from drake_coop.systems.external_impedance import _object_wrench_rate
from drake_coop.systems.object_kinematics import WrenchRateShares

NORMAL = np.array([0.0, 0.0, 1.0])
TOUCH = np.array([0.0, 0.6, 0.5])


def _rate(position, velocity, acceleration, stiffness=1e4, damping=1.0):
    rate = np.empty(6)
    _object_wrench_rate(NORMAL, TOUCH, stiffness, damping,
                        pack_motion(position, np.eye(3), np.r_[velocity, 0, 0, 0],
                                    np.r_[acceleration, 0, 0, 0]), rate)
    return rate


def test_the_hands_push_harder_as_the_object_sinks_into_the_surface():
    """In contact and sinking at 1 mm/s, decelerating at 2 mm/s²: ḟ = S (1e-3) + B (−2e-3)
    (the surface pushes harder), so the hands' net force along n drops by as much."""
    rate = _rate(TOUCH - [0, 0, 1e-4], [0, 0, -1e-3], [0, 0, 2e-3])
    np.testing.assert_allclose(rate, [0, 0, -(1e4 * 1e-3 - 1.0 * 2e-3), 0, 0, 0], atol=1e-12)
    # out of contact, and in contact but the model's force not pushing: nothing to feed forward
    np.testing.assert_array_equal(_rate(TOUCH + [0, 0, 1e-4], [0, 0, -1e-3], [0, 0, 0]), 0.0)
    np.testing.assert_array_equal(_rate(TOUCH - [0, 0, 1e-6], [0, 0, 0.1], [0, 0, 0]), 0.0)


def test_the_shares_add_up_to_the_object_wrench_rate():
    """J_oᵀ of the arms' shares is ḣ_o, for a turned object and three uneven sticks."""
    sticks_O = np.array([[0.1, 0.0, 0.0], [-0.05, 0.08, 0.0], [0.0, -0.06, 0.07]])
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    motion = pack_motion([0.2, 0.5, 0.6], turn, np.zeros(6), np.zeros(6))
    rate = np.array([0.3, -0.2, 12.0, 0.01, 0.02, -0.03])
    system = WrenchRateShares(sticks_O)
    context = system.CreateDefaultContext()
    system.GetInputPort("object_motion").FixValue(context, motion)
    system.GetInputPort("object_wrench_rate").FixValue(context, rate)
    shares = system.GetOutputPort("arm_wrench_rates").Eval(context)
    np.testing.assert_allclose(net_object_wrench(shares, (turn @ sticks_O.T).T), rate,
                               atol=1e-12)
