"""What keeps a result folder's writer from losing data when it is interrupted or runs twice: the
folder's lock (:class:`FolderLock`), the signals (:func:`cleanup_on_signals`, and
:func:`signals_held` around a swap's renames), the temporaries written beside a target and the
sweep of those a dead run left (:func:`make_temporary`, :func:`remove_temporary`, :func:`sweep`),
and durable writes (:func:`write_file`, the lowest-level write of a file's bytes; :func:`sync_tree`,
:func:`fsync_folder`, :func:`replace_text`).

Beside a target ``PARENT/NAME`` a run keeps, each recognizable by its name and its pid:

* ``.NAME.drake-coop.lock``: its lock (``fcntl.flock``), holding its pid; a second run on the
  target is refused while it is held;
* ``.NAME.staging-PID-RANDOM/``: the staging folder (the new ``NAME/`` and the marker
  ``.drake-coop-staging``);
* ``.NAME.old-PID-RANDOM/``: during the swap, the old folder (``NAME/`` and the marker
  ``.drake-coop-old``)

(PID the owner's process id, RANDOM eight random characters, as ``tempfile.mkdtemp`` makes them).

Closing the target (``with``, :meth:`~drake_coop.io.folders.OutputTarget.close`) removes them;
:func:`cleanup_on_signals` turns SIGTERM and SIGHUP into ``SystemExit`` so that this cleanup runs.
What a process killed outright left behind is swept by the next
:func:`~drake_coop.io.folders.prepare_output` in the same folder once that pid is no longer alive
on this host (an old folder left aside is put back if the target is missing); a name without the
marker, or of a live pid, is never touched.
"""

import contextlib
import fcntl
import json
import os
import re
import shutil
import signal
import socket
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path

from drake_coop.errors import ConfigError
from drake_coop.io.manifests import read_manifest, remove_listed

#: The signals :func:`cleanup_on_signals` turns into ``SystemExit(128 + signal)``.
CLEANUP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)
#: The signals held between the two renames of a swap.
HELD_SIGNALS = {signal.SIGINT, signal.SIGTERM, signal.SIGHUP}
_MARKERS = {"staging": ".drake-coop-staging", "old": ".drake-coop-old"}
TEMPORARY = re.compile(r"^\.(?P<name>.+)\.(?P<role>staging|old)-(?P<pid>[0-9]+)-[a-z0-9_]{8}$")
LOCK = re.compile(r"^\..+\.drake-coop\.lock$")
#: The temporary name :func:`replace_text` writes beside a file.
REPLACING = re.compile(r"^\..+\.[0-9]+\.tmp$")
_PROBE = ".drake-coop-probe"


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


def make_temporary(path: Path, role: str, given: str) -> Path:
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


def remove_temporary(wrapper: Path) -> None:
    """Remove a staging or aside folder of ours once it holds only its marker; never raises."""
    with contextlib.suppress(OSError):
        for marker in _MARKERS.values():
            with contextlib.suppress(FileNotFoundError):
                (wrapper / marker).unlink()
        wrapper.rmdir()


def sweep(parent: Path, own: str | None = None) -> None:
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
            match = TEMPORARY.match(entry.name)
            if match and entry.is_dir(follow_symlinks=False):
                role, pid = match["role"], int(match["pid"])
                if not _marked(Path(entry.path), role, pid) or _alive(pid):
                    continue
                if role == "staging":
                    shutil.rmtree(entry.path)
                elif match["name"] == own:
                    _put_back(Path(entry.path), parent / own)
            elif LOCK.match(entry.name) and entry.is_file(follow_symlinks=False):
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
    remove_temporary(aside)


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
def signals_held() -> Iterator[None]:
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


def sync_tree(folder: Path) -> None:
    """fsync every file and folder in ``folder``, so that a rename publishes complete files."""
    for path in sorted(folder.rglob("*"), reverse=True):
        if path.is_symlink():
            continue
        if path.is_dir():
            fsync_folder(path)
        else:
            descriptor = os.open(path, os.O_RDONLY)
            try:
                os.fsync(descriptor)
            finally:
                os.close(descriptor)
    fsync_folder(folder)


def fsync_folder(folder: Path) -> None:
    with contextlib.suppress(OSError):
        descriptor = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
        try:
            os.fsync(descriptor)
        finally:
            os.close(descriptor)


def write_file(path: Path, data: bytes, sync: bool = False) -> None:
    """Write ``data`` as the file ``path`` (created or truncated), synced to disk with ``sync``:
    the write through which a sweep writes its run folders and :func:`replace_text` its files,
    so that an OSError (a full disk) surfaces here."""
    with open(path, "wb") as file:
        file.write(data)
        file.flush()
        if sync:
            os.fsync(file.fileno())


def replace_text(path: Path, text: str) -> None:
    """Write ``path`` atomically (a temporary name beside it, synced, renamed)."""
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        write_file(temporary, text.encode("utf-8"), sync=True)
        os.replace(temporary, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            temporary.unlink()
