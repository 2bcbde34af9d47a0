"""The compiled chain recursions (:mod:`drake_coop.robots.arm_chain`) are Drake's plant to
round-off."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw

from drake_coop.robots.arm_model import ArmModel


@pytest.mark.parametrize("gravity, scale", [(9.81, 1.0), (20.0, 1.3)])
def test_pose_jacobian_bias_and_inverse_dynamics_are_drakes(gravity, scale):
    model = ArmModel(RigidTransform(RollPitchYaw(0.1, -0.2, 0.3), [0.1, 0.3, 0.2]),
                     gravity=gravity, link_mass_scale=scale)
    chain = model.chain
    rng = np.random.default_rng(7)
    X, J, bias, torque = np.empty((3, 4)), np.empty((6, 6)), np.empty(6), np.empty(6)
    for _ in range(25):
        q, v, vdot = rng.uniform(-2, 2, 6), rng.uniform(-3, 3, 6), rng.uniform(-9, 9, 6)
        model.set_state(q, v)
        chain.kinematics(q, v, X, J, bias)
        chain.inverse_dynamics(q, v, vdot, torque)
        np.testing.assert_allclose(X, model.tool_pose_matrix(), rtol=0, atol=1e-14)
        pose = np.empty((3, 4))
        chain.tool_pose(q, pose)
        np.testing.assert_array_equal(pose, X)
        np.testing.assert_allclose(J, model.spatial_jacobian(), rtol=0, atol=1e-14)
        np.testing.assert_allclose(bias, model.spatial_bias_acceleration(), rtol=0, atol=1e-12)
        expected = model.inertial_torques(vdot) - model.generalized_gravity_forces()
        np.testing.assert_allclose(torque, expected, rtol=0,
                                   atol=1e-12 * max(1.0, np.abs(expected).max()))


def test_the_link_masses_come_from_the_models_context():
    light, heavy = (ArmModel(RigidTransform(), link_mass_scale=s).chain for s in (1.0, 2.0))
    np.testing.assert_allclose(heavy.mass, 2.0 * light.mass)
    np.testing.assert_allclose(heavy.inertia, 2.0 * light.inertia)
