"""Object impedance control (Schneider & Cannon 1992; Caccavale et al. 2008), the baseline.

* the law's plain functions against independent computations: the impedance (c) with Drake's
  quaternion and the literal ξ of eq. (8) (``tests/oracles.py``), Newton–Euler (d), and the
  distribution (e) against numpy's pseudo-inverse of the literal J_oᵀ and :func:`split_wrenches`;
* the real cell: a hold at rest; a step of the command in free space, which the ball follows as
  the object-level impedance M_d ë + D_d ė + K_d e = 0; a command into the surface, where the
  ball presses with the spring K_d in series with the surface; and the paper's task, where the
  commanded contact force never arrives (the command lies on the surface).
"""

import numpy as np
import pytest
from oracles import grasp_sticks, orientation_error_oracle, stacked_object_jacobian
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

import drake_coop.systems.object_impedance as object_impedance_module
from drake_coop.config.controllers import ObjectImpedance, validate_controller
from drake_coop.config.plant import PlantConfig, world_pose
from drake_coop.config.scenario import Scenario
from drake_coop.diagrams.cell import add_cell
from drake_coop.diagrams.controllers.object_impedance import add_object_impedance
from drake_coop.diagrams.hold import add_hold_commands, build_hold_diagram
from drake_coop.diagrams.integration import grasp_simulator_config
from drake_coop.errors import ConfigError, NonFiniteSignalError, OrientationErrorTooLarge
from drake_coop.math.cooperative_kinematics import distribute_object_wrench, split_wrenches
from drake_coop.math.signals import pack_motion
from drake_coop.run import run_scenario
from drake_coop.stability.multipliers import initial_spectral_radius
from drake_coop.systems.object_impedance import (
    object_impedance_acceleration,
    object_wrench,
)
from tests.conftest import damped_response

RNG = np.random.default_rng(20240611)
AT_REST = np.zeros(6)
#: The defaults: M_d = 0.1, D_d = 6.28, K_d = 98.7 (critically damped at 31.4 rad/s).
M_D, D_D, K_D = 0.1, 6.28, 98.70


def _spd(scale: float) -> np.ndarray:
    """A random symmetric positive definite 6 x 6 matrix of about ``scale``."""
    A = RNG.normal(size=(6, 6))
    return scale * (np.eye(6) + 0.1 * A @ A.T)


def _ball_state(X_WO: RigidTransform, omega, v, quaternion_scale=1.0) -> np.ndarray:
    """Drake's free-body state [q wxyz; p; ω; v] (13) of the ball."""
    q = X_WO.rotation().ToQuaternion().wxyz() * quaternion_scale
    return np.concatenate((q, X_WO.translation(), omega, v))


def _random_pose() -> RigidTransform:
    return RigidTransform(RollPitchYaw(RNG.uniform(-1.0, 1.0, 3)), RNG.normal(size=3))


# --- 1. The law's plain functions -------------------------------------------------------------


def test_acceleration_is_the_impedance_solved_for_the_object():
    """a_o* = a_oc + M_d⁻¹(D_d Δv + K_d Δx − h_e), Δx = [p_c − p_o; ξ(R_o, R_c)], Δv the twist
    difference, h_e = −[f; τ] of the contact wrench on the ball; the output carries the actual
    pose and twist (from an unnormalised quaternion, as an integrator may leave it)."""
    X_WO = _random_pose()
    X_WC = RigidTransform(RotationMatrix(RollPitchYaw([0.1, -0.2, 0.15])) @ X_WO.rotation(),
                          X_WO.translation() + [0.01, -0.02, 0.005])
    omega, v = RNG.normal(size=3), RNG.normal(size=3)
    commanded = pack_motion(X_WC.translation(), X_WC.rotation().matrix(), RNG.normal(size=6),
                            RNG.normal(size=6))
    contact = RNG.normal(size=6)  # [τ; f] on the ball
    inertia, damping, stiffness = _spd(0.1), _spd(6.0), _spd(100.0)
    motion, errors = object_impedance_acceleration(
        commanded, _ball_state(X_WO, omega, v, quaternion_scale=1.0 + 1e-3), contact, inertia,
        damping, stiffness)

    R_o = X_WO.rotation().matrix()
    delta_x = np.concatenate((X_WC.translation() - X_WO.translation(),
                              orientation_error_oracle(R_o, X_WC.rotation().matrix())))
    delta_v = commanded[12:18] - np.concatenate((v, omega))
    h_e = -np.concatenate((contact[3:], contact[:3]))
    expected = commanded[18:24] + np.linalg.solve(
        inertia, damping @ delta_v + stiffness @ delta_x - h_e)
    np.testing.assert_allclose(errors, np.concatenate((delta_x, delta_v)), atol=1e-12)
    np.testing.assert_allclose(motion[18:24], expected, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(motion[:18], pack_motion(X_WO.translation(), R_o,
                                                        np.concatenate((v, omega)),
                                                        AT_REST)[:18], atol=1e-12)


def test_pressed_on_the_surface_the_object_yields_to_it():
    """At the commanded pose, at rest, the surface pushing up on the ball with 3 N (h_e = 3 N
    down): a_o* = 3 N / M_d up, away from the surface — the spring K_d gives way."""
    X_WO = RigidTransform([0.35, 0.0, 0.5])
    commanded = pack_motion(X_WO.translation(), np.eye(3), AT_REST, AT_REST)
    contact = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 3.0])
    motion, errors = object_impedance_acceleration(
        commanded, _ball_state(X_WO, np.zeros(3), np.zeros(3)), contact, M_D * np.eye(6),
        D_D * np.eye(6), K_D * np.eye(6))
    np.testing.assert_allclose(errors, 0.0, atol=1e-15)
    np.testing.assert_allclose(motion[18:24], [0, 0, 3.0 / M_D, 0, 0, 0], atol=1e-12)


def test_net_wrench_is_newton_euler_of_the_object():
    """h_o* − h_e + [m g; 0] = [m a*; I_o α* + ω × I_o ω], I_o = R_o I_B R_oᵀ (a body with a
    full inertia: the sphere's gyroscopic term vanishes, a general body's does not)."""
    X_WO = _random_pose()
    R = X_WO.rotation().matrix()
    omega, acceleration = RNG.normal(size=3), RNG.normal(size=6)
    motion = pack_motion(X_WO.translation(), R, np.concatenate((RNG.normal(size=3), omega)),
                         acceleration)
    contact = RNG.normal(size=6)
    mass, gravity = 0.7, np.array([0.0, 0.0, -9.81])
    inertia_B = np.array([[0.02, 0.001, -0.002], [0.001, 0.03, 0.0005], [-0.002, 0.0005, 0.04]])
    h_o = object_wrench(motion, contact, mass, inertia_B, gravity)
    inertia_W = R @ inertia_B @ R.T
    h_e = -np.concatenate((contact[3:], contact[:3]))
    newton_euler = np.concatenate((mass * acceleration[:3],
                                   inertia_W @ acceleration[3:]
                                   + np.cross(omega, inertia_W @ omega)))
    np.testing.assert_allclose(h_o - h_e + np.concatenate((mass * gravity, np.zeros(3))),
                               newton_euler, rtol=1e-12, atol=1e-12)
    # At rest and alone the hands carry the weight: h_o* = [0, 0, m g; 0].
    at_rest = pack_motion(X_WO.translation(), R, AT_REST, AT_REST)
    np.testing.assert_allclose(object_wrench(at_rest, np.zeros(6), mass, inertia_B, gravity),
                               [0, 0, mass * 9.81, 0, 0, 0], atol=1e-12)


@pytest.mark.parametrize("count", [2, 3])
def test_distribution_makes_the_net_wrench_and_keeps_the_internal_part(count):
    """J_oᵀ h_d = h_o*; h_d's internal part is h_Id's; and h_d is (J_oᵀ)⁺ h_o* + (I − (J_oᵀ)⁺
    J_oᵀ) h_Id with numpy's pseudo-inverse and the sticks −R_o p_OE_i of the actual pose."""
    X_WO = _random_pose()
    grasps = [RigidTransform(RollPitchYaw(RNG.normal(size=3)), 0.1 * RNG.normal(size=3))
              for _ in range(count)]
    points = np.array([X_OE.translation() for X_OE in grasps])
    motion = pack_motion(X_WO.translation(), X_WO.rotation().matrix(), RNG.normal(size=6),
                         RNG.normal(size=6))
    h_o, h_Id = RNG.normal(size=6), RNG.normal(size=6 * count)
    h_d = distribute_object_wrench(motion, h_o, h_Id, points)

    sticks = grasp_sticks(X_WO, grasps)
    J_o = stacked_object_jacobian(sticks)
    np.testing.assert_allclose(J_o.T @ h_d, h_o, atol=1e-12)
    np.testing.assert_allclose(split_wrenches(h_d, sticks)[1], split_wrenches(h_Id, sticks)[1],
                               atol=1e-12)
    pseudo_inverse = np.linalg.pinv(J_o.T)
    expected = pseudo_inverse @ h_o + (np.eye(6 * count) - pseudo_inverse @ J_o.T) @ h_Id
    np.testing.assert_allclose(h_d, expected, atol=1e-12)


def test_an_internal_desired_wrench_is_passed_unchanged():
    """A squeeze that produces no net wrench (h_Id in null(J_oᵀ)) is added as it is."""
    X_WO = _random_pose()
    grasps = [RigidTransform([0.0, -0.1, 0.0]), RigidTransform([0.0, 0.1, 0.0])]
    points = np.array([X_OE.translation() for X_OE in grasps])
    sticks = grasp_sticks(X_WO, grasps)
    inward = sticks / np.linalg.norm(sticks, axis=1, keepdims=True)
    h_Id = np.concatenate([np.concatenate((5.0 * n, np.zeros(3))) for n in inward])
    motion = pack_motion(X_WO.translation(), X_WO.rotation().matrix(), AT_REST, AT_REST)
    h_d = distribute_object_wrench(motion, np.zeros(6), h_Id, points)
    np.testing.assert_allclose(h_d, h_Id, atol=1e-12)


def test_the_law_refuses_a_large_orientation_error_and_nan():
    X_WO = RigidTransform([0.35, 0.0, 0.55])
    commanded = pack_motion(X_WO.translation(), RotationMatrix.MakeXRotation(1.2).matrix(),
                            AT_REST, AT_REST)
    state = _ball_state(X_WO, np.zeros(3), np.zeros(3))
    gains = (M_D * np.eye(6), D_D * np.eye(6), K_D * np.eye(6))
    with pytest.raises(OrientationErrorTooLarge, match="68.8°"):
        object_impedance_acceleration(commanded, state, np.zeros(6), *gains)
    commanded = pack_motion(X_WO.translation(), np.eye(3), AT_REST, AT_REST)
    state[5] = np.nan
    with pytest.raises(NonFiniteSignalError):
        object_impedance_acceleration(commanded, state, np.zeros(6), *gains)


def test_the_defaults_are_the_papers_external_impedance_bandwidth():
    """M_d = 0.1, D_d = 6.28, K_d = 98.7: critically damped (ζ = 1.00) at 31.4 rad/s."""
    config = ObjectImpedance()
    for m, d, k in zip(config.inertia, config.damping, config.stiffness, strict=True):
        assert np.sqrt(k / m) == pytest.approx(31.4, abs=0.05)
        assert d / (2.0 * np.sqrt(k * m)) == pytest.approx(1.0, abs=1e-3)


@pytest.mark.parametrize("field, value", [("inertia", [0.1] * 5 + [0.0]),
                                          ("damping", [6.28] * 5),
                                          ("stiffness", [98.7] * 5 + [-1.0]),
                                          ("rate", 0.0), ("max_saturation_time", -1.0)])
def test_validation_names_the_field(field, value):
    config = ObjectImpedance()
    setattr(config, field, value)
    with pytest.raises(ConfigError, match=rf"^controller\.{field} = "):
        validate_controller(config, "controller")


# --- 2. The closed loop on the real cell ------------------------------------------------------


def test_hold_at_rest_with_one_evaluation_per_tick(monkeypatch):
    """Commands at the initial pose: the ball stays within 1e-4 m (it rises the 2 µm it sagged
    in its sensors to the commanded pose), each sensor carries m g / n, and the stage's law runs
    once per control tick: the integrator's substeps (6 per tick) never call it."""
    calls = []
    law = object_impedance_module.object_impedance_acceleration_into

    def counted(*args):
        calls.append(1)
        return law(*args)

    monkeypatch.setattr(object_impedance_module, "object_impedance_acceleration_into", counted)
    config = PlantConfig()
    hold = build_hold_diagram(config, ObjectImpedance())
    simulator = Simulator(hold.diagram)
    simulator_config = grasp_simulator_config(hold.diagram, hold.controller.period)
    assert simulator_config.max_step_size < hold.controller.period / 2
    ApplySimulatorConfig(simulator_config, simulator)
    duration = 0.3
    simulator.AdvanceTo(duration)
    context = simulator.get_context()
    ball = hold.ball_logger.FindLog(context).data()
    X_WO = config.ball.initial_pose.GetDeterministicValue()
    assert np.abs(ball[4:7] - X_WO.translation()[:, None]).max() < 1e-4
    assert np.abs(ball[7:13]).max() < 1e-3
    share = config.ball.mass * config.gravity / len(config.arms)
    for logger in hold.wrench_loggers:
        wrench = logger.FindLog(context).data()[:, -1]
        np.testing.assert_allclose(wrench, [0, 0, share, 0, 0, 0], atol=1e-3 * share)
    ticks = round(duration / hold.controller.period) + 1
    assert ticks - 1 <= len(calls) <= ticks + 1, len(calls)


def _closed_loop(config: PlantConfig, X_WC: RigidTransform, duration: float):
    """The cell under ObjectImpedance with a constant command x_oc = (X_WC, at rest), no squeeze;
    returns the logs of the ball's state and of its contact wrench (1 ms)."""
    builder = DiagramBuilder()
    cell = add_cell(builder, config)
    parts = add_object_impedance(builder, cell, add_hold_commands(builder, cell, X_WC),
                                 ObjectImpedance())
    ball = LogVectorOutput(cell.ball_state_output_port(), builder, 1e-3)
    contact = LogVectorOutput(cell.ball_contact_wrench_output_port(), builder, 1e-3)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    ApplySimulatorConfig(grasp_simulator_config(diagram, parts.period), simulator)
    simulator.AdvanceTo(duration)
    context = simulator.get_context()
    return ball.FindLog(context), contact.FindLog(context)


STEP = np.array([5e-3, -3e-3, 4e-3])  # m
TURN = 0.02  # rad about world z


def test_a_commanded_step_is_followed_as_the_object_impedance():
    """x_oc steps 7.1 mm and 0.02 rad away from the ball in free space: e = x_oc ⊖ x_o decays
    as the critically damped e(0) (1 + ωt) e^{−ωt}, ω = 31.4 rad/s, of M_d ë + D_d ė + K_d e = 0,
    in every direction and decoupled (the arms' dynamics, the grasp and gravity are compensated).
    Within 1.5 % of the step: the 1 kHz sampling (measured 0.65 %)."""
    config = PlantConfig()
    X0 = config.ball.initial_pose.GetDeterministicValue()
    X_WC = RigidTransform(RotationMatrix.MakeZRotation(TURN) @ X0.rotation(),
                          X0.translation() + STEP)
    ball, _ = _closed_loop(config, X_WC, 0.5)
    times, data = ball.sample_times(), ball.data()
    position_error = X_WC.translation()[:, None] - data[4:7]
    rotations = [RotationMatrix(Quaternion(q / np.linalg.norm(q))).matrix() for q in data[:4].T]
    rotation_error = np.array([orientation_error_oracle(R, X_WC.rotation().matrix())
                               for R in rotations]).T
    errors = np.vstack((position_error, rotation_error))
    response = damped_response(times, M_D, D_D, K_D, 1.0)
    scale = np.concatenate((np.abs(STEP), [np.sin(TURN)] * 3))
    np.testing.assert_allclose(errors[:, 0], [*STEP, 0, 0, np.sin(TURN)],
                               atol=3e-6)  # the 2 µm the ball sags in its sensors
    deviation = np.abs(errors - np.outer(errors[:, 0], response)).max(axis=1)
    assert np.all(deviation < 0.015 * scale), deviation / scale
    assert np.abs(errors[:, -1]).max() < 1e-6  # settled: (1 + ωt) e^{−ωt} = 2.5e-6 at 0.5 s


def test_in_contact_the_force_is_the_spring_K_d_against_the_surface():
    """The ball on the surface, commanded 10 mm into it: it settles d = K_d d_c / (K_d + S_env)
    into the surface and presses with S_env d = 0.977 N — the spring K_d stretched by the
    command's penetration, whatever force one wants (no force command enters the law)."""
    config = PlantConfig()
    config.ball.initial_pose = world_pose([0.35, 0.0, 0.5])  # touching the surface at z = 0.4
    X0 = config.ball.initial_pose.GetDeterministicValue()
    depth = 0.01
    X_WC = RigidTransform(X0.rotation(), X0.translation() - [0.0, 0.0, depth])
    ball, contact = _closed_loop(config, X_WC, 1.0)
    surface_stiffness = config.environment.stiffness
    expected = K_D * surface_stiffness / (K_D + surface_stiffness) * depth
    window = contact.sample_times() > 0.9
    force = contact.data()[5, window]  # the surface's force on the ball, up
    assert force == pytest.approx(expected, rel=1e-3)
    penetration = X0.translation()[2] - ball.data()[6, window]
    assert penetration * surface_stiffness == pytest.approx(expected, rel=1e-3)


@pytest.fixture(scope="module")
def paper_run():
    return run_scenario(Scenario(controller=ObjectImpedance()))


def test_the_paper_task_tracks_the_motion_but_not_the_contact_force(paper_run):
    """The paper's task: free-motion errors within 1e-4 m / 1e-4 rad and the squeeze within
    1e-3 N (both fed forward, both exact up to the grasp's dynamics), but the contact force goes
    to K_d · 0 = 0 N, not the commanded 5 N: x_oc ends on the surface (at first touch) and the
    commanded contact force has no way into the law. The sampled loop is stable."""
    summary = paper_run.summary
    assert paper_run.status == "missed", paper_run.error
    free, contact = summary["free"], summary["contact"]
    assert free["object_position_error_m"] < 1e-4
    assert free["object_orientation_error_rad"] < 1e-4
    assert max(free["internal_force_error_N"]) < 1e-3
    assert max(contact["internal_force_error_N"]) < 1e-3
    assert contact["contact_force_commanded_N"] == pytest.approx(5.0)
    assert contact["contact_force_N"] < 0.05
    assert not contact["verdicts"]["contact_force"] and not summary["commands_met"]
    # The ball sits on the commanded pose: 0.5 mm above where 5 N would put it.
    assert contact["object_position_error_m"] == pytest.approx(5.0 / 1e4, rel=0.01)
    assert summary["closed_loop_spectral_radius"] < 0.99
    assert summary["closed_loop_spectral_radius_end_of_motion"] < 1.0


def _touching_cell_radius(surface_stiffness: float, measured_contact: bool = True) -> float:
    """The one-tick spectral radius of the cell held by ObjectImpedance with the ball at rest on
    a surface of ``surface_stiffness``; without ``measured_contact`` the law gets h_e = 0."""
    config = PlantConfig()
    config.ball.initial_pose = world_pose([0.35, 0.0, 0.5])
    config.environment.stiffness = surface_stiffness
    X0 = config.ball.initial_pose.GetDeterministicValue()
    builder = DiagramBuilder()
    cell = add_cell(builder, config)
    commands = add_hold_commands(builder, cell, X0)
    if not measured_contact:
        no_contact = builder.AddSystem(ConstantVectorSource(np.zeros(6))).get_output_port()
        cell.ball_contact_wrench_output_port = lambda: no_contact
    parts = add_object_impedance(builder, cell, commands, ObjectImpedance())
    diagram = builder.Build()
    return initial_spectral_radius(diagram, parts.period,
                                   grasp_simulator_config(diagram, parts.period))


def test_the_sampled_contact_force_costs_the_contact_mode_its_damping():
    """In contact, h_e reaches the hands' accelerations through a_o* a sample later: on the
    paper's 1e4 N/m surface the loop is stable but slow to settle (ρ = 0.989 per tick, the
    318 rad/s contact mode decaying at 11 rad/s rather than 31), on 2e4 N/m it is unstable at
    1 kHz; with h_e left out of the law it keeps the free-space radius (the object mode)."""
    paper = _touching_cell_radius(1e4)
    assert 0.98 < paper < 0.995
    assert _touching_cell_radius(2e4) > 1.0
    assert _touching_cell_radius(2e4, measured_contact=False) < 0.975


def test_set_impedance_retunes_a_built_diagram():
    """M_d, D_d, K_d are a parameter of the stage's context: doubling K_d doubles a_o* at the
    initial hold (the ball sags 2 µm below its command: a_o* = K_d Δx / M_d, up)."""
    hold = build_hold_diagram(PlantConfig(), ObjectImpedance())
    stage = hold.controller.stages["object_impedance"]
    context = stage.GetMyContextFromRoot(hold.diagram.CreateDefaultContext())
    inertia, damping, stiffness = stage.impedance(context)
    np.testing.assert_array_equal(np.diag(stiffness), ObjectImpedance().stiffness)
    before = stage.GetOutputPort("object_motion").Eval(context)[18:24].copy()
    assert before[2] > 0 and np.abs(before[[0, 1, 3, 4, 5]]).max() < 1e-6 * before[2]
    stage.set_impedance(context, inertia=inertia, damping=damping, stiffness=2.0 * stiffness)
    after = stage.GetOutputPort("object_motion").Eval(context)[18:24]
    np.testing.assert_allclose(after, 2.0 * before, rtol=1e-9, atol=1e-12)


def test_a_stiffer_surface_is_refused_before_the_run_naming_the_surface():
    """Its measured contact force comes back a tick late: on a 2e4 N/m surface the loop held at
    the end of the motion (the ball on the surface) is unstable, and the refusal says where."""
    scenario = Scenario(controller=ObjectImpedance())
    scenario.plant.environment.stiffness = 2e4
    with pytest.raises(ConfigError, match=r"ObjectImpedance is unstable at the end of the "
                                          r"commanded motion \(t = 0\.5 s, the ball on the "
                                          r"surface\): one-tick spectral radius 1\.0\d+, "
                                          r"must be < 1; cause: plant\.environment\.stiffness "
                                          r"= 20000 \(with the paper's 10000: rho = 0\.98"):
        run_scenario(scenario)
