"""A scenario is validated before anything is built: field named, allowed range given."""

import re

import pytest

from drake_coop.cli import main
from drake_coop.config.scenario import (
    Scenario,
    load_scenario,
    motion_end_rate,
    scenario_yaml,
    validate_scenario,
)
from drake_coop.diagrams.scenario_diagram import build_diagram
from drake_coop.errors import ConfigError
from drake_coop.robots.initial_conditions import UnreachableGraspError
from drake_coop.run import prepare_run


def _edited_yaml(pattern: str, replacement: str) -> str:
    text = scenario_yaml(Scenario())
    edited, count = re.subn(pattern, replacement, text, count=1, flags=re.MULTILINE)
    assert count == 1, pattern
    return edited


def test_default_scenario_is_the_papers():
    scenario = Scenario()
    validate_scenario(scenario)
    control = scenario.controller
    assert control.motion.kp == [700.0] * 6 and control.motion.kv == [30.0] * 6
    assert control.internal_impedance.stiffness == [100.0] * 6
    assert control.internal_impedance.damping == [1.0] * 6
    assert control.external_impedance.inertia == [0.1] * 6
    assert control.external_impedance.damping == [6.28] * 6
    assert control.external_impedance.stiffness == [98.70] * 6
    assert (scenario.task.squeeze_force, scenario.task.contact_force) == (10.0, 5.0)
    assert scenario.plant.environment.height == 0.4
    assert scenario.task.touchdown_speed == 0.1  # the path's average speed: v̂ = 1


def test_the_touchdown_speed_is_refused_outside_the_monotone_range():
    """The quintic profile is monotone for 0 ≤ v̂ ≤ 2.5 (drake_coop.math.trajectories): on the
    paper's 5 cm in 0.5 s that is 0 to 0.25 m/s. A speed on a path of zero length that turns is
    refused too; a hold (no path, no turn) ignores it."""
    scenario = Scenario()
    scenario.task.touchdown_speed = 0.25
    validate_scenario(scenario)
    scenario.task.touchdown_speed = 0.26
    with pytest.raises(ConfigError, match=r"^task\.touchdown_speed = 0\.26: must be within "
                                          r"\[0, 0\.25\] m/s \(2\.5 times the path's average "
                                          r"speed 0\.05 m / 0\.5 s"):
        validate_scenario(scenario)
    scenario.task.touchdown_speed = -0.1
    with pytest.raises(ConfigError, match=r"^task\.touchdown_speed = -0\.1: must be a finite "
                                          r"speed >= 0 m/s"):
        validate_scenario(scenario)
    scenario.task.touchdown_speed = 0.1
    scenario.task.final_position = [0.35, 0.0, 0.55]  # where the ball starts: it only turns
    scenario.task.contact_force = 0.0
    with pytest.raises(ConfigError, match=r"^task\.touchdown_speed = 0\.1: must be 0, the path "
                                          r"has zero length .* only turns"):
        validate_scenario(scenario)
    scenario.task.touchdown_speed = 0.0
    validate_scenario(scenario)
    scenario.task.touchdown_speed = 0.1  # a hold (no path, no turn): nothing arrives, ignored
    scenario.task.rotation_deg = 0.0
    validate_scenario(scenario)
    assert motion_end_rate(scenario) == 0.0


@pytest.mark.parametrize("pattern, replacement, match", [
    (r"^  rate: 1000\.0\n", "", r"rate"),                                   # missing key
    (r"^  rate: 1000\.0$", "  rate: 1000.0\n  speed: 3", r"speed"),        # unknown key
    (r"^  rate: 1000\.0$", "  rate: fast", r"controller\.rate = fast: must be a number"),
])
def test_malformed_files_are_refused(pattern, replacement, match):
    with pytest.raises(ConfigError, match=match):
        load_scenario(_edited_yaml(pattern, replacement), source="my.yaml")


@pytest.mark.parametrize("edit, match", [
    (lambda s: setattr(s.controller.motion, "kp", [700.0] * 5 + [-1.0]),
     r"controller\.motion\.kp = .*every entry must be > 0"),
    (lambda s: setattr(s.controller.external_impedance, "stiffness", [98.7] * 5 + [0.0]),
     r"controller\.external_impedance\.stiffness"),
    (lambda s: setattr(s.controller.external_impedance, "damping", [float("nan")] * 6),
     r"controller\.external_impedance\.damping\[0\] = nan: must be a finite number"),
    (lambda s: setattr(s.controller, "rate", 0.0), r"controller\.rate = 0\.0: must be"),
    (lambda s: setattr(s.task, "rotation_deg", 95.0), r"task\.rotation_deg = 95\.0: .*90"),
    (lambda s: setattr(s.task, "final_position", [0.35, 0.0, 0.45]),
     r"task\.final_position: .* below the surface"),
    (lambda s: setattr(s.task, "final_position", [0.35, 0.0, 0.52]),
     r"task\.contact_force = 5\.0 N needs the ball on the surface"),
    (lambda s: setattr(s.task, "contact_start", 0.3), r"task\.contact_start = 0\.3"),
    (lambda s: setattr(s.task, "squeeze_end", 0.0), r"task\.squeeze_end = 0\.0: must be later"),
    (lambda s: setattr(s.simulation.simulator, "integration_scheme", "euler"),
     r"simulation\.simulator\.integration_scheme = 'euler'"),
    (lambda s: setattr(s.simulation, "duration", 0.4), r"simulation\.duration = 0\.4"),
    # a ramp's quintic overflows to NaN past about 1e30 s (found by the CLI's fuzz test)
    (lambda s: setattr(s.task, "contact_end", 6.619139425470063e30),
     r"task\.contact_end = 6\.619.*e\+30: must be at most 1e\+06 s"),
    (lambda s: setattr(s.task, "motion_end", 1e-300),  # aborted inside Drake's trajectories
     r"task\.motion_end = 1e-300: must be later than task\.motion_start = 0\.0, by at least "
     r"1e-06 s"),
    (lambda s: setattr(s.simulation.simulator, "max_step_size", 1e-300),  # hung
     r"simulation\.simulator\.max_step_size = 1e-300: must be 0 \(derived from the plant\) or "
     r"at least 1e-06 s"),
    (lambda s: setattr(s.simulation.simulator, "accuracy", 1e-300),
     r"simulation\.simulator\.accuracy = 1e-300: must be within \[1e-08, 1\]"),
    (lambda s: setattr(s.simulation, "duration", 2e6),
     r"simulation\.duration = 2000000\.0: must be at most 1e\+06 s"),
    (lambda s: (setattr(s.faults.sensors, "noise_force_N", 0.01),
                setattr(s.simulation, "duration", 1e5)),
     r"simulation\.duration = 100000\.0: with sensor faults at most 1398 s at "
     r"controller\.rate = 1000 Hz with 2 arms .* 18311 MiB for this one"),
])
def test_out_of_range_scenarios_are_refused(edit, match):
    scenario = Scenario()
    edit(scenario)
    with pytest.raises(ConfigError, match=match):
        prepare_run(scenario)


def test_a_task_out_of_reach_names_the_arm_and_the_time():
    scenario = Scenario()
    scenario.task.final_position = [0.9, 0.0, 0.5]
    with pytest.raises(UnreachableGraspError, match=r"task at t = .* s, arms\[0\] \('arm1'\)"):
        build_diagram(scenario)


def test_cli_refuses_bad_input_with_status_2_and_no_output(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(_edited_yaml(r"^    kp: \[700\.0, ", "    kp: [-700.0, "))
    out = tmp_path / "out"
    assert main(["run", str(bad), "--out", str(out), "--no-progress"]) == 2
    assert "controller.motion.kp" in capsys.readouterr().err
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [bad]  # no staging folder left behind either


@pytest.mark.parametrize("rate", [1.0, 1e9])
def test_a_controller_rate_out_of_range_is_refused_by_field(rate):
    scenario = Scenario()
    scenario.controller.rate = rate
    with pytest.raises(ConfigError,
                       match=r"controller\.rate = .*: must be within \[10, 20000\] Hz"):
        validate_scenario(scenario)


@pytest.mark.parametrize("text, match", [
    ("plant: [1", r"invalid YAML"),
    ("", r"empty"),
    ("  \n", r"empty"),
])
def test_yaml_syntax_errors_and_empty_files_are_one_message(tmp_path, capsys, text, match):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    assert re.search(match, capsys.readouterr().err)
    assert not (tmp_path / "out").exists()


def test_a_squeeze_that_would_overflow_the_held_loop_is_refused_as_a_field():
    """A squeeze of 1e300 N overflowed the held loop's linearization (found by fuzzing the CLI):
    it is refused naming the field and the largest squeeze the sensors' model takes."""

    scenario = Scenario()
    scenario.task.squeeze_force = 1e300
    with pytest.raises(ConfigError, match=r"^task\.squeeze_force = 1e\+300: must be at most "
                                          r"5000 N"):
        prepare_run(scenario)


@pytest.mark.parametrize("key, value, match", [
    ("plant.grasp.rotational_stiffness", 1e300,
     r"the plant's fastest mode needs integration steps of .* s, below 1e-06 s"),
    ("plant.grasp.translational_stiffness", 1e-300, r"the plant's dynamics are not finite"),
])
def test_a_plant_that_cannot_be_integrated_is_refused(key, value, match):
    """Found by setting every number of the scenario to 1e300 and 1e-300: the first hung
    deriving a step of 1.5e-152 s, the second raised LinAlgError from a non-finite Jacobian."""
    from drake_coop.config.keys import set_scenario_key

    scenario = Scenario()
    scenario.task.squeeze_force = 0.0  # no squeeze to refuse first on sensors that soft
    with pytest.raises(ConfigError, match=match):
        prepare_run(set_scenario_key(scenario, key, value))
