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
    """The paper's scenario on the discrete cell."""
    scenario = _discrete(Scenario())
    scenario.simulation.path_checks = 0
    return run_scenario(scenario)


def test_the_paper_task_on_the_discrete_cell_meets_its_commands(discrete_run):
    assert discrete_run.status == "met", discrete_run.summary["missed"]
    contact = discrete_run.summary["contact"]
    assert abs(contact["contact_force_N"] - 5.0) < 0.1
    assert discrete_run.summary["closed_loop_spectral_radius"] < 1.0
    # The plant steps as a discrete update after the torque holders' ticks (live output ports,
    # drake_coop.systems.ticks). With Drake's default sampled ports it stepped before them and
    # the ticks read the state one step ahead of their time: the free motion was 1.2e-4 m off
    # its path and the final hold drifted (rho 1.00008).
    assert discrete_run.summary["free"]["object_position_error_m"] < 3e-5
    assert discrete_run.summary["closed_loop_spectral_radius_final"] < 1.0


def test_under_friction_the_paper_task_sticks_past_its_turn_and_slips_back_later():
    """At μ = 0.5 the contact sticks with the ball turned about 2e-3 rad past the commanded turn
    (the external impedance's overshoot as the turn stops at the touch): missed over the paper's
    1 s. The motion controllers' wrench feed-forward then winds the hands' moment back until the
    contact slips, after the paper's window: by 2 s the turn is met (docs/cell.md, Friction)."""
    results = {}
    for duration in (1.0, 2.0):
        scenario = _discrete(Scenario())
        scenario.plant.environment.friction = 0.5
        scenario.simulation.path_checks = 0
        scenario.simulation.duration = duration
        results[duration] = run_scenario(scenario)
    short, long = results[1.0], results[2.0]
    assert short.summary["missed"] == ["contact.object_orientation"]
    assert 1.5e-3 < short.summary["contact"]["object_orientation_error_rad"] < 3e-3
    assert long.status == "met", long.summary["missed"]
    assert long.summary["contact"]["object_orientation_error_rad"] < 1e-3


def test_under_the_strongest_friction_the_paper_task_is_met_when_given_two_seconds():
    """At μ = 1.0 the stuck contact creeps (SAP's regularized stiction) while the wrench
    feed-forward winds the hands back: 8.9e-4 rad over 1.95–2.0 s, every command met."""
    scenario = _discrete(Scenario())
    scenario.plant.environment.friction = 1.0
    scenario.simulation.path_checks = 0
    scenario.simulation.duration = 2.0
    result = run_scenario(scenario)
    assert result.status == "met", result.summary["missed"]


def _pushed_ball(push_N: float, friction: float, press_N: float = 5.0, duration: float = 0.3):
    """A free ball on the cell's surface (μ = ``friction``, the discrete cell's contact law),
    pressed with ``press_N`` in all (its weight and a downward force through its centre) and
    pushed along x_w with ``push_N`` at the contact point (midway through the penetration),
    where the friction acts, so that neither turns it: its (x travelled, the contact's slip
    speed and friction force's magnitude at the end)."""
    from pydrake.common.value import AbstractValue
    from pydrake.multibody.math import SpatialForce
    from pydrake.multibody.plant import (
        AddMultibodyPlant,
        ExternallyAppliedSpatialForce,
    )
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.primitives import ConstantValueSource

    from drake_coop.diagrams.cell import add_ball_and_surface

    config = _discrete(Scenario()).plant
    config.environment.friction = friction
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(config.formulation, builder)
    ball, _ = add_ball_and_surface(plant, scene_graph, config)
    plant.Finalize()
    radius, weight = config.ball.radius, config.ball.mass * config.gravity
    depth = press_N / config.environment.stiffness
    forces = []
    for point, force in (([0.0, 0.0, 0.0], [0.0, 0.0, -(press_N - weight)]),
                         ([0.0, 0.0, -radius + 0.5 * depth], [push_N, 0.0, 0.0])):
        applied = ExternallyAppliedSpatialForce()
        applied.body_index, applied.p_BoBq_B = ball.index(), point
        applied.F_Bq_W = SpatialForce(np.zeros(3), np.array(force))
        forces.append(applied)
    source = builder.AddSystem(ConstantValueSource(AbstractValue.Make(forces)))
    builder.Connect(source.get_output_port(), plant.get_applied_spatial_force_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    start = [0.0, 0.0, config.environment.height + radius - depth]
    plant.SetFreeBodyPose(context, ball, RigidTransform(start))
    simulator.AdvanceTo(duration)
    x = plant.EvalBodyPoseInWorld(context, ball).translation()[0]
    results = plant.get_contact_results_output_port().Eval(context)
    assert results.num_point_pair_contacts() == 1  # still on the surface
    contact = results.point_pair_contact_info(0)
    return x, contact.slip_speed(), float(np.linalg.norm(contact.contact_force()[:2]))


@pytest.mark.parametrize("friction", [0.3, 0.5])
def test_a_push_below_the_friction_cone_is_held_and_one_above_slides(friction):
    """Pressed with 5 N: a push of 0.8 μN sticks (the friction force balances it; the ball
    creeps at most SAP's stiction tolerance, 1e-4 m/s), one of 1.1 μN slides against μN,
    accelerating at (1.1 − 1) μN / m. The contact force is Drake's own contact results."""
    limit, mass, duration = friction * 5.0, Scenario().plant.ball.mass, 0.1
    held, held_slip, held_friction = _pushed_ball(0.8 * limit, friction, duration=duration)
    assert held_slip < 1e-4
    assert abs(held) < 1e-4 * duration
    assert held_friction == pytest.approx(0.8 * limit, rel=1e-3)
    slid, slid_slip, slid_friction = _pushed_ball(1.1 * limit, friction, duration=duration)
    acceleration = 0.1 * limit / mass
    assert slid_slip > 100 * held_slip
    assert slid == pytest.approx(0.5 * acceleration * duration**2, rel=0.02)
    assert slid_friction == pytest.approx(limit, rel=1e-2)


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
    m Δv / h = Σ f_i + f_contact − m g, with each sensor's force read at the state the step
    ended in (SAP is implicit) and the contact force logged at the state it started from (the
    plant's live contact port gives the contact force of the step from the logged state).
    During the free motion the two differ by up to 0.03 N at the motion's peak speed
    (docs/cell.md), which this test does not cover."""
    logs = discrete_run.logs
    scenario = discrete_run.scenario
    mass, h = scenario.plant.ball.mass, 1e-3
    velocity = logs["ball_state"][:, BALL_VELOCITY]
    forces = sum(logs[f"{arm.name}.measured_wrench"][:, :3] for arm in scenario.plant.arms)
    contact = logs["ball_contact_wrench"][:, 3:]
    weight = np.array([0.0, 0.0, -mass * scenario.plant.gravity])
    residual = mass * np.diff(velocity, axis=0) / h - (forces[1:] + contact[:-1] + weight)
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


def test_faults_and_the_monitor_work_on_the_discrete_cell(discrete_run):
    """Drives that delay their torque by three ticks, on the discrete cell: the free motion's
    errors grow with it (position 1.8 times, internal force 5 times when measured), and the
    Lyapunov monitor is logged."""
    clean = discrete_run
    delayed_scenario = _discrete(Scenario())
    delayed_scenario.simulation.path_checks = 0
    delayed_scenario.faults.actuation.delay_ticks = 3
    delayed = run_scenario(delayed_scenario, analyze_final_hold=False, monitor=True)
    assert clean.status == "met" and delayed.status in ("met", "missed")
    free, clean_free = delayed.summary["free"], clean.summary["free"]
    assert free["object_position_error_m"] > 1.5 * clean_free["object_position_error_m"]
    assert max(free["internal_force_error_N"]) > 3 * max(clean_free["internal_force_error_N"])
    assert np.all(np.isfinite(delayed.logs["V3"])) and len(delayed.logs["V3"]) > 100


def test_compare_runs_on_the_discrete_cell(tmp_path):
    from drake_coop.studies.compare import compare_controllers

    scenario = _discrete(Scenario())
    scenario.simulation.path_checks = 0
    summaries = compare_controllers(scenario, tmp_path / "out",
                                    names=["HeckCascade", "HybridForcePosition"], workers=1)
    assert set(summaries) == {"HeckCascade", "HybridForcePosition"}
    assert summaries["HeckCascade"]["status"] == "met"
    assert summaries["HybridForcePosition"]["status"] in ("met", "missed")
    assert (tmp_path / "out" / "comparison.json").is_file()


@pytest.mark.parametrize("edit, match", [
    (lambda s: setattr(s.plant.formulation, "discrete_contact_approximation", "tamsi"),
     r"^plant\.formulation\.discrete_contact_approximation = 'tamsi': a discrete cell takes "
     r"one of 'sap', 'similar', 'lagged'"),
    (lambda s: setattr(s.plant.formulation, "time_step", 0.02),
     r"^plant\.formulation\.time_step = 0\.02: must be 0 \(a continuous plant\) or within"),
    (lambda s: setattr(s.plant.formulation, "time_step", 3e-4),
     r"^plant\.formulation\.time_step = 0\.0003: must divide the control period"),
    (lambda s: setattr(s.plant.formulation, "use_sampled_output_ports", True),
     r"^plant\.formulation\.use_sampled_output_ports = true: must be false on a discrete cell"),
])
def test_a_discrete_formulation_is_checked(edit, match):
    scenario = _discrete(Scenario())
    edit(scenario)
    with pytest.raises(ConfigError, match=match):
        load_scenario(scenario_yaml(scenario))
