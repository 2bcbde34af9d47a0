"""Result folders never lose anybody's data: not the user's files (only a drake-coop result folder
is replaced, and only the files it wrote), not a run's results (checked before the run, rescued
when the disk fills, the old folder back when a swap fails), not a second run's (a lock); and a
killed run leaves nothing behind for good.

No simulation here: a small hand-made RunResult, and figures replaced by a few bytes of PNG.
"""

import contextlib
import errno
import fcntl
import importlib.metadata
import json
import os
import signal
import subprocess
import sys
import tempfile
import textwrap
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest

from drake_coop.config.scenario import Scenario
from drake_coop.errors import ConfigError, OutputError
from drake_coop.io import figures
from drake_coop.io.folders import prepare_output, write_results
from drake_coop.io.safety import cleanup_on_signals
from drake_coop.results import RunResult
from drake_coop.studies import compare

PNG = b"\x89PNG\r\n\x1a\n"
RUN_FILES = ["fig3_object_motion.png", "fig4_forces.png", "log.csv", "log.npz", "scenario.yaml",
             "summary.json"]


def _result(mark: str = "new", replay: str | None = None) -> RunResult:
    return RunResult(scenario=Scenario(), status="met", error=None, simulated_time=0.002,
                     wall_time=0.01, logs={"time": np.array([0.0, 0.001, 0.002]),
                                           "arm1.measured_wrench": np.zeros((3, 6))},
                     summary={"controller": "HeckCascade", "mark": mark}, replay_html=replay)


@pytest.fixture(autouse=True)
def small_figures(monkeypatch):
    def save_figures(result, folder, figure_format="png"):
        paths = [Path(folder) / f"{stem}.{figure_format}"
                 for stem in ("fig3_object_motion", "fig4_forces")]
        for path in paths:
            path.write_bytes(PNG)
        return paths

    monkeypatch.setattr(figures, "save_figures", save_figures)


@pytest.fixture(autouse=True)
def rescue_root(tmp_path, monkeypatch):
    """Rescue folders go into the test's own temporary folder."""
    root = tmp_path / "tmp"
    root.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(root))
    return root


def _mark(folder: Path) -> str:
    return json.loads((folder / "summary.json").read_text())["mark"]


def _hidden(folder: Path) -> list[str]:
    """What drake-coop may leave beside a target: staging and aside folders, lock files."""
    return sorted(path.name for path in folder.iterdir() if path.name.startswith("."))


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {path.relative_to(folder).as_posix(): path.read_bytes() if path.is_file() else b"/"
            for path in sorted(folder.rglob("*"))}


@contextlib.contextmanager
def _refused(given, match: str):
    """A ConfigError of one line, ``--out GIVEN: ...``, matching ``match``."""
    with pytest.raises(ConfigError, match=match) as caught:
        yield caught
    message = str(caught.value)
    assert message.startswith(f"--out {given}: ") and "\n" not in message, message


def test_the_working_directory_and_its_parents_are_refused(tmp_path, monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    (work / "thesis.tex").write_text("three years")
    monkeypatch.chdir(work)
    for given in (".", "", "..", str(work)):
        for overwrite in (False, True):
            with _refused(given, "current working directory"):
                prepare_output(given, overwrite=overwrite)
    assert (work / "thesis.tex").read_text() == "three years"
    assert _hidden(work) == _hidden(tmp_path) == []


def test_the_home_directory_and_the_root_are_refused(tmp_path, monkeypatch):
    home = tmp_path / "home"
    home.mkdir()
    monkeypatch.setenv("HOME", str(home))
    with _refused(home, "is your home directory"):
        prepare_output(home, overwrite=True)
    with _refused("/", "filesystem root"):
        prepare_output("/", overwrite=True)
    assert list(home.iterdir()) == []


@pytest.mark.parametrize("overwrite", [False, True])
def test_a_folder_drake_coop_did_not_write_is_refused_and_left_untouched(tmp_path, overwrite):
    thesis = tmp_path / "my_thesis"
    (thesis / "chapters").mkdir(parents=True)
    (thesis / "chapters" / "one.tex").write_text("intro")
    before = _snapshot(thesis)
    with _refused(thesis, "did not write .*no manifest.json"):
        prepare_output(thesis, overwrite=overwrite)
    assert _snapshot(thesis) == before and _hidden(tmp_path) == []


def test_a_result_folder_from_before_manifests_is_named_as_such(tmp_path):
    old = tmp_path / "paper"
    old.mkdir()
    for name in RUN_FILES:
        (old / name).write_text("")
    with _refused(old, "older than manifests; delete it yourself"):
        prepare_output(old, overwrite=True)
    assert sorted(os.listdir(old)) == RUN_FILES


def test_a_file_a_symlink_and_a_path_below_a_file_are_refused(tmp_path):
    file = tmp_path / "results"
    file.write_text("a file")
    with _refused(file, "is a file, not a folder"):
        prepare_output(file, overwrite=True)
    with _refused(file / "run", f"{file} is a file, not a folder"):
        prepare_output(file / "run", overwrite=True)
    result = write_results(_result("linked"), tmp_path / "real")
    link = tmp_path / "link"
    link.symlink_to(result)
    for overwrite in (False, True):
        with _refused(link, "is a symbolic link"):
            prepare_output(link, overwrite=overwrite)
    assert file.read_text() == "a file" and link.is_symlink() and _mark(result) == "linked"
    assert _hidden(tmp_path) == []


@contextlib.contextmanager
def _read_only(folder: Path, monkeypatch):
    """``folder`` cannot be written into: by its mode, or (for root, whom modes do not stop) by
    making every creation in it fail as a read-only filesystem would."""
    if os.geteuid() != 0:
        folder.chmod(0o555)
        try:
            yield
        finally:
            folder.chmod(0o755)
        return
    real_open, real_mkdir = os.open, os.mkdir

    def inside(path) -> bool:
        path = Path(os.path.abspath(path))
        return path != folder and path.is_relative_to(folder)

    def refuse(path):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(path))

    def open_(path, flags, *args, **kwargs):
        if flags & os.O_CREAT and inside(path):
            refuse(path)
        return real_open(path, flags, *args, **kwargs)

    def mkdir(path, *args, **kwargs):
        if inside(path):
            refuse(path)
        return real_mkdir(path, *args, **kwargs)

    with monkeypatch.context() as patch:
        patch.setattr(os, "open", open_)
        patch.setattr(os, "mkdir", mkdir)
        yield


def test_a_read_only_parent_is_refused_before_anything(tmp_path, monkeypatch):
    locked = tmp_path / "locked"
    locked.mkdir()
    with _read_only(locked, monkeypatch):
        with _refused(locked / "out", f"cannot write in {locked} "):
            prepare_output(locked / "out")
        with _refused(locked / "new" / "out", f"cannot create the folder {locked / 'new'} "):
            prepare_output(locked / "new" / "out")
    assert list(locked.iterdir()) == []


def test_the_parent_folders_are_created_and_removed_again_if_nothing_was_written(tmp_path):
    target = tmp_path / "a" / "b" / "out"
    with prepare_output(target) as prepared:
        assert prepared.staging.is_dir() and prepared.staging.parent.parent == target.parent
    assert list(tmp_path.iterdir()) == [tmp_path / "tmp"]
    write_results(_result(), target)
    assert sorted(os.listdir(target)) == sorted([*RUN_FILES, "manifest.json"])


def test_an_empty_folder_is_written_into(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    write_results(_result("first"), out)
    assert _mark(out) == "first" and _hidden(tmp_path) == []


def test_a_result_folder_is_replaced_with_overwrite_only(tmp_path):
    out = tmp_path / "out"
    write_results(_result("old", replay="<html>old</html>"), out)
    with _refused(out, r"exists \(pass --overwrite to replace it\)"):
        write_results(_result("new"), out)
    assert _mark(out) == "old"
    write_results(_result("new"), out, overwrite=True)
    assert _mark(out) == "new" and not (out / "replay.html").exists()  # none of the old is left
    assert _hidden(tmp_path) == []


def test_a_result_folder_with_a_file_the_user_added_is_refused_and_left_untouched(tmp_path):
    out = tmp_path / "out"
    write_results(_result("old"), out)
    (out / "notes.txt").write_text("what I saw")
    (out / "drafts").mkdir()
    before = _snapshot(out)
    with _refused(out, r"did not write \(drafts/, notes.txt\)"):
        write_results(_result("new"), out, overwrite=True)
    assert _snapshot(out) == before and _hidden(tmp_path) == []


def test_a_target_written_meanwhile_is_checked_again_before_the_swap(tmp_path):
    """A file the user adds while the run simulates: the results are rescued, the file kept."""
    out = tmp_path / "out"
    write_results(_result("old"), out)
    with prepare_output(out, overwrite=True) as target:
        (out / "notes.txt").write_text("written during the run")
        with pytest.raises(OutputError, match="notes.txt") as caught:
            target.write(_result("new"))
    assert (out / "notes.txt").exists() and _mark(out) == "old"
    assert "saved in" in str(caught.value)


def test_a_second_run_on_the_same_target_is_refused_while_the_first_holds_it(tmp_path):
    out = tmp_path / "out"
    first = prepare_output(out)
    with _refused(out, rf"another drake-coop run \(pid {os.getpid()}\) is writing it"):
        prepare_output(out)
    with prepare_output(tmp_path / "other"):  # another target in the same folder is free
        pass
    first.write(_result("first"))
    first.close()  # a second close does nothing
    assert _hidden(tmp_path) == []
    write_results(_result("second"), out, overwrite=True)
    assert _mark(out) == "second"


def test_a_lock_file_replaced_while_it_was_being_locked_is_not_trusted(tmp_path, monkeypatch):
    """Its holder removed it on release, and a third run made and locked a new one: locking the
    removed file proves nothing, the new one is held."""
    lock = tmp_path / ".out.drake-coop.lock"
    lock.write_text("1\n")
    real_flock, third = fcntl.flock, []

    def flock(descriptor, operation):
        if not third:
            lock.unlink()
            third.append(os.open(lock, os.O_RDWR | os.O_CREAT))
            os.write(third[0], b"4242\n")
            real_flock(third[0], fcntl.LOCK_EX)
        real_flock(descriptor, operation)

    monkeypatch.setattr(fcntl, "flock", flock)
    try:
        with _refused(tmp_path / "out", r"another drake-coop run \(pid 4242\)"):
            prepare_output(tmp_path / "out")
    finally:
        os.close(third[0])


def test_a_failed_swap_puts_the_old_results_back(tmp_path, monkeypatch):
    out = tmp_path / "out"
    write_results(_result("old"), out)
    real_replace = os.replace
    renames = []

    def replace(source, destination):
        renames.append((Path(source).name, Path(destination)))
        if len(renames) == 2:  # the new folder into place
            raise OSError(errno.EIO, os.strerror(errno.EIO), str(destination))
        real_replace(source, destination)

    monkeypatch.setattr(os, "replace", replace)
    with pytest.raises(OutputError, match="Input/output error") as caught:
        write_results(_result("new"), out, overwrite=True)
    assert [destination for _, destination in renames] == [
        renames[0][1], out, out]  # aside, in (failed), and back
    assert renames[0][1].name == "out" and renames[0][1].parent.name.startswith(".out.old-")
    assert _mark(out) == "old" and _hidden(tmp_path) == []
    rescued = Path(str(caught.value).split("saved in ")[1].split("/ and")[0])
    assert _mark(rescued) == "new"


def _full_disk(monkeypatch, folder: Path):
    """Writing a log under ``folder`` fails as on a full disk."""
    real_savez = np.savez_compressed

    def savez(file, *args, **kwargs):
        if Path(file).is_relative_to(folder):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(file))
        return real_savez(file, *args, **kwargs)

    monkeypatch.setattr(np, "savez_compressed", savez)


def test_a_full_disk_rescues_the_results_and_leaves_the_target_as_it_was(tmp_path, monkeypatch,
                                                                          rescue_root):
    disk = tmp_path / "disk"
    out = disk / "out"
    write_results(_result("old"), out)
    before = _snapshot(out)
    _full_disk(monkeypatch, disk)
    with pytest.raises(OutputError) as caught:
        write_results(_result("new", replay="<html/>"), out, overwrite=True)
    message = str(caught.value)
    [rescued] = rescue_root.iterdir()
    assert rescued.name.startswith("drake-coop-rescue-") and rescued.name.endswith(
        f"-{os.getpid()}")
    assert message.startswith(f"--out {out}: could not write the results (OSError: [Errno 28] "
                              f"No space left on device") and f"saved in {rescued}/" in message
    assert "\n" not in message
    assert {"log.npz", "summary.json", "scenario.yaml", "replay.html", "manifest.json"} <= set(
        os.listdir(rescued))
    assert _mark(rescued) == "new"
    with np.load(rescued / "log.npz") as log:
        assert log["time"][-1] == 0.002 and "arm1.measured_wrench" in log.files
    assert _snapshot(out) == before and _hidden(disk) == []


def test_the_rescue_falls_back_to_the_home_folder(tmp_path, monkeypatch, rescue_root):
    home = tmp_path / "home"
    home.mkdir()
    monkeypatch.setenv("HOME", str(home))
    _full_disk(monkeypatch, tmp_path / "disk")
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "disk" / "tmp"))
    with pytest.raises(OutputError, match=f"saved in {home}/drake-coop-rescue-"):
        write_results(_result(), tmp_path / "disk" / "out")
    [rescued] = home.iterdir()
    assert _mark(rescued) == "new" and not (tmp_path / "disk" / "out").exists()


def test_the_manifest_lists_every_file_written(tmp_path):
    out = write_results(_result(replay="<html/>"), tmp_path / "out")
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["drake_coop"] == importlib.metadata.version("drake_coop")
    assert manifest["kind"] == "run"
    assert manifest["files"] == sorted([*RUN_FILES, "replay.html"])
    created = datetime.fromisoformat(manifest["created"])
    assert created.utcoffset().total_seconds() == 0
    assert abs((datetime.now(UTC) - created).total_seconds()) < 60


def _fake_runs(monkeypatch, calls: list):
    """compare's runs and figure without simulating: each run folder written by write_results."""
    def run_all(texts, staging, workers, figure_format="png", progress=None):
        calls.append(sorted(os.listdir(staging.parent.parent)))  # what is beside the target
        for name in texts:
            write_results(_result(name), staging / name)
        return {name: {"controller": name, "status": "met"} for name in texts}

    class Figure:
        def savefig(self, path, **options):
            Path(path).write_bytes(PNG)

    monkeypatch.setattr(compare, "_run_all", run_all)
    monkeypatch.setattr(compare, "comparison", lambda scenario, runs: Figure())


def test_a_comparison_is_prepared_before_its_runs_and_gets_a_manifest(tmp_path, monkeypatch):
    calls = []
    _fake_runs(monkeypatch, calls)
    out = tmp_path / "compare"
    compare.compare_controllers(Scenario(), out, ["HeckCascade", "GravityCompensationHold"])
    [beside] = calls  # the lock and the staging folder existed before the runs started
    assert ".compare.drake-coop.lock" in beside
    assert any(name.startswith(".compare.staging-") for name in beside)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["kind"] == "comparison"
    assert manifest["files"] == sorted(
        ["comparison.json", "comparison.png"]
        + [f"{name}/{file}" for name in ("GravityCompensationHold", "HeckCascade")
           for file in [*RUN_FILES, "manifest.json"]])
    run = json.loads((out / "HeckCascade" / "manifest.json").read_text())
    assert run["kind"] == "run" and run["files"] == RUN_FILES
    assert _hidden(tmp_path) == []
    # a comparison is a result folder: replaced with --overwrite, refused without
    with _refused(out, "exists"):
        compare.compare_controllers(Scenario(), out, ["HeckCascade"])
    compare.compare_controllers(Scenario(), out, ["HeckCascade"], overwrite=True)
    assert sorted(os.listdir(out)) == ["HeckCascade", "comparison.json", "comparison.png",
                                       "manifest.json"]
    assert len(calls) == 2


def test_a_comparison_refused_or_not_written_loses_nothing(tmp_path, monkeypatch, rescue_root):
    calls = []
    _fake_runs(monkeypatch, calls)
    monkeypatch.chdir(tmp_path)
    with _refused(".", "current working directory"):
        compare.compare_controllers(Scenario(), Path("."), ["HeckCascade"], overwrite=True)
    assert calls == []  # refused before any run

    def full(scenario, runs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(compare, "comparison", full)
    with pytest.raises(OutputError, match="No space left on device.*saved in"):
        compare.compare_controllers(Scenario(), tmp_path / "compare", ["HeckCascade"])
    [rescued] = rescue_root.iterdir()
    assert _mark(rescued / "HeckCascade") == "HeckCascade"
    assert json.loads((rescued / "comparison.json").read_text())["HeckCascade"]["status"] == "met"
    assert json.loads((rescued / "manifest.json").read_text())["kind"] == "comparison"
    assert not (tmp_path / "compare").exists() and _hidden(tmp_path) == []


_HOLD = textwrap.dedent("""
    import contextlib, signal, sys, time
    from drake_coop.io.folders import prepare_output
    from drake_coop.io.safety import cleanup_on_signals
    # As a terminal hands them down, whatever the test runner's own dispositions (a runner under
    # nohup ignores SIGHUP, and its children would inherit that).
    for signum in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(signum, signal.SIG_DFL)
    with {cleanup}, prepare_output(sys.argv[1]) as target:
        print(target.staging, flush=True)
        time.sleep(60)
""")


def _hold(target: Path, cleanup: bool) -> tuple[subprocess.Popen, Path]:
    """A process that prepares ``target`` and waits; returns it and its staging folder."""
    code = _HOLD.format(cleanup="cleanup_on_signals()" if cleanup else "contextlib.nullcontext()")
    process = subprocess.Popen([sys.executable, "-c", code, str(target)], stdout=subprocess.PIPE,
                               text=True)
    staging = Path(process.stdout.readline().strip())
    assert staging.is_dir(), staging
    return process, staging


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP])
def test_a_terminated_run_leaves_nothing_behind(tmp_path, signum):
    process, staging = _hold(tmp_path / "out", cleanup=True)
    with _refused(tmp_path / "out", rf"another drake-coop run \(pid {process.pid}\)"):
        prepare_output(tmp_path / "out")
    process.send_signal(signum)
    assert process.wait(timeout=30) == 128 + signum
    assert not staging.parent.exists() and os.listdir(tmp_path) == ["tmp"]


def test_what_a_killed_run_left_is_swept_once_its_pid_is_dead(tmp_path):
    process, staging = _hold(tmp_path / "out", cleanup=False)
    process.kill()
    process.wait(timeout=30)
    assert staging.parent.is_dir() and ".out.drake-coop.lock" in os.listdir(tmp_path)
    with prepare_output(tmp_path / "other"):
        assert not staging.parent.exists()  # the dead run's staging folder and lock file
        assert ".out.drake-coop.lock" not in os.listdir(tmp_path)
    assert _hidden(tmp_path) == []


def test_only_marked_folders_of_dead_pids_are_swept(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    dead_pid = int(dead.stdout)
    unmarked = tmp_path / f".out.staging-{dead_pid}-abcdefgh"
    (unmarked / "out").mkdir(parents=True)
    (unmarked / "out" / "data.csv").write_text("mine")
    lookalike = tmp_path / f".out.staging-{dead_pid}-abcdefgh.bak"
    lookalike.mkdir()
    with prepare_output(tmp_path / "live") as live:  # a live pid's (this test's) staging
        with prepare_output(tmp_path / "other"):
            assert live.staging.is_dir()
    assert (unmarked / "out" / "data.csv").read_text() == "mine" and lookalike.is_dir()


def test_a_run_killed_between_the_two_renames_gets_its_old_folder_back(tmp_path):
    out = tmp_path / "out"
    write_results(_result("old"), out)
    code = textwrap.dedent("""
        import os, sys
        from drake_coop.io.folders import prepare_output
        real_replace, renames = os.replace, []
        def replace(source, destination):
            renames.append(source)
            if len(renames) == 2:
                os._exit(9)  # killed with the old folder aside and the new one not yet in
            real_replace(source, destination)
        os.replace = replace
        with prepare_output(sys.argv[1], overwrite=True) as target:
            target.write_with(lambda folder: (folder / "summary.json").write_text("{}"),
                              rescue=lambda folder: None)
    """)
    assert subprocess.run([sys.executable, "-c", code, str(out)]).returncode == 9
    assert not out.exists() and any(name.startswith(".out.old-") for name in _hidden(tmp_path))
    with _refused(out, "exists"):  # the sweep put the old folder back, which is not replaced
        prepare_output(out)
    assert _mark(out) == "old" and _hidden(tmp_path) == []


def test_cleanup_on_signals_raises_system_exit_and_restores_the_handlers():
    previous_term = signal.getsignal(signal.SIGTERM)
    previous_hup = signal.signal(signal.SIGHUP, signal.SIG_IGN)  # as under nohup
    try:
        with pytest.raises(SystemExit) as caught, cleanup_on_signals():
            assert signal.getsignal(signal.SIGHUP) == signal.SIG_IGN  # stays ignored
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(1000):  # the handler runs between bytecodes
                pass
        assert caught.value.code == 128 + signal.SIGTERM
        assert signal.getsignal(signal.SIGTERM) == previous_term
        assert signal.getsignal(signal.SIGHUP) == signal.SIG_IGN
    finally:
        signal.signal(signal.SIGHUP, previous_hup)


def test_a_signal_during_the_swap_waits_until_the_new_folder_is_in(tmp_path, monkeypatch):
    out = tmp_path / "out"
    write_results(_result("old"), out)
    real_replace = os.replace

    def replace(source, destination):
        if Path(destination) != out:  # the first rename: the old folder aside
            os.kill(os.getpid(), signal.SIGTERM)
        real_replace(source, destination)

    monkeypatch.setattr(os, "replace", replace)
    with pytest.raises(SystemExit), cleanup_on_signals():
        write_results(_result("new"), out, overwrite=True)
    assert _mark(out) == "new" and _hidden(tmp_path) == []


def test_a_symlink_loop_and_a_name_too_long_are_one_line_refusals(tmp_path):
    (tmp_path / "a").symlink_to(tmp_path / "b")
    (tmp_path / "b").symlink_to(tmp_path / "a")
    for out, message in ((tmp_path / "a" / "x", r"Symlink loop from .*; name a path without a "
                                                  r"symlink loop$"),
                         (tmp_path / "a", r"Symlink loop from "),
                         (tmp_path / ("n" * 300), r"--out .{99}…: File name too long$")):
        with pytest.raises(ConfigError, match=message):
            prepare_output(out)
    assert sorted(os.listdir(tmp_path)) == ["a", "b", "tmp"]  # (tmp: this module's TMPDIR)
