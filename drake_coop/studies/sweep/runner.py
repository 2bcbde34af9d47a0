"""Running a sweep on Dask: the cluster, the task each worker runs, retries, the outcome.

:func:`run_sweep` opens the sweep folder (:class:`~drake_coop.studies.sweep.folder.SweepFolder`),
gets a cluster (:func:`dask_client`: a ``LocalCluster`` or the cluster of ``--scheduler``),
submits the runs not yet recorded, as many at a time as the cluster has worker threads, and
records each as it finishes; :func:`run_task` is what a worker runs, sharing the diagrams it
built between its runs (:func:`worker_diagrams`); :func:`describe` is what ``drake-coop sweep``
prints at the end.
"""

import contextlib
import dataclasses as dc
import functools
import json
import logging
import math
import os
import signal
import tempfile
import threading
import time
import traceback
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from drake_coop.config.controllers import controller_name
from drake_coop.config.messages import one_line
from drake_coop.config.scenario import load_scenario
from drake_coop.errors import ConfigError
from drake_coop.io.folders import write_run_data
from drake_coop.io.style import check_format
from drake_coop.studies.sweep.folder import RUNS_FOLDER, SweepFolder
from drake_coop.studies.sweep.spec import Run, Sweep
from drake_coop.studies.sweep.table import RUNS_CSV, STATUSES, summary_row

#: How often the scheduler of the local cluster gives a run to a worker again after the worker
#: running it died (``distributed.scheduler.allowed-failures``).
WORKER_DEATHS_ALLOWED = 2
#: Dask's ``retries=`` of each run: an exception escaping the task (the task itself turns a
#: failing run into a row) is retried this often.
RETRIES = 1
#: How long ``--scheduler`` waits for the cluster and for its first worker (s).
CONNECT_TIMEOUT = 30.0


@functools.cache
def worker_diagrams():
    """This process's built diagrams (a
    :class:`~drake_coop.diagrams.scenario_diagram.DiagramCache`): the runs a worker is given
    that differ only in the fields a diagram takes from its context (``context_fields``: the
    surface's contact material, the commanded forces, the controller's motion gains) share one
    diagram, built by the first."""
    from drake_coop.diagrams.scenario_diagram import DiagramCache

    return DiagramCache()


def run_task(scenario_text: str, figures: bool = True, die_marker: str | None = None,
             figure_format: str = "png") -> dict:
    """Run one resolved scenario (in a Dask worker) and return what the client records:
    ``{"summary": ..., "files": {name: bytes}, "run_wall_s": ...}``, the files being the run
    folder's (without its manifest; its figures in ``figure_format``). A design the run refuses,
    or a run that raises, returns a summary with ``"status": "refused"`` or ``"failed"`` and the
    diagnosis.

    ``die_marker`` is a test hook: if that file does not exist yet, the task creates it and ends
    its worker process at once (``os._exit``), as a crash in compiled code would.
    """
    if die_marker is not None and not os.path.exists(die_marker):
        Path(die_marker).write_text(f"{os.getpid()}\n")
        os._exit(70)
    start = time.perf_counter()
    from drake_coop.io import figures as run_figures
    from drake_coop.run import run_scenario

    def diagnosis(summary: dict) -> dict:
        return {"summary": summary, "run_wall_s": time.perf_counter() - start,
                "files": {"summary.json": _json_bytes(summary),
                          "scenario.yaml": scenario_text.encode()}}

    try:
        scenario = load_scenario(scenario_text)
        try:
            result = run_scenario(scenario, diagrams=worker_diagrams())
        except ConfigError as error:
            return diagnosis({"controller": controller_name(scenario.controller),
                              "status": "refused", "error": str(error), "commands_met": False})
        with tempfile.TemporaryDirectory(prefix="drake-coop-sweep-") as folder:
            write_run_data(result, Path(folder))
            summary = result.summary
            if figures:
                try:
                    run_figures.save_figures(result, Path(folder), figure_format)
                except Exception as error:  # the run's data are kept; the row says so
                    summary = summary | {"figures_error": one_line(error)}
            files = {path.name: path.read_bytes() for path in sorted(Path(folder).iterdir())}
        return {"summary": summary, "files": files, "run_wall_s": time.perf_counter() - start}
    except Exception as error:  # a crash in the run itself: the row says where
        return diagnosis({"status": "failed", "commands_met": False, "error": one_line(error),
                          "traceback": traceback.format_exception(error)[-6:]})


def _json_bytes(data: dict) -> bytes:
    return (json.dumps(data, indent=2) + "\n").encode()


def _killed_summary(error: BaseException) -> dict:
    return {"status": "failed", "commands_met": False,
            "error": f"the run's worker died each time it ran it ({one_line(error)})"}


def _preload_plugin(ignore_interrupt: bool):
    from distributed.diagnostics.plugin import WorkerPlugin

    class Preload(WorkerPlugin):
        """Imports what a run needs once, when a worker (or its restarted process) starts; a
        worker of the local cluster also ignores SIGINT (a Ctrl-C in the terminal reaches every
        process of the group: the client then closes the cluster, which ends its workers)."""

        name = "drake-coop-preload"

        def setup(self, worker) -> None:
            import drake_coop.io.figures  # noqa: F401
            import drake_coop.io.folders  # noqa: F401
            import drake_coop.run  # noqa: F401

            if ignore_interrupt and threading.current_thread() is threading.main_thread():
                signal.signal(signal.SIGINT, signal.SIG_IGN)

    return Preload()


@contextlib.contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None
                ) -> Iterator[tuple[Any, str]]:
    """A Dask ``Client`` and a description of its cluster: a ``LocalCluster`` of ``workers``
    single-threaded worker processes (default: one per core), or the cluster whose scheduler is
    at ``scheduler`` (an address ``tcp://HOST:PORT``, or a scheduler file). Each worker imports
    the package when it starts. ConfigError if the cluster cannot be reached or used."""
    import dask
    from distributed import Client, LocalCluster

    with contextlib.ExitStack() as stack:
        if scheduler is None:
            workers = workers or os.cpu_count() or 1
            with dask.config.set({"distributed.scheduler.allowed-failures":
                                  WORKER_DEATHS_ALLOWED}):
                cluster = stack.enter_context(LocalCluster(
                    n_workers=workers, threads_per_worker=1, processes=True,
                    dashboard_address=None, silence_logs=logging.ERROR))
            client = stack.enter_context(Client(cluster))
            where = f"a local cluster of {workers} worker process{'es' * (workers != 1)}"
        else:
            option = f"--scheduler {scheduler}"
            try:
                if Path(scheduler).is_file():
                    client = Client(scheduler_file=scheduler, timeout=CONNECT_TIMEOUT)
                else:
                    client = Client(scheduler, timeout=CONNECT_TIMEOUT)
            except (OSError, TimeoutError, ValueError) as error:
                raise ConfigError(f"{option}: cannot connect ({one_line(error)}); give the "
                                  f"address of a running Dask scheduler, tcp://HOST:PORT, or "
                                  f"its scheduler file") from None
            stack.enter_context(client)
            try:
                client.wait_for_workers(1, timeout=CONNECT_TIMEOUT)
            except (TimeoutError, OSError) as error:
                raise ConfigError(f"{option}: no worker joined the cluster within "
                                  f"{CONNECT_TIMEOUT:g} s ({one_line(error)})") from None
            count = len(client.scheduler_info()["workers"])
            where = f"the cluster at {client.scheduler.address} ({count} workers)"
        try:
            client.register_plugin(_preload_plugin(ignore_interrupt=scheduler is None))
        except Exception as error:
            raise ConfigError(f"the workers cannot import drake_coop ({one_line(error)}); "
                              f"start them from this package's environment") from None
        yield client, where


def _worker_deaths(client, keys: list[str]) -> dict[str, int]:
    """How often a worker died running each task (the scheduler's count), {} if unknown."""
    def suspicious(dask_scheduler, keys):  # runs on the scheduler (pickled by value)
        tasks = dask_scheduler.tasks
        return {key: tasks[key].suspicious for key in keys if key in tasks}

    try:
        return client.run_on_scheduler(suspicious, keys=keys)
    except Exception:
        return {}


@dc.dataclass
class SweepOutcome:
    """What :func:`run_sweep` did."""

    out: Path
    where: str                  #: the cluster, in words
    total: int                  #: runs in the sweep
    skipped: int                #: already in runs.csv (resumed)
    rows: list[dict]            #: the rows written now, in the order they finished
    counts: dict[str, int]      #: status -> rows, over the whole runs.csv
    elapsed_s: float            #: from the first submission to the last row
    duplicates: int = 0         #: combinations that resolved to an earlier run's scenario


def run_sweep(sweep: Sweep, out_dir: Path | str, *, scheduler: str | None = None,
              workers: int | None = None, overwrite: bool = False, progress: bool = True,
              figures: bool = True, figure_format: str = "png", client=None,
              _die: dict[str, str] | None = None, _stop_after: int | None = None
              ) -> SweepOutcome:
    """Run every run of ``sweep`` not yet recorded in ``out_dir`` on a Dask cluster (see
    :mod:`drake_coop.studies.sweep` and :func:`dask_client`; or on ``client``, a Dask ``Client``
    the caller holds, e.g. from :func:`dask_client`) and record each as it finishes; each run
    folder's figures (unless ``figures`` is False) in ``figure_format``.

    Test hooks: ``_die`` maps run ids to marker files (:func:`run_task`: that run's worker dies
    once); ``_stop_after`` raises ``KeyboardInterrupt`` once that many rows are written, as an
    interruption would.
    """
    check_format(figure_format)
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers = {workers}: must be >= 1")
    if workers is not None and scheduler is not None:
        raise ConfigError("--workers: sets the size of the local cluster; with --scheduler the "
                          "cluster's own workers run the sweep")
    with SweepFolder.open(out_dir, sweep, overwrite) as folder:
        pending = [run for run in sweep.runs if run.run_id not in folder.done]
        skipped = len(sweep.runs) - len(pending)
        if not pending:
            return SweepOutcome(folder.path, "no cluster (nothing to run)", len(sweep.runs),
                                skipped, [], _counts(folder), 0.0, sweep.duplicates)
        with contextlib.ExitStack() as stack:
            if client is None:
                client, where = stack.enter_context(dask_client(scheduler, workers))
            else:
                where = f"the cluster at {client.scheduler.address}"
            folder.begin()
            rows, elapsed = _run_pending(client, sweep, folder, pending, progress,
                                         figure_format if figures else None, _die or {},
                                         _stop_after)
        return SweepOutcome(folder.path, where, len(sweep.runs), skipped, rows,
                            _counts(folder), elapsed, sweep.duplicates)


def _counts(folder: SweepFolder) -> dict[str, int]:
    counts = dict.fromkeys(STATUSES, 0)
    for row in folder.done.values():
        counts[row.get("status") or "failed"] = counts.get(row.get("status") or "failed", 0) + 1
    return counts


def _run_pending(client, sweep: Sweep, folder: SweepFolder, pending: list[Run], progress: bool,
                 figure_format: str | None, die: dict[str, str], stop_after: int | None
                 ) -> tuple[list[dict], float]:
    """Submit the runs (their figures in ``figure_format``, none if None), as many at a time
    as the cluster has worker threads (so a worker holds only the run it runs: a worker that
    dies costs that run alone a retry, and the bar's running count is exact), and record each
    as it finishes."""
    from distributed import as_completed
    from tqdm import tqdm

    token = uuid.uuid4().hex[:8]
    start = time.perf_counter()
    queue = list(pending)
    in_flight: dict = {}
    done = as_completed()

    def submit_more() -> None:
        try:
            capacity = max(1, sum(client.nthreads().values()))
        except Exception:
            capacity = 1
        while queue and len(in_flight) < capacity:
            run = queue.pop(0)
            future = client.submit(run_task, run.scenario_text, figure_format is not None,
                                   die.get(run.run_id), figure_format or "png",
                                   key=f"drake-coop-run-{run.run_id}-{token}", pure=False,
                                   retries=RETRIES)
            in_flight[future] = run
            done.add(future)

    rows: list[dict] = []
    counts = _counts(folder)
    bar = tqdm(total=len(sweep.runs), initial=len(sweep.runs) - len(pending), unit="run",
               desc="sweep", disable=not progress, dynamic_ncols=True, smoothing=0.1)
    try:
        submit_more()
        while in_flight or queue:
            batch = done.next_batch(block=False)
            if not batch:
                _show_progress(bar, len(in_flight), counts)
                time.sleep(0.1)
                submit_more()  # workers may have joined
                continue
            deaths = _worker_deaths(client, [future.key for future in batch])
            for future in batch:
                run = in_flight.pop(future)
                row = _row(sweep, run, future, deaths.get(future.key), folder)
                future.release()
                rows.append(row)
                counts[row["status"]] = counts.get(row["status"], 0) + 1
                bar.update(1)
                if stop_after is not None and len(rows) >= stop_after:
                    raise KeyboardInterrupt(f"test hook: stopped after {len(rows)} rows")
            submit_more()
            _show_progress(bar, len(in_flight), counts)
    finally:
        bar.close()
        if in_flight:
            client.cancel(list(in_flight))
    return rows, time.perf_counter() - start


def _show_progress(bar, running: int, counts: dict[str, int]) -> None:
    """The bar's postfix: the failed and refused rows so far, the runs running now."""
    text = (f"failed {counts.get('failed', 0)}, refused {counts.get('refused', 0)}, "
            f"running {running}")
    if not bar.disable and text != getattr(bar, "postfix", None):
        bar.set_postfix_str(text, refresh=True)


def _row(sweep: Sweep, run: Run, future, deaths: int | None, folder: SweepFolder) -> dict:
    """The run's outcome recorded: its run folder and its row (returned)."""
    if future.status == "finished":
        outcome = future.result()
    else:
        error = future.exception() if future.status == "error" else None
        summary = _killed_summary(error) if type(error).__name__ == "KilledWorker" else {
            "status": "failed", "commands_met": False,
            "error": one_line(error) if error is not None
            else f"the run was {future.status} by the cluster"}
        outcome = {"summary": summary, "run_wall_s": None,
                   "files": {"summary.json": _json_bytes(summary),
                             "scenario.yaml": run.scenario_text.encode()}}
    summary = outcome["summary"]
    row = {"run": run.index, "run_id": run.run_id,
           **{key: value for key, value in run.values.items()}, **summary_row(summary),
           "run_wall_s": outcome["run_wall_s"], "seed": sweep.seed, "worker_deaths": deaths}
    folder.record_run(run, row, outcome["files"])
    return folder.done[run.run_id]


def describe(outcome: SweepOutcome) -> str:
    """What ``drake-coop sweep`` prints at the end."""
    counts = ", ".join(f"{outcome.counts.get(status, 0)} {status}" for status in STATUSES)
    now = len(outcome.rows)
    lines = [f"sweep: {outcome.total} runs in {outcome.out}/ ({counts})"]
    if outcome.duplicates:
        lines.append(f"  {outcome.duplicates} combinations of the axes gave the scenario of an "
                     f"earlier run, and were run once")
    if outcome.skipped:
        lines.append(f"  {outcome.skipped} already recorded (resumed), {now} ran now")
    if now:
        rate = now / outcome.elapsed_s if outcome.elapsed_s > 0 else math.nan
        lines.append(f"  {now} ran on {outcome.where} in {outcome.elapsed_s:.1f} s "
                     f"({rate:.2f} runs/s)")
    for row in outcome.rows:
        if row.get("status") in ("failed", "refused"):
            lines.append(f"  run {row['run']} ({row['run_id']}) {row['status']}: "
                         f"{row.get('error')}")
    lines.append(f"  table: {outcome.out / RUNS_CSV}; run folders: "
                 f"{outcome.out / RUNS_FOLDER}/<run id>/")
    return "\n".join(lines)
