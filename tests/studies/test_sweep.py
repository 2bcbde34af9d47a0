"""``drake-coop sweep``: a sweep file read strictly, its runs on Dask (a local cluster, or a
scheduler and workers of their own), one row per run as it finishes, resumed where it stopped, a
dying worker costing a retry, a failing run a row, and the figures.

Real Drake runs, short ones (0.6 s simulated: the free motion is judged, the contact force still
ramping, so a run that goes well is "missed" with the contact force not reached). No test leaves a
Dask process behind (``no_stray_processes``).
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas
import psutil
import pytest

from drake_coop.cli import main
from drake_coop.config.keys import set_scenario_key
from drake_coop.config.scenario import Scenario, load_scenario, scenario_yaml
from drake_coop.errors import ConfigError
from drake_coop.studies import sweep as sweeps

SHORT = "base: paper\nset:\n  simulation.duration: 0.6\n"
#: Four short runs: two squeezes under two controllers.
FOUR_RUNS = SHORT + """axes:
- key: task.squeeze_force
  values: [8, 12]
- key: controller
  values: [HeckCascade, HybridForcePosition]
"""
#: One run goes well, one fails (100 N of sensor noise, a disturbance outside the checked loop:
#: the torque watchdog), two are refused before they run (a grasp of 1e5 N m/rad: the sampled
#: loop is unstable at 1 kHz, ρ = 1.0288 at the start).
MIXED_RUNS = SHORT + """axes:
- key: plant.grasp.rotational_stiffness
  values: [2.5e3, 1.0e5]
- key: faults.sensors.noise_force_N
  values: [0, 100]
"""
#: A run folder's files: the run's data (figures only with --figures).
RUN_FILES = {"log.npz", "manifest.json", "scenario.yaml", "summary.json"}
FIGURES = {"fig3_object_motion.png", "fig4_forces.png"}


def _running_children() -> dict[int, str]:
    """This process's living descendants (pid -> command line), less multiprocessing's resource
    tracker (a helper that lives as long as this process, started by the first spawn)."""
    found = {}
    for child in psutil.Process().children(recursive=True):
        try:
            if child.status() != psutil.STATUS_ZOMBIE:
                found[child.pid] = " ".join(child.cmdline())
        except psutil.Error:  # gone meanwhile
            continue
    return {pid: line for pid, line in found.items()
            if "multiprocessing.resource_tracker" not in line}


@pytest.fixture(autouse=True)
def no_stray_processes():
    """Every process a test started (a local cluster's workers, a scheduler) is gone after it."""
    before = set(_running_children())
    yield
    deadline = time.monotonic() + 20.0
    while stray := {pid: line for pid, line in _running_children().items() if pid not in before}:
        if time.monotonic() > deadline:
            for pid in stray:
                with _suppress_gone():
                    os.kill(pid, signal.SIGKILL)
            pytest.fail(f"processes left running: {sorted(stray.values())}")
        time.sleep(0.2)


def _write(tmp_path: Path, text: str, name: str = "sweep.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _rows(out: Path) -> pandas.DataFrame:
    return pandas.read_csv(out / "runs.csv")


def _refusal(capsys, argv: list[str]) -> str:
    assert main(argv) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1, error  # one line
    return error


# --- reading a sweep file, without running anything


def test_a_sweep_file_resolves_to_validated_runs(tmp_path):
    sweep = sweeps.read_sweep(_write(tmp_path, FOUR_RUNS))
    assert [run.values for run in sweep.runs] == [
        {"task.squeeze_force": 8, "controller": "HeckCascade"},
        {"task.squeeze_force": 8, "controller": "HybridForcePosition"},
        {"task.squeeze_force": 12, "controller": "HeckCascade"},
        {"task.squeeze_force": 12, "controller": "HybridForcePosition"}]
    scenario = load_scenario(sweep.runs[1].scenario_text)
    assert type(scenario.controller).__name__ == "HybridForcePosition"
    assert scenario.task.squeeze_force == 8.0 and scenario.simulation.duration == 0.6
    assert sweep.runs[1].run_id == sweeps.run_id(sweep.runs[1].scenario_text)
    assert len({run.run_id for run in sweep.runs}) == 4
    # zip, a list item by index, a whole list, random axes reproducible from the seed
    text = SHORT + """seed: 7
mode: zip
axes:
- key: controller.motion.kp[2]
  random: {low: 500, high: 900, count: 3}
- key: controller.motion.kv
  values: [[30, 30, 30, 30, 30, 30], [20, 20, 20, 20, 20, 20], [40, 40, 40, 40, 40, 40]]
- key: task.contact_force
  random: {choices: [3, 5], count: 3}
"""
    first, again = sweeps.load_sweep(text), sweeps.load_sweep(text)
    assert [run.run_id for run in first.runs] == [run.run_id for run in again.runs]
    assert len(first.runs) == 3
    kp = [load_scenario(run.scenario_text).controller.motion.kp for run in first.runs]
    assert all(500 <= gains[2] < 900 and gains[0] == 700.0 for gains in kp)
    assert load_scenario(first.runs[1].scenario_text).controller.motion.kv[0] == 20.0
    # a base scenario file, relative to the sweep file; the public dotted-key helper
    base = set_scenario_key(Scenario(), "simulation.duration", 0.6)
    (tmp_path / "cell").mkdir()
    (tmp_path / "cell" / "short.yaml").write_text(scenario_yaml(base))
    from_file = sweeps.read_sweep(_write(tmp_path, "base: cell/short.yaml\naxes:\n"
                                         "- {key: controller, values: [HeckCascade]}\n", "f.yaml"))
    from_set = sweeps.read_sweep(_write(
        tmp_path, SHORT + "axes:\n- {key: controller, values: [HeckCascade]}\n", "g.yaml"))
    assert from_file.runs[0].run_id == from_set.runs[0].run_id
    inline = "base:\n" + "".join(f"  {line}\n" for line in scenario_yaml(base).splitlines())
    from_inline = sweeps.load_sweep(inline + "axes:\n- {key: controller, values: [HeckCascade]}")
    assert from_inline.runs[0].run_id == from_set.runs[0].run_id
    line = inline.splitlines().index("    gravity: 9.81") + 1
    with pytest.raises(ConfigError, match=rf"^inline \(base\) line {line}: plant.gravity = fast"):
        sweeps.load_sweep(inline.replace("gravity: 9.81", "gravity: fast") + "axes:\n"
                          "- {key: controller, values: [HeckCascade]}", "inline")


@pytest.mark.parametrize("axes, expected", [
    ("- {key: plant.enviroment.stiffness, values: [1e4]}",
     "line 5: axes[0].key = plant.enviroment.stiffness: plant has no key 'enviroment'"),
    ("- {key: 'controller.motion.kp[6]', values: [1]}",
     "axes[0].key = controller.motion.kp[6]: index 6 out of range"),
    ("- {key: plant.environment.stiffness, values: [1e4, -5]}",
     "run 2 of 2 (plant.environment.stiffness = -5): plant.environment.stiffness = -5.0: must "
     "be a finite number > 0"),
    ("- {key: controller, values: [MotionControlOnly]}\n"
     "- {key: controller.environment_model.stiffness, values: [1e4]}",
     "run 1 of 1 (controller = MotionControlOnly, controller.environment_model.stiffness = "
     "10000): controller.environment_model.stiffness: controller (MotionControlOnly) has no "
     "key 'environment_model'"),
    ("- {key: controller, values: [Nope]}",
     "axes[0].values[0] = Nope: not a registered controller; one of HeckCascade"),
    ("- {key: task.squeeze_force, values: []}", "axes[0].values = []: must be a non-empty list"),
    ("- {key: task.squeeze_force, values: [1], random: {low: 1, high: 2, count: 2}}",
     "axes[0]: give either values: [...] or random: {...}"),
    ("- {key: task.squeeze_force, random: {low: 1, high: 2, count: 2}}",
     "axes[0].random: a random axis needs the sweep's seed"),
    ("- {key: task.squeeze_force, random: {choices: [1, 2]}}",
     "axes[0].random.count: missing (required)"),
    ("- {key: task..squeeze_force, values: [1]}", "axes[0].key = task..squeeze_force: not a "
     "dotted scenario key"),
    ("- {key: task.squeeze_force, vals: [1]}", "axes[0].vals: unknown key"),
])
def test_a_bad_sweep_is_refused_in_one_line_before_anything_runs(tmp_path, capsys, axes,
                                                                 expected):
    seed = "seed: 0\n" if "choices" in axes else ""  # (a missing seed is a case of its own)
    path = _write(tmp_path, SHORT + seed + "axes:\n" + axes + "\n")
    out = tmp_path / "out"
    error = _refusal(capsys, ["sweep", str(path), "--out", str(out)])
    assert f"{path}" in error and expected in error, error
    assert not out.exists()


def test_bad_top_level_keys_and_folders_are_refused(tmp_path, capsys):
    out = tmp_path / "out"
    for text, expected in [
            (FOUR_RUNS + "mode: cross\n", "mode = cross: must be one of grid, zip"),
            (FOUR_RUNS + "seeds: 1\n", "seeds: unknown key; the sweep takes"),
            ("axes:\n- {key: task.squeeze_force, values: [1]}\n", "base: missing (required)"),
            ("base: nowhere.yaml\naxes:\n- {key: task.squeeze_force, values: [1]}\n",
             "base = nowhere.yaml: "),
            (FOUR_RUNS + "base: paper\n", "base: given twice"),
            (FOUR_RUNS.replace("[8, 12]", "[!!python/none 8]"), "the tag")]:
        error = _refusal(capsys, ["sweep", str(_write(tmp_path, text)), "--out", str(out)])
        assert expected in error, error
    assert not out.exists()
    path = _write(tmp_path, FOUR_RUNS)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    assert "did not write" in _refusal(capsys, ["sweep", str(path), "--out", str(mine)])
    assert "--workers = 0: must be >= 1" in _refusal(
        capsys, ["sweep", str(path), "--out", str(out), "--workers", "0"])
    assert "not a sweep folder" in _refusal(capsys, ["sweep", "--plot", str(mine)])
    assert (mine / "notes.txt").read_text() == "keep me" and not out.exists()


def test_a_summary_becomes_a_row():
    summary = {"status": "missed", "commands_met": False, "missed": ["a", "b"], "error": None,
               "free": {"object_position_error_m": 1e-5, "internal_force_error_N": [1.0, 3.0],
                        "verdicts": {"met": True}},
               "contact": None, "closed_loop_spectral_radius": 0.99}
    row = sweeps.summary_row(summary)
    assert row["missed"] == "a; b" and row["error"] == ""
    assert row["free.internal_force_error_N"] == 3.0 and row["internal_force_error_N"] == 3.0
    assert row["free.met"] is True and row["contact.met"] is None
    assert row["closed_loop_spectral_radius"] == 0.99
    refused = sweeps.summary_row({"status": "refused", "error": (
        "the sampled closed loop of HeckCascade is unstable at the initial hold: one-tick "
        "spectral radius 1.0433, must be < 1; cause: ...")})
    assert refused["closed_loop_spectral_radius"] == 1.0433
    assert set(sweeps.COLUMNS) <= set(row) | {"run_wall_s", "seed", "worker_deaths"}


# --- running


def test_a_sweep_on_a_local_cluster_with_a_dying_worker_then_resumed_and_plotted(tmp_path,
                                                                                 capsys):
    """Four runs on two worker processes; one run's worker dies (os._exit) the first time: that
    run is retried, the sweep completes. The same command again runs nothing; --plot draws."""
    path = _write(tmp_path, FOUR_RUNS)
    sweep = sweeps.read_sweep(path)
    out = tmp_path / "out"
    marker = tmp_path / "died"
    dying = sweep.runs[2].run_id
    outcome = sweeps.run_sweep(sweep, out, workers=2, progress=False, _die={dying: str(marker)})
    assert marker.is_file()  # the worker did die
    assert len(outcome.rows) == 4 and outcome.where.startswith("a local cluster of 2")
    rows = _rows(out)
    assert sorted(rows["run_id"]) == sorted(run.run_id for run in sweep.runs)
    assert list(rows.columns[:4]) == ["run", "run_id", "task.squeeze_force", "controller"]
    assert list(rows["run"]) == list(range(4))  # in run order, the retried one too
    assert set(rows["status"]) == {"missed"}  # the contact force still ramps at 0.6 s
    assert rows["free.met"].all() and not rows["commands_met"].any()
    # the contact force not reached, and (the paper's touchdown at 0.5 s still settling over
    # 0.55–0.6 s) some of the contact phase's motion and moment figures
    assert rows["missed"].str.endswith("contact.contact_force (not reached: still ramping in the "
                                       "judged window)").all()
    assert rows.set_index("run_id")["worker_deaths"].to_dict() == {
        run.run_id: int(run.run_id == dying) for run in sweep.runs}
    assert (rows["closed_loop_spectral_radius"] < 1).all()
    assert (rows["run_wall_s"] > rows["wall_time_s"]).all() and (rows["seed"].isna()).all()
    for run in sweep.runs:
        folder = out / "runs" / run.run_id
        assert {entry.name for entry in folder.iterdir()} == RUN_FILES
        assert json.loads((folder / "manifest.json").read_text())["kind"] == "run"
        assert (folder / "scenario.yaml").read_text() == run.scenario_text
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["kind"] == "sweep" and manifest["sweep"]["runs"] == 4
    assert set(manifest["files"]) == {"sweep.yaml", "runs.csv"} | {
        f"runs/{run.run_id}/{name}" for run in sweep.runs for name in RUN_FILES}
    assert (out / "sweep.yaml").read_text() == FOUR_RUNS
    assert not [entry for entry in tmp_path.iterdir() if entry.name.startswith(".")]

    before = {run.run_id: (out / "runs" / run.run_id / "manifest.json").stat().st_mtime_ns
              for run in sweep.runs}
    assert main(["sweep", str(path), "--out", str(out), "--no-progress"]) == 0
    assert "4 already recorded (resumed), 0 ran now" in capsys.readouterr().out
    assert len(_rows(out)) == 4
    assert before == {run.run_id: (out / "runs" / run.run_id / "manifest.json").stat()
                      .st_mtime_ns for run in sweep.runs}
    # a run's figures drawn on request from its logs; the sweep still resumes with nothing to run
    assert main(["figures", str(out / "runs" / dying)]) == 0
    assert [Path(name).name for name in capsys.readouterr().out.split()] == sorted(FIGURES)
    assert {entry.name for entry in (out / "runs" / dying).iterdir()} == RUN_FILES | FIGURES
    assert main(["sweep", str(path), "--out", str(out), "--no-progress", "--no-figures"]) == 0
    assert "4 already recorded (resumed), 0 ran now" in capsys.readouterr().out
    assert "--figures with --no-figures" in _refusal(
        capsys, ["sweep", str(path), "--out", str(out), "--figures", "--no-figures"])
    # another sweep into the same folder is refused; a run folder is not a sweep to plot
    other = _write(tmp_path, FOUR_RUNS.replace("[8, 12]", "[8, 14]"), "other.yaml")
    assert "holds another sweep" in _refusal(capsys, ["sweep", str(other), "--out", str(out)])
    assert "not a sweep folder" in _refusal(
        capsys, ["sweep", "--plot", str(out / "runs" / dying)])

    assert main(["sweep", "--plot", str(out)]) == 0
    drawn = capsys.readouterr().out.split()
    assert [Path(name).name for name in drawn] == [
        f"sweep_{metric}.png" for metric in sweeps.DEFAULT_PLOT_METRICS]
    for name in drawn:
        assert Path(name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    manifest = json.loads((out / "manifest.json").read_text())
    assert {Path(name).name for name in drawn} <= set(manifest["files"])
    assert main(["sweep", "--plot", str(out), "--metrics", "contact.contact_force_N",
                 "--figure-format", "pdf"]) == 0
    [pdf] = capsys.readouterr().out.split()
    assert Path(pdf).name == "sweep_contact.contact_force_N.pdf"
    assert Path(pdf).read_bytes().startswith(b"%PDF-")
    assert Path(pdf).name in json.loads((out / "manifest.json").read_text())["files"]


@pytest.fixture
def separate_cluster(tmp_path):
    """A Dask scheduler and a worker process of two single-threaded workers, each started as a
    process of its own (the ``dask`` command); its scheduler file; both ended at teardown."""
    dask = Path(sys.executable).with_name("dask")
    scheduler_file = tmp_path / "scheduler.json"
    log = (tmp_path / "cluster.log").open("w")
    started = []
    try:
        started.append(subprocess.Popen(
            [dask, "scheduler", "--scheduler-file", scheduler_file, "--host", "127.0.0.1",
             "--port", "0", "--no-dashboard"], stdout=log, stderr=log, start_new_session=True))
        deadline = time.monotonic() + 60.0
        while not scheduler_file.is_file() or not scheduler_file.read_text().strip():
            assert started[0].poll() is None, (tmp_path / "cluster.log").read_text()
            assert time.monotonic() < deadline, "the scheduler did not start"
            time.sleep(0.1)
        started.append(subprocess.Popen(
            [dask, "worker", "--scheduler-file", scheduler_file, "--nworkers", "2",
             "--nthreads", "1", "--no-dashboard"], stdout=log, stderr=log,
            start_new_session=True))
        yield scheduler_file
    finally:
        for process in reversed(started):
            with _suppress_gone():
                os.killpg(process.pid, signal.SIGTERM)
        for process in reversed(started):
            try:
                process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                with _suppress_gone():
                    os.killpg(process.pid, signal.SIGKILL)
                process.wait()
            with _suppress_gone():  # what the worker command spawned, if it outlived it
                os.killpg(process.pid, signal.SIGKILL)
        log.close()


def _suppress_gone():
    import contextlib

    return contextlib.suppress(ProcessLookupError, PermissionError)


def test_a_sweep_on_a_scheduler_and_workers_of_their_own(tmp_path, separate_cluster, capsys,
                                                         monkeypatch):
    path = _write(tmp_path, FOUR_RUNS)
    address = json.loads(separate_cluster.read_text())["address"]
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--scheduler", address,
                 "--no-progress", "--figures"]) == 0
    printed = capsys.readouterr().out
    assert f"4 ran on the cluster at {address}" in printed
    rows = _rows(out)
    assert sorted(rows["run_id"]) == sorted(run.run_id for run in sweeps.read_sweep(path).runs)
    assert set(rows["status"]) == {"missed"} and (rows["worker_deaths"] == 0).all()
    for run_id in rows["run_id"]:  # --figures: drawn in the workers
        assert {entry.name for entry in (out / "runs" / run_id).iterdir()} == RUN_FILES | FIGURES
    assert "--workers: sets the size of the local cluster" in _refusal(
        capsys, ["sweep", str(path), "--out", str(tmp_path / "o2"), "--scheduler", address,
                 "--workers", "2"])
    monkeypatch.setattr(sweeps, "CONNECT_TIMEOUT", 2.0)
    assert "cannot connect" in _refusal(
        capsys, ["sweep", str(path), "--out", str(tmp_path / "o3"), "--scheduler",
                 "tcp://127.0.0.1:9"])
    assert not (tmp_path / "o3").exists()


def test_an_interrupted_sweep_resumes_and_failures_are_rows(tmp_path, capsys):
    """Stopped after two rows (and a third cut short in the middle of its line, as by a kill),
    the same command completes the other two and repeats none; a failing run and the refused
    ones are rows with their diagnosis; the heat map marks them."""
    path = _write(tmp_path, MIXED_RUNS)
    sweep = sweeps.read_sweep(path)
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        sweeps.run_sweep(sweep, out, workers=2, progress=False, figures=False, _stop_after=2)
    first = _rows(out)
    assert len(first) == 2
    with open(out / "runs.csv", "a") as runs:
        runs.write("7,0123456789abcdef,2.5e3,10,met")  # a row cut short
    folders = {run_id: (out / "runs" / run_id / "manifest.json").stat().st_mtime_ns
               for run_id in first["run_id"]}
    assert main(["sweep", str(path), "--out", str(out), "--workers", "2", "--no-progress",
                 "--no-figures", "--plot", "--metrics", "free.object_position_error_m"]) == 0
    printed = capsys.readouterr().out
    assert "2 already recorded (resumed), 2 ran now" in printed
    assert printed.rstrip().endswith(str(out / "sweep_free.object_position_error_m.png"))  # --plot
    assert (out / "sweep_free.object_position_error_m.png").is_file()
    rows = _rows(out).set_index("run")
    assert sorted(rows.index) == [0, 1, 2, 3] and rows["run_id"].is_unique
    assert folders == {run_id: (out / "runs" / run_id / "manifest.json").stat().st_mtime_ns
                       for run_id in first["run_id"]}
    assert rows.loc[0, "status"] == "missed"
    assert rows.loc[1, "status"] == "failed" and "TorqueLimitError" in rows.loc[1, "error"]
    assert 0 < rows.loc[1, "simulated_time_s"] < 0.6  # stopped early, what it logged kept
    assert (out / "runs" / rows.loc[1, "run_id"] / "log.npz").is_file()
    for run in (2, 3):
        assert rows.loc[run, "status"] == "refused"
        assert "the sampled closed loop of HeckCascade is unstable at" in rows.loc[run, "error"]
        radii = rows.loc[run, ["closed_loop_spectral_radius", "closed_loop_spectral_radius_path",
                               "closed_loop_spectral_radius_end_of_motion"]]
        assert radii.max() > 1  # the radius the refusal names
        refused = out / "runs" / rows.loc[run, "run_id"]
        assert json.loads((refused / "summary.json").read_text())["status"] == "refused"
        assert (refused / "scenario.yaml").is_file()
    assert main(["sweep", "--plot", str(out), "--layout", "heatmap", "--metrics",
                 "free.object_position_error_m,closed_loop_spectral_radius"]) == 0
    assert (out / "sweep_free.object_position_error_m.png").is_file()
    assert (out / "sweep_closed_loop_spectral_radius.png").is_file()
    assert "heatmap: needs" not in capsys.readouterr().err


def test_the_shipped_sweeps_are_valid():
    folder = Path(__file__).resolve().parents[2] / "sweeps"
    shipped = sorted(folder.glob("*.yaml"))
    assert {path.name for path in shipped} >= {"stiffness_mismatch.yaml", "controller_rate.yaml",
                                              "ball_mass_error.yaml"}
    for path in shipped:
        sweep = sweeps.read_sweep(path)
        assert sweep.runs and path.read_text().startswith("#")  # each says what it shows
        assert "TODO" not in path.read_text()


def test_a_key_set_on_a_scenario_is_validated():
    assert set_scenario_key(Scenario(), "controller.motion.kp[2]", 500).controller \
        .motion.kp[2] == 500.0
    assert type(set_scenario_key(Scenario(), "controller", "ObjectImpedance")
                .controller).__name__ == "ObjectImpedance"
    with pytest.raises(ConfigError, match="task has no key 'nope'"):
        set_scenario_key(Scenario(), "task.nope", 1)
    with pytest.raises(ConfigError, match="must be"):
        set_scenario_key(Scenario(), "task.squeeze_force", "much")


def test_a_sweep_takes_the_named_bases_and_partial_base_files(tmp_path):
    axes = "axes:\n  - key: task.contact_force\n    values: [3.0, 4.0]\n"
    sweep = sweeps.load_sweep("base: three_arm\n" + axes)
    assert len(sweep.base.plant.arms) == 3 and len(sweep.runs) == 2
    (tmp_path / "press.yaml").write_text("base: paper\nplant: {ball: {mass: 0.3}}\n")
    (tmp_path / "sweep.yaml").write_text("base: press.yaml\n" + axes)
    sweep = sweeps.read_sweep(tmp_path / "sweep.yaml")
    assert sweep.base.plant.ball.mass == 0.3
    assert scenario_yaml(sweep.base) == scenario_yaml(set_scenario_key(Scenario(),
                                                                       "plant.ball.mass", 0.3))


def test_an_inline_base_takes_its_own_base_file_relative_to_the_sweep_file(tmp_path,
                                                                           monkeypatch):
    (tmp_path / "cell").mkdir()
    (tmp_path / "cell" / "press.yaml").write_text("base: paper\nplant: {ball: {mass: 0.3}}\n")
    (tmp_path / "cell" / "sweep.yaml").write_text(
        "base:\n  base: press.yaml\n  task: {contact_force: 4.0}\n"
        "axes:\n- {key: controller, values: [HeckCascade]}\n")
    monkeypatch.chdir(tmp_path)  # not the sweep file's folder
    sweep = sweeps.read_sweep(Path("cell/sweep.yaml"))
    assert sweep.base.plant.ball.mass == 0.3 and sweep.base.task.contact_force == 4.0
    (tmp_path / "cell" / "press.yaml").unlink()
    with pytest.raises(ConfigError, match="press.yaml"):
        sweeps.read_sweep(Path("cell/sweep.yaml"))
