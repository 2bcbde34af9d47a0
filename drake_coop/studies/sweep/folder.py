"""The sweep folder ``DIR``: checked, locked, resumed or replaced, and written run by run.

:class:`SweepFolder` refuses what :mod:`drake_coop.io.folders` refuses, resumes a sweep of the
same runs, replaces another sweep or a result folder only with ``--overwrite`` (removing only the
files its manifest lists), and records each finished run: its run folder under ``runs/``, its
row in ``runs.csv`` (:mod:`drake_coop.studies.sweep.table`), the manifest listing every file.
The folder is written in place, not staged and swapped, so that an interrupted sweep resumes.
"""

import contextlib
import json
import os
from datetime import UTC, datetime
from pathlib import Path

from drake_coop.config.messages import one_line
from drake_coop.config.validation import is_finite_number
from drake_coop.errors import ConfigError, OutputError
from drake_coop.io import safety
from drake_coop.io.folders import prepare_output, refuse_unlisted, save_rescue
from drake_coop.io.manifests import MANIFEST, package_version, read_manifest, remove_listed
from drake_coop.io.safety import FolderLock, replace_text
from drake_coop.studies.sweep.spec import Run, Sweep
from drake_coop.studies.sweep.table import (
    RUNS_CSV,
    append_row,
    columns,
    read_table,
    write_header,
    write_rows,
)

RUNS_FOLDER = "runs"
SUMMARY = "summary.json"
SWEEP_FILE = "sweep.yaml"
KIND = "sweep"


class SweepFolder:
    """The sweep folder ``DIR``, checked and locked (see :mod:`drake_coop.studies.sweep`): what
    is done (``runs.csv``), what it holds (the manifest's files), and how a finished run is
    recorded."""

    def __init__(self, path: Path, given: str, lock: FolderLock):
        self.path = path
        self.given = given
        self._lock = lock
        self.files: set[str] = set()
        self.record: dict = {}
        self.created = datetime.now(UTC).isoformat(timespec="seconds")
        self.columns: list[str] = []
        self.done: dict[str, dict] = {}  #: run id -> its row in runs.csv
        #: run id -> why its recorded row is run again (its run folder missing or damaged)
        self.stale: dict[str, str] = {}
        #: run id -> the rescue folder of a run whose run folder could not be written now
        self.rescued: dict[str, Path | None] = {}
        self._start: tuple[Sweep, list[str]] | None = None  #: what begin() writes
        self._created: list[Path] = []  #: parent folders created, removed if never begun

    # --- opening

    @classmethod
    def open(cls, out_dir: Path | str, sweep: Sweep | None, overwrite: bool = False
             ) -> "SweepFolder":
        """Check ``out_dir`` (refusing what :mod:`drake_coop.io.folders` refuses), take its lock,
        and resume, replace or start the sweep there (``sweep`` None: open an existing sweep
        folder, for ``--plot``). ConfigError ``--out DIR: ...`` having changed nothing."""
        given = str(out_dir)
        option = "--out" if sweep is not None else "--plot"
        not_a_sweep = ConfigError(f"--plot {given}: not a sweep folder (it has no {MANIFEST} "
                                  f"of kind sweep); name the --out folder of drake-coop sweep")
        try:
            path = _resolve_target(out_dir, f"{option} {given}")
            state, _ = _inspect(path, f"{option} {given}")  # refused before anything is made
        except _Unreadable:
            raise
        except ConfigError:
            if sweep is None:
                raise not_a_sweep from None
            raise
        except OSError as error:  # a folder on the way that may not be entered
            raise _Unreadable(f"{option} {given}: cannot be read ({error.strerror or error}); "
                              f"name a folder you may enter") from None
        if sweep is None and state != "sweep":
            raise not_a_sweep
        created = [folder for folder in (path.parent, *path.parent.parents)
                   if not folder.exists()]
        if created:
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
            except OSError as error:
                raise ConfigError(f"{option} {given}: cannot create the folder "
                                  f"{created[-1]} ({error.strerror}); name a folder you can "
                                  f"write to") from None
        folder = cls(path, given, FolderLock.acquire(path, f"{option} {given}"))
        try:
            state, manifest = _inspect(path, f"{option} {given}")  # again, under the lock
            if sweep is None:
                folder._load(manifest)
            elif state == "sweep" and not overwrite:
                if manifest["sweep"].get("fingerprint") != sweep.fingerprint:
                    raise ConfigError(
                        f"--out {given}: holds another sweep (its runs differ from those of "
                        f"{sweep.source}; it is recorded in {given}/{SWEEP_FILE}); pass "
                        f"--overwrite to replace it, or name another folder")
                folder._load(manifest, sweep)
            elif state in ("sweep", "result") and not overwrite:
                raise ConfigError(f"--out {given}: exists (pass --overwrite to replace it)")
            else:  # written by begin(), once the cluster is there
                folder._start = (sweep, manifest["files"] if manifest else [])
                folder._created = created
        except BaseException:
            folder.close()
            raise
        return folder

    def begin(self) -> None:
        """Before the first run: write the new sweep's files (the replaced folder's listed
        files removed, ``sweep.yaml``, the header of ``runs.csv``, the manifest); of a sweep
        resumed, take the stale rows out of ``runs.csv`` and their run folders' files out of
        the folder and the manifest (the runs then run again)."""
        try:
            if self._start is None:
                self._drop_stale()
                return
            (sweep, old_files), self._start = self._start, None
            self._created = []
            remove_listed(self.path, old_files, keep_folder=True)
            self.path.mkdir(exist_ok=True)
            self.record = sweep.record()
            self.columns = columns(sweep.axes, sweep.segments)
            self.files = {SWEEP_FILE, RUNS_CSV}
            self.write_manifest()  # first: a folder with a manifest is not the user's
            safety.write_file(self.path / SWEEP_FILE, sweep.text.encode("utf-8"))
            write_header(self.path / RUNS_CSV, self.columns)
        except OSError as error:
            raise OutputError(f"--out {self.given}: cannot write the sweep folder "
                              f"({one_line(error)}); make room, or name another folder") \
                from error

    def _load(self, manifest: dict, sweep: Sweep | None = None) -> None:
        """What the folder holds; resuming ``sweep``, the table checked against its runs and
        each recorded run against its run folder (:meth:`_damage`)."""
        self.record = manifest["sweep"]
        self.created = manifest.get("created", self.created)
        self.files = {name for name in manifest["files"] if (self.path / name).is_file()}
        label = f"{'--out' if sweep is not None else '--plot'} {self.given}"
        expected = columns(sweep.axes, sweep.segments) if sweep is not None else None
        run_ids = {run.run_id for run in sweep.runs} if sweep is not None else None
        if (self.path / RUNS_CSV).is_file():
            self.columns, self.done = read_table(self.path / RUNS_CSV, label, expected,
                                                 run_ids)
        elif sweep is not None:
            raise ConfigError(f"{label}: holds this sweep but not its {RUNS_CSV}; pass "
                              f"--overwrite to start it afresh, or name another folder")
        if sweep is None:
            return
        runs = {run.run_id: run for run in sweep.runs}
        for run_id in list(self.done):
            damage = self._damage(runs[run_id])
            if damage is not None:
                self.stale[run_id] = damage
                del self.done[run_id]

    def _damage(self, run: Run) -> str | None:
        """What is wrong with a recorded run's folder, None if nothing: missing, without a
        valid manifest, a file its manifest lists missing, a ``summary.json`` that
        :func:`read_summary` refuses or a ``scenario.yaml`` other than the run's."""
        folder = self.path / RUNS_FOLDER / run.run_id
        if folder.is_symlink() or not folder.is_dir():
            return "its run folder is missing"
        manifest = read_manifest(folder)
        if manifest is None:
            return f"its run folder has no valid {MANIFEST}"
        missing = [name for name in manifest["files"] if not (folder / name).is_file()]
        if missing:
            return f"its {missing[0]} is missing"
        try:
            read_summary(folder / SUMMARY)
            scenario = (folder / "scenario.yaml").read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError, ValueError):
            return f"its {SUMMARY} or scenario.yaml is missing or damaged"
        if scenario != run.scenario_text:
            return "its scenario.yaml is not the run's"
        return None

    def _drop_stale(self) -> None:
        if not self.stale:
            return
        rows = [row for row in self.done.values()]
        write_rows(self.path / RUNS_CSV, self.columns, rows)
        for run_id in self.stale:
            prefix = f"{RUNS_FOLDER}/{run_id}/"
            listed = {name for name in self.files if name.startswith(prefix)}
            remove_listed(self.path / RUNS_FOLDER / run_id,
                          [name.removeprefix(prefix) for name in listed])
            self.files -= listed
        self.write_manifest()

    # --- writing

    def write_manifest(self) -> None:
        """``manifest.json`` (drake_coop.io.manifests' format, kind "sweep"), listing every file."""
        manifest = {"drake_coop": package_version(), "kind": KIND, "created": self.created,
                    "files": sorted(self.files), "sweep": self.record}
        replace_text(self.path / MANIFEST, json.dumps(manifest, indent=2) + "\n")

    def add_files(self, names: list[str]) -> None:
        self.files.update(names)
        self.write_manifest()

    def record_run(self, run: Run, row: dict, files: dict[str, bytes]) -> dict:
        """Record a finished run: its files listed in the manifest, its run folder written
        (drake_coop.io.folders), then its row appended to runs.csv and synced; returns the row.
        A run folder that cannot be written is saved in a rescue folder
        (:attr:`rescued`), its files taken out of the manifest, and its row is ``failed``, its
        error naming the rescue folder (a resume runs it again). OutputError, the sweep stopped,
        if the sweep folder's own files (the manifest, runs.csv) cannot be written."""
        folder = f"{RUNS_FOLDER}/{run.run_id}"
        names = [f"{folder}/{name}" for name in (*files, MANIFEST)]

        def write(staging: Path) -> None:
            for name, data in files.items():
                safety.write_file(staging / name, data)

        try:
            self.add_files(names)
        except OSError as error:
            self._stop(run, error, write)
        problem = None
        try:
            with prepare_output(self.path / folder, overwrite=True) as target:
                target.write_with(write, rescue=write)
        except OutputError as error:
            rescued = error.rescued
            cause = error.__cause__
            cause = (cause.strerror if isinstance(cause, OSError) and cause.strerror
                     else one_line(cause) if cause is not None else str(error))
            problem = (f"run folder not written ({cause}); its files are saved in {rescued}/"
                       if rescued is not None else f"run folder not written: {error}")
        except ConfigError as error:  # the run folder refused: its files saved elsewhere
            rescued, failures = save_rescue(write, "run")
            problem = (f"run folder not written ({error}); its files are saved in {rescued}/"
                       if rescued is not None else f"run folder not written ({error}), nor "
                       f"saved elsewhere ({'; '.join(failures)}): they are lost")
        if problem is not None:
            self.rescued[run.run_id] = rescued
            row = row | {"status": "failed",
                         "error": "; ".join(filter(None, [problem, row.get("error")]))}
        try:
            if problem is not None:
                self.files.difference_update(names)
                self.write_manifest()
            append_row(self.path / RUNS_CSV, self.columns, row)
        except OSError as error:
            self._stop(run, error, write if problem is None else None)
        self.done[run.run_id] = row
        return row

    def _stop(self, run: Run, error: OSError, write) -> None:
        """OutputError: the sweep folder's own files cannot be written (a full disk); the run's
        files saved in a rescue folder (``write`` None: they are already)."""
        saved = ""
        if write is not None:
            rescued, _ = save_rescue(write, "run")
            saved = (f"; its files are saved in {rescued}/" if rescued is not None
                     else "; its files could not be saved elsewhere")
        elif self.rescued.get(run.run_id) is not None:
            saved = f"; its files are saved in {self.rescued[run.run_id]}/"
        raise OutputError(
            f"--out {self.given}: could not record run {run.index} ({run.run_id}) "
            f"({one_line(error)}){saved}; the sweep stopped with {len(self.done)} runs "
            f"recorded in {RUNS_CSV}: make room, then the same command resumes it") from error

    def write_file(self, name: str, write) -> Path:
        """Write a file of the sweep folder (``write(path)`` into a temporary name, renamed into
        place), listed in the manifest first."""
        self.add_files([name])
        temporary = self.path / f".{name}.{os.getpid()}.tmp"
        try:
            write(temporary)
            os.replace(temporary, self.path / name)
        finally:
            with contextlib.suppress(FileNotFoundError):
                temporary.unlink()
        return self.path / name

    def close(self) -> None:
        """Release the lock; remove the parent folders created for a sweep never begun."""
        if self._lock is None:
            return
        lock, self._lock = self._lock, None
        lock.release()
        for created in sorted(self._created, key=lambda folder: len(folder.parts),
                              reverse=True):
            with contextlib.suppress(OSError):
                created.rmdir()

    def __enter__(self) -> "SweepFolder":
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


def read_summary(path: Path) -> dict:
    """The run's ``summary.json`` at ``path``, checked as far as a sweep reads it: a JSON
    object whose phases ``free`` and ``contact`` are each null or an object, a phase's
    commanded shares of the squeeze (``internal_force_commanded_per_arm_N``) a list of finite
    numbers with the moment's lever (``internal_moment_lever_m``) a finite number beside them.
    ValueError saying what is wrong (``json.JSONDecodeError`` for text that is not JSON);
    OSError or UnicodeDecodeError when it cannot be read."""
    summary = json.loads(path.read_text(encoding="utf-8"))
    if not isinstance(summary, dict):
        raise ValueError(f"not a JSON object but {_json_kind(summary)}")
    for phase in ("free", "contact"):
        figures = summary.get(phase)
        if figures is None:
            continue
        if not isinstance(figures, dict):
            raise ValueError(f"{phase}: {_json_kind(figures)}, not an object or null")
        if "internal_force_commanded_per_arm_N" not in figures:
            continue
        shares = figures["internal_force_commanded_per_arm_N"]
        where = f"{phase}.internal_force_commanded_per_arm_N"
        if not isinstance(shares, list):
            raise ValueError(f"{where}: {_json_kind(shares)}, not a list of finite numbers")
        for k, share in enumerate(shares):
            if not is_finite_number(share):
                raise ValueError(f"{where}[{k}]: {_json_kind(share)}, not a finite number")
        lever = figures.get("internal_moment_lever_m")
        if not is_finite_number(lever):
            raise ValueError(f"{phase}.internal_moment_lever_m: "
                             f"{'missing' if lever is None else _json_kind(lever)}, "
                             f"not a finite number")
    return summary


def _json_kind(value) -> str:
    """What a JSON value is, for a message: "a list", "a string", "null", "the number 3"..."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, (int, float)):
        return f"the number {value:g}" if isinstance(value, float) else f"the number {value}"
    return {str: "a string", list: "a list", dict: "an object"}.get(type(value), "a value")


class _Unreadable(ConfigError):
    """A folder that may not be read or entered."""


def _resolve_target(out_dir: Path | str, option: str) -> Path:
    """``out_dir`` absolute, its parent resolved; refuses the filesystem root, the working
    directory, the home directory, a folder containing either, and a path below a file."""
    absolute = Path(os.path.abspath(out_dir))
    if absolute.name == "":
        raise ConfigError(f"{option}: is the filesystem root; name a new folder")
    path = absolute.parent.resolve() / absolute.name
    protected = {Path.cwd().resolve(): "the working directory"}
    with contextlib.suppress(RuntimeError, KeyError, OSError):
        protected[Path.home().resolve()] = "the home directory"
    for folder, name in protected.items():
        if path == folder or path in folder.parents:
            what = name if path == folder else f"a folder containing {name}"
            raise ConfigError(f"{option}: is {what}; name a new folder for the sweep")
    for parent in path.parents:
        if parent.exists() and not parent.is_dir():
            raise ConfigError(f"{option}: {parent} is a file; name a folder for the sweep")
    return path


def _inspect(path: Path, option: str) -> tuple[str, dict | None]:
    """What ``path`` is: "new" (missing or empty), "sweep" (a sweep folder: its manifest) or
    "result" (a run or comparison folder of drake_coop.io.folders: its manifest); refuses anything
    else, and a drake-coop folder holding what drake-coop did not write."""

    if path.is_symlink():
        raise ConfigError(f"{option}: is a symbolic link; name the folder itself, or a new one")
    if not path.exists():
        return "new", None
    if not path.is_dir():
        raise ConfigError(f"{option}: is a file, not a folder; name a new or empty folder")
    if os.path.ismount(path):
        raise ConfigError(f"{option}: is a mount point; name a new folder inside it")
    try:
        entries = os.listdir(path)
    except OSError as error:
        raise _Unreadable(f"{option}: cannot read the folder ({error.strerror}); name a folder "
                          f"you may enter and read") from None
    if not entries:
        return "new", None
    manifest = _read_sweep_manifest(path)
    state = "sweep"
    if manifest is None:
        manifest, state = read_manifest(path), "result"
    if manifest is None:
        raise ConfigError(f"{option}: is a folder that drake-coop did not write (it has no "
                          f"{MANIFEST}); name a new or empty folder (--overwrite replaces "
                          f"only drake-coop result folders)")
    refuse_unlisted(path, manifest["files"], option, transient=True)
    return state, manifest


def _read_sweep_manifest(folder: Path) -> dict | None:
    """``folder``'s manifest if it is a valid one (:func:`~drake_coop.io.manifests.read_manifest`)
    of kind "sweep", with its sweep's axes, else None."""
    manifest = read_manifest(folder)
    if not (manifest is not None and manifest["kind"] == KIND
            and isinstance(manifest.get("sweep"), dict)
            and isinstance(manifest["sweep"].get("axes"), list)):
        return None
    return _with_run_files(folder, manifest)


def _with_run_files(folder: Path, manifest: dict) -> dict:
    """A sweep ``manifest`` whose files also hold every file that each of its run folders' own
    manifests lists: the figures ``drake-coop figures RUN_FOLDER`` drew there after the run."""
    files = set(manifest["files"])
    prefix = f"{RUNS_FOLDER}/"
    runs = {name.split("/")[1] for name in files
            if name.startswith(prefix) and name.count("/") == 2}
    for run_id in sorted(runs):
        own = read_manifest(folder / RUNS_FOLDER / run_id)
        if own is not None:
            files.update(f"{prefix}{run_id}/{name}" for name in own["files"])
    return manifest | {"files": sorted(files)}
