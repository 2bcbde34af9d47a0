"""Builders that wire the cell, the task and a controller in a DiagramBuilder.

* :mod:`~drake_coop.diagrams.cell`: the hardware (plant, arms, ball, surface, F/T sensors) and
  its ports, no controller;
* :mod:`~drake_coop.diagrams.controllers`: the controllers a scenario chooses by its YAML tag;
* :mod:`~drake_coop.diagrams.scenario_diagram`: a scenario's whole diagram, logged;
* :mod:`~drake_coop.diagrams.logs`: the logged signals' names and layouts, the logs as a table;
* :mod:`~drake_coop.diagrams.hold`: the cell held at rest by any controller.
"""

from drake_coop.diagrams.cell import ArmHandles, Cell, add_cell

__all__ = ["ArmHandles", "Cell", "add_cell"]
