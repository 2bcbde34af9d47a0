"""The one-period map of :mod:`drake_coop.analysis`: its own semi-explicit Euler steps are
Drake's ``Simulator``'s."""

import numpy as np
import pytest
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from drake_coop import analysis
from drake_coop.diagrams.scenario_diagram import build_diagram
from drake_coop.integration import grasp_simulator_config
from drake_coop.scenario import Scenario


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
