"""``drake-coop compare``: one cell and task under several controllers, a failure is a row."""

import json

import numpy as np

from drake_coop.cli import main
from drake_coop.config.scenario import Scenario, scenario_yaml


def _short_scenario(tmp_path, noise=0.0):
    scenario = Scenario()
    scenario.simulation.duration = 0.6
    scenario.faults.sensors.noise_force_N = noise
    path = tmp_path / "short.yaml"
    path.write_text(scenario_yaml(scenario))
    return path


def test_compare_writes_a_run_folder_per_controller_the_json_and_the_figure(tmp_path, capsys):
    out = tmp_path / "compare"
    assert main(["compare", str(_short_scenario(tmp_path)), "--out", str(out),
                 "--controllers", "HeckCascade,MotionControlOnly,GravityCompensationHold"]) == 0
    captured = capsys.readouterr()
    printed = captured.out
    for name in ("HeckCascade", "MotionControlOnly", "GravityCompensationHold"):
        assert name in printed
        assert (out / name / "summary.json").is_file()
        assert (out / name / "log.npz").is_file()
    progress = captured.err.splitlines()  # one line as each run finishes, in finishing order
    assert sorted(line.split("] ")[1].split(":")[0] for line in progress) == sorted(
        ("HeckCascade", "MotionControlOnly", "GravityCompensationHold"))
    assert [line.split(" ")[1] for line in progress] == ["[1/3]", "[2/3]", "[3/3]"]
    missed = json.loads((out / "MotionControlOnly" / "summary.json").read_text())["missed"]
    assert f"MotionControlOnly missed: {', '.join(missed)}" in printed  # which commands
    assert any(line.endswith(f"MotionControlOnly: missed ({', '.join(missed)})")
               for line in progress)
    comparison = json.loads((out / "comparison.json").read_text())
    assert list(comparison) == ["HeckCascade", "MotionControlOnly", "GravityCompensationHold"]
    # (0.6 s: the free motion is judged; the contact force is still ramping up)
    assert comparison["HeckCascade"]["free"]["verdicts"]["met"] is True
    assert comparison["MotionControlOnly"]["free"]["verdicts"]["internal_force"] is False
    assert (out / "comparison.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = json.loads((out / "HeckCascade" / "summary.json").read_text())
    assert summary == comparison["HeckCascade"]
    with np.load(out / "HeckCascade" / "log.npz") as log:
        assert log["time"][-1] > 0.59
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging left
    # an existing comparison is not replaced without asking
    assert main(["compare", str(_short_scenario(tmp_path)), "--out", str(out),
                 "--controllers", "HeckCascade"]) == 2


def test_a_controller_that_fails_is_a_row_with_its_diagnosis(tmp_path, capsys):
    """100 N of sensor noise: the cascade's torque watchdog stops its run (its internal impedance
    turns the noise into torque beyond the limits); the hold, whose feed-forward J_iᵀ h_i passes
    the noise on unamplified, runs on; the comparison completes."""
    out = tmp_path / "compare"
    assert main(["compare", str(_short_scenario(tmp_path, noise=100.0)), "--out", str(out),
                 "--controllers", "HeckCascade,GravityCompensationHold"]) == 0
    comparison = json.loads((out / "comparison.json").read_text())
    assert comparison["HeckCascade"]["status"] == "failed"
    assert "TorqueLimitError" in comparison["HeckCascade"]["error"]
    assert comparison["GravityCompensationHold"]["status"] == "missed"
    assert "TorqueLimitError" in capsys.readouterr().out


def test_an_unknown_controller_is_refused_before_anything_runs(tmp_path, capsys):
    out = tmp_path / "compare"
    assert main(["compare", "--out", str(out), "--controllers", "HeckCascade,Nope"]) == 2
    assert "Nope" in capsys.readouterr().err and not out.exists()


def _dies_or_reports(text, folder, results, figure_format):
    """A stand-in for a run, in the worker process: one of them dies as a segfault would."""
    import os

    if folder.endswith("dies"):
        os._exit(3)
    results.put({"status": "met", "commands_met": True})


def test_a_worker_that_dies_costs_only_its_own_row(tmp_path):
    from drake_coop.studies.compare import _run_all

    texts = {"first": "", "dies": "", "last": ""}
    summaries = _run_all(texts, tmp_path, workers=2, target=_dies_or_reports)
    assert list(summaries) == ["first", "dies", "last"]
    assert summaries["first"]["status"] == summaries["last"]["status"] == "met"
    assert summaries["dies"]["status"] == "failed"
    assert "exit code 3" in summaries["dies"]["error"]


def test_an_empty_controller_list_and_no_workers_are_refused(tmp_path, capsys):
    for option in (["--controllers", ","], ["--controllers", ""], ["--workers", "0"]):
        assert main(["compare", "--out", str(tmp_path / "c"), *option]) == 2
    assert "no controller named" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()


def test_a_controller_registered_outside_the_package_is_refused_before_anything_runs(tmp_path):
    import dataclasses as dc

    import pytest

    from drake_coop.config.controllers import validate_gravity_compensation_hold
    from drake_coop.diagrams.controllers import Controller, register, unregister
    from drake_coop.diagrams.controllers.holds import add_gravity_compensation_hold
    from drake_coop.errors import ConfigError
    from drake_coop.studies.compare import compare_controllers

    @dc.dataclass
    class OutsideHold:
        rate: float = 1000.0

    register(OutsideHold, validate_gravity_compensation_hold,
             Controller(add_gravity_compensation_hold, "a test's hold"))
    try:
        with pytest.raises(ConfigError, match="OutsideHold.*outside the package"):
            compare_controllers(Scenario(), tmp_path / "c", ["OutsideHold"])
    finally:
        unregister(OutsideHold)
    assert not (tmp_path / "c").exists()
