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

from drake_coop.errors import ConfigError, OutputError
from drake_coop.io.folders import prepare_output, refuse_unlisted
from drake_coop.io.manifests import MANIFEST, package_version, read_manifest, remove_listed
from drake_coop.io.safety import FolderLock, replace_text
from drake_coop.studies.sweep.spec import Run, Sweep
from drake_coop.studies.sweep.table import (
    RUNS_CSV,
    append_row,
    columns,
    read_table,
    write_header,
)

RUNS_FOLDER = "runs"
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
        path = _resolve_target(out_dir, f"{option} {given}")
        not_a_sweep = ConfigError(f"--plot {given}: not a sweep folder (it has no {MANIFEST} "
                                  f"of kind sweep); name the --out folder of drake-coop sweep")
        try:
            state, _ = _inspect(path, f"{option} {given}")  # refused before anything is made
        except ConfigError:
            if sweep is None:
                raise not_a_sweep from None
            raise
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
                folder._load(manifest)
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
        """Write the new sweep's files (of a sweep not resumed): the replaced folder's listed
        files removed, ``sweep.yaml``, the header of ``runs.csv``, the manifest."""
        if self._start is None:
            return
        (sweep, old_files), self._start = self._start, None
        self._created = []
        remove_listed(self.path, old_files, keep_folder=True)
        self.path.mkdir(exist_ok=True)
        self.record = sweep.record()
        self.columns = columns(sweep.axes)
        self.files = {SWEEP_FILE, RUNS_CSV}
        self.write_manifest()  # first: a folder with a manifest is never taken for the user's
        (self.path / SWEEP_FILE).write_text(sweep.text)
        write_header(self.path / RUNS_CSV, self.columns)

    def _load(self, manifest: dict) -> None:
        self.record = manifest["sweep"]
        self.created = manifest.get("created", self.created)
        self.files = {name for name in manifest["files"] if (self.path / name).is_file()}
        if (self.path / RUNS_CSV).is_file():
            self.columns, self.done = read_table(self.path / RUNS_CSV)

    # --- writing

    def write_manifest(self) -> None:
        """``manifest.json`` (drake_coop.io.manifests' format, kind "sweep"), listing every file."""
        manifest = {"drake_coop": package_version(), "kind": KIND, "created": self.created,
                    "files": sorted(self.files), "sweep": self.record}
        replace_text(self.path / MANIFEST, json.dumps(manifest, indent=2) + "\n")

    def add_files(self, names: list[str]) -> None:
        self.files.update(names)
        self.write_manifest()

    def record_run(self, run: Run, row: dict, files: dict[str, bytes]) -> str | None:
        """Record a finished run: its files listed in the manifest, its run folder written
        (drake_coop.io.folders), then its row appended to runs.csv and synced. Returns what went
        wrong writing the run folder (then also in the row's error), else None."""

        folder = f"{RUNS_FOLDER}/{run.run_id}"
        self.add_files([f"{folder}/{name}" for name in (*files, MANIFEST)])
        problem = None

        def write(staging: Path) -> None:
            for name, data in files.items():
                (staging / name).write_bytes(data)

        try:
            with prepare_output(self.path / folder, overwrite=True) as target:
                target.write_with(write, rescue=write)
        except (ConfigError, OutputError) as error:
            problem = f"run folder not written: {error}"
            row = row | {"error": "; ".join(filter(None, [row.get("error"), problem]))}
        append_row(self.path / RUNS_CSV, self.columns, row)
        self.done[run.run_id] = row
        return problem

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
        raise ConfigError(f"{option}: cannot read the folder ({error.strerror})") from None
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
    return manifest
