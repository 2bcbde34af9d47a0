"""The paper's simulation (section VI) reproduced end to end, and its variants.

Real Drake plant, real bushing F/T sensors, real compliant contact; every controller stage in the
loop. The acceptance: at the end of each phase the motion errors are below 1 mm and 1 mrad, the
internal force error below 1 % of the commanded squeeze, and after contact the actual contact
force within 2 % of its command.
"""

import json
import re

import numpy as np
import pytest

from drake_coop.cli import main
from drake_coop.config.scenario import Scenario, load_scenario, scenario_yaml, three_arm_scenario
from drake_coop.diagrams.scenario_diagram import build_diagram
from drake_coop.errors import ConfigError
from drake_coop.run import collect_logs, run_scenario
from drake_coop.stability.holds import check_end_of_motion_stable


def _assert_meets_acceptance(result, contact_force: float, squeeze: float):
    assert result.status == "met", result.error
    summary = result.summary
    for phase in ("free", "contact"):
        figures = summary[phase]
        assert figures["object_position_error_m"] < 1e-3, phase
        assert figures["object_orientation_error_rad"] < 1e-3, phase
        share = squeeze / len(figures["internal_force_error_N"])  # each arm's own share
        assert max(figures["internal_force_error_N"]) < 0.01 * share, phase
        radius = result.scenario.plant.ball.radius
        assert max(figures["internal_moment_error_Nm"]) < 0.01 * share * radius, phase
    contact = summary["contact"]
    assert contact["contact_force_commanded_N"] == pytest.approx(contact_force)
    assert abs(contact["contact_force_min_N"] - contact_force) < 0.02 * contact_force
    assert abs(contact["contact_force_N"] - contact_force) < 0.02 * contact_force
    assert summary["free"]["contact_force_commanded_N"] == pytest.approx(0.0, abs=1e-9)
    assert summary["closed_loop_spectral_radius"] < 1.0
    assert summary["closed_loop_spectral_radius_final"] < 1.0
    assert summary["closed_loop_spectral_radius_end_of_motion"] < 1.0


@pytest.fixture(scope="module")
def paper_run():
    return run_scenario(Scenario())


def test_paper_scenario_meets_the_acceptance(paper_run):
    _assert_meets_acceptance(paper_run, contact_force=5.0, squeeze=10.0)


def test_paper_run_logs_what_the_figures_need(paper_run):
    logs = paper_run.logs
    times = logs["time"]
    assert times[0] == 0.0 and times[-1] == pytest.approx(1.0)
    assert np.all(np.diff(times) > 0)
    # the ball really moved 5 cm down and touched the surface at the end of the free motion
    ball_z = logs["ball_state"][:, 6]
    assert ball_z[0] == pytest.approx(0.55, abs=1e-5)
    assert ball_z[-1] == pytest.approx(0.5 - 5.0 / 1e4, abs=2e-5)  # 0.5 mm into the surface
    # the squeeze is along the grasp line: arm 1 pushes +y, arm 2 −y, 5 N each
    internal = logs["internal_wrenches"][-1]
    np.testing.assert_allclose(internal[[1, 7]], [5.0, -5.0], atol=0.05)


def test_the_ball_touches_down_at_half_a_second_at_the_commanded_speed(paper_run):
    """The paper's touchdown (section VI: contact at t = 0.5 s, at nonzero velocity): the motion
    profile arrives at task.touchdown_speed = 0.1 m/s, so the first logged contact force is at
    0.501 s (measured; the log's first sample after 0.5 s), the ball then moving down at 0.1 m/s;
    nothing touches before. (The minimum-jerk profile landed at rest, its first touch at
    0.485 s with the one-sided environment model, 0.563 s with the linear (20).)"""
    logs = paper_run.logs
    times = logs["time"]
    contact = logs["ball_contact_wrench"][:, 5]
    touch = np.argmax(contact > 1e-3)
    assert times[touch] == pytest.approx(0.5, abs=2e-3)
    assert np.all(contact[times < 0.5] < 1e-6)
    assert logs["ball_state"][touch - 1, 12] == pytest.approx(-0.1, abs=2e-3)  # v_z (m/s)


def test_out_of_contact_the_external_impedance_runs_eq_21_in_closed_loop(paper_run):
    """In the paper's run, wherever x_oc and x_od are both above the surface, the external
    impedance's logged acceleration obeys (16) with the linear (20), i.e. (21):
    ẍ_od − ẍ_oc = D_o⁻¹[(B_o − ΣB_env) Δẋ_ocd + (S_o − ΣS_env) Δx_ocd] in every translational
    direction, the normal one included, to round-off (measured 5e-16 m/s²). x_od does lag x_oc by
    up to 2e-5 m (the sampled integration), so the one-sided model (Δh_ext,cd = 0 out of contact,
    the normal with S_o = 1e4 + 98.7) would be 2 m/s² off."""
    logs = paper_run.logs
    commanded, desired = logs["force_commanded_motion"], logs["desired_object_motion"]
    above = (commanded[:, 2] > 0.5 + 1e-4) & (desired[:, 2] > 0.5 + 1e-4)
    assert above.sum() > 400
    error = commanded[above, 0:3] - desired[above, 0:3]
    rate = commanded[above, 12:15] - desired[above, 12:15]
    acceleration = desired[above, 18:21] - commanded[above, 18:21]
    np.testing.assert_allclose(acceleration, (6.28 * rate + 98.70 * error) / 0.1, rtol=0,
                               atol=1e-12)
    assert np.abs(error[:, 2]).max() > 1e-6
    one_sided = (7.28 * rate[:, 2] + 10098.70 * error[:, 2]) / 0.1
    assert np.abs(acceleration[:, 2] - one_sided).max() > 0.1


def test_changed_squeeze_and_contact_force_are_reached():
    scenario = Scenario()
    scenario.task.squeeze_force = 6.0
    scenario.task.contact_force = 3.0
    _assert_meets_acceptance(run_scenario(scenario), contact_force=3.0, squeeze=6.0)


def test_three_arms_reach_their_commands():
    result = run_scenario(three_arm_scenario())
    _assert_meets_acceptance(result, contact_force=5.0, squeeze=10.0)
    assert len(result.summary["contact"]["internal_force_error_N"]) == 3


def test_an_unstable_grasp_design_is_refused_before_the_run():
    """A lightly damped stiff grasp makes the sampled loop unstable; the multipliers say so."""
    scenario = Scenario()
    scenario.plant.grasp.damping_ratio = 0.05
    with pytest.raises(ConfigError, match=r"closed loop .* is unstable .* spectral radius "
                                          r"1\.0\d+, must be < 1; cause: "
                                          r"plant\.grasp\.damping_ratio = 0\.05"):
        run_scenario(scenario)


def test_a_failed_run_keeps_its_logs_and_says_why(tmp_path, capsys):
    """100 N of sensor noise trips the torque watchdog: logs kept, run marked failed, the
    diagnosis naming the fault. (A 3000 N squeeze did this until the run checked the loop held
    with its squeeze in the sensors; it is refused now, test_trust.py.)"""
    scenario = Scenario()
    scenario.faults.sensors.noise_force_N = 100.0
    path = tmp_path / "strong.yaml"
    path.write_text(scenario_yaml(scenario))
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--no-progress"]) == 1
    assert "TorqueLimitError" in capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed"
    assert "_motion_controller at t = " in summary["error"]
    assert "beyond its limit" in summary["error"]
    # the diagnosis: the loop linearized where the run was, and the fault
    assert "the sampled closed loop was" in summary["error"]
    assert summary["error"].endswith("with the faults faults.sensors.noise_force_N = 100")
    log = np.load(out / "log.npz")
    assert 0.0 < log["time"][-1] < 1.0
    assert log["time"][-1] == pytest.approx(summary["simulated_time_s"], abs=2e-3)


def test_cli_run_writes_every_result_and_the_scenario(tmp_path):
    out = tmp_path / "paper"
    scenario = Scenario()
    scenario.simulation.duration = 0.6
    path = tmp_path / "short.yaml"
    path.write_text(scenario_yaml(scenario))
    # 0.6 s ends while the contact force still ramps (0.5–0.7 s): missed, exit status 3
    assert main(["run", str(path), "--out", str(out), "--no-progress"]) == 3
    files = sorted(p.name for p in out.iterdir())
    assert files == ["fig3_object_motion.png", "fig4_forces.png", "fig_lyapunov.png", "log.csv",
                     "log.npz", "manifest.json", "scenario.yaml", "summary.json"]
    for figure in ("fig3_object_motion.png", "fig4_forces.png"):
        assert (out / figure).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert (out / figure).stat().st_size > 20_000
    summary = json.loads((out / "summary.json").read_text())
    for key in ("real_time_factor", "free", "contact", "status", "closed_loop_spectral_radius"):
        assert key in summary
    assert summary["real_time_factor"] > 0
    assert scenario_yaml(load_scenario((out / "scenario.yaml").read_text())) == \
        scenario_yaml(scenario)
    log = np.load(out / "log.npz")
    assert {"time", "ball_state", "ball_contact_wrench", "arm1.measured_wrench",
            "arm2.reference_motion"} <= set(log.files)
    # an existing folder is not overwritten without asking
    assert main(["run", str(path), "--out", str(out), "--no-progress"]) == 2


def test_results_are_written_atomically(paper_run, tmp_path, monkeypatch):
    """A failure while writing leaves neither the output folder nor a staging folder."""
    import drake_coop.io.figures
    from drake_coop.io.folders import write_results

    def broken(*args):
        raise OSError("disk full")

    monkeypatch.setattr(drake_coop.io.figures, "save_figures", broken)
    with pytest.raises(OSError, match="disk full"):
        write_results(paper_run, tmp_path / "out")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("sign, diverges", [(1.0, False), (-1.0, True)])
def test_internal_force_error_sign_is_proved_in_closed_loop(sign, diverges):
    """With h_i the wrench the hand exerts on the object, Δh_I = h_I − h_Id is stable and the
    paper's printed Δh_I = h_Id − h_I makes the stiff grasp diverge within tens of ms."""
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

    from drake_coop.diagrams.integration import grasp_simulator_config
    from drake_coop.diagrams.scenario_diagram import build_diagram

    built = build_diagram(Scenario())
    simulator = Simulator(built.diagram)
    for arm in built.cell.arms:
        impedance = built.controller.stages[f"{arm.name}/internal_impedance"]
        impedance.set_wrench_error_sign(
            impedance.GetMyMutableContextFromRoot(simulator.get_mutable_context()), sign)
    ApplySimulatorConfig(grasp_simulator_config(built.diagram), simulator)
    if diverges:
        with pytest.raises((RuntimeError, ValueError)) as failure:
            simulator.AdvanceTo(0.2)
        assert simulator.get_context().get_time() < 0.1, failure.value
    else:
        simulator.AdvanceTo(0.2)
        squeeze = collect_logs(built, simulator.get_context())["internal_wrenches"]
        assert squeeze[-1, 1] > 4.5  # arm 1 already pushes most of its 5 N along +y


def test_commands_can_come_from_outside_the_diagram():
    """With export_commands the cascade follows commands fixed on the diagram's input ports."""
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

    from drake_coop.diagrams.integration import grasp_simulator_config
    from drake_coop.diagrams.scenario_diagram import build_diagram
    from drake_coop.math.signals import pack_motion

    scenario = Scenario()
    built = build_diagram(scenario, export_commands=True)
    assert built.task is None
    diagram = built.diagram
    context = diagram.CreateDefaultContext()
    X_WO = scenario.plant.ball.initial_pose.GetDeterministicValue()
    hold = pack_motion(X_WO.translation(), X_WO.rotation().matrix(), np.zeros(6), np.zeros(6))
    squeeze = np.zeros(12)
    squeeze[1], squeeze[7] = 2.0, -2.0  # 2 N each along the grasp line, a step
    diagram.GetInputPort("commanded_motion").FixValue(context, hold)
    diagram.GetInputPort("commanded_contact_wrench").FixValue(context, np.zeros(6))
    diagram.GetInputPort("desired_internal_wrenches").FixValue(context, squeeze)
    simulator = Simulator(diagram, context)
    ApplySimulatorConfig(grasp_simulator_config(diagram), simulator)
    simulator.AdvanceTo(0.6)
    internal = collect_logs(built, simulator.get_context())["internal_wrenches"][-1]
    np.testing.assert_allclose(internal[[1, 7]], [2.0, -2.0], atol=0.02)
    ball = built.loggers["ball_state"].FindLog(simulator.get_context()).data()[4:7, -1]
    np.testing.assert_allclose(ball, X_WO.translation(), atol=1e-4)


def _three_arms_on_stiff_sensors():
    scenario = three_arm_scenario()
    scenario.plant.grasp.translational_stiffness = 1e6
    scenario.plant.grasp.rotational_stiffness = 1e4
    return scenario


def test_a_loop_unstable_at_the_end_of_the_motion_is_refused_before_the_run():
    """Three arms on 1e6 N/m sensors: stable at the start (ρ = 0.991), but with the impedance
    tuned there, held at the turned end pose pressing the commanded 5 N, ρ = 1.1307 (re-tuned
    there it would be 0.9935)."""
    with pytest.raises(ConfigError, match=r"HeckCascade is unstable at the end of the commanded "
                                          r"motion \(t = 0\.5 s, the ball pressed into the "
                                          r"surface by the contact force commanded at "
                                          r"t = 0\.7 s\): "
                                          r"one-tick spectral radius 1\.1\d+, must be < 1; "
                                          r"cause: plant\.grasp\..*the internal impedance tuned "
                                          r"at the start \(eq\. \(22\)\) no longer fits the arms "
                                          r"there: re-tuned at that pose, rho = 0\.99"):
        run_scenario(_three_arms_on_stiff_sensors())
    turned_less = _three_arms_on_stiff_sensors()
    turned_less.task.rotation_deg = 0.0
    assert check_end_of_motion_stable(build_diagram(turned_less), 1e-3) < 1.0


def test_a_loop_that_becomes_unstable_on_the_way_is_diagnosed():
    """The same cell run without the end-of-motion check: the sampled loop turns unstable as the
    ball turns (ρ ≈ 1.13 by 0.5 s); the failed run says so."""
    scenario = _three_arms_on_stiff_sensors()
    result = run_scenario(scenario, analyze_final_hold=False, check_path=False)
    assert result.summary["closed_loop_spectral_radius"] < 1.0
    assert result.status == "failed"
    assert re.search(r"the sampled closed loop was unstable at t = 0\.\d+ s "
                     r"\(one-tick spectral radius 1\.\d+\)", result.error), result.error


def test_a_log_period_that_does_not_divide_the_duration_still_judges_both_phases():
    scenario = Scenario()
    scenario.simulation.duration = 0.6
    scenario.simulation.log_period = 0.007  # the last sample at 0.595 s
    result = run_scenario(scenario, analyze_final_hold=False, check_path=False)
    assert result.logs["time"][-1] < 0.6
    assert result.summary["contact"] is not None
    assert result.summary["free"]["verdicts"]["met"]


def test_result_folders_get_the_users_permissions(paper_run, tmp_path):
    import os
    import stat

    from drake_coop.io.folders import write_results

    write_results(paper_run, tmp_path / "out")
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE((tmp_path / "out").stat().st_mode) == 0o777 & ~umask
