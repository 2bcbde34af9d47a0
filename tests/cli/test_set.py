"""``--set KEY=VALUE``: a scenario changed in one line, on every command that takes a scenario
(drake_coop.config.keys.parse_setting, set_scenario_keys)."""

import os
import re

import pytest

from drake_coop.cli import EXIT_BAD_INPUT, EXIT_MET, main
from drake_coop.config.keys import parse_setting, scenario_tree, set_scenario_keys
from drake_coop.config.scenario import Scenario, load_scenario
from drake_coop.errors import ConfigError


def _config(capsys, *arguments: str) -> Scenario:
    """The scenario ``drake-coop config ARGUMENTS`` prints, loaded back."""
    assert main(["config", *arguments]) == EXIT_MET
    return load_scenario(capsys.readouterr().out)


def _refused(capsys, arguments: list[str]) -> str:
    assert main(arguments) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert err.startswith("drake-coop: error: ") and "\n" not in err, err
    return err.removeprefix("drake-coop: error: ")


def test_set_a_scalar(capsys):
    scenario = _config(capsys, "--set", "task.contact_force=3", "--set", "plant.ball.mass=0.3")
    expected = Scenario()
    expected.task.contact_force, expected.plant.ball.mass = 3.0, 0.3
    assert scenario_tree(scenario) == scenario_tree(expected)


def test_set_a_list_item_and_a_tagged_value(capsys):
    scenario = _config(capsys, "--set", "plant.arms[1].grasp_point=[0, 0.1, 0.0]",
                       "--set", "plant.arms[1].base_pose.rotation=!Rpy {deg: [0, 0, 5]}",
                       "--set", "controller.motion.kp[2]=650")
    expected = Scenario()
    expected.plant.arms[1].grasp_point = [0.0, 0.1, 0.0]
    expected.controller.motion.kp[2] = 650.0
    tree = scenario_tree(expected)
    tree["plant"]["arms"][1]["base_pose"]["rotation"]["deg"] = [0.0, 0.0, 5.0]
    assert scenario_tree(scenario) == tree
    # another tag replaces the value
    turned = _config(capsys, "--set", "plant.ball.initial_pose.rotation=!AngleAxis "
                                      "{angle_deg: 10, axis: [0, 0, 1]}")
    rotation = scenario_tree(turned)["plant"]["ball"]["initial_pose"]["rotation"]
    assert rotation == {"_tag": "!AngleAxis", "angle_deg": 10.0, "axis": [0.0, 0.0, 1.0]}


def test_set_a_controller_by_name_or_by_its_tag(capsys):
    assert type(_config(capsys, "--set", "controller=ObjectImpedance").controller).__name__ \
        == "ObjectImpedance"
    scenario = _config(capsys, "--set", "controller=!ObjectImpedance {rate: 500}",
                       "--set", "simulation.log_period=0.002")
    assert type(scenario.controller).__name__ == "ObjectImpedance"
    assert scenario.controller.rate == 500.0
    # the scenario's own controller keeps its values, the keys given merge into it
    kept = _config(capsys, "--set", "controller=!HeckCascade {motion: {kp: [1, 2, 3, 4, 5, 6]}}")
    assert kept.controller.motion.kp == [1, 2, 3, 4, 5, 6]
    assert kept.controller.motion.kv == Scenario().controller.motion.kv


def test_set_applies_after_the_file(tmp_path, capsys):
    path = tmp_path / "press.yaml"
    path.write_text("base: paper\ntask: {contact_force: 3}\nplant: {ball: {mass: 0.3}}\n")
    scenario = _config(capsys, str(path), "--set", "task.contact_force=4")
    assert (scenario.task.contact_force, scenario.plant.ball.mass) == (4.0, 0.3)


def test_a_bad_key_lists_the_allowed_keys(tmp_path, capsys):
    out = tmp_path / "out"
    err = _refused(capsys, ["run", "--set", "task.contact_forc=3", "--out", str(out)])
    assert err == ("--set task.contact_forc: task has no key 'contact_forc' (it has: "
                   "final_position, rotation_axis, rotation_deg, motion_start, motion_end, "
                   "touchdown_speed, squeeze_force, squeeze_start, squeeze_end, contact_force, "
                   "contact_start, contact_end, segments)")
    assert re.search(r"index 5 out of range \(plant\.arms has 2 items\)",
                     _refused(capsys, ["check", "--set", "plant.arms[5].name=x"]))
    assert re.search(r"^--set task\.contact_force: must be KEY=VALUE",
                     _refused(capsys, ["config", "--set", "task.contact_force"]))
    assert re.search(r"not a dotted scenario key",
                     _refused(capsys, ["compare", "--set", "task..x=1", "--out", str(out)]))
    assert not out.exists() and os.listdir(tmp_path) == []


@pytest.mark.parametrize("setting, expected", [
    ("task.contact_force=strong", r"^task\.contact_force = strong: must be a number$"),
    ("task.contact_force=-1", r"^task\.contact_force = -1(\.0)?: must be a finite force >= 0 N$"),
    ("task.squeeze_force=1e308", r"^task\.squeeze_force = 1e\+308: must be at most 5000 N \(its "
                                 r"share deflects each grasp sensor \(250000 N/m\) by 2e\+302 m"),
    ("task.contact_force=101", r"^task\.contact_force = 101(\.0)?: must be at most 100 N \(it "
                               r"presses the ball into the surface \(10000 N/m\) by 0\.0101 m"),
    ("plant.ball.mass=[1, 2]", r"^plant\.ball\.mass = \[1, 2\]: must be a number"),
    ("task.final_position=[0.35, 0.0", r"^--set task\.final_position=\[0\.35, 0\.0: line 1 "
                                       r"column \d+: invalid YAML"),
    ("plant.ball.initial_pose.rotation=!Spin {deg: [0, 0, 5]}",
     r"plant\.ball\.initial_pose\.rotation = !Spin: tag not allowed here; allowed tags: "
     r"!Identity, !Rpy, !AngleAxis"),
    ("controller=Fastest", r"^controller = 'Fastest': must be a controller's name"),
])
def test_a_bad_value_is_refused_as_in_a_file_exit_2(tmp_path, capsys, setting, expected):
    out = tmp_path / "out"
    err = _refused(capsys, ["run", "--set", setting, "--out", str(out)])
    assert re.search(expected, err), err
    assert not out.exists()


def test_check_takes_set(capsys):
    assert main(["check", "--samples", "0", "--set", "task.contact_force=3"]) == EXIT_MET
    assert "every condition holds" in capsys.readouterr().out


def test_config_plant_takes_no_scenario(capsys):
    assert re.search(r"--plant: prints the default plant",
                     _refused(capsys, ["config", "--plant", "--set", "task.contact_force=3"]))


def test_set_scenario_keys_is_the_python_side():
    scenario = set_scenario_keys(Scenario(), [parse_setting("task.contact_force=3"),
                                              ("plant.ball.mass", 0.3)])
    assert (scenario.task.contact_force, scenario.plant.ball.mass) == (3.0, 0.3)
    with pytest.raises(ConfigError, match=r"^--set plant\.ball\.weight: plant\.ball has no key"):
        set_scenario_keys(Scenario(), [("plant.ball.weight", 1.0)])
