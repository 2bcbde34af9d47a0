"""``drake-coop compare``: one cell and task under several controllers, a failure is a row."""

import json

import numpy as np

from drake_coop.cli import main
from drake_coop.scenario import Scenario, scenario_yaml


def _short_scenario(tmp_path, squeeze=10.0):
    scenario = Scenario()
    scenario.simulation.duration = 0.6
    scenario.task.squeeze_force = squeeze
    path = tmp_path / "short.yaml"
    path.write_text(scenario_yaml(scenario))
    return path


def test_compare_writes_a_run_folder_per_controller_the_json_and_the_figure(tmp_path, capsys):
    out = tmp_path / "compare"
    assert main(["compare", str(_short_scenario(tmp_path)), "--out", str(out),
                 "--controllers", "HeckCascade,MotionControlOnly,GravityCompensationHold"]) == 0
    printed = capsys.readouterr().out
    for name in ("HeckCascade", "MotionControlOnly", "GravityCompensationHold"):
        assert name in printed
        assert (out / name / "summary.json").is_file()
        assert (out / name / "log.npz").is_file()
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
    """A squeeze no arm can deliver: the cascade's torque watchdog stops its run; the hold, which
    ignores the squeeze, runs on; the comparison completes."""
    out = tmp_path / "compare"
    assert main(["compare", str(_short_scenario(tmp_path, squeeze=3000.0)), "--out", str(out),
                 "--controllers", "HeckCascade,GravityCompensationHold"]) == 0
    comparison = json.loads((out / "comparison.json").read_text())
    assert comparison["HeckCascade"]["status"] == "failed"
    assert "TorqueLimitError" in comparison["HeckCascade"]["error"]
    assert comparison["GravityCompensationHold"]["status"] == "ok"
    assert "TorqueLimitError" in capsys.readouterr().out


def test_an_unknown_controller_is_refused_before_anything_runs(tmp_path, capsys):
    out = tmp_path / "compare"
    assert main(["compare", "--out", str(out), "--controllers", "HeckCascade,Nope"]) == 2
    assert "Nope" in capsys.readouterr().err and not out.exists()
