"""Every row of the arm-model table parses into a plant with the frames and joints it names."""

import pytest
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import RevoluteJoint

from drake_coop.models import ARM_DESCRIPTIONS, DEFAULT_ARM
from drake_coop.robots.descriptions import add_arm


@pytest.mark.parametrize("name", sorted(ARM_DESCRIPTIONS))
def test_each_arm_model_has_its_frames_and_its_joints(name):
    description = ARM_DESCRIPTIONS[name]
    plant = MultibodyPlant(time_step=0.0)
    X_WB = RigidTransform([0.1, -0.2, 0.8])
    instance = add_arm(plant, description, X_WB, scope="arm")
    plant.Finalize()
    context = plant.CreateDefaultContext()
    base = plant.GetFrameByName(description.base_frame, instance)
    assert base.CalcPoseInWorld(context).IsExactlyEqualTo(X_WB)
    assert plant.HasFrameNamed(description.tool_frame, instance)
    joints = [plant.get_joint(index) for index in plant.GetJointIndices(instance)]
    revolute = [joint.name() for joint in joints if isinstance(joint, RevoluteJoint)]
    assert revolute == list(description.joints)
    assert plant.num_actuators() == len(description.joints)
    assert len(description.home_deg) == len(description.joints)
    assert DEFAULT_ARM in ARM_DESCRIPTIONS
