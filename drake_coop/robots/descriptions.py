"""Parsing an arm of :data:`drake_coop.models.ARM_DESCRIPTIONS` into a plant.

Everything that parses an arm — the cell's plant (:mod:`drake_coop.diagrams.cell`), each
controller's own model of it (:class:`~drake_coop.robots.arm_model.ArmModel`), the tests'
single-arm plants — goes through :func:`add_arm`.
"""

from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from drake_coop import models
from drake_coop.models import ArmDescription


def add_arm(plant: MultibodyPlant, description: ArmDescription, X_WB: RigidTransform,
            scope: str | None = None) -> ModelInstanceIndex:
    """Parse ``description``'s model into ``plant`` (its names under ``scope::``, if given) and
    weld its base frame to the world at X_WB; its model instance."""
    (instance,) = models.make_parser(plant, scope).AddModels(url=description.url)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(description.base_frame, instance),
                     X_WB)
    return instance
