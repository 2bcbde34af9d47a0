"""Shared fixtures: the paper's cooperative plant, built once per test module."""

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from drake_coop.config.plant import PlantConfig
from drake_coop.diagrams import add_cell


def build_plant(config: PlantConfig | None = None, export_actuation: bool = True):
    """The plant diagram alone, actuation inputs exported (to be fixed by the test)."""
    builder = DiagramBuilder()
    cell = add_cell(builder, config or PlantConfig())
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


def damped_response(t, mass, damping, stiffness, y0, y0_dot=0.0, force=0.0):
    """y(t) of m ÿ + b ẏ + k y = f (scalars, m, b, k > 0), from y(0), ẏ(0)."""
    t = np.asarray(t, dtype=float)
    offset = force / stiffness
    y0 = y0 - offset
    omega = np.sqrt(stiffness / mass)
    zeta = damping / (2.0 * np.sqrt(stiffness * mass))
    if np.isclose(zeta, 1.0, rtol=1e-12, atol=0):
        y = np.exp(-omega * t) * (y0 + (y0_dot + omega * y0) * t)
    elif zeta < 1.0:
        omega_d = omega * np.sqrt(1.0 - zeta**2)
        y = np.exp(-zeta * omega * t) * (
            y0 * np.cos(omega_d * t) + (y0_dot + zeta * omega * y0) / omega_d * np.sin(omega_d * t))
    else:
        root = omega * np.sqrt(zeta**2 - 1.0)
        r1, r2 = -zeta * omega + root, -zeta * omega - root
        c1 = (y0_dot - r2 * y0) / (r1 - r2)
        y = c1 * np.exp(r1 * t) + (y0 - c1) * np.exp(r2 * t)
    return offset + y
