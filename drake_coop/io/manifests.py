"""A result folder's ``manifest.json``, written last, which says what drake_coop wrote there::

    {"drake_coop": "0.1.0", "kind": "run" | "comparison", "created": "2025-01-01T12:00:00+00:00",
     "files": ["fig3_object_motion.png", "fig4_forces.png", "log.npz", ...]}

(the package version, the UTC time, every other file as a sorted relative path; a sweep folder's
kind is ``"sweep"``). :func:`write_manifest` writes it, :func:`read_manifest` reads a valid one,
:func:`remove_listed` removes the files it lists and nothing else, :func:`package_version` is the
version it records.
"""

import contextlib
import importlib.metadata
import json
import os
from datetime import UTC, datetime
from pathlib import Path, PurePosixPath

MANIFEST = "manifest.json"
KINDS = ("run", "comparison", "sweep")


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


def package_version() -> str:
    try:
        return importlib.metadata.version("drake_coop")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"
