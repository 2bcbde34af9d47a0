"""One cell, one task, every controller: ``drake-coop compare``.

:func:`compare_controllers` runs a scenario's cell and task under each named controller (by
default every registered one, :mod:`drake_coop.diagrams.controllers`), in parallel processes on
this machine's cores, and writes into one output folder:

* ``<controller>/``: that controller's run folder, as ``drake-coop run`` writes it (a design the
  run refuses before simulating, e.g. an unstable sampled loop, gets ``summary.json`` with
  ``"status": "refused"`` and its reason, and ``scenario.yaml``);
* ``comparison.json``: controller name -> its summary;
* ``comparison.png`` (or ``.pdf``, ``.svg``: ``figure_format``): the object's motion errors, the
  largest internal force error over the arms and the contact force against its command, every
  controller overlaid (:func:`drake_coop.io.comparison_figure.comparison`).

A controller whose run fails or is refused is a row with its diagnosis, never a crashed
comparison. The output folder is checked and locked before any run starts, then staged and
swapped into place like a run folder (:mod:`drake_coop.io.folders`): its ``manifest.json``, of kind
``"comparison"``, lists every file, those of the run folders (each with its own manifest)
included. If the comparison cannot be written, the run folders and ``comparison.json`` are saved
in a rescue folder, which the error names.

The scenario's own controller config is used for its type (so a tuned cascade is compared as
tuned); every other controller runs with its defaults.
"""

import json
import multiprocessing
import os
import shutil
import signal
import threading
import time
import traceback
from pathlib import Path

import numpy as np

from drake_coop.config.controllers import controller_name, controller_names, default_config
from drake_coop.config.keys import scenario_for
from drake_coop.config.scenario import Scenario, load_scenario, scenario_yaml
from drake_coop.errors import ConfigError
from drake_coop.io import style
from drake_coop.io.comparison_figure import COMPARISON, comparison
from drake_coop.io.folders import prepare_output

#: The logged signals the comparison figure reads back from each run folder.
COMPARED_SIGNALS = ("time", "commanded_motion", "commanded_contact_wrench", "ball_state",
                    "ball_contact_wrench", "internal_wrenches", "desired_internal_wrenches")


def _run_one(scenario_text: str, folder: str, results,
             figure_format: str = style.DEFAULT_FORMAT) -> None:
    """Run one scenario (given as YAML, so that it crosses process boundaries as text), write its
    folder (its figures in ``figure_format``), and put its summary (or the failure's traceback)
    on ``results``. Runs in a worker process of its own."""
    try:
        from drake_coop.io.folders import write_results
        from drake_coop.run import run_scenario

        scenario = load_scenario(scenario_text)
        try:
            result = run_scenario(scenario)
        except ConfigError as error:
            summary = {"controller": controller_name(scenario.controller), "status": "refused",
                       "error": str(error), "commands_met": False}

            def write_refusal(run_folder: Path) -> None:
                (run_folder / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
                (run_folder / "scenario.yaml").write_text(scenario_text)

            with prepare_output(folder) as target:
                target.write_with(write_refusal, rescue=write_refusal)
            results.put(summary)
            return
        write_results(result, Path(folder), figure_format)
        results.put(result.summary)
    except Exception as error:  # a crash in the run itself: the row says where
        results.put({"status": "failed", "commands_met": False,
                     "error": f"{type(error).__name__}: {error}".strip(),
                     "traceback": traceback.format_exception(error)[-6:]})


def compare_controllers(scenario: Scenario, out_dir: Path, names: list[str] | None = None,
                        workers: int | None = None, overwrite: bool = False,
                        figure_format: str = style.DEFAULT_FORMAT,
                        progress=None) -> dict[str, dict]:
    """Run ``scenario`` under each controller in ``names`` (default: all registered), write the
    comparison into ``out_dir``; ``progress(name, summary, done, total)``, if given, is called as
    each run finishes (:func:`progress_line` words it). Write the
    comparison into ``out_dir`` (see the module docstring), its figures and the run folders'
    in ``figure_format``, and return name -> summary."""
    style.check_format(figure_format)
    names = controller_names() if names is None else list(names)
    if not names:
        raise ConfigError("--controllers: no controller named; name one or more of "
                          f"{', '.join(controller_names())}, or leave the option out for all")
    for name in names:
        _require_importable(default_config(name))  # ConfigError naming the choices
    if len(set(names)) != len(names):
        raise ConfigError(f"--controllers {','.join(names)}: a controller is named twice")
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers = {workers}: must be >= 1")
    texts = {name: scenario_yaml(scenario_for(scenario, name)) for name in names}
    for text in texts.values():
        load_scenario(text)  # every variant is valid before any process starts
    workers = workers or min(len(names), os.cpu_count() or 1)
    with prepare_output(out_dir, overwrite, kind="comparison") as target:
        summaries = _run_all(texts, target.staging, workers, figure_format=figure_format,
                             progress=progress)

        def write_comparison(folder: Path) -> None:
            (folder / "comparison.json").write_text(json.dumps(summaries, indent=2) + "\n")
            runs = {name: _load_logs(folder / name) for name in names}
            figure = comparison(scenario, {name: logs for name, logs in runs.items()
                                           if logs is not None})
            style.save_figure(figure, folder / style.file_name(COMPARISON, figure_format),
                              figure_format)

        def rescue(folder: Path) -> None:  # the run folders, and the table
            shutil.copytree(target.staging, folder, dirs_exist_ok=True,
                            ignore=shutil.ignore_patterns(".*"))
            (folder / "comparison.json").write_text(json.dumps(summaries, indent=2) + "\n")

        target.write_with(write_comparison, rescue)
    return summaries


def _run_all(texts: dict[str, str], staging: Path, workers: int,
             target=_run_one, figure_format: str = style.DEFAULT_FORMAT,
             progress=None) -> dict[str, dict]:
    """Every run in a spawned process of its own, at most ``workers`` at a time. A run that
    raises is a row with ``"status": "failed"`` and its traceback; a process that dies (a crash
    in compiled code, the OOM killer) costs only its own row. An exception here (a signal, under
    :func:`drake_coop.io.safety.cleanup_on_signals`) stops the runs still going before it
    propagates, so that they write nothing into a staging folder being removed."""
    context = multiprocessing.get_context("spawn")  # no fork of a process that holds Drake
    pending = list(texts.items())
    running: dict[str, tuple] = {}
    summaries: dict[str, dict] = {}
    try:
        while pending or running:
            while pending and len(running) < workers:
                name, text = pending.pop(0)
                queue = context.SimpleQueue()
                process = context.Process(target=target,
                                          args=(text, str(staging / name), queue, figure_format),
                                          name=f"drake-coop compare {name}", daemon=True)
                _start_deaf_to_interrupts(process)
                running[name] = (process, queue)
            for name, (process, queue) in list(running.items()):
                if not queue.empty():
                    summaries[name] = {"controller": name} | queue.get()
                    process.join()
                elif not process.is_alive():
                    process.join()
                    summaries[name] = {
                        "controller": name, "status": "failed", "commands_met": False,
                        "error": f"the run's process died (exit code {process.exitcode}) before "
                                 f"it reported"}
                else:
                    continue
                del running[name]
                if progress is not None:
                    progress(name, summaries[name], len(summaries), len(texts))
            time.sleep(0.05)
    finally:
        for process, _ in running.values():
            process.terminate()
            process.join()
    return {name: summaries[name] for name in texts}


def _start_deaf_to_interrupts(process) -> None:
    """Start ``process`` with SIGINT ignored, which a spawned interpreter keeps: Ctrl-C at the
    terminal reaches the whole process group, and only this process, which then stops the runs
    (:func:`_run_all`), should answer it."""
    if threading.current_thread() is not threading.main_thread():
        process.start()
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        process.start()
    finally:
        signal.signal(signal.SIGINT, previous)


def _require_importable(config) -> None:
    """Each run is a fresh process, which knows the controllers registered where the package's
    registry is imported: a controller registered elsewhere (in a notebook, a script's
    ``__main__``) cannot be compared; refuse it before anything runs."""
    module = type(config).__module__
    if module == "__main__" or not module.startswith("drake_coop."):
        name = type(config).__name__
        raise ConfigError(
            f"controller {name!r} is registered in {module!r}, outside the package: compare "
            f"runs each controller in a fresh process, which knows only drake_coop's REGISTRY "
            f"(drake_coop/diagrams/controllers/__init__.py); register it there, or run it "
            f"with drake_coop.run.run_scenario")


def _load_logs(folder: Path) -> dict[str, np.ndarray] | None:
    path = folder / "log.npz"
    if not path.is_file():
        return None
    with np.load(path) as log:
        return {name: log[name] for name in COMPARED_SIGNALS if name in log.files}


def _segments_as_phases(segments: list[dict]) -> tuple[dict | None, dict | None]:
    """A task of segments as the table's two phases: the worst figures over the segments that
    end without a contact force, and over those that end pressing (None if a segment was not
    reached, or no segment is of that kind)."""
    if any(segment["figures"] is None for segment in segments):
        return None, None
    phases = []
    for pressing in (False, True):
        judged = [segment["figures"] for segment in segments
                  if (segment["kind"] == "contact") == pressing]
        if not judged:
            phases.append(None)
            continue
        worst = dict(judged[0])
        for figures in judged[1:]:
            for key in ("object_position_error_m", "object_orientation_error_rad",
                        "contact_force_N"):
                worst[key] = max(worst[key], figures[key])
            worst["contact_force_min_N"] = min(worst["contact_force_min_N"],
                                               figures["contact_force_min_N"])
            worst["contact_force_commanded_N"] = max(worst["contact_force_commanded_N"],
                                                     figures["contact_force_commanded_N"])
            worst["internal_force_error_N"] = [max(a, b) for a, b in zip(
                worst["internal_force_error_N"], figures["internal_force_error_N"],
                strict=True)]
        phases.append(worst)
    return phases[0], phases[1] if phases[1] is not None else phases[0]


def comparison_table(summaries: dict[str, dict]) -> str:
    """The comparison as a plain-text table (what ``drake-coop compare`` prints)."""
    header = ("controller", "status", "met", "pos err free/contact (m)", "rot err (rad)",
              "internal force err (N)", "contact force (N, cmd)", "rho", "rt factor")
    rows = [header]
    for name, summary in summaries.items():
        free, contact = summary.get("free"), summary.get("contact")
        if "segments" in summary:
            free, contact = _segments_as_phases(summary["segments"])
        if summary.get("status") in ("refused",) or free is None or contact is None:
            rows.append((name, summary.get("status", "?"), "no", "-", "-", "-", "-", "-", "-"))
            continue
        rotation = max(free["object_orientation_error_rad"],
                       contact["object_orientation_error_rad"])
        rows.append((
            name, summary["status"], "yes" if summary.get("commands_met") else "no",
            f"{free['object_position_error_m']:.1e} / {contact['object_position_error_m']:.1e}",
            f"{rotation:.1e}",
            f"{max(contact['internal_force_error_N']):.2e}",
            f"{contact['contact_force_min_N']:.3f}-{contact['contact_force_N']:.3f} "
            f"({contact['contact_force_commanded_N']:g})",
            f"{summary['closed_loop_spectral_radius']:.4f}",
            f"{summary['real_time_factor']:.2f}"))
    widths = [max(len(str(row[k])) for row in rows) for k in range(len(header))]
    lines = ["  ".join(str(cell).ljust(width) for cell, width in zip(row, widths, strict=True))
             for row in rows]
    lines.insert(1, "  ".join("-" * width for width in widths))
    notes = [f"{name}: {summary['error']}" for name, summary in summaries.items()
             if summary.get("error")]
    notes += [f"{name} missed: {', '.join(summary['missed'])}"
              for name, summary in summaries.items()
              if summary.get("status") == "missed" and summary.get("missed")]
    return "\n".join(lines + ([""] + notes if notes else []))


def progress_line(name: str, summary: dict, done: int, total: int) -> str:
    """One finished run of a comparison, for its progress: ``[3/7] ObjectImpedance: missed
    (contact.contact_force)``."""
    status = summary.get("status", "?")
    missed = summary.get("missed") if status == "missed" else None
    return f"[{done}/{total}] {name}: {status}" + (f" ({', '.join(missed)})" if missed else "")
