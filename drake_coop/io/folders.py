"""Result folders (``--out DIR``), written so that nobody's data is lost: neither the user's
files nor a run's results.

A result folder holds the files drake_coop wrote and, written last, ``manifest.json``::

    {"drake_coop": "0.1.0", "kind": "run" | "comparison", "created": "2025-01-01T12:00:00+00:00",
     "files": ["fig3_object_motion.png", "fig4_forces.png", "log.npz", ...]}

(the package version, the UTC time, every other file as a sorted relative path). A run folder
holds ``log.npz``, ``summary.json``, ``scenario.yaml``, ``fig3_object_motion.png``,
``fig4_forces.png`` and ``replay.html`` when the run was recorded; a comparison folder is
:mod:`drake_coop.studies.compare`'s, with a run folder (and its own manifest) per controller.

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

Beside a target ``PARENT/NAME`` a run keeps, each recognizable by its name and its pid:

* ``.NAME.drake-coop.lock``: its lock (``fcntl.flock``), holding its pid; a second run on the
  target is refused while it is held;
* ``.NAME.staging-PID-RANDOM/``: the staging folder (the new ``NAME/`` and the marker
  ``.drake-coop-staging``);
* ``.NAME.old-PID-RANDOM/``: during the swap, the old folder (``NAME/`` and the marker
  ``.drake-coop-old``)

(PID the owner's process id, RANDOM eight random characters, as ``tempfile.mkdtemp`` makes them).

Closing the target (``with``, :meth:`OutputTarget.close`) removes them; :func:`cleanup_on_signals`
turns SIGTERM and SIGHUP into ``SystemExit`` so that this cleanup runs. What a process killed
outright left behind is swept by the next :func:`prepare_output` in the same folder once that
pid is no longer alive on this host (an old folder left aside is put back if the target is
missing); a name without the marker, or of a live pid, is never touched.
"""

import contextlib
import errno
import fcntl
import importlib.metadata
import json
import os
import re
import shutil
import signal
import socket
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from datetime import UTC, datetime
from pathlib import Path, PurePosixPath

import numpy as np

from drake_coop.config.messages import one_line
from drake_coop.config.scenario import scenario_yaml
from drake_coop.errors import ConfigError, OutputError
from drake_coop.results import RunResult

MANIFEST = "manifest.json"
KINDS = ("run", "comparison", "sweep")
#: The signals :func:`cleanup_on_signals` turns into ``SystemExit(128 + signal)``.
CLEANUP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)
#: The signals held between the two renames of a swap.
HELD_SIGNALS = {signal.SIGINT, signal.SIGTERM, signal.SIGHUP}
_MARKERS = {"staging": ".drake-coop-staging", "old": ".drake-coop-old"}
_TEMPORARY = re.compile(r"^\.(?P<name>.+)\.(?P<role>staging|old)-(?P<pid>[0-9]+)-[a-z0-9_]{8}$")
_LOCK = re.compile(r"^\..+\.drake-coop\.lock$")
#: The temporary name :func:`replace_text` writes beside a file.
_REPLACING = re.compile(r"^\..+\.[0-9]+\.tmp$")
_PROBE = ".drake-coop-probe"


def write_results(result: RunResult, out_dir: Path | str, overwrite: bool = False) -> Path:
    """Write the run's folder at ``out_dir`` (see the module docstring); returns its path."""
    with prepare_output(out_dir, overwrite) as target:
        return target.write(result)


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
    path = _resolve(out_dir, given)
    _inspect(path, given, overwrite)  # refuses before anything is created
    created = _make_parents(path.parent, given)
    lock = None
    try:
        lock = FolderLock.acquire(path, f"--out {given}")
        _sweep(path.parent, own=path.name)
        _inspect(path, given, overwrite)  # again: another run may have written it meanwhile
        wrapper = _make_temporary(path, "staging", given)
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

    def write(self, result: RunResult) -> Path:
        """Write ``result``'s run folder: ``log.npz``, ``summary.json``, ``scenario.yaml``, the
        figures and ``replay.html`` when recorded, then the manifest, and swap it into place.
        Closes the target; returns :attr:`path`."""
        def write_run(folder: Path) -> None:
            # matplotlib only when drawing: it is most of the import time of the commands that
            # write no figure (check, config, a sweep's workers with --no-figures).
            from drake_coop.io import figures

            write_run_data(result, folder)
            figures.save_figures(result, folder)
            if figures.has_lyapunov(result.logs):  # a run with the Lyapunov monitor
                figures.figure_lyapunov(result).savefig(folder / figures.LYAPUNOV_FIGURE,
                                                        dpi=110)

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
            folder, failures = _rescue(rescue, self.kind)
            if folder is None:
                raise OutputError(
                    f"--out {self._given}: could not write the results ({cause}), nor save them "
                    f"elsewhere ({'; '.join(failures)}): they are lost") from error
            raise OutputError(
                f"--out {self._given}: could not write the results ({cause}); they are saved in "
                f"{folder}/ and {self._given} is as it was") from error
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
        _sweep(staging)  # what a killed worker of a comparison left in it
        write_manifest(staging, self.kind)
        _sync_tree(staging)
        old_files = _inspect(self.path, self._given, self._overwrite)
        if old_files is None:
            with _signals_held():
                os.replace(staging, self.path)
                self._written = True
        else:
            aside = _make_temporary(self.path, "old", self._given)
            # Signals wait until the old folder aside is removed too: a handler raising in the
            # middle of that removal would leave it behind.
            with _signals_held():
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
                    _remove_temporary(aside)
        _fsync_folder(self.path.parent)
        _remove_temporary(self._wrapper)
        self._wrapper = None


def write_run_data(result: RunResult, folder: Path) -> None:
    """The files of a run folder that the figures are made from: ``log.npz``, ``summary.json``,
    ``scenario.yaml``, and ``replay.html`` when the run was recorded."""
    np.savez_compressed(folder / "log.npz", **{
        name.replace("/", "."): data for name, data in result.logs.items()})
    (folder / "summary.json").write_text(json.dumps(result.summary, indent=2) + "\n")
    (folder / "scenario.yaml").write_text(scenario_yaml(result.scenario))
    if result.replay_html is not None:
        (folder / "replay.html").write_text(result.replay_html)


def write_manifest(folder: Path, kind: str) -> dict:
    """Write ``folder``'s ``manifest.json`` (the module docstring), listing every file in it."""
    manifest = {"drake_coop": package_version(), "kind": kind,
                "created": datetime.now(UTC).isoformat(timespec="seconds"),
                "files": sorted(path.relative_to(folder).as_posix()
                                for path in folder.rglob("*") if not path.is_dir()
                                and path.relative_to(folder).as_posix() != MANIFEST)}
    (folder / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n")
    return manifest


def read_manifest(folder: Path) -> dict | None:
    """``folder``'s manifest if it has a valid one, else None."""
    path = folder / MANIFEST
    if path.is_symlink() or not path.is_file():
        return None
    try:
        manifest = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    if not (isinstance(manifest, dict) and "drake_coop" in manifest
            and manifest.get("kind") in KINDS and isinstance(manifest.get("files"), list)):
        return None
    for name in manifest["files"]:
        if not (isinstance(name, str) and name and not PurePosixPath(name).is_absolute()
                and ".." not in PurePosixPath(name).parts and name != MANIFEST):
            return None
    return manifest


@contextlib.contextmanager
def cleanup_on_signals() -> Iterator[None]:
    """While active, SIGTERM and SIGHUP raise ``SystemExit(128 + signal)`` in the main thread,
    so that ``finally`` blocks and ``__exit__`` clean up (a second signal is then ignored, so it
    does not interrupt the cleanup). A signal that was ignored (``nohup``) stays ignored; the
    previous handlers are restored on exit. Outside the main thread it does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {signum: signal.getsignal(signum) for signum in CLEANUP_SIGNALS}
    caught = [signum for signum, handler in previous.items() if handler != signal.SIG_IGN]

    def exit_cleanly(signum, frame):
        for other in caught:
            signal.signal(other, signal.SIG_IGN)
        raise SystemExit(128 + signum)

    try:
        for signum in caught:
            signal.signal(signum, exit_cleanly)
        yield
    finally:
        for signum in caught:
            handler = previous[signum]
            signal.signal(signum, signal.SIG_DFL if handler is None else handler)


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
                                 for pattern in (_TEMPORARY, _LOCK, _REPLACING)):
                continue
            if is_folder and relative in folders:
                walk(Path(entry.path), relative + "/")
            elif is_folder or relative not in listed:
                extra.append(relative + ("/" if is_folder else ""))

    walk(folder, "")
    return extra


def remove_listed(folder: Path, files: list[str], keep_folder: bool = False) -> None:
    """Remove ``files`` (and the manifest) from ``folder``, then the folders left empty
    (``folder`` itself too, unless ``keep_folder``); what is not listed stays. Never follows a
    symbolic link; never raises."""
    listed = set(files) | {MANIFEST}
    folders = {parent.as_posix() for name in files for parent in PurePosixPath(name).parents}

    def walk(directory: Path, prefix: str) -> None:
        for entry in list(os.scandir(directory)):
            relative = prefix + entry.name
            with contextlib.suppress(OSError):
                if entry.is_dir(follow_symlinks=False):
                    if relative in folders:
                        walk(Path(entry.path), relative + "/")
                        os.rmdir(entry.path)
                elif relative in listed:
                    os.unlink(entry.path)

    with contextlib.suppress(OSError):
        walk(folder, "")
        if not keep_folder:
            os.rmdir(folder)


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


def _make_temporary(path: Path, role: str, given: str) -> Path:
    """``.NAME.<role>-PID-RANDOM/`` beside ``path``, with its marker and (for the staging
    folder) the empty ``NAME/`` in it, created with the user's permissions, into which a probe
    file is written and synced: ConfigError naming the parent folder if that cannot be done."""
    parent = path.parent
    wrapper = None
    try:
        wrapper = Path(tempfile.mkdtemp(prefix=f".{path.name}.{role}-{os.getpid()}-",
                                        dir=parent))
        (wrapper / _MARKERS[role]).write_text(json.dumps({
            "drake_coop": role, "pid": os.getpid(), "host": socket.gethostname(),
            "target": str(path)}) + "\n")
        if role == "staging":
            (wrapper / path.name).mkdir()
            probe = wrapper / path.name / _PROBE
            descriptor = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
            try:
                os.write(descriptor, b"drake-coop write probe\n")
                os.fsync(descriptor)
            finally:
                os.close(descriptor)
            probe.unlink()
    except OSError as error:
        if wrapper is not None:
            shutil.rmtree(wrapper, ignore_errors=True)
        raise ConfigError(f"--out {given}: cannot write in {parent} "
                          f"({error.strerror or error}); name a folder you can write to") \
            from error
    return wrapper


def _remove_temporary(wrapper: Path) -> None:
    """Remove a staging or aside folder of ours once it holds only its marker; never raises."""
    with contextlib.suppress(OSError):
        for marker in _MARKERS.values():
            with contextlib.suppress(FileNotFoundError):
                (wrapper / marker).unlink()
        wrapper.rmdir()


def _sweep(parent: Path, own: str | None = None) -> None:
    """Remove what runs that are no longer alive left in ``parent``: their staging folders and
    lock files; and, for the target ``own`` (whose lock the caller holds), an old folder left
    aside: put back if the target is missing, else its listed files removed. Only names of
    that pattern carrying the marker (or, for a lock, a pid) are touched."""
    try:
        entries = list(os.scandir(parent))
    except OSError:
        return
    for entry in entries:
        with contextlib.suppress(OSError):
            match = _TEMPORARY.match(entry.name)
            if match and entry.is_dir(follow_symlinks=False):
                role, pid = match["role"], int(match["pid"])
                if not _marked(Path(entry.path), role, pid) or _alive(pid):
                    continue
                if role == "staging":
                    shutil.rmtree(entry.path)
                elif match["name"] == own:
                    _put_back(Path(entry.path), parent / own)
            elif _LOCK.match(entry.name) and entry.is_file(follow_symlinks=False):
                _remove_stale_lock(Path(entry.path))


def _marked(wrapper: Path, role: str, pid: int) -> bool:
    marker = wrapper / _MARKERS[role]
    if marker.is_symlink() or not marker.is_file():
        return False
    try:
        content = json.loads(marker.read_text())
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    return (isinstance(content, dict) and content.get("drake_coop") == role
            and content.get("pid") == pid and content.get("host") == socket.gethostname())


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # another user's
    return True


def _put_back(aside: Path, target: Path) -> None:
    """A dead run's old folder left aside (killed between the two renames of its swap)."""
    old = aside / target.name
    if old.is_dir() and not old.is_symlink():
        if not target.exists() and not target.is_symlink():
            os.replace(old, target)
        else:
            manifest = read_manifest(old)
            remove_listed(old, manifest["files"] if manifest else [])
    _remove_temporary(aside)


def _remove_stale_lock(path: Path) -> None:
    """A lock file nobody holds, of a pid no longer alive."""
    descriptor = os.open(path, os.O_RDWR | os.O_NOFOLLOW)
    try:
        fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
        pid = os.pread(descriptor, 32, 0).decode().strip()
        if pid.isdigit() and not _alive(int(pid)) and _same_file(descriptor, path):
            path.unlink()
    except (BlockingIOError, UnicodeDecodeError):
        pass
    finally:
        os.close(descriptor)


def _same_file(descriptor: int, path: Path) -> bool:
    """Whether ``path`` still names the file open as ``descriptor``."""
    try:
        named = os.stat(path, follow_symlinks=False)
    except FileNotFoundError:
        return False
    held = os.fstat(descriptor)
    return (named.st_dev, named.st_ino) == (held.st_dev, held.st_ino)


class FolderLock:
    """An exclusive ``flock`` on ``PARENT/.NAME.drake-coop.lock``, which holds the pid: the
    lock of a result folder (a run's, a comparison's, a sweep's, :mod:`drake_coop.studies.sweep`).

    The file is removed on release, while still locked; so whoever acquires it checks that the
    path still names the file it locked, and starts over if not.
    """

    def __init__(self, path: Path, descriptor: int):
        self.path = path
        self._descriptor: int | None = descriptor

    @classmethod
    def acquire(cls, target: Path, label: str) -> "FolderLock":
        """Lock ``target``; ConfigError, starting with ``label`` (e.g. ``--out DIR``), if its
        parent cannot be written or another process holds the lock."""
        path = target.parent / f".{target.name}.drake-coop.lock"
        while True:
            try:
                descriptor = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o666)
            except OSError as error:
                raise ConfigError(f"{label}: cannot write in {target.parent} "
                                  f"({error.strerror}); name a folder you can write to") \
                    from error
            try:
                fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                pid = os.pread(descriptor, 32, 0).decode(errors="replace").strip() or "unknown"
                os.close(descriptor)
                raise ConfigError(f"{label}: another drake-coop run (pid {pid}) is "
                                  f"writing it") from None
            except BaseException:
                os.close(descriptor)
                raise
            if _same_file(descriptor, path):
                break
            os.close(descriptor)  # released and removed by its holder meanwhile: again
        os.ftruncate(descriptor, 0)
        os.pwrite(descriptor, f"{os.getpid()}\n".encode(), 0)
        return cls(path, descriptor)

    def release(self) -> None:
        if self._descriptor is None:
            return
        descriptor, self._descriptor = self._descriptor, None
        try:
            if _same_file(descriptor, self.path):
                self.path.unlink()
        except OSError:
            pass
        finally:
            os.close(descriptor)


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """SIGINT, SIGTERM and SIGHUP held, and handled on exit, so that neither a default action
    nor a handler raising ends the process between the two renames of a swap: the signals are
    blocked in this thread, and Python handlers (which may run for a signal that another thread
    received) replaced by one that records the signal."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    handlers = {signum: signal.getsignal(signum) for signum in HELD_SIGNALS}
    handlers = {signum: handler for signum, handler in handlers.items() if callable(handler)}
    pending = []
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, HELD_SIGNALS)
    try:
        for signum in handlers:
            signal.signal(signum, lambda signum, frame: pending.append((signum, frame)))
        yield
    finally:
        for signum, handler in handlers.items():
            signal.signal(signum, handler)
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)  # the blocked ones are delivered now
        for signum, frame in pending:
            handlers[signum](signum, frame)


def _rescue(rescue: Callable[[Path], None], kind: str) -> tuple[Path | None, list[str]]:
    """Run ``rescue`` into a new folder ``drake-coop-rescue-<time>-<pid>`` of the temporary
    folder, else of the home folder; returns it (None if neither worked) and what failed."""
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
            _sync_tree(folder)
            return folder, failures
        except Exception as error:
            failures.append(one_line(f"{root}: {type(error).__name__}: {error}"))
            if folder is not None:
                shutil.rmtree(folder, ignore_errors=True)
    return None, failures


def _sync_tree(folder: Path) -> None:
    """fsync every file and folder in ``folder``, so that a rename publishes complete files."""
    for path in sorted(folder.rglob("*"), reverse=True):
        if path.is_symlink():
            continue
        if path.is_dir():
            _fsync_folder(path)
        else:
            descriptor = os.open(path, os.O_RDONLY)
            try:
                os.fsync(descriptor)
            finally:
                os.close(descriptor)
    _fsync_folder(folder)


def _fsync_folder(folder: Path) -> None:
    with contextlib.suppress(OSError):
        descriptor = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
        try:
            os.fsync(descriptor)
        finally:
            os.close(descriptor)


def replace_text(path: Path, text: str) -> None:
    """Write ``path`` atomically (a temporary name beside it, synced, renamed)."""
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(temporary, "w", encoding="utf-8") as file:
            file.write(text)
            file.flush()
            os.fsync(file.fileno())
        os.replace(temporary, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            temporary.unlink()


def package_version() -> str:
    try:
        return importlib.metadata.version("drake_coop")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"
