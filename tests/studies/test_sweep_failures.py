"""``drake-coop sweep`` when something goes wrong: a full disk (run folders saved elsewhere, the
sweep failed, a resume running them again), a damaged run folder or table, a scheduler address
that is not Dask, too many workers, a sweep file of nested aliases, a plot that cannot be drawn.

The disk is made full by an injected OS fault (``ENOSPC`` from :func:`drake_coop.io.safety.
write_file`, the write of a run folder's files); the runs are real Drake runs, short ones.
"""

import errno
import json
import os
import socket
import threading
from pathlib import Path

import pandas
import pytest
from test_sweep import SHORT, _refusal, _rows, _write, no_stray_processes  # noqa: F401

from drake_coop.cli import main
from drake_coop.errors import ConfigError
from drake_coop.io import safety
from drake_coop.io.manifests import read_manifest
from drake_coop.studies import sweep as sweeps
from drake_coop.studies.sweep.runner import scheduler_address

#: Two short runs of one controller.
TWO_RUNS = SHORT + """axes:
- key: task.squeeze_force
  values: [8, 12]
"""
#: A run folder's files (a sweep draws no figures without --figures), less its manifest.
RUN_DATA = {"log.npz", "scenario.yaml", "summary.json"}


@pytest.fixture
def rescue_root(tmp_path, monkeypatch):
    """Rescue folders go into the test's own temporary folder."""
    import tempfile

    root = tmp_path / "tmp"
    root.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(root))
    return root


def _full_disk_after(monkeypatch, folder: Path, writes: int) -> None:
    """Writing a file below ``folder`` fails as on a full disk once ``writes`` have been made."""
    real = safety.write_file
    made = []

    def write_file(path, data, sync=False):
        if Path(path).is_relative_to(folder):
            if len(made) >= writes:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
            made.append(path)
        return real(path, data, sync)

    monkeypatch.setattr(safety, "write_file", write_file)


def _listed_files_exist(out: Path) -> None:
    manifest = json.loads((out / "manifest.json").read_text())
    missing = [name for name in manifest["files"] if not (out / name).is_file()]
    assert not missing, missing


def test_a_full_disk_fails_the_sweep_and_a_resume_restores_what_is_missing(
        tmp_path, capsys, monkeypatch, rescue_root):
    """Two runs, the disk full after the first run folder: the second run folder saved in a
    rescue folder, a failed row naming it, exit 1, a manifest of what is there. A resume runs
    it again (then a run whose folder lost a file), never a row twice."""
    path = _write(tmp_path, TWO_RUNS)
    sweep = sweeps.read_sweep(path)
    out = tmp_path / "out"
    _full_disk_after(monkeypatch, out / "runs", writes=len(RUN_DATA))
    argv = ["sweep", str(path), "--out", str(out), "--workers", "2", "--no-progress",
            "--no-figures"]
    assert main(argv) == 1
    printed = capsys.readouterr().out
    assert "(0 met, 1 missed, 1 failed, 0 refused)" in printed
    assert "1 run folder could not be written" in printed
    rows = _rows(out).set_index("run_id")
    failed = rows.index[rows["status"] == "failed"]
    assert len(failed) == 1 and (rows["status"] != "failed").sum() == 1
    rescued = sorted(rescue_root.glob("drake-coop-rescue-*"))
    assert len(rescued) == 1
    for run_id in failed:
        error = rows.loc[run_id, "error"]
        assert error.startswith("run folder not written (No space left on device); its "
                                "files are saved in ")
        folder = Path(error.split("saved in ")[1].split("/;")[0].rstrip("/"))
        assert folder in rescued and f"({run_id})" in printed and str(folder) in printed
        assert {entry.name for entry in folder.iterdir()} == RUN_DATA | {"manifest.json"}
        assert read_manifest(folder)["kind"] == "run"
        assert not (out / "runs" / run_id).exists()
    _listed_files_exist(out)

    monkeypatch.undo()  # the disk has room again
    kept = rows.index[rows["status"] != "failed"][0]
    with sweeps.dask_client(workers=2) as (client, _):
        outcome = sweeps.run_sweep(sweep, out, progress=False, figures=False, client=client)
        assert sorted(outcome.stale) == sorted(failed) and len(outcome.rows) == 1
        assert "1 recorded run ran again, its run folder missing or damaged" in \
            sweeps.describe(outcome)
        assert not outcome.rescued and outcome.skipped == 1
        rows = _rows(out)
        assert sorted(rows["run_id"]) == sorted(run.run_id for run in sweep.runs)
        assert set(rows["status"]) == {"missed"}
        _listed_files_exist(out)
        before = {run.run_id: (out / "runs" / run.run_id / "manifest.json").stat().st_mtime_ns
                  for run in sweep.runs}

        (out / "runs" / kept / "log.npz").unlink()  # damaged: the run is run again, alone
        outcome = sweeps.run_sweep(sweep, out, progress=False, figures=False, client=client)
        assert outcome.stale == {kept: "its log.npz is missing"} and len(outcome.rows) == 1
    rows = _rows(out)
    assert len(rows) == 2 and rows["run_id"].is_unique and set(rows["status"]) == {"missed"}
    assert {run_id: (out / "runs" / run_id / "manifest.json").stat().st_mtime_ns
            for run_id in before if run_id != kept} == \
        {run_id: when for run_id, when in before.items() if run_id != kept}
    assert {entry.name for entry in (out / "runs" / kept).iterdir()} == \
        RUN_DATA | {"manifest.json"}
    _listed_files_exist(out)

    # a text column is not a metric to plot; a damaged table is refused naming its line
    assert "--metrics status: status is not a column of numbers of runs.csv; one of " \
        "commands_met, " in _refusal(capsys, ["sweep", "--plot", str(out), "--metrics",
                                              "status"])
    table = (out / "runs.csv").read_text()
    lines = table.splitlines(keepends=True)
    (out / "runs.csv").write_text(lines[0] + lines[1] + "1,2,3\n" + "".join(lines[2:]))
    error = _refusal(capsys, argv)
    assert "runs.csv line 3: 3 cells, the header has" in error
    (out / "runs.csv").write_text(table + lines[1])  # a row twice
    assert "runs.csv line 4: run_id = " in _refusal(capsys, argv)
    assert pandas.read_csv(out / "runs.csv").shape[0] == 3  # untouched


def _server(banner: bytes | None):
    """A TCP server on 127.0.0.1 that accepts and sends ``banner`` (None: says nothing), until
    closed; (port, close)."""
    listener = socket.create_server(("127.0.0.1", 0))
    listener.settimeout(0.2)
    stop = threading.Event()
    held = []

    def serve():
        while not stop.is_set():
            try:
                connection, _ = listener.accept()
            except TimeoutError:
                continue
            held.append(connection)
            if banner is not None:
                connection.sendall(banner)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()

    def close():
        stop.set()
        thread.join()
        for connection in held:
            connection.close()
        listener.close()

    return listener.getsockname()[1], close


@pytest.mark.parametrize("banner", [None, b"SSH-2.0-OpenSSH_9.6\r\n", b"\x05" * 8])
def test_a_scheduler_that_is_not_dask_is_refused_in_one_line(tmp_path, capsys, banner):
    path = _write(tmp_path, TWO_RUNS)
    port, close = _server(banner)
    try:
        error = _refusal(capsys, ["sweep", str(path), "--out", str(tmp_path / "out"),
                                  "--scheduler", f"tcp://127.0.0.1:{port}",
                                  "--connect-timeout", "1", "--no-progress"])
    finally:
        close()
    assert error.startswith(f"drake-coop: error: --scheduler tcp://127.0.0.1:{port}: ")
    assert ("no Dask scheduler answered within 1 s" if banner is None
            else "not a Dask scheduler") in error
    assert not (tmp_path / "out").exists()
    with pytest.raises(ConfigError, match="^--scheduler 127.0.0.1:1: cannot connect"):
        scheduler_address("127.0.0.1:1", 1.0)  # HOST:PORT: a TCP address, as Dask takes it


def test_a_bad_scheduler_file_and_too_many_workers_are_refused(tmp_path, capsys):
    path = _write(tmp_path, TWO_RUNS)
    out = str(tmp_path / "out")
    for name, text in [("cut.json", '{"type": "Scheduler", "address": "tcp://127.0'),
                       ("list.json", '["tcp://127.0.0.1:8786"]'),
                       ("none.json", '{"address": 8786}')]:
        scheduler = _write(tmp_path, text, name)
        error = _refusal(capsys, ["sweep", str(path), "--out", out, "--scheduler",
                                  str(scheduler)])
        assert f"--scheduler {scheduler}: not a Dask scheduler file" in error
    error = _refusal(capsys, ["sweep", str(path), "--out", out, "--scheduler",
                              str(tmp_path / "nowhere.json")])
    assert "no such scheduler file, nor an address" in error
    error = _refusal(capsys, ["sweep", str(path), "--out", out, "--workers", "10000"])
    assert (f"--workers = 10000: at most {4 * os.cpu_count()} on this machine (4 per core, "
            f"{os.cpu_count()} cores)") in error
    assert "--connect-timeout = 0: must be" in _refusal(
        capsys, ["sweep", str(path), "--out", out, "--connect-timeout", "0"])
    assert not Path(out).exists()


def test_nested_aliases_in_a_sweep_file_are_refused_at_once(tmp_path, capsys):
    """The "billion laughs": 12 levels of lists of 10 aliases (10^12 values once expanded)."""
    lines = ["base: paper", "_l0: &l0 [8, 8, 8, 8, 8, 8, 8, 8, 8, 8]"]
    lines += [f"_l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 10)}]" for i in range(1, 12)]
    text = "\n".join(lines + ["axes:", "- key: task.squeeze_force", "  values: *l11", ""])
    assert len(text) < 1000
    error = _refusal(capsys, ["sweep", str(_write(tmp_path, text)), "--out",
                              str(tmp_path / "out")])
    assert "axes[0].values" in error and "once its aliases are expanded" in error


@pytest.mark.parametrize("written, detail", [
    ("010", "a leading 0"), ("0_10", "a leading 0"), ("1:30", "sexagesimal"),
    ("1:30.5", "sexagesimal"), ("yes", "true or false"), ("Off", "true or false")])
def test_numbers_yaml_1_1_and_1_2_read_differently_are_refused(tmp_path, capsys, written,
                                                               detail):
    text = SHORT + f"axes:\n- key: task.squeeze_force\n  values: [8, {written}]\n"
    error = _refusal(capsys, ["sweep", str(_write(tmp_path, text)), "--out",
                              str(tmp_path / "out")])
    assert f"line 6: axes[0].values[1] = {written}: " in error and detail in error
    quoted = SHORT + "axes:\n- key: task.squeeze_force\n  values: [8, 1e1, 0x10, 0.5]\n"
    assert [run.values["task.squeeze_force"] for run in
            sweeps.load_sweep(quoted).runs] == [8, 10.0, 16, 0.5]


def test_a_plot_of_a_folder_that_may_not_be_entered_is_refused(tmp_path, capsys, monkeypatch):
    """chmod 000; as root (who may enter any folder), the same refusal by the OS injected."""
    locked = tmp_path / "locked"
    (locked / "inner").mkdir(parents=True)
    if os.geteuid() == 0:
        for name in ("stat", "listdir", "scandir"):
            real = getattr(os, name)

            def refuse(path=".", *args, real=real, **kwargs):
                if Path(os.fsdecode(path)).is_relative_to(locked):
                    raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(path))
                return real(path, *args, **kwargs)

            monkeypatch.setattr(os, name, refuse)
    locked.chmod(0)
    try:
        for target in (locked, locked / "inner"):
            error = _refusal(capsys, ["sweep", "--plot", str(target)])
            assert f"--plot {target}: cannot " in error and "Permission denied" in error
    finally:
        monkeypatch.undo()
        locked.chmod(0o700)


def test_a_sweep_folder_that_cannot_be_written_stops_the_sweep(tmp_path, monkeypatch,
                                                               rescue_root):
    """The folder's own manifest unwritable (a full disk) once the sweep has begun: recording a
    run raises OutputError naming the run and its rescue folder, and nothing is listed that is
    not there. (The folder's bookkeeping alone: the run's files are given.)"""
    from drake_coop.errors import OutputError
    from drake_coop.studies.sweep.folder import SweepFolder

    sweep = sweeps.read_sweep(_write(tmp_path, TWO_RUNS))
    out = tmp_path / "out"
    files = {"summary.json": b'{"status": "missed"}\n',
             "scenario.yaml": sweep.runs[0].scenario_text.encode()}
    with SweepFolder.open(out, sweep) as folder:
        folder.begin()
        _full_disk_after(monkeypatch, out, writes=0)
        with pytest.raises(OutputError) as caught:
            folder.record_run(sweep.runs[0], {"run": 0, "run_id": sweep.runs[0].run_id,
                                              "status": "missed"}, files)
    message = str(caught.value)
    [rescued] = rescue_root.glob("drake-coop-rescue-*")
    assert message.startswith(f"--out {out}: could not record run 0 ({sweep.runs[0].run_id}) "
                              f"(OSError: [Errno 28]")
    assert f"its files are saved in {rescued}/; the sweep stopped with 0 runs" in message
    assert {entry.name for entry in rescued.iterdir()} == set(files) | {"manifest.json"}
    monkeypatch.undo()
    _listed_files_exist(out)
    assert _rows(out).empty


def test_options_are_refused_before_the_sweep_file_is_read_or_anything_runs(tmp_path, capsys):
    """Every option is checked first, the sweep file next, then what --plot is to draw of it:
    a refusal comes before any run, and leaves nothing behind."""
    missing = str(tmp_path / "nowhere.yaml")
    out = tmp_path / "out"
    for options, expected in [
            (["--workers", "0"], "--workers = 0: must be >= 1"),
            (["--connect-timeout", "nan"], "--connect-timeout = nan: must be a number of "
                                           "seconds > 0"),
            (["--workers", "1", "--scheduler", "tcp://127.0.0.1:9"],
             "--workers: sets the size of the local cluster"),
            (["--metrics", "contact.contact_force_N"], "--metrics: chooses what --plot draws; "
                                                       "give --plot with it"),
            (["--layout", "lines"], "--layout: chooses what --plot draws; give --plot with it")]:
        error = _refusal(capsys, ["sweep", missing, "--out", str(out), *options])
        assert error.startswith(f"drake-coop: error: {expected}"), error
    path = _write(tmp_path, TWO_RUNS)
    for options, expected in [
            (["--metrics", "contact.contact_force"], "--metrics contact.contact_force: "
             "contact.contact_force is not a column of runs.csv; one of commands_met, "),
            (["--metrics", "error,run_wall_s"], "--metrics error,run_wall_s: error is not a "
             "column of numbers of runs.csv; one of commands_met, "),
            (["--metrics", "a\nb"], "--metrics a\\nb: a\\nb is not a column of runs.csv"),
            (["--layout", "heatmap"], "--layout heatmap: needs a sweep of two axes or more")]:
        error = _refusal(capsys, ["sweep", str(path), "--out", str(out), "--plot", *options])
        assert error.startswith(f"drake-coop: error: {expected}"), error
    assert sorted(entry.name for entry in tmp_path.iterdir()) == ["sweep.yaml"]
