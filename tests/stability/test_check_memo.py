"""The checks before a run, served from a built diagram's memo: a radius served for a scenario is
the radius computed afresh for it, for every field the shipped sweeps vary and for the surface's
material and the commanded forces; a check is served only where its held loop is the same. The
columns of states a tick overwrites are zero without a simulated period."""

from pathlib import Path

import numpy as np
import pytest

from drake_coop.config.keys import set_scenario_key
from drake_coop.config.scenario import Scenario, load_scenario
from drake_coop.diagrams.integration import resolve_simulator_config
from drake_coop.diagrams.scenario_diagram import DiagramCache, build_diagram
from drake_coop.errors import ConfigError
from drake_coop.run import prepare_run
from drake_coop.stability.holds import radius_memo
from drake_coop.stability.multipliers import PeriodMap, primed_context
from drake_coop.studies.sweep import read_sweep

SWEEPS = Path(__file__).resolve().parents[2] / "sweeps"
#: Fields the checks' held loops may or may not read, with a second value each.
CONTEXT_CHANGES = {"plant.environment.stiffness": 2e4, "plant.environment.damping": 3.0,
                   "plant.environment.damping_reference_force": 2.0,
                   "plant.environment.friction": 0.8, "task.squeeze_force": 12.0,
                   "task.contact_force": 3.0, "controller.motion.kp[2]": 650.0}


def _shipped_pairs() -> dict[str, tuple[Scenario, Scenario]]:
    """For every shipped sweep and axis, "SWEEP:KEY" -> (its first run's scenario, the first run
    that differs from it in that axis alone)."""
    pairs = {}
    for path in sorted(SWEEPS.glob("*.yaml")):
        runs = read_sweep(path).runs
        for key in runs[0].values:
            other = next(run for run in runs[1:] if all(
                (run.values[name] == runs[0].values[name]) != (name == key)
                for name in run.values))
            pairs[f"{path.stem}:{key}"] = (_short(load_scenario(runs[0].scenario_text)),
                                           _short(load_scenario(other.scenario_text)))
    for key, value in CONTEXT_CHANGES.items():
        pairs[f"paper:{key}"] = (_short(Scenario()), _short(set_scenario_key(Scenario(), key,
                                                                              value)))
    for controller in ("HybridForcePosition", "ObjectImpedance"):
        base = set_scenario_key(Scenario(), "controller", controller)
        for key in ("plant.environment.stiffness", "task.contact_force"):
            pairs[f"{controller}:{key}"] = (_short(base), _short(set_scenario_key(
                base, key, CONTEXT_CHANGES[key])))
    return pairs


def _short(scenario: Scenario) -> Scenario:
    scenario.simulation.duration = 0.6
    return scenario


PAIRS = _shipped_pairs()


def _radii(prepared) -> tuple:
    return prepared.radius, prepared.path_radii, prepared.end_radius


def _served(prepared) -> dict[str, int]:
    return {entry["check"]: entry["served"] for entry in prepared.check_timings}


def test_the_shipped_sweeps_vary_the_fields_checked_here():
    assert {name.partition(":")[2] for name in PAIRS} >= {
        "plant.environment.stiffness", "controller", "faults.sensors.noise_force_N",
        "faults.actuation.delay_ticks", "controller.rate", "faults.model.ball_mass_scale",
        "controller.contact_force_correction", *CONTEXT_CHANGES}


@pytest.mark.parametrize("name", sorted(PAIRS))
def test_a_served_radius_is_the_radius_computed_afresh(name):
    """A sweep's first run checked on a cache's diagram, then a run that differs from it in one
    axis on the same cache (served where its held loop is the same) against a fresh build."""
    base, variant = PAIRS[name]
    diagrams = DiagramCache()
    prepare_run(base, diagrams=diagrams)
    assert _outcome(variant, diagrams) == _outcome(variant, None)


def _outcome(scenario: Scenario, diagrams: DiagramCache | None):
    """The radii of ``scenario``'s checks, or the refusal naming the radius of the failed one
    (with friction the loop pressed into the surface is unstable)."""
    try:
        return _radii(prepare_run(scenario, diagrams=diagrams))
    except ConfigError as refusal:
        return str(refusal)


def test_a_sweep_over_the_surface_computes_the_start_and_the_path_once():
    diagrams = DiagramCache()
    first = prepare_run(_short(Scenario()), diagrams=diagrams)
    assert sum(_served(first).values()) == 0
    for stiffness in (3e3, 3e4):
        for damping in (0.5, 3.0):
            scenario = set_scenario_key(_short(Scenario()), "plant.environment.stiffness",
                                        stiffness)
            scenario.plant.environment.damping = damping
            prepared = prepare_run(scenario, diagrams=diagrams)
            # out of contact the surface does not enter the loop; pressed into it, it does
            assert _served(prepared) == {"initial hold": 1, "path": 2, "end of motion": 0}
            assert prepared.radius == first.radius and prepared.path_radii == first.path_radii
            assert prepared.end_radius != first.end_radius


def test_the_squeeze_and_the_gains_are_checked_again():
    diagrams = DiagramCache()
    prepare_run(_short(Scenario()), diagrams=diagrams)
    squeezed = prepare_run(set_scenario_key(_short(Scenario()), "task.squeeze_force", 12.0),
                           diagrams=diagrams)
    assert _served(squeezed) == {"initial hold": 0, "path": 0, "end of motion": 0}
    stiffer = prepare_run(set_scenario_key(_short(Scenario()), "controller.motion.kp[2]", 650.0),
                          diagrams=diagrams)
    assert _served(stiffer) == {"initial hold": 0, "path": 0, "end of motion": 0}
    # the commanded contact force is zero at the start and along the path before touchdown
    pressing = prepare_run(set_scenario_key(_short(Scenario()), "task.contact_force", 3.0),
                           diagrams=diagrams)
    assert _served(pressing) == {"initial hold": 1, "path": 2, "end of motion": 0}
    assert radius_memo(pressing.built) is radius_memo(squeezed.built)  # one memo a diagram


def test_a_fingerprint_tells_the_held_loops_apart():
    """The fingerprint of the map at the start follows the gains (a numeric parameter) and the
    squeeze (a command ramping over the first period), not the surface out of contact."""
    def fingerprint(scenario: Scenario) -> str:
        built = build_diagram(scenario)
        period = built.controller.period
        context = built.create_context()
        config = resolve_simulator_config(built.diagram, period,
                                          scenario.simulation.simulator, context=context)
        return PeriodMap(built.diagram, primed_context(built.diagram, config, context), period,
                         config).fingerprint()

    paper = fingerprint(Scenario())
    assert fingerprint(Scenario()) == paper
    assert fingerprint(set_scenario_key(Scenario(), "plant.environment.stiffness", 3e4)) == paper
    assert fingerprint(set_scenario_key(Scenario(), "task.squeeze_force", 12.0)) != paper
    assert fingerprint(set_scenario_key(Scenario(), "controller.motion.kv[0]", 40.0)) != paper


def test_the_columns_a_tick_overwrites_are_zero_without_a_period():
    """The drives' held torques (6 a motion controller) are overwritten by each tick: their
    columns are left out, and the Jacobian is the one differenced column by column, bit for
    bit."""
    built = build_diagram(Scenario())
    period = built.controller.period
    context = built.create_context()
    config = resolve_simulator_config(built.diagram, period, Scenario().simulation.simulator,
                                      context=context)
    period_map = PeriodMap(built.diagram, primed_context(built.diagram, config, context), period,
                           config)
    skipped = period_map.overwritten_columns()
    assert len(skipped) >= 12
    jacobian = period_map.jacobian()
    period_map.overwritten_columns = set  # every column differenced
    assert np.array_equal(jacobian, period_map.jacobian())
    assert not jacobian[:, sorted(skipped)].any() and jacobian.any()
