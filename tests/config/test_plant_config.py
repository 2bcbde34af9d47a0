"""Bad input is refused with a message that names the field, before anything is built."""

import dataclasses as dc

import numpy as np
import pytest
from pydrake.common.yaml import yaml_dump_typed
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlant
from pydrake.systems.framework import DiagramBuilder

from drake_coop.cli import main
from drake_coop.config.plant import (
    PlantConfig,
    load_plant_config,
    validate_plant_config,
    world_pose,
)
from drake_coop.config.scenario import Scenario, load_scenario, scenario_yaml
from drake_coop.diagrams import add_cell
from drake_coop.errors import ConfigError
from drake_coop.robots.arm_model import ArmModel
from drake_coop.robots.initial_conditions import (
    UnreachableGraspError,
    solve_arm_inverse_kinematics,
)


def _refused(config: PlantConfig, match: str) -> None:
    """``config`` is refused naming ``match`` by its validation, or else by the cell's builder,
    and the builder is left untouched."""
    builder = DiagramBuilder()
    with pytest.raises(ConfigError, match=match):
        validate_plant_config(config)
        add_cell(builder, config)
    assert len(builder.GetSystems()) == 0


def test_default_config_is_the_paper_cell_and_round_trips_through_yaml():
    config = PlantConfig()
    validate_plant_config(config)
    assert (config.ball.radius, config.ball.mass) == (0.1, 0.1)
    assert (config.environment.height, config.environment.stiffness,
            config.environment.damping) == (0.4, 1e4, 1.0)
    assert yaml_dump_typed(load_plant_config(yaml_dump_typed(config))) == yaml_dump_typed(config)


@pytest.mark.parametrize("edit, match", [
    (lambda c: setattr(c.ball, "mass", -0.1), r"ball\.mass = -0\.1: must be a finite number > 0"),
    (lambda c: setattr(c.ball, "radius", float("nan")), r"ball\.radius = nan"),
    (lambda c: setattr(c, "arms", c.arms[:1]), r"arms: 1 arm\(s\) given; .* at least 2"),
    (lambda c: setattr(c.arms[1], "grasp_point", [0.0, 0.12, 0.0]),
     r"arms\[1\]\.grasp_point = .*must lie on the ball's surface.*0\.12 m"),
    (lambda c: setattr(c.arms[0], "grasp_point", [0.0, 0.1]), r"arms\[0\]\.grasp_point"),
    (lambda c: setattr(c.arms[1], "name", "arm1"), r"arms\[1\]\.name = 'arm1': .*unique"),
    (lambda c: setattr(c.grasp, "translational_stiffness", 0.0),
     r"grasp\.translational_stiffness = 0\.0: must be a finite number > 0"),
    (lambda c: setattr(c.environment, "damping", -1.0), r"environment\.damping = -1\.0"),
    (lambda c: setattr(c.ball.initial_pose, "translation", np.array([0.35, 0.0, 0.45])),
     r"ball\.initial_pose: the ball's lowest point .* plant\.environment\.height"),
])
def test_out_of_range_values_are_refused(edit, match):
    config = PlantConfig()
    edit(config)
    _refused(config, match)


@pytest.mark.parametrize("edit, match", [
    (lambda c: setattr(c.arms[1], "model", "iiwa"),
     r"^plant\.arms\[1\]\.model = 'iiwa': must name an arm model; the models: drake_coop_arm, "
     r"panda, ur5$"),
    (lambda c: (setattr(c.formulation, "time_step", 0.001),
                setattr(c.formulation, "discrete_contact_approximation", "tamsi")),
     r"^plant\.formulation\.discrete_contact_approximation = 'tamsi': a discrete cell takes "
     r"one of 'sap', 'similar', 'lagged'"),
    (lambda c: setattr(c.formulation, "time_step", -1.0), r"^plant\.formulation\.time_step = -1"),
    (lambda c: setattr(c.formulation, "contact_model", "hydroelastic"),
     r"^plant\.formulation\.contact_model = 'hydroelastic': must be 'point'"),
    (lambda c: setattr(c.formulation, "discrete_contact_approximation", "fast"),
     r"^plant\.formulation\.discrete_contact_approximation = 'fast': must be one of '', "),
    (lambda c: setattr(c.formulation, "penetration_allowance", 0.0),
     r"^plant\.formulation\.penetration_allowance = 0\.0: must be a finite number > 0"),
    (lambda c: setattr(c.formulation, "stiction_tolerance", float("nan")),
     r"^plant\.formulation\.stiction_tolerance = nan"),
])
def test_the_arm_model_and_the_plant_formulation_are_checked(edit, match):
    config = PlantConfig()
    edit(config)
    _refused(config, match)


def test_the_plant_formulation_is_applied_as_drake_applies_it(monkeypatch):
    import drake_coop.diagrams.cell as cell_module

    given = []

    def add_multibody_plant(config, builder):  # Drake's own, with what it was given kept
        given.append(config)
        return AddMultibodyPlant(config, builder)

    monkeypatch.setattr(cell_module, "AddMultibodyPlant", add_multibody_plant)
    config = PlantConfig()
    config.formulation.stiction_tolerance = 2e-3
    cell = add_cell(DiagramBuilder(), config)
    assert given == [config.formulation] and cell.plant.time_step() == 0.0



def test_unreachable_pose_is_refused_naming_the_arm():
    config = PlantConfig()
    config.ball.initial_pose = world_pose([1.2, 0.0, 0.6])
    builder = DiagramBuilder()
    with pytest.raises(UnreachableGraspError, match=r"arms\[0\] \('arm1'\): no joint positions"):
        add_cell(builder, config)
    assert len(builder.GetSystems()) == 0


def test_singular_grasp_configuration_is_refused():
    """A grasp the arm can only reach with its elbow straight is singular."""
    arm = ArmModel(RigidTransform([0.0, 0.0, 0.8]))
    q_straight = np.array([0.2, 0.4, 0.0, 0.0, 0.3, 0.0])
    arm.set_state(q_straight)
    with pytest.raises(UnreachableGraspError, match=r"arm X: .*singular: cond\(J\) = "):
        solve_arm_inverse_kinematics(arm, arm.tool_pose(), q_straight + 0.01, "arm X")


def test_joint_limits_are_enforced():
    arm = ArmModel(RigidTransform([0.0, 0.0, 0.8]))
    q = np.array([0.2, 0.4, -1.0, 0.0, 1.5, 0.0])  # wrist_pitch beyond its 80° limit
    arm.set_state(q)
    with pytest.raises(UnreachableGraspError, match=r"joint 'wrist_pitch' at 85\.9 deg"):
        solve_arm_inverse_kinematics(arm, arm.tool_pose(), q, "arm X")


@pytest.mark.parametrize("text, match", [
    ("ball: {mass: 1, colour: red}", r"colour"),
    ("ball: {mass: heavy}", r"line 1: ball\.mass = heavy: must be a number"),
    ("arms: 3", r"line 1: arms = 3: must be a list"),
])
def test_malformed_yaml_is_refused(text, match):
    with pytest.raises(ConfigError, match=match):
        load_plant_config(text)


def test_cli_reports_bad_input_and_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("ball: {mass: -1.0}\n")
    assert main(["demo", str(bad)]) == 2
    assert "ball.mass = -1.0: must be a finite number > 0" in capsys.readouterr().err
    assert main(["demo", str(tmp_path / "missing.yaml")]) == 2
    assert main(["demo", "--duration", "-1"]) == 2


def test_cli_config_prints_the_default_and_demo_runs_it(tmp_path, capsys):
    assert main(["config"]) == 0
    text = capsys.readouterr().out
    assert scenario_yaml(load_scenario(text)) == scenario_yaml(Scenario())
    edited = tmp_path / "plant.yaml"
    config = PlantConfig()
    config.ball = dc.replace(config.ball, mass=0.2)
    edited.write_text(yaml_dump_typed(config))
    assert main(["demo", str(edited), "--duration", "0.05"]) == 0
    out = capsys.readouterr().out
    assert "ball weight m g = 1.962000 N" in out
    assert "sum of f_z = 1.962000 N" in out
