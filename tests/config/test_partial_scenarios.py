"""Partial scenario files (``base: paper`` and only what differs) and ``load_scenario`` of a
path (drake_coop.config.scenario.read_scenario)."""

import re
from pathlib import Path

import pytest

from drake_coop.config.keys import scenario_tree
from drake_coop.config.scenario import (
    Scenario,
    load_scenario,
    scenario_yaml,
    three_arm_scenario,
)
from drake_coop.errors import ConfigError

PARTIAL = """\
# the paper's scenario, pressing 3 N on a heavier ball
base: paper
plant:
  ball: {mass: 0.3}
  arms:
  - name: left
    base_pose:
      translation: [0.0, -0.25, 0.8]
      rotation: !Rpy {deg: [0.0, 0.0, 0.0]}
    grasp_point: [0.0, -0.1, 0.0]
    grasp_roll_deg: 0.0
    initial_guess_deg: [10.0, 60.0, -90.0, 0.0, 30.0, 60.0]
  - name: right
    base_pose:
      translation: [0.0, 0.25, 0.8]
      rotation: !Rpy {deg: [0.0, 0.0, 0.0]}
    grasp_point: [0.0, 0.1, 0.0]
    grasp_roll_deg: 0.0
    initial_guess_deg: [-10.0, 60.0, -90.0, 0.0, 30.0, -60.0]
controller: !HeckCascade
  motion: {kp: [650.0, 650.0, 650.0, 650.0, 650.0, 650.0]}
task:
  contact_force: 3
simulation:
  simulator: {accuracy: 1.0e-4}
"""


def _full_of_partial() -> str:
    """The complete file PARTIAL expands to, edited by hand from the paper's."""
    text = scenario_yaml(Scenario())
    for old, new in [("mass: 0.1", "mass: 0.3"), ("name: arm1", "name: left"),
                     ("name: arm2", "name: right"),
                     ("    kp: [700.0, 700.0, 700.0, 700.0, 700.0, 700.0]",
                      "    kp: [650.0, 650.0, 650.0, 650.0, 650.0, 650.0]"),
                     ("  contact_force: 5.0", "  contact_force: 3.0"),
                     ("    accuracy: 0.001", "    accuracy: 0.0001")]:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    return text


def _refused(text, match: str) -> str:
    with pytest.raises(ConfigError) as raised:
        load_scenario(text)
    message = str(raised.value)
    assert "\n" not in message and re.search(match, message), message
    return message


def test_a_partial_file_equals_the_full_one_it_expands_to():
    partial, full = load_scenario(PARTIAL), load_scenario(_full_of_partial())
    assert scenario_tree(partial) == scenario_tree(full)
    assert scenario_yaml(partial) == scenario_yaml(full)
    # and what is not stated is the paper's
    assert partial.controller.motion.kv == Scenario().controller.motion.kv
    assert partial.simulation.simulator.integration_scheme == "semi_explicit_euler"


def test_only_base_is_the_base_itself():
    assert scenario_tree(load_scenario("base: paper\n")) == scenario_tree(Scenario())
    assert scenario_tree(load_scenario("base: three_arm\n")) == \
        scenario_tree(three_arm_scenario())


def test_another_controller_tag_starts_from_its_defaults():
    scenario = load_scenario("base: paper\ncontroller: !ObjectImpedance {rate: 500}\n"
                             "simulation: {log_period: 0.002}\n")
    assert type(scenario.controller).__name__ == "ObjectImpedance"
    assert scenario.controller.rate == 500


def test_every_key_a_partial_file_states_is_checked_as_in_a_full_one():
    _refused("base: paper\ntask:\n  contact_forc: 3\n",
             r"^scenario line 3: task\.contact_forc: unknown key; allowed keys: final_position, "
             r"rotation_axis")
    _refused("base: paper\ntask: {contact_force: strong}\n",
             r"^scenario line 2: task\.contact_force = strong: must be a number")
    _refused("base: paper\ntask: {contact_force: -1}\n",
             r"^task\.contact_force = -1(\.0)?: must be a finite force >= 0 N")
    _refused("base: paper\nplant: {ball: {mass: 0.1, radius: .inf}}\n",
             r"plant\.ball\.radius = \.inf: must be a finite number")
    _refused("base: paper\nspeed: 3\n", r"^scenario line 2: speed: unknown key")
    _refused("base: paper\ncontroller: !Fast {}\n", r"controller = !Fast: tag not allowed")
    # a list is given whole: its items are not merged into the base's
    _refused("base: paper\nplant:\n  arms:\n  - {name: left}\n",
             r"plant\.arms\[0\]\.base_pose: missing .*a list is given whole")


def test_a_bad_base_is_refused_naming_the_choices(tmp_path):
    _refused("base: papers\n", r"^scenario line 1: base = papers: must be one of paper, three_arm "
             r"or a scenario file \(relative to the working directory\); .*no such file")
    _refused("base: [paper]\n", r"^scenario line 1: base = \[paper\]: must be one of paper")
    loop = tmp_path / "loop.yaml"
    loop.write_text("base: loop.yaml\n")
    with pytest.raises(ConfigError, match=r"loop\.yaml line 1: base = loop\.yaml: the bases stand "
                                          r"on one another in a circle"):
        load_scenario(loop)


def test_a_complete_file_missing_a_key_names_base_paper_as_the_remedy():
    _refused("task: {contact_force: 3}\n", r"^scenario line 1: task\.final_position: missing "
             r"\(also missing: rotation_axis, .*, contact_end\) \(a file that starts with base: "
             r"paper states only what differs from the paper's scenario\)$")


def test_load_scenario_reads_a_path_and_names_the_file(tmp_path):
    path = tmp_path / "press.yaml"
    path.write_text(PARTIAL)
    assert scenario_tree(load_scenario(path)) == scenario_tree(load_scenario(PARTIAL))
    path.write_text("base: paper\ntask: {contact_force: strong}\n")
    with pytest.raises(ConfigError, match=rf"^{re.escape(str(path))} line 2: task\.contact_force "
                                          rf"= strong: must be a number"):
        load_scenario(path)
    with pytest.raises(ConfigError, match=r"missing\.yaml: no such file"):
        load_scenario(tmp_path / "missing.yaml")
    # a str is YAML text; a file name given as one says how to read the file
    with pytest.raises(ConfigError, match=r"is a file name, not YAML text; pass "
                                          r"pathlib\.Path\('press\.yaml'\)"):
        load_scenario("press.yaml")


def test_a_base_file_is_relative_to_the_file_and_may_be_partial_too(tmp_path):
    (tmp_path / "studies").mkdir()
    (tmp_path / "press.yaml").write_text(PARTIAL)
    softer = tmp_path / "studies" / "softer.yaml"
    softer.write_text("base: ../press.yaml\nplant: {grasp: {translational_stiffness: 5.0e+4}}\n")
    scenario = load_scenario(softer)
    assert scenario.plant.grasp.translational_stiffness == 5e4
    assert scenario.task.contact_force == 3.0 and scenario.plant.ball.mass == 0.3
    assert Path(softer).is_file()

