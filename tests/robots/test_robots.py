"""Real robots in the cell: the Panda (7 joints), the UR5 (6), a URDF named by a scenario file,
mixed cells, the redundant arm's law and the joint limits, on the real Drake plant."""

from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem

from drake_coop.config.controllers import HeckCascade
from drake_coop.config.plant import ArmModelConfig, PlantConfig
from drake_coop.config.scenario import load_scenario, scenario_yaml
from drake_coop.diagrams.cell import add_cell
from drake_coop.diagrams.controllers import lookup
from drake_coop.diagrams.hold import add_hold_commands, build_hold_diagram
from drake_coop.diagrams.integration import grasp_simulator_config
from drake_coop.errors import ConfigError
from drake_coop.models import ARM_DESCRIPTIONS, DEFAULT_ARM, robot_data_path
from drake_coop.robots.arm_model import ArmModel
from drake_coop.run import run_scenario
from drake_coop.systems.motion_controller import redundant_joint_acceleration

SCENARIOS = Path(__file__).parents[2] / "scenarios"
ROBOT_CELLS = ("two_pandas", "two_ur5s", "panda_and_ur5")


def _plant(name: str) -> PlantConfig:
    return load_scenario(SCENARIOS / f"{name}.yaml").plant


@pytest.mark.parametrize("name", ROBOT_CELLS)
def test_each_robot_cell_holds_the_ball_at_rest(name):
    """Gravity compensation with the wrench feed-forward (τ_i = g_i + J_iᵀ h_i) holds each
    cell's arms and ball still: the model files' masses, the mounted hands and the sensors agree
    with the controllers' models of them."""
    hold = build_hold_diagram(_plant(name))
    simulator = Simulator(hold.diagram)
    ApplySimulatorConfig(grasp_simulator_config(hold.diagram), simulator)
    plant_context = hold.cell.plant.GetMyContextFromRoot(simulator.get_mutable_context())
    q0 = hold.cell.plant.GetPositions(plant_context).copy()
    simulator.AdvanceTo(0.2)
    assert np.abs(hold.cell.plant.GetPositions(plant_context) - q0).max() < 1e-8
    assert np.abs(hold.cell.plant.GetVelocities(plant_context)).max() < 1e-7
    weight = hold.cell.config.ball.mass * 9.81
    for logger in hold.wrench_loggers:
        np.testing.assert_allclose(logger.FindLog(simulator.get_context()).data()[2],
                                   weight / 2, rtol=1e-6)


def test_the_redundant_law_is_eq_6_on_six_joints():
    """On a six-joint arm the dynamically consistent inverse with any posture acceleration in
    its (empty) null space gives q̈ = J⁻¹ (u − J̇ q̇), the paper's (6), to round-off."""
    rng = np.random.default_rng(7)
    model = ArmModel(RigidTransform([0.0, -0.25, 0.8]))
    for _ in range(20):
        q = np.radians([10.0, 60.0, -90.0, 0.0, 30.0, 60.0]) + rng.uniform(-0.3, 0.3, 6)
        model.set_state(q)
        J, M = model.jacobian(), model.mass_matrix()
        rhs, posture = rng.normal(size=6), rng.normal(size=6) * 10
        out = np.empty(6)
        assert redundant_joint_acceleration(J, M, rhs, posture, out)
        exact = np.linalg.solve(J, rhs)
        assert np.abs(out - exact).max() <= 1e-12 * max(1.0, np.abs(exact).max())


class NullSpacePush(LeafSystem):
    """A force on a link of one arm as the arm's null space passes it: N̄ᵀ J_pᵀ f, with J_p the
    point's translational Jacobian and N̄ = I − J̄ J (J̄ the true arm's dynamically consistent
    inverse) — a push on the elbow that the hand cannot feel."""

    def __init__(self, plant, arm, frame: str, force, start: float, stop: float):
        super().__init__()
        self._plant, self._model = plant, arm.model
        self._frame = arm.model.plant.GetFrameByName(frame)
        self._force, self._window = np.asarray(force, dtype=float), (start, stop)
        self._first = plant.GetJointByName(arm.model.joint_names[0],
                                           arm.model_instance).velocity_start()
        self._state = self.DeclareVectorInputPort("arm_state", 2 * arm.model.num_joints)
        self.DeclareVectorOutputPort("generalized_force", plant.num_velocities(), self._calc)

    def _calc(self, context, output: BasicVector) -> None:
        force = np.zeros(self._plant.num_velocities())
        start, stop = self._window
        if start <= context.get_time() < stop:
            model, n = self._model, self._model.num_joints
            x = self._state.Eval(context)
            model.set_state(x[:n], x[n:])
            J, M = model.jacobian(), model.mass_matrix()
            J_point = model.plant.CalcJacobianTranslationalVelocity(
                model.context, JacobianWrtVariable.kV, self._frame, np.zeros(3),
                model.plant.world_frame(), model.plant.world_frame())
            M_inv_JT = np.linalg.solve(M, J.T)
            J_bar = M_inv_JT @ np.linalg.inv(J @ M_inv_JT)
            force[self._first:self._first + n] = ((np.eye(n) - J.T @ J_bar.T)
                                                  @ J_point.T @ self._force)
        output.SetFromVector(force)


def test_a_push_on_a_pandas_elbow_moves_the_elbow_and_not_the_ball():
    """Two Pandas hold the ball under the cascade; 30 N on arm1's elbow (panda_link4), along
    the way its self-motion moves it and as its null space passes it, for 0.2 s: the elbow
    moves by centimetres, the ball by less than 1e-5 m, and the posture task brings the elbow
    back."""
    config = _plant("two_pandas")
    builder = DiagramBuilder()
    cell = add_cell(builder, config, period=1e-3, duration=0.6)
    X_WO = config.ball.initial_pose.GetDeterministicValue()
    commands = add_hold_commands(builder, cell, X_WO)
    lookup(HeckCascade()).add(builder, cell, commands, HeckCascade())
    model = cell.arms[0].model
    model.set_state(cell.arms[0].initial_positions)
    self_motion = np.linalg.svd(model.jacobian())[2][-1]  # the null space of J (7 joints)
    J_elbow = model.plant.CalcJacobianTranslationalVelocity(
        model.context, JacobianWrtVariable.kV, model.plant.GetFrameByName("panda_link4"),
        np.zeros(3), model.plant.world_frame(), model.plant.world_frame())
    direction = J_elbow @ self_motion / np.linalg.norm(J_elbow @ self_motion)
    push = builder.AddSystem(NullSpacePush(cell.plant, cell.arms[0], "panda_link4",
                                           30.0 * direction, 0.05, 0.25))
    builder.Connect(cell.arm_state_output_port(0), push.get_input_port())
    builder.Connect(push.get_output_port(),
                    cell.plant.get_applied_generalized_force_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    ApplySimulatorConfig(grasp_simulator_config(diagram), simulator)
    plant_context = cell.plant.GetMyContextFromRoot(simulator.get_mutable_context())
    elbow = cell.plant.GetFrameByName("panda_link4", cell.arms[0].model_instance)

    def where():
        return (elbow.CalcPoseInWorld(plant_context).translation().copy(),
                cell.plant.EvalBodyPoseInWorld(plant_context, cell.ball).translation().copy())

    elbow_start, ball_start = where()
    moved, drift = 0.0, 0.0
    for t in np.arange(0.01, 0.6001, 0.01):
        simulator.AdvanceTo(t)
        elbow_now, ball = where()
        moved = max(moved, float(np.linalg.norm(elbow_now - elbow_start)))
        drift = max(drift, float(np.linalg.norm(ball - ball_start)))
    assert moved > 0.01
    assert drift < 1e-5
    assert np.linalg.norm(where()[0] - elbow_start) < 0.2 * moved


def test_a_grasp_beyond_a_joint_limit_is_refused_naming_the_arm_and_the_joint():
    scenario = load_scenario(SCENARIOS / "two_pandas.yaml")
    scenario.task.rotation_deg = 70.0
    text = scenario_yaml(scenario)
    with pytest.raises(ConfigError, match=r"arms\[0\] \('arm1'\): the grasp needs joint "
                                          r"'panda_joint\d' at .* deg, outside its limits"):
        run_scenario(load_scenario(text))


def test_a_run_beyond_a_joint_velocity_limit_is_reported():
    """A 45° turn in 0.35 s drives each Panda's last joint past its 2.61 rad/s: the run is
    missed, naming the arm and the joint."""
    scenario = load_scenario(SCENARIOS / "two_pandas.yaml")
    task = scenario.task
    task.rotation_deg, task.motion_end = 45.0, 0.35
    task.contact_start, task.contact_end = 0.35, 0.45
    scenario.simulation.duration, scenario.simulation.path_checks = 0.5, 0
    result = run_scenario(scenario)
    assert result.status == "missed"
    limits = result.summary["joint_limits"]["arm1"]
    assert limits["velocity_fraction"] > 1 and not limits["within"]
    assert any(entry.startswith("joint_limits.arm1 (joint 'panda_joint7' at")
               for entry in result.summary["missed"])


def test_an_arm_from_a_urdf_file_named_by_the_scenario(tmp_path):
    """plant.arm_models names a URDF by its path with its frames and joints: the UR5 file of the
    robot package, read as a user's file, holds the ball as the built-in ``ur5`` does."""
    root = robot_data_path()
    file = root / "robots" / "ur_description" / "urdf" / "ur5_joint_limited_robot.urdf"
    config = _plant("two_ur5s")
    ur5 = ARM_DESCRIPTIONS["ur5"]
    config.arm_models = {"my_ur5": ArmModelConfig(
        file=str(file), base_frame=ur5.base_frame, joints=list(ur5.joints),
        flange_frame=ur5.flange_frame, packages={"example-robot-data": str(root)})}
    config.arms[1].model = "my_ur5"
    hold = build_hold_diagram(config)
    assert hold.cell.arms[1].model.num_joints == 6
    # the joint-limited file's limits, not the ±2π of ur5_robot.urdf
    assert hold.cell.arms[1].model.position_upper_limits[0] == pytest.approx(np.pi)
    assert hold.cell.arms[0].model.position_upper_limits[0] == pytest.approx(2 * np.pi)


@pytest.mark.parametrize("change, match", [
    (lambda c: c.arm_models.update(x=ArmModelConfig(file="no/such.urdf", base_frame="b",
                                                    joints=["j"], flange_frame="f")),
     r"^plant\.arm_models\.x\.file = 'no/such\.urdf': no such file"),
    (lambda c: c.arm_models.update(panda=ArmModelConfig()),
     r"^plant\.arm_models\.panda: 'panda' is a built-in arm model"),
    (lambda c: setattr(c.arms[0].hand, "hand_length", 0.0),
     r"^plant\.arms\[0\]\.hand\.hand_length = 0\.0: must be a finite number > 0"),
    (lambda c: setattr(c.arms[0], "initial_guess_deg", [0.0] * 6),
     r"^plant\.arms\[0\]\.initial_guess_deg = .*: must be 7 finite numbers"),
])
def test_arm_model_fields_are_checked(change, match):
    scenario = load_scenario(SCENARIOS / "two_pandas.yaml")
    change(scenario.plant)
    with pytest.raises(ConfigError, match=match):
        load_scenario(scenario_yaml(scenario))


def test_the_built_in_arm_takes_no_hand():
    scenario = load_scenario(SCENARIOS / "two_pandas.yaml")
    scenario.plant.arms[0].model = DEFAULT_ARM
    scenario.plant.arms[0].initial_guess_deg = [10.0, 60.0, -90.0, 0.0, 30.0, 60.0]
    scenario.plant.arms[0].hand.hand_mass = 1.0
    with pytest.raises(ConfigError, match=r"^plant\.arms\[0\]\.hand: the arm model "
                                          r"'drake_coop_arm' has its own hand"):
        load_scenario(scenario_yaml(scenario))
