"""The contact force's rate fed forward over half a tick (``HeckCascade.wrench_rate_feedforward``;
see the MotionController's ``wrench_rate_lead``): the model's ḣ_o, its split to the arms, and the
contact force it makes follow (21) through the ramp."""

import numpy as np
from oracles import net_object_wrench

from drake_coop.math.signals import pack_motion
from drake_coop.systems.external_impedance import _object_wrench_rate
from drake_coop.systems.object_kinematics import WrenchRateShares

NORMAL = np.array([0.0, 0.0, 1.0])
TOUCH = np.array([0.0, 0.6, 0.5])


def _rate(position, velocity, acceleration, stiffness=1e4, damping=1.0, commanded=TOUCH):
    """The rate at x_od = (position, velocity, acceleration), x_oc at rest at ``commanded``."""
    rate = np.empty(6)
    _object_wrench_rate(NORMAL, TOUCH, stiffness, damping,
                        pack_motion(position, np.eye(3), np.r_[velocity, 0, 0, 0],
                                    np.r_[acceleration, 0, 0, 0]),
                        pack_motion(commanded, np.eye(3), np.zeros(6), np.zeros(6)), rate)
    return rate


def test_the_hands_push_harder_as_the_object_sinks_into_the_surface():
    """In contact and sinking at 1 mm/s, decelerating at 2 mm/s²: ḟ = S (1e-3) + B (−2e-3)
    (the surface pushes harder), so the hands' net force along n drops by as much."""
    rate = _rate(TOUCH - [0, 0, 1e-4], [0, 0, -1e-3], [0, 0, 2e-3])
    np.testing.assert_allclose(rate, [0, 0, -(1e4 * 1e-3 - 1.0 * 2e-3), 0, 0, 0], atol=1e-12)
    # out of contact, and in contact but the model's force not pushing: nothing to feed forward
    np.testing.assert_array_equal(_rate(TOUCH + [0, 0, 1e-4], [0, 0, -1e-3], [0, 0, 0]), 0.0)
    np.testing.assert_array_equal(_rate(TOUCH - [0, 0, 1e-6], [0, 0, 0.1], [0, 0, 0]), 0.0)
    # a model that believes the surface 2 mm higher than x_oc's (the real one): x_od 1 mm below
    # the believed surface is not yet in contact, and nothing is fed forward
    np.testing.assert_array_equal(
        _rate(TOUCH - [0, 0, 1e-3], [0, 0, -1e-3], [0, 0, 0], commanded=TOUCH - [0, 0, 2e-3]),
        0.0)


def test_the_shares_add_up_to_the_object_wrench_rate():
    """J_oᵀ of the arms' shares is ḣ_o, for a turned object and three uneven sticks."""
    sticks_O = np.array([[0.1, 0.0, 0.0], [-0.05, 0.08, 0.0], [0.0, -0.06, 0.07]])
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    motion = pack_motion([0.2, 0.5, 0.6], turn, np.zeros(6), np.zeros(6))
    rate = np.array([0.3, -0.2, 12.0, 0.01, 0.02, -0.03])
    system = WrenchRateShares(-sticks_O)  # grasp points p_OE_i = −(stick in the object frame)
    context = system.CreateDefaultContext()
    system.GetInputPort("object_motion").FixValue(context, motion)
    system.GetInputPort("object_wrench_rate").FixValue(context, rate)
    shares = system.GetOutputPort("arm_wrench_rates").Eval(context)
    np.testing.assert_allclose(net_object_wrench(shares, (turn @ sticks_O.T).T), rate,
                               atol=1e-12)


def _designed_contact_force(logs, start=0.45, step=1e-4, damping=1.0, stiffness=1e4):
    """The contact force of (21)'s designed response: x_od of D_o ẍ + (B_o − B_env) ẋ +
    (S_o − S_env) x = the same of x_oc's force-commanded pose (its position, velocity and
    acceleration, interpolated), from the logged x_od at ``start``, integrated by RK4; the force
    the surface's spring-damper (the plant's 1e4 N/m, 1 N s/m, at z = 0.5 m for the ball's
    centre) gives at that x_od."""
    t = logs["time"]
    leader, follower = logs["force_commanded_motion"], logs["desired_object_motion"]
    z_c, v_c, a_c = (lambda s, k=k: np.interp(s, t, leader[:, k]) for k in (2, 14, 20))

    def derivative(s, y):
        return np.array([y[1], a_c(s) + (6.28 * (v_c(s) - y[1]) + 98.7 * (z_c(s) - y[0])) / 0.1])

    first = int(np.argmin(np.abs(t - start)))
    y, s = np.array([follower[first, 2], follower[first, 14]]), t[first]
    force = np.full(t.size, np.nan)
    for k in range(first, t.size):
        while s < t[k] - 1e-12:
            k1 = derivative(s, y)
            k2 = derivative(s + step / 2, y + step / 2 * k1)
            k3 = derivative(s + step / 2, y + step / 2 * k2)
            k4 = derivative(s + step, y + step * k3)
            y, s = y + step / 6 * (k1 + 2 * k2 + 2 * k3 + k4), s + step
        depth = TOUCH[2] - y[0]
        force[k] = max(0.0, stiffness * depth - damping * y[1]) if depth > 0 else 0.0
    return force


def test_landing_at_rest_the_contact_force_follows_21_within_a_tenth_of_a_newton():
    """The contact force follows (21)'s designed response within 0.1 N through the
    ramp. Eq. (6) as printed (``wrench_rate_feedforward: false``) trails it by up to 0.14 N at
    0.70 s (the held J_iᵀ h_i short by ḣ T / 2 per hand); with the feed-forward, 0.048 N
    (measured)."""
    from drake_coop.config.scenario import Scenario
    from drake_coop.run import run_scenario

    gaps = {}
    for feedforward in (True, False):
        scenario = Scenario()
        scenario.task.touchdown_speed = 0.0
        scenario.controller.wrench_rate_feedforward = feedforward
        result = run_scenario(scenario, analyze_final_hold=False)
        assert result.status == "met"
        logs = result.logs
        designed = _designed_contact_force(logs)
        window = logs["time"] >= 0.5 - 1e-9
        gaps[feedforward] = np.abs(logs["ball_contact_wrench"][:, 5] - designed)[window].max()
    assert gaps[True] < 0.1 < 0.12 < gaps[False], gaps
