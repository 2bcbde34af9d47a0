"""Builders that wire the cooperative plant, its sensors and controllers in a DiagramBuilder."""

from drake_coop.diagrams.cooperative_plant import (
    ArmHandles,
    CooperativePlant,
    add_cooperative_plant,
)
from drake_coop.diagrams.hold import HOLD_CONTROLLERS, HoldDiagram, build_hold_diagram

__all__ = [
    "ArmHandles",
    "CooperativePlant",
    "HOLD_CONTROLLERS",
    "HoldDiagram",
    "add_cooperative_plant",
    "build_hold_diagram",
]
