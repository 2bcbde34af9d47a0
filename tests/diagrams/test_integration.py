"""The integrator for the stiff grasp: the step follows the plant's fastest mode, and must."""

import numpy as np
import pytest
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig

from drake_coop.config.plant import PlantConfig
from drake_coop.diagrams.hold import build_hold_diagram
from drake_coop.diagrams.integration import (
    STEP_SAFETY,
    check_simulator_config,
    grasp_simulator_config,
    plant_eigenvalues,
    stability_bound,
    stable_step,
)
from drake_coop.errors import NonFiniteSignalError


@pytest.fixture(scope="module")
def hold():
    return build_hold_diagram(PlantConfig())


def test_fastest_mode_is_the_ball_turning_in_its_grasp(hold):
    """|λ|max is the ball's rotation against n sensors: √(n (k_r + k_t r²) / I_ball)."""
    config = hold.cell.config
    grasp, ball = config.grasp, config.ball
    inertia = 0.4 * ball.mass * ball.radius**2
    expected = np.sqrt(len(config.arms) * (grasp.rotational_stiffness
                                           + grasp.translational_stiffness * ball.radius**2)
                       / inertia)
    fastest = np.abs(plant_eigenvalues(hold.diagram)).max()
    assert fastest == pytest.approx(expected, rel=0.03)


@pytest.mark.parametrize("zeta", [0.0, 0.05, 0.3, 0.5, 0.78, 0.99])
def test_stability_bound_is_exact_for_semi_explicit_euler(zeta):
    """Just below the bound the symplectic Euler step matrix is stable, just above it is not."""
    omega = 1e4
    eigenvalue = complex(-zeta * omega, omega * np.sqrt(1 - zeta**2))

    def radius(h):
        # v' = v + h(−ω² x − 2ζω v), x' = x + h v'
        step = np.array([[1 - 2 * zeta * omega * h, -h * omega**2],
                         [h * (1 - 2 * zeta * omega * h), 1 - (h * omega) ** 2]])
        return np.abs(np.linalg.eigvals(step)).max()

    h = stability_bound(eigenvalue) / omega
    assert radius(0.999 * h) <= 1.0 + 1e-12
    assert radius(1.001 * h) > 1.0


def test_step_divides_the_control_period_within_the_safety_margin(hold):
    config = grasp_simulator_config(hold.diagram, control_period=1e-3)
    limit = stable_step(plant_eigenvalues(hold.diagram))
    substeps = 1e-3 / config.max_step_size
    assert substeps == pytest.approx(round(substeps), abs=1e-9)
    assert config.max_step_size <= STEP_SAFETY * limit
    assert config.max_step_size > STEP_SAFETY * limit * (round(substeps) - 1) / round(substeps)
    assert not config.use_error_control


def test_too_large_explicit_step_is_refused_before_the_run(hold):
    bad = SimulatorConfig(integration_scheme="semi_explicit_euler", max_step_size=1e-3,
                          use_error_control=False)
    with pytest.raises(ValueError, match=r"simulator\.max_step_size = 0\.001 s.*allowed <"):
        check_simulator_config(bad, hold.diagram)
    check_simulator_config(grasp_simulator_config(hold.diagram), hold.diagram)


def test_an_unstable_step_diverges_with_a_named_error():
    """Past the limit the run blows up, and the failure names the system and the time."""
    hold = build_hold_diagram(PlantConfig())
    fastest = np.abs(plant_eigenvalues(hold.diagram)).max()
    simulator = Simulator(hold.diagram)
    ApplySimulatorConfig(SimulatorConfig(
        integration_scheme="semi_explicit_euler", max_step_size=1e-3 / np.floor(1e-3 * fastest / 3),
        use_error_control=False), simulator)
    with pytest.raises((NonFiniteSignalError, RuntimeError), match="not finite|non-finite|NaN"):
        simulator.AdvanceTo(0.2)


def test_the_scenario_simulator_config_auto_step_and_a_given_one(hold):
    """simulation.simulator is Drake's SimulatorConfig: a step of 0 is derived from the plant,
    a given step is used as given, and an unstable given step is refused, naming the field."""
    from drake_coop.config.scenario import default_simulator_config
    from drake_coop.diagrams.integration import resolve_simulator_config
    from drake_coop.errors import ConfigError

    requested = default_simulator_config()
    assert requested.max_step_size == 0.0
    auto = resolve_simulator_config(hold.diagram, 1e-3, requested)
    assert auto.max_step_size == grasp_simulator_config(hold.diagram, 1e-3).max_step_size
    given = SimulatorConfig(integration_scheme="semi_explicit_euler", max_step_size=1e-4,
                            use_error_control=False)
    assert resolve_simulator_config(hold.diagram, 1e-3, given).max_step_size == 1e-4
    implicit = SimulatorConfig(integration_scheme="implicit_euler", max_step_size=0.0,
                               accuracy=1e-4, use_error_control=True)
    resolved = resolve_simulator_config(hold.diagram, 1e-3, implicit)
    assert (resolved.max_step_size, resolved.accuracy, resolved.use_error_control) == (
        1e-3, 1e-4, True)
    unstable = SimulatorConfig(integration_scheme="semi_explicit_euler", max_step_size=1e-3,
                               use_error_control=False)
    with pytest.raises(ConfigError, match=r"simulation\.simulator\.max_step_size = 0\.001 s"):
        resolve_simulator_config(hold.diagram, 1e-3, unstable)
