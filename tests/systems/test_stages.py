"""Each controller stage alone, in real Drake, shows the closed-loop law it promises.

* the motion controller (6), (7) on one simulated arm: the tool-pose error obeys (10),
  ë + K_v ė + K_p e = 0;
* the internal impedance (12)–(15), tuned by (22)–(24): in y = Qᵀ Δx̃ its modes are those of
  ÿ + 2 B0 √S0 ẏ + S0 y = 0, and a wrench error w holds Δx̃ at S⁻¹ w;
* the external impedance (16)–(21) with the environment model (19): its difference (20) cancels
  the environment terms, so Δx_ocd obeys (21) in every direction, in contact and out of it; out of
  contact x_od follows a moving x_oc with no error at all.

Every stage is a discrete system at 1 kHz, so the continuous laws hold up to a sampling error of
order ω·period, which each test bounds.
"""

import numpy as np
import pytest
from oracles import penetration, pose_error
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from drake_coop.math.impedance import rotation_from_rotation_vector, tuned_impedance
from drake_coop.math.signals import MOTION_SIZE, pack_motion, rotation_matrices
from drake_coop.models import ARM_DESCRIPTIONS, DEFAULT_ARM
from drake_coop.robots.arm_model import ArmModel
from drake_coop.robots.descriptions import add_arm
from drake_coop.systems.external_impedance import EnvironmentModel, ExternalImpedance
from drake_coop.systems.impedance_stage import ImpedanceStage
from drake_coop.systems.internal_impedance import InternalImpedance
from drake_coop.systems.motion_controller import MotionController
from tests.conftest import damped_response

PERIOD = 1e-3
X_WB = RigidTransform([0.0, -0.25, 0.8])
#: A configuration of the arm away from singularities, tool in front of the base.
Q0 = np.radians([10.0, 72.0, -86.0, 0.0, 14.0, 80.0])
AT_REST = np.zeros(6)


def logged_errors(log, p_leader, R_leader):
    """pose_error of each logged motion (follower) from a fixed leader pose, (N, 6)."""
    data = log.data()
    return np.array([pose_error(data[:3, k], R, p_leader, R_leader)
                     for k, R in enumerate(rotation_matrices(data))])


def initial_tool_pose():
    arm = ArmModel(X_WB)
    arm.set_state(Q0, AT_REST)
    return arm, arm.tool_pose()


# --- 1. The motion controller, eqs. (6), (7) -> (10) ------------------------------------------

KP, KV = 700.0, 30.0  # the paper's K_pi = 700 I, K_vi = 30 I
STEP_POSITION = 5e-3  # m along world x
STEP_ANGLE = 0.02  # rad about world z


def _motion_controller_step_response(period):
    """Tool-pose error e(t) (N, 6) of one arm stepping 5 mm along x and 0.02 rad about z.

    A continuous MultibodyPlant of the arm alone (gravity on, no ball, no contact) driven by the
    MotionController at ``period``, no measured wrench; the reference is a constant pose.
    """
    arm, X0 = initial_tool_pose()
    p_ref = X0.translation() + [STEP_POSITION, 0.0, 0.0]
    R_ref = RotationMatrix.MakeZRotation(STEP_ANGLE).matrix() @ X0.rotation().matrix()
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(time_step=0.0))
    add_arm(plant, ARM_DESCRIPTIONS[DEFAULT_ARM], X_WB, scope="arm")
    plant.Finalize()
    plant.SetDefaultPositions(Q0)
    controller = builder.AddSystem(
        MotionController(ArmModel(X_WB), [KP] * 6, [KV] * 6, period=period))
    reference = builder.AddSystem(ConstantVectorSource(pack_motion(p_ref, R_ref, AT_REST, AT_REST)))
    no_wrench = builder.AddSystem(ConstantVectorSource(np.zeros(6)))
    builder.Connect(plant.get_state_output_port(), controller.GetInputPort("arm_state"))
    builder.Connect(no_wrench.get_output_port(), controller.GetInputPort("measured_wrench"))
    builder.Connect(reference.get_output_port(), controller.GetInputPort("reference_motion"))
    builder.Connect(controller.GetOutputPort("joint_torque"), plant.get_actuation_input_port())
    logger = LogVectorOutput(plant.get_state_output_port(), builder, 1e-3)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    ApplySimulatorConfig(SimulatorConfig(
        integration_scheme="runge_kutta3", accuracy=1e-6, target_realtime_rate=0.0,
        publish_every_time_step=False), simulator)
    simulator.AdvanceTo(0.5)
    log = logger.FindLog(simulator.get_context())
    errors = []
    for x in log.data().T:
        arm.set_state(x[:6], x[6:])
        X = arm.tool_pose()
        errors.append(pose_error(X.translation(), X.rotation().matrix(), p_ref, R_ref))
    return log.sample_times(), np.array(errors)


def _deviation_from_eq_10(times, errors):
    """max |e(t) − e(0) y(t)| per component, in units of the step (position, angle)."""
    response = damped_response(times, 1.0, KV, KP, 1.0)
    deviation = np.abs(errors - np.outer(response, errors[0])).max(axis=0)
    return deviation / np.repeat([STEP_POSITION, np.sin(STEP_ANGLE)], 3)


@pytest.fixture(scope="module")
def step_response_1khz():
    return _motion_controller_step_response(1e-3)


def test_motion_controller_step_is_the_underdamped_response_of_eq_10(step_response_1khz):
    """A 5 mm / 0.02 rad step decays like ë + 30 ė + 700 e = 0 (ζ = 0.567, ω = 26.5 rad/s).

    The arm starts at rest on e(0) = [5 mm, 0, 0; 0, 0, sin 0.02]; each error component must be
    e_j(0) y(t), y the analytic step response (overshoot 11 % at 0.14 s), and the others must stay
    zero: (10) is decoupled in task space although the arm's inertia and gravity are not. The
    rotation following it shows that K_v acts on ξ̇, not on ξ as (7) is printed (with K_v ξ
    nothing would damp the rotation). Tolerance 2 % of the step: the 1 kHz sample-and-hold of the
    torque lags the continuous law by about half a period (measured 0.7 %).
    """
    times, errors = step_response_1khz
    assert times[-1] == pytest.approx(0.5)
    np.testing.assert_allclose(errors[0], [STEP_POSITION, 0, 0, 0, 0, np.sin(STEP_ANGLE)],
                               atol=1e-12)
    assert errors[:, 0].min() < -0.1 * STEP_POSITION  # it really overshoots, like ζ = 0.567
    assert np.all(_deviation_from_eq_10(times, errors) < 0.02)
    steps = np.repeat([STEP_POSITION, np.sin(STEP_ANGLE)], 3)
    assert np.all(np.abs(errors[-1]) < 1e-3 * steps)  # settled: envelope e^{−ζωt} = 6e-4 at 0.5 s


def test_motion_controller_sampling_lag_shrinks_with_the_period(step_response_1khz):
    """At 4 kHz the mismatch with (10) is about four times smaller: it is the sampling, not the law.
    """
    deviation_1khz = _deviation_from_eq_10(*step_response_1khz).max()
    deviation_4khz = _deviation_from_eq_10(*_motion_controller_step_response(2.5e-4)).max()
    assert deviation_4khz < 0.005
    assert deviation_4khz < deviation_1khz / 3


# --- 2. The internal impedance, eqs. (12)–(15), tuned by (22)–(24) ----------------------------

S0 = 100.0  # the paper's S_i0 = 100 I: ω = 10 rad/s
OMEGA = np.sqrt(S0)
#: Δx̃(0): the reference starts 2.7 mm and 0.014 rad off the desired pose.
REFERENCE_OFFSET = np.array([2e-3, -1e-3, 1.5e-3])
REFERENCE_TURN = np.array([0.01, -0.005, 0.008])


@pytest.fixture(scope="module")
def cartesian_inertia():
    """D_i of eq. (22) at Q0, and the desired pose x_id (the tool pose there)."""
    arm, X0 = initial_tool_pose()
    return arm.cartesian_inertia(), X0.translation(), X0.rotation().matrix()


def _internal_impedance_run(inertia, p_d, R_d, damping0, internal_wrench, desired_internal_wrench,
                            duration, offset=True):
    """Reference pose error Δx̃(t) (N, 6) of InternalImpedance alone behind a fixed x_id."""
    stiffness, damping = tuned_impedance(inertia, [S0] * 6, [damping0] * 6)
    if offset:
        start = pack_motion(p_d - REFERENCE_OFFSET,
                            rotation_from_rotation_vector(-REFERENCE_TURN) @ R_d, AT_REST, AT_REST)
    else:
        start = pack_motion(p_d, R_d, AT_REST, AT_REST)
    builder = DiagramBuilder()
    stage = builder.AddSystem(InternalImpedance(inertia=inertia, stiffness=stiffness,
                                                damping=damping, initial_motion=start,
                                                period=PERIOD))
    for port, value in (("desired_motion", pack_motion(p_d, R_d, AT_REST, AT_REST)),
                        ("internal_wrench", internal_wrench),
                        ("desired_internal_wrench", desired_internal_wrench)):
        source = builder.AddSystem(ConstantVectorSource(np.asarray(value, dtype=float)))
        builder.Connect(source.get_output_port(), stage.GetInputPort(port))
    logger = LogVectorOutput(stage.GetOutputPort("reference_motion"), builder, PERIOD)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(duration)
    log = logger.FindLog(simulator.get_context())
    return log.sample_times(), logged_errors(log, p_d, R_d), stiffness


def test_internal_impedance_modes_are_critically_damped_at_sqrt_S0(cartesian_inertia):
    """With B_i0 = I, y = Qᵀ Δx̃ (D_i = Q Qᵀ) decays as (1 + ωt) e^{−ωt} y(0), ω = 10 rad/s.

    D_i is the arm's Cartesian inertia, strongly coupled (a tool force turns the tool about z), yet
    in y every one of the six modes is the same critically damped one. Within 1 % of |y(0)|: the
    semi-implicit Euler step at 1 kHz (ω·period = 0.01; measured 0.3 %).
    """
    inertia, p_d, R_d = cartesian_inertia
    times, errors, _ = _internal_impedance_run(inertia, p_d, R_d, 1.0, np.zeros(6), np.zeros(6),
                                               duration=1.0)
    np.testing.assert_allclose(errors[0, :3], REFERENCE_OFFSET, atol=1e-15)
    y = errors @ np.linalg.cholesky(inertia)  # rows are (Qᵀ Δx̃)ᵀ
    expected = np.outer((1.0 + OMEGA * times) * np.exp(-OMEGA * times), y[0])
    assert np.abs(y - expected).max() < 0.01 * np.abs(y[0]).max()
    # Settled: (1 + ωt) e^{−ωt} = 5e-4 at t = 1 s.
    assert np.abs(y[-1]).max() < 1e-3 * np.abs(y[0]).max()


def test_internal_impedance_with_half_damping_rings_at_the_damped_frequency(cartesian_inertia):
    """With B_i0 = 0.5 I every mode is ÿ + ω ẏ + ω² y = 0: ω_d = 10 √0.75 = 8.66 rad/s.

    Matched against the analytic curve (1 % of |y(0)|); every mode crosses zero first at
    t = (π − atan(ω_d / ζω)) / ω_d = 0.242 s (within 1 ms) and then every half period π / ω_d
    (within 0.5 %; the semi-implicit Euler step rings 0.2 % fast).
    """
    inertia, p_d, R_d = cartesian_inertia
    times, errors, _ = _internal_impedance_run(inertia, p_d, R_d, 0.5, np.zeros(6), np.zeros(6),
                                               duration=1.0)
    y = errors @ np.linalg.cholesky(inertia)
    response = damped_response(times, 1.0, OMEGA, S0, 1.0)
    assert np.abs(y - np.outer(response, y[0])).max() < 0.01 * np.abs(y[0]).max()
    omega_d = OMEGA * np.sqrt(0.75)
    first = (np.pi - np.arctan(omega_d / (0.5 * OMEGA))) / omega_d
    for j in range(6):
        signal = y[:, j] / y[0, j]
        k = np.flatnonzero(np.sign(signal[1:]) != np.sign(signal[:-1]))
        crossings = times[k] - signal[k] * (times[k + 1] - times[k]) / (signal[k + 1] - signal[k])
        assert len(crossings) == 3  # at 0.24, 0.60, 0.97 s
        assert crossings[0] == pytest.approx(first, abs=1e-3)
        np.testing.assert_allclose(np.diff(crossings), np.pi / omega_d, rtol=5e-3)


def test_internal_wrench_error_holds_the_reference_at_S_inverse_w(cartesian_inertia):
    """Δh_I = h_I − h_Id (the docstring's convention, opposite to the paper's print) gives, at rest,
    x_id − x_ir = S⁻¹ Δh_I.

    The hand squeezes the object along u (h_I is the wrench it exerts on the object) 0.1 N less
    than desired: h_I = 4.9 N u, h_Id = 5 N u. At steady state Δx̃ = [x_id − x_ir; ξ̃] = S⁻¹ w
    with w = −0.1 N u, and the reference x_ir lies *further along u*, into the object, so that in a
    grasp the motion controller would squeeze harder. After 2 s the ω = 10 rad/s transient is
    below 1e-7; tolerance 1e-6 of |S⁻¹w|.
    """
    inertia, p_d, R_d = cartesian_inertia
    u = np.array([1.0, 0.0, 0.0])
    internal, desired = np.concatenate((4.9 * u, np.zeros(3))), np.concatenate((5 * u, np.zeros(3)))
    _, errors, stiffness = _internal_impedance_run(inertia, p_d, R_d, 1.0, internal, desired,
                                                   duration=2.0, offset=False)
    expected = np.linalg.solve(stiffness, internal - desired)
    np.testing.assert_allclose(errors[-1], expected, rtol=0, atol=1e-6 * np.abs(expected).max())
    reference_minus_desired = -errors[-1, :3]
    assert u @ reference_minus_desired > 1e-3  # 4 mm into the object
    assert np.abs(errors[-1] - errors[-2]).max() < 1e-9  # at rest


# --- 3. The external impedance, eqs. (16)–(21) ------------------------------------------------

ENVIRONMENT = dict(normal=[0.0, 0.0, 1.0], touch_position=[0.0, 0.0, 0.5], stiffness=1e4,
                   damping=1.0)
D_O, B_O, S_O = 0.1, 6.28, 98.70  # the paper's D_o, B_o − ΣB_env, S_o − ΣS_env (times I)
CONTACT_FORCE = 5.0  # N the object shall press on the surface


class ConstantTwistMotion(LeafSystem):
    """A commanded motion moving at a constant world twist: p0 + v t, exp(Λ(ω t)) R0."""

    def __init__(self, p0, R0, twist):
        super().__init__()
        self._p0, self._R0, self._twist = np.asarray(p0), np.asarray(R0), np.asarray(twist)
        self.DeclareVectorOutputPort("motion", BasicVector(MOTION_SIZE), self._calc)

    def _calc(self, context, output):
        t = context.get_time()
        output.SetFromVector(pack_motion(
            self._p0 + t * self._twist[:3],
            rotation_from_rotation_vector(t * self._twist[3:]) @ self._R0, self._twist, AT_REST))


def _external_impedance_run(commanded, contact_force, start, duration=0.5):
    """Logs (desired_motion, force_commanded_motion) of ExternalImpedance alone."""
    environment = EnvironmentModel(**ENVIRONMENT)
    identity = np.eye(6)
    builder = DiagramBuilder()
    stage = builder.AddSystem(ExternalImpedance(
        inertia=D_O * identity, damping=B_O * identity, stiffness=S_O * identity,
        environment=environment, initial_motion=start, period=PERIOD))
    builder.AddSystem(commanded)
    builder.Connect(commanded.get_output_port(), stage.GetInputPort("commanded_motion"))
    wrench = builder.AddSystem(ConstantVectorSource(np.array([0, 0, -contact_force, 0, 0, 0.0])))
    builder.Connect(wrench.get_output_port(), stage.GetInputPort("commanded_contact_wrench"))
    desired = LogVectorOutput(stage.GetOutputPort("desired_motion"), builder, PERIOD)
    shifted = LogVectorOutput(stage.GetOutputPort("force_commanded_motion"), builder, PERIOD)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(duration)
    context = simulator.get_context()
    return environment, desired.FindLog(context), shifted.FindLog(context)


def _semi_implicit_euler(e0, inertia, damping, stiffness, steps):
    """e_k of the stage's own discretisation of D ë + B ė + S e = 0 from rest (static leader)."""
    e, e_dot, out = e0.copy(), np.zeros_like(e0), [e0.copy()]
    for _ in range(steps):
        e_dot = e_dot + PERIOD * -(damping * e_dot + stiffness * e) / inertia
        e = e + PERIOD * e_dot
        out.append(e.copy())
    return np.array(out)


def test_external_impedance_in_contact_obeys_eq_21_in_every_direction():
    """In contact the environment terms of (16) cancel: Δx_ocd obeys (21), D_o ë + 6.28 ė + 98.7 e.

    x_oc sits at the touch position, 5 N commanded: the stage moves it 0.5 mm into the surface
    (force_commanded_motion), where model (19) gives 5 N. x_od starts 0.9 mm and 0.01 rad away
    from that pose, still in contact; every direction, the normal one included (where the stage's
    own S_o is 1e4 + 98.7 N/m), then decays critically damped at ω = √(98.7 / 0.1) = 31.4 rad/s
    (ζ = 0.9995). The stage's semi-implicit Euler step reproduces that law to round-off in
    translation (ξ is not linear in R: 1e-5 of the offset in rotation); the continuous solution is
    met within 2 % (ω·period = 0.031; measured 1 %). The model force converges to 5 N.
    """
    p_c = np.array([0.35, 0.0, 0.5])
    shifted = p_c - [0.0, 0.0, CONTACT_FORCE / ENVIRONMENT["stiffness"]]
    offset = np.array([0.6e-3, -0.6e-3, 0.3e-3])
    turn = 0.01 * np.array([1.0, -1.0, 0.5]) / 1.5
    start = pack_motion(shifted + offset, rotation_from_rotation_vector(turn), AT_REST, AT_REST)
    commanded = ConstantVectorSource(pack_motion(p_c, np.eye(3), AT_REST, AT_REST))
    environment, desired, force_commanded = _external_impedance_run(commanded, CONTACT_FORCE,
                                                                    start)
    np.testing.assert_allclose(force_commanded.data()[:3].T, np.tile(shifted, (501, 1)),
                               atol=1e-15)
    data = desired.data()
    assert all(penetration(environment, p) > 1e-4 for p in data[:3].T)  # in contact throughout
    times = desired.sample_times()
    errors = logged_errors(desired, shifted, np.eye(3))
    e0 = errors[0]
    np.testing.assert_allclose(e0[:3], -offset, atol=1e-15)
    scale = np.repeat([np.abs(e0[:3]).max(), np.abs(e0[3:]).max()], 3)
    discrete = _semi_implicit_euler(e0, D_O, B_O, S_O, len(times) - 1)
    assert np.all(np.abs(errors - discrete).max(axis=0) < np.repeat([1e-9, 1e-5], 3) * scale)
    continuous = np.outer(damped_response(times, D_O, B_O, S_O, 1.0), e0)
    assert np.all(np.abs(errors - continuous).max(axis=0) < 0.02 * scale)
    force = environment.wrench(data[:3, -1], data[12:15, -1])
    np.testing.assert_allclose(force, [0, 0, -CONTACT_FORCE, 0, 0, 0], atol=1e-3)
    assert penetration(environment, data[:3, -1]) == pytest.approx(5e-4, abs=1e-7)


def test_external_impedance_out_of_contact_tracks_a_moving_command_exactly():
    """5 cm above the surface, no force: x_od follows x_oc moving at a constant twist with no error.

    (16) is an error dynamics with the commanded twist and acceleration fed forward, so a follower
    that starts on the commanded motion stays on it (to round-off) although the command moves
    20 cm/s and turns 0.5 rad/s; the environment model is zero all the way.
    """
    p0 = np.array([0.35, 0.0, 0.55])
    R0 = RotationMatrix.MakeYRotation(0.1).matrix()
    twist = np.array([0.2, -0.1, 0.03, 0.1, 0.5, -0.2])
    start = pack_motion(p0, R0, twist, AT_REST)
    environment, desired, force_commanded = _external_impedance_run(
        ConstantTwistMotion(p0, R0, twist), 0.0, start)
    times = desired.sample_times()
    data = desired.data()
    commanded = force_commanded.data()
    np.testing.assert_allclose(commanded[:3], (p0[:, None] + twist[:3, None] * times), atol=1e-15)
    for k in range(len(times)):
        R_c = commanded[3:12, k].reshape(3, 3)
        error = pose_error(data[:3, k], data[3:12, k].reshape(3, 3), commanded[:3, k], R_c)
        assert np.abs(error).max() < 1e-12, times[k]
        assert not environment.wrench(data[:3, k], data[12:15, k]).any()
    np.testing.assert_allclose(data[12:18], np.tile(twist[:, None], len(times)), atol=1e-12)


def test_external_impedance_out_of_contact_obeys_eq_21_in_the_normal_too():
    """Out of contact (16) is (21) as well: the model's difference (20) is two-sided.

    The stage adds ΣS_env, ΣB_env to S_o, B_o itself and takes Δh_ext,cd of (20), linear
    wherever x_oc and x_od are, so 5 cm above the surface an error along the normal decays like
    the tangential one, critically damped at √(98.7 / 0.1) = 31.4 rad/s (with a one-sided model
    the difference vanished here and the normal rang at √(10098.7 / 0.1) = 318 rad/s, ζ = 0.11).
    Both directions match the stage's semi-implicit Euler step of (21) to round-off, and the
    model force itself (one-sided) stays zero.
    """
    p_c = np.array([0.35, 0.0, 0.55])
    offset = np.array([1e-3, 0.0, 1e-3])
    start = pack_motion(p_c + offset, np.eye(3), AT_REST, AT_REST)
    commanded = ConstantVectorSource(pack_motion(p_c, np.eye(3), AT_REST, AT_REST))
    environment, desired, _ = _external_impedance_run(commanded, 0.0, start, duration=0.2)
    errors = logged_errors(desired, p_c, np.eye(3))
    expected = _semi_implicit_euler(np.array([-1e-3]), D_O, B_O, S_O, len(errors) - 1)[:, 0]
    np.testing.assert_allclose(errors[:, 2], expected, rtol=0, atol=1e-15)
    np.testing.assert_allclose(errors[:, 0], expected, rtol=0, atol=1e-15)
    assert errors[:, 2].max() < 1e-9  # no ringing: the error creeps in from below
    data = desired.data()
    assert not any(environment.wrench(data[:3, k], data[12:15, k]).any()
                   for k in range(data.shape[1]))


def test_the_models_difference_is_eq_20_wherever_the_poses_are():
    """Δh_ext,cd of the stage is Σ S_env Δx + Σ B_env Δẋ, eq. (20), exactly: both poses in
    contact, both out of it, and one on each side (x_env cancels); the one-sided model force
    h_ext(x_oc) − h_ext(x_od) agrees only when both are in contact."""
    environment = EnvironmentModel(**ENVIRONMENT)
    start = pack_motion([0.0, 0.0, 0.6], np.eye(3), AT_REST, AT_REST)
    stage = ExternalImpedance(inertia=D_O * np.eye(6), damping=B_O * np.eye(6),
                              stiffness=S_O * np.eye(6), environment=environment,
                              initial_motion=start)
    context = stage.CreateDefaultContext()
    rng = np.random.default_rng(3)
    for leader_z, follower_z in ((0.499, 0.4985), (0.56, 0.55), (0.501, 0.499)):
        leader = pack_motion([0.01, -0.02, leader_z], np.eye(3), rng.normal(size=6), AT_REST)
        follower = pack_motion([0.0, 0.01, follower_z], np.eye(3), rng.normal(size=6),
                               AT_REST)[:18]
        n = environment.normal
        expected = np.zeros(6)
        expected[:3] = n * (1e4 * n @ (leader[:3] - follower[:3])
                            + 1.0 * n @ (leader[12:15] - follower[12:15]))
        np.testing.assert_allclose(stage.wrench(context, leader, follower), expected,
                                   rtol=1e-14, atol=1e-14)
        one_sided = (environment.wrench(leader[:3], leader[12:15])
                     - environment.wrench(follower[:3], follower[12:15]))
        in_contact = leader_z < 0.5 and follower_z < 0.5
        assert (one_sided[2] == pytest.approx(expected[2], rel=1e-12)) == in_contact


def test_an_impedance_is_retuned_on_its_context_not_rebuilt():
    """D, B, S are a parameter of the stage's context: doubling D halves the follower's response
    to the same wrench error, on the same built system."""
    start = pack_motion([0.3, 0.0, 0.5], np.eye(3), np.zeros(6), np.zeros(6))
    stage = InternalImpedance(inertia=np.eye(6), stiffness=np.eye(6), damping=np.eye(6),
                              initial_motion=start, period=PERIOD)
    context = stage.CreateDefaultContext()
    stage.GetInputPort("desired_motion").FixValue(context, start)
    stage.GetInputPort("internal_wrench").FixValue(context, np.array([1.0, 0, 0, 0, 0, 0]))
    stage.GetInputPort("desired_internal_wrench").FixValue(context, np.zeros(6))
    first = stage.GetOutputPort("reference_motion").Eval(context)[18:24].copy()
    assert abs(first[0]) == pytest.approx(1.0)
    stage.set_impedance(context, inertia=2 * np.eye(6), damping=np.eye(6),
                        stiffness=np.eye(6))
    np.testing.assert_allclose(stage.impedance(context)[0], 2 * np.eye(6))
    second = stage.GetOutputPort("reference_motion").Eval(context)[18:24]
    np.testing.assert_allclose(second, first / 2, atol=1e-15)


def test_the_external_impedance_is_retuned_in_the_papers_terms():
    """D_o, B_o − ΣB_env, S_o − ΣS_env in and out, as the constructor takes them: re-tuning with
    the config's numbers keeps the environment model of (20)–(21)."""
    environment = EnvironmentModel(**ENVIRONMENT)
    start = pack_motion([0.0, 0.0, 0.6], np.eye(3), np.zeros(6), np.zeros(6))
    stage = ExternalImpedance(inertia=0.1 * np.eye(6), damping=6.28 * np.eye(6),
                              stiffness=98.7 * np.eye(6), environment=environment,
                              initial_motion=start)
    context = stage.CreateDefaultContext()
    inertia, damping, stiffness = stage.impedance(context)
    np.testing.assert_allclose(np.diag(stiffness), [98.7] * 6, rtol=1e-12)
    np.testing.assert_allclose(np.diag(damping), [6.28] * 6, rtol=1e-12)
    stage.set_impedance(context, inertia=0.2 * np.eye(6), damping=8.0 * np.eye(6),
                        stiffness=80.0 * np.eye(6))
    np.testing.assert_allclose(np.diag(stage.impedance(context)[2]), [80.0] * 6, rtol=1e-12)
    law_stiffness = ImpedanceStage.impedance(stage, context)[2]
    assert law_stiffness[2, 2] == pytest.approx(80.0 + ENVIRONMENT["stiffness"])
