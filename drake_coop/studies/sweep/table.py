"""The sweep's table, ``runs.csv``: its columns, a run's row, and reading it back.

One row per finished run, appended and synced as each finishes (:func:`append_row`); the columns
are ``run``, ``run_id``, one per axis, then :data:`COLUMNS` (:func:`columns`), then for a task of
segments ``segment.<name>.<figure>`` and ``segment.<name>.met`` per segment
(:data:`SEGMENT_FIGURES`). A run's summary
becomes its row by :func:`summary_row`; :func:`read_table` reads the rows back by run id,
refusing a damaged table by its line number; :func:`write_rows` rewrites it.
"""

import csv
import io
import json
import math
import os
import re
from pathlib import Path
from typing import Any

from drake_coop.config.messages import one_line
from drake_coop.errors import ConfigError
from drake_coop.io.safety import replace_text

RUNS_CSV = "runs.csv"
#: The per-phase figures of a summary that become columns ``free.<name>`` and ``contact.<name>``.
PHASE_FIGURES = ("object_position_error_m", "object_orientation_error_rad",
                 "internal_force_error_N", "internal_moment_error_Nm",
                 "internal_force_commanded_N", "contact_force_N", "contact_force_min_N",
                 "contact_force_commanded_N", "contact_force_error_N")
#: The per-segment figures of a task of segments' summary, columns ``segment.<name>.<figure>``.
SEGMENT_FIGURES = (*PHASE_FIGURES, "tangential_position_error_m", "friction_force_N",
                   "friction_to_normal")
#: The run-level figures of a summary that become columns of their own name.
RUN_FIGURES = ("closed_loop_spectral_radius", "closed_loop_spectral_radius_path",
               "closed_loop_spectral_radius_end_of_motion", "closed_loop_spectral_radius_final",
               "simulated_time_s", "wall_time_s", "real_time_factor")
#: The columns of runs.csv after ``run``, ``run_id`` and the axes.
COLUMNS = ("status", "commands_met", "missed", "error",
           *(f"{phase}.{name}" for phase in ("free", "contact")
             for name in (*PHASE_FIGURES, "met")),
           "internal_force_error_N", *RUN_FIGURES, "run_wall_s", "seed", "worker_deaths")
STATUSES = ("met", "missed", "failed", "refused")

_UNSTABLE = re.compile(r"unstable (?P<instant>at the initial hold|held on the commanded path|"
                       r"at the end of the commanded motion).*?one-tick spectral radius "
                       r"(?P<radius>[0-9.eE+-]+)")
#: The summary's name of the radius of each refusal's instant.
_REFUSED_RADIUS = {"at the initial hold": "closed_loop_spectral_radius",
                   "held on the commanded path": "closed_loop_spectral_radius_path",
                   "at the end of the commanded motion":
                       "closed_loop_spectral_radius_end_of_motion"}


def columns(axes, segments=()) -> list[str]:
    """The columns of a sweep's runs.csv: ``run``, ``run_id``, each axis's key, :data:`COLUMNS`,
    and each of ``segments`` (the names of its runs' task segments)'s figures and verdict."""
    return ["run", "run_id", *(axis.key for axis in axes), *COLUMNS,
            *(f"segment.{name}.{figure}" for name in segments
              for figure in (*SEGMENT_FIGURES, "met"))]


def summary_row(summary: dict) -> dict[str, Any]:
    """The runs.csv columns :data:`COLUMNS` of a run's summary (what each holds:
    :mod:`drake_coop.studies.sweep`)."""
    row: dict[str, Any] = {
        "status": summary.get("status"), "commands_met": bool(summary.get("commands_met")),
        "missed": "; ".join(summary.get("missed") or []),
        "error": " ".join(str(summary["error"]).split()) if summary.get("error") else ""}
    if summary.get("figures_error"):
        row["error"] = "; ".join(filter(None, [row["error"], summary["figures_error"]]))
    internal = []
    for phase in ("free", "contact"):
        figures = summary.get(phase) or {}
        for name in PHASE_FIGURES:
            value = figures.get(name)
            if isinstance(value, list):
                value = max(value) if value else None
            row[f"{phase}.{name}"] = value
        if figures.get("internal_force_error_N"):
            internal.extend(figures["internal_force_error_N"])
        row[f"{phase}.met"] = figures.get("verdicts", {}).get("met") if figures else None
    row["internal_force_error_N"] = max(internal) if internal else None
    for segment in summary.get("segments") or []:
        figures = segment.get("figures") or {}
        for name in SEGMENT_FIGURES:
            value = figures.get(name)
            if isinstance(value, list):
                value = max(value) if value else None
            row[f"segment.{segment['name']}.{name}"] = value
        row[f"segment.{segment['name']}.met"] = (figures.get("verdicts", {}).get("met")
                                                 if figures else None)
    for name in RUN_FIGURES:
        row[name] = summary.get(name)
    unstable = _UNSTABLE.search(row["error"]) if row["status"] == "refused" else None
    if unstable:  # the radius the refusal names, where the run would have reported it
        row[_REFUSED_RADIUS[unstable["instant"]]] = float(unstable["radius"].rstrip("."))
    return row


def csv_line(cells: list) -> str:
    """``cells`` as one line of CSV, ending in a newline."""
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow(cells)
    return buffer.getvalue()


def cell(value: Any) -> Any:
    """A value as runs.csv holds it: numbers and booleans as Python writes them, None empty,
    lists and mappings as JSON."""
    if value is None:
        return ""
    if isinstance(value, (list, dict)):
        return json.dumps(value)
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return value


def write_header(path: Path, names: list[str]) -> None:
    """A new runs.csv at ``path``, holding the header line of ``names``, written atomically."""
    replace_text(path, csv_line(names))


def append_row(path: Path, names: list[str], row: dict) -> None:
    """Append ``row``'s cells (:func:`cell`) under the columns ``names`` to the runs.csv at
    ``path``, flushed and synced."""
    line = csv_line([cell(row.get(name)) for name in names])
    with open(path, "a", encoding="utf-8") as file:
        file.write(line)
        file.flush()
        os.fsync(file.fileno())


def write_rows(path: Path, names: list[str], rows: list[dict]) -> None:
    """The runs.csv at ``path`` rewritten atomically: the header of ``names``, then ``rows``."""
    replace_text(path, "".join([csv_line(names)] + [
        csv_line([cell(row.get(name)) for name in names]) for row in rows]))


def sort_rows(path: Path) -> None:
    """The runs.csv at ``path`` rewritten atomically with its rows in the order of their ``run``
    number (they are appended as the runs finish); every cell as it was."""
    rows = list(csv.reader(io.StringIO(path.read_text(encoding="utf-8"), newline="")))
    if not rows or rows[0][:1] != ["run"]:
        return
    body = sorted(rows[1:], key=lambda row: int(row[0]))
    if body != rows[1:]:
        replace_text(path, "".join(csv_line(row) for row in [rows[0], *body]))


def read_table(path: Path, label: str, expected: list[str] | None = None,
               run_ids: set[str] | None = None) -> tuple[list[str], dict[str, dict]]:
    """The columns of the runs.csv at ``path`` and its rows by run id; a last row cut short (a
    kill while it was written: no newline at its end) is dropped, from the file too. A table
    that is damaged otherwise is refused, a one-line ConfigError starting with ``label`` naming
    the line: a header other than ``expected`` (when given), a row of another number of cells
    than the header, a row without a run id, of a run id not in ``run_ids`` (when given), of a
    run id given twice, or of a status not in :data:`STATUSES`."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError(f"{label}: {RUNS_CSV} cannot be read ({one_line(error)})") from None
    if text and not text.endswith("\n"):
        text = text[:text.rfind("\n") + 1]
        replace_text(path, text)
    fix = (f"correct or delete that line of {path} (a run whose line is deleted runs again), "
           f"or pass --overwrite to start the sweep afresh")
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        names = next(reader, [])
        if expected is not None and names != expected:
            raise ConfigError(f"{label}: {RUNS_CSV} line 1: the header is not this sweep's "
                              f"({len(names)} columns, {len(expected)} expected); {fix}")
        rows: dict[str, dict] = {}
        lines: dict[str, int] = {}
        for cells in reader:
            line = reader.line_num
            where = f"{label}: {RUNS_CSV} line {line}"
            if len(cells) != len(names):
                raise ConfigError(f"{where}: {len(cells)} cells, the header has {len(names)}; "
                                  f"{fix}")
            row = dict(zip(names, cells, strict=True))
            identifier = row.get("run_id", "")
            if not identifier or (run_ids is not None and identifier not in run_ids):
                raise ConfigError(f"{where}: run_id = {identifier or '(empty)'}: not a run of "
                                  f"this sweep; {fix}")
            if identifier in rows:
                raise ConfigError(f"{where}: run_id = {identifier}: also on line "
                                  f"{lines[identifier]}; {fix}")
            if row.get("status") not in STATUSES:
                raise ConfigError(f"{where}: status = {row.get('status')}: must be one of "
                                  f"{', '.join(STATUSES)}; {fix}")
            rows[identifier], lines[identifier] = row, line
    except csv.Error as error:
        raise ConfigError(f"{label}: {RUNS_CSV} line {reader.line_num}: not CSV "
                          f"({one_line(error)}); {fix}") from None
    return names, rows
