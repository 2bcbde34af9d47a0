"""The hybrid position/force baseline (Raibert & Craig 1981 at object level): its law in plain
functions, its stage alone, a hold at rest, and the paper's task on the real Drake cell.

The law: Σ = n nᵀ, x_od = x_oc − δ n, δ̇ = k_i (f_c − f) on the measured normal contact force,
δ clamped to [0, max_depth], the offset's rate and acceleration fed forward consistently with the
followers' semi-implicit Euler step (:mod:`drake_coop.systems.hybrid_force_position`).
"""

import numpy as np
import pytest
from oracles import selection_matrices
from pydrake.math import RotationMatrix
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_coop.config.controllers import HybridForcePosition
from drake_coop.config.plant import PlantConfig
from drake_coop.config.scenario import Scenario, load_scenario, scenario_yaml, validate_scenario
from drake_coop.diagrams.cell import surface_normal
from drake_coop.diagrams.controllers import REGISTRY
from drake_coop.diagrams.hold import build_hold_diagram
from drake_coop.diagrams.integration import grasp_simulator_config
from drake_coop.diagrams.scenario_diagram import build_diagram
from drake_coop.errors import ConfigError
from drake_coop.math.signals import MOTION_SIZE, POSITION, ROTATION, pack_motion
from drake_coop.math.spatial import commanded_normal_force, normal_contact_force
from drake_coop.results import contact_normal_force, object_errors
from drake_coop.run import run_scenario
from drake_coop.systems.hybrid_force_position import (
    HybridForcePosition as HybridStage,
)
from drake_coop.systems.hybrid_force_position import (
    advance_offset,
    hybrid_motion,
    integral_step,
    offset_acceleration,
)

PERIOD = 1e-3
GAIN = 31.4 / 1e4  # the default k_i: pole 31.4 rad/s on the 1e4 N/m model
MAX_DEPTH = 5e-3
#: A tilted surface normal, so that no test passes by the world axes alone.
TILTED = np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0])
VELOCITY = slice(12, 15)
LINEAR_ACCELERATION = slice(18, 21)


def _commanded_motion():
    """An x_oc with every entry nonzero: pose, twist and acceleration."""
    R = RotationMatrix.MakeYRotation(0.3).matrix()
    return pack_motion([0.35, 0.02, 0.5], R, [0.1, -0.2, 0.05, 0.3, -0.1, 0.2],
                       [1.0, 0.5, -0.3, -0.2, 0.4, 0.1])


# --- 1. The law in plain functions -------------------------------------------------------------

def test_selection_splits_the_normal_from_the_tangent_plane():
    """Σ = n nᵀ and I − Σ (the oracle the law is checked against below) are complementary
    projections onto the normal and the tangent plane."""
    selection, complement = selection_matrices(TILTED)
    np.testing.assert_allclose(selection + complement, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(selection @ selection, selection, atol=1e-15)  # projections
    np.testing.assert_allclose(complement @ complement, complement, atol=1e-15)
    np.testing.assert_allclose(selection @ TILTED, TILTED, atol=1e-15)
    np.testing.assert_allclose(complement @ TILTED, 0.0, atol=1e-15)
    tangent = np.cross(TILTED, [1.0, 0.0, 0.0])
    np.testing.assert_allclose(selection @ tangent, 0.0, atol=1e-15)
    assert np.trace(selection) == pytest.approx(1.0)  # one force-controlled direction


def test_force_signs_follow_the_cell_and_the_task():
    """f from the contact wrench ON the ball ([τ; f], up), f_c from h_ext,c (into the surface)."""
    normal = np.array([0.0, 0.0, 1.0])
    on_ball = np.array([0.1, -0.2, 0.0, 0.3, 0.0, 4.0])
    assert normal_contact_force(normal, on_ball) == 4.0
    commanded = np.array([0.0, 0.0, -5.0, 0.0, 0.0, 0.0])
    assert commanded_normal_force(normal, commanded) == 5.0
    assert commanded_normal_force(TILTED, np.concatenate((-5.0 * TILTED, np.zeros(3)))) == \
        pytest.approx(5.0)


def test_integral_step_integrates_the_force_error_and_clamps():
    depth, rate = integral_step(1e-4, 5.0, 2.0, GAIN, PERIOD, MAX_DEPTH)
    assert rate == pytest.approx(GAIN * 3.0, rel=1e-12)
    assert depth == pytest.approx(1e-4 + PERIOD * GAIN * 3.0, rel=1e-12)
    # pressing harder than commanded from δ = 0: no lift above x_oc, rate 0
    assert integral_step(0.0, 0.0, 0.7, GAIN, PERIOD, MAX_DEPTH) == (0.0, 0.0)
    # on the way back down to 0 the last step is cut short, and its rate with it
    depth, rate = integral_step(1e-6, 0.0, 5.0, GAIN, PERIOD, MAX_DEPTH)
    assert depth == 0.0 and rate == pytest.approx(-1e-6 / PERIOD)
    # at the upper clamp: no windup, however long the force is missing
    assert integral_step(MAX_DEPTH, 5.0, 0.0, GAIN, PERIOD, MAX_DEPTH) == (MAX_DEPTH, 0.0)


def test_offset_is_consistent_under_semi_implicit_euler_with_one_tick_of_delay():
    """[δ; δ̇; rate]: the rate of tick k is the velocity of tick k + 1, and
    δ_{k+1} = δ_k + T δ̇_{k+1}, δ̇_{k+1} = δ̇_k + T δ̈_k hold to round-off."""
    offsets = [np.zeros(3)]
    errors = [0.0, 1.0, 3.0, 3.0, -2.0, 0.5]  # f_c − f at each tick (N)
    for error in errors:
        offsets.append(advance_offset(offsets[-1], error, 0.0, GAIN, PERIOD, MAX_DEPTH))
    offsets = np.array(offsets)
    for k in range(1, len(errors)):
        assert offsets[k + 1, 1] == pytest.approx(GAIN * errors[k - 1], abs=1e-15)
    for k in range(len(errors)):
        depth, velocity, _ = offsets[k]
        assert offsets[k + 1, 1] == pytest.approx(
            velocity + PERIOD * offset_acceleration(offsets[k], PERIOD), abs=1e-15)
        assert offsets[k + 1, 0] == pytest.approx(depth + PERIOD * offsets[k + 1, 1], abs=1e-15)
    assert offsets[-1, 0] == pytest.approx(PERIOD * GAIN * sum(errors[:-1]), abs=1e-15)


def test_hybrid_motion_moves_only_the_normal_component():
    """x_od = (I − Σ) x_oc + Σ (x_oc − δ n) in position, velocity and acceleration; R, ω, α and
    the tangential components x_oc's; δ = 0 gives x_oc to the bit."""
    commanded = _commanded_motion()
    selection, complement = selection_matrices(TILTED)
    offset = np.array([4e-4, 0.02, 0.05])
    motion = hybrid_motion(commanded, TILTED, offset, PERIOD)
    acceleration = offset_acceleration(offset, PERIOD)
    assert acceleration == pytest.approx(30.0)
    for part, shift in ((POSITION, 4e-4), (VELOCITY, 0.02), (LINEAR_ACCELERATION, acceleration)):
        value = commanded[part]
        np.testing.assert_allclose(motion[part], complement @ value
                                   + selection @ (value - shift * TILTED), atol=1e-14)
        np.testing.assert_allclose(complement @ motion[part], complement @ value,
                                   atol=1e-14)  # the position-controlled directions: x_oc
        assert TILTED @ (value - motion[part]) == pytest.approx(shift, rel=1e-12)
    for part in (ROTATION, slice(15, 18), slice(21, 24)):  # R, ω, α: x_oc's
        np.testing.assert_array_equal(motion[part], commanded[part])
    np.testing.assert_array_equal(hybrid_motion(commanded, TILTED, np.zeros(3), PERIOD),
                                  commanded)


# --- 2. The stage alone --------------------------------------------------------------------

def _stage_run(commanded_force, measured_force, duration, normal=TILTED):
    """The stage in a diagram, its inputs fixed: (stage, its context, the diagram output)."""
    builder = DiagramBuilder()
    stage = builder.AddSystem(HybridStage(normal=normal, integral_gain=GAIN,
                                          max_depth=MAX_DEPTH, period=PERIOD))
    for name in ("commanded_motion", "commanded_contact_wrench", "contact_wrench"):
        builder.ExportInput(stage.GetInputPort(name), name)
    builder.ExportOutput(stage.GetOutputPort("desired_motion"), "desired_motion")
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    diagram.GetInputPort("commanded_motion").FixValue(context, _commanded_motion())
    diagram.GetInputPort("commanded_contact_wrench").FixValue(
        context, np.concatenate((-commanded_force * normal, [0.1, 0.0, 0.0])))
    diagram.GetInputPort("contact_wrench").FixValue(
        context, np.concatenate(([0.0, 0.2, 0.0], measured_force * normal)))
    simulator.AdvanceTo(duration)
    output = diagram.GetOutputPort("desired_motion").Eval(context)
    return stage, stage.GetMyContextFromRoot(context), output


def test_stage_offset_grows_at_k_i_times_the_force_error_along_minus_n():
    """f_c = 5 N, f = 2 N: after 100 ticks (AdvanceTo(0.1) leaves the tick at 0.1 unhandled)
    δ = 99 T k_i · 3 N, one tick of delay; x_od is x_oc moved by −δ n, its velocity by −k_i 3 N n,
    nothing else moved."""
    stage, context, output = _stage_run(5.0, 2.0, 0.1)
    depth, velocity, acceleration = stage.offset(context)
    assert velocity == pytest.approx(GAIN * 3.0, rel=1e-12)
    assert depth == pytest.approx(99 * PERIOD * GAIN * 3.0, rel=1e-12)
    assert acceleration == pytest.approx(0.0, abs=1e-9)
    commanded = _commanded_motion()
    assert output.shape == (MOTION_SIZE,)
    np.testing.assert_allclose(output[POSITION], commanded[POSITION] - depth * TILTED, atol=1e-15)
    np.testing.assert_allclose(output[VELOCITY], commanded[VELOCITY] - velocity * TILTED,
                               atol=1e-15)
    np.testing.assert_allclose(output[LINEAR_ACCELERATION], commanded[LINEAR_ACCELERATION],
                               atol=1e-9)
    np.testing.assert_array_equal(output[ROTATION], commanded[ROTATION])


def test_stage_does_not_wind_up():
    """Out of contact with 5 N commanded δ stops at max_depth (1.6 cm/s: 0.32 s), at rest; with
    the ball pressing and nothing commanded δ never leaves 0 (no lift above x_oc)."""
    stage, context, output = _stage_run(5.0, 0.0, 0.5)
    assert stage.offset(context) == pytest.approx((MAX_DEPTH, 0.0, 0.0), abs=1e-15)
    np.testing.assert_allclose(output[POSITION], _commanded_motion()[POSITION]
                               - MAX_DEPTH * TILTED, atol=1e-15)
    stage, context, output = _stage_run(0.0, 3.0, 0.2)
    assert stage.offset(context) == (0.0, 0.0, 0.0)
    np.testing.assert_array_equal(output, _commanded_motion())


def test_stage_output_does_not_feed_through_the_measured_force():
    """x_od depends on x_oc and the state only: no algebraic loop through the plant."""
    stage = HybridStage(normal=TILTED, integral_gain=GAIN, max_depth=MAX_DEPTH)
    assert stage.HasDirectFeedthrough(stage.GetInputPort("commanded_motion").get_index(), 0)
    for name in ("commanded_contact_wrench", "contact_wrench"):
        assert not stage.HasDirectFeedthrough(stage.GetInputPort(name).get_index(), 0), name


# --- 3. The config --------------------------------------------------------------------------

def test_config_is_registered_validated_by_field_and_read_by_its_tag():
    config = HybridForcePosition()
    assert HybridForcePosition in REGISTRY
    assert config.integral_gain == pytest.approx(GAIN)
    for field, value in (("force_bandwidth", 0.0), ("environment_stiffness", -1.0),
                         ("max_depth", float("nan")), ("rate", 0.0)):
        scenario = Scenario(controller=HybridForcePosition(**{field: value}))
        with pytest.raises(ConfigError, match=rf"controller\.{field} = "):
            validate_scenario(scenario)
    scenario = Scenario(controller=HybridForcePosition())
    scenario.controller.internal_impedance.damping[2] = 0.0
    with pytest.raises(ConfigError, match=r"controller\.internal_impedance\.damping = "):
        validate_scenario(scenario)
    text = scenario_yaml(Scenario(controller=HybridForcePosition(force_bandwidth=20.0)))
    assert "controller: !HybridForcePosition\n" in text
    loaded = load_scenario(text).controller
    assert isinstance(loaded, HybridForcePosition) and loaded.force_bandwidth == 20.0


def test_the_gain_comes_from_the_model_never_from_the_real_surface():
    gains = []
    for stiffness in (1e4, 1e5):
        scenario = Scenario(controller=HybridForcePosition())
        scenario.plant.environment.stiffness = stiffness
        built = build_diagram(scenario)
        stage = built.controller.stages["hybrid_force_position"]
        gains.append(stage.integral_gain)
        np.testing.assert_allclose(stage.normal, built.cell.surface_normal)
    assert gains == [GAIN, GAIN]


# --- 4. On the real cell --------------------------------------------------------------------

def test_hold_at_rest_nothing_moves():
    """Commands constant at the initial pose, no squeeze, no contact force: the ball stays put
    (as under the other controllers, 0.1 mm), δ stays exactly 0, the sensors carry the weight."""
    config = PlantConfig()
    hold = build_hold_diagram(config, HybridForcePosition())
    simulator = Simulator(hold.diagram)
    ApplySimulatorConfig(grasp_simulator_config(hold.diagram, hold.controller.period), simulator)
    simulator.AdvanceTo(0.3)
    context = simulator.get_context()
    ball = hold.ball_logger.FindLog(context).data()
    assert np.all(np.isfinite(ball))
    assert np.linalg.norm(ball[4:7, -1] - ball[4:7, 0]) < 1e-4
    assert np.abs(ball[7:13]).max() < 1e-3  # at rest
    stage = hold.controller.stages["hybrid_force_position"]
    assert stage.offset(stage.GetMyContextFromRoot(context)) == (0.0, 0.0, 0.0)
    weight = config.ball.mass * config.gravity
    total = sum(logger.FindLog(context).data()[:, -1] for logger in hold.wrench_loggers)
    assert total[2] == pytest.approx(weight, abs=0.02 * weight)


def _landing_at_rest(scenario: Scenario) -> Scenario:
    """``scenario`` with its motion on the minimum-jerk profile (task.touchdown_speed = 0): the
    landing these tests were derived for. At the paper's touchdown (0.1 m/s) the commanded
    velocity steps to 0 at the surface and reaches this controller's internal impedance
    unsmoothed (10 rad/s, critically damped: x_ir passes x_id by about v / (e ω) ≈ 4 mm), so
    the ball is pressed 3.4 mm deep (34 N) and still 0.4 mm (4.2 N) at 1 s, and its force loop,
    which only pushes (δ ≥ 0), cannot pull it back; tests/diagrams/test_controllers.py shows that
    run."""
    scenario.task.touchdown_speed = 0.0
    return scenario


@pytest.fixture(scope="module")
def paper_run():
    return run_scenario(_landing_at_rest(Scenario(controller=HybridForcePosition())))


def test_paper_task_reaches_the_commanded_contact_force(paper_run):
    """The paper's task, landing at rest: 5 N within 0.5 % over the last 50 ms (measured
    5.007–5.008 N), every acceptance figure met, the loop stable at the start, at
    the end of the motion and in contact at the end."""
    result = paper_run
    assert result.status == "met", result.error
    summary = result.summary
    contact = summary["contact"]
    assert contact["contact_force_commanded_N"] == pytest.approx(5.0)
    assert abs(contact["contact_force_min_N"] - 5.0) < 0.025
    assert abs(contact["contact_force_N"] - 5.0) < 0.025
    assert contact_normal_force(result.scenario, result.logs).max() < 5.1  # overshoot < 2 %
    assert summary["commands_met"]
    for key in ("closed_loop_spectral_radius", "closed_loop_spectral_radius_end_of_motion",
                "closed_loop_spectral_radius_final"):
        assert summary[key] < 1.0, key


def test_paper_task_free_motion_is_pure_position_control(paper_run):
    """No force commanded before 0.5 s: δ is exactly 0 and x_od is x_oc (up to the landing)."""
    logs = paper_run.logs
    free = logs["time"] <= paper_run.scenario.task.contact_start
    np.testing.assert_array_equal(logs["desired_object_motion"][free],
                                  logs["commanded_motion"][free])
    assert paper_run.summary["free"]["verdicts"]["met"]


def test_paper_task_tangential_motion_errors_stay_small(paper_run):
    """The position-controlled directions, (I − Σ)(x_oc − p_o), and the orientation: within
    20 µm and 1 mrad over the whole run, 10 µm and 0.1 mrad in the last 50 ms (measured at most
    4.1 µm, at 0.68 s, and 0.59 mrad, at 0.29 s in the free motion; 1.6 µm and 26 µrad at the
    end). The error along
    the normal is the free motion's lag before landing (measured 0.14 mm at most)."""
    result = paper_run
    position_error, rotation_error = object_errors(result.scenario, result.logs)
    _, complement = selection_matrices(surface_normal(result.scenario.plant))
    tangential = np.linalg.norm(position_error @ complement, axis=1)
    angle = np.linalg.norm(rotation_error, axis=1)
    assert tangential.max() < 2e-5 and angle.max() < 1e-3
    end = result.logs["time"] >= result.scenario.simulation.duration - 0.05
    assert tangential[end].max() < 1e-5 and angle[end].max() < 1e-4
    contact = result.summary["contact"]
    assert contact["object_position_error_m"] < 1e-5
    assert contact["object_orientation_error_rad"] < 1e-4
    assert max(contact["internal_force_error_N"]) < 0.01 * result.scenario.task.squeeze_force


def test_a_stiffer_surface_than_modelled_still_gets_the_commanded_force():
    """The real surface 3e4 N/m, the controller's model 1e4 N/m: the loop's pole moves to
    94 rad/s and the measured force still settles on 5 N (measured 5.008 N; the paper's
    cascade, trusting its model, presses 15.002–15.003 N there)."""
    scenario = _landing_at_rest(Scenario(controller=HybridForcePosition()))
    scenario.plant.environment.stiffness = 3e4
    result = run_scenario(scenario, analyze_final_hold=False, check_path=False)
    assert result.status == "met", result.error
    contact = result.summary["contact"]
    assert abs(contact["contact_force_min_N"] - 5.0) < 0.025
    assert abs(contact["contact_force_N"] - 5.0) < 0.025
