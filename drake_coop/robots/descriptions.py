"""The arms the cell can be built with: each a model file and the names of its frames.

An arm is data: :data:`ARM_DESCRIPTIONS` maps a name to an :class:`ArmDescription` (where its
model file is, which frame is welded to the world at the arm's base pose, which frame is the
flange its F/T sensor sits on). Everything that parses an arm — the cell's plant
(:mod:`drake_coop.diagrams.cell`), each controller's own model of it
(:class:`~drake_coop.robots.arm_model.ArmModel`), the tests' single-arm plants — goes through
:func:`add_arm`, so a new arm is a model file Drake parses and one row here.
"""

import dataclasses as dc

from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from drake_coop import models


@dc.dataclass(frozen=True)
class ArmDescription:
    """One arm's model: its file and its frames' names."""

    url: str          #: the model file, ``package://...`` (resolved by :func:`models.make_parser`)
    base_frame: str   #: the frame welded to the world at the arm's base pose
    tool_frame: str   #: the flange's frame T_i: the F/T sensor's face, where the hand holds


#: Every arm the cell can be built with, by name; :data:`DEFAULT_ARM` is the paper's.
ARM_DESCRIPTIONS: dict[str, ArmDescription] = {
    "drake_coop_arm": ArmDescription(models.ARM_URL, models.BASE_LINK, models.TOOL_FRAME),
}
#: The human-sized six-joint arm of ``models/arm.sdf`` (its header gives its dimensions).
DEFAULT_ARM = "drake_coop_arm"


def add_arm(plant: MultibodyPlant, description: ArmDescription, X_WB: RigidTransform,
            scope: str | None = None) -> ModelInstanceIndex:
    """Parse ``description``'s model into ``plant`` (its names under ``scope::``, if given) and
    weld its base frame to the world at X_WB; its model instance."""
    (instance,) = models.make_parser(plant, scope).AddModels(url=description.url)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(description.base_frame, instance),
                     X_WB)
    return instance
