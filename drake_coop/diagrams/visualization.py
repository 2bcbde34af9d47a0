"""Meshcat: the cell live in the browser, and a self-contained replay of a run.

:func:`add_meshcat` adds Drake's ``MeshcatVisualizer`` (the arms, the ball and the surface, their
illustration geometry) and ``ContactVisualizer`` (the ball's contact force as an arrow,
``CONTACT_ARROW_SCALE`` m per N) to a builder. Recording the visualizer during a run and publishing
the recording makes ``Meshcat.StaticHtml()`` a single HTML file that replays the run offline in any
browser (``replay.html`` in a run's output folder). Each arm stands on a drawn post
(:func:`add_mounts`).
"""

from pydrake.geometry import (
    Cylinder,
    Meshcat,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    Rgba,
    Role,
)
from pydrake.math import RigidTransform
from pydrake.multibody.meshcat import ContactVisualizer, ContactVisualizerParams
from pydrake.systems.framework import DiagramBuilder

from drake_coop.diagrams.cell import Cell

#: Length of the contact force arrow: 0.02 m per N (the paper's 5 N: 10 cm).
CONTACT_ARROW_SCALE = 0.02


def add_meshcat(builder: DiagramBuilder, cell: Cell,
                meshcat: Meshcat) -> MeshcatVisualizer:
    """Add the cell's visualizer and its contact-force visualizer; returns the visualizer."""
    meshcat.SetProperty("/Background", "visible", False)
    visualizer = MeshcatVisualizer.AddToBuilder(
        builder, cell.scene_graph, meshcat,
        MeshcatVisualizerParams(role=Role.kIllustration, prefix="cell"))
    ContactVisualizer.AddToBuilder(
        builder, cell.plant, meshcat,
        ContactVisualizerParams(newtons_per_meter=1.0 / CONTACT_ARROW_SCALE, radius=0.004))
    add_mounts(meshcat, cell)
    meshcat.SetCameraPose(camera_in_world=[1.4, -1.2, 1.0], target_in_world=[0.3, 0.0, 0.5])
    return visualizer


#: The posts the arms' bases stand on, drawn from the floor (z = 0) up to each base: radius (m)
#: and colour.
MOUNT_RADIUS = 0.04
MOUNT_COLOR = Rgba(0.55, 0.57, 0.6, 1.0)


def add_mounts(meshcat: Meshcat, cell: Cell) -> None:
    """Draw, under ``mounts/``, a post from the floor to each arm's base (illustration only: the
    plant welds the bases to the world); a base at or below the floor gets none."""
    for arm in cell.arms:
        base = arm.model.X_WB.translation()
        if base[2] <= 0.0:
            continue
        path = f"mounts/{arm.name}"
        meshcat.SetObject(path, Cylinder(MOUNT_RADIUS, base[2]), MOUNT_COLOR)
        meshcat.SetTransform(path, RigidTransform([base[0], base[1], 0.5 * base[2]]))
