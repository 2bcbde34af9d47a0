"""A run's result folder, written atomically: ``log.npz``, ``summary.json``, ``scenario.yaml``, the
figures, and ``replay.html`` when the run was recorded.

Everything is written into a hidden staging folder beside the target; only when all of it is
written does the staging folder take the target's place. A target that already exists is first
renamed aside, then the new folder renamed in, then the old one removed, so at every instant
either the old or the new complete folder is at the target's path.
"""

import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from drake_coop import figures
from drake_coop.results import RunResult
from drake_coop.scenario import scenario_yaml


def write_results(result: RunResult, out_dir: Path, overwrite: bool = False) -> None:
    """Write the run's files into ``out_dir``, atomically (see the module docstring)."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not overwrite and any(out_dir.iterdir()):
        raise FileExistsError(f"{out_dir}: exists and is not empty (use --overwrite)")
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    staging = make_staging(out_dir)
    try:
        np.savez_compressed(staging / "log.npz", **{
            name.replace("/", "."): data for name, data in result.logs.items()})
        (staging / "summary.json").write_text(json.dumps(result.summary, indent=2) + "\n")
        (staging / "scenario.yaml").write_text(scenario_yaml(result.scenario))
        figures.save_figures(result, staging)
        if result.replay_html is not None:
            (staging / "replay.html").write_text(result.replay_html)
        swap_into_place(staging, out_dir)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def make_staging(out_dir: Path) -> Path:
    """A hidden staging folder beside ``out_dir``, with the permissions a folder made by the user
    would have (``mkdtemp`` makes it private)."""
    staging = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(staging, 0o777 & ~umask)
    return staging


def swap_into_place(staging: Path, out_dir: Path) -> None:
    """Rename ``staging`` to ``out_dir``; an existing ``out_dir`` is renamed aside first and
    removed last."""
    if not out_dir.exists():
        os.replace(staging, out_dir)
        return
    aside = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.old.", dir=out_dir.parent))
    os.replace(out_dir, aside / out_dir.name)
    try:
        os.replace(staging, out_dir)
    except BaseException:
        os.replace(aside / out_dir.name, out_dir)  # put the old results back
        shutil.rmtree(aside, ignore_errors=True)
        raise
    shutil.rmtree(aside, ignore_errors=True)
