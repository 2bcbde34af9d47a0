"""Shared fixtures: the paper's cooperative plant, built once per test module."""

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from drake_coop.config import PlantConfig
from drake_coop.diagrams import add_cooperative_plant


def build_plant(config: PlantConfig | None = None, export_actuation: bool = True):
    """The plant diagram alone, actuation inputs exported (to be fixed by the test)."""
    builder = DiagramBuilder()
    cell = add_cooperative_plant(builder, config or PlantConfig())
    if export_actuation:
        for i, arm in enumerate(cell.arms):
            builder.ExportInput(cell.actuation_input_port(i), f"{arm.name}_actuation")
    return builder.Build(), cell


@pytest.fixture(scope="module")
def paper_plant():
    """(diagram, cell) for the paper's default cell."""
    return build_plant()


def holding_torques(cell, wrenches) -> list[np.ndarray]:
    """τ_i = g_i(q_i) + J_iᵀ h_i at the initial state, arm by arm."""
    torques = []
    for arm, wrench in zip(cell.arms, wrenches, strict=True):
        arm.model.set_state(arm.initial_positions)
        torques.append(arm.model.gravity_torques() + arm.model.jacobian().T @ wrench)
    return torques
