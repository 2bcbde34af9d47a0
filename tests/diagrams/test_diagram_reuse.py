"""A built diagram serves the scenarios that differ from its own only in the fields it takes from
its context (context_fields: the surface's contact material, the commanded forces, the
controller's motion gains), and a run on a reused diagram is the run on a fresh build, sample for
sample."""

import copy

import numpy as np
import pytest

from drake_coop.config.keys import set_scenario_key
from drake_coop.config.scenario import Scenario, scenario_yaml
from drake_coop.diagrams.scenario_diagram import (
    CONTEXT_FIELDS,
    DiagramCache,
    build_diagram,
    context_fields,
    structure_key,
)
from drake_coop.errors import ConfigError
from drake_coop.run import prepare_run, run_scenario
from drake_coop.studies.sweep import run_task, worker_diagrams


def _variant(duration=0.6, **fields) -> Scenario:
    scenario = Scenario()
    scenario.simulation.duration = duration
    for key, value in fields.items():
        scenario = set_scenario_key(scenario, key.replace("__", "."), value)
    return scenario


CHANGES = {"plant.environment.stiffness": 2e4, "plant.environment.damping": 3.0,
           "plant.environment.damping_reference_force": 2.0, "plant.environment.friction": 0.8,
           "task.squeeze_force": 20.0, "task.contact_force": 3.0}


def test_only_the_context_fields_leave_the_structure_as_it_is():
    assert set(CHANGES) == set(CONTEXT_FIELDS)
    base = structure_key(Scenario())
    for key, value in CHANGES.items():
        assert structure_key(set_scenario_key(Scenario(), key, value)) == base, key
    for key, value in {"simulation.log_period": 0.002, "controller.rate": 2000,
                       "faults.sensors.noise_force_N": 0.01, "task.contact_end": 0.75,
                       "plant.ball.mass": 0.2}.items():
        assert structure_key(set_scenario_key(Scenario(), key, value)) != base, key


def test_the_simulations_settings_are_not_built_into_the_diagram():
    base = structure_key(Scenario())
    for key, value in {"simulation.duration": 0.8, "simulation.path_checks": 0,
                       "simulation.simulator.accuracy": 1e-4}.items():
        assert structure_key(set_scenario_key(Scenario(), key, value)) == base, key
    noisy = set_scenario_key(Scenario(), "faults.sensors.noise_force_N", 0.01)
    longer = set_scenario_key(noisy, "simulation.duration", 0.8)
    assert structure_key(longer) != structure_key(noisy)  # the noise is drawn for the duration


def _assert_served_as_built(base: Scenario, variant: Scenario) -> None:
    """``variant`` run on the diagram built for ``base`` logs what a fresh build of it logs,
    sample for sample (without the path and final-hold checks, to be quick)."""
    cache = DiagramCache()
    run_scenario(base, diagrams=cache, check_path=False, analyze_final_hold=False)
    reused = run_scenario(variant, diagrams=cache, check_path=False, analyze_final_hold=False)
    fresh = run_scenario(copy.deepcopy(variant), check_path=False, analyze_final_hold=False)
    assert cache.hits == 1
    for name in fresh.logs:
        assert np.array_equal(reused.logs[name], fresh.logs[name]), name


def test_the_surfaces_friction_is_served_from_the_context():
    _assert_served_as_built(_variant(), _variant(plant__environment__friction=0.8))


def test_the_controllers_motion_gains_are_context_fields_but_not_under_a_monitor():
    assert context_fields(Scenario())[-2:] == ("controller.motion.kp", "controller.motion.kv")
    gains = set_scenario_key(Scenario(), "controller.motion.kp[2]", 900.0)
    assert structure_key(gains) == structure_key(Scenario())
    assert structure_key(gains, monitor=True) != structure_key(Scenario(), monitor=True)
    impedance = set_scenario_key(Scenario(), "controller", "ObjectImpedance")
    assert context_fields(impedance)[-3:] == tuple(
        f"controller.{name}" for name in ("inertia", "damping", "stiffness"))
    stiffer = set_scenario_key(impedance, "controller.stiffness[2]", 500.0)
    assert structure_key(stiffer) == structure_key(impedance)
    watchdog = set_scenario_key(impedance, "controller.max_saturation_time", 0.02)
    assert structure_key(watchdog) != structure_key(impedance)  # built into its stages
    monitored = build_diagram(_variant(), monitor=True)
    with pytest.raises(ValueError, match=r"differs in controller\.motion\.kp"):
        monitored.for_scenario(_variant(controller__motion__kp=[900.0] * 6))


def test_a_diagram_refuses_a_scenario_of_another_structure():
    built = build_diagram(_variant())
    with pytest.raises(ValueError, match=r"differs in controller\.rate, and only "
                                         r"plant\.environment\.stiffness"):
        built.for_scenario(_variant(controller__rate=2000))
    invalid = _variant()
    invalid.plant.environment.stiffness = -1.0
    cache = DiagramCache()
    with pytest.raises(ConfigError, match=r"plant\.environment\.stiffness"):
        prepare_run(invalid, diagrams=cache)  # the entry point validates, the cache trusts
    assert (cache.builds, cache.hits) == (0, 0)
    served = built.for_scenario(_variant(plant__environment__stiffness=2e4))
    assert served.diagram is built.diagram
    assert served.scenario.plant.environment.stiffness == 2e4
    assert served.cell.config.environment.stiffness == 2e4
    assert built.scenario.plant.environment.stiffness == 1e4  # the original is unchanged


def test_a_reused_diagram_runs_as_a_fresh_build():
    cache = DiagramCache()
    first = run_scenario(_variant(), diagrams=cache, analyze_final_hold=False)
    changed = {key.replace(".", "__"): value for key, value in CHANGES.items()
               if key != "plant.environment.friction"}
    changed["controller__motion__kp"] = [800.0, 800.0, 600.0, 700.0, 700.0, 700.0]
    changed["controller__motion__kv"] = [32.0] * 6
    other = _variant(**changed)
    reused = run_scenario(other, diagrams=cache, analyze_final_hold=False)
    fresh = run_scenario(copy.deepcopy(other), analyze_final_hold=False)
    again = run_scenario(_variant(), diagrams=cache, analyze_final_hold=False)
    assert (cache.builds, cache.hits) == (1, 2)
    for name in fresh.logs:
        assert np.array_equal(reused.logs[name], fresh.logs[name]), name
        assert np.array_equal(again.logs[name], first.logs[name]), name
    for radius in ("closed_loop_spectral_radius", "closed_loop_spectral_radius_end_of_motion",
                   "closed_loop_spectral_radius_path"):
        assert reused.summary[radius] == fresh.summary[radius], radius
    # the reused diagram ran the other scenario: its surface and its commands
    assert reused.scenario is other
    force = reused.logs["ball_contact_wrench"][:, 5]
    assert force.max() > 1.5 * first.logs["ball_contact_wrench"][:, 5].max()  # 2e4 N/m
    squeeze = np.linalg.norm(reused.logs["desired_internal_wrenches"][-1, :3])
    assert squeeze == pytest.approx(10.0, rel=1e-9)  # 20 N total, half per hand


def test_the_object_impedance_is_served_its_gains():
    impedance = set_scenario_key(_variant(), "controller", "ObjectImpedance")
    stiffer = set_scenario_key(impedance, "controller.stiffness", [150.0] * 3 + [120.0] * 3)
    stiffer = set_scenario_key(stiffer, "controller.damping", [8.0] * 6)
    _assert_served_as_built(impedance, stiffer)


def test_the_end_of_motion_hold_presses_with_the_served_surface():
    cache = DiagramCache()
    prepare_run(_variant(), diagrams=cache, check_path=False)
    stiff = _variant(plant__environment__stiffness=3e4, task__contact_force=8.0)
    reused = prepare_run(stiff, diagrams=cache, check_path=True)
    fresh = prepare_run(copy.deepcopy(stiff), check_path=True)
    assert cache.hits == 1
    assert reused.end_radius == fresh.end_radius
    assert reused.path_radii == fresh.path_radii


def test_a_sweep_worker_builds_once_per_structure():
    cache = worker_diagrams()
    builds, hits = cache.builds, cache.hits
    texts = [scenario_yaml(_variant(0.55, plant__environment__stiffness=k)) for k in (5e3, 2e4)]
    for text in texts:
        assert run_task(text, figures=False)["summary"]["status"] in ("met", "missed")
    assert cache.builds - builds <= 1
    assert cache.hits - hits >= 1
