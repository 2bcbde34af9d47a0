"""The one-period map of :mod:`drake_coop.stability.multipliers`: its own semi-explicit Euler steps
are Drake's ``Simulator``'s."""

import numpy as np
import pytest
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from drake_coop.config.scenario import Scenario
from drake_coop.diagrams.integration import grasp_simulator_config
from drake_coop.diagrams.scenario_diagram import build_diagram
from drake_coop.stability import multipliers as analysis


@pytest.fixture(scope="module")
def paper_at_rest():
    built = build_diagram(Scenario())
    config = grasp_simulator_config(built.diagram)
    simulator = Simulator(built.diagram)
    ApplySimulatorConfig(config, simulator)
    simulator.Initialize()
    return built.diagram, simulator, config


def test_the_period_map_takes_the_simulators_steps(paper_at_rest):
    diagram, simulator, config = paper_at_rest
    context = simulator.get_context()
    assert analysis._fixed_substeps(1e-3, config) == 6
    x0 = analysis._state_vector(context)
    ours = analysis._period_map(diagram, context, 1e-3, config)
    drakes = analysis._period_map(diagram, context, 1e-3, config, use_simulator=True)
    rng = np.random.default_rng(1)
    for x in (x0, x0 + 1e-6 * rng.standard_normal(x0.size)):
        np.testing.assert_allclose(ours(x), drakes(x), rtol=0, atol=1e-15)
    # ... and leaves the context it started from as it was
    np.testing.assert_array_equal(analysis._state_vector(context), x0)


def test_the_multipliers_are_the_simulators(paper_at_rest, monkeypatch):
    diagram, simulator, config = paper_at_rest
    context = simulator.get_context()
    ours = analysis.closed_loop_multipliers(diagram, context, 1e-3, config)
    period_map = analysis._period_map
    monkeypatch.setattr(analysis, "_period_map",
                        lambda *args, **kwargs: period_map(*args, use_simulator=True))
    drakes = analysis.closed_loop_multipliers(diagram, context, 1e-3, config)
    np.testing.assert_allclose(np.sort_complex(ours), np.sort_complex(drakes), atol=1e-9)
    assert analysis.spectral_radius(ours) == pytest.approx(0.99096, abs=1e-5)


def test_other_integrators_go_through_a_simulator():
    config = grasp_simulator_config(build_diagram(Scenario()).diagram, 1e-3, "runge_kutta3")
    assert analysis._fixed_substeps(1e-3, config) == 0
    config.integration_scheme = "semi_explicit_euler"
    config.max_step_size = 0.3e-3  # not a divisor of the period
    assert analysis._fixed_substeps(1e-3, config) == 0


def test_the_jacobian_is_taken_on_so3(paper_at_rest):
    """Rotations are perturbed and read back on SO(3): 6 coordinates fewer per rotation matrix,
    1 per quaternion, and at a fixed point the read-back inverts the perturbation."""
    diagram, simulator, config = paper_at_rest
    context = simulator.get_context()
    x0 = analysis._state_vector(context)
    rotations, quaternions = analysis._charts(diagram, context)
    assert (len(rotations), len(quaternions)) == (3, 1)  # two internal, one external; the ball
    for block in rotations:  # the indices found are where the rotations are
        R = x0[block].reshape(3, 3)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(x0[quaternions[0]]), 1.0, atol=1e-12)
    tangent, read_back, scales = analysis._tangent_space(x0, x0, rotations, quaternions)
    assert tangent.shape == (x0.size, x0.size - 6 * 3 - 1) == read_back.T.shape
    np.testing.assert_allclose(read_back @ tangent, np.eye(scales.size), atol=1e-14)
    # a tangent step is a turn: to first order it stays a rotation / a unit quaternion
    for block in rotations:
        for j in range(tangent.shape[1]):
            R = (x0 + 1e-6 * tangent[:, j])[block].reshape(3, 3)
            assert np.abs(R @ R.T - np.eye(3)).max() < 1e-11


def test_loaded_sensors_give_no_false_marginal_radius():
    """Held with its squeeze in the sensors (10 N), the loop's slowest mode is the squeeze's
    rotational one, −5.58 rad/s (docs/stability.md): ρ = 0.99443. The redundant coordinates
    of rotation matrices, differenced as plain numbers, made Jordan blocks at 1 that the
    finite differences' round-off split into rings of |μ| = 1 + 3e-8 there: a false marginal
    radius (1.0000000, measured before this was fixed)."""
    from drake_coop.stability.holds import held_radius

    built = build_diagram(Scenario())
    X_WO = built.scenario.plant.ball.initial_pose.GetDeterministicValue()
    radius = held_radius(built, X_WO, built.scenario.task.squeeze_end + 0.1)
    assert radius == pytest.approx(np.exp(-5.577e-3), abs=2e-5)


def test_a_held_context_keeps_its_time_and_the_pressed_hold_is_a_rest():
    """The hold at the end of the paper's motion presses the commanded 5 N: the held context is
    at t = 0.7 s (the contact ramp's end; ApplySimulatorConfig alone would put it at 0, where
    the task commands no contact force and no squeeze), and from it the cell stays at rest:
    over 0.1 s the ball moves by less than 5 µm (measured 1.5 µm) and the contact force stays
    within 1 % of 5 N (measured 5.005–5.020 N, the ball's µm-scale sag under its weight)."""
    from drake_coop.diagrams.integration import resolve_simulator_config
    from drake_coop.stability.holds import end_of_motion_hold, end_of_motion_pose, held_context

    scenario = Scenario()
    built = build_diagram(scenario)
    time, depth = end_of_motion_hold(built)
    assert time == pytest.approx(0.7) and depth == pytest.approx(5.0 / 1e4)
    held = held_context(built, end_of_motion_pose(built), time, depth)
    period = built.controller.period
    simulator = analysis.simulator_from(built.diagram, resolve_simulator_config(
        built.diagram, period, scenario.simulation.simulator, context=held), held)
    simulator.Initialize()
    context = simulator.get_context()
    assert context.get_time() == pytest.approx(0.7)
    plant, ball = built.cell.plant, built.cell.ball
    port = built.cell.ball_contact_wrench_output_port()
    heights, forces, start = [], [], context.get_time()
    for k in range(101):
        simulator.AdvanceTo(start + k * period)
        heights.append(plant.EvalBodyPoseInWorld(plant.GetMyContextFromRoot(context),
                                                 ball).translation()[2])
        forces.append(port.Eval(port.get_system().GetMyContextFromRoot(context))[5])
    assert np.ptp(heights) < 5e-6
    np.testing.assert_allclose(forces, 5.0, rtol=0.01)


@pytest.mark.parametrize("scheme", ["implicit_euler", "radau3"])
def test_an_error_controlled_scheme_is_checked_on_the_continuous_loop(scheme):
    from drake_coop.run import prepare_run

    scenario = Scenario()
    scenario.simulation.simulator.integration_scheme = scheme
    prepared = prepare_run(scenario, check_path=False)  # no longer refused (ρ 3.31, 1.28)
    assert prepared.simulator_config.use_error_control
    assert prepared.radius == pytest.approx(0.990952, abs=1e-6)  # the explicit step's loop


def test_a_fixed_implicit_step_is_differenced_above_its_newton_residue(paper_at_rest):
    from pydrake.systems.analysis import SimulatorConfig

    diagram, simulator, _ = paper_at_rest
    implicit = SimulatorConfig(integration_scheme="implicit_euler", max_step_size=1e-3,
                               use_error_control=False, publish_every_time_step=False)
    checked, step = analysis.checked_integration(diagram, simulator.get_context(), 1e-3,
                                                 implicit)
    assert checked is implicit and step == analysis.IMPLICIT_RELATIVE_STEP
    radius = analysis.initial_spectral_radius(diagram, 1e-3, implicit)
    assert radius == pytest.approx(0.99122, abs=2e-4)  # implicit Euler at 1 ms, not 1.61
