"""Result folders (``--out DIR``), written so that nobody's data is lost: neither the user's
files nor a run's results.

A result folder holds the files drake_coop wrote and, written last, ``manifest.json``
(:mod:`drake_coop.io.manifests`: the package version, the UTC time, every other file). A run folder
holds ``log.npz``, ``log.csv`` (the same logs as a table, :mod:`drake_coop.diagrams.logs`),
``summary.json``, ``scenario.yaml``, ``fig3_object_motion.png``, ``fig4_forces.png`` (and
``fig_lyapunov.png`` with the Lyapunov monitor; ``.pdf`` or ``.svg`` files instead in those
formats) and ``replay.html`` when the run was recorded (:func:`drake_coop.io.runs.load_run`
reads one back); a comparison folder is :mod:`drake_coop.studies.compare`'s, with a run folder
(and its own manifest) per controller.

:func:`prepare_output` is called before anything is simulated, and refuses with a one-line
:class:`~drake_coop.errors.ConfigError` ``--out PATH: ...`` (what is wrong, what to do) every
target but these three:

* a path that does not exist (its missing parent folders are created);
* an empty folder;
* with ``overwrite``, a result folder: a folder with a valid manifest and nothing in it that the
  manifest does not list (a file the user added is named in the refusal, and kept).

So a folder drake_coop did not write, a regular file, a symbolic link, a mount point, a path below
a file, the working directory or a folder that contains it, the home directory and the
filesystem root are never replaced. :func:`prepare_output` also takes the target's lock, sweeps
what dead runs left beside it, and creates the staging folder with a write probe, so that a
read-only or forbidden parent folder, or a second run writing the same target, is refused before
the simulation, not after it.

:meth:`OutputTarget.write` (:meth:`~OutputTarget.write_with` for other files) writes into the
staging folder, syncs it to disk, checks the target again and swaps: the old folder is renamed
aside, the new one renamed in, then of the old folder the files its manifest lists are removed.
So the target's path never holds a partial folder: the old complete one, then the new complete
one, and neither only in the instant between the two renames, while SIGINT, SIGTERM and SIGHUP are
held. A failed second rename puts the old folder back (a process killed in that instant gets it
put back by the next :func:`prepare_output`). If writing fails (a full disk, a figure that
raises), the target is left as it was, the results (``log.npz``, ``summary.json``,
``scenario.yaml``, ``replay.html``; for a comparison, its run folders and ``comparison.json``) are
saved into a rescue folder ``<tempdir>/drake-coop-rescue-<time>-<pid>/`` (else in the home
folder), and :class:`~drake_coop.errors.OutputError` names it and the error.

What a run keeps beside the target (its lock, the staging folder, the old folder during the swap)
and how what a killed run left is swept: :mod:`drake_coop.io.safety`.
"""

import contextlib
import errno
import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable
from pathlib import Path, PurePosixPath

import numpy as np

from drake_coop.config.messages import cut, one_line
from drake_coop.config.scenario import scenario_yaml
from drake_coop.diagrams.logs import log_csv
from drake_coop.errors import ConfigError, OutputError
from drake_coop.io.manifests import KINDS, MANIFEST, read_manifest, remove_listed, write_manifest
from drake_coop.io.safety import (
    LOCK,
    REPLACING,
    TEMPORARY,
    FolderLock,
    fsync_folder,
    make_temporary,
    remove_temporary,
    signals_held,
    sweep,
    sync_tree,
)
from drake_coop.results import RunResult

#: A run folder's logs: every signal by its log name (``arm1.state``), and the same as a table.
LOG_FILE, TABLE_FILE = "log.npz", "log.csv"


def write_results(result: RunResult, out_dir: Path | str, figure_format: str = "png",
                  overwrite: bool = False, table: bool = True) -> Path:
    """Write the run's folder at ``out_dir`` (see the module docstring; ``log.csv`` with
    ``table``), its figures in ``figure_format``; returns its path."""
    with prepare_output(out_dir, overwrite) as target:
        return target.write(result, figure_format, table)


def prepare_output(out_dir: Path | str, overwrite: bool = False,
                   kind: str = "run") -> "OutputTarget":
    """Check ``out_dir``, take its lock and create its staging folder, before the run.

    Raises :class:`~drake_coop.errors.ConfigError` naming what is wrong (the module docstring
    lists what is refused), having changed nothing. Use the returned target as a context
    manager, or :meth:`OutputTarget.close` it.
    """
    if kind not in KINDS:
        raise ValueError(f"kind = {kind!r}: must be one of {', '.join(KINDS)}")
    given = str(out_dir)
    try:
        path = _resolve(out_dir, given)
        _inspect(path, given, overwrite)  # refuses before anything is created
    except RuntimeError as error:  # pathlib's "Symlink loop from ..."
        raise ConfigError(f"--out {cut(one_line(given), 100)}: {one_line(str(error))}; name a path "
                          f"without a symlink loop") from None
    except OSError as error:  # a name too long, a folder that may not be entered, ...
        raise ConfigError(f"--out {cut(one_line(given), 100)}: {error.strerror or error}") from None
    created = _make_parents(path.parent, given)
    lock = None
    try:
        lock = FolderLock.acquire(path, f"--out {given}")
        sweep(path.parent, own=path.name)
        _inspect(path, given, overwrite)  # again: another run may have written it meanwhile
        wrapper = make_temporary(path, "staging", given)
        return OutputTarget(path, given, kind, overwrite, lock, wrapper, created)
    except BaseException:
        if lock is not None:
            lock.release()
        _remove_created(created)
        raise


class OutputTarget:
    """A checked, locked result folder to be (see the module docstring).

    :attr:`staging` is the folder to write into; :meth:`write` (a run's files) or
    :meth:`write_with` (any files) fills it and swaps it into place at :attr:`path`.
    """

    def __init__(self, path: Path, given: str, kind: str, overwrite: bool, lock: "FolderLock",
                 wrapper: Path, created: list[Path]):
        self.path = path            #: the target, its parent folder resolved
        self.kind = kind            #: "run" or "comparison", for the manifest
        self._given = given         #: the path as the user gave it, for messages
        self._overwrite = overwrite
        self._lock = lock
        self._wrapper: Path | None = wrapper
        self._created = created     #: parent folders this target created
        self._written = False
        self._closed = False

    @property
    def staging(self) -> Path:
        """The folder that becomes :attr:`path`: write the results into it."""
        if self._wrapper is None:
            raise RuntimeError(f"{self.path}: this output target is closed")
        return self._wrapper / self.path.name

    def write(self, result: RunResult, figure_format: str = "png", table: bool = True) -> Path:
        """Write ``result``'s run folder: ``log.npz``, ``log.csv`` (with ``table``),
        ``summary.json``, ``scenario.yaml``, the figures in ``figure_format`` (png, pdf or svg;
        :func:`drake_coop.io.figures.save_figures`) and ``replay.html`` when recorded, then the
        manifest, and swap it into place. Closes the target; returns :attr:`path`."""
        def write_run(folder: Path) -> None:
            # matplotlib only when drawing: it is most of the import time of the commands that
            # write no figure (check, config, a sweep's workers without --figures).
            from drake_coop.io import figures

            write_run_data(result, folder, table)
            figures.save_figures(result, folder, figure_format)

        return self.write_with(write_run, rescue=lambda folder: write_run_data(result, folder))

    def write_with(self, writer: Callable[[Path], None],
                   rescue: Callable[[Path], None]) -> Path:
        """``writer(staging)`` writes the files; then the manifest, a last check of the target,
        and the swap. If any of it fails, ``rescue(folder)`` saves what must not be lost into a
        rescue folder, and :class:`~drake_coop.errors.OutputError` names it (the target is left
        as it was). Closes the target; returns :attr:`path`."""
        if self._closed or self._written:
            raise RuntimeError(f"{self.path}: this output target is closed")
        try:
            writer(self.staging)
            self._commit()
        except Exception as error:
            if self._written:
                raise
            cause = one_line(error)
            folder, failures = save_rescue(rescue, self.kind)
            if folder is None:
                raise OutputError(
                    f"--out {self._given}: could not write the results ({cause}), nor save them "
                    f"elsewhere ({'; '.join(failures)}): they are lost") from error
            failed = OutputError(
                f"--out {self._given}: could not write the results ({cause}); they are saved in "
                f"{folder}/ and {self._given} is as it was")
            failed.rescued = folder
            raise failed from error
        finally:
            self.close()
        return self.path

    def close(self) -> None:
        """Remove the staging folder (unless it was swapped in) and release the lock; a second
        call does nothing."""
        if self._closed:
            return
        self._closed = True
        try:
            if self._wrapper is not None:
                shutil.rmtree(self._wrapper, ignore_errors=True)
                self._wrapper = None
        finally:
            self._lock.release()
            if not self._written:
                _remove_created(self._created)

    def __enter__(self) -> "OutputTarget":
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def _commit(self) -> None:
        """The manifest, the files synced to disk, a last check of the target, the swap."""
        staging = self.staging
        sweep(staging)  # what a killed worker of a comparison left in it
        write_manifest(staging, self.kind)
        sync_tree(staging)
        old_files = _inspect(self.path, self._given, self._overwrite)
        if old_files is None:
            with signals_held():
                os.replace(staging, self.path)
                self._written = True
        else:
            aside = make_temporary(self.path, "old", self._given)
            # Signals wait until the old folder aside is removed too: a handler raising in the
            # middle of that removal would leave it behind.
            with signals_held():
                try:
                    os.replace(self.path, aside / self.path.name)
                    try:
                        os.replace(staging, self.path)
                    except BaseException:
                        os.replace(aside / self.path.name, self.path)  # the old results back
                        raise
                    self._written = True
                finally:  # (the new folder in place, nothing here may fail the write)
                    if self._written:
                        remove_listed(aside / self.path.name, old_files)
                    remove_temporary(aside)
        fsync_folder(self.path.parent)
        remove_temporary(self._wrapper)
        self._wrapper = None


def write_run_data(result: RunResult, folder: Path, table: bool = False,
                   scenario_text: str | None = None) -> None:
    """The files of a run folder that the figures are made from: ``log.npz``, ``summary.json``,
    ``scenario.yaml`` (``scenario_text``, the run's scenario as
    :func:`~drake_coop.config.scenario.scenario_yaml` wrote it, if given), and ``replay.html``
    when the run was recorded; with ``table``, also ``log.csv``, the logs as
    :meth:`~drake_coop.results.RunResult.log_table` lays them out."""
    np.savez_compressed(folder / LOG_FILE, **result.logs)
    if table:
        arms = [arm.name for arm in result.scenario.plant.arms]
        (folder / TABLE_FILE).write_text(log_csv(result.logs, arms))
    (folder / "summary.json").write_text(json.dumps(result.summary, indent=2) + "\n")
    (folder / "scenario.yaml").write_text(
        scenario_yaml(result.scenario) if scenario_text is None else scenario_text)
    if result.replay_html is not None:
        (folder / "replay.html").write_text(result.replay_html)


def _resolve(out_dir: Path | str, given: str) -> Path:
    """``out_dir`` absolute, its parent folder resolved (the last name is kept, so that a
    symbolic link is seen as one); refuses the root, the working directory, the home directory,
    a folder containing either, and a path below a file."""
    absolute = Path(os.path.abspath(out_dir))
    if absolute.name == "":
        raise ConfigError(f"--out {given}: is the filesystem root; name a new folder for the "
                          f"results, e.g. --out results")
    for folder in absolute.parents:
        if folder.exists():
            if not folder.is_dir():
                raise ConfigError(f"--out {given}: {folder} is a file, not a folder; name a "
                                  f"path below a folder")
            break
    path = absolute.parent.resolve() / absolute.name
    real = path.resolve()
    with contextlib.suppress(OSError):
        cwd = Path.cwd()
        if real == cwd or real in cwd.parents:
            what = "is" if real == cwd else "contains"
            raise ConfigError(f"--out {given}: {what} the current working directory ({cwd}); "
                              f"name a new folder for the results, e.g. --out results")
    with contextlib.suppress(RuntimeError, KeyError, OSError):
        home = Path.home().resolve()
        if real == home or real in home.parents:
            what = "is" if real == home else "contains"
            raise ConfigError(f"--out {given}: {what} your home directory ({home}); name a new "
                              f"folder for the results, e.g. --out {home / 'drake-coop-results'}")
    return path


def _inspect(path: Path, given: str, overwrite: bool) -> list[str] | None:
    """What is at ``path``: None (nothing), or the files of a folder that may be replaced
    (``[]`` for an empty folder, else its manifest's list); ConfigError for anything else."""
    if path.is_symlink():
        raise ConfigError(f"--out {given}: is a symbolic link (to {os.readlink(path)}); name the "
                          f"folder itself, or a new one")
    if not path.exists():
        return None
    if not path.is_dir():
        raise ConfigError(f"--out {given}: is a file, not a folder; name a new or empty folder "
                          f"for the results")
    if os.path.ismount(path):
        raise ConfigError(f"--out {given}: is a mount point; name a new folder inside it")
    try:
        entries = sorted(os.listdir(path))
    except OSError as error:
        raise ConfigError(f"--out {given}: cannot read the folder ({error.strerror}); name a "
                          f"folder you can read and write") from error
    if not entries:
        return []
    manifest = read_manifest(path)
    if manifest is None:
        legacy = {"summary.json", "scenario.yaml"} <= set(entries)
        why = ("looks like a result folder of a drake_coop older than manifests; delete it "
               "yourself, or name another folder" if legacy else
               "name a new or empty folder (--overwrite replaces only drake-coop result "
               "folders)")
        raise ConfigError(f"--out {given}: is a folder that drake-coop did not write (it has "
                          f"no {MANIFEST}); {why}")
    refuse_unlisted(path, manifest["files"], f"--out {given}")
    if not overwrite:
        raise ConfigError(f"--out {given}: exists (pass --overwrite to replace it)")
    return manifest["files"]


def refuse_unlisted(folder: Path, files: list[str], label: str, transient: bool = False) -> None:
    """ConfigError, starting with ``label``, naming (the first five of) what ``folder`` holds
    beyond the listed files (:func:`unlisted`)."""
    extra = unlisted(folder, files, transient)
    if extra:
        shown = ", ".join(extra[:5]) + (f" and {len(extra) - 5} more" if len(extra) > 5 else "")
        raise ConfigError(f"{label}: is a drake-coop result folder but holds what drake-coop did "
                          f"not write ({shown}); move that out, or name another folder")


def unlisted(folder: Path, files: list[str], transient: bool = False) -> list[str]:
    """The entries of ``folder`` that neither are listed files (or the manifest) nor lead to
    one, as relative paths (a folder with a trailing ``/``); symbolic links are not followed.
    With ``transient``, less the names drake_coop leaves while it writes (a lock, a staging or
    aside folder, a file being replaced; a killed writer's included)."""
    listed = set(files) | {MANIFEST}
    folders = {parent.as_posix() for name in files for parent in PurePosixPath(name).parents}
    extra = []

    def walk(directory: Path, prefix: str) -> None:
        for entry in sorted(os.scandir(directory), key=lambda entry: entry.name):
            relative = prefix + entry.name
            is_folder = entry.is_dir(follow_symlinks=False)
            if transient and any(pattern.match(entry.name)
                                 for pattern in (TEMPORARY, LOCK, REPLACING)):
                continue
            if is_folder and relative in folders:
                walk(Path(entry.path), relative + "/")
            elif is_folder or relative not in listed:
                extra.append(relative + ("/" if is_folder else ""))

    walk(folder, "")
    return extra


def _make_parents(parent: Path, given: str) -> list[Path]:
    """Create ``parent`` and its missing parents; returns those created, outermost first."""
    missing = [folder for folder in (parent, *parent.parents) if not folder.exists()][::-1]
    created = []
    for folder in missing:
        try:
            folder.mkdir()
        except FileExistsError:
            continue
        except OSError as error:
            _remove_created(created)
            raise ConfigError(f"--out {given}: cannot create the folder {folder} "
                              f"({error.strerror}); name a folder you can write to") from error
        created.append(folder)
    return created


def _remove_created(created: list[Path]) -> None:
    for folder in reversed(created):
        with contextlib.suppress(OSError):
            folder.rmdir()


def save_rescue(rescue: Callable[[Path], None], kind: str) -> tuple[Path | None, list[str]]:
    """Run ``rescue`` into a new folder ``drake-coop-rescue-<time>-<pid>`` of the temporary
    folder, else of the home folder, with a manifest of ``kind``; returns it (None if neither
    worked) and what failed."""
    roots = [Path(tempfile.gettempdir())]
    with contextlib.suppress(RuntimeError, KeyError, OSError):
        roots.append(Path.home())
    failures = []
    name = f"drake-coop-rescue-{time.strftime('%Y%m%dT%H%M%S')}-{os.getpid()}"
    for root in dict.fromkeys(roots):
        folder = None
        try:
            for attempt in range(100):
                candidate = root / (name if attempt == 0 else f"{name}-{attempt}")
                with contextlib.suppress(FileExistsError):
                    candidate.mkdir()
                    folder = candidate
                    break
            if folder is None:
                raise FileExistsError(errno.EEXIST, "too many rescue folders", str(root))
            rescue(folder)
            write_manifest(folder, kind)
            sync_tree(folder)
            return folder, failures
        except Exception as error:
            failures.append(one_line(f"{root}: {type(error).__name__}: {error}"))
            if folder is not None:
                shutil.rmtree(folder, ignore_errors=True)
    return None, failures
