"""Every registered controller on the same cell: a hold at rest, and the paper's task.

Each result must be finite, its summary complete, and its verdicts true to its logs: the test
recomputes each verdict from the logged signals with its own oracle and compares.
"""

import dataclasses as dc
import math

import numpy as np
import pytest
from oracles import ball_rotations, orientation_error_oracle, stacked_object_jacobian
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from drake_coop.config.controllers import (
    HeckCascade,
    controller_name,
    controller_names,
    default_config,
)
from drake_coop.config.plant import PlantConfig
from drake_coop.config.scenario import Scenario, load_scenario, scenario_yaml
from drake_coop.diagrams.controllers import REGISTRY, ControllerParts
from drake_coop.diagrams.hold import build_hold_diagram
from drake_coop.diagrams.integration import grasp_simulator_config
from drake_coop.errors import ConfigError
from drake_coop.results import ACCEPTANCE, SUMMARY_WINDOW
from drake_coop.robots.arm_model import ArmModel
from drake_coop.run import run_scenario

CONTROLLERS = controller_names()
#: The holds ignore the task; the ID hold sags under the ball (no wrench feed-forward).
HOLDS = {"GravityCompensationHold", "JointInverseDynamicsHold"}


@pytest.mark.parametrize("name", CONTROLLERS)
def test_every_controller_holds_the_cell_at_rest(name):
    """Commands constant at the initial pose, no squeeze: the ball stays put and the sensors
    carry its weight, m g / n each."""
    config = PlantConfig()
    hold = build_hold_diagram(config, default_config(name))
    assert isinstance(hold.controller, ControllerParts) and hold.controller.period > 0
    simulator = Simulator(hold.diagram)
    ApplySimulatorConfig(grasp_simulator_config(hold.diagram, hold.controller.period), simulator)
    simulator.AdvanceTo(0.3)
    context = simulator.get_context()
    ball = hold.ball_logger.FindLog(context).data()
    assert np.all(np.isfinite(ball))
    drift = np.linalg.norm(ball[4:7, -1] - ball[4:7, 0])
    assert drift < (2e-3 if name == "JointInverseDynamicsHold" else 1e-4), drift
    weight = config.ball.mass * config.gravity
    total = sum(logger.FindLog(context).data()[:, -1] for logger in hold.wrench_loggers)
    assert total[2] == pytest.approx(weight, abs=0.02 * weight)


@pytest.fixture(scope="module")
def paper_runs():
    """The paper's task under every registered controller (one run each)."""
    runs = {}
    for name in CONTROLLERS:
        scenario = Scenario()
        scenario.controller = default_config(name)
        runs[name] = run_scenario(scenario)
    return runs


SUMMARY_KEYS = {"controller", "arms", "controller_rate_hz", "status", "error", "commands_met",
                "free", "contact", "simulated_time_s", "wall_time_s", "real_time_factor",
                "closed_loop_spectral_radius", "closed_loop_spectral_radius_end_of_motion",
                "closed_loop_spectral_radius_final", "integrator", "missed"}
PHASE_KEYS = {"window_s", "object_position_error_m", "object_orientation_error_rad",
              "internal_force_error_N", "internal_moment_error_Nm", "internal_force_commanded_N",
              "contact_force_N", "contact_force_min_N", "contact_force_commanded_N",
              "contact_force_error_N", "verdicts", "unreached_commands",
              "internal_force_commanded_per_arm_N", "internal_moment_lever_m"}


@pytest.mark.parametrize("name", CONTROLLERS)
def test_every_controller_runs_the_paper_task(paper_runs, name):
    result = paper_runs[name]
    assert result.status == ("met" if result.summary["commands_met"] else "missed"), result.error
    assert result.summary["controller"] == name
    assert SUMMARY_KEYS <= set(result.summary), SUMMARY_KEYS - set(result.summary)
    for signal, data in result.logs.items():
        assert np.all(np.isfinite(data)), signal
    assert result.logs["time"][-1] == pytest.approx(result.scenario.simulation.duration)
    for phase in ("free", "contact"):
        assert PHASE_KEYS <= set(result.summary[phase]), phase


def _window(times, end):
    half_sample = 0.5 * (times[1] - times[0])
    return (times >= end - SUMMARY_WINDOW - half_sample) & (times <= end + half_sample)


def _internal_wrenches(result) -> np.ndarray:
    """h_I of every arm per sample (N, 6n), split by the test itself as section II-C prints it:
    the sticks p_i = p_WO − p_WE_i from the logged ball pose and each arm's forward kinematics
    at its logged joint positions, h_I = h − J_o (J_oᵀ J_o)⁻¹ J_oᵀ h with the measured
    wrenches h; not the estimator's output."""
    logs, arms = result.logs, result.scenario.plant.arms
    models = [ArmModel(arm.base_pose.GetDeterministicValue()) for arm in arms]
    ball = logs["ball_state"]
    internal = np.empty((len(logs["time"]), 6 * len(arms)))
    for k in range(len(internal)):
        p_WO = ball[k, 4:7]
        sticks = []
        for model, arm in zip(models, arms, strict=True):
            model.set_state(logs[f"{arm.name}.state"][k, :model.num_joints])
            sticks.append(p_WO - model.tool_pose().translation())
        J_o = stacked_object_jacobian(sticks)
        h = np.concatenate([logs[f"{arm.name}.measured_wrench"][k] for arm in arms])
        internal[k] = h - J_o @ np.linalg.solve(J_o.T @ J_o, J_o.T @ h)
    return internal


def test_the_acceptance_bounds_are_the_specs():
    assert dc.asdict(ACCEPTANCE) == {
        "position_m": 1e-3, "orientation_rad": 1e-3, "internal_force_fraction": 0.01,
        "internal_force_floor_N": 0.01, "internal_moment_floor_Nm": 0.001,
        "contact_force_fraction": 0.02, "contact_force_floor_N": 0.05}


@pytest.mark.parametrize("name", CONTROLLERS)
def test_verdicts_are_true_to_the_logs(paper_runs, name):
    """Each verdict recomputed from the logs with the test's own formulas."""
    result = paper_runs[name]
    scenario, logs, summary = result.scenario, result.logs, result.summary
    times = logs["time"]
    env = scenario.plant.environment
    force_command = -logs["commanded_contact_wrench"][:, 2]          # into the surface, +z up
    target = logs["commanded_motion"][:, 0:3].copy()
    target[:, 2] -= force_command / env.stiffness
    position_error = np.linalg.norm(target - logs["ball_state"][:, 4:7], axis=1)
    R_commanded = logs["commanded_motion"][:, 3:12].reshape(-1, 3, 3)
    rotation_error = np.array([np.linalg.norm(orientation_error_oracle(R, Rc)) for R, Rc in
                               zip(ball_rotations(logs["ball_state"]), R_commanded,
                                   strict=True)])
    internal_error = logs["desired_internal_wrenches"] - _internal_wrenches(result)
    contact = logs["ball_contact_wrench"][:, 5]
    squeeze = scenario.task.squeeze_force
    expected_met = True
    for phase, end in (("free", scenario.task.motion_end),
                       ("contact", scenario.simulation.duration)):
        window = _window(times, end)
        verdicts = summary[phase]["verdicts"]
        arms = internal_error.shape[1] // 6
        force_errors = [np.linalg.norm(internal_error[window, 6 * i:6 * i + 3], axis=1).max()
                        for i in range(arms)]
        moment_errors = [np.linalg.norm(internal_error[window, 6 * i + 3:6 * i + 6], axis=1).max()
                         for i in range(arms)]
        share = squeeze / arms  # each hand's share of the paper's symmetric squeeze
        radius = scenario.plant.ball.radius
        expected = {
            # The spec's bounds, written out (not read from ACCEPTANCE, which they pin).
            "object_position": position_error[window].max() < 1e-3,
            "object_orientation": rotation_error[window].max() < 1e-3,
            "internal_force": max(force_errors) < max(0.01 * share, 0.01),
            "internal_moment": max(moment_errors) < max(0.01 * share * radius, 0.001),
        }
        if phase == "contact":
            tolerance = max(0.02 * force_command[window].max(), 0.05)
            expected["contact_force"] = bool(np.all(np.abs(contact[window] - force_command[window])
                                                    < tolerance))
        for key, value in expected.items():
            assert verdicts[key] == bool(value), (phase, key)
        assert verdicts["met"] == all(expected.values())
        expected_met &= all(expected.values())
    assert summary["commands_met"] == expected_met


def test_the_cascade_meets_the_paper_task_and_the_baselines_without_a_contact_loop_miss_it(
        paper_runs):
    met = {name: result.summary["commands_met"] for name, result in paper_runs.items()}
    assert met["HeckCascade"]
    for name in ("MotionControlOnly", "InternalImpedanceOnly", "GravityCompensationHold",
                 "JointInverseDynamicsHold"):
        assert not met[name], name


def test_the_baselines_miss_what_the_cascade_adds(paper_runs):
    """Motion control alone leaves the squeeze to chance; without the external impedance the
    commanded contact force has no way into the loop, and nothing smooths the touchdown.

    The paper's touchdown (0.1 m/s): x_oc stops at the surface. The cascade's (21) brings x_od to
    rest (contact force peak 10.8 N, measured); without it the velocity step reaches the internal
    impedance (10 rad/s), whose x_ir passes x_id by about v / (e ω) ≈ 4 mm: the ball is
    pressed 3.4 mm deep (34 N) and then released at the internal impedance's pace, the force
    falling through the commanded 5 N without stopping (3.6 N at 1 s, measured); the hybrid
    controller's force loop only pushes (δ ≥ 0) and cannot pull it back either (4.2 N at 1 s)."""
    contact = {name: result.summary["contact"] for name, result in paper_runs.items()}
    assert max(contact["MotionControlOnly"]["internal_force_error_N"]) > 1.0  # of 5 N per arm
    assert max(contact["InternalImpedanceOnly"]["internal_force_error_N"]) < 0.1
    assert abs(contact["HeckCascade"]["contact_force_N"] - 5.0) < 0.1
    forces = {name: paper_runs[name].logs["ball_contact_wrench"][:, 5]
              for name in ("HeckCascade", "InternalImpedanceOnly", "HybridForcePosition")}
    assert forces["HeckCascade"].max() < 12.0
    times = paper_runs["HeckCascade"].logs["time"]
    after = (times >= 0.65) & (np.round(times * 1000) % 10 == 0)  # every 10 ms from 0.65 s
    for name in ("InternalImpedanceOnly", "HybridForcePosition"):
        assert forces[name].max() > 25.0, name
        assert np.all(np.diff(forces[name][after]) < 0), name  # falling, not regulated
        assert forces[name][-1] < 4.5, name
        assert "contact.contact_force" in paper_runs[name].summary["missed"], name


@pytest.mark.parametrize("name", CONTROLLERS)
def test_every_controller_config_round_trips_through_its_yaml_tag(name):
    scenario = Scenario()
    scenario.controller = default_config(name)
    text = scenario_yaml(scenario)
    assert f"controller: !{name}\n" in text
    loaded = load_scenario(text)
    assert controller_name(loaded.controller) == name
    assert scenario_yaml(loaded) == text


def test_an_untagged_controller_reads_as_the_paper_cascade():
    text = scenario_yaml(Scenario()).replace("controller: !HeckCascade\n", "controller:\n")
    assert isinstance(load_scenario(text).controller, HeckCascade)


def test_an_unknown_controller_tag_names_the_choices():
    text = scenario_yaml(Scenario()).replace("!HeckCascade", "!PidOfMyOwn")
    with pytest.raises(ConfigError, match="PidOfMyOwn"):
        load_scenario(text)
    with pytest.raises(ConfigError, match="HeckCascade"):
        default_config("PidOfMyOwn")


def test_the_registry_holds_the_paper_cascade_first_and_every_baseline():
    assert next(iter(REGISTRY)) is HeckCascade
    assert {"MotionControlOnly", "InternalImpedanceOnly", "GravityCompensationHold"} <= set(
        CONTROLLERS)
    assert all(math.isfinite(default_config(name).rate) for name in CONTROLLERS)


@pytest.mark.parametrize("name", CONTROLLERS)
def test_the_end_of_motion_check_re_poses_the_built_diagram_as_a_rebuild_would(name):
    """Re-posing a context of the run's own diagram (the task a hold, the cell and the
    controller's state at rest at x_oc(motion_end), the gains as they are) gives the spectral
    radius of the diagram rebuilt at that pose with the same tuning (held as the run holds it:
    pressing the commanded contact force where the controller presses it)."""
    from drake_coop.diagrams.scenario_diagram import build_diagram
    from drake_coop.math.signals import motion_pose
    from drake_coop.stability.holds import (
        check_end_of_motion_stable,
        rebuilt_end_of_motion_radius,
    )

    scenario = Scenario()
    scenario.controller = default_config(name)
    built = build_diagram(scenario)
    assert REGISTRY[type(scenario.controller)].rest_at is not None  # every built-in re-poses
    context = built.task.CreateDefaultContext()
    context.SetTime(scenario.task.motion_end)
    X_WO = motion_pose(built.task.GetOutputPort("commanded_motion").Eval(context))
    rebuilt = rebuilt_end_of_motion_radius(built, X_WO)
    assert check_end_of_motion_stable(built, built.controller.period) == pytest.approx(
        rebuilt, abs=1e-9)
