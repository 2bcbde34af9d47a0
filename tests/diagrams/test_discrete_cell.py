"""The discrete cell: Drake's SAP plant at 1 ms, each sensor a hexapod of compliant distance
constraints (drake_coop.systems.wrench_sensor.HexapodSensor), on the real plant."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import DiagramBuilder

from drake_coop.config.plant import discrete_formulation
from drake_coop.config.scenario import Scenario, load_scenario, scenario_yaml
from drake_coop.diagrams.cell import add_cell
from drake_coop.errors import ConfigError
from drake_coop.math.spatial import BALL_POSITION, BALL_VELOCITY
from drake_coop.run import run_scenario
from drake_coop.systems.wrench_sensor import HexapodSensor, hexapod_legs


def _discrete(scenario: Scenario) -> Scenario:
    scenario.plant.formulation = discrete_formulation(1e-3)
    return scenario


@pytest.fixture(scope="module")
def discrete_run():
    """The paper's scenario on the discrete cell (its task at the paper's pace: five times
    faster, the plant's step after the controllers' tick costs the free motion its bounds)."""
    scenario = _discrete(Scenario())
    scenario.simulation.path_checks = 0
    return run_scenario(scenario)


def test_the_paper_task_on_the_discrete_cell_meets_its_commands(discrete_run):
    assert discrete_run.status == "met", discrete_run.summary["missed"]
    contact = discrete_run.summary["contact"]
    assert abs(contact["contact_force_N"] - 5.0) < 0.1
    assert discrete_run.summary["closed_loop_spectral_radius"] < 1.0


def test_the_hexapod_has_the_grasps_stiffness_on_every_axis():
    """A ball moved by 1 µm along, or turned by 1 µrad about, each axis of an arm's tool frame:
    its sensor reads k_t (2.5e5 N/m) and k_r (2.5e3 N m/rad) back, as the bushing does."""
    config = _discrete(Scenario()).plant
    builder = DiagramBuilder()
    cell = add_cell(builder, config)
    diagram = builder.Build()
    assert isinstance(cell.arms[0].bushing, HexapodSensor)
    context = diagram.CreateDefaultContext()
    plant_context = cell.plant.GetMyContextFromRoot(context)
    X_WB = cell.plant.GetFreeBodyPose(plant_context, cell.ball)
    tool = cell.arms[0].tool_frame.CalcPoseInWorld(plant_context).rotation()
    sensors = cell.sensors.GetMyContextFromRoot(context)
    port = cell.sensors.GetOutputPort(f"{cell.arms[0].name}_measured_wrench")
    base = port.Eval(sensors).copy()
    for axis in range(3):
        e = tool.matrix()[:, axis]
        cell.plant.SetFreeBodyPose(plant_context, cell.ball, RigidTransform(
            X_WB.rotation(), X_WB.translation() + 1e-6 * e))
        force = port.Eval(sensors)[:3] - base[:3]
        np.testing.assert_allclose(force, -2.5e5 * 1e-6 * e, atol=2e-3)
        cell.plant.SetFreeBodyPose(plant_context, cell.ball, RigidTransform(
            RotationMatrix(_turn(e, 1e-6)) @ X_WB.rotation(), X_WB.translation()))
        moment = port.Eval(sensors)[3:] - base[3:]
        assert moment @ e == pytest.approx(-2.5e3 * 1e-6, rel=0.05)
    cell.plant.SetFreeBodyPose(plant_context, cell.ball, X_WB)


def _turn(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' rotation by ``angle`` about the unit ``axis``."""
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def test_the_hexapod_matches_the_grasps_damping_on_every_axis():
    k_0, c_0, k_1, c_1, offset = hexapod_legs(2.5e5, 2.5e3, 63.2, 0.4)
    assert offset == 0.1
    assert k_0 + 2 * k_1 == pytest.approx(2.5e5) and 2 * k_1 * offset**2 == pytest.approx(2.5e3)
    assert c_0 + 2 * c_1 == pytest.approx(63.2) and 2 * c_1 * offset**2 == pytest.approx(0.4)


def test_the_sensors_balance_the_balls_momentum_on_the_discrete_cell(discrete_run):
    """Over the run's 1 ms steps in contact (from 0.6 s: pressing, squeezing, held):
    m Δv / h = Σ f_i + f_contact − m g, with each sensor's force and the contact force read at
    the state the step ended in (SAP is implicit). During the free motion the two differ by up
    to 0.03 N at the motion's peak speed (docs/cell.md), which this test does not cover."""
    logs = discrete_run.logs
    scenario = discrete_run.scenario
    mass, h = scenario.plant.ball.mass, 1e-3
    velocity = logs["ball_state"][:, BALL_VELOCITY]
    forces = sum(logs[f"{arm.name}.measured_wrench"][:, :3] for arm in scenario.plant.arms)
    contact = logs["ball_contact_wrench"][:, 3:]
    weight = np.array([0.0, 0.0, -mass * scenario.plant.gravity])
    residual = mass * np.diff(velocity, axis=0) / h - (forces[1:] + contact[1:] + weight)
    in_contact = logs["time"][1:] > 0.6
    assert np.abs(residual[in_contact]).max() < 1e-3
    assert np.abs(forces).max() > 1.0  # the squeeze is in the sensors
    assert np.ptp(logs["ball_state"][:, BALL_POSITION][:, 2]) > 0.04  # the ball moved


def test_a_stiff_grasp_runs_on_the_discrete_cell():
    """1e7 N/m sensors at the same 1 ms step (the continuous cell needs 26 µs steps there)."""
    scenario = _discrete(Scenario())
    scenario.simulation.path_checks = 0
    scenario.plant.grasp.translational_stiffness = 1e7
    scenario.plant.grasp.rotational_stiffness = 1e5
    result = run_scenario(scenario)
    assert result.status == "met", result.summary["missed"]
    assert result.summary["integrator"]["step_s"] == pytest.approx(1e-3)


@pytest.mark.parametrize("edit, match", [
    (lambda s: setattr(s.plant.formulation, "discrete_contact_approximation", "tamsi"),
     r"^plant\.formulation\.discrete_contact_approximation = 'tamsi': a discrete cell takes "
     r"'sap'"),
    (lambda s: setattr(s.plant.formulation, "time_step", 0.02),
     r"^plant\.formulation\.time_step = 0\.02: must be 0 \(a continuous plant\) or within"),
    (lambda s: setattr(s.plant.formulation, "time_step", 3e-4),
     r"^plant\.formulation\.time_step = 0\.0003: must divide the control period"),
])
def test_a_discrete_formulation_is_checked(edit, match):
    scenario = _discrete(Scenario())
    edit(scenario)
    with pytest.raises(ConfigError, match=match):
        load_scenario(scenario_yaml(scenario))
