"""Meshcat: the cell live in the browser, and a self-contained replay of a run.

:func:`add_meshcat` adds Drake's ``MeshcatVisualizer`` (the arms, the ball and the surface, their
illustration geometry) and ``ContactVisualizer`` (the ball's contact force as an arrow,
``CONTACT_ARROW_SCALE`` m per N) to a builder. Recording the visualizer during a run and publishing
the recording makes ``Meshcat.StaticHtml()`` a single HTML file that replays the run offline in any
browser (``replay.html`` in a run's output folder).
"""

from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams, Role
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
    meshcat.SetCameraPose(camera_in_world=[1.4, -1.2, 1.0], target_in_world=[0.3, 0.0, 0.5])
    return visualizer
