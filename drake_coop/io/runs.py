"""A run folder read back: :func:`load_run` gives the :class:`LoadedRun` that ``drake-coop run``
(or :func:`~drake_coop.io.folders.write_results`) wrote, its scenario, summary and logs.

A run folder is one whose ``manifest.json`` (:mod:`drake_coop.io.manifests`) is valid, of kind
``run``, lists ``scenario.yaml``, ``summary.json`` and ``log.npz``, and matches the folder: every
listed file is there, and nothing else is. Anything else is refused with a one-line
:class:`~drake_coop.errors.ConfigError` that names the folder and what is wrong. The logs are
read from ``log.npz`` (``log.csv``, when there, is the same numbers as a table:
:meth:`~drake_coop.results.RunResult.log_table`), under the names the run logged them by
(``arm1.state``). :func:`redraw_figures` draws a run folder's figures again, in any format
(``drake-coop figures``).
"""

import dataclasses as dc
import json
import shutil
import zipfile
from pathlib import Path

import numpy as np

from drake_coop.config.messages import one_line
from drake_coop.config.scenario import load_scenario
from drake_coop.errors import ConfigError
from drake_coop.io import style
from drake_coop.io.figures import FIGURE_3, FIGURE_4, LYAPUNOV, save_figures
from drake_coop.io.folders import LOG_FILE, prepare_output, unlisted
from drake_coop.io.manifests import MANIFEST, read_manifest
from drake_coop.results import RunResult

#: The files every run folder holds (a refused run's folder, of ``drake-coop compare``, has no
#: logs and is not a run folder).
RUN_FILES = ("scenario.yaml", "summary.json", LOG_FILE)


@dc.dataclass
class LoadedRun(RunResult):
    """A run read back from its folder: a :class:`~drake_coop.results.RunResult` (the figures
    and :meth:`log_table` take it as they take a fresh one) with where it was read from."""

    folder: Path | None = None      #: the run folder
    manifest: dict | None = None    #: its manifest.json


def load_run(folder: str | Path) -> LoadedRun:
    """The run in ``folder`` (the module docstring says what a run folder is); ConfigError
    otherwise. The scenario is loaded strictly (:func:`~drake_coop.config.scenario.
    load_scenario`), the logs are ``log.npz``'s arrays as written, bit for bit."""
    folder = Path(folder)
    name = one_line(str(folder), escape=True)
    if not folder.is_dir():
        what = "no such folder" if not folder.exists() else "not a folder"
        raise ConfigError(f"{name}: {what} (a run folder is what drake-coop run --out writes)")
    manifest = read_manifest(folder)
    if manifest is None:
        raise ConfigError(f"{name}: not a run folder: it has no valid {MANIFEST} (a run folder "
                          f"is what drake-coop run --out writes)")
    if manifest["kind"] != "run":
        hint = (" (its run folders are its subfolders, one per controller)"
                if manifest["kind"] == "comparison" else
                " (its run folders are in runs/)" if manifest["kind"] == "sweep" else "")
        raise ConfigError(f"{name}: not a run folder: its {MANIFEST} is of a "
                          f"{manifest['kind']}{hint}")
    files = manifest["files"]
    missing = [file for file in RUN_FILES if file not in files]
    if missing:
        raise ConfigError(f"{name}: not a run folder: its {MANIFEST} does not list "
                          f"{', '.join(missing)}")
    absent = [file for file in files if not (folder / file).is_file()
              or (folder / file).is_symlink()]
    if absent:
        raise ConfigError(f"{name}: does not match its {MANIFEST}: {_some(absent)} listed but "
                          f"not there")
    extra = unlisted(folder, files)
    if extra:
        raise ConfigError(f"{name}: does not match its {MANIFEST}: {_some(extra)} there but not "
                          f"listed")
    scenario = load_scenario(folder / "scenario.yaml")
    summary = _read_summary(folder / "summary.json")
    logs = _read_logs(folder / LOG_FILE)
    replay = folder / "replay.html"
    return LoadedRun(
        scenario=scenario, status=summary.get("status"), error=summary.get("error"),
        simulated_time=summary.get("simulated_time_s"), wall_time=summary.get("wall_time_s"),
        logs=logs, summary=summary,
        replay_html=replay.read_text() if "replay.html" in files else None,
        folder=folder, manifest=manifest)


def redraw_figures(folder: str | Path, figure_format: str = style.DEFAULT_FORMAT) -> list[Path]:
    """Draw a run folder's figures again from its logs, in ``figure_format``: the folder is
    staged anew (its data files copied unchanged, its figures, of whatever format, replaced by
    these) and swapped in as a run is (:func:`~drake_coop.io.folders.prepare_output`), so it
    holds the old or the new folder whole. A folder :func:`load_run` refuses is refused.
    Returns the figures' paths."""
    if figure_format not in style.FORMATS:
        raise ConfigError(f"--figure-format = {one_line(str(figure_format))}: must be one of "
                          f"{', '.join(style.FORMATS)}")
    run = load_run(folder)
    stems = (FIGURE_3, FIGURE_4, LYAPUNOV)
    figures = {style.file_name(stem, extension) for stem in stems for extension in style.FORMATS}
    drawn: list[Path] = []

    def write(staging: Path) -> None:
        for file in run.manifest["files"]:
            if file not in figures:
                shutil.copy2(run.folder / file, staging / file)
        drawn[:] = [run.folder / path.name for path in save_figures(run, staging, figure_format)]

    with prepare_output(run.folder, overwrite=True) as target:
        target.write_with(write, rescue=write)
    return drawn


def _some(names: list[str]) -> str:
    return ", ".join(names[:5]) + (f" and {len(names) - 5} more" if len(names) > 5 else "")


def _read_summary(path: Path) -> dict:
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise ConfigError(one_line(f"{path}: not a run's summary ({type(error).__name__}: "
                                   f"{error})", escape=True)) from None
    if not isinstance(summary, dict):
        raise ConfigError(f"{one_line(str(path), escape=True)}: not a run's summary (not a "
                          f"JSON object)")
    return summary


def _read_logs(path: Path) -> dict[str, np.ndarray]:
    """Every array of ``log.npz`` by its name, ``time`` first; ConfigError naming ``path``."""
    try:
        with np.load(path, allow_pickle=False) as archive:
            logs = {name: archive[name] for name in archive.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as error:
        raise ConfigError(one_line(f"{path}: not a run's logs ({type(error).__name__}: {error})",
                                   escape=True)) from None
    times = logs.get("time")
    if times is None or times.ndim != 1 or any(
            len(data) != len(times) for data in logs.values()):
        raise ConfigError(f"{one_line(str(path), escape=True)}: not a run's logs (a time "
                          f"array and every signal with one row per sample)")
    return {"time": times} | logs
