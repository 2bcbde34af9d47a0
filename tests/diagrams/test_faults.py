"""Faults and model errors: each acts where it happens on real hardware, by the amount it should,
and a faulty run either stays within its stated bound or says what missed and which faults acted.
All off by default: the paper's scenario is unchanged (tests/run/test_paper_scenario.py)."""

import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    ConstantVectorSource,
    TrajectorySource,
    VectorLogSink,
    ZeroOrderHold,
)
from pydrake.trajectories import PiecewisePolynomial

from drake_coop.config.faults import dropout_table, noise_table
from drake_coop.config.scenario import Scenario, validate_scenario
from drake_coop.errors import ConfigError
from drake_coop.run import run_scenario
from drake_coop.systems.drive_faults import TorqueDelay, TorqueRateLimiter
from drake_coop.systems.sensor_faults import SensorFaultInjector

PERIOD = 1e-3


def _short(edit) -> Scenario:
    """The paper's task to 0.75 s (the contact force reached, judged over 0.70–0.75 s)."""
    scenario = Scenario()
    scenario.simulation.duration = 0.75
    edit(scenario)
    return scenario


# ---------------------------------------------------------------------------------------------
# The sensors


def _injector_output(R_WA, wrench, ticks=5, **faults):
    arms = ["a"]
    defaults = dict(offset=np.zeros(6), drift=np.zeros(6), quantization=np.zeros(6),
                    noise=np.zeros((ticks, 1, 6)), dropped=np.zeros((ticks, 1), dtype=bool))
    defaults.update(faults)
    injector = SensorFaultInjector(arms, PERIOD, **defaults)
    context = injector.CreateDefaultContext()
    injector.GetInputPort("a_true_wrench").FixValue(context, wrench)
    injector.GetInputPort("a_sensor_rotation").FixValue(context, R_WA.reshape(-1))
    return injector, context


def test_a_bias_acts_in_the_sensor_frame():
    """b = [0.5 N along the sensor's x; 0.1 N m about its z]: reported h = h + R_WA b."""
    R_WA = RotationMatrix(RollPitchYaw(0.3, -0.2, 1.1)).matrix()
    wrench = np.array([1.0, -2.0, 0.5, 0.01, 0.02, -0.03])
    bias = np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.1])
    injector, context = _injector_output(R_WA, wrench, offset=bias)
    reported = injector.GetOutputPort("a_measured_wrench").Eval(context)
    np.testing.assert_allclose(reported[:3] - wrench[:3], R_WA @ bias[:3], atol=1e-14)
    np.testing.assert_allclose(reported[3:] - wrench[3:], R_WA @ bias[3:], atol=1e-14)


def test_drift_grows_with_the_tick_and_quantization_rounds_in_the_sensor_frame():
    R_WA = np.eye(3)
    wrench = np.array([1.234, 0.0, 0.0, 0.0, 0.0, 0.0])
    drift = np.array([0.0, 0.0, 2.0, 0.0, 0.0, 0.0])
    injector, context = _injector_output(R_WA, wrench, ticks=400, drift=drift,
                                         quantization=np.full(6, 0.05))
    context.SetTime(0.3)  # tick 300: the drift has added 0.6 N
    reported = injector.GetOutputPort("a_measured_wrench").Eval(context)
    np.testing.assert_allclose(reported[:3], [1.25, 0.0, 0.6], atol=1e-12)


def test_noise_is_white_with_its_sigma_and_reproducible_from_the_seed():
    sigma = np.array([0.1, 0.1, 0.1, 0.01, 0.01, 0.01])
    table = noise_table(sigma, 20000, 2, seed=7)
    np.testing.assert_allclose(table.std(axis=0), np.tile(sigma, (2, 1)), rtol=0.03)
    assert abs(np.corrcoef(table[1:, 0, 0], table[:-1, 0, 0])[0, 1]) < 0.03  # white
    np.testing.assert_array_equal(table, noise_table(sigma, 20000, 2, seed=7))
    assert not np.array_equal(table, noise_table(sigma, 20000, 2, seed=8))


def test_dropouts_start_at_their_rate_and_hold_the_last_report():
    dropped = dropout_table(rate_hz=10.0, length=5, ticks=100_000, arms=1, period=PERIOD,
                            seed=3)
    starts = np.count_nonzero(np.diff(dropped[:, 0].astype(int)) == 1)
    assert starts == pytest.approx(100.0 * 10.0, rel=0.1)  # 100 s at 10 Hz
    schedule = np.zeros((12, 1), dtype=bool)
    schedule[4:7, 0] = True  # ticks 4, 5 and 6 drop out
    injector, _ = _injector_output(np.eye(3), np.zeros(6), ticks=12, dropped=schedule)
    builder = DiagramBuilder()
    builder.AddSystem(injector)
    times = np.arange(12) * PERIOD
    ramp = builder.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(
        times, np.tile(np.arange(12.0), (6, 1)))))
    rotation = builder.AddSystem(ConstantVectorSource(np.eye(3).reshape(-1)))
    builder.Connect(ramp.get_output_port(), injector.GetInputPort("a_true_wrench"))
    builder.Connect(rotation.get_output_port(), injector.GetInputPort("a_sensor_rotation"))
    sink = builder.AddSystem(VectorLogSink(6, PERIOD))
    builder.Connect(injector.GetOutputPort("a_measured_wrench"), sink.get_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(11 * PERIOD)
    reported = sink.FindLog(simulator.get_context()).data()[0]
    np.testing.assert_allclose(reported, [0, 1, 2, 3, 3, 3, 3, 7, 8, 9, 10, 11])


def test_a_sensor_bias_is_what_the_controllers_read_and_the_run_is_judged_by_the_truth():
    """0.5 N of bias along each sensor's x (the hand's push axis): the controllers' measured
    wrench minus the true one is R_WA b at every sample; the cascade squeezes to what its sensors
    say, so the true internal force is off by the bias (measured 0.43 N) and the run is
    'missed', its verdicts computed from the true wrench."""
    scenario = _short(lambda s: setattr(s.faults.sensors, "bias_force_N", [0.5, 0.0, 0.0]))
    result = run_scenario(scenario, analyze_final_hold=False)
    logs = result.logs
    offset = logs["arm1.measured_wrench"][:, :3] - logs["arm1.true_wrench"][:, :3]
    np.testing.assert_allclose(np.linalg.norm(offset, axis=1), 0.5, atol=1e-9)
    assert result.status == "missed"
    error = max(result.summary["contact"]["internal_force_error_N"])
    assert 0.3 < error < 0.6, error
    assert result.summary["faults"] == {"sensors": True, "actuation": False, "model": False,
                                        "seed": 0}


def test_sensor_noise_is_reproducible_from_the_seed_in_a_run():
    def noisy(seed):
        def edit(s):
            s.faults.sensors.noise_force_N = 0.02
            s.faults.seed = seed
        scenario = _short(edit)
        scenario.simulation.duration = 0.55
        return run_scenario(scenario, analyze_final_hold=False, check_path=False)

    first, again, other = noisy(1), noisy(1), noisy(2)
    np.testing.assert_array_equal(first.logs["arm1.measured_wrench"],
                                  again.logs["arm1.measured_wrench"])
    assert not np.array_equal(first.logs["arm1.measured_wrench"],
                              other.logs["arm1.measured_wrench"])


# ---------------------------------------------------------------------------------------------
# The drives


def _drive_response(system, command_times, commands, steps=12):
    builder = DiagramBuilder()
    source = builder.AddSystem(TrajectorySource(
        PiecewisePolynomial.ZeroOrderHold(command_times, commands)))
    hold = builder.AddSystem(ZeroOrderHold(PERIOD, commands.shape[0]))  # a controller's output
    builder.AddSystem(system)
    builder.Connect(source.get_output_port(), hold.get_input_port())
    builder.Connect(hold.get_output_port(), system.get_input_port())
    sink = builder.AddSystem(VectorLogSink(commands.shape[0], PERIOD))
    sink_in = builder.AddSystem(VectorLogSink(commands.shape[0], PERIOD))
    builder.Connect(system.get_output_port(), sink.get_input_port())
    builder.Connect(hold.get_output_port(), sink_in.get_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(steps * PERIOD)
    context = simulator.get_context()
    return (sink_in.FindLog(context).data().T, sink.FindLog(context).data().T)


def test_a_delay_of_k_ticks_applies_the_command_of_k_ticks_ago():
    times = np.arange(20) * PERIOD
    commands = np.vstack([np.arange(20.0) + 1.0, -np.arange(20.0)])
    for k in (1, 3):
        commanded, applied = _drive_response(TorqueDelay(2, k, PERIOD), times, commands)
        # (sample 0 is the loggers' view before the first tick: the hold's initial zeros)
        commanded, applied = commanded[1:], applied[1:]
        np.testing.assert_array_equal(applied[k:], commanded[:-k])
        np.testing.assert_array_equal(applied[:k], np.tile(commanded[0], (k, 1)))


def test_a_rate_limit_moves_the_torque_by_at_most_rate_times_period_per_tick():
    times = np.arange(20) * PERIOD
    commands = np.vstack([np.where(np.arange(20) < 3, 0.0, 10.0), np.zeros(20)])
    commanded, applied = _drive_response(TorqueRateLimiter(2, 2000.0, PERIOD), times, commands)
    steps = np.diff(applied[:, 0])
    assert np.all(np.abs(steps) <= 2.0 + 1e-12) and steps.max() == pytest.approx(2.0)
    np.testing.assert_allclose(applied[-1, 0], 10.0)


def test_a_delayed_drive_still_meets_the_paper_task():
    """Three ticks between torque and joints (measured: the contact force 4.948–4.973 N for 5 N,
    the position error 4.8e-5 m): within the acceptance, with the loop checked delayed."""
    scenario = Scenario()
    scenario.faults.actuation.delay_ticks = 3
    result = run_scenario(scenario, analyze_final_hold=False)
    assert result.status == "met", result.summary["missed"]


def test_torque_limits_too_low_to_hold_the_start_are_refused():
    """Joint 2 (the shoulder) limited to 5 N m: holding the arm and the ball needs far more."""
    scenario = Scenario()
    scenario.plant.arms[0].torque_limits_Nm = [80.0, 5.0, 60.0, 15.0, 15.0, 15.0]
    with pytest.raises(ConfigError, match=r"plant\.arms\[0\]\.torque_limits_Nm\[1\] = 5: "
                                          r"holding the ball at the start needs .* N m at joint 2"):
        run_scenario(scenario)


def test_torque_limits_are_configurable_and_saturate_every_controller():
    """A squeeze of 3000 N with the shoulders limited to 60 N m: the cascade's watchdog stops the
    run naming the limit, and the plant's applied torque never exceeded it (the drives
    saturate, whatever the controller asks)."""
    def edit(s):
        s.task.squeeze_force = 3000.0
        for arm in s.plant.arms:
            arm.torque_limits_Nm = [60.0, 60.0, 60.0, 15.0, 15.0, 15.0]
    result = run_scenario(_short(edit), analyze_final_hold=False, check_path=False)
    assert result.status == "failed"
    assert "TorqueLimitError" in result.error
    for arm in ("arm1", "arm2"):
        applied = np.abs(result.logs[f"{arm}.joint_torque"])
        assert (applied <= np.array([60.0, 60.0, 60.0, 15.0, 15.0, 15.0]) + 1e-9).all()


# ---------------------------------------------------------------------------------------------
# The controller's model


def test_heavier_links_in_the_model_leave_the_object_off_its_path():
    """The model's links 10 % heavier than the plant's: the inverse dynamics over-compensates
    gravity and the ball rides 1.6 mm off its path (measured 1.65e-3 m free, 1.52e-3 m in
    contact), beyond the 1 mm acceptance: 'missed', naming the object position."""
    scenario = _short(lambda s: setattr(s.faults.model, "link_mass_scale", 1.1))
    result = run_scenario(scenario, analyze_final_hold=False, check_path=False)
    assert result.status == "missed"
    assert "free.object_position" in result.summary["missed"]
    assert 1e-3 < result.summary["free"]["object_position_error_m"] < 3e-3


def test_a_wrong_grasp_point_in_the_model_moves_the_object():
    """The model believes every hand 2 mm higher on the ball than it is: the object is placed
    about that much too low (measured 3.4 mm) and presses on the surface instead of touching it."""
    scenario = _short(lambda s: setattr(s.faults.model, "grasp_point_offset_mm",
                                        [0.0, 0.0, 2.0]))
    result = run_scenario(scenario, analyze_final_hold=False, check_path=False)
    assert result.status == "missed"
    assert result.summary["free"]["object_position_error_m"] > 1.5e-3


def test_a_surface_believed_higher_than_it_is_changes_nothing_in_the_cascade():
    """The model believes the surface 2 mm higher: (16) differences the model at x_oc and x_od
    (its height cancels), and the feed-forward's contact-force rate is gated by x_oc's surface
    too, so the run is the fault-free one sample for sample (gated by the model's surface alone,
    the feed-forward pushed the ball 38 µm into the surface before 0.5 s and the free internal
    moment error missed, 0.028 N m)."""
    def run(offset):
        scenario = _short(lambda s: setattr(s.faults.model, "surface_height_offset_m", offset))
        scenario.simulation.duration = 0.55
        return run_scenario(scenario, analyze_final_hold=False, check_path=False)

    believed_higher, truth = run(0.002), run(0.0)
    assert believed_higher.summary["free"]["internal_moment_error_Nm"] == pytest.approx(
        truth.summary["free"]["internal_moment_error_Nm"], abs=1e-12)
    np.testing.assert_array_equal(believed_higher.logs["ball_state"], truth.logs["ball_state"])


def test_the_object_impedance_uses_the_modelled_ball_mass():
    """ObjectImpedance computes the object's wrench from its model of the ball: the model 50 %
    heavier lifts it, the cascade (which needs no object model) does not notice."""
    from drake_coop.config.controllers import ObjectImpedance
    from drake_coop.diagrams.scenario_diagram import build_diagram

    scenario = Scenario(controller=ObjectImpedance())
    scenario.faults.model.ball_mass_scale = 1.5
    built = build_diagram(scenario)
    assert built.cell.model.config.ball.mass == pytest.approx(0.15)
    assert built.cell.config.ball.mass == pytest.approx(0.1)
    np.testing.assert_allclose(built.cell.model.ball_inertia, 0.4 * 0.15 * 0.01 * np.eye(3))


@pytest.mark.parametrize("field, value, match", [
    ("sensors.noise_force_N", -1.0, r"faults\.sensors\.noise_force_N = -1\.0: must be"),
    ("sensors.dropout_ticks", 3, r"faults\.sensors\.dropout_rate_hz = 0\.0 and .* give both"),
    ("actuation.delay_ticks", 51, r"faults\.actuation\.delay_ticks = 51: .*\[0, 50\]"),
    ("model.ball_mass_scale", 0.0, r"faults\.model\.ball_mass_scale = 0\.0: must be within"),
    ("model.grasp_point_offset_mm", [0.0, 0.0, 30.0], r"at most 20 mm"),
])
def test_meaningless_faults_are_refused(field, value, match):
    scenario = Scenario()
    group, name = field.split(".")
    setattr(getattr(scenario.faults, group), name, value)
    with pytest.raises(ConfigError, match=match):
        validate_scenario(scenario)


def test_a_failed_faulty_run_names_its_faults():
    def edit(s):
        s.task.squeeze_force = 3000.0
        s.faults.actuation.delay_ticks = 1
    result = run_scenario(_short(edit), analyze_final_hold=False, check_path=False)
    assert result.status == "failed"
    assert "with the faults faults.actuation.delay_ticks = 1" in result.error


def test_the_drives_delay_is_in_the_checked_loop():
    """A ρ check primes the drives' delay lines before it linearizes (TorqueDelay.prime, at
    rest the line holds the torque being applied): left empty, as in the initial state, the
    drive passes the torque straight through and the checked loop is the undelayed one (its
    multipliers those of the loop without the delay to 5e-12, measured); filled, the delay
    moves them (by up to 0.34 in |μ| with 3 ticks, measured), with 1 tick as with 3."""
    from drake_coop.diagrams.integration import resolve_simulator_config
    from drake_coop.diagrams.scenario_diagram import build_diagram
    from drake_coop.stability import multipliers as analysis

    def multipliers(ticks, prime=True):
        scenario = Scenario()
        scenario.faults.actuation.delay_ticks = ticks
        built = build_diagram(scenario)
        period = built.controller.period
        config = resolve_simulator_config(built.diagram, period, scenario.simulation.simulator)
        if prime:
            mu = analysis.initial_multipliers(built.diagram, period, config)
        else:
            simulator = analysis.simulator_from(built.diagram, config)
            simulator.Initialize()
            mu = analysis.closed_loop_multipliers(built.diagram, simulator.get_context(), period,
                                                  config)
        return np.sort(np.abs(mu[np.abs(mu - 1.0) > 1e-6]))[::-1][:60]

    undelayed = multipliers(0)
    np.testing.assert_allclose(multipliers(3, prime=False), undelayed, atol=1e-9)
    for ticks in (1, 3):
        assert np.max(np.abs(multipliers(ticks) - undelayed)) > 0.1, ticks
