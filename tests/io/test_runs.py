"""A run folder loaded back (drake_coop.io.runs.load_run), and its logs as a table (log.csv,
RunResult.log_table): one real, short run of ``drake-coop run --set``."""

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scenarios import quick_options

from drake_coop import cli
from drake_coop.config.keys import scenario_tree
from drake_coop.errors import ConfigError
from drake_coop.io.folders import write_results
from drake_coop.io.manifests import write_manifest
from drake_coop.io.runs import LoadedRun, load_run


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """(the RunResult of ``drake-coop run --set simulation.duration=0.6``, its folder)."""
    folder = tmp_path_factory.mktemp("runs") / "short"
    captured = []
    real = cli.run_scenario

    def capture(*arguments, **keywords):
        captured.append(real(*arguments, **keywords))
        return captured[-1]

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(cli, "run_scenario", capture)
        status = cli.main(["run", "--set", "simulation.duration=0.6", "--set",
                           "task.contact_force=4", "--no-progress", "--out", str(folder)])
    assert status == cli.EXIT_MISSED  # the contact force is still ramping at 0.6 s
    return captured[0], folder


def test_load_run_round_trips_a_real_run(written):
    result, folder = written
    loaded = load_run(folder)
    assert isinstance(loaded, LoadedRun) and loaded.folder == folder
    assert result.scenario.task.contact_force == 4.0
    assert scenario_tree(loaded.scenario) == scenario_tree(result.scenario)
    assert loaded.summary == json.loads(json.dumps(result.summary))
    assert (loaded.status, loaded.error, loaded.simulated_time) == \
        (result.status, result.error, result.simulated_time)
    assert list(loaded.logs) == list(result.logs)
    for name, data in result.logs.items():
        assert loaded.logs[name].dtype == data.dtype and loaded.logs[name].shape == data.shape
        assert loaded.logs[name].tobytes() == data.tobytes(), name  # bit for bit
    assert "log.csv" in loaded.manifest["files"]


def test_the_log_keys_are_the_same_in_python_and_on_disk(written):
    result, folder = written
    with np.load(folder / "log.npz") as archive:
        assert archive.files == list(result.logs)
    assert {"arm1.state", "arm2.measured_wrench", "arm1.joint_torque",
            "arm2.reference_motion"} <= set(result.logs)
    assert not [name for name in result.logs if "/" in name]


def test_the_table_matches_log_npz_exactly(written):
    result, folder = written
    table = result.log_table()
    with np.load(folder / "log.npz") as archive:
        arrays = {name: archive[name] for name in archive.files}
    assert table.columns[0] == "time"
    assert len(table.columns) == 1 + sum(data.shape[1] for name, data in arrays.items()
                                         if name != "time")
    start = 1
    for name, data in arrays.items():  # each signal's columns in log.npz's order, named by it
        if name != "time":
            assert all(column.startswith(name) for column in
                       table.columns[start:start + data.shape[1]]), name
            start += data.shape[1]
    assert table.columns.is_unique
    stacked = np.hstack([arrays["time"][:, None]] + [data.reshape(len(data), -1)
                                                     for name, data in arrays.items()
                                                     if name != "time"])
    assert np.array_equal(table.to_numpy(), stacked)
    for column in ("time", "arm1.measured_wrench.fx", "ball_state.position.z",
                   "arm1.state.q3", "commanded_motion.rotation.xy", "internal_wrenches.arm2.mz",
                   "V1.arm1", "V3"):
        assert column in table.columns
    assert np.array_equal(table["ball_state.position.z"], arrays["ball_state"][:, 6])
    assert np.array_equal(table["arm1.state.q3"], arrays["arm1.state"][:, 2])
    assert np.array_equal(table["internal_wrenches.arm2.mz"], arrays["internal_wrenches"][:, 11])
    # log.csv holds the same columns and the same numbers
    csv = pd.read_csv(folder / "log.csv")
    assert list(csv.columns) == list(table.columns)
    assert np.array_equal(csv.to_numpy(), table.to_numpy())
    assert load_run(folder).log_table().equals(table)


def test_a_folder_without_log_csv_still_loads(written, tmp_path):
    result, _ = written
    write_results(result, tmp_path / "plain", table=False)
    loaded = load_run(tmp_path / "plain")
    assert "log.csv" not in loaded.manifest["files"]
    assert all(np.array_equal(loaded.logs[name], data) for name, data in result.logs.items())


def test_what_is_not_a_run_folder_is_refused(written, tmp_path):
    _, folder = written
    with pytest.raises(ConfigError, match=r"nowhere: no such folder"):
        load_run(tmp_path / "nowhere")
    (tmp_path / "file").write_text("x")
    with pytest.raises(ConfigError, match=r"file: not a folder"):
        load_run(tmp_path / "file")
    with pytest.raises(ConfigError, match=r"not a run folder: it has no valid manifest\.json"):
        load_run(tmp_path)
    comparison = tmp_path / "comparison"
    comparison.mkdir()
    (comparison / "comparison.json").write_text("{}")
    write_manifest(comparison, "comparison")
    with pytest.raises(ConfigError, match=r"not a run folder: its manifest\.json is of a "
                                          r"comparison \(its run folders are its subfolders"):
        load_run(comparison)


def test_a_folder_that_does_not_match_its_manifest_is_refused(written, tmp_path):
    _, folder = written
    copy = tmp_path / "copy"
    shutil.copytree(folder, copy)
    (copy / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError, match=r"copy: does not match its manifest\.json: notes\.txt "
                                          r"there but not listed"):
        load_run(copy)
    (copy / "notes.txt").unlink()
    (copy / "fig4_forces.png").unlink()
    with pytest.raises(ConfigError, match=r"does not match its manifest\.json: fig4_forces\.png "
                                          r"listed but not there"):
        load_run(copy)
    (copy / "log.npz").unlink()
    (copy / "fig4_forces.png").write_bytes(b"")
    write_manifest(copy, "run")
    with pytest.raises(ConfigError, match=r"not a run folder: its manifest\.json does not list "
                                          r"log\.npz"):
        load_run(copy)
    shutil.copy(folder / "log.npz", copy / "log.npz")
    (copy / "summary.json").write_text("{not json")
    write_manifest(copy, "run")
    with pytest.raises(ConfigError, match=r"summary\.json: not a run's summary"):
        load_run(copy)


def test_figures_are_drawn_again_in_another_format_and_the_data_kept(tmp_path, capsys):
    from drake_coop.cli import main

    out = tmp_path / "run"
    assert main(["run", "--no-progress", "--out", str(out), *quick_options()]) in (0, 3)
    log = (out / "log.npz").read_bytes()
    capsys.readouterr()
    assert main(["figures", str(out), "--figure-format", "svg"]) == 0
    printed = capsys.readouterr().out.split()
    assert sorted(Path(path).name for path in printed) == [
        "fig3_object_motion.svg", "fig4_forces.svg", "fig_lyapunov.svg"]
    assert not list(out.glob("*.png")) and (out / "log.npz").read_bytes() == log
    manifest = json.loads((out / "manifest.json").read_text())
    assert sorted(manifest["files"]) == sorted(p.name for p in out.iterdir()
                                               if p.name != "manifest.json")
    assert load_run(out).logs.keys()  # still a run folder
    assert main(["figures", str(tmp_path)]) == 2  # not a run folder
    assert "drake-coop: error: " in capsys.readouterr().err
