"""Results a user can trust: refusals name their real cause, valid scenarios run, and a run's
status says whether its commands were met, not only that the run did not crash."""

import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydrake.math import RigidTransform
from scenarios import quick

from drake_coop.config.scenario import Scenario, validate_scenario
from drake_coop.errors import ConfigError
from drake_coop.math.cooperative_kinematics import squeeze_shares
from drake_coop.robots.arm_model import ArmModel
from drake_coop.robots.initial_conditions import UnreachableGraspError
from drake_coop.run import prepare_run, run_scenario
from drake_coop.stability.holds import UnstableLoop

# ---------------------------------------------------------------------------------------------
# A stability refusal names the field that makes the loop unstable


@pytest.mark.parametrize("edit, cause", [
    (lambda s: setattr(s.plant.ball, "mass", 10.0), "plant.ball.mass = 10"),
    (lambda s: setattr(s.plant.environment, "stiffness", 1e9),
     "plant.environment.stiffness = 1e+09"),
    (lambda s: setattr(s.plant.environment, "friction", 0.1), "plant.environment.friction = 0.1"),
])
def test_an_unstable_design_is_refused_naming_its_cause(edit, cause):
    """Measured: a 10 kg ball ρ = 1.0025 at the initial hold; a 1e9 N/m surface ρ = 38.3 and a
    friction of 0.1 ρ = 1.33 at the end of the motion. Each is named, not blamed on the grasp and
    the rate as before, with ρ at the paper's value of that field."""
    scenario = Scenario()
    edit(scenario)
    with pytest.raises(ConfigError) as refusal:
        prepare_run(scenario)
    message = str(refusal.value)
    assert isinstance(refusal.value.__cause__, UnstableLoop)
    assert f"cause: {cause} (with the paper's" in message, message
    assert "\n" not in message
    assert "grasp.translational_stiffness" not in message  # the grasp is not blamed


def test_gravity_the_drives_cannot_hold_is_refused_naming_the_limit():
    """Gravity 1000 m/s² was refused as "the grasp and rate" (its loop: ρ = 1.024); the arms
    cannot even hold themselves there (557 N m at the shoulder, 80 N m allowed)."""
    scenario = Scenario()
    scenario.plant.gravity = 1000.0
    with pytest.raises(ConfigError, match=r"plant\.arms\[0\]\.torque_limits_Nm\[1\] = 80: "
                                          r"holding the ball at the start needs 557 N m"):
        prepare_run(scenario)


def test_the_arm_model_takes_the_cells_gravity():
    """g_i(q_i) scales with gravity: a controller's model at 9.81 m/s² under 20 m/s² left the
    ball 17 mm low and reported ok; now the model is the cell's."""
    X_WB = RigidTransform([0.0, 0.0, 0.8])
    q = np.radians([10.0, 60.0, -90.0, 0.0, 30.0, 60.0])
    earth, heavy = ArmModel(X_WB), ArmModel(X_WB, gravity=20.0)
    earth.set_state(q)
    heavy.set_state(q)
    np.testing.assert_allclose(heavy.gravity_torques(), earth.gravity_torques() * 20.0 / 9.81,
                               rtol=1e-12)


def test_a_changed_gravity_is_met_by_the_cascade():
    scenario = Scenario()
    scenario.plant.gravity = 20.0
    scenario.simulation.duration = 0.5 + 0.05  # judge the free motion; contact unreached
    result = run_scenario(scenario, analyze_final_hold=False, check_path=False)
    free = result.summary["free"]
    assert free["verdicts"]["met"], free
    assert free["object_position_error_m"] < 1e-4


# ---------------------------------------------------------------------------------------------
# Degenerate grasps are refused


def test_two_hands_at_one_point_are_refused():
    scenario = Scenario()
    scenario.plant.arms[1].grasp_point = list(scenario.plant.arms[0].grasp_point)
    with pytest.raises(ConfigError, match=r"^plant\.arms\[1\]\.grasp_point: 0 m from "
                                          r"plant\.arms\[0\]\.grasp_point"):
        validate_scenario(scenario)


def test_two_arms_on_one_base_are_refused():
    scenario = Scenario()
    scenario.plant.arms[1].base_pose = scenario.plant.arms[0].base_pose
    with pytest.raises(ConfigError, match=r"^plant\.arms\[1\]\.base_pose: 0 m from"):
        validate_scenario(scenario)


def test_hands_that_cannot_squeeze_are_refused_when_a_squeeze_is_commanded():
    """Two hands 3 cm apart on the ball: their pushes towards the centre are nearly parallel,
    so only a few % of each is internal force (the rest would move the ball). The summary used
    to report 10 N commanded and an error of 2e-16 N."""
    angle = np.radians(17.0)
    shares = squeeze_shares([[0.0, 0.1, 0.0], [0.1 * np.sin(angle), 0.1 * np.cos(angle), 0.0]])
    assert shares.max() < 0.5
    scenario = Scenario()
    scenario.plant.arms[0].grasp_point = [0.1 * np.sin(angle), 0.1 * np.cos(angle), 0.0]
    with pytest.raises(ConfigError, match=r"plant\.arms\[\d\]\.grasp_point = .*internal force"):
        validate_scenario(scenario)
    scenario.task.squeeze_force = 0.0
    validate_scenario(scenario)  # without a squeeze the grasp is fine


def test_squeeze_shares_of_opposed_grasps_are_whole():
    np.testing.assert_allclose(squeeze_shares([[0.0, 0.1, 0.0], [0.0, -0.1, 0.0]]), [1.0, 1.0])
    angles = np.radians([-90.0, 30.0, 150.0])
    sticks = [[0.1 * np.cos(a), 0.1 * np.sin(a), 0.0] for a in angles]
    np.testing.assert_allclose(squeeze_shares(sticks), [1.0] * 3)
    np.testing.assert_allclose(squeeze_shares([[0.0, 0.1, 0.0], [0.1, 0.0, 0.0]]),
                               [np.sqrt(0.5)] * 2)


# ---------------------------------------------------------------------------------------------
# The log period and the judged windows


@pytest.mark.parametrize("period", [10.0, 0.011, 1e-5, 1e-9])
def test_a_log_period_outside_one_tick_to_a_fifth_of_the_window_is_refused(period):
    scenario = Scenario()
    scenario.simulation.log_period = period
    with pytest.raises(ConfigError, match=r"simulation\.log_period = .*must be within "
                                          r"\[0\.001, 0\.01\] s"):
        validate_scenario(scenario)


def test_a_run_too_short_for_its_task_reports_the_contact_force_not_reached():
    """duration 0.6 s: the contact force ramps over 0.5–0.7 s, so over the judged window
    0.55–0.6 s it is still ramping: 'missed', with the reason, never 'met'. (The touchdown's
    transient is still settling there too: the orientation misses as well, 8 mrad at 0.53 s.)"""
    scenario = Scenario()
    scenario.simulation.duration = 0.6
    result = run_scenario(scenario, analyze_final_hold=False)
    assert result.status == "missed"
    contact = result.summary["contact"]
    assert contact["unreached_commands"] == ["contact_force"]
    assert not contact["verdicts"]["contact_force"]
    assert result.summary["missed"][-1] == (
        "contact.contact_force (not reached: still ramping in the judged window)")
    assert result.summary["free"]["verdicts"]["met"]


def test_a_squeeze_too_strong_for_the_loop_is_refused_before_the_run():
    """A 60 N squeeze: the squeeze's rotational modes (docs/stability.md) are unstable once
    the squeeze is in the sensors. The run checks the loop held on the path with the squeeze
    commanded there in the sensors, and refuses it, naming the squeeze (ρ = 1.0006 at
    t = 0.167 s, the squeeze ramping; 0.9910 held with empty sensors, where this ran)."""
    scenario = Scenario()
    scenario.task.squeeze_force = 60.0
    with pytest.raises(ConfigError, match=r"unstable held on the commanded path at t = 0\.1667 "
                       r"s \(the squeeze commanded there in the sensors\): one-tick spectral "
                       r"radius 1\.000[4-6].*cause: task\.squeeze_force = 60 \(with the paper's "
                       r"10: rho = 0\.994"):
        prepare_run(scenario)


def test_a_loop_unstable_at_the_final_hold_is_not_met():
    """The same 60 N squeeze run without the checks before it (``check_path=False``): the
    symmetric task never excites the unstable modes in a noise-free run, which ends meeting
    every command, but the loop is unstable held in contact at its end, ρ = 1.0007. The run is
    "missed", naming the final hold."""
    scenario = Scenario()
    scenario.task.squeeze_force = 60.0
    result = run_scenario(scenario, check_path=False)
    assert result.summary["closed_loop_spectral_radius_final"] > 1.0005
    assert result.status == "missed" and not result.summary["commands_met"]
    assert [m for m in result.summary["missed"] if m.startswith("final_hold")] \
        == result.summary["missed"]


def test_a_wrong_environment_model_misses_the_contact_force():
    """The controller's model of the surface 10× softer than the surface: the external
    impedance presses 49.8 N for 5 N (measured). That run said "ok"; it is "missed" now."""
    scenario = Scenario()
    scenario.controller.environment_model.stiffness = 1e3
    result = run_scenario(scenario, analyze_final_hold=False)
    assert result.status == "missed"
    assert "contact.contact_force" in result.summary["missed"]
    assert result.summary["contact"]["contact_force_N"] > 20.0


# ---------------------------------------------------------------------------------------------
# Valid edits of the paper's scenario run, or are refused for a physical reason


@st.composite
def valid_edits(draw):
    """The paper's scenario with its times, forces, gains and goal pose edited within ranges a
    user could choose (each a valid scenario by construction)."""
    scenario = Scenario()
    task = scenario.task
    task.motion_end = draw(st.floats(0.15, 0.8))
    task.squeeze_end = draw(st.floats(0.05, task.motion_end - 0.05))
    task.squeeze_force = draw(st.floats(0.0, 20.0))
    task.rotation_deg = draw(st.floats(-30.0, 30.0))
    task.contact_start = task.motion_end + draw(st.floats(0.0, 0.2))
    task.contact_end = task.contact_start + draw(st.floats(0.05, 0.3))
    task.contact_force = draw(st.floats(0.0, 10.0))
    x, y = draw(st.floats(0.3, 0.4)), draw(st.floats(-0.05, 0.05))
    task.final_position = [x, y, 0.5]
    scenario.simulation.duration = task.contact_end + draw(st.floats(0.05, 0.3))
    scale = draw(st.floats(0.5, 2.0))
    scenario.controller.motion.kp = [700.0 * scale] * 6
    scenario.controller.motion.kv = [2.0 * 0.57 * np.sqrt(700.0 * scale)] * 6
    return scenario


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(valid_edits())
def test_valid_edits_of_the_paper_scenario_are_accepted_or_refused_for_a_physical_reason(
        scenario):
    """Changing task.motion_end is not refused by round-off ("lowest point (z = 0.4 m) must
    not be below the surface" at z = 0.4999999999999999). Every valid edit passes validation; the
    build and the stability checks either accept it or name a physical reason (an arm cannot
    reach, the sampled loop is unstable) and a field."""
    validate_scenario(scenario)
    try:
        prepare_run(scenario)
    except UnreachableGraspError:
        pass
    except ConfigError as refusal:
        assert isinstance(refusal.__cause__, UnstableLoop), refusal
        assert "cause:" in str(refusal) or "no single field" in str(refusal)


def test_publishing_every_step_changes_neither_the_logs_nor_the_summary():
    every_step = quick(path_checks=0)
    every_step.simulation.simulator.publish_every_time_step = True
    ticks, steps = (run_scenario(s, analyze_final_hold=False)
                    for s in (quick(path_checks=0), every_step))
    assert ticks.logs["time"].shape == (201,)
    assert ticks.logs.keys() == steps.logs.keys()
    for name, values in ticks.logs.items():
        assert np.array_equal(values, steps.logs[name]), name
    timing = ("wall_time_s", "real_time_factor")
    assert ({k: v for k, v in ticks.summary.items() if k not in timing}
            == {k: v for k, v in steps.summary.items() if k not in timing})


def test_a_surface_too_soft_to_press_at_reach_is_named_not_the_arms_reach():
    scenario = Scenario()
    scenario.plant.environment.stiffness = 10.0  # 5 N need 0.5 m of penetration
    with pytest.raises(ConfigError, match=(
            r"^task\.contact_force = 5\.0: must be at most 0\.1 N \(it presses the ball into "
            r"the surface \(10 N/m\) by 0\.5 m, beyond a tenth of the ball's radius, 0\.01 m\)")):
        prepare_run(scenario)


def test_a_failure_under_sensor_noise_says_the_checks_held_the_loop_without_it():
    scenario = Scenario()
    scenario.faults.sensors.noise_force_N = 1000.0
    result = run_scenario(scenario, analyze_final_hold=False)
    assert result.status == "failed"
    assert re.search(r"the sampled closed loop was unstable at t = 0 s \(one-tick spectral radius "
                     r"1\.\d+\); the checks before the run hold the loop without the sensors' "
                     r"noise, quantization and drop-outs \(one-tick spectral radius 0\.9910 at "
                     r"the start\)", result.error), result.error
