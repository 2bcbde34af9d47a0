"""A scenario built in Python is checked against the schema a file is read with: whatever a file
could not have given is refused in one line naming the dotted path, before anything is built;
nothing is converted."""

import dataclasses as dc

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from drake_coop.config.objects import check_object
from drake_coop.config.plant import PlantConfig, validate_plant_config
from drake_coop.config.scenario import Scenario, validate_scenario
from drake_coop.errors import ConfigError
from drake_coop.run import prepare_run
from drake_coop.stability.conditions import check_scenario


def _edited(edit) -> Scenario:
    scenario = Scenario()
    edit(scenario)
    return scenario


CASES = [
    (lambda s: setattr(s, "task", None),
     r"^task = None: must be a TaskConfig \(it is a NoneType\)$"),
    (lambda s: setattr(s.plant, "arms", [dc.asdict(arm) for arm in s.plant.arms]),
     r"^plant\.arms\[0\] = \{'name': 'arm1', .*: must be an ArmConfig \(it is a dict\)$"),
    (lambda s: setattr(s.controller, "compensate_grasp_compliance", "false"),
     r"^controller\.compensate_grasp_compliance = 'false': must be True or False$"),
    (lambda s: setattr(s.simulation, "path_checks", 2.5),
     r"^simulation\.path_checks = 2\.5: must be an integer$"),
    (lambda s: setattr(s.simulation, "path_checks", True),
     r"^simulation\.path_checks = True: must be an integer$"),
    (lambda s: setattr(s.controller.motion, "kp", ["700"] * 6),
     r"^controller\.motion\.kp\[0\] = '700': must be a number$"),
    (lambda s: setattr(s.task, "contact_force", "5"),
     r"^task\.contact_force = '5': must be a number$"),
    (lambda s: setattr(s.task, "final_position", np.array([0.35, 0.0, np.inf])),
     r"^task\.final_position\[2\] = inf: must be a finite number$"),
    (lambda s: setattr(s, "controller", {"rate": 1000.0}),
     r"^controller = \{'rate': 1000\.0\}: must be one of HeckCascade, .* \(it is a dict\)$"),
    (lambda s: setattr(s.plant.arms[1], "name", 2),
     r"^plant\.arms\[1\]\.name = 2: must be a string$"),
    (lambda s: setattr(s.simulation, "simulator", {"max_step_size": 0.0}),
     r"^simulation\.simulator = .*: must be a SimulatorConfig \(it is a dict\)$"),
]


@pytest.mark.parametrize("edit, match", CASES)
def test_what_a_file_could_not_give_is_refused_naming_the_field(edit, match):
    scenario = _edited(edit)
    with pytest.raises(ConfigError, match=match):
        validate_scenario(scenario)
    with pytest.raises(ConfigError, match=match):  # the entry points validate before building
        prepare_run(scenario)
    with pytest.raises(ConfigError, match=match):
        check_scenario(scenario)


def test_numbers_of_any_numeric_type_and_sequences_are_used_as_given():
    scenario = Scenario()
    scenario.task.contact_force = np.float64(4.0)
    scenario.simulation.path_checks = np.int64(1)
    scenario.plant.arms[0].grasp_point = (0.0, -0.1, 0.0)
    scenario.task.final_position = np.array([0.35, 0.0, 0.5])
    validate_scenario(scenario)
    assert scenario.task.contact_force == 4.0 and type(scenario.task.contact_force) is np.float64


def test_a_plant_config_is_checked_alone_with_its_own_prefix():
    config = PlantConfig()
    config.ball.mass = "0.1"
    with pytest.raises(ConfigError, match=r"^plant\.ball\.mass = '0\.1': must be a number$"):
        validate_plant_config(config)
    with pytest.raises(ConfigError, match=r"^ball\.mass = '0\.1': must be a number$"):
        validate_plant_config(config, prefix="")
    assert len(DiagramBuilder().GetSystems()) == 0


def test_the_root_must_be_of_its_type():
    with pytest.raises(ConfigError, match=r"^the configuration = .*: must be a Scenario"):
        check_object(PlantConfig(), Scenario, "")
