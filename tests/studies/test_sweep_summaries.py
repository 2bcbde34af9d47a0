"""``drake-coop sweep --plot`` of a sweep folder whose run folders' ``summary.json`` (from which
the internal errors' bounds are drawn) is damaged: refused in one line naming the file, exit 2,
nothing drawn, the folder left as it was, and a resume of the sweep counts that run as one to
run again. A run without a run folder (its files were saved elsewhere) is drawn without one.

The sweep folder is written by :class:`~drake_coop.studies.sweep.folder.SweepFolder` itself from
hand-made summaries: nothing is simulated.
"""

import errno
import json
import os
from pathlib import Path

import pytest

from drake_coop.cli import main
from drake_coop.studies import sweep as sweeps
from drake_coop.studies.sweep.folder import SweepFolder
from drake_coop.studies.sweep.table import summary_row

SWEEP = """base: paper
set:
  simulation.duration: 0.6
axes:
- key: task.squeeze_force
  values: [8, 12]
"""
METRIC = "free.internal_force_error_N"


def _summary(squeeze: float) -> dict:
    return {"status": "missed", "commands_met": False, "missed": ["contact"], "error": None,
            "free": {"object_position_error_m": 2e-6, "internal_force_error_N": [0.01, 0.02],
                     "internal_force_commanded_per_arm_N": [squeeze / 2, squeeze / 2],
                     "internal_moment_lever_m": 0.05, "verdicts": {"met": True}},
            "contact": None, "closed_loop_spectral_radius": 0.99}


@pytest.fixture
def sweep_folder(tmp_path):
    """(the sweep, its folder) of two recorded runs."""
    path = tmp_path / "sweep.yaml"
    path.write_text(SWEEP)
    sweep = sweeps.read_sweep(path)
    out = tmp_path / "out"
    with SweepFolder.open(out, sweep) as folder:
        folder.begin()
        for run in sweep.runs:
            summary = _summary(run.values["task.squeeze_force"])
            row = {"run": run.index, "run_id": run.run_id, **run.values, **summary_row(summary),
                   "seed": None}
            folder.record_run(run, row, {"summary.json": json.dumps(summary).encode(),
                                         "scenario.yaml": run.scenario_text.encode()})
    return sweep, out


def _files(folder: Path) -> dict[str, bytes]:
    return {str(path.relative_to(folder)): path.read_bytes()
            for path in sorted(folder.rglob("*")) if path.is_file()}


def test_a_sweep_folder_of_good_summaries_is_drawn(sweep_folder, capsys):
    _, out = sweep_folder
    assert main(["sweep", "--plot", str(out), "--metrics", METRIC]) == 0
    assert capsys.readouterr().out == f"{out}/sweep_{METRIC}.png\n"


DAMAGED = [
    ("truncated", lambda text: text[:len(text) // 2],
     "is not a run's summary (JSONDecodeError: "),
    ("not JSON", lambda text: "status: missed\n", "is not a run's summary (JSONDecodeError: "),
    ("empty", lambda text: "", "is not a run's summary (JSONDecodeError: Expecting value: line "
     "1 column 1 (char 0))"),
    ("a list", lambda text: "[1, 2]\n", "is not a run's summary (not a JSON object but a list)"),
    ("a number", lambda text: "3\n", "is not a run's summary (not a JSON object but the number "
     "3)"),
    ("a phase not an object", lambda text: '{"free": [1]}',
     "is not a run's summary (free: a list, not an object or null)"),
    ("a share not a number", lambda text: text.replace("[4.0, 4.0]", '[4.0, "4"]'),
     "is not a run's summary (free.internal_force_commanded_per_arm_N[1]: a string, not a "
     "finite number)"),
    ("the shares not a list", lambda text: text.replace("[4.0, 4.0]", "4.0"),
     "is not a run's summary (free.internal_force_commanded_per_arm_N: the number 4, not a "
     "list of finite numbers)"),
    ("no lever", lambda text: text.replace('"internal_moment_lever_m": 0.05, ', ""),
     "is not a run's summary (free.internal_moment_lever_m: missing, not a finite number)"),
    ("a lever of NaN", lambda text: text.replace('"internal_moment_lever_m": 0.05',
                                                 '"internal_moment_lever_m": NaN'),
     "is not a run's summary (free.internal_moment_lever_m: the number nan, not a finite "
     "number)"),
]


@pytest.mark.parametrize("damage, expected", [(edit, expected) for _, edit, expected in DAMAGED],
                         ids=[name for name, _, _ in DAMAGED])
def test_a_damaged_summary_is_refused_naming_the_file(sweep_folder, capsys, damage, expected):
    sweep, out = sweep_folder
    run = sweep.runs[0]
    summary = out / "runs" / run.run_id / "summary.json"
    summary.write_text(damage(summary.read_text()))
    before = _files(out)
    assert main(["sweep", "--plot", str(out), "--metrics", METRIC]) == 2
    printed = capsys.readouterr()
    assert printed.out == ""
    assert printed.err.count("\n") == 1, printed.err
    name = f"runs/{run.run_id}/summary.json"
    assert printed.err.startswith(f"drake-coop: error: --plot {out}: {name} {expected}"), \
        printed.err
    assert printed.err.endswith(
        f"; the verdicts' bounds are read from it: the sweep's own command (drake-coop sweep "
        f"SWEEP --out {out}) runs that run again, or delete its line from runs.csv\n")
    assert _files(out) == before  # nothing drawn, nothing changed
    with SweepFolder.open(out, sweep) as resumed:  # what a resume would run again
        assert resumed.stale == {run.run_id: "its summary.json or scenario.yaml is missing or "
                                             "damaged"}


def test_a_summary_not_utf_8_missing_or_unreadable_is_refused(sweep_folder, capsys,
                                                              monkeypatch):
    sweep, out = sweep_folder
    run = sweep.runs[1]
    summary = out / "runs" / run.run_id / "summary.json"
    good = summary.read_bytes()
    prefix = f"drake-coop: error: --plot {out}: runs/{run.run_id}/summary.json"

    def refusal() -> str:
        assert main(["sweep", "--plot", str(out), "--metrics", METRIC]) == 2
        printed = capsys.readouterr()
        assert printed.out == "" and printed.err.count("\n") == 1, printed.err
        assert printed.err.startswith(prefix), printed.err
        return printed.err[len(prefix):].split(";")[0]

    summary.write_bytes(b"\xff\xfe{}")
    assert refusal() == (" is not a run's summary (UnicodeDecodeError: 'utf-8' codec can't "
                         "decode byte 0xff in position 0: invalid start byte)")
    summary.unlink()
    assert refusal() == " is missing"
    summary.write_bytes(good)
    real = Path.read_text

    def unreadable(path, *args, **kwargs):  # as chmod 000 is for anyone but root
        if path == summary:
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(path))
        return real(path, *args, **kwargs)

    monkeypatch.setattr(Path, "read_text", unreadable)
    assert refusal() == " cannot be read (Permission denied)"
    monkeypatch.undo()
    assert main(["sweep", "--plot", str(out), "--metrics", METRIC]) == 0


def test_a_run_without_a_run_folder_is_drawn_without_its_summary(sweep_folder, capsys):
    sweep, out = sweep_folder
    folder = out / "runs" / sweep.runs[0].run_id
    for path in folder.iterdir():
        path.unlink()
    folder.rmdir()
    assert main(["sweep", "--plot", str(out), "--metrics", METRIC]) == 0
    assert capsys.readouterr().out == f"{out}/sweep_{METRIC}.png\n"


def test_a_run_id_of_digits_only_finds_its_run_folder(sweep_folder, capsys):
    """Run ids are hex digits, some of them decimal digits only (0000000000000001): read as
    text, not as the number 1, so that its run folder's summary is read (here: refused)."""
    sweep, out = sweep_folder
    manifest = (out / "manifest.json").read_text()
    table = (out / "runs.csv").read_text()
    for k, run in enumerate(sweep.runs):
        digits = f"{k + 1:016d}"
        (out / "runs" / run.run_id).rename(out / "runs" / digits)
        manifest, table = manifest.replace(run.run_id, digits), table.replace(run.run_id, digits)
    (out / "manifest.json").write_text(manifest)
    (out / "runs.csv").write_text(table)
    assert main(["sweep", "--plot", str(out), "--metrics", METRIC]) == 0
    capsys.readouterr()
    (out / "runs" / "0000000000000002" / "summary.json").write_text("[]")
    assert main(["sweep", "--plot", str(out), "--metrics", METRIC]) == 2
    assert (f"--plot {out}: runs/0000000000000002/summary.json is not a run's summary"
            in capsys.readouterr().err)
